"""The demo's campaign: randomised flights on the design and nonlinear plants, as a report section.

:func:`demo_campaign` runs one campaign (the nominal design, the design and nonlinear plants,
every trajectory kind, a quarter of the cases in still air and the rest in constant, stepped or
Dryden wind) and returns its Markdown section and figure paths, for :func:`refgov.jobs.report.run_demo`.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from refgov.quadrotor.wind_spec import short_wind
from refgov.base.formatting import format_cell
from refgov.jobs.campaign.engine import run_campaign
from refgov.jobs.campaign.outputs import group_stats
from refgov.jobs.campaign.spec import CampaignSpec, fastest_implementation
from refgov.quadrotor.parameters import QuadrotorParameters

__all__ = ["DEMO_CASES", "DEMO_DURATION_S", "demo_campaign", "demo_spec"]

#: Cases of the demo's campaign (each flown on both plants: twice as many flights).
DEMO_CASES: int = 1000
#: Length of each demo flight, s.
DEMO_DURATION_S: float = 10.0
#: The demo's winds: kinds and ranges (m/s).
DEMO_WIND: dict[str, Any] = {"kinds": ["none", "constant", "steps", "dryden"],
                             "constant": [0.0, 1.5], "steps": [0.0, 1.5], "dryden": [0.0, 0.8]}


def demo_spec(params: QuadrotorParameters, count: int = DEMO_CASES,
              duration_s: float = DEMO_DURATION_S, seed: int = 2026) -> CampaignSpec:
    """The demo's campaign for the vehicle ``params``."""
    return CampaignSpec.from_mapping({
        "count": count, "seed": seed, "duration_s": duration_s,
        "plants": ["design", "nonlinear"], "designs": ["nominal"],
        "parameters": params.to_dict(), "wind": DEMO_WIND,
        "implementation": fastest_implementation(),
    })


def _fmt(value: Any, spec: str = "{:.3g}") -> str:
    return format_cell(value, spec)


def demo_campaign(
    params: QuadrotorParameters,
    out: str | os.PathLike[str],
    *,
    count: int = DEMO_CASES,
    duration_s: float = DEMO_DURATION_S,
    workers: int = 2,
    relative_to: str | os.PathLike[str] | None = None,
    progress: bool = False,
    cache_dir: str | os.PathLike[str] | None = None,
    client: Any = None,
) -> tuple[str, list[Path]]:
    """Run the demo's campaign into ``out`` and return ``(markdown, figure paths)``.

    Parameters
    ----------
    params
        The base vehicle.
    out
        The campaign's folder (resumed if it holds this campaign already).
    count, duration_s
        Cases (each flown on both plants) and flight length, s.
    workers
        Processes of the embedded Dask cluster.
    relative_to
        Folder the Markdown's links are relative to (default: ``out``'s parent, where the
        report lives).
    progress
        Show the progress bar.
    cache_dir
        Cache of the set designs (default: the per-user cache).
    client
        An existing :class:`distributed.Client` to run on (left open) instead of a new cluster.
    """
    out = Path(out)
    base = Path(relative_to) if relative_to is not None else out.parent
    spec = demo_spec(params, count, duration_s)
    outcome = run_campaign(spec, out, workers=workers, progress=progress, cache_dir=cache_dir,
                           client=client)
    s = outcome.summary
    rows = outcome.rows
    lines = [
        "## Verification campaign: randomised flights",
        "",
        f"{s['completed_flights']} flights of {duration_s:g} s ({count} random cases, each on the "
        "design and the nonlinear plant, nominal design): circles, ramps, lemniscates and "
        "minimum-snap paths through random waypoints, random start offsets up to 0.5 m, and "
        "winds drawn from still air, constant (up to 1.5 m/s), stepped (up to 1.5 m/s per axis) "
        "and Dryden gusts (up to 0.8 m/s rms). The nominal sets know nothing of the wind, so "
        "only the still-air flights on the design plant are covered by the guarantee; every "
        "flight is judged against the true envelope at the samples and between them "
        f"({s['flight_seconds']:.1f} s of flying on {s['workers']} workers, "
        f"{_fmt(s['flights_per_second'], '{:.0f}')} flights/s, implementation "
        f"`{spec.implementation}`).",
        "",
        "| plant | wind | flights | refused starts | with violations | worst thrust margin [N] | "
        "worst angle margin [deg] | largest violation between samples |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for plant in spec.plants:
        for wind in spec.wind_kinds:
            group = [r for r in rows if r["plant"] == plant and r["wind_kind"] == wind]
            if not group:
                continue
            g = group_stats(group)
            lines.append(
                f"| {plant} | {wind} | {g['flights']} | {g['refused']} | {g['with_violations']} | "
                f"{_fmt(g['worst_thrust_margin_N'])} | {_fmt(g['worst_angle_margin_deg'])} | "
                f"{_fmt(g['max_intersample_violation'])} |"
            )
    worst = [w for w in s["worst_flights"] if w["violations"] > 0][:3]
    if worst:
        lines += ["", f"Worst flights (replay one with `refgov simulate --campaign {out} --flight ID`):", ""]
        for w in worst:
            lines.append(f"- `{w['flight_id']}`: {w['plant']} plant, {w['trajectory']}, wind "
                         f"`{short_wind(w['wind'])}`, {int(w['violations'])} violating samples, worst angle "
                         f"margin {_fmt(w['worst_angle_margin_deg'])} deg")
    figures = [out / "figures" / f"{stem}.png" for stem in ("worst_margin", "violations")]
    figures = [f for f in figures if f.exists()]
    lines.append("")
    for f in figures:
        lines += [f"![{f.stem}]({os.path.relpath(f, base)})", ""]
    return "\n".join(lines), figures
