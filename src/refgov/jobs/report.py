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

from refgov.base.formatting import format_cell, markdown_table
from refgov.quadrotor.design import PAPER_SET_SIZES, EnvelopeDesign
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.io.results import write_text_atomic
from refgov.io.cache import CacheSetting
from refgov.flight.metrics import ACTIVE_KAPPA_TOL, STOP_SPEED_MPS
from refgov.jobs.runs import ScenarioRun, design_sets, run_scenario, write_run
from refgov.quadrotor.scenarios import SCENARIOS
from refgov.jobs.validation import flight_row, plant_comparison

#: The paper scenarios the demo flies on RotorPy (``validation.plant_comparison`` flies any).
DEMO_ROTORPY_SCENARIOS = ("paper-c",)
#: Random cases of the demo's campaign (each flown on the design and the nonlinear plant);
#: ``refgov campaign`` flies as many as its file asks for.
DEMO_CAMPAIGN_CASES = 1000
#: The alternatives the demo flies every policy on: a feasible circle, the infeasible one and a
#: lemniscate (``refgov compare`` flies all of COMPARISON_SCENARIOS; the two more cost the demo 18 s).
DEMO_COMPARISON_SCENARIOS = ("paper-b", "paper-c", "lemniscate")


def robust_section(params: QuadrotorParameters, out: Path, *, plants: tuple[str, ...], workers: int,
                   cache: CacheSetting) -> str:
    """The "Wind and model mismatch" section (:func:`refgov.jobs.robustness.demo_section`)."""
    from refgov.jobs.robustness import demo_section

    return demo_section(params, out, plants=plants, workers=workers, cache=cache)


def three_d_section(params: QuadrotorParameters, out: Path, *, cache: CacheSetting) -> str:
    """The "Three dimensions" section (:func:`refgov.jobs.demo_3d.three_d_section`)."""
    from refgov.jobs.demo_3d import three_d_section as section

    return section(params, out, cache=cache)


def comparison_section(params: QuadrotorParameters, out: Path, **kwargs: Any) -> str:
    """The alternatives side by side (:func:`refgov.jobs.comparison.comparison_section`)."""
    from refgov.jobs.comparison import comparison_section as section

    return section(params, out, **kwargs)


def demo_campaign(params: QuadrotorParameters, out: Path, **kwargs: Any) -> tuple[str, list[Path]]:
    """The demo's campaign (:func:`refgov.jobs.campaign.demo.demo_campaign`)."""
    from refgov.jobs.campaign.demo import demo_campaign as campaign

    return campaign(params, out, **kwargs)

#: The Crazyflie section's flight: the scaled paper-c, this long (s), with and without the governor.
DEMO_CRAZYFLOW_SECONDS = 6.0


def crazyflow_section(out: Path, *, cache: CacheSetting) -> str:
    """"The Crazyflie on crazyflow": its vehicle from crazyflow's parameters, its nominal sets,
    and the scaled paper-c flown on crazyflow with and without the governor (docs/crazyflow.md);
    one line when crazyflow is not installed."""
    from refgov.base.extras import available

    head = "## The Crazyflie on crazyflow\n\n"
    if not available("crazyflow"):
        return head + "crazyflow is not installed (pip install 'refgov[crazyflow]'): not flown.\n"
    from refgov.flight.crazyflie import crazyflie_parameters, rotor_time_constants, scaled_scenarios
    from refgov.flight.plants.crazyflow_plant import DRONE, _worker
    from refgov.quadrotor.config import ScenarioOverrides
    from refgov.quadrotor.scenarios import CUSTOM
    from refgov.quadrotor.trajectory_config import trajectory_from_mapping

    started = time.perf_counter()
    params = crazyflie_parameters()
    design = design_sets(params, cache=cache)
    tables = scaled_scenarios(params, DEMO_CRAZYFLOW_SECONDS)["paper-c"]
    over = ScenarioOverrides(start_offset=tuple(tables["scenario"]["start_offset"]),
                             duration=DEMO_CRAZYFLOW_SECONDS,
                             trajectory=trajectory_from_mapping(tables["trajectory"]))
    rows = []
    for governed in (False, True):
        run = run_scenario(CUSTOM, params, governed=governed, design=design if governed else None,
                           overrides=over, plant="crazyflow", with_ungoverned=False)
        run.result.scenario = "paper-c (scaled)"
        write_run(run, out / f"crazyflow-paper-c{'' if governed else '-no-governor'}", figures=False)
        rows.append(flight_row(run.result, inadmissible_steps=run.summary.get("inadmissible_steps")))
    traj = tables["trajectory"]
    up, down = rotor_time_constants(_worker(500, DRONE, "euler", True).info["params"], params.hover_thrust)
    return head + "\n".join([
        f"crazyflow's `cf2x_L250` ({params.m * 1e3:.1f} g, thrust-to-weight "
        f"{4 * params.T_max / (params.m * params.g):.2f}; examples/crazyflie.toml), flown by our inner "
        f"loop at crazyflow's 500 Hz with its own rotor lag. Nominal sets: O_inf,Z t* = "
        f"{design.Z.t_star}, {design.Z.H.shape[0]} rows ({design.Z.seconds:.1f} s). paper-c scaled to "
        f"it: R = {traj['radius']:.3f} m at {traj['rate']:.2f} rad/s, {DEMO_CRAZYFLOW_SECONDS:g} s.",
        "", plant_table(rows), "",
        f"The nominal sets assume rotors without lag; crazyflow's rotors lag {up:.3f} s spinning up and "
        f"{down:.3f} s down at hover, which the misses measure (docs/crazyflow.md). Section: "
        f"{time.perf_counter() - started:.1f} s.", ""])


