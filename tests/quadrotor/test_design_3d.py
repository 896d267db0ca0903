"""The 3-D design model (refgov.quadrotor.design_3d): its equations, its rows, its sets, its flights."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from refgov.base.errors import ConfigError
from refgov.core.systems import zoh_discretise
from refgov.flight.plants.nonlinear import euler_rotation
from refgov.quadrotor.closed_loop import design_system, plant_closed_loop
from refgov.quadrotor.design_3d import (
    REFERENCE_INDEX_3D,
    S_ALTITUDE,
    attitude_3d,
    design_state_3d,
    design_system_3d,
    envelope_excess_3d,
    linear_constraint_rows_3d,
    plant_closed_loop_3d,
    plant_state_3d,
    reference_state_gains_3d,
    rotor_thrusts_3d,
    thrust_band_polynomials,
    thrust_split,
    virtual_acceleration,
)
from refgov.quadrotor.design_3d_sets import compute_design_3d, design_envelope_3d
from refgov.quadrotor.design_3d_flight import SpiralReference, fly_design_3d
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import design_thrust_bounds, rotor_thrusts

#: A small instance (t* 38 instead of 98): a faster decay and a longer sample.
SMALL = dataclasses.replace(QuadrotorParameters(), beta=0.9, Ts=0.02, tilt_max=math.radians(30.0))


#: A smaller one still, for the exact floor's set (t* 26).
TINY = dataclasses.replace(QuadrotorParameters(), beta=0.7, Ts=0.03, tilt_max=math.radians(30.0))


@pytest.fixture(scope="module")
def design():  # noqa: ANN201 - Design3D
    return compute_design_3d(SMALL)


@pytest.fixture(scope="module")
def exact_floor_design():  # noqa: ANN201 - Design3D
    return compute_design_3d(TINY, floor="exact")


def _random_states(rng: np.random.Generator, count: int) -> np.ndarray:
    """Design states over a wide range (angles as large as 0.6, w in [-0.9, 2])."""
    scale = np.array([5, 0.6, 5, 5, 5, 0.6, 5, 5, 5, 1, 5, 5], dtype=float)
    z = rng.uniform(-1.0, 1.0, (count, 12)) * scale
    z[:, 9] = rng.uniform(-0.9, 2.0, count)
    return z


# -- the model's equations ------------------------------------------------------------------


def test_planar_block_is_the_planar_design_model_bit_for_bit() -> None:
    p = QuadrotorParameters()
    A = design_system_3d(p)
    assert np.array_equal(A[:8, :8], design_system(p))
    assert not np.any(A[:8, 8:]) and not np.any(A[8:, :8])  # no coupling in the dynamics
    F, G = plant_closed_loop_3d(p)
    F2, G2 = plant_closed_loop(p)
    assert np.array_equal(F[:8, :8], F2) and np.array_equal(G[:8, :2], G2)


def test_vertical_loop_is_eq18_with_no_drag_and_its_zoh() -> None:
    p = QuadrotorParameters()
    F, G = plant_closed_loop_3d(p)
    vert = [9, 10, 11]
    # v_z''' + k3 v_z'' + k2 v_z' + k1 v_z = k1 v_zr: the characteristic polynomial and the DC gain.
    np.testing.assert_allclose(np.poly(F[np.ix_(vert, vert)]), [1.0, p.k3, p.k2, p.k1], rtol=1e-9)
    dc = -np.linalg.solve(F[np.ix_(vert, vert)], G[vert, 2])
    np.testing.assert_allclose(dc, [1.0, 0.0, 0.0], atol=1e-12)
    Ad, Bd = zoh_discretise(F, G, p.Ts)
    A = design_system_3d(p)
    np.testing.assert_allclose(A[np.ix_([8, 9, 10], [8, 9, 10])], Ad[np.ix_(vert, vert)], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(A[[8, 9, 10], 11], Bd[vert, 2], rtol=1e-12, atol=1e-15)
    assert A[11, 11] == p.decay_factor


def test_nominal_vertical_reference_gives_the_papers_error_poles() -> None:
    """k1 v_zr = r3 closes the altitude loop with the poles -kp and Eq. (18)'s cubic."""
    p = QuadrotorParameters()
    F, G = plant_closed_loop_3d(p)
    closed = F + np.outer(G[:, 2], reference_state_gains_3d(p)[2]) / p.k1
    idx = [S_ALTITUDE, 9, 10, 11]
    poles = np.sort_complex(np.linalg.eigvals(closed[np.ix_(idx, idx)]))
    expected = np.sort_complex(np.concatenate([[-p.k_p], np.roots([1.0, p.k3, p.k2, p.k1])]))
    np.testing.assert_allclose(poles, expected, rtol=1e-9)
    # The vertical block does not see the horizontal one.
    assert not np.any(closed[np.ix_(idx, range(8))])


