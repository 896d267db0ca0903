"""One sweep point on a worker: the governed and the ungoverned flight, reduced to one row.

Everything here runs inside a Dask worker process (or in-process, for tests): plain functions of
picklable arguments. The set design arrives as an argument (a Dask future resolved by the
scheduler), never recomputed here; the governor built from it is kept per worker process.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from refgov.flight.metrics import INTERSAMPLE_POINTS, flight_metrics as _flight_metrics
from refgov.quadrotor.design import EnvelopeDesign, design_envelope
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.flight.simulation import SimulationResult, simulate
from refgov.jobs.sweep.physics import feasible_rate, required_tilt
from refgov.jobs.sweep.spec import SweepPoint
from refgov.quadrotor.trajectories import Circle

__all__ = [
    "FLIGHT_METRICS",
    "POINT_COLUMNS",
    "TABLE_COLUMNS",
    "design_task",
    "fly_point",
    "fly_points",
]

#: Columns describing the point itself (SI units).
POINT_COLUMNS: tuple[str, ...] = (
    "id", "radius_m", "rate_rad_s", "mass_kg", "d_x_per_s", "d_y_per_s", "offset_x_m",
    "offset_y_m", "duration_s", "commanded_speed_mps", "physical_max_rate_rad_s",
    "required_pitch_rad", "required_roll_rad", "physically_feasible",
)
#: Per-flight metrics; each appears twice in the table, as ``gov_<name>`` and ``ungov_<name>``.
FLIGHT_METRICS: tuple[str, ...] = (
    "rms_tracking_error_final_window_m",  # distance to the reference point, rms, final window
    "final_mean_radius_m",         # mean distance to the centre over the final window
    "achieved_speed_mps",          # mean |(v_x, v_y)| over the final window
    "achieved_rate_rad_s",         # mean angular rate about the centre over the final window
    "rate_ratio",                  # achieved / commanded angular rate
    "speed_ratio",                 # achieved / commanded speed (R w)
    "tracked",                     # 1 when both ratios are within tracked_tolerance of 1 and
                                   # the rms tracking error is within tracked_tolerance * R
    "governor_active_fraction",    # samples with kappa < 1
    "min_rotor_thrust_N",
    "max_rotor_thrust_N",
    "max_abs_pitch_rad",
    "max_abs_roll_rad",
    "max_angle_rad",               # max(|theta|, |phi|) over the flight
    "max_tilt_rad",                # true tilt of the thrust axis, acos(cos theta cos phi)
    "violations",                  # samples where an envelope constraint is broken (refgov.flight.metrics)
    "max_thrust_violation_N",      # how far a rotor thrust left [0, T_max] at the samples (0 inside)
    "max_angle_violation_rad",     # how far |theta| or |phi| passed its limit at the samples
    "max_excess",                  # largest excess over the envelope (N or rad; < 0 inside)
    "max_intersample_violation",   # largest violation between samples (refgov.flight.metrics points)
    "max_intersample_excess",      # largest excess between samples (< 0 inside)
    "wall_seconds",                # the flight loop alone
)
#: Extra columns of the governed flight only.
GOVERNED_EXTRA: tuple[str, ...] = ("gov_rg_step_us_median", "gov_inadmissible_steps")
#: Every column of ``sweep.csv``, in order.
TABLE_COLUMNS: tuple[str, ...] = (
    POINT_COLUMNS
    + tuple(f"gov_{m}" for m in FLIGHT_METRICS)
    + GOVERNED_EXTRA
    + tuple(f"ungov_{m}" for m in FLIGHT_METRICS)
)

# Governors built on this worker, by design key (their precomputation is reused across flights).
_GOVERNOR_CACHE: dict[tuple[str, str, str], Any] = {}


def design_task(
    params: QuadrotorParameters, lifting: str, cache_dir: str | None = None
) -> EnvelopeDesign:
    """Design (or load from the disk cache) the sets of one vehicle; a Dask task.

    The cache is ``cache_dir`` when given, else the per-user folder (a sweep is a command-line
    job, which caches by default).
    """
    return design_envelope(params, lifting, cache=cache_dir if cache_dir is not None else True)


def _governor(design: EnvelopeDesign, kappa_method: str, name: str = "rg",
              trajectory: Any = None) -> Any:
    """The policy ``name`` (:func:`refgov.flight.policies.make_policy`); the set-based ones
    are kept per worker (their precomputation, e.g. the linear design, is reused)."""
    from refgov.flight.policies import SET_GOVERNORS, make_policy

    if name not in SET_GOVERNORS:
        return make_policy(name, design, design.params, trajectory=trajectory)
    key = (design.params.fingerprint(), design.lifting, kappa_method, name)
    gov = _GOVERNOR_CACHE.get(key)
    if gov is None or getattr(gov, "source_design", gov.design) is not design:
        gov = make_policy(name, design, design.params, kappa_method=kappa_method)
        gov.source_design = design
        if len(_GOVERNOR_CACHE) > 16:
            _GOVERNOR_CACHE.clear()
        _GOVERNOR_CACHE[key] = gov
    return gov


def flight_metrics(result: SimulationResult, point: SweepPoint,
                   tracked_tolerance: float) -> dict[str, float]:
    """The :data:`FLIGHT_METRICS` of one flight (without prefix), from :func:`refgov.flight.metrics.flight_metrics`."""
    m = _flight_metrics(result, window_s=point.window_s, intersample_points=INTERSAMPLE_POINTS)
    ratio = m["final_angular_rate_rad_s"] / point.rate
    speed_ratio = m["final_mean_speed_mps"] / (point.radius * abs(point.rate))
    # The rate alone is not enough: a governed drone pushed past the boundary keeps the angular
    # rate on a smaller circle (paper Fig. 7), so the speed must match too.
    # The mean rate about the centre is also fooled by a drone on an off-centre, wobbling orbit,
    # so the drone must also stay near its reference point.
    rms_err = m["rms_tracking_error_final_window_m"]
    tracked = (abs(ratio - 1.0) <= tracked_tolerance
               and abs(speed_ratio - 1.0) <= tracked_tolerance
               and rms_err <= tracked_tolerance * point.radius)
    inter = m["max_intersample_excess"]
    return {
        "rms_tracking_error_final_window_m": rms_err,
        "final_mean_radius_m": m["final_mean_radius_m"],
        "achieved_speed_mps": m["final_mean_speed_mps"],
        "achieved_rate_rad_s": m["final_angular_rate_rad_s"],
        "rate_ratio": float(ratio),
        "speed_ratio": float(speed_ratio),
        "tracked": float(tracked),
        "governor_active_fraction": m["governor_active_fraction"],
        "min_rotor_thrust_N": m["min_rotor_thrust_N"],
        "max_rotor_thrust_N": m["max_rotor_thrust_N"],
        "max_abs_pitch_rad": m["max_abs_pitch_rad"],
        "max_abs_roll_rad": m["max_abs_roll_rad"],
        "max_angle_rad": m["max_angle_rad"],
        "max_tilt_rad": m["max_tilt_rad"],
        "violations": float(m["violations"]),
        "max_thrust_violation_N": m["max_thrust_violation_N"],
        "max_angle_violation_rad": m["max_angle_violation_rad"],
        "max_excess": m["max_excess"],
        "max_intersample_violation": float("nan") if inter is None else max(inter, 0.0),
        "max_intersample_excess": float("nan") if inter is None else inter,
        "wall_seconds": m["wall_seconds"],
    }


def initial_state(point: SweepPoint) -> np.ndarray:
    """At rest on the reference at t = 0, plus the point's offset."""
    s0 = np.zeros(8)
    s0[:2] = np.asarray(Circle(point.radius, point.rate).flat(0.0).pos) + np.asarray(point.offset)
    return s0