#: What the paper reports for each scenario (Sec. IV), quoted beside our measurements.
PAPER_CLAIMS: dict[str, str] = {
    "paper-a": "The governor is never activated; the circle is quickly followed (Figs. 1-3).",
    "paper-b": "The governor is active during the start-up transient, keeping thrust and pitch "
    "within their limits, then the circle is tracked (Figs. 4-6).",
    "paper-c": "The governor is frequently active; constraints hold at the cost of tracking; the "
    "drone ends up on smaller, almost circular paths (Figs. 7-9).",
    "ramp": "Not in the paper: the commanded rate grows from 0.5 to 2.5 rad/s over 30 s, past "
    "the about 1.49 rad/s that 25 deg of pitch/roll allow on this circle (docs/design.md section 2).",
}

_ROWS = (
    ("governor_active_fraction", "governor active (fraction of samples)", "{:.3f}"),
    ("min_rotor_thrust_N", "min rotor thrust [N]", "{:.3f}"),
    ("max_rotor_thrust_N", "max rotor thrust [N]", "{:.3f}"),
    ("max_abs_pitch_deg", "max pitch [deg]", "{:.2f}"),
    ("max_abs_roll_deg", "max roll [deg]", "{:.2f}"),
    ("violations", "samples violating the envelope", "{}"),
    ("max_thrust_violation_N", "worst thrust miss [N]", "{:.3g}"),
    ("max_angle_violation_deg", "worst angle miss [deg]", "{:.3g}"),
    ("rms_tracking_error_m", "rms tracking error, whole flight [m]", "{:.4f}"),
    ("rms_tracking_error_last_5s_m", "rms tracking error, last 5 s [m]", "{:.4f}"),
    ("final_mean_radius_m", "mean radius, last 5 s [m]", "{:.3f}"),
    ("final_angular_rate_rad_s", "angular rate, last 5 s [rad/s]", "{:.3f}"),
    ("final_mean_speed_mps", "speed, last 5 s [m/s]", "{:.3f}"),
    ("rg_step_us_median", "governor step, median [us]", "{:.1f}"),
    ("wall_seconds", "flight loop wall time [s]", "{:.3f}"),
)


def _fmt(fmt: str, value: Any) -> str:
    return format_cell(value, fmt)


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
        f"**Measured:** {scenario_sentence(name, governed, ungoverned)}",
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