def test_climb_is_tracked_without_error_ungoverned(design) -> None:  # noqa: ANN001
    flight = fly_design_3d(design, SpiralReference(0.0, 0.0, 1.0, ramp_s=0.5), 6.0, governed=False)
    assert abs(flight.altitude_error[-1]) < 1e-3
    np.testing.assert_allclose(flight.states[-1, 9], 1.0, rtol=1e-3)  # v_z at the climb rate


def test_translation_is_the_rigid_bodys_at_any_tilt_and_collective() -> None:
    """v' = c R e3 - g e3 - D v with c = |mu| and the angles of attitude_3d, exactly."""
    p = QuadrotorParameters()
    rng = np.random.default_rng(3)
    z = _random_states(rng, 200)
    s, v = plant_state_3d(z)
    F, G = plant_closed_loop_3d(p)
    model = s @ F.T + v @ G.T
    theta, phi = attitude_3d(p, z)
    c = np.linalg.norm(virtual_acceleration(p, z), axis=-1)
    D = np.diag([p.d_x, p.d_y, 0.0])
    for k in range(z.shape[0]):
        vel = s[k, [2, 5, 9]]
        rigid = c[k] * euler_rotation(phi[k], theta[k], 0.0)[:, 2] - [0.0, 0.0, p.g] - D @ vel
        np.testing.assert_allclose(model[k, [2, 5, 9]], rigid, rtol=1e-12, atol=1e-12)


def test_finite_differences_of_the_rigid_body_give_the_g_plus_az_coupling() -> None:
    """The horizontal acceleration a tilt gives is (g + a_z) theta: the rigid body's derivative
    at a level climb or descent, and the design model's mu_x at the pitch attitude_3d reads."""
    p = QuadrotorParameters()
    h = 1e-6
    for a_z in (-6.0, 0.0, 4.0):
        c = p.g + a_z  # level: the collective is the vertical thrust acceleration

        def acc_x(theta: float) -> float:
            return float(c * euler_rotation(0.0, theta, 0.0)[0, 2])

        derivative = (acc_x(h) - acc_x(-h)) / (2 * h)
        np.testing.assert_allclose(derivative, p.g + a_z, rtol=1e-8)
        # The model: mu_x = g theta_z at fixed mu_z; attitude_3d's pitch of small theta_z.
        z = np.zeros(12)
        z[9] = a_z / p.g
        z[1] = h
        pitch, _ = attitude_3d(p, z)
        np.testing.assert_allclose(p.g * h / float(pitch), p.g + a_z, rtol=1e-8)


def test_thrusts_at_level_attitude_are_the_planar_ones_plus_the_climb() -> None:
    p = QuadrotorParameters()
    rng = np.random.default_rng(5)
    z = _random_states(rng, 50)
    z[:, [1, 5]] = 0.0  # level: the planar collective m g (Eq. 10 with theta = phi = 0)
    z2 = z[:, :8]
    s2 = np.zeros((50, 8))
    s2[:, [2, 3, 4, 5, 6, 7]] = z2[:, [0, 1, 2, 4, 5, 6]]
    planar = rotor_thrusts(p, s2, z2[:, [3, 7]])
    climb = p.m * p.g * z[:, 9:10] / 4.0  # every rotor carries a quarter of m a_z
    np.testing.assert_allclose(rotor_thrusts_3d(p, z), planar + climb, rtol=1e-12, atol=1e-12)


