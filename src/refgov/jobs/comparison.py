"""The alternatives side by side: what the lifting buys, a command governor, an autopilot's clamp,
an explicit reference governor and a CBF-QP filter.

:func:`comparison_section` flies every scenario of :data:`COMPARISON_SCENARIOS` on every plant
of :data:`COMPARISON_PLANTS` under every policy of :data:`COMPARISON_POLICIES`
(:func:`refgov.flight.policies.make_policy`), judges each flight with
:func:`refgov.flight.metrics.flight_metrics`, draws paper-c's paths under every policy on the same axes,
runs the envelope map (:func:`refgov.jobs.sweep.run_sweep`) once per set-based governor, and returns
the report's section as Markdown (figures written below ``out``, linked relative to it).

Every set-based policy (``rg``, ``cg``, ``linear-rg``) is flown on each design of ``designs``
(by default the nominal one, labelled ``nominal``; a robust design is one more entry), the
others (``clamp``, ``none``, ``erg``, ``cbf``) once. :func:`policy_summary` gives every policy
the same metrics over its flights (failure rate, violating samples, worst margins, rms error,
intervention rate and mean ``|v - v_nom|``, step costs), :func:`policy_table` as Markdown.

This module is long because it is one study: the flights, the per-policy summary, the envelope
maps, the heavier vehicles and the section's Markdown.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from refgov.base.formatting import format_cell, markdown_table
from refgov.io.cache import CacheSetting
from refgov.base.errors import RefgovError
from refgov.flight.metrics import flight_metrics
from refgov.base.options import GovernorName, PlantName, choose
from refgov.quadrotor.design import EnvelopeDesign, design_envelope
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.flight.policies import SET_GOVERNORS, make_policy
from refgov.io.results import save_figure
from refgov.quadrotor.scenarios import get_scenario
from refgov.flight.simulation import SimulationResult, simulate

__all__ = [
    "COMPARISON_PLANTS",
    "COMPARISON_POLICIES",
    "COMPARISON_SCENARIOS",
    "ENVELOPE_GOVERNORS",
    "ENVELOPE_RADII",
    "comparison_flights",
    "comparison_section",
    "envelope_rates",
    "paths_figure",
    "policy_summary",
    "policy_table",
]

#: The scenarios compared (the paper's B and C, the ramp and the two new paths).
COMPARISON_SCENARIOS: tuple[str, ...] = ("paper-b", "paper-c", "ramp", "lemniscate", "square")
#: The plants flown (RotorPy can be added: it is optional).
COMPARISON_PLANTS: tuple[str, ...] = ("design", "nonlinear")
#: Every policy.
COMPARISON_POLICIES: tuple[str, ...] = ("rg", "cg", "linear-rg", "clamp", "none", "erg", "cbf")
#: The governors of the envelope map, and its radii (m).
ENVELOPE_GOVERNORS: tuple[str, ...] = ("rg", "cg", "linear-rg", "erg", "cbf")
ENVELOPE_RADII: tuple[float, ...] = (1.0, 1.8, 2.5)

#: Columns of the flight tables: key of the row, heading, format.
_COLUMNS = (
    ("violations", "violating samples", "{}"),
    ("rms_tracking_error_last_5s_m", "rms error, last 5 s [m]", "{:.3f}"),
    ("final_mean_radius_m", "final radius [m]", "{:.3f}"),
    ("governor_active_fraction", "active fraction", "{:.3f}"),
    ("intervention_rate", "intervention rate", "{:.3f}"),
    ("mean_reference_change_mps", "mean abs(v - v_nom) [m/s]", "{:.3f}"),
    ("worst_thrust_margin_N", "worst thrust margin [N]", "{:.3f}"),
    ("worst_angle_margin_deg", "worst angle margin [deg]", "{:.2f}"),
    ("step_us_median", "step median [us]", "{:.1f}"),
    ("step_us_p99", "step p99 [us]", "{:.0f}"),
    ("step_us_max", "step worst [us]", "{:.0f}"),
    ("max_tilt_deg", "max tilt [deg]", "{:.1f}"),
    ("saturated_samples", "saturated samples", "{}"),
)


def _fly(
    params: QuadrotorParameters,
    scenario: str,
    plant: str,
    policy_name: str,
    design: EnvelopeDesign | None,
    design_label: str,
    linear_design: Any,
) -> tuple[dict[str, Any], dict[str, np.ndarray] | None]:
    """One flight and its table row (runs in a worker process); paper-c's path too."""
    from refgov.flight.plants import make_plant

    spec = get_scenario(scenario)
    trajectory = spec.trajectory()
    policy = make_policy(policy_name, design, params, trajectory=trajectory,
                         linear_design=linear_design)
    try:
        result = simulate(params, trajectory, spec.initial_state(params), spec.duration, policy,
                          scenario=spec.name, plant=make_plant(plant, params))
    except RefgovError as exc:  # e.g. a plant that tipped over: a result of its own
        row = {key: None for key, _, _ in _COLUMNS}
        row.update(scenario=scenario, plant=plant, policy=policy_name, label=getattr(policy, "label", policy_name),
                   design=design_label, failed=str(exc))
        return row, None
    return _row(result, scenario, plant, policy_name, design_label, policy), (
        _path(result) if scenario == "paper-c" else None)