def scenario_sentence(name: str, governed: ScenarioRun, ungoverned: ScenarioRun) -> str:
    """What the two runs of one scenario show, in one paragraph computed from them.

    Every scenario gets the governor's activity and both flights' violations (with the
    ungoverned extremes). Then what the path asks for: a circle (``Circle``, ``RampedCircle``)
    the mean radius and angular rate over the last 5 s; a path whose reference stream fails
    (a trajectory with ``failure_time``) the stop time and distance of both flights; any other
    path the rms tracking error over the last 5 s. Nothing is copied from the paper.

    Parameters
    ----------
    name : str
        The scenario's name (as in the report's heading).
    governed, ungoverned : ScenarioRun
        The flight with the governor and its twin without.
    """
    from refgov.quadrotor.trajectories import Circle, RampedCircle

    g, u = governed.summary, ungoverned.summary
    result = governed.result
    active = result.kappa < 1.0 - ACTIVE_KAPPA_TOL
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
        f"(min thrust {u['min_rotor_thrust_N']:.2f} N, max pitch {u['max_abs_pitch_deg']:.1f} deg, "
        f"max roll {u['max_abs_roll_deg']:.1f} deg)"
    )
    trajectory = result.trajectory
    failure_time = getattr(trajectory, "failure_time", None)
    if failure_time is not None:
        parts.append(f"the reference stream fails at t = {failure_time:.2f} s")
        for label, summary in (("the governed drone", g), ("without governor the drone", u)):
            if summary["stop_time_s"] is None:
                parts.append(f"{label} does not come to rest (mean speed "
                             f"{summary['final_mean_speed_mps']:.2f} m/s over the last 5 s)")
            else:
                parts.append(f"{label} comes to rest (below {STOP_SPEED_MPS:g} m/s) "
                             f"{summary['stop_time_s']:.2f} s later, after "
                             f"{summary['stop_distance_m']:.2f} m")
    elif isinstance(trajectory, (Circle, RampedCircle)):
        parts.append(
            f"over the last 5 s the governed drone flies a mean radius of "
            f"{g['final_mean_radius_m']:.3f} m at {g['final_angular_rate_rad_s']:.3f} rad/s "
            f"(rms tracking error {g['rms_tracking_error_last_5s_m']:.3f} m)"
        )
    elif g["rms_tracking_error_last_5s_m"] is not None:
        parts.append(
            f"rms tracking error over the last 5 s: {g['rms_tracking_error_last_5s_m']:.3f} m governed, "
            f"{u['rms_tracking_error_last_5s_m']:.3f} m without governor"
        )
    return "; ".join(parts) + "."


def _plant_flight(params: QuadrotorParameters, scenario: str, plant: str,
                  design: EnvelopeDesign | None) -> dict[str, Any]:
    """One flight of the plant comparison (runs in a worker process)."""
    return plant_comparison(params, [scenario], [plant], governed=(design is not None,),
                            design=design)[0]


_PLANT_COLUMNS = (
    ("min_rotor_thrust_N", "T min [N]", "{:.3f}"),
    ("max_rotor_thrust_N", "T max [N]", "{:.3f}"),
    ("max_angle_deg", "max pitch/roll [deg]", "{:.2f}"),
    ("violations", "violating samples", "{}"),
    ("max_thrust_violation_N", "worst thrust miss [N]", "{:.3g}"),
    ("max_angle_violation_deg", "worst angle miss [deg]", "{:.3g}"),
    ("max_intersample_violation", "between samples [N or rad]", "{:.2g}"),
    ("rms_tracking_error_last_5s_m", "rms error, last 5 s [m]", "{:.3f}"),
    ("inadmissible_steps", "steps outside the set", "{}"),
)


def plant_table(rows: list[dict[str, Any]]) -> str:
    """Markdown table: each scenario on each plant, without and with the governor."""
    return markdown_table((("scenario", "scenario"), ("plant", "plant"), ("governor", "governor")),
                          _PLANT_COLUMNS, rows)


