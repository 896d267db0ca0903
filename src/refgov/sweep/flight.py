"""One sweep point on a worker: the governed and the ungoverned flight, reduced to one row.

Everything here runs inside a Dask worker process (or in-process, for tests): plain functions of
picklable arguments. The set design arrives as an argument (a Dask future resolved by the
scheduler), never recomputed here; the governor built from it is kept per worker process.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np

from refgov.quadrotor.design import EnvelopeDesign, design_envelope
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.runs import final_motion
from refgov.simulation import SimulationResult, simulate
from refgov.sweep.physics import feasible_rate, required_tilt
from refgov.sweep.spec import SweepPoint
from refgov.trajectories import Circle

__all__ = [
    "FLIGHT_METRICS",
    "POINT_COLUMNS",
    "TABLE_COLUMNS",
    "design_task",
    "fly_point",
    "fly_points",
    "sample_violation",
]

#: Columns describing the point itself (SI units).
POINT_COLUMNS: tuple[str, ...] = (
    "id", "radius_m", "rate_rad_s", "mass_kg", "d_x_per_s", "d_y_per_s", "offset_x_m",
    "offset_y_m", "duration_s", "commanded_speed_mps", "physical_max_rate_rad_s",
    "required_pitch_rad", "required_roll_rad", "physically_feasible",
)
#: Per-flight metrics; each appears twice in the table, as ``gov_<name>`` and ``ungov_<name>``.
FLIGHT_METRICS: tuple[str, ...] = (
    "rms_tracking_error_m",        # distance to the reference point, rms over the final window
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
    "max_tilt_rad",                # max(|theta|, |phi|) over the flight
    "violations",                  # samples where any envelope constraint is broken (> 1e-9)
    "max_violation",               # largest violation at the samples (N or rad; <= 0 inside)
    "intersample_max_violation",   # same, at 4 exact points inside every hold interval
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

#: Points inside each hold interval at which the inter-sample violation is checked.
INTERSAMPLE_POINTS = 4

# Governors built on this worker, by design key (their precomputation is reused across flights).
_GOVERNOR_CACHE: dict[tuple[str, str, str], Any] = {}


@contextlib.contextmanager
def _stdout_to_stderr() -> Iterator[None]:
    """Send file descriptor 1 to 2 for a while (the LP solver prints a banner on stdout).

    Worker processes of a LocalCluster share the terminal's stdout, where ``--json`` must print
    nothing but the summary.
    """
    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError):  # no real stdout: nothing to protect
        yield
        return
    try:
        os.dup2(2, 1)
        yield
    finally:
        with contextlib.suppress(OSError, ValueError):
            sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def design_task(
    params: QuadrotorParameters, lifting: str, cache_dir: str | None = None
) -> EnvelopeDesign:
    """Design (or load from the disk cache) the sets of one vehicle; a Dask task."""
    with _stdout_to_stderr():
        return design_envelope(params, lifting, use_cache=True, cache_dir=cache_dir)


def sample_violation(params: QuadrotorParameters, thrusts: np.ndarray, theta: np.ndarray,
                     phi: np.ndarray) -> np.ndarray:
    """Largest envelope violation per sample, recomputed from thrusts and angles (0 or less inside).

    ``max(-T_i, T_i - T_max, |theta| - theta_max, |phi| - phi_max)`` in N or rad.
    """
    T = np.asarray(thrusts, dtype=float)
    parts = [
        -T,
        T - params.T_max,
        (np.abs(np.asarray(theta, dtype=float)) - params.theta_max)[..., None],
        (np.abs(np.asarray(phi, dtype=float)) - params.phi_max)[..., None],
    ]
    return np.max(np.concatenate(parts, axis=-1), axis=-1)


def _governor(design: EnvelopeDesign, kappa_method: str) -> Any:
    from refgov.quadrotor.governor import EnvelopeGovernor

    key = (design.params.fingerprint(), design.lifting, kappa_method)
    gov = _GOVERNOR_CACHE.get(key)
    if gov is None or gov.design is not design:
        gov = EnvelopeGovernor(design, kappa_method=kappa_method)
        if len(_GOVERNOR_CACHE) > 16:
            _GOVERNOR_CACHE.clear()
        _GOVERNOR_CACHE[key] = gov
    return gov


def flight_metrics(result: SimulationResult, point: SweepPoint,
                   tracked_tolerance: float) -> dict[str, float]:
    """The :data:`FLIGHT_METRICS` of one flight (without prefix)."""
    p = result.params
    summary = result.summary_metrics()
    motion = final_motion(result, window_s=point.window_s)
    theta, phi = result.s[:, 3], result.s[:, 6]
    viol = sample_violation(p, result.thrusts, theta, phi)
    inter = result.intersample(INTERSAMPLE_POINTS)[1]
    inter_T = result.intersample_thrusts(INTERSAMPLE_POINTS)
    inter_viol = sample_violation(p, inter_T, inter[..., 3], inter[..., 6])
    err = result.tracking_error()[-max(1, int(round(point.window_s / p.Ts))):]
    center = np.asarray(result.trajectory.center)
    radius = np.hypot(result.s[:, 0] - center[0], result.s[:, 1] - center[1])
    n = max(1, int(round(point.window_s / p.Ts)))
    ratio = motion["final_angular_rate_rad_s"] / point.rate
    speed_ratio = motion["final_mean_speed_mps"] / (point.radius * abs(point.rate))
    # The rate alone is not enough: a governed drone pushed past the boundary keeps the angular
    # rate on a smaller circle (paper Fig. 7), so the speed must match too.
    # The mean rate about the centre is also fooled by a drone on an off-centre, wobbling orbit,
    # so the drone must also stay near its reference point.
    rms_err = float(np.sqrt(np.mean(err**2)))
    tracked = (abs(ratio - 1.0) <= tracked_tolerance
               and abs(speed_ratio - 1.0) <= tracked_tolerance
               and rms_err <= tracked_tolerance * point.radius)
    return {
        "rms_tracking_error_m": rms_err,
        "final_mean_radius_m": float(np.mean(radius[-n:])),
        "achieved_speed_mps": motion["final_mean_speed_mps"],
        "achieved_rate_rad_s": motion["final_angular_rate_rad_s"],
        "rate_ratio": float(ratio),
        "speed_ratio": float(speed_ratio),
        "tracked": float(tracked),
        "governor_active_fraction": summary["governor_active_fraction"],
        "min_rotor_thrust_N": float(np.min(result.thrusts)),
        "max_rotor_thrust_N": float(np.max(result.thrusts)),
        "max_abs_pitch_rad": float(np.max(np.abs(theta))),
        "max_abs_roll_rad": float(np.max(np.abs(phi))),
        "max_tilt_rad": float(max(np.max(np.abs(theta)), np.max(np.abs(phi)))),
        "violations": float(np.count_nonzero(viol > 1e-9)),
        "max_violation": float(np.max(viol)),
        "intersample_max_violation": float(np.max(inter_viol)),
        "wall_seconds": float(result.wall_seconds),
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
        See :class:`refgov.sweep.SweepSpec`.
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
    ungoverned = simulate(p, traj, s0, point.duration_s, None, record_step_times=False)
    governed = None
    if design is not None:
        policy = _governor(design, point.kappa_method)
        governed = simulate(p, traj, s0, point.duration_s, policy)
        row.update({f"gov_{k}": v for k, v in flight_metrics(governed, point, tracked_tolerance).items()})
        steps = governed.summary_metrics()["rg_step_us_median"]
        row["gov_rg_step_us_median"] = float("nan") if steps is None else float(steps)
        row["gov_inadmissible_steps"] = float(policy.inadmissible_steps)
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
