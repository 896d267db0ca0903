"""What the command line runs: scenario flights, the set design, their outputs.

The functions here tie the library's layers together (design, governor, simulation, files,
figures) so that :mod:`refgov.cli` stays a thin layer and the same jobs are callable from Python.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from refgov.base.formatting import format_cell
from refgov.base.errors import ConfigError
from refgov.io.cache import CacheSetting
from refgov.quadrotor.robust import DisturbanceSpec
from refgov.quadrotor.config import ScenarioOverrides
from refgov.quadrotor.limits import check_start, check_wind
from refgov.base.options import Backend, GovernorName, KappaMethod, Lifting, PlantName, choose
from refgov.flight.plants import make_plant, plant_options
from refgov.base.progress import flight_progress
from refgov.base.resources import DEFAULT_MAX_SAMPLES, check_samples, flight_samples
from refgov.quadrotor.design import PAPER_SET_SIZES, EnvelopeDesign, design_envelope
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.flight.policies import SET_GOVERNORS, make_policy
from refgov.io.results import (
    CSV_CHUNK_ROWS, GOVERNED_VERTICAL_COLUMNS, TIMESERIES_COLUMNS, VERTICAL_COLUMNS, save_figure, to_json, write_csv, write_json,
)
from refgov.quadrotor.scenarios import Scenario, get_scenario
from refgov.flight.simulation import SimulationResult, require_altitude, simulate
from refgov.quadrotor.flat_output import is_spatial
from refgov.quadrotor.vertical import check_vertical
from refgov.jobs.three_d import check_design_3d, flies_3d, plant_3d, rigid_body_3d

_design_plant_3d = plant_3d  # its earlier name

__all__ = [
    "ScenarioRun",
    "check_design_3d",
    "design_json",
    "design_for",
    "design_sets",
    "design_sets_3d",
    "flies_3d",
    "get_scenario",
    "plant_3d",
    "print_design",
    "print_run",
    "rigid_body_3d",
    "run_scenario",
    "summary_json",
    "timeseries_blocks",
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
    controller: Any = None,
) -> EnvelopeDesign:
    """Both sets of the quadrotor design (``cache`` and ``disturbance`` as for
    :func:`~refgov.quadrotor.design.design_envelope`), with a spinner on stderr when ``progress``;
    for a ``controller`` (:class:`refgov.quadrotor.px4_cascade.Px4Gains`) the sets of its cascade."""
    loop = None
    if controller is not None:
        from refgov.quadrotor.px4_cascade import px4_loop

        loop = px4_loop(params, controller)
    if not progress:
        return design_envelope(params, lifting, cache=cache, disturbance=disturbance, loop=loop)
    from rich.console import Console

    console = Console(stderr=True)
    with console.status("designing the sets") as status:
        design = design_envelope(
            params, lifting, cache=cache, disturbance=disturbance, loop=loop,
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
    max_samples: int | None = DEFAULT_MAX_SAMPLES,
    governor: str | GovernorName | None = None,
    eta: float | None = None,
    alpha: float | None = None,
) -> ScenarioRun:
    """Fly a scenario (governed by default) and, for comparison, its ungoverned twin.

    Both fly the same ``wind``: a spec string (``refgov.flight.wind.WindSpec``, e.g. ``"steps:2"``),
    drawn from ``seed`` for the scenario's duration, or a ready :class:`refgov.flight.wind.Wind`.
    Without a ``design``, the governor's sets are designed for ``disturbance`` (None: nominal).
    ``governor`` names the policy (:func:`refgov.flight.policies.make_policy`: ``rg``,
    ``cg``, ``linear-rg``, ``clamp``, ``none``); by default ``rg``, or ``none`` when
    ``governed`` is False.
    Before anything flies, the start is checked against the vehicle's physical limits
    (:func:`refgov.quadrotor.limits.check_start`) and the run's samples against ``max_samples``
    (:func:`refgov.base.resources.check_samples`). With ``progress``, a flight that runs for more than
    a few seconds shows a bar on a terminal (:class:`refgov.base.progress.FlightProgress`).

    Parameters
    ----------
    scenario : Scenario or str
        The scenario, or its name (:func:`refgov.quadrotor.scenarios.get_scenario`).
    params : QuadrotorParameters
        The vehicle and its limits.
    governed : bool, default True
        Fly the governor (False: the nominal controller alone, unless ``governor`` is given).
    kappa_method : {"exact", "bisection"}, default "exact"
        How the governor finds kappa.
    lifting : {"full", "minimal"}, default "full"
        The lifting of the designed sets (44 or 28 coordinates); not used with ``design``.
    cache : None, bool or path, default None
        The design's disk cache, as for :func:`refgov.quadrotor.design.design_envelope`.
    design : EnvelopeDesign, optional
        Sets designed already (then ``lifting``, ``cache`` and ``disturbance`` are not used).
    progress : bool, default False
        Show a progress bar on a terminal for a long flight.
    with_ungoverned : bool, default True
        Fly the ungoverned twin too (``ScenarioRun.ungoverned``; None otherwise).
    overrides : ScenarioOverrides, optional
        The start offset, start velocity, duration or trajectory to fly instead of the scenario's.
    plant : {"design", "nonlinear", "rotorpy"}, default "design"
        What flies (:func:`refgov.flight.plants.make_plant`).
    wind : str or Wind, optional
        The wind, a spec string or a ready wind (None: calm).
    seed : int, default 0
        Seed of a random wind drawn from a spec.
    backend : {"auto", "numpy", "numba", "c", "c-float32"}, default "auto"
        The governor's implementation (:class:`refgov.quadrotor.governor.EnvelopeGovernor`).
    disturbance : DisturbanceSpec, optional
        Design robust sets for this disturbance (None: the nominal sets).
    max_samples : int or None, default ``DEFAULT_MAX_SAMPLES``
        Refuse a flight of more samples (None: no limit).
    governor : {"rg", "cg", "linear-rg", "clamp", "none", "erg", "cbf"}, optional
        The policy by name (default from ``governed``).
    eta, alpha : float, optional
        The ERG's smoothing radius (m/s) and the CBF filter's gain (1/s), for ``erg`` and
        ``cbf`` only (:func:`refgov.flight.policies.make_policy`).

    Raises
    ------
    refgov.base.errors.ConfigError
        For an unknown scenario or plant name (or RotorPy missing for ``plant="rotorpy"``), a start
        beyond the physical limits, or a reference that is not finite.
    refgov.base.errors.ResourceLimitError
        For more than ``max_samples`` samples.
    refgov.base.errors.InfeasibleStartError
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
    # Before anything is allocated or flown: the cost, then the physical sense of the start.
    check_samples(flight_samples(spec.duration, params.Ts), max_samples=max_samples, plant=plant,
                  governed=governed)
    flown_wind = scenario_wind(wind, seed, spec.duration, params)
    wind_max = 0.0 if flown_wind is None else float(flown_wind.max_abs(0.0, spec.duration))
    trajectory = spec.trajectory()
    check_start(params, trajectory, s0, spec.duration, wind_max=wind_max)
    check_vertical(params, trajectory, spec.duration)  # a climb or descent the thrust cannot give
    # A robust design for the tilt loop holds when the plant flies that loop: both flights do.
    robust_spec = design.robust.spec if design is not None and design.robust is not None else disturbance
    options = plant_options(plant, robust_spec)  # the config's vehicle, governed or not
    # A 3-D reference on the design plant selects the 3-D design (docs/three-dimensions.md); on
    # the nonlinear plant too, with its 3-D inner loop, where the design covers the flight.
    three_d = flies_3d(is_spatial(trajectory), plant, params, name, flown_wind, disturbance, design)
    if three_d:
        check_design_3d(name, flown_wind, disturbance, design)
        if governed and getattr(design, "Z", None) is not None and design.Z.reference_index != (3, 7, 11):
            design = None  # a planar design given: the 3-D reference needs the 3-D one
    build = (lambda w: plant_3d(params, w, plant, disturbance, design)) if three_d else (
        lambda w: make_plant(plant, params, wind=w, **options))
    # Checks that the plant can be built (RotorPy there) and can fly the reference, before flying.
    require_altitude(build(None), trajectory)
    if eta is not None or alpha is not None:  # a bad value, or one for another policy: now
        make_policy(name, None, params, trajectory=trajectory, eta=eta, alpha=alpha)

    def fly(policy: Any) -> SimulationResult:
        label = f"{spec.name}, {'no governor' if policy is None else name}"
        with flight_progress(label, enabled=progress) as bar:
            return simulate(params, trajectory, s0, spec.duration, policy, scenario=spec.name,
                            plant=build(flown_wind),
                            max_samples=None, progress=bar)  # max_samples: checked above

    ungoverned = fly(None) if (with_ungoverned or not governed) else None
    if not governed:
        result, ungoverned = ungoverned, None
    else:
        if design is None and three_d:  # robust to the [disturbance] wind box when one is given
            design = design_sets_3d(params, lifting, cache=cache, progress=progress,
                                    disturbance=disturbance)
        elif design is None and name in SET_GOVERNORS:
            design = design_sets(params, lifting, cache=cache, progress=progress,
                                 disturbance=disturbance)
        policy = make_policy(name, design, params, trajectory=trajectory,
                             kappa_method=kappa_method, backend=backend, cache=cache, eta=eta,
                             alpha=alpha)
        in_numpy = _steps_in_numpy(policy)
        result = fly(policy)
        in_numpy = _steps_in_numpy(policy) - in_numpy
    summary = result.summary_metrics()
    if plant != "design":  # which attitude loop the rigid body flew (plant_options)
        summary["inner_loop"] = "3d" if three_d else options.get("inner_loop", "paper")
        if "inner_rate_hz" in options or "inner_dt" in options:  # a design for the sampled loop
            summary["inner_rate_hz"] = options.get("inner_rate_hz") or 1.0 / options["inner_dt"]
    if name in SET_GOVERNORS:
        # Samples at which even kappa = 0 was outside the set (model mismatch; 0 on the design plant).
        summary["inadmissible_steps"] = policy.inadmissible_steps
        summary["lifting"] = policy.design.lifting
        summary["set_rows"] = int(policy.governor.H.shape[0])
        summary["design"] = "nominal" if design.robust is None else "robust"
        summary["design_disturbance"] = None if design.robust is None else design.robust.spec.to_dict()
        if in_numpy:  # a first run on a fresh numba cache: these steps' times are NumPy's
            summary["rg_steps_in_numpy"] = in_numpy
    elif name == "erg":
        summary["backtracked_steps"] = policy.backtracked_steps
        summary["held_steps"] = policy.held_steps
    elif name == "cbf":
        summary["qp_solved_steps"] = policy.solved_steps
    elif not governed:
        summary["rg_step_us_median"] = None  # no governor ran
    if is_spatial(trajectory):  # which design governed the altitude (none on the rigid bodies)
        summary["design_dimension"] = 3 if three_d else 2
        summary["altitude_governed"] = bool(three_d and governed)
    return ScenarioRun(spec, result, ungoverned, design if governed else None, summary)