def _row(result: SimulationResult, scenario: str, plant: str, policy_name: str,
         design_label: str | None, policy: Any) -> dict[str, Any]:
    m = flight_metrics(result)
    governor = getattr(policy, "governor", None)
    return {
        "scenario": scenario,
        "plant": plant,
        "policy": policy_name,
        "label": result.governor,
        "design": design_label,
        "violations": m["violations"],
        "rms_tracking_error_m": m["rms_tracking_error_m"],
        "rms_tracking_error_last_5s_m": m["rms_tracking_error_final_window_m"],
        "final_mean_radius_m": m["final_mean_radius_m"],
        "governor_active_fraction": m["governor_active_fraction"],
        "intervention_rate": m["intervention_rate"],
        "mean_reference_change_mps": m["mean_reference_change_mps"],
        "worst_thrust_margin_N": m["worst_thrust_margin_N"],
        "worst_angle_margin_deg": math.degrees(m["worst_angle_margin_rad"]),
        "step_us_median": m["rg_step_us_median"],
        "step_us_p99": m["rg_step_us_p99"],
        "step_us_max": m["rg_step_us_max"],
        "period_us": result.params.Ts * 1e6,
        "max_tilt_deg": math.degrees(m["max_tilt_rad"]),
        "min_rotor_thrust_N": m["min_rotor_thrust_N"],
        "max_rotor_thrust_N": m["max_rotor_thrust_N"],
        "saturated_samples": m["saturated_samples"],
        "inadmissible_steps": getattr(policy, "inadmissible_steps", None),
        "uncertified_steps": getattr(governor, "uncertified_steps", None),
        "backtracked_steps": getattr(policy, "backtracked_steps", None),
        "qp_solved_steps": getattr(policy, "solved_steps", None),
        "failed": None,
    }


def _path(result: SimulationResult) -> dict[str, np.ndarray]:
    return {"xy": result.s[:, :2].copy(), "ref": result.ref.copy(), "label": np.array(result.governor)}


def _design_label(label: str | None, policy: str) -> str:
    return policy if label in (None, "nominal") else f"{policy} ({label})"


