"""The compiled flight loops fly the same flights as the Python reference (issue 13, item 3)."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("numba")

from refgov.flight import _compiled_kernels as _kernels
from refgov.flight import compiled as fast  # noqa: E402
from refgov.base.errors import ConfigError  # noqa: E402
from refgov.flight.plants import make_plant  # noqa: E402
from refgov.flight.plants.nonlinear import InnerLoop, NonlinearPlant  # noqa: E402
from refgov.quadrotor.governor import EnvelopeGovernor  # noqa: E402
from refgov.flight.policies import envelope_governor
from refgov.quadrotor.model import MONOMIALS  # noqa: E402
from refgov.quadrotor.parameters import QuadrotorParameters  # noqa: E402
from refgov.jobs.runs import scenario_wind  # noqa: E402
from refgov.quadrotor.scenarios import get_scenario  # noqa: E402
from refgov.flight.simulation import simulate  # noqa: E402

P = QuadrotorParameters()
#: The compiled design loop repeats the Python loop's arithmetic (the same BLAS products, the same
#: governor kernel): issue 13's bound, well above what is measured (bit for bit here).
SAME_FLIGHT_ATOL = 1e-12


def _fields(result) -> dict[str, np.ndarray]:  # noqa: ANN001
    return {"s": result.s, "v": result.v, "v_nom": result.v_nom, "kappa": result.kappa,
            "thrusts": result.thrusts, "s_end": result.s_end}


def _python_and_compiled(scenario: str, duration: float, governor, wind_spec: str | None,  # noqa: ANN001
                         plant: str = "design", **options):  # noqa: ANN003, ANN202
    sc = get_scenario(scenario)
    traj, s0 = sc.trajectory(), sc.initial_state(P)
    wind = scenario_wind(wind_spec, 3, duration, P)
    if governor is not None:
        governor.governor.reset_cache()
    reference = simulate(P, traj, s0, duration, governor, plant=make_plant(plant, P, wind=wind, **options))
    inadmissible = governor.inadmissible_steps if governor is not None else 0
    if governor is not None:
        governor.governor.reset_cache()
    flown = (fast.fly_design if plant == "design" else fast.fly_nonlinear)(
        P, traj, s0, duration, governor, wind=wind)
    if governor is not None:
        assert governor.inadmissible_steps == inadmissible
    return reference, flown


@pytest.mark.parametrize("governed", [True, False])
@pytest.mark.parametrize("wind", [None, "dryden:0.8", "steps:1.0"])
def test_compiled_design_loop_is_the_python_loop(default_design, governed: bool, wind: str | None) -> None:  # noqa: ANN001
    """States, references, kappa and thrusts agree to 1e-12 on paper-c (governor active 100 %)."""
    governor = EnvelopeGovernor(default_design) if governed else None
    reference, flown = _python_and_compiled("paper-c", 20.0, governor, wind)
    for name, expected in _fields(reference).items():
        np.testing.assert_allclose(_fields(flown)[name], expected, rtol=0.0, atol=SAME_FLIGHT_ATOL,
                                   err_msg=name)
    assert flown.plant == reference.plant == "design" and flown.governor == reference.governor
    # the record is the design plant's own: the same states and thrusts between samples
    frac = np.arange(1, 11) / 11
    for a, b in zip(flown.record.intersample(frac), reference.record.intersample(frac)):
        np.testing.assert_allclose(a, b, rtol=0.0, atol=SAME_FLIGHT_ATOL)
    np.testing.assert_array_equal(flown.wind, reference.wind)
    if governed:
        assert np.any(reference.kappa < 1.0)  # the governor did work in these flights
    if wind is not None and governed:
        assert governor.inadmissible_steps > 0  # the wind pushed the state out: decisions flip there


@pytest.mark.parametrize("plant", ["design", "nonlinear"])
def test_compiled_loops_step_the_c_export(default_design, plant: str) -> None:  # noqa: ANN001
    """With a ``backend="c"`` governor the loops call the float64 export's ``refgov_step``
    through its pointer: the flight is the Python loop's with the same C governor (in Dryden
    wind, 1e-12), and, in still air, the numba kernel's flight (the export reproduces the Python
    governor to round-off), to 1e-12. In the windy flight the nominal set is left (inadmissible
    steps, the fallback's discontinuity), so two implementations that differ by 1e-16 in one
    step may part by 1e-5 later: only the same C step is compared there."""
    c_governor = envelope_governor(default_design, backend="c")
    assert c_governor.c_governor is not None and c_governor.c_governor.precision == "float64"
    options = {"inner_rate_hz": 1000.0} if plant == "nonlinear" else {}
    reference, flown = _python_and_compiled("paper-c", 6.0, c_governor, "dryden:0.5", plant, **options)
    tol = SAME_FLIGHT_ATOL if plant == "design" else 1e-6  # RK4 against solve_ivp
    for name, expected in _fields(reference).items():
        np.testing.assert_allclose(_fields(flown)[name], expected, rtol=0.0, atol=tol, err_msg=name)
    assert c_governor.inadmissible_steps > 0  # the windy flight did leave the set
    sc = get_scenario("paper-c")
    fly = fast.fly_design if plant == "design" else fast.fly_nonlinear
    still_c = fly(P, sc.trajectory(), sc.initial_state(P), 6.0, c_governor)
    numba_flight = fly(P, sc.trajectory(), sc.initial_state(P), 6.0, EnvelopeGovernor(default_design))
    for name, expected in _fields(numba_flight).items():
        np.testing.assert_allclose(_fields(still_c)[name], expected, rtol=0.0, atol=SAME_FLIGHT_ATOL,
                                   err_msg=name)
    assert np.any(flown.kappa < 1.0)  # the governor did work
    with pytest.raises(ConfigError, match="float64 only"):
        fast.fly_design(P, sc.trajectory(), sc.initial_state(P), 1.0,
                        envelope_governor(default_design, backend="c-float32"))


def test_rigid_body_rhs_is_the_plant_rhs() -> None:
    """The compiled right-hand side is NonlinearPlant.rhs, at random states, thrusts and winds."""
    p = P.replace(A_aero=((0.01, -0.02, 0.03), (0.02, 0.01, -0.01), (0.0, 0.01, 0.02)),
                  B_aero=((0.003, 0.001, 0.0), (-0.001, 0.002, 0.0), (0.0, 0.0, 0.001)))
    plant = NonlinearPlant(p)
    rng = np.random.default_rng(3)
    body = np.array([p.m, p.g, p.d_x, p.d_y, p.J_xx, p.J_yy, p.J_zz])
    M = np.ascontiguousarray(plant._M)
    out, R = np.empty(12), np.empty((3, 3))
    for _ in range(200):
        X = rng.normal(0.0, 0.5, 12)
        T = rng.uniform(0.0, p.T_max, 4)
        w = rng.normal(0.0, 2.0, 2)
        _kernels.rigid_body_rhs(X, M @ T, w[0], w[1], body, p.A, p.B, R, out)
        np.testing.assert_allclose(out, plant.rhs(X, T, (w[0], w[1])), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("thrust_law", ["tilt-compensated", "eq10"])
@pytest.mark.parametrize("rate_feedback", ["body", "euler"])
def test_inner_wrench_is_the_inner_loop(thrust_law: str, rate_feedback: str) -> None:
    """The compiled inner loop (the wrench polynomial's coefficients passed in) is InnerLoop.wrench."""
    loop = InnerLoop(P, thrust_law=thrust_law, rate_feedback=rate_feedback, z_ref=0.3, k_z=7.0)
    settings = np.array([1.0 if thrust_law == "eq10" else 0.0, 1.0 if rate_feedback == "euler" else 0.0,
                         loop.z_ref, loop.k_z, loop.k_vz, loop.k_psi, loop.k_r])
    body = np.array([P.m, P.g, P.d_x, P.d_y, P.J_xx, P.J_yy, P.J_zz])
    rng = np.random.default_rng(4)
    out, R, z = np.empty(4), np.empty((3, 3)), np.empty(8)
    for _ in range(200):
        X = rng.normal(0.0, 0.4, 12)
        v = rng.normal(0.0, 2.0, 2)
        _kernels.inner_wrench(X, v, np.ascontiguousarray(loop._wrench), MONOMIALS.astype(np.int64),
                              settings, body, R, z, out)
        np.testing.assert_allclose(out, loop.wrench(X, v), rtol=1e-12, atol=1e-12)


#: Agreement of the fixed-step RK4 flight with the solve_ivp flight, in state (issue 13's bound).
RK4_STATE_ATOL = 1e-6


@pytest.mark.parametrize(("duration", "wind"), [(20.0, None), (3.0, "dryden:0.5")])
def test_rk4_nonlinear_flight_agrees_with_solve_ivp(default_design, duration: float,  # noqa: ANN001
                                                    wind: str | None) -> None:
    """Governed paper-c on the 1 kHz inner loop, the whole flight in still air and its first 3 s
    (the largest excursions) in Dryden wind: 1e-6 in state, and the same summary."""
    governor = EnvelopeGovernor(default_design)
    reference, flown = _python_and_compiled("paper-c", duration, governor, wind, plant="nonlinear",
                                            inner_rate_hz=1000)
    np.testing.assert_allclose(flown.native_states, reference.native_states, rtol=0.0, atol=RK4_STATE_ATOL)
    np.testing.assert_allclose(flown.s_end, reference.s_end, rtol=0.0, atol=RK4_STATE_ATOL)
    np.testing.assert_allclose(flown.kappa, reference.kappa, rtol=0.0, atol=RK4_STATE_ATOL)
    np.testing.assert_allclose(flown.thrusts, reference.thrusts, rtol=0.0, atol=RK4_STATE_ATOL)
    np.testing.assert_allclose(flown.applied_thrusts, reference.applied_thrusts, rtol=0.0, atol=RK4_STATE_ATOL)
    frac = np.arange(1, 11) / 11
    (s_f, T_f), (s_r, T_r) = flown.record.intersample(frac), reference.record.intersample(frac)
    np.testing.assert_allclose(s_f, s_r, rtol=0.0, atol=RK4_STATE_ATOL)
    np.testing.assert_allclose(T_f, T_r, rtol=0.0, atol=RK4_STATE_ATOL)
    assert np.max(reference.constraint_violation()) > 0.0  # a flight where the mismatch shows
    a, b = flown.summary_metrics(), reference.summary_metrics()
    for key, value in b.items():
        if key in ("wall_seconds", "rg_step_us_median"):
            continue
        if isinstance(value, float):
            assert a[key] == pytest.approx(value, rel=1e-6, abs=1e-6), key
        else:
            assert a[key] == value, key


def test_ungoverned_rk4_flight_and_the_integrators_order() -> None:
    """Ungoverned too; halving the step changes the state by far less than the bound (4th order)."""
    sc = get_scenario("paper-b")
    traj, s0 = sc.trajectory(), sc.initial_state(P)
    reference = simulate(P, traj, s0, 2.0, None, plant=make_plant("nonlinear", P, inner_rate_hz=1000))
    coarse = fast.fly_nonlinear(P, traj, s0, 2.0, None, step_s=1e-3)
    fine = fast.fly_nonlinear(P, traj, s0, 2.0, None, step_s=0.25e-3)
    np.testing.assert_allclose(fine.native_states, reference.native_states, rtol=0.0, atol=RK4_STATE_ATOL)
    change = np.max(np.abs(coarse.native_states - fine.native_states))
    assert 0.0 < change < 1e-3 * RK4_STATE_ATOL


def test_compiled_loops_refuse_bad_input(default_design) -> None:  # noqa: ANN001
    traj = get_scenario("paper-a").trajectory()
    with pytest.raises(ConfigError, match="duration"):
        fast.fly_design(P, traj, np.zeros(8), 0.001)
    with pytest.raises(ConfigError, match="s0"):
        fast.fly_design(P, traj, np.zeros(7), 1.0)
    with pytest.raises(ConfigError, match="inner_rate_hz"):
        fast.fly_nonlinear(P, traj, np.zeros(8), 1.0, inner_rate_hz=150.0)
    with pytest.raises(ConfigError, match="step_s"):
        fast.fly_nonlinear(P, traj, np.zeros(8), 1.0, step_s=0.3e-3)
    with pytest.raises(ConfigError, match="numba"):
        fast.fly_design(P, traj, np.zeros(8), 1.0, envelope_governor(default_design, backend="numpy"))
    flown = fast.fly_nonlinear(P, traj, np.zeros(8), 0.1)
    with pytest.raises(ConfigError, match="dense output"):
        flown.intersample(5)
    assert math.isfinite(flown.max_intersample_violation())


def test_cached_loops_are_keyed_on_the_governor_kernel() -> None:
    """The loops compile the governor's step in; their disk cache stamp covers its source too."""
    for dispatcher in (_kernels.design_loop, _kernels.nonlinear_loop):
        stamp = dispatcher._cache._cache_file._source_stamp
        assert isinstance(stamp, tuple) and len(stamp) == 2 and len(stamp[1]) == 64