def design_sets_3d(params: QuadrotorParameters, lifting: str | Lifting = "minimal", *,
                   cache: CacheSetting = None, progress: bool = False,
                   disturbance: DisturbanceSpec | None = None) -> Any:
    """The 3-D design's sets (:func:`refgov.quadrotor.design_3d_sets.design_envelope_3d`; with a
    wind ``disturbance`` the robust 3-D ones), with a spinner on stderr when ``progress``."""
    from refgov.quadrotor.design_3d_sets import design_envelope_3d

    if not progress:
        return design_envelope_3d(params, lifting, cache=cache, disturbance=disturbance)
    from rich.console import Console

    with Console(stderr=True).status("designing the 3-D sets") as status:
        return design_envelope_3d(params, lifting, cache=cache, disturbance=disturbance,
                                  progress=lambda label: status.update(f"computing {label}"))


def design_for(params: QuadrotorParameters, trajectory: Any, lifting: str | Lifting = "full", *,
               cache: CacheSetting = None, progress: bool = False,
               disturbance: DisturbanceSpec | None = None) -> Any:
    """The design a config's ``[trajectory]`` is governed by: the 3-D design for a 3-D one
    (:func:`design_sets_3d`, robust to a wind ``disturbance``), else the planar sets
    (:func:`design_sets`); what ``refgov export c`` exports.

    Raises
    ------
    refgov.base.errors.ConfigError
        A ``disturbance`` the robust 3-D design does not take (a model mismatch).
    """
    if not is_spatial(trajectory):
        return design_sets(params, lifting, cache=cache, progress=progress, disturbance=disturbance)
    return design_sets_3d(params, lifting, cache=cache, progress=progress, disturbance=disturbance)