def comparison_flights(
    params: QuadrotorParameters,
    *,
    scenarios: Sequence[str] = COMPARISON_SCENARIOS,
    plants: Sequence[str] = COMPARISON_PLANTS,
    policies: Sequence[str] = COMPARISON_POLICIES,
    designs: Mapping[str, EnvelopeDesign] | None = None,
    workers: int = 2,
    cache: CacheSetting = None,
) -> tuple[list[dict[str, Any]], dict[tuple[str, str], dict[str, np.ndarray]]]:
    """Fly every scenario x plant x policy (x design for the set-based policies).

    Parameters
    ----------
    params
        The vehicle.
    scenarios, plants, policies
        What to fly (names of :func:`refgov.quadrotor.scenarios.get_scenario`, :class:`refgov.base.options.PlantName`
        and :class:`refgov.base.options.GovernorName`).
    designs
        Label -> set design of ``params``'s vehicle (default ``{"nominal": design_envelope(params)}``).
    workers
        Processes flying at once (1: in this process).
    cache
        Set cache, as for :func:`refgov.quadrotor.design.design_envelope`.

    Returns
    -------
    rows : list of dict
        One per flight, in the order scenario, plant, policy, design.
    paths : dict
        ``(plant, row label) -> {"xy", "ref", "label"}`` of paper-c's flights.
    """
    from refgov.quadrotor.linear_design import linear_envelope_design

    plants = [choose(PlantName, p, "plant").value for p in plants]
    policies = [choose(GovernorName, p, "governor").value for p in policies]
    if designs is None:
        designs = {"nominal": design_envelope(params, cache=cache)}
    for label, design in designs.items():
        if design.params.fingerprint() != params.fingerprint():
            raise ValueError(f"design {label!r} belongs to another vehicle")
    linear = {label: linear_envelope_design(params, design=d, cache=cache)
              for label, d in designs.items()} if "linear-rg" in policies else {}
    jobs = []
    for scenario in scenarios:
        for plant in plants:
            for policy in policies:
                targets = designs.items() if policy in SET_GOVERNORS else [(None, None)]
                for label, design in targets:
                    jobs.append((params, scenario, plant, policy, design, label,
                                 linear.get(label) if policy == "linear-rg" else None))
    if workers <= 1:
        outputs = [_fly(*job) for job in jobs]
    else:
        from refgov.base.interrupts import process_pool

        with process_pool(workers) as pool:  # stopped at once on Ctrl-C or an error
            outputs = list(pool.map(_fly, *zip(*jobs)))
    rows, paths = [], {}
    for (row, path), job in zip(outputs, jobs):
        row["name"] = _design_label(job[5], job[3])
        rows.append(row)
        if path is not None:
            paths[(row["plant"], row["name"])] = path
    return rows, paths


def envelope_rates(
    params: QuadrotorParameters,
    out: str | Path,
    *,
    governors: Sequence[str] = ENVELOPE_GOVERNORS,
    radii: Sequence[float] = ENVELOPE_RADII,
    rates: Sequence[float] | None = None,
    workers: int = 2,
    cache_dir: str | Path | None = None,
    progress: bool = False,
) -> dict[str, dict[float, float | None]]:
    """The envelope map's largest tracked rate per governor and radius (one sweep each).

    The sweeps (:func:`refgov.jobs.sweep.run_sweep`, resumable) write to ``out/sweep-<governor>``
    and share one local Dask cluster.

    Returns
    -------
    dict
        ``governor -> {radius: largest tracked rate (rad/s) or None}``, plus ``"physical"``:
        the 25-deg boundary of each radius (:func:`refgov.jobs.sweep.physics.feasible_rate`).
    """
    from refgov.jobs.sweep import SweepSpec, run_sweep
    from refgov.jobs.sweep.engine import _connect
    from refgov.jobs.sweep.physics import feasible_rate

    kwargs: dict[str, Any] = {"radius": tuple(radii)}
    if rates is not None:
        kwargs["rate"] = tuple(rates)
    out = Path(out)
    table: dict[str, dict[float, float | None]] = {}
    with _connect(None, workers, None) as (client, _address):
        for name in governors:
            spec = SweepSpec(governor=choose(GovernorName, name, "governor").value, **kwargs)
            outcome = run_sweep(spec, params, out / f"sweep-{name}", client=client,
                                progress=progress, cache_dir=cache_dir, figures=False)
            table[name] = {float(e["radius_m"]): e["largest_tracked_rate_rad_s"]
                           for e in outcome.summary["envelope"]}
    table["physical"] = {float(R): feasible_rate(R, params) for R in radii}
    return table


#: Colour and line style per policy (linear-rg dashed: on this vehicle it often flies rg's path).
_STYLES = {"rg": ("tab:blue", "-"), "cg": ("tab:green", "-"), "linear-rg": ("tab:purple", "--"),
           "clamp": ("tab:red", "-"), "none": ("tab:orange", "-"), "erg": ("tab:brown", "-"),
           "cbf": ("tab:cyan", "-")}