def fly_point(
    point: SweepPoint,
    design: EnvelopeDesign | None,
    tracked_tolerance: float = 0.05,
    *,
    return_results: bool = False,
) -> dict[str, Any] | tuple[dict[str, Any], SimulationResult | None, SimulationResult]:
    """Fly one point governed (with ``design``) and ungoverned; return its table row.

    Parameters
    ----------
    point
        The circle, vehicle and start.
    design
        The vehicle's sets; must have been designed for ``point.params``. None flies the
        ungoverned flight only (the governed columns are NaN).
    tracked_tolerance
        See :class:`refgov.jobs.sweep.SweepSpec`.
    return_results
        Also return the two :class:`SimulationResult` (governed or None, ungoverned).

    Returns
    -------
    dict
        Keys :data:`TABLE_COLUMNS`.
    """
    p = point.params
    if design is not None and design.params.fingerprint() != p.fingerprint():
        raise ValueError("fly_point got the set design of another vehicle")
    traj = Circle(point.radius, point.rate)
    s0 = initial_state(point)
    pitch, roll = required_tilt(point.radius, point.rate, p)
    w_max = feasible_rate(point.radius, p)
    row: dict[str, Any] = point.describe()
    row.update(
        commanded_speed_mps=point.radius * abs(point.rate),
        physical_max_rate_rad_s=w_max,
        required_pitch_rad=float(pitch),
        required_roll_rad=float(roll),
        physically_feasible=float(point.rate <= w_max),
    )
    # max_samples=None: run_sweep checked the spec's flights against its cap before submitting.
    ungoverned = simulate(p, traj, s0, point.duration_s, None, record_step_times=False,
                          max_samples=None)
    governed = None
    if design is not None:
        policy = _governor(design, point.kappa_method, point.governor, traj)
        governed = simulate(p, traj, s0, point.duration_s, policy, max_samples=None)
        row.update({f"gov_{k}": v for k, v in flight_metrics(governed, point, tracked_tolerance).items()})
        steps = governed.summary_metrics()["rg_step_us_median"]
        row["gov_rg_step_us_median"] = float("nan") if steps is None else float(steps)
        row["gov_inadmissible_steps"] = float(getattr(policy, "inadmissible_steps", float("nan")))
    else:
        row.update({f"gov_{k}": float("nan") for k in FLIGHT_METRICS})
        row.update({k: float("nan") for k in GOVERNED_EXTRA})
    row.update({f"ungov_{k}": v for k, v in flight_metrics(ungoverned, point, tracked_tolerance).items()})
    assert set(row) == set(TABLE_COLUMNS), set(row) ^ set(TABLE_COLUMNS)
    if return_results:
        return row, governed, ungoverned
    return row


def fly_points(
    points: Sequence[SweepPoint], design: EnvelopeDesign | None, tracked_tolerance: float = 0.05
) -> list[dict[str, Any]]:
    """A chunk of points of one vehicle; a Dask task. Returns their rows, in order."""
    return [fly_point(pt, design, tracked_tolerance) for pt in points]  # type: ignore[misc]
