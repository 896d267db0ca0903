"""Flight metrics: the one place where a flight is judged and summarised.

Every report of a flight -- ``summary.json``, the plant comparison, the sweep table, the demo --
takes its numbers from :func:`flight_metrics`, so a name means the same thing everywhere:

- *angle*: ``max(|theta|, |phi|)``, the larger of pitch and roll (what the envelope limits);
- *tilt*: the true tilt of the thrust axis, ``acos(cos(theta) cos(phi))``;
- *excess*: the largest amount by which a sample exceeds the true envelope (negative inside:
  minus the margin left); *violation*: ``max(excess, 0)``; a sample *violates* when its
  violation exceeds :data:`refgov.base.constants.VIOLATION_TOL`;
- ``rms_tracking_error_m`` is the rms distance to the reference point over the whole flight;
  the other tracking metrics (``rms_tracking_error_final_window_m``, ``final_*``) are over the
  final window (:data:`FINAL_WINDOW_S` seconds in ``summary.json``:
  ``rms_tracking_error_last_5s_m``); ``final_mean_radius_m`` is None unless the path is a circle;
- units: :func:`flight_metrics` is SI (angles in rad, ``_rad``), ``summary.json`` and the tables
  print angles in degrees (``_deg``); every name ends with its unit;
- *intervention*: a sample at which the applied reference differs from the nominal one by more
  than :data:`INTERVENTION_TOL_MPS` (samples without a finite nominal reference are left out);
- *stop*: after the reference stream fails (a trajectory's ``failure_time``), the time and
  distance until the drone is at rest, ``|(v_x, v_y)| <`` :data:`STOP_SPEED_MPS` for the rest of
  the flight (:func:`stop_metrics`).

Violations are always measured against the true envelope ``0 <= T_i <= T_max``, ``|theta| <=
theta_max``, ``|phi| <= phi_max`` and, when given, ``tilt <= tilt_max``, never against the design
margins; :func:`envelope_limits` states the limits in force (the summary's ``limits``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from refgov.base.constants import VIOLATION_TOL
from refgov.base.errors import ConfigError
from refgov.quadrotor.thrust import envelope_excess, tilt_angle

if TYPE_CHECKING:
    from refgov.flight.simulation import SimulationResult

__all__ = [
    "ACTIVE_KAPPA_TOL",
    "INTERVENTION_TOL_MPS",
    "FINAL_WINDOW_S",
    "INTERSAMPLE_POINTS",
    "FLIGHT_SUMMARY_KEYS",
    "altitude_metrics",
    "STOP_SPEED_MPS",
    "envelope_limits",
    "final_window_metrics",
    "flight_metrics",
    "intersample_fractions",
    "stop_metrics",
    "summary_metrics",
]

#: A sample counts as governed when ``kappa < 1 - ACTIVE_KAPPA_TOL``.
ACTIVE_KAPPA_TOL: float = 1e-9
#: A sample is an intervention when ``|v - v_nom| > INTERVENTION_TOL_MPS``, m/s.
INTERVENTION_TOL_MPS: float = 1e-9
#: Length of the final window of the tracking metrics, s.
FINAL_WINDOW_S: float = 5.0
#: Points per hold interval at which the envelope is checked between samples.
INTERSAMPLE_POINTS: int = 10
#: The drone is at rest when its horizontal speed is below this, m/s (:func:`stop_metrics`).
STOP_SPEED_MPS: float = 0.05

#: The keys of ``summary.json`` that a flight determines (:func:`summary_metrics`), in order; the
#: contract's required subset is :data:`refgov.io.results.SUMMARY_KEYS`.
FLIGHT_SUMMARY_KEYS: tuple[str, ...] = (
    "scenario", "governor", "duration_s", "samples", "governor_active_fraction",
    "min_rotor_thrust_N", "max_rotor_thrust_N", "max_abs_pitch_deg", "max_abs_roll_deg",
    "violations", "max_thrust_violation_N", "max_angle_violation_deg", "rms_tracking_error_m",
    "rms_tracking_error_last_5s_m", "final_mean_radius_m",
    "wall_seconds", "rg_step_us_median", "plant", "max_intersample_violation",
    "final_mean_speed_mps", "final_angular_rate_rad_s", "max_tilt_deg", "wind", "max_wind_mps",
    "stop_time_s", "stop_distance_m", "limits",
)  # fmt: skip


def envelope_limits(params: Any) -> dict[str, Any]:
    """The true envelope a flight is judged against, as the summary's ``limits``.

    ``pitch_deg``, ``roll_deg`` (the pitch/roll box), ``tilt_deg`` (the tilt limit, None when
    none is given beyond the box) and ``thrust_N`` (the band ``[0, T_max]`` of each rotor). The
    degrees are rounded to 12 digits, so that 25 deg reads 25.0 after the trip through rad.
    """
    def deg(angle: float) -> float:
        return float(f"{math.degrees(angle):.12g}")

    return {
        "pitch_deg": deg(params.theta_max),
        "roll_deg": deg(params.phi_max),
        "tilt_deg": None if params.tilt_max is None else deg(params.tilt_max),
        "thrust_N": [0.0, float(params.T_max)],
    }


def _center(result: SimulationResult) -> np.ndarray:
    return np.asarray(getattr(result.trajectory, "center", (0.0, 0.0)), dtype=float)


def _is_circle(trajectory: Any) -> bool:
    """Whether the path is a circle (a failing stream's wrapped one counts): the paths with a radius."""
    from refgov.quadrotor.trajectories import Circle, RampedCircle

    inner = getattr(trajectory, "trajectory", trajectory)  # FailingReference wraps one
    return isinstance(inner, (Circle, RampedCircle))


def final_window_metrics(result: SimulationResult, window_s: float = FINAL_WINDOW_S) -> dict[str, float]:
    """Tracking over the final ``window_s`` seconds (the whole flight if shorter).

    Returns
    -------
    dict
        ``rms_tracking_error_final_window_m`` (rms distance to the reference point, over the
        samples of the window where the reference is finite; None when it failed before the
        window), ``final_mean_radius_m`` (mean distance to the circle's centre; None when the
        path is not a circle), ``final_mean_speed_mps`` (mean ``|(v_x, v_y)|``) and ``final_angular_rate_rad_s``
        (mean of ``(x v_y - y v_x) / (x^2 + y^2)`` about the centre).
    """
    n = max(1, min(result.samples, int(round(window_s / result.params.Ts))))
    s = result.s[-n:]
    ref = result.ref[-n:]
    center = _center(result)
    x, y = s[:, 0] - center[0], s[:, 1] - center[1]
    vx, vy = s[:, 2], s[:, 5]
    err = np.hypot(s[:, 0] - ref[:, 0], s[:, 1] - ref[:, 1])
    err = err[np.isfinite(err)]  # a failed reference stream (NaN) has no tracking error
    r2 = np.maximum(x**2 + y**2, 1e-12)
    return {
        "rms_tracking_error_final_window_m": float(np.sqrt(np.mean(err**2))) if err.size else None,
        "final_mean_radius_m": float(np.mean(np.hypot(x, y))) if _is_circle(result.trajectory) else None,
        "final_mean_speed_mps": float(np.mean(np.hypot(vx, vy))),
        "final_angular_rate_rad_s": float(np.mean((x * vy - y * vx) / r2)),
    }


def intersample_fractions(n_sub: int) -> np.ndarray:
    """The fractions ``j / (n_sub + 1)``, ``j = 1, ..., n_sub``, of ``Ts`` at which a flight is
    checked between samples (with the samples, a uniform grid of step ``Ts / (n_sub + 1)``).

    Raises
    ------
    ConfigError
        When ``n_sub`` is not a positive integer.
    """
    if isinstance(n_sub, bool) or not isinstance(n_sub, (int, np.integer)) or n_sub < 1:
        raise ConfigError(f"'n_sub' must be a positive integer, got {n_sub!r}.")
    return np.arange(1, int(n_sub) + 1) / (int(n_sub) + 1)


def _intersample_excess(result: SimulationResult, points: int) -> float | None:
    """Largest envelope excess strictly between samples, or None without output there.

    When the plant's record brings its own ``intersample_excess`` (the compiled campaign flights,
    :mod:`refgov.flight.compiled`), that gives the maximum: the same number to round-off, in one
    pass, without the dense states and thrusts (N, points, ...) that judging them here would
    build, which took most of a compiled design flight's row. Otherwise the dense output (or the
    plant's inner steps) is judged with :func:`envelope_excess`, the readable reference.
    """
    fused = result.record.intersample_excess
    if fused is not None:
        return float(fused(intersample_fractions(points)))
    if result.has_intersample:
        _, states = result.intersample(points)
        thrusts = result.intersample_thrusts(points)
        return float(np.max(envelope_excess(result.params, thrusts, states[..., 3], states[..., 6])))
    substeps = result.record.substeps
    if substeps is None or substeps[0].shape[0] == 0:
        return None
    states, thrusts = substeps
    return float(np.max(envelope_excess(result.params, thrusts, states[:, 3], states[:, 6])))


def stop_metrics(result: SimulationResult) -> dict[str, float | None]:
    """How the drone stops after its reference stream fails.

    The failure is the trajectory's ``failure_time`` (s; :class:`refgov.quadrotor.trajectories.FailingReference`),
    first seen by the governor at the first sample ``t_f >= failure_time``. The drone is *at rest*
    from the first sample ``t_r >= t_f`` after which its speed ``|(v_x, v_y)|`` stays below
    :data:`STOP_SPEED_MPS` until the end of the flight (a speed that only passes through zero,
    turning round, is not rest).

    Returns
    -------
    dict
        ``stop_time_s = t_r - failure_time`` (s) and ``stop_distance_m``, the length of the
        sampled path flown from ``t_f`` to ``t_r`` (m). Both None when the trajectory has no
        ``failure_time`` or it is not within the flight; both None when the drone is still moving
        at the last sample (it never came to rest).
    """
    none: dict[str, float | None] = {"stop_time_s": None, "stop_distance_m": None}
    failure_time = getattr(result.trajectory, "failure_time", None)
    if failure_time is None:
        return none
    first = int(np.searchsorted(result.t, float(failure_time), side="left"))
    if first >= result.samples:
        return none
    speed = np.hypot(result.s[first:, 2], result.s[first:, 5])
    moving = np.flatnonzero(~(speed < STOP_SPEED_MPS))
    rest = 0 if moving.size == 0 else int(moving[-1]) + 1
    if rest >= speed.size:
        return none
    path = result.s[first : first + rest + 1, :2]
    return {
        "stop_time_s": float(result.t[first + rest] - float(failure_time)),
        "stop_distance_m": float(np.sum(np.hypot(*np.diff(path, axis=0).T))),
    }


def _envelope_maxima(params: Any, T: np.ndarray, theta: np.ndarray, phi: np.ndarray) -> dict[str, Any]:
    """The maxima over a flight's samples that :func:`flight_metrics` reports, each reduced once.

    The same numbers, bit for bit, as reducing :func:`envelope_excess` and its parts sample by
    sample: a correctly rounded ``x - c`` or ``c - x`` is monotone in ``x``, so ``max(T - T_max) =
    max(T) - T_max``, ``min(T_max - T) = T_max - max(T)``, ``max(-T) = -min(T)``, and a maximum of
    maxima is the maximum. The per-sample excess is formed only to count the violating samples
    when some part of it exceeds :data:`VIOLATION_TOL` (or is NaN, where ``np.max`` is NaN too).
    """
    t_min, t_max = float(np.min(T)), float(np.max(T))
    abs_theta, abs_phi = float(np.max(np.abs(theta))), float(np.max(np.abs(phi)))
    tilt = tilt_angle(theta, phi)
    max_tilt = float(np.max(tilt))
    out: dict[str, Any] = {
        "T_min": t_min, "T_max": t_max, "abs_theta": abs_theta, "abs_phi": abs_phi, "tilt": max_tilt,
        "neg_T": -t_min, "T_over": t_max - params.T_max, "T_margin": params.T_max - t_max,
        "theta_over": abs_theta - params.theta_max, "phi_over": abs_phi - params.phi_max,
        "tilt_over": -np.inf if params.tilt_max is None else max_tilt - params.tilt_max,
    }
    parts = [out["neg_T"], out["T_over"], out["theta_over"], out["phi_over"]]
    if params.tilt_max is not None:
        parts.append(out["tilt_over"])
    excess = float(np.max(parts))  # NaN when any part is (as np.max over the samples)
    out["excess"] = excess
    out["violations"] = 0
    if not excess <= VIOLATION_TOL:  # some sample may violate: count them as envelope_excess does
        per_sample = envelope_excess(params, T, theta, phi)
        out["violations"] = int(np.count_nonzero(np.maximum(per_sample, 0.0) > VIOLATION_TOL))
    return out


def flight_metrics(
    result: SimulationResult,
    *,
    window_s: float = FINAL_WINDOW_S,
    intersample_points: int = INTERSAMPLE_POINTS,
) -> dict[str, Any]:
    """Every metric of one flight, in SI units (angles in rad), as plain Python values.

    Keys: ``duration_s, samples, governor_active_fraction, min_rotor_thrust_N,
    max_rotor_thrust_N, max_abs_pitch_rad, max_abs_roll_rad, max_angle_rad, max_tilt_rad,
    violations, max_excess, max_thrust_violation_N, max_angle_violation_rad,
    max_intersample_violation, max_intersample_excess, saturated_samples,
    rms_tracking_error_m, rms_tracking_error_final_window_m, final_mean_radius_m,
    final_mean_speed_mps, final_angular_rate_rad_s,
    wall_seconds, rg_step_us_median, rg_step_us_p99, rg_step_us_max, stop_time_s,
    stop_distance_m, worst_thrust_margin_N, worst_angle_margin_rad, intervention_rate,
    mean_reference_change_mps`` (module docstring for the meanings; :func:`stop_metrics` for
    the stop).

    - ``max_thrust_violation_N``: how far a rotor thrust left ``[0, T_max]`` (0 inside), N;
      ``max_angle_violation_rad``: how far ``|theta|`` or ``|phi|`` passed its limit, rad.
      (``max_excess`` and the ``max_intersample_*`` values take the larger of N and rad, as
      :func:`refgov.quadrotor.thrust.envelope_excess` does: a sign, not a size.)
    - Thrust metrics use :attr:`SimulationResult.thrusts` (what the inner loop commanded).
    - ``max_intersample_*`` come from ``intersample_points`` points per interval (dense output),
      or the plant's inner steps; None when the plant reports nothing between samples.
    - ``worst_thrust_margin_N``: ``min(T_i, T_max - T_i)`` over samples and rotors (negative:
      the worst violation); ``worst_angle_margin_rad``: ``min(theta_max - |theta|, phi_max - |phi|)``.
    - ``intervention_rate``: the share of samples (with a finite ``v_nom``) at which the policy
      changed the reference, ``|v - v_nom| > INTERVENTION_TOL_MPS``; ``mean_reference_change_mps``:
      the mean ``|v - v_nom|`` over the same samples (None when there are none).
    - ``saturated_samples``: samples at which a commanded rotor thrust was outside ``[0, T_max]``
      on a plant that clips (one that reports applied thrusts); 0 on the design plant.
    - ``rg_step_us_median``: median time of the policy's ``step`` calls (sample 0, the reset,
      excluded), microseconds; None when no time was recorded. ``rg_step_us_p99``, ``rg_step_us_max``:
      the 99th percentile and the worst (wall clock: they include the machine's preemptions).

    Parameters
    ----------
    result : SimulationResult
        The flight.
    window_s : float, default ``FINAL_WINDOW_S``
        Length of the final window the ``final_*`` metrics average over, s.
    intersample_points : int, default ``INTERSAMPLE_POINTS``
        Points per sample interval at which the envelope is checked between samples.
    """
    p = result.params
    T = np.asarray(result.thrusts, dtype=float)
    theta, phi = result.angles  # the thrust axis's (the state's theta, phi on the planar plants)
    theta, phi = np.asarray(theta, dtype=float), np.asarray(phi, dtype=float)
    env = _envelope_maxima(p, T, theta, phi)
    thrust_excess = float(max(0.0, env["neg_T"], env["T_over"]))
    angle_excess = float(max(0.0, env["theta_over"], env["phi_over"], env["tilt_over"]))
    saturated = 0
    if result.applied_thrusts is not None:
        outside = (T < -VIOLATION_TOL) | (T > p.T_max + VIOLATION_TOL)
        saturated = int(np.count_nonzero(np.any(outside, axis=1)))
    steps = result.step_seconds[1:] if result.samples > 1 else result.step_seconds
    steps = steps[np.isfinite(steps)]
    err = np.hypot(result.s[:, 0] - result.ref[:, 0], result.s[:, 1] - result.ref[:, 1])
    err = err[np.isfinite(err)]  # a failed reference stream (NaN) has no tracking error
    inter = _intersample_excess(result, intersample_points)
    change = np.hypot(*(np.asarray(result.v, dtype=float) - np.asarray(result.v_nom, dtype=float)).T)
    change = change[np.isfinite(change)]
    out: dict[str, Any] = {
        "duration_s": float(result.duration),
        "samples": result.samples,
        "governor_active_fraction": float(np.mean(result.kappa < 1.0 - ACTIVE_KAPPA_TOL)),
        "min_rotor_thrust_N": env["T_min"],
        "max_rotor_thrust_N": env["T_max"],
        "max_abs_pitch_rad": env["abs_theta"],
        "max_abs_roll_rad": env["abs_phi"],
        "max_angle_rad": float(max(env["abs_theta"], env["abs_phi"])),
        "max_tilt_rad": env["tilt"],
        "violations": env["violations"],
        "max_excess": env["excess"],
        "max_thrust_violation_N": thrust_excess,
        "max_angle_violation_rad": angle_excess,
        "max_intersample_violation": None if inter is None else max(inter, 0.0),
        "max_intersample_excess": inter,
        "saturated_samples": saturated,
        "rms_tracking_error_m": float(np.sqrt(np.mean(err**2))) if err.size else None,
        "wall_seconds": float(result.wall_seconds),
        "rg_step_us_median": float(np.median(steps) * 1e6) if steps.size else None,
        "rg_step_us_p99": float(np.percentile(steps, 99.0) * 1e6) if steps.size else None,
        "rg_step_us_max": float(np.max(steps) * 1e6) if steps.size else None,
        "worst_thrust_margin_N": float(min(env["T_min"], env["T_margin"])),
        "worst_angle_margin_rad": float(min(p.theta_max - env["abs_theta"], p.phi_max - env["abs_phi"])),
        "intervention_rate": float(np.mean(change > INTERVENTION_TOL_MPS)) if change.size else None,
        "mean_reference_change_mps": float(np.mean(change)) if change.size else None,
    }
    out.update(final_window_metrics(result, window_s))
    out.update(stop_metrics(result))
    return out


def summary_metrics(result: SimulationResult, flight: dict[str, Any] | None = None) -> dict[str, Any]:
    """The ``summary.json`` values a flight determines (keys :data:`FLIGHT_SUMMARY_KEYS`, in order).

    Angles in degrees there (``max_abs_pitch_deg``, ``max_abs_roll_deg``, ``max_tilt_deg``,
    ``max_angle_violation_deg``); ``rms_tracking_error_last_5s_m`` is the final window's
    (:data:`FINAL_WINDOW_S`); everything else as in :func:`flight_metrics`. ``flight`` is ``flight_metrics(result)`` when
    the caller already has it (with the default window and points), so it is not computed twice.
    """
    m = flight_metrics(result) if flight is None else flight
    out = {
        "scenario": result.scenario,
        "governor": result.governor,
        "duration_s": m["duration_s"],
        "samples": m["samples"],
        "governor_active_fraction": m["governor_active_fraction"],
        "min_rotor_thrust_N": m["min_rotor_thrust_N"],
        "max_rotor_thrust_N": m["max_rotor_thrust_N"],
        "max_abs_pitch_deg": math.degrees(m["max_abs_pitch_rad"]),
        "max_abs_roll_deg": math.degrees(m["max_abs_roll_rad"]),
        "violations": m["violations"],
        "max_thrust_violation_N": m["max_thrust_violation_N"],
        "max_angle_violation_deg": math.degrees(m["max_angle_violation_rad"]),
        "rms_tracking_error_m": m["rms_tracking_error_m"],
        "rms_tracking_error_last_5s_m": m["rms_tracking_error_final_window_m"],
        "final_mean_radius_m": m["final_mean_radius_m"],
        "wall_seconds": m["wall_seconds"],
        "rg_step_us_median": m["rg_step_us_median"],
        "plant": result.plant,
        "max_intersample_violation": m["max_intersample_violation"],
        "final_mean_speed_mps": m["final_mean_speed_mps"],
        "final_angular_rate_rad_s": m["final_angular_rate_rad_s"],
        "max_tilt_deg": math.degrees(m["max_tilt_rad"]),
        "wind": result.record.wind_spec,
        "max_wind_mps": float(result.record.max_wind_mps),
        "stop_time_s": m["stop_time_s"],
        "stop_distance_m": m["stop_distance_m"],
        "limits": envelope_limits(result.params),
    }
    out.update(altitude_metrics(result))
    return out


def altitude_metrics(result: SimulationResult) -> dict[str, Any]:
    """``max_altitude_error_m`` and ``rms_altitude_error_m`` of a flight with a vertical reference.

    ``|z - z_c|`` at the samples, m (its largest value and its root mean square), from
    :attr:`~refgov.flight.simulation.SimulationResult.altitude` and ``vertical``; ``{}`` for a
    planar flight (the keys are absent from its summary, which stays as it was).
    """
    if result.vertical is None or result.altitude is None:
        return {}
    err = np.abs(result.altitude[:, 0] - result.vertical[:, 0])
    return {"max_altitude_error_m": float(np.max(err)), "rms_altitude_error_m": float(np.sqrt(np.mean(err**2)))}