def paths_figure(paths: Mapping[tuple[str, str], Mapping[str, np.ndarray]], plants: Sequence[str]) -> Any:
    """paper-c's paths under every policy, one panel per plant, all policies on the same axes."""
    from refgov.base.extras import require

    require("matplotlib", "plots", "Drawing figures")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5.6 * len(plants), 5.4), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(plants), squeeze=False)).ravel()
    for ax, plant in zip(axes, plants):
        drawn = [(name, p) for (pl, name), p in paths.items() if pl == plant]
        if drawn:
            ref = drawn[0][1]["ref"]
            ax.plot(ref[:, 0], ref[:, 1], "--", color="0.35", lw=1.2, label="reference")
        for name, p in drawn:
            base = name.split(" ")[0]
            color, style = _STYLES.get(base, (None, "-"))
            ax.plot(p["xy"][:, 0], p["xy"][:, 1], lw=1.1, color=color,
                    ls=style if name == base else ":", label=name)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
        ax.set_title(f"paper-c under every policy ({plant} plant)")
    return fig


def _fmt(fmt: str, value: Any) -> str:
    return format_cell(value, fmt)


def flights_table(rows: Sequence[Mapping[str, Any]], plant: str) -> str:
    """Markdown table of the flights on one plant."""
    head = "| scenario | policy | " + " | ".join(c[1] for c in _COLUMNS) + " |"
    lines = [head, "|" + "---|" * (2 + len(_COLUMNS))]
    notes = []
    for r in rows:
        if r["plant"] == plant:
            cells = [_fmt(fmt, r.get(key)) for key, _, fmt in _COLUMNS]
            if r.get("failed"):
                cells[0] = "failed*"
                notes.append(f"\\* {r['scenario']}, {r['name']}: {r['failed']}")
            worst, period = r.get("step_us_max"), r.get("period_us")
            if worst is not None and period is not None and worst > period:
                at = [key for key, _, _ in _COLUMNS].index("step_us_max")
                cells[at] += " (!)"
                notes.append(f"(!) {r['scenario']}, {r['name']}: the worst step, {worst / 1000:.1f} ms, "
                             f"is longer than the {period / 1000:g} ms sample period (wall clock on "
                             "this machine, its preemptions included; a flight controller must "
                             "meet the period on every step).")
            lines.append(f"| {r['scenario']} | {r['name']} | " + " | ".join(cells) + " |")
    return "\n".join(lines + ([""] + notes if notes else []))