def scenario_wind(wind: str | Any, seed: int, duration: float, params: QuadrotorParameters) -> Any:
    """The :class:`refgov.flight.wind.Wind` a run flies in: None (still air) for ``None`` or ``"none"``,
    a given Wind as it is, else the spec string's wind drawn from ``seed`` over ``duration``
    (with the governor's sample time, so a ``steps`` wind changes only at samples).

    Raises
    ------
    refgov.base.errors.ConfigError
        On a malformed spec or seed, or a wind beyond :data:`refgov.quadrotor.limits.WIND_CEILING_MPS`.
    """
    from refgov.flight.wind import Wind, make_wind
    from refgov.quadrotor.wind_spec import WindSpec

    if wind is None or isinstance(wind, Wind):
        return wind
    spec = wind if isinstance(wind, WindSpec) else WindSpec.parse(wind)
    if spec.kind == "none":
        return None
    # The spec's speeds first (a huge one would overflow while the wind is drawn), then the
    # drawn wind's largest speed (refgov.quadrotor.limits.check_wind).
    speeds = {"constant": spec.values, "sine": spec.values[:1], "steps": spec.values[:1],
              "dryden": spec.values}.get(spec.kind, ())
    check_wind(max((abs(v) for v in speeds), default=0.0), spec.text)
    with np.errstate(over="ignore", invalid="ignore"):
        flown = make_wind(spec, seed=seed, duration=duration, sample_time=params.Ts)
        check_wind(float(flown.max_abs(0.0, duration)), spec.text)
    return flown


