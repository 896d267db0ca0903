"""RotorPy as an independent plant: its '+' vehicle is Eq. (33), the paper's drag is added, and
governed paper-b/paper-c flights match thrusts and angles recomputed from its states."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from plants_helpers import PARAMS, expected_thrusts, fly_short, rotorpy_native12

from refgov.base.constants import VIOLATION_TOL
from refgov.base.errors import ConfigError
from refgov.quadrotor.thrust import envelope_violation, mixing_matrix

pytest.importorskip("rotorpy")

from refgov.flight.plants import rotorpy_plant  # noqa: E402
from refgov.flight.plants.rotorpy_plant import DEFAULT_K_ETA, make_rotorpy_vehicle  # noqa: E402


def test_plus_vehicle_reproduces_eq_33() -> None:
    veh = make_rotorpy_vehicle(PARAMS)
    M = mixing_matrix(PARAMS)
    l, rho = PARAMS.l, PARAMS.rho
    # Eq. (33) written out: tau1 = l (T1 - T3), tau2 = l (T4 - T2), tau3 = rho (T1 - T2 + T3 - T4).
    np.testing.assert_allclose(
        M, [[1, 1, 1, 1], [l, 0, -l, 0], [0, -l, 0, l], [rho, -rho, rho, -rho]], rtol=0, atol=1e-15
    )
    np.testing.assert_allclose(veh.f_to_TM, M, rtol=1e-12, atol=1e-15)
    rng = np.random.default_rng(6)
    for T in rng.uniform(0.0, PARAMS.T_max, (5, 4)):
        F, Mom = veh.compute_body_wrench(np.zeros(3), np.sqrt(T / DEFAULT_K_ETA), np.zeros(3))
        np.testing.assert_allclose(F, [0.0, 0.0, T.sum()], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(Mom, (M @ T)[1:], rtol=1e-12, atol=1e-12)
    # Saturation at [0, T_max] per rotor.
    assert veh.rotor_speed_min == 0.0
    assert DEFAULT_K_ETA * veh.rotor_speed_max**2 == pytest.approx(PARAMS.T_max, rel=1e-12)


def test_the_subclass_adds_the_papers_anisotropic_drag_only() -> None:
    veh = make_rotorpy_vehicle(PARAMS)
    vb = np.array([1.0, -2.0, 0.5])
    speeds = np.full(4, np.sqrt(PARAMS.hover_thrust / DEFAULT_K_ETA))
    F, Mom = veh.compute_body_wrench(np.array([0.1, -0.2, 0.3]), speeds, vb)
    drag = -PARAMS.m * np.array([PARAMS.d_x * vb[0], PARAMS.d_y * vb[1], 0.0])
    np.testing.assert_allclose(F, drag + [0.0, 0.0, 4 * PARAMS.hover_thrust], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(Mom, 0.0, atol=1e-15)  # A = B = 0, balanced rotors, no RotorPy aero


def test_missing_rotorpy_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(rotorpy_plant, "_VEHICLE_CLASS", None)
    monkeypatch.setitem(sys.modules, "rotorpy.vehicles.multirotor", None)
    with pytest.raises(ConfigError, match=r"pip install refgov\[rotorpy\]"):
        rotorpy_plant.make_rotorpy_vehicle(PARAMS)


def test_no_torch_and_no_dryden_winds_are_imported() -> None:
    assert "rotorpy.wind.dryden_winds" not in sys.modules
    assert "torch" not in sys.modules


@pytest.fixture(scope="module")
def rotorpy_flights(default_design):  # noqa: ANN001, ANN201
    return {sc: fly_short("rotorpy", sc, default_design) for sc in ("paper-b", "paper-c")}


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["paper-b", "paper-c"])
def test_governed_flight_outputs_match_recomputed_thrusts_and_angles(rotorpy_flights, scenario) -> None:  # noqa: ANN001
    r = rotorpy_flights[scenario]
    N17 = r.native_states
    assert r.plant == "rotorpy" and N17.shape == (r.samples, 17)
    X = rotorpy_native12(N17)
    np.testing.assert_allclose(r.s, X[:, [0, 1, 3, 7, 10, 4, 6, 9]], rtol=0, atol=1e-12)
    T = expected_thrusts(PARAMS, X, r.v)
    np.testing.assert_allclose(r.thrusts, T, rtol=1e-9, atol=1e-9)
    # Applied: the thrusts of RotorPy's motor states (first-order lag behind the clipped command).
    np.testing.assert_allclose(r.applied_thrusts, DEFAULT_K_ETA * N17[:, 13:17] ** 2, rtol=1e-12, atol=1e-12)
    assert np.all(r.applied_thrusts >= 0.0) and np.all(r.applied_thrusts <= PARAMS.T_max * (1 + 1e-12))
    viol = envelope_violation(PARAMS, T, X[:, 7], X[:, 6])
    m = r.summary_metrics()
    assert m["plant"] == "rotorpy"
    assert m["min_rotor_thrust_N"] == pytest.approx(T.min(), abs=1e-9)
    assert m["max_rotor_thrust_N"] == pytest.approx(T.max(), abs=1e-9)
    assert m["max_abs_pitch_deg"] == pytest.approx(np.degrees(np.abs(X[:, 7]).max()), abs=1e-9)
    assert m["max_abs_roll_deg"] == pytest.approx(np.degrees(np.abs(X[:, 6]).max()), abs=1e-9)
    assert m["violations"] == int(np.count_nonzero(viol > VIOLATION_TOL))
    # Inter-sample: from the 1 ms inner steps.
    assert m["max_intersample_violation"] is not None
    # Measured: thrusts inside [0.35, 2.64] N; tilt overshoot 0.49 deg (paper-b), 1.7 deg (paper-c),
    # larger than on the rigid-body plant because of RotorPy's 5 ms motor lag.
    assert T.min() > 0.3 and T.max() < 2.7
    assert m["max_thrust_violation_N"] == 0.0 and m["max_angle_violation_deg"] < 2.0
