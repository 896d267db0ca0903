"""One campaign flight on a worker: build it, fly it, judge it, return its row.

Everything here runs inside a Dask worker process (or in-process): plain functions of picklable
arguments. The set design arrives as an argument (a Dask future resolved by the scheduler); the
governor built from it is kept per worker process, and its slack cache is reset before every
flight, so a flight's numbers do not depend on which flights the worker flew before.

A flight is judged by :func:`refgov.flight.metrics.flight_metrics` at the samples and between them
(:data:`refgov.flight.metrics.INTERSAMPLE_POINTS` points per interval), against the true envelope. Its
row holds the flight's ``summary.json`` keys under the same names (what ``refgov simulate
--campaign DIR --flight ID`` writes for it) besides what was drawn and the margins.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from refgov.flight import metrics
from refgov.base.errors import ConfigError, InfeasibleStartError, RefgovError
from refgov.jobs.campaign.cases import Flight, vehicle_fingerprint
from refgov.quadrotor.design import EnvelopeDesign

__all__ = [
    "DRAWN_COLUMNS",
    "OUTCOME_COLUMNS",
    "SUMMARY_COLUMNS",
    "STRING_COLUMNS",
    "TABLE_COLUMNS",
    "fly",
    "fly_flights",
    "flight_row",
    "governor_for",
    "warm_worker",
]

#: What identifies the flight and what was drawn (SI units, angles in rad).
DRAWN_COLUMNS: tuple[str, ...] = (
    "flight_id", "case", "seed", "plant", "design", "policy", "implementation", "kappa_method",
    "initialisation", "mass_kg", "d_x_per_s", "d_y_per_s", "trajectory", "radius_m", "rate_rad_s",
    "rate_start_rad_s", "rate_end_rad_s", "ramp_duration_s", "scale_m", "phase_rad",
    "waypoint_count", "extent_m", "speed_mps", "offset_x_m", "offset_y_m", "velocity_x_mps",
    "velocity_y_mps", "wind_kind", "wind_strength_mps", "climb_rate_mps", "height_m",
    "accel_mps2", "design_dimension", "design_flown",
)
#: The outcome besides the summary keys: refused start, errors, margins, task time.
OUTCOME_COLUMNS: tuple[str, ...] = (
    "refused",                         # 1: no admissible reference at the start (InfeasibleStartError)
    "error",                           # the RefgovError that ended the flight ("" when none)
    "worst_thrust_margin_N",           # min over samples and rotors of min(T_i, T_max - T_i)
    "worst_angle_margin_deg",          # min over samples of the limit minus |theta| or |phi| (or the tilt)
    "max_excess",                      # largest excess over the envelope (N or rad; < 0 inside)
    "max_intersample_excess",          # the same between samples
    "saturated_samples",               # samples with a commanded rotor thrust clipped
    "max_reference_acceleration_mps2",  # largest |(x_c'', y_c'')| over the flight
    "intervention_rate",               # share of samples where the policy changed the reference
    "mean_reference_change_mps",       # mean |v - v_nom| over the samples
    "rg_step_us_p99",                  # the policy's step: 99th percentile and worst, us
    "rg_step_us_max",
    "task_seconds",                    # building, flying and judging the flight
)
#: The flight's ``summary.json`` keys (:data:`refgov.flight.metrics.FLIGHT_SUMMARY_KEYS` and the governed
#: run's extras), under their own names; not ``limits`` (a table, not a number: a row's drawn
#: vehicle columns say which limits it flew under).
SUMMARY_COLUMNS: tuple[str, ...] = tuple(
    k for k in metrics.FLIGHT_SUMMARY_KEYS if k != "limits") + (
    "inadmissible_steps", "lifting", "set_rows", "max_altitude_error_m", "rms_altitude_error_m")
#: Every column of ``flights.csv``, in order.
TABLE_COLUMNS: tuple[str, ...] = tuple(dict.fromkeys(DRAWN_COLUMNS + OUTCOME_COLUMNS + SUMMARY_COLUMNS))
#: Columns holding text (every other one is a number, NaN when it does not apply).
STRING_COLUMNS: frozenset[str] = frozenset({
    "flight_id", "plant", "design", "policy", "implementation", "kappa_method", "initialisation",
    "trajectory", "wind_kind", "error", "scenario", "governor", "wind", "lifting", "design_flown",
})

_TRAJECTORY_COLUMNS = {
    "radius_m": "radius", "rate_rad_s": "rate", "rate_start_rad_s": "rate_start",
    "rate_end_rad_s": "rate_end", "ramp_duration_s": "ramp_duration", "scale_m": "scale",
    "phase_rad": "phase", "waypoint_count": "points", "extent_m": "extent", "speed_mps": "speed",
    "climb_rate_mps": "climb_rate", "height_m": "height", "accel_mps2": "accel",
}

# Governors built on this worker, by (design key, kappa method, initialisation), one set per
# thread: a governor's slack cache is state, so two threads of one worker must not share it.
_GOVERNORS = threading.local()


def governor_for(flight: Flight, design: EnvelopeDesign) -> Any:
    """The :class:`EnvelopeGovernor` of ``design`` for this flight (kept per worker thread), with
    its slack cache reset."""
    from refgov.flight.policies import envelope_governor

    cache = getattr(_GOVERNORS, "by_key", None)
    if cache is None:
        cache = _GOVERNORS.by_key = {}
    backend = "c" if flight.implementation == "compiled-c" else "auto"
    key = (str(flight.design_key), flight.case.kappa_method, flight.initialisation, backend)
    gov = cache.get(key)
    if gov is None or gov.design is not design:
        gov = envelope_governor(design, kappa_method=flight.case.kappa_method,
                               initialisation=flight.initialisation, backend=backend)
        if len(cache) > 16:
            cache.clear()
        cache[key] = gov
    gov.governor.reset_cache()
    return gov


def scenario_name(flight: Flight) -> str:
    """The ``scenario`` recorded for a flight: ``flight-<id>``."""
    return f"flight-{flight.id}"


# The flat outputs of the last flight a compiled loop flew on this thread, with its trajectory:
# the loop and the row's reference acceleration sample the trajectory once between them.
_LAST_FLAT = threading.local()


def _flat_outputs(result: Any) -> Any:
    """``result.trajectory.flat(result.t)``: the loop's own when :func:`fly` kept them."""
    trajectory, flat = getattr(_LAST_FLAT, "value", (None, None))
    if flat is None or trajectory is not result.trajectory:
        return result.trajectory.flat(result.t)
    return flat