def timeseries_table(result: SimulationResult, rows: slice = slice(None)) -> np.ndarray:
    """The ``timeseries.csv`` columns (:data:`refgov.io.results.TIMESERIES_COLUMNS`, then
    :data:`~refgov.io.results.VERTICAL_COLUMNS` for a flight with a vertical reference) as one
    array (of the samples ``rows``, default all)."""
    s, thrusts, wind = result.s[rows], result.thrusts[rows], result.wind[rows]
    ref, v, v_nom = result.ref[rows], result.v[rows], result.v_nom[rows]
    columns = [
        result.t[rows], s[:, 0], s[:, 1], ref[:, 0], ref[:, 1],
        s[:, 2], s[:, 5], s[:, 3], s[:, 6], s[:, 4], s[:, 7],
        v[:, 0], v[:, 1], v_nom[:, 0], v_nom[:, 1],
        result.kappa[rows], thrusts[:, 0], thrusts[:, 1], thrusts[:, 2],
        thrusts[:, 3], wind[:, 0], wind[:, 1],
    ]
    if result.vertical is not None:
        altitude = np.full((result.samples, 2), np.nan) if result.altitude is None else result.altitude
        columns += [altitude[rows, 0], result.vertical[rows, 0], altitude[rows, 1], result.vertical[rows, 1]]
    if v.shape[1] == 3:  # the 3-D design's governed vertical reference
        columns += [v[:, 2], v_nom[:, 2]]
    table = np.column_stack(columns)
    assert table.shape[1] == len(timeseries_columns(result))
    return table


def timeseries_columns(result: SimulationResult) -> tuple[str, ...]:
    """The ``timeseries.csv`` header of ``result``: the planar columns, and the vertical ones
    after them when the flight had a vertical reference."""
    governed = GOVERNED_VERTICAL_COLUMNS if result.v.shape[1] == 3 else ()
    return TIMESERIES_COLUMNS + (VERTICAL_COLUMNS if result.vertical is not None else ()) + governed


