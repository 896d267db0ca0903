"""The rigid body's mismatch against the 3-D design model under the 3-D inner loop's rate yaw
law: sampled residuals inside the interval bounds (and outside them with a term dropped), the
chains exact under that law, the heading rows against Euler angles at every yaw, the fixed point
of the rigid-body design, and what it refuses (library and command line)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from refgov.base.errors import ConfigError
from refgov.cli import main
from refgov.quadrotor.disturbance import DisturbanceSpec
from refgov.quadrotor.inner_loop_3d import InnerLoop3D, chain_acceleration, chain_state
from refgov.quadrotor.mismatch_3d import Region3D, heading_rows_3d, mismatch_bounds_3d, rigid_residuals_3d
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.design_3d import design_state_3d, rotor_thrusts_3d, thrust_split, virtual_acceleration
from refgov.quadrotor.robust_rigid_3d import Envelope3D, check_rigid_spec_3d, rigid_terms_3d, vertex_splits
from refgov.quadrotor.tilt_loop import rotation_zyx, tilt_coordinates

P = QuadrotorParameters()
ATOL = 1e-9  # the bounds are rigorous; the slack only absorbs the residuals' own round-off


def _sample(rng: np.random.Generator, count: int, psi: float, r: float, rate: float,
            wind: float) -> list[tuple]:
    """Random states of the rigid body: Euler angles within 22 deg, yaw and yaw rate within the
    given bounds, body rates in a disc, climbing and diving (``|w| <= 0.25``), in a wind."""
    inner = InnerLoop3D(P, yaw="rate")
    out = []
    while len(out) < count:
        X = np.zeros(12)
        X[6], X[7] = rng.uniform(-0.38, 0.38, 2)
        X[8] = rng.uniform(-psi, psi)
        X[3:6] = rng.uniform(-2.0, 2.0, 3)
        pq = rng.uniform(-1.0, 1.0, 2)
        pq *= rate * rng.uniform() / max(1e-12, float(np.hypot(*pq)))
        X[9], X[10], X[11] = pq[0], pq[1], rng.uniform(-r, r)
        zeta = np.array([rng.uniform(-0.25, 0.25), rng.uniform(-1.5, 1.5)])
        v = rng.uniform(-1.5, 1.5, 3)
        w = rng.uniform(-wind, wind, 2)
        vel, thrust, model = rigid_residuals_3d(P, inner, X, zeta, v, w)
        out.append((X, zeta, vel, thrust, model, chain_state(X, zeta), v))
    return out


def _hull(samples: list[tuple], wind: float) -> Region3D:
    """The smallest :class:`Region3D` holding the samples."""
    tilts = [tilt_coordinates(s[0]) for s in samples]
    return Region3D(
        angle=max(max(abs(s[0][6]), abs(s[0][7])) for s in samples),
        tilt_tan=max(float(np.hypot(*t[0])) for t in tilts),
        chain_rate=max(float(np.hypot(s[5][4], s[5][7])) for s in samples),
        w=max(abs(s[1][0]) for s in samples), w_rate=max(abs(s[1][1]) for s in samples),
        w_accel=max(abs(s[4][11]) for s in samples),
        u=(max(abs(s[4][4]) for s in samples), max(abs(s[4][7]) for s in samples)),
        speeds=tuple(max(abs(s[0][3 + j]) for s in samples) for j in range(3)), wind=(wind, wind))


@pytest.fixture(scope="module")
def sampled():  # noqa: ANN201 - the samples, their hull and its bounds
    rng = np.random.default_rng(5)
    # The yaw and yaw rate the bound allows come from the yaw loop at the hull's body rate: a
    # first pass finds them, the samples then stay within them.
    first = mismatch_bounds_3d(P, _hull(_sample(rng, 50, 0.0, 0.0, 1.2, 1.5), 1.5), pieces=6)
    samples = _sample(rng, 400, first.region.psi, first.region.r, 1.2, 1.5)
    region = _hull(samples, 1.5)
    bounds = mismatch_bounds_3d(P, region, pieces=6)
    return samples, region, bounds


def test_sampled_residuals_inside_the_bounds(sampled) -> None:  # noqa: ANN001
    samples, region, b = sampled
    for X, *_ in samples:  # the samples lie in the cells the bounds cover
        assert abs(X[8]) <= b.region.psi and abs(X[11]) <= b.region.r
        assert math.hypot(X[9], X[10]) <= b.region.rate
    vel = np.array([s[2] for s in samples])
    thrust = np.array([s[3] for s in samples])
    assert np.all(np.abs(vel) <= b.velocity + ATOL)
    assert np.all(np.abs(thrust) <= b.eta + ATOL)
    # Not vacuous: the residuals are of the bounds' order (within a factor 30).
    assert np.all(np.abs(vel).max(axis=0)[:2] >= b.velocity[:2] / 30.0)
    assert np.all(np.abs(thrust).max(axis=0) >= b.eta / 30.0)


def test_vertex_rows_hold_the_thrusts(sampled) -> None:  # noqa: ANN001
    """The thrust rows at the vertices of the torque gains (alpha, beta), tightened by eta_rest,
    hold every sampled thrust: max over the vertices of the split's thrust, plus eta_rest, is at
    least the body's, and the min minus eta_rest at most (robust_rigid_3d.vertex_splits)."""
    samples, _, b = sampled
    splits = vertex_splits(P, b)
    w = thrust_split(P)[0]
    for _, _, _, thrust, _, s, v in samples[:200]:
        z = design_state_3d(s, v)
        body = thrust + rotor_thrusts_3d(P, z)  # the rotor commands
        collective = P.m * np.linalg.norm(virtual_acceleration(P, z))
        at = np.array([collective * w + S @ z for S in splits])  # (4 vertices, 4 rotors)
        assert np.all(body <= at.max(axis=0) + b.eta_rest + ATOL)
        assert np.all(body >= at.min(axis=0) - b.eta_rest - ATOL)
    assert np.all(b.eta_rest < b.eta)  # the gains carry part of it