def fly(flight: Flight, design: EnvelopeDesign | None) -> Any:
    """Fly ``flight`` (with ``design`` when governed) and return its SimulationResult.

    The compiled loops (:mod:`refgov.flight.compiled`) fly the design and nonlinear plants when the
    flight's implementation is ``"compiled"`` (``"compiled-c"``: with the governor's C export
    stepping inside them); otherwise :func:`refgov.flight.simulation.simulate` does,
    with ``make_plant(plant, params, inner_rate_hz=1000)`` on the nonlinear plant (the compiled
    loop's inner rate). A robust design for the tilt inner loop flies on the plant with that loop
    (:func:`refgov.flight.plants.plant_options`), continuous, as its bounds are derived. The
    policy is returned too, for its counters. A flight of the 3-D design
    (:attr:`Flight.dimension`) flies through ``simulate`` on
    :func:`refgov.jobs.three_d.plant_3d` (the 3-D design plant, or the rigid body under the 3-D
    inner loop), as ``refgov simulate`` does; one the 3-D design refuses
    (:attr:`Flight.refusal`) raises that ConfigError.

    Before it flies, the drawn start and reference are checked for physical sense
    (:func:`refgov.quadrotor.limits.check_start`, the check ``refgov simulate`` makes): a case beyond the
    vehicle's limits is an error row, never a flight whose numbers overflowed.

    Raises
    ------
    refgov.base.errors.InfeasibleStartError
        When the governor finds no admissible reference at the start.
    refgov.base.errors.RefgovError
        When the flight fails (e.g. the nonlinear plant tips over), its start breaks the physical
        limits, or its state stops being finite.
    """
    from refgov.flight import compiled as fast
    from refgov.quadrotor.limits import check_start
    from refgov.quadrotor.vertical import check_vertical
    from refgov.flight.plants import make_plant, plant_options
    from refgov.jobs.runs import scenario_wind
    from refgov.jobs.three_d import plant_3d
    from refgov.flight.simulation import simulate

    case = flight.case
    params = case.vehicle
    if flight.refusal is not None:  # what refgov simulate refuses in one line: an error row
        raise ConfigError(flight.refusal)
    if flight.design.governed:
        if design is None and flight.policy in ("rg", "cg", "linear-rg"):
            raise ValueError("a governed flight needs its set design")
        if design is not None and vehicle_fingerprint(design.params) != vehicle_fingerprint(params):
            raise ValueError("the set design belongs to another vehicle")
    trajectory = case.build_trajectory()
    s0 = case.initial_state(trajectory)
    wind = scenario_wind(case.wind_spec, case.seed, flight.duration_s, params)
    compiled = flight.implementation in ("compiled", "compiled-c") and flight.policy == "rg"
    if flight.plant == "nonlinear" and params.tau_m is not None:
        compiled = False  # the compiled rigid body has ideal rotors: the lag flies on solve_ivp
    if case.spatial:  # the compiled loops are planar: the altitude flies through simulate
        compiled = False
    flat = None
    if compiled and flight.dimension != 3:  # the check's, the loop's and the row's flat outputs
        with np.errstate(over="ignore", invalid="ignore"):  # check_start says what overflowed
            flat = trajectory.flat(np.arange(fast._samples(params, flight.duration_s)) * params.Ts)
    check_start(params, trajectory, s0, flight.duration_s,
                wind_max=0.0 if wind is None else float(wind.max_abs(0.0, flight.duration_s)),
                flat=flat)
    check_vertical(params, trajectory, flight.duration_s)  # a climb the thrust cannot give
    if not flight.design.governed:
        policy = None
    elif flight.policy == "rg":
        policy = governor_for(flight, design)
    else:  # cg, linear-rg on the flight's design; clamp, erg, cbf need none
        from refgov.flight.policies import SET_GOVERNORS, make_policy

        policy = make_policy(flight.policy, design if flight.policy in SET_GOVERNORS else None,
                             params, trajectory=trajectory, kappa_method=case.kappa_method)
    name = scenario_name(flight)
    robust_spec = design.robust.spec if design is not None and design.robust is not None else None
    options = plant_options(flight.plant, robust_spec if flight.design.governed else None)
    if flight.dimension == 3:  # the 3-D design's plant (wind as drag on the air-relative
        # velocity), or the rigid body under its inner loop (still air): as refgov simulate
        result = simulate(params, trajectory, s0, flight.duration_s, policy, scenario=name,
                          plant=plant_3d(params, wind, flight.plant, flight.design.disturbance_mapping(), design))
    elif compiled and flight.plant == "design":
        result = fast.fly_design(params, trajectory, s0, flight.duration_s, policy, wind=wind,
                                 scenario=name, flat=flat)
    elif compiled and flight.plant == "nonlinear":
        result = fast.fly_nonlinear(params, trajectory, s0, flight.duration_s, policy, wind=wind,
                                    scenario=name, flat=flat, **options)
    else:
        if flight.plant == "nonlinear" and not options:
            options = {"inner_rate_hz": fast.NONLINEAR_INNER_RATE_HZ}
        plant = make_plant(flight.plant, params, wind=wind, **options)
        result = simulate(params, trajectory, s0, flight.duration_s, policy, scenario=name,
                          plant=plant)
    bad = np.flatnonzero(~np.all(np.isfinite(result.s), axis=1))
    if bad.size:  # judged, a NaN state would compare as no violation at all
        raise RefgovError(f"The flight's state stopped being finite at t = {result.t[bad[0]]:.6g} s.")
    _LAST_FLAT.value = (result.trajectory, flat)  # for the row's reference acceleration
    return result, policy