def timeseries_blocks(result: SimulationResult, rows: int | None = None) -> Iterator[np.ndarray]:
    """:func:`timeseries_table` in blocks of ``rows`` samples (default
    :data:`refgov.io.results.CSV_CHUNK_ROWS`), for writing a long flight."""
    rows = CSV_CHUNK_ROWS if rows is None else rows
    for start in range(0, result.samples, rows):
        yield timeseries_table(result, slice(start, start + rows))


def write_run(run: ScenarioRun, out_dir: str | Path, figures: bool = True) -> Path:
    """Write ``timeseries.csv``, ``summary.json`` and ``figures/*.png`` into ``out_dir``
    (without ``figures``, no ``figures/`` folder and no matplotlib).

    Every file is written atomically. Returns ``out_dir``.
    """
    out = Path(out_dir)
    figure_dir = out / "figures"
    (figure_dir if figures else out).mkdir(parents=True, exist_ok=True)
    write_csv(out / "timeseries.csv", timeseries_columns(run.result), timeseries_blocks(run.result))
    write_json(out / "summary.json", run.summary)
    if figures:
        from refgov.jobs.plotting import scenario_figures

        for stem, fig in scenario_figures(run.result, run.ungoverned).items():
            save_figure(fig, figure_dir / f"{stem}.png")
    return out


def _steps_in_numpy(policy: Any) -> int:
    """How many updates ``policy``'s governor has had NumPy compute while numba compiled its
    step (``PolynomialReferenceGovernor.steps_in_numpy``; 0 for other policies)."""
    return int(getattr(getattr(policy, "governor", None), "steps_in_numpy", 0))


def summary_json(run: ScenarioRun) -> str:
    """The summary as JSON text."""
    return to_json(run.summary)


def design_json(design: EnvelopeDesign, beside: EnvelopeDesign | None = None) -> str:
    """The ``refgov design --json`` object: ``Z1`` and ``Z`` with dim, t_star, rows, seconds;
    with ``beside`` (the paper controller's sets of the same vehicle), those under
    ``paper_controller``."""
    out = design.summary()
    if beside is not None:
        out["paper_controller"] = {"Z1": beside.Z1.summary(), "Z": beside.Z.summary()}
    return to_json(out)


def _console() -> Any:
    from rich.console import Console

    return Console()


def print_design(design: EnvelopeDesign, console: Any | None = None,
                 beside: EnvelopeDesign | None = None) -> None:
    """A table of both sets beside the paper's values; for another controller's design, beside
    the paper controller's sets of the same vehicle (``beside``)."""
    from rich.table import Table

    title = "admissible sets" + ("" if design.controller == "paper" else f" of the {design.controller} cascade")
    table = Table(title=f"{title} ({design.lifting} lifting"
                  + (", from cache)" if design.from_cache else ")"))
    other = ("paper controller t*", "paper controller rows") if beside is not None else ("paper t*", "paper rows")
    for col in ("set", "dim", "t*", "rows", "rows (iteration)", "seconds") + other:
        table.add_column(col, justify="right")
    for s in (design.Z1, design.Z):
        if beside is not None:
            b = getattr(beside, s.name)
            paper = {"t_star": b.t_star, "rows": b.rows}
        else:
            paper = PAPER_SET_SIZES[s.name]
        table.add_row(f"O_inf,{s.name}", str(s.dim), str(s.t_star), str(s.rows),
                      str(s.rows_total), f"{s.seconds:.2f}", str(paper["t_star"]),
                      str(paper["rows"]))
    console = console or _console()
    console.print(table)
    note = small_angle_note(design.params)
    if note:
        console.print(note, soft_wrap=True)


def small_angle_note(params: QuadrotorParameters) -> str | None:
    """One line on the small-angle model at limits past its 5 % error, or None below it (the
    paper's 25 deg is past it: said here, in the design's output, not as a warning on every
    run; refgov.quadrotor.validity)."""
    import math

    from refgov.quadrotor.validity import SMALL_ANGLE_ERROR, small_angle_error, small_angle_limit

    worst = max(params.theta_max, params.phi_max)
    error = small_angle_error(worst)
    if error <= SMALL_ANGLE_ERROR:
        return None
    return (f"small-angle model: at the {math.degrees(worst):.4g} deg limit g a is "
            f"{100 * error:.2g} % below the rigid body's g tan(a) ({100 * SMALL_ANGLE_ERROR:g} % "
            f"at {math.degrees(small_angle_limit()):.1f} deg): the nonlinear plant shows what it costs")