def policy_summary(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The same metrics for every policy (row ``name``) on every plant, over its flights.

    A flight *fails* when it has a violating sample or did not finish (``failed``: an error such
    as an infeasible CBF-QP, or a plant that tipped over). Per (plant, policy): ``flights``,
    ``errors`` (flights that did not finish), ``failure_rate``, ``violating_samples`` (summed),
    the worst thrust and angle margins (the minimum), the mean rms error, the mean intervention
    rate and mean ``|v - v_nom|``, and the step costs: the median of the flights' medians, the
    largest p99 and the worst step.
    """
    def values(group: Sequence[Mapping[str, Any]], key: str) -> list[float]:
        return [float(r[key]) for r in group if r.get(key) is not None and not r.get("failed")]

    def mean(xs: list[float]) -> float | None:
        return float(np.mean(xs)) if xs else None

    out = []
    keys = list(dict.fromkeys((r["plant"], r["name"]) for r in rows))
    for plant, name in keys:
        group = [r for r in rows if r["plant"] == plant and r["name"] == name]
        errors = sum(1 for r in group if r.get("failed"))
        failing = sum(1 for r in group if r.get("failed") or (r.get("violations") or 0) > 0)
        thrust, angle = values(group, "worst_thrust_margin_N"), values(group, "worst_angle_margin_deg")
        medians, p99, worst = (values(group, k) for k in ("step_us_median", "step_us_p99", "step_us_max"))
        out.append({
            "plant": plant, "policy": name, "flights": len(group), "errors": errors,
            "failure_rate": failing / len(group),
            "violating_samples": int(sum(values(group, "violations"))),
            "worst_thrust_margin_N": min(thrust) if thrust else None,
            "worst_angle_margin_deg": min(angle) if angle else None,
            "rms_tracking_error_m": mean(values(group, "rms_tracking_error_m")),
            "intervention_rate": mean(values(group, "intervention_rate")),
            "mean_reference_change_mps": mean(values(group, "mean_reference_change_mps")),
            "step_us_median": float(np.median(medians)) if medians else None,
            "step_us_p99": max(p99) if p99 else None,
            "step_us_max": max(worst) if worst else None,
        })
    return out


#: Columns of the per-policy table: key, heading, format.
_SUMMARY_COLUMNS = (
    ("flights", "flights", "{}"),
    ("errors", "errors", "{}"),
    ("failure_rate", "failure rate", "{:.2f}"),
    ("violating_samples", "violating samples", "{}"),
    ("worst_thrust_margin_N", "worst thrust margin [N]", "{:.3f}"),
    ("worst_angle_margin_deg", "worst angle margin [deg]", "{:.2f}"),
    ("rms_tracking_error_m", "mean rms error, whole flight [m]", "{:.3f}"),
    ("intervention_rate", "intervention rate", "{:.3f}"),
    ("mean_reference_change_mps", "mean abs(v - v_nom) [m/s]", "{:.3f}"),
    ("step_us_median", "step median [us]", "{:.1f}"),
    ("step_us_p99", "step p99 [us]", "{:.0f}"),
    ("step_us_max", "step worst [us]", "{:.0f}"),
)


def policy_table(summary: Sequence[Mapping[str, Any]]) -> str:
    """Markdown table of :func:`policy_summary`."""
    return markdown_table((("plant", "plant"), ("policy", "policy")), _SUMMARY_COLUMNS, summary)


def envelope_table(table: Mapping[str, Mapping[float, float | None]]) -> str:
    """Markdown table of the largest tracked rate per governor and radius."""
    radii = sorted(table["physical"])
    lines = ["| governor | " + " | ".join(f"R = {R:g} m" for R in radii) + " |",
             "|" + "---|" * (1 + len(radii))]
    for name, by_radius in table.items():
        label = "physical 25-deg boundary" if name == "physical" else name
        cells = [_fmt("{:.2f}", by_radius.get(R)) for R in radii]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _find(rows: Sequence[Mapping[str, Any]], scenario: str, plant: str, name: str) -> Mapping[str, Any] | None:
    return next((r for r in rows if r["scenario"] == scenario and r["plant"] == plant
                 and r["name"] == name), None)


def measured_goals(rows: Sequence[Mapping[str, Any]],
                   envelope: Mapping[str, Mapping[float, float | None]] | None) -> list[str]:
    """The issue's measured goals, one sentence each, from the flights and the envelope map."""
    out = []
    rg, cg = _find(rows, "paper-c", "design", "rg"), _find(rows, "paper-c", "design", "cg")
    if rg and cg and not rg.get("failed") and not cg.get("failed"):
        out.append(
            f"- **cg against rg on paper-c (design plant):** final radius "
            f"{cg['final_mean_radius_m']:.3f} m against {rg['final_mean_radius_m']:.3f} m "
            f"({cg['final_mean_radius_m'] - rg['final_mean_radius_m']:+.3f} m, commanded 1.8 m), "
            f"rms error {cg['rms_tracking_error_last_5s_m']:.3f} m against {rg['rms_tracking_error_last_5s_m']:.3f} m "
            f"({cg['rms_tracking_error_last_5s_m'] - rg['rms_tracking_error_last_5s_m']:+.3f} m); violating samples "
            f"{cg['violations']} and {rg['violations']}.")
    lin = [(r, _find(rows, r["scenario"], "design", "rg")) for r in rows
           if r["plant"] == "design" and r["name"] == "linear-rg" and not r.get("failed")]
    lin = [(a, b) for a, b in lin if b is not None and not b.get("failed")]
    if lin:
        worst = max(lin, key=lambda p: p[0]["rms_tracking_error_last_5s_m"] - p[1]["rms_tracking_error_last_5s_m"])
        thrust = max(lin, key=lambda p: p[0]["min_rotor_thrust_N"] - p[1]["min_rotor_thrust_N"])
        text = (f"- **The conservatism of linear-rg (design plant, this vehicle):** its rms error "
                f"exceeds rg's by at most "
                f"{worst[0]['rms_tracking_error_last_5s_m'] - worst[1]['rms_tracking_error_last_5s_m']:.4f} m "
                f"({worst[0]['scenario']}); its lowest rotor thrust stays up to "
                f"{thrust[0]['min_rotor_thrust_N'] - thrust[1]['min_rotor_thrust_N']:.3f} N above rg's "
                f"({thrust[0]['scenario']}): the tilt limit binds before the thrust limits do, and "
                f"the interval it gives up on the thrusts costs only start-up transients.")
        if envelope and "linear-rg" in envelope and "rg" in envelope:
            parts = [f"R = {R:g} m: {_fmt('{:.2f}', envelope['linear-rg'].get(R))} against "
                     f"{_fmt('{:.2f}', envelope['rg'].get(R))} rad/s"
                     for R in sorted(envelope["rg"])]
            text += " Largest tracked rate, " + "; ".join(parts) + "."
        out.append(text)
    clamp_rows = [r for r in rows if r["plant"] == "nonlinear" and r["name"] == "clamp"]
    if clamp_rows:
        parts = [f"{r['scenario']}: the flight failed ({r['failed']})" if r.get("failed") else
                 f"{r['scenario']}: {r['violations']} violating samples, max tilt "
                 f"{r['max_tilt_deg']:.1f} deg, {r['saturated_samples']} saturated, rms error "
                 f"{r['rms_tracking_error_last_5s_m']:.3f} m" for r in clamp_rows]
        out.append("- **clamp on the nonlinear plant:** " + "; ".join(parts) + ".")
    erg = _find(rows, "paper-c", "design", "erg")
    if rg and erg and not rg.get("failed") and not erg.get("failed"):
        out.append(
            f"- **erg against rg on paper-c (design plant):** final radius "
            f"{erg['final_mean_radius_m']:.3f} m against {rg['final_mean_radius_m']:.3f} m, rms error "
            f"{erg['rms_tracking_error_m']:.3f} m against {rg['rms_tracking_error_m']:.3f} m; "
            f"violating samples {erg['violations']} and {rg['violations']}.")
    cbf_rows = [r for r in rows if r["name"] == "cbf"]
    if cbf_rows:
        parts = []
        for plant in dict.fromkeys(r["plant"] for r in cbf_rows):
            mine = [r for r in cbf_rows if r["plant"] == plant]
            bad = [r for r in mine if r.get("failed") or (r.get("violations") or 0) > 0]
            margins = [r["worst_thrust_margin_N"] for r in mine if r.get("worst_thrust_margin_N") is not None]
            angles = [r["worst_angle_margin_deg"] for r in mine if r.get("worst_angle_margin_deg") is not None]
            parts.append(
                f"{plant} plant: {len(bad)} of {len(mine)} flights fail "
                f"({sum(1 for r in mine if r.get('failed'))} with an error), "
                f"{sum(r.get('violations') or 0 for r in mine)} violating samples, worst margins "
                f"{_fmt('{:.3f}', min(margins) if margins else None)} N and "
                f"{_fmt('{:.2f}', min(angles) if angles else None)} deg")
        out.append("- **cbf, a continuous-time filter sampled at Ts:** " + "; ".join(parts) + ".")
    for other in ("cg", "erg", "cbf"):
        if envelope and other in envelope and "rg" in envelope:
            parts = [f"R = {R:g} m: {_fmt('{:.2f}', envelope[other].get(R))} against "
                     f"{_fmt('{:.2f}', envelope['rg'].get(R))} rad/s" for R in sorted(envelope["rg"])]
            out.append(f"- **Largest tracked rate, {other} against rg:** " + "; ".join(parts) + ".")
    return out


def largest_linear_mass(params: QuadrotorParameters, low: float, high: float,
                        resolution: float = 0.01) -> float | None:
    """The largest mass (kg, to ``resolution``) in ``[low, high]`` for which ``O_inf,L`` exists.

    The interval-linearised thrust rows exclude hover once the bilinear terms' range over
    ``O_inf,Z1``'s box exceeds the thrust margin (:func:`refgov.quadrotor.linear_design.
    compute_linear_design` raises); that range grows with the mass. Bisection on that test,
    assuming it changes once on ``[low, high]``; None when even ``low`` fails.
    """
    from refgov.base.errors import ConfigError
    from refgov.quadrotor.linear_design import compute_linear_design

    def exists(mass: float) -> bool:
        try:
            compute_linear_design(params.replace(m=mass))
        except ConfigError:
            return False
        return True

    if not exists(low):
        return None
    if exists(high):
        return high
    while high - low > resolution:
        middle = 0.5 * (low + high)
        low, high = (middle, high) if exists(middle) else (low, middle)
    return low


def heavier_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """Markdown table of the heavier vehicles' flights (design plant)."""
    head = "| mass [kg] | scenario | policy | violating samples | rms error [m] | final radius [m] | active fraction | T min [N] | T max [N] |"
    lines = [head, "|" + "---|" * 9]
    for r in rows:
        lines.append(
            f"| {r['mass_kg']:g} | {r['scenario']} | {r['name']} | {_fmt('{}', r['violations'])} | "
            f"{_fmt('{:.3f}', r['rms_tracking_error_last_5s_m'])} | {_fmt('{:.3f}', r['final_mean_radius_m'])} | "
            f"{_fmt('{:.3f}', r['governor_active_fraction'])} | {_fmt('{:.2f}', r.get('min_rotor_thrust_N'))} | "
            f"{_fmt('{:.2f}', r.get('max_rotor_thrust_N'))} |")
    return "\n".join(lines)


def comparison_section(
    params: QuadrotorParameters,
    out: str | Path,
    *,
    scenarios: Sequence[str] = COMPARISON_SCENARIOS,
    plants: Sequence[str] = COMPARISON_PLANTS,
    policies: Sequence[str] = COMPARISON_POLICIES,
    designs: Mapping[str, EnvelopeDesign] | None = None,
    sweep: bool = True,
    sweep_rates: Sequence[float] | None = None,
    heavier_masses: Sequence[float] = (1.4,),
    workers: int = 2,
    cache: CacheSetting = None,
    progress: bool = False,
    collect: dict[str, Any] | None = None,
    sweep_radii: Sequence[float] = ENVELOPE_RADII,
) -> str:
    """The report's comparison section (Markdown), with its figure written below ``out``.

    Parameters
    ----------
    params
        The vehicle.
    out
        The report's folder: the figure goes to ``out/comparison/paper-c-paths.png`` (linked
        relative to ``out``), the sweeps to ``out/comparison/sweep-<governor>``.
    scenarios, plants, policies
        What to fly (defaults: :data:`COMPARISON_SCENARIOS`, :data:`COMPARISON_PLANTS`,
        :data:`COMPARISON_POLICIES`).
    designs
        Label -> set design; the set-based policies fly each (default: the nominal design).
        A robust design is one more entry, e.g. ``{"nominal": d, "robust": r}``.
    sweep, sweep_rates, sweep_radii
        Run the envelope map for rg, cg, linear-rg, erg and cbf (those in ``policies``) on
        ``sweep_radii`` (default :data:`ENVELOPE_RADII`); rates default to the sweep's
        0.5..2.5 rad/s in steps of 0.1.
    workers
        Processes for the flights and the sweeps.
    cache
        Set cache (``True``: the per-user folder, as the command line).
    heavier_masses
        Masses (kg) of heavier vehicles on which rg, linear-rg and cg fly paper-b and paper-c
        (design plant): where the thrust limits bind, what the lifting buys; with the largest
        mass for which a linear design exists at all (searched up to the heaviest vehicle whose
        hover fits ``T_max``). Empty: left out.
    progress
        Show the sweeps' progress bars.
    collect
        When given, filled with the numbers behind the text: ``rows`` (every flight),
        ``policies`` (:func:`policy_summary`), ``envelope`` and ``heavier`` (for ``--json``).

    Returns
    -------
    str
        Markdown: the flight tables per plant, the measured goals, the figure, the envelope table.
    """
    out = Path(out)
    folder = out / "comparison"
    folder.mkdir(parents=True, exist_ok=True)
    rows, paths = comparison_flights(params, scenarios=scenarios, plants=plants, policies=policies,
                                     designs=designs, workers=workers, cache=cache)
    figure = None
    if paths:
        figure = save_figure(paths_figure(paths, [p for p in plants if any(k[0] == p for k in paths)]),
                             folder / "paper-c-paths.png")
    envelope = None
    if sweep:
        from refgov.io.cache import resolve_cache_dir

        folder_cache = resolve_cache_dir(cache)
        envelope = envelope_rates(
            params, folder, governors=[g for g in ENVELOPE_GOVERNORS if g in policies],
            radii=tuple(sweep_radii), rates=sweep_rates, workers=workers,
            cache_dir=None if folder_cache is None else str(folder_cache), progress=progress)
    heavy_rows: list[dict[str, Any]] = []
    for mass in heavier_masses:
        vehicle = params.replace(m=float(mass))
        vehicle_design = design_envelope(vehicle, cache=cache)
        found, _ = comparison_flights(
            vehicle, scenarios=("paper-b", "paper-c"), plants=("design",),
            policies=[p for p in ("rg", "linear-rg", "cg") if p in policies],
            designs={"nominal": vehicle_design}, workers=workers, cache=cache)
        heavy_rows += [dict(r, mass_kg=float(mass)) for r in found]
    limit = None
    if heavier_masses:
        hover_limit = 4.0 * params.T_max / params.g * 0.999  # the heaviest vehicle that hovers
        limit = largest_linear_mass(params, params.m, hover_limit)
    lines = [
        "## The alternatives side by side",
        "",
        f"Each scenario ({', '.join(scenarios)}) flown under every policy: `rg` (the paper's "
        "governor on O_inf,Z), `cg` "
        "(the admissible reference closest to the nominal one on the same O_inf,Z, "
        "`refgov.core.governors.command`), `linear-rg` (the classic governor on an 8-dim MOAS whose "
        "thrust rows bound theta v_x and phi v_y by intervals over O_inf,Z1's box, "
        "`refgov.quadrotor.linear_design`), `clamp` (no governor: the trajectory's acceleration "
        "feedforward capped at g tan(25 deg) per axis, `refgov.quadrotor.clamp`), `none`, `erg` "
        "(the explicit reference governor, `refgov.quadrotor.erg`) and `cbf` (a CBF-QP filter on "
        "the reference, `refgov.quadrotor.cbf`). "
        "Violations are against the true envelope; step costs are the policy's own calls "
        "(sample 0 excluded); the final radius is given for the circles.",
        "",
    ]
    summary = policy_summary(rows)
    lines += ["### Every policy, the same metrics", "",
              "Over the scenarios above, per plant. A flight fails when any sample violates the "
              "envelope or the flight did not finish (an error: e.g. an infeasible CBF-QP); "
              "intervention rate: the share of samples where the applied reference differs from "
              "the nominal one; step costs: the median of the flights' medians, the largest p99, "
              "the worst step.", "", policy_table(summary), ""]
    for plant in plants:
        lines += [f"### {plant} plant", "", flights_table(rows, plant), ""]
    goals = measured_goals(rows, envelope)
    if goals:
        lines += ["### Measured", "", *goals, ""]
    if figure is not None:
        lines += [f"![paper-c under every policy]({figure.relative_to(out).as_posix()})", ""]
    if heavy_rows:
        lines += ["### Where the thrust limits bind: heavier vehicles", "",
                  "The same vehicle with more mass (hover thrust closer to T_max), design plant. "
                  "linear-rg must keep each thrust's linear part away from the band by the whole "
                  "interval of theta v_x and phi v_y over O_inf,Z1's box, which grows with the mass.",
                  "", heavier_table(heavy_rows), ""]
        if limit is not None:
            beyond = limit + 0.05
            try:
                design_envelope(params.replace(m=beyond), cache=cache)
                lifted = (f", while the lifted design still exists at {beyond:.2f} kg (it is exact "
                          f"on the thrusts)")
            except RefgovError as exc:
                lifted = f"; the lifted design fails there too ({exc})"
            lines += [f"A linear design exists up to m = {limit:.2f} kg; beyond, the interval "
                      f"rows exclude hover{lifted}.", ""]
    if envelope is not None:
        lines += ["### Envelope map: the largest tracked rate [rad/s]", "",
                  "From `refgov sweep --governor NAME` (rates 0.5..2.5 rad/s; tracked: rate, speed "
                  "and rms error within 5 %).", "", envelope_table(envelope), ""]
    if collect is not None:
        collect.update(rows=rows, policies=summary, envelope=envelope, heavier=heavy_rows)
    return "\n".join(lines)