def flight_summary(result: Any, policy: Any, design: EnvelopeDesign | None,
                   judged: dict[str, Any] | None = None) -> dict[str, Any]:
    """The flight's ``summary.json`` mapping, as ``refgov simulate`` writes it (``judged``: its
    :func:`refgov.flight.metrics.flight_metrics`, when already computed)."""
    summary = metrics.summary_metrics(result, judged)
    if policy is not None and design is not None:
        summary["inadmissible_steps"] = getattr(policy, "inadmissible_steps", None)
        summary["lifting"] = design.lifting
        summary["set_rows"] = design.Z.rows
    else:
        summary["rg_step_us_median"] = None
    return summary


def _blank_row(flight: Flight) -> dict[str, Any]:
    case = flight.case
    row: dict[str, Any] = {c: (None if c in STRING_COLUMNS else math.nan) for c in TABLE_COLUMNS}
    row.update(
        flight_id=flight.id, case=case.index, seed=case.seed, plant=flight.plant,
        design=flight.design.label, policy=flight.policy if flight.design.governed else "none",
        implementation=flight.implementation,
        kappa_method=case.kappa_method if flight.design.governed else None,
        initialisation=flight.initialisation if flight.design.governed else None,
        mass_kg=case.vehicle.m, d_x_per_s=case.vehicle.d_x, d_y_per_s=case.vehicle.d_y,
        trajectory=case.trajectory_kind, offset_x_m=case.offset[0], offset_y_m=case.offset[1],
        velocity_x_mps=case.velocity[0], velocity_y_mps=case.velocity[1],
        wind_kind=case.wind_kind, wind_strength_mps=case.wind_strength, wind=case.wind_spec,
        scenario=f"flight-{flight.id}", duration_s=flight.duration_s, refused=0.0, error="",
        design_dimension=float(flight.dimension), design_flown=flight.design_flown,
    )
    for column, key in _TRAJECTORY_COLUMNS.items():
        row[column] = case.trajectory_value(key)
    return row


