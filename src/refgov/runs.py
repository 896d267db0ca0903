"""What the command line runs: scenario flights, the set design, their outputs.

The functions here tie the library's layers together (design, governor, simulation, files,
figures) so that :mod:`refgov.cli` stays a thin layer and the same jobs are callable from Python.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from refgov.cache import CacheSetting
from refgov.quadrotor.robust import DisturbanceSpec
from refgov.config import ScenarioOverrides
from refgov.options import Backend, GovernorName, KappaMethod, Lifting, PlantName, choose
from refgov.plants import make_plant
from refgov.quadrotor.design import PAPER_SET_SIZES, EnvelopeDesign, design_envelope
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.policies import SET_GOVERNORS, make_policy
from refgov.results import TIMESERIES_COLUMNS, save_figure, to_json, write_csv, write_json
from refgov.scenarios import Scenario, get_scenario
from refgov.simulation import SimulationResult, simulate

__all__ = [
    "ScenarioRun",
    "design_json",
    "design_sets",
    "get_scenario",
    "print_design",
    "print_run",
    "run_scenario",
    "summary_json",
    "timeseries_table",
    "write_run",
]


@dataclasses.dataclass
class ScenarioRun:
    """One scenario flown, with its ungoverned twin for comparison.

    Attributes
    ----------
    scenario
        What was flown.
    result
        The run itself (governed unless ``governed`` was False).
    ungoverned
        The same scenario without the governor (None when ``result`` is already ungoverned).
    design
        The sets used (None without governor).
    summary
        The ``summary.json`` mapping.
    """

    scenario: Scenario
    result: SimulationResult
    ungoverned: SimulationResult | None
    design: EnvelopeDesign | None
    summary: dict[str, Any]


def design_sets(
    params: QuadrotorParameters,
    lifting: str | Lifting = "full",
    *,
    cache: CacheSetting = None,
    progress: bool = False,
    disturbance: DisturbanceSpec | None = None,
) -> EnvelopeDesign:
    """Both sets of the quadrotor design (``cache`` and ``disturbance`` as for
    :func:`~refgov.quadrotor.design.design_envelope`), with a spinner on stderr when ``progress``."""
    if not progress:
        return design_envelope(params, lifting, cache=cache, disturbance=disturbance)
    from rich.console import Console

    console = Console(stderr=True)
    with console.status("designing the sets") as status:
        design = design_envelope(
            params, lifting, cache=cache, disturbance=disturbance,
            progress=lambda label: status.update(f"computing {label}"),
        )
    return design


def run_scenario(
    scenario: Scenario | str,
    params: QuadrotorParameters,
    *,
    governed: bool = True,
    kappa_method: str | KappaMethod = "exact",
    lifting: str | Lifting = "full",
    cache: CacheSetting = None,
    design: EnvelopeDesign | None = None,
    progress: bool = False,
    with_ungoverned: bool = True,
    overrides: ScenarioOverrides | None = None,
    plant: str | PlantName = "design",
    wind: str | Any = None,
    seed: int = 0,
    backend: str | Backend = "auto",
    disturbance: DisturbanceSpec | None = None,
    governor: str | GovernorName | None = None,
) -> ScenarioRun:
    """Fly a scenario (governed by default) and, for comparison, its ungoverned twin.

    Both fly the same ``wind``: a spec string (``refgov.wind.WindSpec``, e.g. ``"steps:2"``),
    drawn from ``seed`` for the scenario's duration, or a ready :class:`refgov.wind.Wind`.
    Without a ``design``, the governor's sets are designed for ``disturbance`` (None: nominal).
    ``governor`` names the policy (:func:`refgov.quadrotor.policies.make_policy`: ``rg``,
    ``cg``, ``linear-rg``, ``clamp``, ``none``); by default ``rg``, or ``none`` when
    ``governed`` is False.

    Raises
    ------
    refgov.errors.ConfigError
        For an unknown scenario or plant name (or RotorPy missing for ``plant="rotorpy"``).
    refgov.errors.InfeasibleStartError
        When no admissible reference exists at the start.
    """
    spec = get_scenario(scenario) if isinstance(scenario, str) else scenario
    overrides = overrides or ScenarioOverrides()
    if overrides.start_offset is not None:
        spec = dataclasses.replace(spec, start_offset=overrides.start_offset)
    if overrides.duration is not None:
        spec = dataclasses.replace(spec, duration=overrides.duration)
    if overrides.trajectory is not None:  # the config's [trajectory] replaces the scenario's path
        path = overrides.trajectory
        spec = dataclasses.replace(spec, trajectory_factory=lambda: path)
    s0 = spec.initial_state(params)
    if overrides.start_velocity is not None:
        s0[2], s0[5] = overrides.start_velocity

    plant = choose(PlantName, plant, "plant").value
    kappa_method = choose(KappaMethod, kappa_method, "kappa_method").value
    name = choose(GovernorName, governor, "governor").value if governor is not None else (
        "rg" if governed else "none")
    governed = name != "none"
    flown_wind = scenario_wind(wind, seed, spec.duration, params)
    make_plant(plant, params)  # checks that the plant can be built (RotorPy there) before flying
    trajectory = spec.trajectory()

    def fly(policy: Any) -> SimulationResult:
        return simulate(params, trajectory, s0, spec.duration, policy, scenario=spec.name,
                        plant=make_plant(plant, params, wind=flown_wind))

    ungoverned = fly(None) if (with_ungoverned or not governed) else None
    if not governed:
        result, ungoverned = ungoverned, None
    else:
        if design is None and name in SET_GOVERNORS:
            design = design_sets(params, lifting, cache=cache, progress=progress,
                                 disturbance=disturbance)
        policy = make_policy(name, design, params, trajectory=trajectory,
                             kappa_method=kappa_method, backend=backend, cache=cache)
        result = fly(policy)
    summary = result.summary_metrics()
    if name in SET_GOVERNORS:
        # Samples at which even kappa = 0 was outside the set (model mismatch; 0 on the design plant).
        summary["inadmissible_steps"] = policy.inadmissible_steps
        summary["lifting"] = policy.design.lifting
        summary["set_rows"] = int(policy.governor.H.shape[0])
        summary["design"] = "nominal" if design.robust is None else "robust"
        summary["design_disturbance"] = None if design.robust is None else design.robust.spec.to_dict()
    elif not governed:
        summary["rg_step_us_median"] = None  # no governor ran
    return ScenarioRun(spec, result, ungoverned, design if governed else None, summary)


def scenario_wind(wind: str | Any, seed: int, duration: float, params: QuadrotorParameters) -> Any:
    """The :class:`refgov.wind.Wind` a run flies in: None (still air) for ``None`` or ``"none"``,
    a given Wind as it is, else the spec string's wind drawn from ``seed`` over ``duration``
    (with the governor's sample time, so a ``steps`` wind changes only at samples).

    Raises
    ------
    refgov.errors.ConfigError
        On a malformed spec or seed.
    """
    from refgov.wind import Wind, WindSpec, make_wind

    if wind is None or isinstance(wind, Wind):
        return wind
    spec = wind if isinstance(wind, WindSpec) else WindSpec.parse(wind)
    if spec.kind == "none":
        return None
    return make_wind(spec, seed=seed, duration=duration, sample_time=params.Ts)


def timeseries_table(result: SimulationResult) -> np.ndarray:
    """The ``timeseries.csv`` columns (:data:`refgov.results.TIMESERIES_COLUMNS`) as one array."""
    s = result.s
    columns = [
        result.t, s[:, 0], s[:, 1], result.ref[:, 0], result.ref[:, 1],
        s[:, 2], s[:, 5], s[:, 3], s[:, 6], s[:, 4], s[:, 7],
        result.v[:, 0], result.v[:, 1], result.v_nom[:, 0], result.v_nom[:, 1],
        result.kappa, result.thrusts[:, 0], result.thrusts[:, 1], result.thrusts[:, 2],
        result.thrusts[:, 3], result.wind[:, 0], result.wind[:, 1],
    ]
    table = np.column_stack(columns)
    assert table.shape[1] == len(TIMESERIES_COLUMNS)
    return table


def write_run(run: ScenarioRun, out_dir: str | Path, figures: bool = True) -> Path:
    """Write ``timeseries.csv``, ``summary.json`` and ``figures/*.png`` into ``out_dir``.

    Every file is written atomically. Returns ``out_dir``.
    """
    from refgov.plotting import scenario_figures

    out = Path(out_dir)
    figure_dir = out / "figures"
    figure_dir.mkdir(parents=True, exist_ok=True)
    write_csv(out / "timeseries.csv", TIMESERIES_COLUMNS, timeseries_table(run.result))
    write_json(out / "summary.json", run.summary)
    if figures:
        for stem, fig in scenario_figures(run.result, run.ungoverned).items():
            save_figure(fig, figure_dir / f"{stem}.png")
    return out


def summary_json(run: ScenarioRun) -> str:
    """The summary as JSON text."""
    return to_json(run.summary)


def design_json(design: EnvelopeDesign) -> str:
    """The ``refgov design --json`` object: ``Z1`` and ``Z`` with dim, t_star, rows, seconds."""
    return to_json(design.summary())


def _console() -> Any:
    from rich.console import Console

    return Console()


def print_design(design: EnvelopeDesign, console: Any | None = None) -> None:
    """A table of both sets beside the paper's values."""
    from rich.table import Table

    table = Table(title=f"admissible sets ({design.lifting} lifting"
                  + (", from cache)" if design.from_cache else ")"))
    for col in ("set", "dim", "t*", "rows", "rows (iteration)", "seconds", "paper t*", "paper rows"):
        table.add_column(col, justify="right")
    for s in (design.Z1, design.Z):
        paper = PAPER_SET_SIZES[s.name]
        table.add_row(f"O_inf,{s.name}", str(s.dim), str(s.t_star), str(s.rows),
                      str(s.rows_total), f"{s.seconds:.2f}", str(paper["t_star"]),
                      str(paper["rows"]))
    (console or _console()).print(table)


def print_run(run: ScenarioRun, out_dir: Path | None = None, console: Any | None = None) -> None:
    """A short table of the summary, and where the files went."""
    from rich.table import Table

    console = console or _console()
    table = Table(title=f"{run.scenario.name} ({run.summary['governor']})", show_header=False)
    for key, value in run.summary.items():
        table.add_row(key, f"{value:.4g}" if isinstance(value, float) else str(value))
    console.print(table)
    if out_dir is not None:
        console.print(f"written to {out_dir}/")

