"""Flight metrics: the one place where a flight is judged and summarised.

Every report of a flight -- ``summary.json``, the plant comparison, the sweep table, the demo --
takes its numbers from :func:`flight_metrics`, so a name means the same thing everywhere:

- *angle*: ``max(|theta|, |phi|)``, the larger of pitch and roll (what the envelope limits);
- *tilt*: the true tilt of the thrust axis, ``acos(cos(theta) cos(phi))``;
- *excess*: the largest amount by which a sample exceeds the true envelope (negative inside:
  minus the margin left); *violation*: ``max(excess, 0)``; a sample *violates* when its
  violation exceeds :data:`refgov.constants.VIOLATION_TOL`;
- the tracking metrics are means over the final :data:`FINAL_WINDOW_S` seconds.

Violations are always measured against the true envelope ``0 <= T_i <= T_max``, ``|theta| <=
theta_max``, ``|phi| <= phi_max``, never against the design margins.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from refgov.constants import VIOLATION_TOL
from refgov.quadrotor.thrust import envelope_excess

if TYPE_CHECKING:
    from refgov.simulation import SimulationResult

__all__ = [
    "ACTIVE_KAPPA_TOL",
    "FINAL_WINDOW_S",
    "INTERSAMPLE_POINTS",
    "FLIGHT_SUMMARY_KEYS",
    "final_window_metrics",
    "flight_metrics",
    "summary_metrics",
]

#: A sample counts as governed when ``kappa < 1 - ACTIVE_KAPPA_TOL``.
ACTIVE_KAPPA_TOL: float = 1e-9
#: Length of the final window of the tracking metrics, s.
FINAL_WINDOW_S: float = 5.0
#: Points per hold interval at which the envelope is checked between samples.
INTERSAMPLE_POINTS: int = 10

#: The keys of ``summary.json`` that a flight determines (:func:`summary_metrics`), in order; the
#: contract's required subset is :data:`refgov.results.SUMMARY_KEYS`.
FLIGHT_SUMMARY_KEYS: tuple[str, ...] = (
    "scenario", "governor", "duration_s", "samples", "governor_active_fraction",
    "min_rotor_thrust_N", "max_rotor_thrust_N", "max_abs_pitch_deg", "max_abs_roll_deg",
    "violations", "max_violation", "rms_tracking_error_m", "final_mean_radius_m",
    "wall_seconds", "rg_step_us_median", "plant", "max_intersample_violation",
    "final_mean_speed_mps", "final_angular_rate_rad_s", "max_tilt_deg", "wind", "max_wind_mps",
)  # fmt: skip


def _center(result: SimulationResult) -> np.ndarray:
    return np.asarray(getattr(result.trajectory, "center", (0.0, 0.0)), dtype=float)


def final_window_metrics(result: SimulationResult, window_s: float = FINAL_WINDOW_S) -> dict[str, float]:
    """Tracking over the final ``window_s`` seconds (the whole flight if shorter).

    Returns
    -------
    dict
        ``rms_tracking_error_m`` (rms distance to the reference point), ``final_mean_radius_m``
        (mean distance to the trajectory's centre, the origin if it has none),
        ``final_mean_speed_mps`` (mean ``|(v_x, v_y)|``) and ``final_angular_rate_rad_s`` (mean
        of ``(x v_y - y v_x) / (x^2 + y^2)`` about the centre).
    """
    n = max(1, min(result.samples, int(round(window_s / result.params.Ts))))
    s = result.s[-n:]
    ref = result.ref[-n:]
    center = _center(result)
    x, y = s[:, 0] - center[0], s[:, 1] - center[1]
    vx, vy = s[:, 2], s[:, 5]
    err = np.hypot(s[:, 0] - ref[:, 0], s[:, 1] - ref[:, 1])
    r2 = np.maximum(x**2 + y**2, 1e-12)
    return {
        "rms_tracking_error_m": float(np.sqrt(np.mean(err**2))),
        "final_mean_radius_m": float(np.mean(np.hypot(x, y))),
        "final_mean_speed_mps": float(np.mean(np.hypot(vx, vy))),
        "final_angular_rate_rad_s": float(np.mean((x * vy - y * vx) / r2)),
    }


def _intersample_excess(result: SimulationResult, points: int) -> float | None:
    """Largest envelope excess strictly between samples, or None without output there."""
    if result.has_intersample:
        _, states = result.intersample(points)
        thrusts = result.intersample_thrusts(points)
        return float(np.max(envelope_excess(result.params, thrusts, states[..., 3], states[..., 6])))
    substeps = result.record.substeps
    if substeps is None or substeps[0].shape[0] == 0:
        return None
    states, thrusts = substeps
    return float(np.max(envelope_excess(result.params, thrusts, states[:, 3], states[:, 6])))


def flight_metrics(
    result: SimulationResult,
    *,
    window_s: float = FINAL_WINDOW_S,
    intersample_points: int = INTERSAMPLE_POINTS,
) -> dict[str, Any]:
    """Every metric of one flight, in SI units (angles in rad), as plain Python values.

    Keys: ``duration_s, samples, governor_active_fraction, min_rotor_thrust_N,
    max_rotor_thrust_N, max_abs_pitch_rad, max_abs_roll_rad, max_angle_rad, max_tilt_rad,
    violations, max_violation, max_excess, max_thrust_violation_N, max_angle_violation_rad,
    max_intersample_violation, max_intersample_excess, saturated_samples,
    rms_tracking_error_m, final_mean_radius_m, final_mean_speed_mps, final_angular_rate_rad_s,
    wall_seconds, rg_step_us_median`` (module docstring for the meanings).

    - Thrust metrics use :attr:`SimulationResult.thrusts` (what the inner loop commanded).
    - ``max_intersample_*`` come from ``intersample_points`` points per interval (dense output),
      or the plant's inner steps; None when the plant reports nothing between samples.
    - ``saturated_samples``: samples at which a commanded rotor thrust was outside ``[0, T_max]``
      on a plant that clips (one that reports applied thrusts); 0 on the design plant.
    - ``rg_step_us_median``: median time of the policy's ``step`` calls (sample 0, the reset,
      excluded), microseconds; None when no time was recorded.
    """
    p = result.params
    T = result.thrusts
    theta, phi = result.s[:, 3], result.s[:, 6]
    excess = envelope_excess(p, T, theta, phi)
    violation = np.maximum(excess, 0.0)
    thrust_excess = float(max(0.0, np.max(-T), np.max(T - p.T_max)))
    angle_excess = float(max(0.0, np.max(np.abs(theta) - p.theta_max), np.max(np.abs(phi) - p.phi_max)))
    saturated = 0
    if result.applied_thrusts is not None:
        outside = (T < -VIOLATION_TOL) | (T > p.T_max + VIOLATION_TOL)
        saturated = int(np.count_nonzero(np.any(outside, axis=1)))
    steps = result.step_seconds[1:] if result.samples > 1 else result.step_seconds
    steps = steps[np.isfinite(steps)]
    inter = _intersample_excess(result, intersample_points)
    out: dict[str, Any] = {
        "duration_s": float(result.duration),
        "samples": result.samples,
        "governor_active_fraction": float(np.mean(result.kappa < 1.0 - ACTIVE_KAPPA_TOL)),
        "min_rotor_thrust_N": float(np.min(T)),
        "max_rotor_thrust_N": float(np.max(T)),
        "max_abs_pitch_rad": float(np.max(np.abs(theta))),
        "max_abs_roll_rad": float(np.max(np.abs(phi))),
        "max_angle_rad": float(max(np.max(np.abs(theta)), np.max(np.abs(phi)))),
        "max_tilt_rad": float(np.max(np.arccos(np.clip(np.cos(theta) * np.cos(phi), -1.0, 1.0)))),
        "violations": int(np.count_nonzero(violation > VIOLATION_TOL)),
        "max_violation": float(np.max(violation)),
        "max_excess": float(np.max(excess)),
        "max_thrust_violation_N": thrust_excess,
        "max_angle_violation_rad": angle_excess,
        "max_intersample_violation": None if inter is None else max(inter, 0.0),
        "max_intersample_excess": inter,
        "saturated_samples": saturated,
        "wall_seconds": float(result.wall_seconds),
        "rg_step_us_median": float(np.median(steps) * 1e6) if steps.size else None,
    }
    out.update(final_window_metrics(result, window_s))
    return out


def summary_metrics(result: SimulationResult, flight: dict[str, Any] | None = None) -> dict[str, Any]:
    """The ``summary.json`` values a flight determines (keys :data:`FLIGHT_SUMMARY_KEYS`, in order).

    Angles in degrees there (``max_abs_pitch_deg``, ``max_abs_roll_deg``, ``max_tilt_deg``);
    everything else as in :func:`flight_metrics`. ``flight`` is ``flight_metrics(result)`` when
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
        "max_violation": m["max_violation"],
        "rms_tracking_error_m": m["rms_tracking_error_m"],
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
    }
    return out