def test_band_polynomials_are_their_definition() -> None:
    p = dataclasses.replace(SMALL, thrust_margin=0.2)
    z = _random_states(np.random.default_rng(7), 100)
    w, S = thrust_split(p)
    lo, hi = design_thrust_bounds(p)
    collective2 = (w * p.m) ** 2 * np.sum(virtual_acceleration(p, z) ** 2, axis=-1)[:, None]
    shares = z @ S.T
    expected = np.hstack([collective2 - (hi - shares) ** 2, (lo - shares) ** 2 - collective2])
    np.testing.assert_allclose(thrust_band_polynomials(p, "exact")(z), expected, rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(thrust_band_polynomials(p)(z), expected[:, :4], rtol=1e-10, atol=1e-9)


@pytest.mark.parametrize("floor", ["linear", "exact"])
def test_rows_are_sound_and_the_thrust_band_exact(floor: str) -> None:
    """Every z meeting the rows is inside the envelope (the thrusts inside the design band);
    every z with its thrusts in the band meets the ceiling rows, and with the exact floor the
    floor rows too ('+' and 'x' layouts, no yaw torque); outside the band a thrust row fails."""
    for layout in ("plus", "x"):
        p = dataclasses.replace(SMALL, layout=layout, thrust_margin=0.1)
        z = _random_states(np.random.default_rng(11), 20000)
        H, h = linear_constraint_rows_3d(p, floor)
        band = thrust_band_polynomials(p, floor)(z)
        rows_ok = np.all(z @ H.T <= h, axis=1) & np.all(band <= 0.0, axis=1)
        assert rows_ok.sum() > 300  # enough samples inside to mean something
        assert np.all(envelope_excess_3d(p, z[rows_ok]) <= 1e-9)
        T = rotor_thrusts_3d(p, z)
        lo, hi = design_thrust_bounds(p)
        assert np.all((T[rows_ok] >= lo - 1e-9) & (T[rows_ok] <= hi + 1e-9))  # the margin kept
        floor_rows, floor_h = H[-8:][0::2], h[-8:][0::2]  # per rotor: floor, ceiling (linear)
        ceiling_rows, ceiling_h = H[-8:][1::2], h[-8:][1::2]
        under = np.all(T <= hi - 1e-9, axis=1)
        assert np.all(z[under] @ ceiling_rows.T <= ceiling_h + 1e-9) and np.all(band[under, :4] <= 1e-9)
        over = np.any(T > hi + 1e-9, axis=1)
        assert over.sum() > 100
        assert np.all(np.any(z[over] @ ceiling_rows.T > ceiling_h, axis=1) | np.any(band[over, :4] > 0.0, axis=1))
        below = np.any(T < lo - 1e-9, axis=1)
        assert below.sum() > 100
        assert np.all(np.any(z[below] @ floor_rows.T > floor_h, axis=1) | np.any(band[below, 4:] > 0.0, axis=1))
        if floor == "exact":  # the floor gives nothing away (its linear row needs the angle rows)
            above = np.all(T >= lo + 1e-9, axis=1) & np.all(z @ H[:-8].T <= h[:-8], axis=1)
            assert np.all(z[above] @ floor_rows.T <= floor_h + 1e-9) and np.all(band[above, 4:] <= 1e-9)


def test_the_linear_floor_gives_away_what_the_exact_one_keeps() -> None:
    """20 deg of pitch at a quarter g of collective and a full pitch torque: inside the band,
    refused by the linear floor (mu_z < |mu|), admitted by the exact one."""
    p = SMALL
    w, S = thrust_split(p)
    z = np.zeros(12)
    z[9] = 0.25 / math.cos(math.radians(20.0)) - 1.0  # |mu| = g / 4
    z[1] = math.tan(math.radians(20.0)) * (1.0 + z[9])
    mu = np.linalg.norm(virtual_acceleration(p, z))
    z[2] = (-0.99 * w[1] * p.m * mu - S[1, 1] * z[1]) / S[1, 2]  # rotor 2's thrust near 0
    T = rotor_thrusts_3d(p, z)
    assert 0.0 < T[1] < 0.02 * w[1] * p.m * mu and T.max() < p.T_max
    H_lin, h_lin = linear_constraint_rows_3d(p, "linear")
    H_ex, h_ex = linear_constraint_rows_3d(p, "exact")
    assert np.any(H_lin @ z > h_lin)
    assert np.all(H_ex @ z <= h_ex) and np.all(thrust_band_polynomials(p, "exact")(z) <= 0.0)


@pytest.mark.parametrize("which", ["design", "exact_floor_design"])
def test_states_in_the_set_keep_every_rotor_within_limits_along_their_trajectory(which, request) -> None:  # noqa: ANN001
    """Brute force: points on rays out to the set's boundary, flown 400 samples on the model."""
    design = request.getfixturevalue(which)
    p = design.params
    governor = design.reference_governor(backend="numpy")
    rng = np.random.default_rng(13)
    scale = np.maximum(np.abs(design.box_lower[:12]), np.abs(design.box_upper[:12]))
    directions = rng.normal(size=(400, 12)) * scale
    lo, hi = np.zeros(400), np.ones(400)
    assert not np.any(governor.is_admissible(directions))  # the box's scale is outside
    for _ in range(30):  # bisection on each ray for the boundary
        mid = 0.5 * (lo + hi)
        inside = governor.is_admissible(directions * mid[:, None])
        lo, hi = np.where(inside, mid, lo), np.where(inside, hi, mid)
    z = directions * (lo * rng.uniform(0.5, 1.0, 400))[:, None]
    assert np.all(governor.is_admissible(z))
    A = design.Z1.dynamics
    worst = np.full(400, -np.inf)
    for _ in range(400):
        excess = envelope_excess_3d(p, z)
        assert np.all(excess <= 1e-7), float(excess.max())
        worst = np.maximum(worst, excess)
        z = z @ A.T
    assert np.max(worst) > -0.02  # the points reach the envelope: the test can fail


# -- the sets and the flights ----------------------------------------------------------------


def test_sets_are_bounded_and_hold_hover(design) -> None:  # noqa: ANN001
    assert design.Z.reference_index == REFERENCE_INDEX_3D
    assert design.Z.basis.size == 42  # lon x lon, lat x lat and vertical x vertical blocks
    assert np.all(np.isfinite(design.box_lower[:12])) and np.all(np.isfinite(design.box_upper[:12]))
    assert design.Z1.t_star > 0 and design.Z.t_star >= design.Z1.t_star
    governor = design.reference_governor(backend="numpy")
    assert governor.is_admissible(np.zeros(12))
    summary = design.summary()
    assert summary["dimension"] == 3 and summary["Z"]["rows"] == design.Z.H.shape[0]


@pytest.mark.parametrize(
    "reference",
    [SpiralReference(1.8, 1.5, 1.0), SpiralReference(1.8, 1.2, -3.0)],
    ids=["helix", "dive"],
)
def test_governed_flights_keep_the_envelope_and_ungoverned_break_it(design, reference) -> None:  # noqa: ANN001
    governed = fly_design_3d(design, reference, 4.0)
    assert governed.violations == 0 and governed.inadmissible_steps == 0
    assert governed.kappa.min() < 1.0  # the governor had work to do
    ungoverned = fly_design_3d(design, reference, 4.0, governed=False)
    assert ungoverned.violations > 0
    # thrusts recomputed from the logged states
    z = design_state_3d(governed.states, governed.references)
    T = rotor_thrusts_3d(design.params, z)
    assert T.min() >= -1e-9 and T.max() <= design.params.T_max + 1e-9


def test_bad_input_is_refused() -> None:
    with pytest.raises(ConfigError, match="a13 = a23 = a33 = 0"):
        thrust_split(dataclasses.replace(QuadrotorParameters(), A_aero=((0.0, 0.0, 0.1), (0.0,) * 3, (0.0,) * 3)))
    with pytest.raises(ConfigError, match="ramp_s"):
        SpiralReference(1.0, 1.0, 1.0, ramp_s=-1.0)
    with pytest.raises(ConfigError, match="climb_rate"):
        SpiralReference(1.0, 1.0, float("nan"))
    with pytest.raises(ConfigError, match="lifting"):
        compute_design_3d(SMALL, lifting="cubic")
    with pytest.raises(ConfigError, match="floor must be one of linear, exact"):
        design_envelope_3d(SMALL, floor="quadratic", cache=False)
    with pytest.raises(ConfigError, match="12 entries"):
        design_state_3d(np.zeros(8), np.zeros(2))


def test_a_planar_reference_or_a_bad_duration_is_refused(design) -> None:  # noqa: ANN001
    from refgov.quadrotor.trajectories import Circle

    with pytest.raises(ConfigError, match="three columns"):
        fly_design_3d(design, Circle(radius=1.0, rate=1.0), 1.0)
    with pytest.raises(ConfigError, match="duration"):
        fly_design_3d(design, SpiralReference(1.0, 1.0, 1.0), -1.0)


def test_spiral_derivatives_are_exact() -> None:
    ref = SpiralReference(1.3, 0.9, -2.0, ramp_s=0.7, altitude=5.0)
    t = np.linspace(0.1, 3.0, 9)
    h = 1e-4
    for order in range(4):
        lower = ref.flat(t - h).derivative(order)
        upper = ref.flat(t + h).derivative(order)
        np.testing.assert_allclose((upper - lower) / (2 * h), ref.flat(t).derivative(order + 1),
                                   rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(ref.flat(0.0).pos, [1.3, 0.0, 5.0], atol=1e-15)


def test_nominal_reference_is_the_planar_one_on_the_horizontal_axes() -> None:
    from refgov.quadrotor.control import nominal_reference
    from refgov.quadrotor.design_3d import nominal_reference_3d

    p = QuadrotorParameters()
    ref = SpiralReference(1.4, 0.8, 0.5, ramp_s=0.3)
    t = np.linspace(0.0, 2.0, 7)
    flat = ref.flat(t)
    s = np.random.default_rng(17).normal(size=(7, 12))
    planar = type(flat)(*(a[..., :2] for a in flat.as_array()))
    v = nominal_reference_3d(p, s, flat)
    np.testing.assert_allclose(v[:, :2], nominal_reference(p, s[:, :8], planar), rtol=1e-12, atol=1e-12)


def test_cache_round_trip_and_a_corrupt_file_recomputed(design, tmp_path, monkeypatch) -> None:  # noqa: ANN001
    import refgov.quadrotor.design_3d_sets as sets

    calls = []
    monkeypatch.setattr(sets, "compute_design_3d", lambda *a, **k: calls.append(1) or design)
    first = design_envelope_3d(SMALL, cache=tmp_path)
    again = design_envelope_3d(SMALL, cache=tmp_path)
    assert len(calls) == 1 and not first.from_cache and again.from_cache
    assert again.Z.digest() == design.Z.digest() and again.Z1.digest() == design.Z1.digest()
    np.testing.assert_array_equal(again.box_upper, design.box_upper)
    (entry,) = tmp_path.glob("design-3d-*.npz")
    entry.write_bytes(b"not a zip")
    assert not design_envelope_3d(SMALL, cache=tmp_path).from_cache and len(calls) == 2


def test_the_papers_start_up_finds_an_admissible_3d_reference(design) -> None:  # noqa: ANN001
    """min ||v - v_nom|| over admissible v (the governor's initialise) with three references."""
    from refgov.quadrotor.design_3d import nominal_reference_3d
    from refgov.quadrotor.flat_output import FlatOutput

    p = design.params
    governor = design.reference_governor(backend="numpy")
    state_index = [i for i in range(12) if i not in REFERENCE_INDEX_3D]
    flat = SpiralReference(0.0, 0.0, -8.0).flat(0.0)  # a dive the floor cannot follow at once
    s = np.zeros(12)
    v_nom = nominal_reference_3d(p, s, FlatOutput(*flat.as_array()))
    x = design_state_3d(s, np.zeros(3))[state_index]
    assert not governor.is_admissible(governor.compose(x, v_nom))
    v = governor.initialise(x, v_nom)
    assert governor.is_admissible(governor.compose(x, v))
    assert v[2] < 0.0 and np.linalg.norm(v - v_nom) < np.linalg.norm(v_nom)  # it dives, less