def test_dropped_terms_fail(sampled) -> None:  # noqa: ANN001
    samples, region, _ = sampled
    vel = np.array([s[2] for s in samples])
    thrust = np.array([s[3] for s in samples])
    # Without the wind's vertical drag (the collective knows the ground velocity only), v_z' leaves it.
    still = mismatch_bounds_3d(P, dataclasses.replace(region, wind=(0.0, 0.0)), pieces=6)
    assert still.velocity[2] < 1e-9 < float(np.max(np.abs(vel[:, 2])))
    # Without the vertical channel's terms in the torques (1 / (1 + w), w'' t, 2 w' t'), the
    # climbing and diving samples' thrusts leave it.
    level = mismatch_bounds_3d(P, dataclasses.replace(region, w=1e-12, w_rate=0.0, w_accel=0.0), pieces=6)
    assert np.any(np.abs(thrust) > level.eta)
    # Without the speeds (the rotated drag), the horizontal residuals leave it.
    slow = mismatch_bounds_3d(P, dataclasses.replace(region, speeds=(0.0, 0.0, 0.0)), pieces=6)
    assert np.any(np.abs(vel[:, :2]) > slow.velocity[:2])


def test_rate_yaw_law_keeps_the_chains_exact() -> None:
    rng = np.random.default_rng(2)
    inner = InnerLoop3D(P, yaw="rate")
    for _ in range(50):
        X = np.zeros(12)
        X[6:9] = rng.uniform(-0.4, 0.4, 3)
        X[3:6] = rng.uniform(-2, 2, 3)
        X[9:12] = rng.uniform(-1.5, 1.5, 3)
        zeta = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-2, 2)])
        v = rng.uniform(-1, 1, 3)
        W = inner.wrench(X, zeta, v)
        model = inner.model_rates(chain_state(X, zeta), v)
        got = chain_acceleration(P, X, zeta, model[11], W[1:])
        np.testing.assert_allclose(got, model[[4, 7]], rtol=1e-9, atol=1e-9)
        # the yaw law: J_zz r' = tau_3 - p q (J_yy - J_xx), r' = -k_psi psi - k_r r
        r_dot = (W[3] - X[9] * X[10] * (P.J_yy - P.J_xx)) / P.J_zz
        assert r_dot == pytest.approx(-inner.k_psi * X[8] - inner.k_r * X[11], rel=1e-12, abs=1e-12)
    with pytest.raises(ConfigError, match="yaw law"):
        InnerLoop3D(P, yaw="free")


def _euler(t: np.ndarray, psi: float) -> tuple[float, float]:
    """Euler pitch and roll of the thrust axis ``(t, 1)`` at yaw ``psi``."""
    n = np.array([t[0], t[1], 1.0]) / math.sqrt(1.0 + t[0] ** 2 + t[1] ** 2)
    b = rotation_zyx(0.0, 0.0, psi).T @ n
    return math.atan2(b[0], b[2]), math.asin(-b[1])