def _cell(value: Any) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(_cell(v) for v in value) + "]"
    return format_cell(value, "{:.4g}") if isinstance(value, float) else str(value)


def print_run(run: ScenarioRun, out_dir: Path | None = None, console: Any | None = None) -> None:
    """A short table of the summary, and where the files went."""
    from rich.table import Table

    console = console or _console()
    table = Table(title=f"{run.scenario.name} ({run.summary['governor']})", show_header=False)
    from refgov.quadrotor.wind_spec import short_wind

    for key, value in run.summary.items():
        if key == "wind" and isinstance(value, str):
            value = short_wind(value)  # summary.json keeps the exact spec
        if isinstance(value, dict):  # the limits: "pitch_deg 25, roll_deg 25, ..."
            table.add_row(key, ", ".join(f"{k} {_cell(v)}" for k, v in value.items()))
        else:
            table.add_row(key, _cell(value))
    console.print(table)
    if out_dir is not None:
        console.print(f"written to {out_dir}/")


def run_px4_scenario(scenario: Scenario | str, params: QuadrotorParameters, controller: Any, *,
                     governed: bool = True, plant: str = "design", lifting: str | Lifting = "full",
                     cache: CacheSetting = None, overrides: ScenarioOverrides | None = None,
                     progress: bool = False) -> Any:
    """Fly a scenario with the PX4 cascade (:func:`refgov.flight.px4_flight.fly_px4`): the
    scenario's positions streamed as setpoints, governed by the cascade's sets or not.

    Returns
    -------
    refgov.flight.px4_flight.Px4Flight
    """
    from refgov.flight.px4_flight import fly_px4

    spec = get_scenario(scenario) if isinstance(scenario, str) else scenario
    overrides = overrides or ScenarioOverrides()
    trajectory = overrides.trajectory or spec.trajectory()
    duration = overrides.duration or spec.duration
    offset = overrides.start_offset or spec.start_offset
    if overrides.start_velocity is not None:
        raise ConfigError("[scenario] start_velocity is not taken by the PX4 cascade's flights "
                          "(they start at rest, hovering).")
    if is_spatial(trajectory):  # the cascade's flights stream planar setpoints at one altitude
        raise ConfigError("This reference climbs or descends, and the PX4 cascade's flights hold one "
                          "altitude; fly it with the paper's controller on the nonlinear or rotorpy plant.")
    design = (design_sets(params, lifting, cache=cache, progress=progress, controller=controller)
              if governed else None)
    flier: Any = None
    if plant == "nonlinear":
        from refgov.flight.plants.px4_rigid import Px4NonlinearPlant

        flier = Px4NonlinearPlant(params, controller)
    elif plant == "rotorpy":
        from refgov.base.extras import require
        from refgov.flight.plants.px4_rigid import Px4RotorPyPlant

        require("rotorpy", "rotorpy", "the 'rotorpy' plant")
        flier = Px4RotorPyPlant(params, controller)
    elif plant != "design":
        raise ConfigError(f"the PX4 cascade flies the design, nonlinear and rotorpy plants, not {plant!r}")
    return fly_px4(params, controller, trajectory, duration, design=design, start_offset=offset,
                   plant=flier)


def write_px4_run(flight: Any, out_dir: str | Path) -> Path:
    """``timeseries.csv`` and ``summary.json`` of a PX4 cascade flight, in ``out_dir``."""
    from refgov.flight.plants.px4_cascade import PX4_PLANT_STATE
    from refgov.io.results import write_csv, write_json

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    columns = (("t",) + PX4_PLANT_STATE + ("x_sp", "y_sp", "x_nom", "y_nom", "kappa")
               + tuple(f"T{i}" for i in range(1, 5)) + ("envelope_excess",))
    table = np.column_stack([flight.t, flight.s, flight.r, flight.r_nom, flight.kappa,
                             flight.thrusts, flight.excess])
    write_csv(out / "timeseries.csv", columns, table)
    write_json(out / "summary.json", flight.summary())
    return out
