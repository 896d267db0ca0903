"""The tilt limit: the parameter, the inscribed polygon (its soundness proof checked), the judging
and a governed flight that keeps the true tilt.

The proof (refgov.quadrotor.thrust.tilt_constraint_rows): ``cos(theta) cos(phi) >= cos(r)`` with
``r = sqrt(theta^2 + phi^2) < pi/2``, so the disc of radius ``t`` lies in the true tilt set, and a
polygon inscribed in the disc lies in the disc.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from refgov.base.errors import ConfigError
from refgov.flight.metrics import envelope_limits, flight_metrics, summary_metrics
from refgov.flight.plants.design import DesignPlant
from refgov.flight.simulation import simulate
from refgov.quadrotor.design import design_envelope, linear_constraint_rows
from refgov.quadrotor.disturbance import DisturbanceSpec
from refgov.quadrotor.governor import EnvelopeGovernor
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.scenarios import get_scenario
from refgov.quadrotor.thrust import (
    TILT_POLYGON_SIDES,
    angle_constraint_rows,
    envelope_excess,
    tilt_angle,
    tilt_constraint_rows,
    tilt_polygon,
    torque_constraint_rows,
)

P = QuadrotorParameters()
#: Round-off in cos/acos of angles below pi/2.
ATOL = 1e-14


def test_product_of_cosines_is_at_least_the_cosine_of_the_radius_on_a_dense_grid() -> None:
    """The disc's step of the proof, on a 1201 x 1201 grid of |theta|, |phi| < 90 deg (r < pi/2)."""
    a = np.linspace(-math.pi / 2, math.pi / 2, 1201)[1:-1]
    theta, phi = np.meshgrid(a, a)
    r = np.hypot(theta, phi)
    inside = r < math.pi / 2
    gap = (np.cos(theta) * np.cos(phi) - np.cos(r))[inside]
    assert inside.sum() > 900_000
    assert gap.min() >= -ATOL  # never below, to round-off (atol 1e-14, rtol 0)
    # strictly above off the axes: the inequality is not an identity
    off_axes = inside & (np.abs(theta) > 0.1) & (np.abs(phi) > 0.1)
    assert (np.cos(theta) * np.cos(phi) - np.cos(r))[off_axes].min() > 1e-5  # theta^2 phi^2 / 6 at 0.1, 0.1


@pytest.mark.parametrize("t_deg", [5.0, 25.0, 45.0, 89.0])
def test_the_disc_boundary_lies_in_the_true_tilt_set_with_equality_on_the_axes(t_deg: float) -> None:
    t = math.radians(t_deg)
    ang = np.linspace(0.0, 2.0 * math.pi, 3601)
    theta, phi = t * np.cos(ang), t * np.sin(ang)
    tilt = tilt_angle(theta, phi)
    assert np.all(tilt <= t + ATOL)
    for th, ph in ((t, 0.0), (-t, 0.0), (0.0, t), (0.0, -t)):  # the disc touches the set there
        assert float(tilt_angle(th, ph)) == pytest.approx(t, rel=0.0, abs=ATOL)
    # on the diagonal the true set reaches further: acos(cos^2 a) = t at a > t / sqrt(2)
    a_true = math.acos(math.sqrt(math.cos(t)))
    assert a_true > t / math.sqrt(2.0)
    assert float(tilt_angle(a_true, a_true)) == pytest.approx(t, rel=0.0, abs=1e-12)


@pytest.mark.parametrize("sides", [4, 8, 16, 32])
def test_the_inscribed_polygon_lies_in_the_true_set_and_gives_away_one_minus_cos_pi_over_n(sides: int) -> None:
    t = math.radians(25.0)
    normals, offsets, vertices = tilt_polygon(t, sides)
    assert normals.shape == (sides, 2) and vertices.shape == (sides, 2)
    np.testing.assert_allclose(np.hypot(*vertices.T), t, rtol=1e-15, atol=0.0)  # on the circle
    np.testing.assert_allclose(np.hypot(*normals.T), 1.0, rtol=1e-15, atol=0.0)
    assert np.all(tilt_angle(vertices[:, 0], vertices[:, 1]) <= t + ATOL)  # the vertices: tilt <= t
    # every vertex meets every row, two of them with equality (the sides it joins)
    slack = offsets[None, :] - vertices @ normals.T
    assert slack.min() >= -1e-15
    assert np.all(np.sum(np.abs(slack) < 1e-15, axis=1) == 2)
    # the conservatism: the inradius is t cos(pi / N)
    np.testing.assert_allclose(offsets, t * math.cos(math.pi / sides), rtol=1e-15, atol=0.0)
    # points of the polygon (random convex combinations of its vertices) keep the tilt
    rng = np.random.default_rng(sides)
    w = rng.dirichlet(np.ones(sides), 5000)
    pts = w @ vertices
    assert np.all(tilt_angle(pts[:, 0], pts[:, 1]) <= t + ATOL)
    if sides % 4 == 0:  # vertices on the axes: pure pitch and pure roll reach the limit
        for axis in ((t, 0.0), (0.0, t), (-t, 0.0), (0.0, -t)):
            assert np.min(np.hypot(*(vertices - axis).T)) < 1e-15


