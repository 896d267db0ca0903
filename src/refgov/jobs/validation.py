"""Does the envelope hold off the design model? Plant comparison and the restoring design margin.

:func:`plant_comparison` flies scenarios on several plants, with and without the governor, and
returns one flat row per flight (what the report's table shows). :func:`smallest_restoring_margin`
searches a small grid of design margins (:func:`tightened`; each needs a set redesign, through
the cache) for the smallest that keeps the governed flights inside the *true* envelope on a plant.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from refgov.base.constants import VIOLATION_TOL
from refgov.base.errors import ConfigError
from refgov.flight.metrics import flight_metrics
from refgov.base.options import PlantName, choose
from refgov.io.cache import CacheSetting
from refgov.flight.plants import make_plant
from refgov.quadrotor.design import EnvelopeDesign, design_envelope
from refgov.quadrotor.governor import EnvelopeGovernor
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.scenarios import Scenario, get_scenario
from refgov.flight.simulation import SimulationResult, simulate

__all__ = [
    "PAPER_SCENARIOS",
    "tightened",
    "flight_row",
    "fly",
    "plant_comparison",
    "smallest_restoring_margin",
]

#: The paper's three scenarios (Sec. IV).
PAPER_SCENARIOS: tuple[str, ...] = ("paper-a", "paper-b", "paper-c")


def tightened(
    params: QuadrotorParameters, thrust_margin_N: float = 0.0, angle_margin_deg: float = 0.0
) -> QuadrotorParameters:
    """``params`` with design margins: sets for ``[m, T_max - m]`` and limits less ``angle_margin_deg``.

    Parameters
    ----------
    params : QuadrotorParameters
    thrust_margin_N : float
        Margin on both ends of each rotor's ``[0, T_max]``, N.
    angle_margin_deg : float
        Margin on the pitch and roll limits, deg.

    Returns
    -------
    QuadrotorParameters
        Validated copy (fields ``thrust_margin``, ``angle_margin_deg``; in the fingerprint, so the
        tightened sets are cached separately). Violations are still measured against the true
        envelope.

    Raises
    ------
    ConfigError
        When a margin is negative or leaves hover (or zero tilt) outside the tightened envelope.
    """
    return params.replace(thrust_margin=float(thrust_margin_N), angle_margin_deg=float(angle_margin_deg))


def flight_row(result: SimulationResult, **extra: Any) -> dict[str, Any]:
    """One table row for a flight: its :func:`refgov.flight.metrics.flight_metrics`, angles in degrees.

    Keys (besides ``extra``): ``scenario, plant, governor, min_rotor_thrust_N,
    max_rotor_thrust_N, max_abs_pitch_deg, max_abs_roll_deg, max_angle_deg`` (``max |theta|,
    |phi|``), ``max_tilt_deg`` (thrust-axis tilt ``acos(cos theta cos phi)``), ``violations``,
    ``max_thrust_violation_N``, ``max_angle_violation_deg``,
    ``max_intersample_violation``, ``saturated_samples``, ``rms_tracking_error_m`` (the whole
    flight), ``rms_tracking_error_last_5s_m``, ``final_mean_radius_m`` (None off a circle), ``governor_active_fraction``, ``envelope_kept`` (no sample
    violation), ``wall_seconds``. All against the true envelope.
    """
    m = flight_metrics(result)
    row = {
        "scenario": result.scenario,
        "plant": result.plant,
        "governor": result.governor,
        "min_rotor_thrust_N": m["min_rotor_thrust_N"],
        "max_rotor_thrust_N": m["max_rotor_thrust_N"],
        "max_abs_pitch_deg": math.degrees(m["max_abs_pitch_rad"]),
        "max_abs_roll_deg": math.degrees(m["max_abs_roll_rad"]),
        "max_angle_deg": math.degrees(m["max_angle_rad"]),
        "max_tilt_deg": math.degrees(m["max_tilt_rad"]),
        "violations": m["violations"],
        "max_thrust_violation_N": m["max_thrust_violation_N"],
        "max_angle_violation_deg": math.degrees(m["max_angle_violation_rad"]),
        "max_intersample_violation": m["max_intersample_violation"],
        "saturated_samples": m["saturated_samples"],
        "rms_tracking_error_m": m["rms_tracking_error_m"],
        "rms_tracking_error_last_5s_m": m["rms_tracking_error_final_window_m"],
        "final_mean_radius_m": m["final_mean_radius_m"],
        "governor_active_fraction": m["governor_active_fraction"],
        "envelope_kept": m["violations"] == 0,
        "wall_seconds": m["wall_seconds"],
    }
    row.update(extra)
    return row


def _scenario(spec: Scenario | str) -> Scenario:
    return get_scenario(spec) if isinstance(spec, str) else spec


def fly(
    params: QuadrotorParameters,
    scenario: Scenario | str,
    plant: str,
    *,
    design: EnvelopeDesign | None = None,
    kappa_method: str = "exact",
    duration: float | None = None,
    plant_options: Mapping[str, Any] | None = None,
) -> tuple[SimulationResult, EnvelopeGovernor | None]:
    """Fly one scenario on one plant; governed when ``design`` is given.

    Returns
    -------
    result : SimulationResult
    governor : EnvelopeGovernor or None
        The policy (its ``inadmissible_steps`` count the samples at which the measured state had
        left the set, so that even kappa = 0 was not admissible).
    """
    spec = _scenario(scenario)
    policy = None if design is None else EnvelopeGovernor(design, kappa_method=kappa_method)
    result = simulate(
        params,
        spec.trajectory(),
        spec.initial_state(params),
        spec.duration if duration is None else duration,
        policy,
        scenario=spec.name,
        plant=make_plant(plant, params, **dict(plant_options or {})),
    )
    return result, policy


def plant_comparison(
    params: QuadrotorParameters,
    scenarios: Iterable[Scenario | str] = PAPER_SCENARIOS,
    plants: Iterable[str] = tuple(PlantName),
    *,
    governed: Sequence[bool] = (False, True),
    design: EnvelopeDesign | None = None,
    lifting: str = "full",
    kappa_method: str = "exact",
    duration: float | None = None,
    plant_options: Mapping[str, Mapping[str, Any]] | None = None,
    cache: CacheSetting = None,
) -> list[dict[str, Any]]:
    """Fly every scenario on every plant, with and/or without the governor; one row per flight.

    Parameters
    ----------
    params : QuadrotorParameters
        Vehicle and design (its margins shape the sets; violations use the true envelope).
    scenarios : iterable of Scenario or str
        Default the paper's three.
    plants : iterable of str
        Names for :func:`refgov.flight.plants.make_plant`; default all three.
    governed : sequence of bool
        Which variants to fly (default both, ungoverned first).
    design : EnvelopeDesign, optional
        The sets; default :func:`refgov.quadrotor.design.design_envelope` (cached).
    lifting, kappa_method : str
        As for the design and the governor.
    duration : float, optional
        Override every scenario's duration, s.
    plant_options : mapping of plant name to options, optional
        Extra constructor options per plant, e.g. ``{"nonlinear": {"inner_rate_hz": 1000}}``.
    cache : bool, path or None
        The set cache, as for :func:`refgov.quadrotor.design.design_envelope`.

    Returns
    -------
    list of dict
        :func:`flight_row` rows, plus ``inadmissible_steps`` (governed flights; None otherwise),
        ``thrust_margin_N`` and ``angle_margin_deg``.
    """
    plants = [choose(PlantName, name, "plant").value for name in plants]
    options = {k: dict(v) for k, v in (plant_options or {}).items()}
    if any(governed) and design is None:
        design = design_envelope(params, lifting, cache=cache)
    rows = []
    for spec in (_scenario(s) for s in scenarios):
        for plant in plants:
            for gov in governed:
                result, policy = fly(
                    params, spec, plant, design=design if gov else None, kappa_method=kappa_method,
                    duration=duration, plant_options=options.get(plant),
                )
                rows.append(
                    flight_row(
                        result,
                        inadmissible_steps=None if policy is None else policy.inadmissible_steps,
                        thrust_margin_N=params.thrust_margin,
                        angle_margin_deg=params.angle_margin_deg,
                    )
                )
    return rows


def _violated_kinds(rows: Sequence[Mapping[str, Any]], criterion: str) -> tuple[bool, bool]:
    """Whether any row breaks the thrust limits, the angle limits (beyond VIOLATION_TOL)."""
    thrust = any(r["max_thrust_violation_N"] > VIOLATION_TOL for r in rows)
    angle = any(math.radians(r["max_angle_violation_deg"]) > VIOLATION_TOL for r in rows)
    if criterion == "intersample":
        # The inter-sample excursion is not split by kind: attribute it to both.
        inter = any((r["max_intersample_violation"] or 0.0) > VIOLATION_TOL for r in rows)
        thrust, angle = thrust or inter, angle or inter
    return thrust, angle


def smallest_restoring_margin(
    params: QuadrotorParameters,
    scenarios: Iterable[Scenario | str] = ("paper-b", "paper-c"),
    plant: str = "nonlinear",
    *,
    thrust_margins_N: Sequence[float] = (0.0, 0.05, 0.1, 0.2, 0.3, 0.5),
    angle_margins_deg: Sequence[float] = (0.0, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0),
    criterion: str = "samples",
    lifting: str = "full",
    kappa_method: str = "exact",
    duration: float | None = None,
    plant_options: Mapping[str, Any] | None = None,
    cache: CacheSetting = None,
) -> dict[str, Any]:
    """Smallest design margin on a grid that keeps the governed flights inside the true envelope.

    The search starts at the smallest grid values and, after each evaluation, raises to the next
    grid value only the margin(s) of the constraint kind(s) still violated (thrust, angle): a
    violated thrust limit is not fixed by an angle margin and vice versa, so this ascent reaches
    the smallest restoring point along each axis with one set design per step (cached).

    Parameters
    ----------
    params : QuadrotorParameters
        Base parameters (their own margins are replaced by the grid's).
    scenarios : iterable of Scenario or str
        Governed flights that must all keep the envelope (default paper-b and paper-c).
    plant : str
        Plant name (default ``"nonlinear"``).
    thrust_margins_N, angle_margins_deg : sequence of float
        The grid, ascending, N and deg.
    criterion : {"samples", "intersample"}
        ``"samples"``: no sample violation (the summary's ``violations == 0``); ``"intersample"``:
        additionally no excursion between samples beyond ``VIOLATION_TOL``.
    lifting, kappa_method, duration, plant_options, cache
        As for :func:`plant_comparison`.

    Returns
    -------
    dict
        ``restored`` (bool), ``thrust_margin_N``, ``angle_margin_deg`` (the restoring pair, or the
        last tried when none restored), ``rows`` (the flight rows at that pair) and ``tried``: per
        grid point evaluated, ``thrust_margin_N, angle_margin_deg, violations,
        max_thrust_violation_N, max_angle_violation_deg, max_intersample_violation, design_seconds,
        rms_tracking_error_m`` (the largest over the scenarios).
    """
    if criterion not in ("samples", "intersample"):
        raise ConfigError(f"'criterion' must be 'samples' or 'intersample', got {criterion!r}.")
    tm = sorted(float(x) for x in thrust_margins_N)
    am = sorted(float(x) for x in angle_margins_deg)
    if not tm or not am:
        raise ConfigError("The margin grids must not be empty.")
    specs = [_scenario(s) for s in scenarios]
    i = j = 0
    tried: list[dict[str, Any]] = []
    while True:
        p = tightened(params, tm[i], am[j])
        t0 = time.perf_counter()
        design = design_envelope(p, lifting, cache=cache)
        design_s = time.perf_counter() - t0
        rows = plant_comparison(
            p, specs, [plant], governed=(True,), design=design, kappa_method=kappa_method,
            duration=duration, plant_options={plant: dict(plant_options or {})},
        )
        thrust_bad, angle_bad = _violated_kinds(rows, criterion)
        tried.append({
            "thrust_margin_N": tm[i],
            "angle_margin_deg": am[j],
            "violations": int(sum(r["violations"] for r in rows)),
            "max_thrust_violation_N": max(r["max_thrust_violation_N"] for r in rows),
            "max_angle_violation_deg": max(r["max_angle_violation_deg"] for r in rows),
            "max_intersample_violation": max((r["max_intersample_violation"] or 0.0) for r in rows),
            "rms_tracking_error_m": max(r["rms_tracking_error_m"] for r in rows),
            "design_seconds": design_s,
        })  # fmt: skip
        if not (thrust_bad or angle_bad):
            return {"restored": True, "thrust_margin_N": tm[i], "angle_margin_deg": am[j], "rows": rows, "tried": tried}
        ni = i + 1 if thrust_bad else i
        nj = j + 1 if angle_bad else j
        if ni >= len(tm) or nj >= len(am):
            return {"restored": False, "thrust_margin_N": tm[i], "angle_margin_deg": am[j], "rows": rows, "tried": tried}
        i, j = ni, nj