def run_demo(
    params: QuadrotorParameters,
    out: str | Path = "results",
    *,
    lifting: str = "full",
    cache: CacheSetting = None,
    progress: bool = True,
    plants: tuple[str, ...] = ("nonlinear", "rotorpy"),
    workers: int = 2,
) -> Path:
    """Run the main job and return the path of ``report.md``.

    The design-plant flights run here; the flights on the other ``plants`` run in ``workers``
    processes meanwhile. Then the robust designs' section, the alternatives side by side and a
    short campaign.
    """
    from rich.progress import Progress

    from refgov.base.interrupts import process_pool
    from refgov.base.progress import job_progress

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    names = list(SCENARIOS)
    paper = [n for n in names if n.startswith("paper-")]
    sections = []
    design_rows: list[dict[str, Any]] = []
    started = time.perf_counter()
    with job_progress(progress, "demo", "steps", *Progress.get_default_columns(), transient=False) as bar:
        # RotorPy flies 2 to 4 s per simulated second: the demo takes it on paper-c only.
        flown = [(n, p) for n in paper for p in plants if p != "rotorpy" or n in DEMO_ROTORPY_SCENARIOS]
        extra = 2 * len(flown) + 5
        task = bar.add_task("designing the sets", total=1 + 2 * len(names) + extra)
        design = design_sets(params, lifting, cache=cache)
        design.save(out / "sets.npz")
        bar.advance(task)
        with process_pool(max(1, workers)) as pool:  # stopped at once on Ctrl-C or an error
            futures = {
                (n, p, g): pool.submit(_plant_flight, params, n, p, design if g else None)
                for n, p in flown for g in (False, True)
            }
            for name in names:
                bar.update(task, description=f"{name}: no governor")
                ungoverned = run_scenario(name, params, governed=False)
                write_run(ungoverned, out / f"{name}-no-governor")
                bar.advance(task)
                bar.update(task, description=f"{name}: governed")
                governed = run_scenario(name, params, design=design, with_ungoverned=False)
                governed.ungoverned = ungoverned.result  # flown once, drawn on both figures
                write_run(governed, out / name)
                bar.advance(task)
                sections.append(scenario_section(name, governed, ungoverned))
                if name in paper:
                    design_rows += [flight_row(ungoverned.result, inadmissible_steps=None),
                                    flight_row(governed.result, inadmissible_steps=governed.summary["inadmissible_steps"])]
            bar.update(task, description="plants: nonlinear and RotorPy flights")
            plant_rows = {}
            for key, future in futures.items():
                plant_rows[key] = future.result()
                bar.advance(task)
        later = []
        for label, job in (
            ("three dimensions", lambda: three_d_section(params, out, cache=cache)),
            ("wind and model mismatch", lambda: robust_section(params, out, plants=plants,
                                                               workers=workers, cache=cache)),
            ("alternatives side by side", lambda: comparison_section(
                params, out, scenarios=DEMO_COMPARISON_SCENARIOS, designs={"nominal": design},
                sweep=False, heavier_masses=(), workers=workers, cache=cache)),
            ("the Crazyflie on crazyflow", lambda: crazyflow_section(out, cache=cache)),
            ("verification campaign", lambda: demo_campaign(
                params, out / "campaign", count=DEMO_CAMPAIGN_CASES, workers=workers,
                relative_to=out)[0]),
        ):
            bar.update(task, description=label)
            later.append(job())
            bar.advance(task)
        bar.update(task, description="done")
    rows = []
    for n in paper:
        rows += [r for r in design_rows if r["scenario"] == n]
        rows += [plant_rows[(n, p, g)] for p in plants for g in (False, True) if (n, p, g) in plant_rows]
    elapsed = time.perf_counter() - started
    text = "\n".join(
        [
            "# refgov demo report",
            "",
            f"Parameters: defaults of docs/design.md section 2 unless a config was given "
            f"(fingerprint `{params.fingerprint()[:12]}`); {lifting} lifting; "
            f"reference decay {params.reference_decay}; kappa exact. Whole demo: {elapsed:.1f} s.",
            "",
            "## Admissible sets",
            "",
            set_table(design),
            "",
            "The paper's set sizes come from parameters it does not give (mass, inertia, arm "
            "length, the exact bounds used for O_inf,Z1); ours are computed with docs/design.md's "
            "values and are reported beside the paper's, not fitted to them."
            + (" Sets loaded from the cache; seconds are those of the original computation."
               if design.from_cache else ""),
            "",
            *sections,
            "## Beyond the design model: the nonlinear plant and RotorPy",
            "",
            "The sets are computed for the paper's simplified model (small angles, constant "
            "altitude, Eq. 10). The same controller and governor fly the full nonlinear rigid "
            "body (rotation matrix, rotor thrusts saturated at [0, T_max], altitude and yaw "
            "loops) and RotorPy's multirotor (with the paper's anisotropic drag and a 5 ms motor "
            "lag). Violations are always against the true envelope. \"steps outside the set\" "
            "counts samples where the measured state had left O_inf,Z, so that even kappa = 0 "
            "was not admissible: the model mismatch that the guarantee does not cover.",
            "",
            plant_table(rows),
            "",
            "A design margin on the angles fitted to these flights (`angle_margin_deg`, "
            "`refgov.jobs.validation.smallest_restoring_margin`) can remove these misses, but proves "
            "nothing about other flights; the robust design of the next section is the guarantee.",
            "",
            *later,
        ]
    )
    return write_text_atomic(out / "report.md", text + "\n")