def test_a_circumscribed_polygon_would_not_be_sound() -> None:
    """What the test above guards against: the polygon whose sides touch the circle reaches
    beyond the tilt at its corners."""
    t, n = math.radians(25.0), TILT_POLYGON_SIDES
    _, _, vertices = tilt_polygon(t / math.cos(math.pi / n), n)
    assert np.max(tilt_angle(vertices[:, 0], vertices[:, 1])) > t + 1e-4


def test_tilt_rows_over_the_design_state_and_none_without_a_limit() -> None:
    H, h = tilt_constraint_rows(P)
    assert H.shape == (0, 8) and h.shape == (0,)
    H1, h1 = linear_constraint_rows(P)  # unchanged without a tilt limit: the box and the torques
    Ha, ha = angle_constraint_rows(P)
    Ht, ht = torque_constraint_rows(P)
    np.testing.assert_array_equal(H1, np.vstack([Ha, Ht]))
    np.testing.assert_array_equal(h1, np.concatenate([ha, ht]))

    p = P.replace(tilt_max_deg=20.0, angle_margin_deg=1.0)
    H, h = tilt_constraint_rows(p)
    assert H.shape == (TILT_POLYGON_SIDES, 8)
    assert np.all(H[:, [0, 2, 3, 4, 6, 7]] == 0.0)  # only theta (z_1) and phi (z_5)
    np.testing.assert_allclose(h, math.radians(19.0) * math.cos(math.pi / TILT_POLYGON_SIDES),
                               rtol=1e-15, atol=0.0)  # the margin tightens the radius
    H1, _ = linear_constraint_rows(p)
    assert H1.shape[0] == 4 + TILT_POLYGON_SIDES + Ht.shape[0]


def test_parameter_in_toml_replace_and_degrees(tmp_path: Path) -> None:
    assert P.tilt_max is None and "tilt_max" not in P.to_dict()
    p = P.replace(tilt_max_deg=30.0)
    assert p.tilt_max == pytest.approx(math.radians(30.0), rel=1e-15)
    assert P.replace(tilt_max=0.5).tilt_max == 0.5
    assert P.replace(theta_max_deg=20.0).theta_max == pytest.approx(math.radians(20.0), rel=1e-15)
    assert p.fingerprint() != P.fingerprint()
    assert QuadrotorParameters.from_mapping(p.to_dict()) == p
    path = tmp_path / "q.toml"
    path.write_text(p.to_toml(), encoding="utf-8")
    assert QuadrotorParameters.from_toml(path) == p
    path.write_text("[quadrotor]\ntilt_max_deg = 28\n", encoding="utf-8")
    assert QuadrotorParameters.from_toml(path, table="quadrotor").tilt_max == pytest.approx(
        math.radians(28.0), rel=1e-15)
    assert p.replace(tilt_max=None).tilt_max is None  # back to no tilt limit


