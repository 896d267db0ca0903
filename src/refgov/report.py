"""``refgov demo``: the set design, every scenario with and without the governor, a report.

Writes, below the output folder: ``sets.npz``, one folder per scenario (governed) and per
scenario without governor (``<name>-no-governor``), each with ``timeseries.csv``,
``summary.json`` and ``figures/``, and ``report.md`` that puts the set table and each scenario's
figures and summary beside what the paper reports.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from refgov.quadrotor.design import PAPER_SET_SIZES, EnvelopeDesign
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.results import write_text_atomic
from refgov.runs import ScenarioRun, design_sets, run_scenario, write_run
from refgov.scenarios import SCENARIOS

#: What the paper reports for each scenario (Sec. IV), quoted beside our measurements.
PAPER_CLAIMS: dict[str, str] = {
    "paper-a": "The governor is never activated; the circle is quickly followed (Figs. 1-3).",
    "paper-b": "The governor is active during the start-up transient, keeping thrust and pitch "
    "within their limits, then the circle is tracked (Figs. 4-6).",
    "paper-c": "The governor is frequently active; constraints hold at the cost of tracking; the "
    "drone ends up on smaller, almost circular paths (Figs. 7-9).",
    "ramp": "Not in the paper: the commanded rate grows from 0.5 to 2.5 rad/s over 30 s, past "
    "the about 1.49 rad/s that 25 deg of tilt allows on this circle (DESIGN.md section 2).",
}

_ROWS = (
    ("governor_active_fraction", "governor active (fraction of samples)", "{:.3f}"),
    ("min_rotor_thrust_N", "min rotor thrust [N]", "{:.3f}"),
    ("max_rotor_thrust_N", "max rotor thrust [N]", "{:.3f}"),
    ("max_abs_pitch_deg", "max pitch [deg]", "{:.2f}"),
    ("max_abs_roll_deg", "max roll [deg]", "{:.2f}"),
    ("violations", "samples violating the envelope", "{}"),
    ("max_violation", "largest violation [N or rad]", "{:.3g}"),
    ("rms_tracking_error_m", "rms tracking error, last 5 s [m]", "{:.4f}"),
    ("final_mean_radius_m", "mean radius, last 5 s [m]", "{:.3f}"),
    ("final_angular_rate_rad_s", "angular rate, last 5 s [rad/s]", "{:.3f}"),
    ("final_mean_speed_mps", "speed, last 5 s [m/s]", "{:.3f}"),
    ("rg_step_us_median", "governor step, median [us]", "{:.1f}"),
    ("wall_seconds", "flight loop wall time [s]", "{:.3f}"),
)


def _fmt(fmt: str, value: Any) -> str:
    if value is None:
        return "-"
    return fmt.format(value)


def set_table(design: EnvelopeDesign) -> str:
    """The Markdown table of both sets beside the paper's values."""
    lines = [
        "| set | dim | t* (ours) | rows (ours) | rows during iteration | seconds | t* (paper) | rows (paper) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for s in (design.Z1, design.Z):
        p = PAPER_SET_SIZES[s.name]
        lines.append(
            f"| O_inf,{s.name} | {s.dim} | {s.t_star} | {s.rows} | {s.rows_total} | "
            f"{s.seconds:.2f} | {p['t_star']} | {p['rows']} |"
        )
    return "\n".join(lines)


def scenario_section(name: str, governed: ScenarioRun, ungoverned: ScenarioRun) -> str:
    """One scenario: the paper's claim, both summaries side by side, the figures."""
    spec = SCENARIOS[name]
    g, u = governed.summary, ungoverned.summary
    lines = [
        f"## {name}",
        "",
        spec.description,
        "",
        f"**Paper:** {PAPER_CLAIMS.get(name, '-')}",
        "",
        f"**Measured:** {measured_sentence(name, governed, ungoverned)}",
        "",
        "| | no governor | governed |",
        "|---|---|---|",
    ]
    for key, label, fmt in _ROWS:
        lines.append(f"| {label} | {_fmt(fmt, u.get(key))} | {_fmt(fmt, g.get(key))} |")
    lines += [
        "",
        f"![path]({name}/figures/path.png)",
        f"![constraints]({name}/figures/constraints.png)",
        f"![references]({name}/figures/references.png)",
        f"![kappa]({name}/figures/kappa.png)",
        "",
    ]
    return "\n".join(lines)


def measured_sentence(name: str, governed: ScenarioRun, ungoverned: ScenarioRun) -> str:
    """A sentence of what the runs show, computed from them (never copied from the paper)."""
    g, u = governed.summary, ungoverned.summary
    result = governed.result
    active = result.kappa < 1.0 - 1e-9
    parts = []
    if active.any():
        first, last = result.t[active][0], result.t[active][-1]
        parts.append(
            f"the governor is active on {100 * g['governor_active_fraction']:.1f}% of the samples, "
            f"first at t = {first:.2f} s and last at t = {last:.2f} s"
        )
    else:
        parts.append("the governor never activates")
    parts.append(
        f"governed: {g['violations']} violating samples; without governor: {u['violations']} "
        f"(min thrust {u['min_rotor_thrust_N']:.2f} N, max pitch {u['max_abs_pitch_deg']:.1f} deg)"
    )
    parts.append(
        f"over the last 5 s the governed drone flies a mean radius of "
        f"{g['final_mean_radius_m']:.3f} m at {g['final_angular_rate_rad_s']:.3f} rad/s "
        f"(rms tracking error {g['rms_tracking_error_m']:.3f} m)"
    )
    return "; ".join(parts) + "."


def run_demo(
    params: QuadrotorParameters,
    out: str | Path = "results",
    *,
    lifting: str = "full",
    use_cache: bool = True,
    progress: bool = True,
) -> Path:
    """Run the main job and return the path of ``report.md``."""
    from rich.progress import Progress

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    names = list(SCENARIOS)
    sections = []
    started = time.perf_counter()
    with Progress(disable=not progress, transient=False) as bar:
        task = bar.add_task("designing the sets", total=1 + 2 * len(names))
        design = design_sets(params, lifting, use_cache=use_cache)
        design.save(out / "sets.npz")
        bar.advance(task)
        for name in names:
            bar.update(task, description=f"{name}: no governor")
            ungoverned = run_scenario(name, params, governed=False)
            write_run(ungoverned, out / f"{name}-no-governor")
            bar.advance(task)
            bar.update(task, description=f"{name}: governed")
            governed = run_scenario(name, params, design=design)
            write_run(governed, out / name)
            bar.advance(task)
            sections.append(scenario_section(name, governed, ungoverned))
        bar.update(task, description="done")
    elapsed = time.perf_counter() - started
    text = "\n".join(
        [
            "# refgov demo report",
            "",
            f"Parameters: defaults of DESIGN.md section 2 unless a config was given "
            f"(fingerprint `{params.fingerprint()[:12]}`); {lifting} lifting; "
            f"reference decay {params.reference_decay}; kappa exact. Whole demo: {elapsed:.1f} s.",
            "",
            "## Admissible sets",
            "",
            set_table(design),
            "",
            "The paper's set sizes come from parameters it does not give (mass, inertia, arm "
            "length, the exact bounds used for O_inf,Z1); ours are computed with DESIGN.md's "
            "values and are reported beside the paper's, not fitted to them."
            + (" Sets loaded from the cache; seconds are those of the original computation."
               if design.from_cache else ""),
            "",
            *sections,
        ]
    )
    return write_text_atomic(out / "report.md", text + "\n")