def flight_row(flight: Flight, design: EnvelopeDesign | None) -> dict[str, Any]:
    """Fly and judge one flight; its row of ``flights.csv`` (keys :data:`TABLE_COLUMNS`).

    A refused start (:class:`~refgov.base.errors.InfeasibleStartError`) and a failed flight (any other
    :class:`~refgov.base.errors.RefgovError`) are rows too, with ``refused = 1`` or the ``error``
    message and NaN metrics.
    """
    t0 = time.perf_counter()
    row = _blank_row(flight)
    try:
        result, policy = fly(flight, design)
    except InfeasibleStartError:
        row["refused"] = 1.0
    except RefgovError as exc:
        row["error"] = " ".join(f"{type(exc).__name__}: {exc}".split())
    else:
        m = metrics.flight_metrics(result)
        summary = flight_summary(result, policy, design if flight.design.governed else None, m)
        row.update(summary)
        p = result.params
        row.update(
            worst_thrust_margin_N=m["worst_thrust_margin_N"],
            worst_angle_margin_deg=math.degrees(min(
                p.theta_max - m["max_abs_pitch_rad"], p.phi_max - m["max_abs_roll_rad"],
                math.inf if p.tilt_max is None else p.tilt_max - m["max_tilt_rad"])),
            max_excess=m["max_excess"],
            intervention_rate=m["intervention_rate"],
            mean_reference_change_mps=m["mean_reference_change_mps"],
            rg_step_us_p99=m["rg_step_us_p99"] if flight.design.governed else None,
            rg_step_us_max=m["rg_step_us_max"] if flight.design.governed else None,
            max_intersample_excess=m["max_intersample_excess"],
            saturated_samples=m["saturated_samples"],
            max_reference_acceleration_mps2=float(np.max(np.hypot(*np.asarray(
                _flat_outputs(result).d2, dtype=float).T))),
        )
    row["task_seconds"] = time.perf_counter() - t0
    missing = set(TABLE_COLUMNS) - set(row)
    assert not missing, missing
    return {c: row[c] for c in TABLE_COLUMNS}


#: The signature of the governor's compiled step (its tables, scratch, state, references, stats).
_STEP_SIGNATURE = "(int64[::1], float64[::1], float64[::1], float64[::1], float64[::1], " \
    "float64[::1], float64[::1], int64[::1])"


def warm_worker(plants: Sequence[str]) -> float:
    """Import the flights' modules and load their compiled loops from numba's cache, on a worker
    before its first flight (``client.run``: the campaign does it once per worker as it starts,
    so that a worker's first task does not carry ~1-2 s of imports and cache loads).

    The loops of the design and nonlinear ``plants`` are loaded by one ungoverned two-sample
    flight each (their typed stand-ins for the governor's arguments give the governed flights'
    signature), the governor's step by its signature. Only a speed-up: a failure is ignored.
    Returns the seconds it took.
    """
    t0 = time.perf_counter()
    try:
        from refgov.base.extras import available

        if not available("numba"):
            return 0.0
        from refgov.core.governors._numba_kernels import grouped_step
        from refgov.flight import compiled as fast
        from refgov.quadrotor.parameters import QuadrotorParameters
        from refgov.quadrotor.scenarios import get_scenario

        params = QuadrotorParameters()
        scenario = get_scenario("paper-a")
        trajectory, s0 = scenario.trajectory(), scenario.initial_state(params)
        if "design" in plants:  # the loop (judging as it flies), the record's thrusts, and the
            # judging pass other fractions take
            result = fast.fly_design(params, trajectory, s0, 2 * params.Ts)
            metrics.flight_metrics(result)
            result.record.intersample_excess(metrics.intersample_fractions(1))
        if "nonlinear" in plants:
            metrics.flight_metrics(fast.fly_nonlinear(params, trajectory, s0, 2 * params.Ts))
        grouped_step.compile(_STEP_SIGNATURE)  # loads the cached machine code (or compiles it)
    except Exception:  # noqa: BLE001 - a warm-up only: the first flight then loads what it needs
        pass
    return time.perf_counter() - t0


def fly_flights(flights: Sequence[Flight], design: EnvelopeDesign | None) -> list[dict[str, Any]]:
    """A chunk of flights sharing one design (or none); a Dask task. Their rows, in order."""
    return [flight_row(f, design) for f in flights]
