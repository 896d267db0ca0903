"""The ``stop`` scenario: the reference stream fails mid-flight and the governed drone comes to rest.

Checked from the logged flight, never from the run's own counters alone: kappa is 0 from the
failure on, the reference decays by exactly ``v+ = beta v``, the envelope holds and every pair
stays in O_inf,Z, the drone is at rest at the end, the stop metrics are what their definition
says, and the NumPy and numba governors fly the same flight.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from refgov.cli import main
from refgov.quadrotor.config import ScenarioOverrides
from refgov.base.constants import VIOLATION_TOL
from refgov.base.errors import ConfigError
from refgov.core.governors import PolynomialReferenceGovernor
from refgov.core.governors.polynomial import numba_available
from refgov.flight.metrics import ACTIVE_KAPPA_TOL, STOP_SPEED_MPS, stop_metrics
from refgov.flight.policies import envelope_governor
from refgov.quadrotor.model import design_state
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import envelope_violation, rotor_thrusts
from refgov.io.results import TIMESERIES_COLUMNS, read_csv, write_csv
from refgov.jobs.runs import run_scenario, timeseries_table, write_run
from refgov.quadrotor.scenarios import PAPER_RADIUS, STOP_FAILURE_TIME, STOP_RATE, get_scenario
from refgov.flight.simulation import simulate
from refgov.quadrotor.trajectories import Circle, FailingReference

PARAMS = QuadrotorParameters()
#: From here to the failure the governor must be acting at every sample (the start-up is over), s.
WORKING_FROM_S = 4.0


@pytest.fixture(scope="module")
def stop_run(default_design):  # noqa: ANN001, ANN201
    return run_scenario("stop", PARAMS, design=default_design)


def _failure_index(result) -> int:  # noqa: ANN001
    return int(np.searchsorted(result.t, STOP_FAILURE_TIME, side="left"))


def _speed(result) -> np.ndarray:  # noqa: ANN001
    return np.hypot(result.s[:, 2], result.s[:, 5])


# ---------------------------------------------------------------------- the failing trajectory
def test_failing_reference_is_the_path_until_the_failure_then_nan() -> None:
    circle = Circle(1.8, 1.7, center=(0.5, -0.25))
    failing = FailingReference(circle, 8.0)
    assert failing.failure_time == 8.0 and failing.center == circle.center
    t = np.array([[0.0, 3.0, 7.99], [8.0, 8.01, 20.0]])
    ours, theirs = failing.flat(t).as_array(), circle.flat(t).as_array()
    assert ours.shape == theirs.shape == (5, 2, 3, 2)
    np.testing.assert_array_equal(ours[:, 0], theirs[:, 0])  # before: unchanged, bit for bit
    assert np.all(np.isnan(ours[:, 1]))  # at and after fail_at: position and every derivative
    assert np.isnan(failing.flat(8.0).pos).all() and np.isfinite(failing.flat(7.999).d4).all()


@pytest.mark.parametrize("fail_at", [0.0, -1.0, math.nan, math.inf, "8"])
def test_failing_reference_refuses_a_bad_failure_time(fail_at) -> None:  # noqa: ANN001
    with pytest.raises(ConfigError, match="fail_at"):
        FailingReference(Circle(1.8, 1.0), fail_at)


def test_failing_reference_needs_a_trajectory() -> None:
    with pytest.raises(ConfigError, match="flat"):
        FailingReference(object(), 1.0)  # type: ignore[arg-type]


def test_a_reference_that_is_not_finite_at_the_start_is_refused() -> None:
    class Broken:
        def flat(self, t):  # noqa: ANN001, ANN202
            return FailingReference(Circle(1.8, 1.0), 1.0).flat(np.asarray(t) + 1.0)

    with pytest.raises(ConfigError, match="t = 0"):
        simulate(PARAMS, Broken(), np.zeros(8), 1.0)


# ---------------------------------------------------------------------- the stop metrics
def _straight_flight(t: np.ndarray, speed: np.ndarray, heading: float, failure_time: float | None):
    """A synthetic flight along one heading with the given speeds (m/s) at the samples t (s)."""
    distance = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t))])
    s = np.zeros((t.size, 8))
    s[:, 0], s[:, 1] = distance * math.cos(heading), distance * math.sin(heading)
    s[:, 2], s[:, 5] = speed * math.cos(heading), speed * math.sin(heading)
    trajectory = SimpleNamespace() if failure_time is None else SimpleNamespace(failure_time=failure_time)
    return SimpleNamespace(trajectory=trajectory, t=t, s=s, samples=t.size)


def test_stop_metrics_of_a_constant_deceleration() -> None:
    # u = u0 until t_f, then u0 - a (t - t_f) down to 0: rest once u < STOP_SPEED_MPS, i.e. at the
    # first sample after t_f + (u0 - STOP_SPEED_MPS) / a; the braking distance u0 D - a D^2 / 2.
    Ts, u0, a, t_f = 0.01, 3.0, 1.7, 8.0
    t = np.arange(1600) * Ts
    speed = np.where(t < t_f, u0, np.maximum(u0 - a * (t - t_f), 0.0))
    flight = _straight_flight(t, speed, 0.7, t_f)
    crossing = t_f + (u0 - STOP_SPEED_MPS) / a
    t_rest = t[t > crossing][0]
    expected_distance = u0 * (t_rest - t_f) - 0.5 * a * (t_rest - t_f) ** 2
    got = stop_metrics(flight)
    assert got["stop_time_s"] == pytest.approx(t_rest - t_f, rel=0, abs=1e-12)
    # piecewise linear speed: the trapezoid positions are exact on every sample
    assert got["stop_distance_m"] == pytest.approx(expected_distance, rel=1e-12, abs=1e-12)
    # a failure between two samples: the stop is timed from it, flown from the next sample
    later = stop_metrics(_straight_flight(t, speed, 0.7, t_f - 0.004))
    assert later["stop_time_s"] == pytest.approx(t_rest - (t_f - 0.004), rel=0, abs=1e-12)
    assert later["stop_distance_m"] == pytest.approx(expected_distance, rel=1e-12, abs=1e-12)


def test_stop_metrics_ignore_a_speed_that_only_passes_through_zero() -> None:
    Ts, t_f = 0.01, 2.0
    t = np.arange(800) * Ts
    # 2 m/s, brakes through 0 to -1 m/s (turning round) by t = 5 s, then back to rest at t = 6 s
    velocity = np.interp(t, [0.0, t_f, 5.0, 6.0, 8.0], [2.0, 2.0, -1.0, 0.0, 0.0])
    flight = _straight_flight(t, np.abs(velocity), 0.0, t_f)
    flight.s[:, 2] = velocity
    flight.s[:, 0] = np.concatenate([[0.0], np.cumsum(0.5 * (velocity[1:] + velocity[:-1]) * Ts)])
    got = stop_metrics(flight)
    t_rest = t[(t > 5.0) & (np.abs(velocity) < STOP_SPEED_MPS)][0]
    assert got["stop_time_s"] == pytest.approx(t_rest - t_f, rel=0, abs=1e-12)
    k_f, k_r = int(round(t_f / Ts)), int(round(t_rest / Ts))
    forward, back = flight.s[k_f:k_r + 1, 0].max() - flight.s[k_f, 0], flight.s[k_f:k_r + 1, 0].max() - flight.s[k_r, 0]
    assert got["stop_distance_m"] == pytest.approx(forward + back, rel=1e-12)  # a path length


def test_stop_metrics_are_none_without_a_failure_or_a_rest() -> None:
    t = np.arange(500) * 0.01
    none = {"stop_time_s": None, "stop_distance_m": None}
    assert stop_metrics(_straight_flight(t, np.full(t.size, 1.0), 0.0, None)) == none
    assert stop_metrics(_straight_flight(t, np.full(t.size, 1.0), 0.0, 2.0)) == none  # never rests
    assert stop_metrics(_straight_flight(t, np.zeros(t.size), 0.0, 5.0)) == none  # fails after the end
    assert stop_metrics(_straight_flight(t, np.zeros(t.size), 0.0, 1.0)) == {
        "stop_time_s": 0.0, "stop_distance_m": 0.0}  # already at rest when it fails


# ---------------------------------------------------------------------- the governed flight
def test_the_governor_is_working_at_the_tilt_limit_when_the_stream_fails(stop_run) -> None:  # noqa: ANN001
    r = stop_run.result
    k_f = _failure_index(r)
    assert r.t[k_f] == STOP_FAILURE_TIME  # the failure is on a sample
    working = (r.t >= WORKING_FROM_S) & (r.t < STOP_FAILURE_TIME)
    assert np.all(r.kappa[working] < 1.0 - ACTIVE_KAPPA_TOL)
    angle = np.degrees(np.maximum(np.abs(r.s[:, 3]), np.abs(r.s[:, 6])))
    assert np.max(angle[(r.t >= STOP_FAILURE_TIME - 0.5) & (r.t < STOP_FAILURE_TIME)]) == pytest.approx(
        math.degrees(PARAMS.theta_max), abs=1e-6)
    spec = get_scenario("stop")
    assert isinstance(spec.trajectory(), FailingReference)
    assert spec.trajectory().trajectory == Circle(PAPER_RADIUS, STOP_RATE)
    assert f"{STOP_RATE:g} rad/s" in spec.description and f"t = {STOP_FAILURE_TIME:g} s" in spec.description


def test_after_the_failure_kappa_is_zero_and_the_reference_decays_by_beta(stop_run) -> None:  # noqa: ANN001
    r = stop_run.result
    k_f = _failure_index(r)
    assert np.all(np.isfinite(r.v_nom[:k_f])) and np.all(np.isnan(r.v_nom[k_f:]))
    assert np.all(np.isnan(r.ref[k_f:])) and np.all(np.isfinite(r.ref[:k_f]))
    np.testing.assert_array_equal(r.kappa[k_f:], 0.0)
    # exactly v(k) = beta v(k-1): the very floating-point product
    np.testing.assert_array_equal(r.v[k_f:], PARAMS.decay_factor * r.v[k_f - 1:-1])
    assert np.all(np.isfinite(r.v)) and np.linalg.norm(r.v[k_f - 1]) > 1.0


def test_the_drone_comes_to_rest_inside_the_envelope(stop_run, default_design) -> None:  # noqa: ANN001
    r = stop_run.result
    excess = envelope_violation(PARAMS, rotor_thrusts(PARAMS, r.s, r.v), r.s[:, 3], r.s[:, 6])
    assert np.all(excess <= VIOLATION_TOL)
    assert stop_run.summary["violations"] == 0 and stop_run.summary["inadmissible_steps"] == 0
    governor = PolynomialReferenceGovernor.from_set(default_design.Z)
    assert np.all(governor.is_admissible(design_state(r.s, r.v)))  # every pair in O_inf,Z
    speed = _speed(r)
    assert speed[_failure_index(r) - 1] > 2.0  # it was flying fast ...
    assert speed[-1] < 1e-3 and np.linalg.norm(r.v[-1]) < 1e-3  # ... and is at rest at the end


def test_stop_metrics_of_the_flight(stop_run) -> None:  # noqa: ANN001
    r, summary = stop_run.result, stop_run.summary
    k_f = _failure_index(r)
    speed = _speed(r)
    # brute force: the first sample after the failure from which the speed stays below the threshold
    k_r = next(k for k in range(k_f, r.samples) if all(speed[j] < STOP_SPEED_MPS for j in range(k, r.samples)))
    assert speed[k_r - 1] >= STOP_SPEED_MPS
    assert summary["stop_time_s"] == pytest.approx(r.t[k_r] - STOP_FAILURE_TIME, rel=0, abs=1e-12)
    chords = sum(math.dist(r.s[j, :2], r.s[j + 1, :2]) for j in range(k_f, k_r))
    assert summary["stop_distance_m"] == pytest.approx(chords, rel=1e-12)
    # the sampled path length is the flown one: the exact dense output (10 points per interval)
    _, dense = r.intersample(10)
    points = np.concatenate([np.concatenate([r.s[j:j + 1, :2], dense[j, :, :2]]) for j in range(k_f, k_r)]
                            + [r.s[k_r:k_r + 1, :2]])
    flown = float(np.sum(np.hypot(*np.diff(points, axis=0).T)))
    assert summary["stop_distance_m"] == pytest.approx(flown, rel=1e-4)
    assert summary["stop_distance_m"] >= math.dist(r.s[k_f, :2], r.s[k_r, :2])


def test_the_ungoverned_twin_holds_its_last_reference_and_flies_on(stop_run) -> None:  # noqa: ANN001
    u = stop_run.ungoverned
    k_f = _failure_index(u)
    assert np.all(np.isnan(u.v_nom[k_f:]))
    np.testing.assert_array_equal(u.v[k_f:], np.broadcast_to(u.v[k_f - 1], u.v[k_f:].shape))
    np.testing.assert_array_equal(u.v[:k_f], u.v_nom[:k_f])
    np.testing.assert_array_equal(u.kappa, 1.0)
    m = u.summary_metrics()
    assert m["stop_time_s"] is None and m["stop_distance_m"] is None
    assert m["governor_active_fraction"] == 0.0
    # the held velocity reference is flown: at the end the drone moves at it, in a straight line
    np.testing.assert_allclose(u.s[-1, [2, 5]], u.v[k_f - 1], rtol=1e-6, atol=1e-6)
    assert m["final_mean_speed_mps"] > 1.0 and m["rms_tracking_error_last_5s_m"] is None
    # over the whole flight: the samples before the failure, where the reference existed
    k = np.arange(u.samples) < k_f
    err = np.hypot(u.s[k, 0] - u.ref[k, 0], u.s[k, 1] - u.ref[k, 1])
    assert m["rms_tracking_error_m"] == pytest.approx(np.sqrt(np.mean(err**2)), rel=1e-12)


needs_numba = pytest.mark.skipif(not numba_available(), reason="numba (refgov[fast]) not installed")


@needs_numba
@pytest.mark.parametrize("method", ["exact", "bisection"])
def test_numpy_and_numba_governors_fly_the_same_stop(default_design, method: str) -> None:  # noqa: ANN001
    spec = get_scenario("stop")
    flights = {
        backend: simulate(PARAMS, spec.trajectory(), spec.initial_state(PARAMS), spec.duration,
                          envelope_governor(default_design, kappa_method=method, backend=backend))
        for backend in ("numpy", "numba")
    }
    a, b = flights["numpy"], flights["numba"]
    # The NumPy step's products go through BLAS, whose kernel (OPENBLAS_CORETYPE) moves their
    # last bits; kappa, a root of a quadratic, magnifies them by 1 / |q'(kappa)| near a tangency
    # (measured: 1.3e-12 between the Haswell kernel's flight and the numba loops'; 0 under the
    # default kernel of an AVX-512 machine). The flights agree far below any physical scale.
    for name in ("s", "v", "kappa"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-10, err_msg=name)
    k_f = _failure_index(a)
    assert np.all(a.kappa[k_f:] == 0.0) and np.all(b.kappa[k_f:] == 0.0)
    sa, sb = stop_metrics(a), stop_metrics(b)
    assert sa["stop_time_s"] == sb["stop_time_s"]
    assert sa["stop_distance_m"] == pytest.approx(sb["stop_distance_m"], rel=1e-12)


# ---------------------------------------------------------------------- the files
def test_the_timeseries_records_the_failed_reference_as_nan(stop_run, tmp_path: Path) -> None:  # noqa: ANN001
    table = np.array([[0.0, 1.5, np.nan], [np.nan, -np.inf, 2.0e-12]])
    write_csv(tmp_path / "nan.csv", ["a", "b", "c"], table)
    back = read_csv(tmp_path / "nan.csv")
    np.testing.assert_array_equal(np.column_stack([back["a"], back["b"], back["c"]]), table)

    write_run(stop_run, tmp_path / "stop", figures=False)
    text = (tmp_path / "stop" / "timeseries.csv").read_text(encoding="utf-8")
    assert ",nan," in text
    columns = read_csv(tmp_path / "stop" / "timeseries.csv")
    assert tuple(columns) == TIMESERIES_COLUMNS
    r = stop_run.result
    k_f = _failure_index(r)
    np.testing.assert_array_equal(np.isnan(columns["v_lon_nom"]), np.arange(r.samples) >= k_f)
    np.testing.assert_array_equal(np.isnan(columns["x_c"]), np.arange(r.samples) >= k_f)
    np.testing.assert_allclose(np.column_stack(list(columns.values())), timeseries_table(r), rtol=1e-9, atol=1e-12)
    summary = json.loads((tmp_path / "stop" / "summary.json").read_text(encoding="utf-8"))
    assert summary["stop_time_s"] == stop_run.summary["stop_time_s"] > 0.0
    assert summary["stop_distance_m"] == stop_run.summary["stop_distance_m"] > 0.0
    assert summary["rms_tracking_error_last_5s_m"] is None  # no reference left in the last 5 s
    assert summary["rms_tracking_error_m"] > 0.0  # before the failure there was one


def test_simulate_stop_from_the_command_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", "stop", "--out", str(tmp_path / "g"), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["scenario"] == "stop" and summary["violations"] == 0 and summary["stop_time_s"] > 0.0
    assert main(["simulate", "stop", "--no-governor", "--out", str(tmp_path / "u"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["stop_time_s"] is None
    figures = {"path.png", "constraints.png", "references.png"}
    assert {p.name for p in (tmp_path / "g" / "figures").iterdir()} == figures | {"kappa.png"}
    assert {p.name for p in (tmp_path / "u" / "figures").iterdir()} == figures  # no kappa to draw


def test_stop_on_the_nonlinear_plant_does_not_crash_and_stops(default_design) -> None:  # noqa: ANN001
    run = run_scenario("stop", PARAMS, design=default_design, plant="nonlinear",
                       overrides=ScenarioOverrides(duration=12.0))
    k_f = _failure_index(run.result)
    np.testing.assert_array_equal(run.result.kappa[k_f:], 0.0)
    np.testing.assert_array_equal(run.result.v[k_f:], PARAMS.decay_factor * run.result.v[k_f - 1:-1])
    assert run.summary["stop_time_s"] is not None and run.ungoverned.summary_metrics()["stop_time_s"] is None