@pytest.mark.parametrize("psi_bar", [0.2, 1.0])
def test_heading_rows_keep_euler_angles_at_every_yaw(psi_bar: float) -> None:
    limit = math.radians(25.0)
    H, h = heading_rows_3d(math.tan(limit), psi_bar)
    rng = np.random.default_rng(3)
    worst, worst_past = 0.0, 0.0
    for _ in range(1500):
        z = np.zeros(12)
        z[9] = rng.uniform(-0.5, 0.5)
        t = rng.uniform(-0.6, 0.6, 2)
        z[1], z[5] = (1.0 + z[9]) * t[0], -(1.0 + z[9]) * t[1]
        if np.any(H @ z > h):
            continue
        for psi in np.linspace(-psi_bar, psi_bar, 9):
            worst = max(worst, *map(abs, _euler(t, psi)))
        worst_past = max(worst_past, *map(abs, _euler(t, psi_bar + 0.3)))
    assert worst <= limit + 1e-12
    if psi_bar < math.pi / 4:  # at a yaw past the arc the rows no longer keep them (a disc: any yaw)
        assert worst_past > limit


def test_rigid_terms_fixed_point_is_consistent() -> None:
    small = dataclasses.replace(P, beta=0.7, Ts=0.03, tilt_max=math.radians(30.0))
    spec = DisturbanceSpec(model_mismatch="nonlinear", rate_max_deg_s=45, intersample_points=1)
    terms = rigid_terms_3d(small, spec, Envelope3D())
    mb = terms["mismatch"]
    assumed = np.array(terms["bounds"].sources["mismatch"]["velocity_mps2"])
    assert np.all(mb.velocity <= assumed)  # what the assumption implies is within it
    assert terms["psi_bar"] >= mb.region.psi
    # the thrust bound the sets take is the bound of the final tube, rounded up
    np.testing.assert_array_less(mb.eta - 1e-15, terms["eta"])
    H, h = terms["H1"], terms["h1"]
    assert np.all(H @ np.zeros(12) <= h)  # hover is inside the region
    disc = H[terms["rate_rows"]]  # the rate disc: unit rows over (q, p) alone
    np.testing.assert_allclose(np.hypot(disc[:, 2], disc[:, 6]), 1.0, rtol=1e-12, atol=0.0)
    assert not np.any(np.delete(disc, [2, 6], axis=1))


@pytest.mark.parametrize("change, match", [
    ({"inner_loop": "tilt", "inner_rate_hz": 1000.0}, "continuous 3-D inner loop"),
    ({"coning_max": 1.0}, "coning_max"),
])
def test_refusals(change: dict, match: str) -> None:
    spec = DisturbanceSpec(model_mismatch="nonlinear", **change)
    with pytest.raises(ConfigError, match=match):
        check_rigid_spec_3d(P, spec)
    with pytest.raises(ConfigError, match="tau_m"):
        check_rigid_spec_3d(dataclasses.replace(P, tau_m=0.01), DisturbanceSpec(model_mismatch="nonlinear"))


def test_command_line_refuses_in_one_line(tmp_path, capsys) -> None:  # noqa: ANN001
    config = tmp_path / "rigid.toml"
    config.write_text('[disturbance]\nmodel_mismatch = "nonlinear"\ninner_loop = "tilt"\ninner_rate_hz = 1000\n')
    out = tmp_path / "out"
    code = main(["simulate", "helix", "--plant", "nonlinear", "--config", str(config), "--out", str(out),
                 "--no-figures"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and "continuous 3-D inner loop" in err
    assert not out.exists()


def test_the_rigid_body_flies_the_rigid_design_when_the_table_asks() -> None:
    from refgov.jobs.three_d import flies_3d, plant_3d

    table = {"model_mismatch": "nonlinear", "rate_max_deg_s": 45}
    assert flies_3d(True, "nonlinear", P, "rg", None, table)
    assert flies_3d(True, "nonlinear", P, "rg", "steps:1", table)  # in wind too
    assert not flies_3d(True, "nonlinear", P, "rg", "steps:1", None)  # the nominal one: still air only
    assert not flies_3d(False, "nonlinear", P, "rg", None, table)  # a planar reference: planar design
    assert plant_3d(P, None, "nonlinear", table).inner.yaw == "rate"
    assert plant_3d(P, None, "nonlinear", None).inner.yaw == "hold"