@pytest.mark.parametrize(("changes", "match"), [
    ({"tilt_max_deg": 0.0}, "tilt_max.*(0, 90)"),
    ({"tilt_max_deg": 90.0}, "tilt_max.*(0, 90)"),
    ({"tilt_max_deg": -5.0}, "tilt_max.*(0, 90)"),
    ({"tilt_max_deg": float("nan")}, "tilt_max_deg"),
    ({"tilt_max_deg": float("inf")}, "tilt_max_deg"),
    ({"tilt_max_deg": "steep"}, "tilt_max_deg"),
    ({"tilt_max_deg": True}, "tilt_max_deg"),
    ({"tilt_max": 0.3, "tilt_max_deg": 20.0}, "either 'tilt_max'"),
    ({"tilt_max_deg": 10.0, "angle_margin_deg": 10.0}, "angle_margin_deg.*every angle limit"),
])
def test_bad_tilt_limits_are_refused(changes: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        QuadrotorParameters.from_mapping(changes)
    with pytest.raises(ConfigError, match=match):
        P.replace(**changes)


def test_a_pitch_limit_alone_warns_that_roll_keeps_its_own() -> None:
    with pytest.warns(UserWarning, match=r"'theta_max_deg' limits pitch only: roll keeps its own limit "
                                         r"phi_max = 25 deg, so the tilt may reach 31.6\d* deg"):
        p = QuadrotorParameters.from_mapping({"theta_max_deg": 20.0})
    assert p.phi_max == P.phi_max
    assert math.degrees(p.corner_tilt) == pytest.approx(31.6, abs=0.05)
    with pytest.warns(UserWarning, match="'phi_max' limits roll only: pitch keeps"):
        QuadrotorParameters.from_mapping({"phi_max": 0.3})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        QuadrotorParameters.from_mapping({"theta_max_deg": 20.0, "phi_max_deg": 20.0})
        QuadrotorParameters.from_mapping({"theta_max_deg": 20.0, "tilt_max_deg": 20.0})
        QuadrotorParameters.from_mapping({"m": 0.7})


def test_envelope_excess_judges_the_true_tilt() -> None:
    p = P.replace(tilt_max_deg=25.0)
    a = math.radians(20.0)  # inside the box, tilt acos(cos^2 20 deg) = 28.0 deg
    T = np.full((1, 4), 1.5)
    box = float(envelope_excess(P, T, np.array([a]), np.array([a]))[0])
    assert box == pytest.approx(a - P.theta_max, rel=1e-12)  # the box alone: inside
    tilted = float(envelope_excess(p, T, np.array([a]), np.array([a]))[0])
    assert tilted == pytest.approx(math.acos(math.cos(a) ** 2) - p.tilt_max, rel=1e-12)
    assert tilted > 0.04


def test_envelope_limits_in_the_summary() -> None:
    assert envelope_limits(P) == {"pitch_deg": 25.0, "roll_deg": 25.0, "tilt_deg": None, "thrust_N": [0.0, 4.5]}
    assert envelope_limits(P.replace(tilt_max_deg=30.0, T_max=5.0))["tilt_deg"] == 30.0


@pytest.fixture(scope="module")
def tilt_flight(cache_dir: Path):  # noqa: ANN201
    p = P.replace(tilt_max_deg=25.0)
    design = design_envelope(p, cache=cache_dir)
    sc = get_scenario("paper-c")
    return simulate(p, sc.trajectory(), sc.initial_state(p), sc.duration, EnvelopeGovernor(design),
                    scenario="paper-c")


def test_paper_c_governed_keeps_the_true_tilt_on_every_sample(tilt_flight, default_design) -> None:  # noqa: ANN001
    r = tilt_flight
    limit = r.params.tilt_max
    tilt = tilt_angle(r.s[:, 3], r.s[:, 6])
    assert np.all(tilt <= limit + 1e-9)  # atol 1e-9 rad: the MOAS's feasibility tolerance
    assert math.degrees(tilt.max()) > 24.0  # and the limit is used (the polygon gives 0.48 deg away)
    m = flight_metrics(r)
    assert m["violations"] == 0
    s = summary_metrics(r, m)
    assert s["max_tilt_deg"] == pytest.approx(math.degrees(tilt.max()), rel=1e-12)
    assert s["limits"]["tilt_deg"] == pytest.approx(25.0, rel=1e-12)
    # the box-only design flies the same scenario far past 25 deg of tilt (at the box's corners)
    sc = get_scenario("paper-c")
    box = simulate(P, sc.trajectory(), sc.initial_state(P), sc.duration, EnvelopeGovernor(default_design))
    assert math.degrees(flight_metrics(box)["max_tilt_rad"]) > 30.0


def test_a_robust_design_keeps_the_tilt_in_wind(cache_dir: Path) -> None:
    from refgov.jobs.runs import scenario_wind

    p = P.replace(tilt_max_deg=25.0)
    design = design_envelope(p, disturbance=DisturbanceSpec(wind_max=(1.0, 1.0)), cache=cache_dir)
    sc = get_scenario("paper-c")
    wind = scenario_wind("sine:1.0,3.0", 3, sc.duration, p)
    r = simulate(p, sc.trajectory(), sc.initial_state(p), sc.duration, EnvelopeGovernor(design),
                 plant=DesignPlant(p, wind=wind))
    m = flight_metrics(r)
    assert m["violations"] == 0 and m["max_intersample_excess"] < 0.0
    assert m["max_tilt_rad"] <= p.tilt_max
