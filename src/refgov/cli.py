"""The ``refgov`` command line: a thin layer over :mod:`refgov.jobs.runs` (docs/design.md section 9).

Bad input never ends in a traceback: every :class:`refgov.base.errors.RefgovError` and every usage
error becomes one line on stderr and exit status 2, and nothing is written before the input has
been checked. Every command writes its outputs all or nothing
(:func:`refgov.io.results.staged_outputs`), and Ctrl-C or SIGTERM ends it with one line and status
130 or 143 (:mod:`refgov.base.interrupts`). NumPy's floating-point warnings in refgov's code are
errors (one line, status 2); any other warning is one ``refgov: warning:`` line, and an option
the chosen command does not use is one ``refgov: note:`` line.

This module is long because it declares every command's options in one place, with the command
line's own wording of usage errors (choices with "did you mean", bounds) beside them.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any, Optional

import typer

from refgov.base.errors import RefgovError
from refgov.base.options import Backend, GovernorName, KappaMethod, Lifting, PlantName, Precision
from refgov.base.resources import DEFAULT_MAX_SAMPLES

def _show_flags_as_flags() -> None:
    """typer (0.29) labels every flag ``<bool>`` in the help, as if it took a value (``--json
    true`` then fails): show the flag alone. There is no public switch; the patch touches only
    the help's type column of boolean flags."""
    option = getattr(getattr(typer, "core", None), "TyperOption", None)
    shown = getattr(option, "display_type_rich", None)
    if shown is None or getattr(shown, "_refgov", False):
        return

    def display_type_rich(self: Any, ctx: Any) -> str | None:
        if getattr(self, "is_flag", False) and not getattr(self, "count", False):
            return None
        return shown(self, ctx)

    display_type_rich._refgov = True  # type: ignore[attr-defined]
    option.display_type_rich = display_type_rich


_show_flags_as_flags()

app = typer.Typer(
    name="refgov",
    help="Reference governors for quadrotor flight-envelope protection (Schieni et al.).",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    epilog="Example: refgov simulate paper-b --out results/paper-b",
)


ConfigOption = Annotated[
    Optional[Path],
    typer.Option("--config", help="TOML file of parameters and \\[scenario] overrides (README)."),
]
OutOption = Annotated[Optional[Path], typer.Option("--out", help="Folder for the outputs.")]
JsonOption = Annotated[bool, typer.Option("--json", help="Print one JSON object on stdout.")]
NoFiguresOption = Annotated[bool, typer.Option("--no-figures", help="Write no figures (the tables and "
                                               "summary only: faster, no matplotlib needed).")]
LiftingOption = Annotated[
    Lifting, typer.Option("--lifting", help="full: the paper's 44 coordinates; minimal: 28.",
                          case_sensitive=False)
]
MaxSamplesOption = Annotated[
    int, typer.Option("--max-samples", min=1, help="Refuse a flight of more samples than this "
                                                   "(memory and time grow with them).")
]
SchedulerOption = Annotated[
    Optional[str],
    typer.Option("--scheduler", help="Existing Dask scheduler, tcp://host:port "
                                     "(default: an embedded LocalCluster)."),
]
ClusterWorkersOption = Annotated[
    int, typer.Option("--workers", min=1, help="Worker processes of the LocalCluster.")
]
GovernorOption = Annotated[
    Optional[GovernorName],
    typer.Option("--governor", help="rg (the paper's), cg (command governor on the same set), "
                                    "linear-rg (no lifting), clamp (autopilot's cap), none, "
                                    "erg (explicit reference governor), cbf (CBF-QP filter).",
                 case_sensitive=False),
]
EtaOption = Annotated[
    Optional[float],
    typer.Option("--eta", help="The ERG's attraction smoothing radius, m/s (> 0; --governor erg)."),
]
AlphaOption = Annotated[
    Optional[float],
    typer.Option("--alpha", help="The CBF filter's class-K gain, 1/s (> 0; --governor cbf)."),
]


def _print_version(value: bool) -> None:
    if value:
        from refgov.base.version import __version__

        typer.echo(f"refgov {__version__}")
        raise typer.Exit()


def _print_root_list(value: bool) -> None:
    if value:
        _print_scenarios()
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool, typer.Option("--version", help="Print the version and exit.", callback=_print_version,
                           is_eager=True)
    ] = False,
    list_scenarios: Annotated[
        bool, typer.Option("--list", help="Print every scenario with its description and exit "
                                          "(as simulate --list).", callback=_print_root_list,
                           is_eager=True)
    ] = False,
) -> None:
    del version, list_scenarios  # handled eagerly by their callbacks


def _print_scenarios() -> None:
    from refgov.quadrotor.scenarios import all_scenarios

    scenarios = all_scenarios()
    width = max(len(name) for name in scenarios)
    for name, spec in scenarios.items():
        typer.echo(f"{name:<{width}}  {spec.description}")


def _load_config(config: Path | None, px4: bool = False):  # noqa: ANN202 - quadrotor.config.Config
    from refgov.quadrotor.config import read_config

    loaded = read_config(config)
    if loaded.controller is not None and not px4:
        from refgov.base.errors import ConfigError

        raise ConfigError(f"{config}: [controller] kind = 'px4' is taken by refgov design and "
                          "refgov simulate (rg or none); this command flies the "
                          "paper's controller only.")
    return loaded


@app.command(epilog="Example: refgov simulate paper-c --no-governor --out results/paper-c-free")
def simulate(
    scenario: Annotated[
        Optional[str],
        typer.Argument(help="A scenario name (see --list); custom flies --config's \\[trajectory]."),
    ] = None,
    config: ConfigOption = None,
    no_governor: Annotated[
        bool, typer.Option("--no-governor", help="Fly the nominal controller alone.")
    ] = False,
    kappa: Annotated[
        KappaMethod, typer.Option("--kappa", help="exact (closed form) or bisection (the paper's).",
                                  case_sensitive=False)
    ] = KappaMethod.exact,
    plant: Annotated[
        PlantName, typer.Option("--plant", help="design (the paper's model), nonlinear, rotorpy, "
                                "crazyflow (with --config examples/crazyflie.toml).",
                                case_sensitive=False)
    ] = PlantName.design,
    lifting: LiftingOption = Lifting.full,
    out: OutOption = None,
    json_out: JsonOption = False,
    no_cache: Annotated[bool, typer.Option("--no-cache", help="Recompute the sets.")] = False,
    no_figures: NoFiguresOption = False,
    list_scenarios: Annotated[
        bool, typer.Option("--list", help="Print every scenario with its description and exit.")
    ] = False,
    wind: Annotated[
        str, typer.Option("--wind", help="none, constant:WX,WY, sine:AMP,PERIOD, steps:MAX or "
                                        "dryden:SIGMA[,MEANX,MEANY] (m/s, s); see docs/wind.md.")
    ] = "none",
    seed: Annotated[int, typer.Option("--seed", min=0, help="Seed of the random winds.")] = 0,
    backend: Annotated[
        Backend, typer.Option("--backend", help="auto/numpy/numba (the Python governor), or c "
                                                "(the C export in float64, built with cc, the "
                                                "same answers) or c-float32 (sound float32).",
                                case_sensitive=False)
    ] = Backend.auto,
    max_samples: MaxSamplesOption = DEFAULT_MAX_SAMPLES,
    governor: GovernorOption = None,
    eta: EtaOption = None,
    alpha: AlphaOption = None,
    campaign: Annotated[
        Optional[Path], typer.Option("--campaign", help="A campaign folder: fly its --flight again.")
    ] = None,
    flight: Annotated[
        Optional[str], typer.Option("--flight", help="The flight_id to fly again (with --campaign).")
    ] = None,
) -> None:
    """Fly one scenario; write timeseries.csv, summary.json and figures/*.png."""
    from refgov.jobs import runs

    if campaign is not None or flight is not None:  # re-fly one campaign flight exactly
        from refgov.jobs.campaign.replay import replay_command

        if campaign is None:
            from refgov.base.errors import ConfigError

            raise ConfigError("--flight needs --campaign DIR (the campaign's output folder).")
        replay_command(campaign, flight, out, json_out, figures=not no_figures)
        return
    if list_scenarios:
        _print_scenarios()
        return
    if scenario is None:
        from refgov.base.errors import ConfigError

        raise ConfigError("Missing the scenario to fly; 'refgov simulate --list' prints them.")
    if no_governor and governor not in (None, GovernorName.none):
        from refgov.base.errors import ConfigError

        raise ConfigError(f"--no-governor contradicts --governor {governor.value}; give one of them.")
    policy = GovernorName.none if no_governor else (governor or GovernorName.rg)
    _note_ignored(policy, kappa, backend, lifting)
    loaded = _load_config(config, px4=True)
    params, overrides, disturbance = loaded.params, loaded.overrides, loaded.disturbance
    spec = runs.get_scenario(scenario)  # raises ConfigError listing the valid names
    if loaded.controller is not None:
        if wind not in (None, "none") or backend not in (Backend.auto,) or kappa is not KappaMethod.exact:
            from refgov.base.errors import ConfigError

            raise ConfigError("the PX4 cascade's flights take no --wind, --backend or --kappa (still "
                              "air, the Python governor, the exact kappa)")
        _simulate_px4(loaded, spec, policy, plant, lifting, not no_cache and not no_governor,
                      out, json_out)
        return
    if backend in (Backend.c, Backend.c_float32):  # checked before anything flies
        from refgov.base.errors import ConfigError
        from refgov.export.build import backend_precision, host_compiler

        backend_precision(backend.value)
        host_compiler()
        if kappa is not KappaMethod.exact:
            raise ConfigError("--backend c implements the exact kappa only (use --kappa exact)")
    from refgov.quadrotor.wind_spec import WindSpec

    wind_spec = WindSpec.parse(wind)  # a malformed spec is one line, before anything runs
    default_name = (
        spec.name
        + ("" if plant is PlantName.design else f"-{plant.value}")
        + ("" if wind_spec.kind == "none" else f"-wind-{wind_spec.kind}")
        + ("-no-governor" if policy is GovernorName.none else "")
        + ("" if policy in (GovernorName.rg, GovernorName.none) else f"-{policy.value}")
    )
    out_dir = out if out is not None else Path("results") / default_name
    run = runs.run_scenario(
        spec,
        params,
        governor=policy,
        kappa_method=kappa,
        lifting=lifting,
        cache=_cache_setting(not no_cache and not no_governor),
        progress=not json_out,
        overrides=overrides,
        plant=plant,
        wind=wind_spec,
        seed=seed,
        disturbance=disturbance,
        backend=backend,
        max_samples=max_samples,
        eta=eta,
        alpha=alpha,
    )
    with staged_outputs(out_dir):  # all files or none
        runs.write_run(run, out_dir, figures=not no_figures)
    if json_out:
        sys.stdout.write(runs.summary_json(run))
    else:
        runs.print_run(run, out_dir)


def _simulate_px4(loaded: Any, spec: Any, policy: Any, plant: Any, lifting: Any, cache: bool,
                  out: Path | None, json_out: bool) -> None:
    """``refgov simulate`` with ``[controller] kind = "px4"``: the cascade's flight."""
    from refgov.base.errors import ConfigError
    from refgov.jobs import runs

    if policy not in (GovernorName.rg, GovernorName.none):
        raise ConfigError(f"the PX4 cascade is flown with --governor rg or --no-governor, not {policy.value}")
    if plant not in (PlantName.design, PlantName.nonlinear, PlantName.rotorpy):
        raise ConfigError(f"the PX4 cascade flies --plant design, nonlinear or rotorpy, not {plant.value}")
    governed = policy is GovernorName.rg
    flight = runs.run_px4_scenario(spec, loaded.params, loaded.controller, governed=governed,
                                   plant=plant.value, lifting=lifting, cache=_cache_setting(cache),
                                   overrides=loaded.overrides, progress=not json_out)
    name = (f"{spec.name}-px4" + ("" if plant is PlantName.design else f"-{plant.value}")
            + ("" if governed else "-no-governor"))
    out_dir = out if out is not None else Path("results") / name
    with staged_outputs(out_dir):
        runs.write_px4_run(flight, out_dir)
    if json_out:
        from refgov.io.results import to_json

        sys.stdout.write(to_json(flight.summary()))
    else:
        summary = flight.summary()
        typer.echo(f"{spec.name} with the PX4 cascade on the {plant.value} plant, "
                   f"{'governed' if governed else 'ungoverned'}: {summary['violating_samples']} of "
                   f"{summary['samples']} samples outside the envelope (largest excess "
                   f"{summary['max_envelope_excess']:.4g}), max tilt {summary['max_tilt_deg']:.3g} deg, "
                   f"min kappa {summary['min_kappa']:.3g}; written to {out_dir}")


@app.command(epilog="Example: refgov design --lifting minimal --json --out sets/")
def design(
    config: ConfigOption = None,
    json_out: JsonOption = False,
    out: OutOption = None,
    no_cache: Annotated[bool, typer.Option("--no-cache", help="Recompute, ignore the cache.")] = False,
    lifting: LiftingOption = Lifting.full,
) -> None:
    """Compute (or load from cache) the sets O_inf,Z1 and O_inf,Z; print their sizes."""
    from refgov.jobs import runs

    loaded = _load_config(config, px4=True)
    params, disturbance = loaded.params, loaded.disturbance
    if loaded.controller is not None and not json_out:
        typer.echo(loaded.controller.report(), err=True)
    result = runs.design_sets(params, lifting=lifting, cache=_cache_setting(not no_cache),
                              progress=not json_out, disturbance=disturbance,
                              controller=loaded.controller)
    if out is not None:
        with staged_outputs(out):
            out.mkdir(parents=True, exist_ok=True)
            result.save(out / "sets.npz")
    beside = None
    if loaded.controller is not None:  # the paper controller's sets of the same vehicle
        import warnings

        with warnings.catch_warnings():  # its validity notes are the paper controller's, not asked for
            warnings.simplefilter("ignore")
            beside = runs.design_sets(params, lifting=lifting, cache=_cache_setting(not no_cache))
    if json_out:
        sys.stdout.write(runs.design_json(result, beside))
    else:
        runs.print_design(result, beside=beside)


@app.command(epilog="Example: refgov demo --plants nonlinear --out results")
def demo(
    config: ConfigOption = None,
    out: Annotated[Path, typer.Option("--out", help="Folder for everything.")] = Path("results"),
    lifting: LiftingOption = Lifting.full,
    plants: Annotated[
        str, typer.Option("--plants", help="Comma-separated plants besides the design model "
                                           "for the validation table ('' for none).")
    ] = "nonlinear,rotorpy",
    workers: Annotated[int, typer.Option("--workers", min=1, help="Processes for the plants.")] = 2,
) -> None:
    """The main job: design, every scenario with and without the governor, figures, report."""
    from refgov.jobs import report
    from refgov.base.errors import ConfigError
    from refgov.flight.plants import PLANTS

    params = _load_config(config).params
    chosen = tuple(p for p in (x.strip() for x in plants.split(",")) if p)
    unknown = [p for p in chosen if p not in PLANTS or p == "design"]
    if unknown:
        raise ConfigError(f"--plants takes nonlinear and/or rotorpy, not {', '.join(unknown)}")
    if "rotorpy" in chosen:
        from refgov.flight.plants import make_plant

        make_plant("rotorpy", params)  # a missing RotorPy is reported before anything runs
    with staged_outputs(out):  # the whole report or nothing
        path = report.run_demo(params, out, lifting=lifting.value, plants=chosen, workers=workers,
                               cache=_cache_setting(True), progress=True)
    typer.echo(f"report: {path}")


@app.command(epilog="Example: refgov sweep --workers 2 --out results/sweep")
def sweep(
    config: ConfigOption = None,
    grid: Annotated[
        Optional[Path],
        typer.Option("--grid", help="TOML file of the sweep axes (see refgov.jobs.sweep.spec); "
                                    "default: R in {1, 1.8, 2.5} m x w in 0.5..2.5 rad/s."),
    ] = None,
    scheduler: SchedulerOption = None,
    workers: ClusterWorkersOption = 2,
    out: Annotated[
        Path, typer.Option("--out", help="Folder for sweep.csv, summary.json, figures; "
                                         "rerun with the same folder to resume.")
    ] = Path("results") / "sweep",
    json_out: JsonOption = False,
    no_figures: NoFiguresOption = False,
    max_samples: MaxSamplesOption = DEFAULT_MAX_SAMPLES,
    governor: GovernorOption = None,
) -> None:
    """The flight-envelope map: governed and ungoverned flights over a grid, on Dask."""
    from refgov.jobs import sweep as sweep_mod
    from refgov.base.interrupts import resumable
    from refgov.jobs.journaled import journaled_points

    params = _load_config(config).params  # scenario overrides do not apply to a sweep
    spec = sweep_mod.load_spec(grid)
    if governor is not None:  # the command line's choice overrides the grid file's
        import dataclasses

        spec = dataclasses.replace(spec, governor=governor.value)
    points = spec.points(params)  # every input checked before anything is written or started
    _warn_vehicles(p.params for p in points)  # here: the workers keep quiet
    _cache_setting(True)  # the workers cache their designs; say once if they cannot
    ids = [p.id for p in points]
    # The table, summary and figures all or none; the journal keeps each point as it finishes.
    with staged_outputs(out), resumable(len(ids), lambda: journaled_points(out, ids)):
        outcome = sweep_mod.run_sweep(spec, params, out, scheduler=scheduler, workers=workers,
                                      progress=not json_out, figures=not no_figures,
                                      max_samples=max_samples)
    _report_journaled_run(outcome, json_out, sweep_mod.print_summary, "point")


def _report_journaled_run(outcome: Any, json_out: bool, print_summary: Any, unit: str) -> None:
    """A sweep's or campaign's summary on stdout (JSON, or its table); status 1 with one line
    when some of its ``unit``s failed (they are not journaled: a rerun tries them again)."""
    if json_out:
        from refgov.io.results import to_json

        sys.stdout.write(to_json(outcome.summary))
    else:
        print_summary(outcome)
    failed = outcome.summary[f"failed_{unit}s"]
    if failed:
        _error_line(f"{failed} {unit}(s) failed (rerun to retry): {outcome.summary['errors'][0]}")
        raise typer.Exit(1)


@app.command(epilog="Example: refgov compare --no-sweep --out results/compare")
def compare(
    config: ConfigOption = None,
    out: Annotated[Path, typer.Option("--out", help="Folder for compare.md and its figures.")]
    = Path("results") / "compare",
    sweep: Annotated[bool, typer.Option("--sweep/--no-sweep", help="Also the envelope maps of "
                                                                   "the set governors, erg, cbf.")] = True,
    robust: Annotated[bool, typer.Option("--robust/--no-robust", help="Also fly the sets robust to "
                                                                     "wind_max = [2, 2].")] = True,
    workers: Annotated[int, typer.Option("--workers", min=1, help="Processes.")] = 2,
    policies: Annotated[
        str, typer.Option("--policies", help="Comma-separated policies to fly (default all: "
                                             "rg, cg, linear-rg, clamp, none, erg, cbf).")
    ] = "",
    json_out: JsonOption = False,
) -> None:
    """The policies side by side (rg, cg, linear-rg, clamp, none, erg, cbf), nominal and robust sets."""
    from refgov.base.options import choose
    from refgov.jobs.comparison import COMPARISON_POLICIES, comparison_section
    from refgov.quadrotor.design import design_envelope
    from refgov.io.results import to_json, write_text_atomic

    chosen = tuple(choose(GovernorName, p, "--policies").value
                   for p in (x.strip() for x in policies.split(",")) if p) or COMPARISON_POLICIES
    params = _load_config(config).params
    cache = _cache_setting(True)
    designs = {"nominal": design_envelope(params, cache=cache)}
    if robust:
        from refgov.jobs.robustness import WIND_ROBUST

        designs["robust"] = design_envelope(params, cache=cache, disturbance=WIND_ROBUST)
    with staged_outputs(out):  # the report and its figures all or none
        out.mkdir(parents=True, exist_ok=True)
        numbers: dict[str, Any] = {}
        text = comparison_section(params, out, designs=designs, sweep=sweep, workers=workers,
                                  cache=cache, progress=not json_out,
                                  policies=chosen, collect=numbers)
        path = write_text_atomic(out / "compare.md", "# Policies side by side\n\n" + text + "\n")
    if json_out:  # the envelope's keys, radii in m, as JSON's strings
        numbers["envelope"] = {g: {f"{R:g}": rate for R, rate in by.items()}
                               for g, by in (numbers.get("envelope") or {}).items()} or None
        sys.stdout.write(to_json({"report": str(path), **numbers}))
    else:
        typer.echo(f"report: {path}")


@app.command(epilog="Example: refgov robust --flights 50 --plants design --out results/robust")
def robust(
    config: ConfigOption = None,
    out: Annotated[Path, typer.Option("--out", help="Folder for the tables, figure and robust.md.")]
    = Path("results") / "robust",
    plants: Annotated[
        str, typer.Option("--plants", help="Comma-separated plants: design (25 deg, wind-robust "
                                           "design), nonlinear and/or rotorpy (15 deg, "
                                           "mismatch-robust design).")
    ] = "design,nonlinear",
    flights: Annotated[int, typer.Option("--flights", min=0, help="Random flights per robust design.")] = 200,
    price: Annotated[bool, typer.Option("--price/--no-price", help="Measure the tracking price.")] = True,
    seed: Annotated[int, typer.Option("--seed", min=0, help="Seed of the random flights and winds.")] = 0,
    workers: Annotated[int, typer.Option("--workers", min=1, help="Processes.")] = 2,
    quick: Annotated[bool, typer.Option("--quick", help="The wind table on paper-c only, still "
                                                        "air and two winds at the bound.")] = False,
    json_out: JsonOption = False,
) -> None:
    """Nominal against robust designs under wind and model mismatch, with random flights."""
    from refgov.jobs import robustness
    from refgov.base.errors import ConfigError
    from refgov.flight.plants import PLANTS
    from refgov.io.results import to_json

    params = _load_config(config).params
    chosen = tuple(p for p in (x.strip() for x in plants.split(",")) if p)
    unknown = [p for p in chosen if p not in PLANTS]
    if unknown or not chosen:
        raise ConfigError(f"--plants takes design, nonlinear and/or rotorpy, not {plants!r}")
    if "rotorpy" in chosen:
        from refgov.flight.plants import make_plant

        make_plant("rotorpy", params)  # a missing RotorPy is reported before anything runs
    with staged_outputs(out):  # the tables, figure and robust.md all or none
        summary = robustness.run_study(params, out, plants=chosen, flights=flights, price=price,
                                       seed=seed, workers=workers, cache=_cache_setting(True),
                                       progress=not json_out, quick=quick)
    if json_out:
        sys.stdout.write(to_json(summary))
    else:
        typer.echo(f"report: {out / 'robust.md'}")


@app.command(epilog="Example: refgov campaign campaign.toml --workers 2 --out results/campaign")
def campaign(
    file: Annotated[Path, typer.Argument(help="TOML file of the campaign (see refgov.jobs.campaign.spec).")],
    scheduler: SchedulerOption = None,
    workers: ClusterWorkersOption = 2,
    out: Annotated[
        Path, typer.Option("--out", help="Folder for flights.csv, summary.json, figures; "
                                         "rerun with the same folder to resume.")
    ] = Path("results") / "campaign",
    json_out: JsonOption = False,
    no_figures: NoFiguresOption = False,
    max_samples: MaxSamplesOption = DEFAULT_MAX_SAMPLES,
) -> None:
    """A verification campaign: randomised flights on every plant, on Dask."""
    from refgov.jobs import campaign as campaign_mod
    from refgov.jobs.campaign.outputs import is_campaign_row
    from refgov.base.interrupts import resumable
    from refgov.jobs.journaled import journaled_points

    spec = campaign_mod.load_campaign(file)  # every key checked before anything is written
    _warn_vehicles(spec.vehicle_list())  # here: the workers keep quiet
    total = spec.flight_count
    _cache_setting(True)  # the workers cache their designs; say once if they cannot
    # The table, summary and figures all or none; the journal keeps each flight as it lands.
    with staged_outputs(out), resumable(
            total, lambda: journaled_points(out, [f.id for f in spec.flights()], is_campaign_row),
            "flights"):
        outcome = campaign_mod.run_campaign(spec, out, scheduler=scheduler, workers=workers,
                                            progress=not json_out, figures=not no_figures,
                                            max_samples=max_samples)
    _report_journaled_run(outcome, json_out, campaign_mod.print_summary, "flight")


# -- refgov export c: the online governor as C for a flight controller (docs/embedded.md) -------

export_app = typer.Typer(help="Export the online governor for other targets.",
                         no_args_is_help=True, add_completion=False,
                         epilog="Example: refgov export c --out export/ --precision float32")
app.add_typer(export_app, name="export")


@export_app.command("c", epilog="Example: refgov export c --out export/ --lifting minimal --precision float32")
def export_c(
    out: Annotated[Path, typer.Option("--out", help="Folder for refgov_governor.h, "
                                                    "refgov_governor.c and manifest.json.")],
    config: ConfigOption = None,
    lifting: LiftingOption = Lifting.full,
    precision: Annotated[
        Precision, typer.Option("--precision", help="float32: sound in exact arithmetic; "
                                                    "float64: the Python governor's answers.",
                                case_sensitive=False)
    ] = Precision.float32,
    sets: Annotated[
        Optional[Path], typer.Option("--sets", help="Export this sets.npz (refgov design --out) "
                                                    "instead of designing; it must match the config.")
    ] = None,
    json_out: JsonOption = False,
) -> None:
    """Write the governor as dependency-free C99: refgov_governor.h/.c and manifest.json."""
    from refgov.jobs import runs
    from refgov.export import generate_c, write_c_export
    from refgov.export.fields import load_sets_npz
    from refgov.export.provenance import quadrotor_provenance
    from refgov.io.results import to_json

    from refgov.quadrotor.design import design_fingerprint

    loaded = _load_config(config)
    params, disturbance = loaded.params, loaded.disturbance
    if sets is None:
        source = runs.design_for(params, loaded.overrides.trajectory, lifting.value, progress=not json_out,
                                 cache=_cache_setting(True), disturbance=disturbance)  # 3-D: the 3-D design
    else:
        source = load_sets_npz(sets, design_fingerprint(params, disturbance), lifting.value,
                               params.decay_factor, quadrotor_provenance(params, disturbance))
    export = generate_c(source, precision.value)  # everything generated before anything is written
    with staged_outputs(out):
        write_c_export(export, out)
    manifest = export.manifest
    if json_out:
        sys.stdout.write(to_json({k: manifest[k] for k in ("rows", "dim", "precision", "lifting",
                                                           "table_bytes", "fingerprint")}))
    else:
        typer.echo(f"{out}: {manifest['rows']} rows x {manifest['dim']} coordinates, "
                   f"{manifest['precision']}, {manifest['table_bytes']} bytes of tables")


def staged_outputs(*folders: Path):  # noqa: ANN201 - a context manager
    """:func:`refgov.io.results.staged_outputs`, imported when a command writes."""
    from refgov.io.results import staged_outputs as staged

    return staged(*folders)


_CACHE_WARNED: list[str] = []


def _cache_setting(use_cache: bool) -> bool:
    """``use_cache``, unless the cache folder cannot be written: then False, said once."""
    if not use_cache:
        return False
    from refgov.io.cache import cache_problem, default_cache_dir

    problem = cache_problem(default_cache_dir())
    if problem is None:
        return True
    if not _CACHE_WARNED:
        _CACHE_WARNED.append(problem)
        _warning_line(f"{problem}; computing the sets without it")
    return False


def _warn_vehicles(vehicles: Any) -> None:
    """The model-validity warnings of each distinct vehicle of a sweep or a campaign, said in this
    process (the cluster's workers drop theirs: refgov.jobs.batches.QuietWarnings)."""
    from refgov.quadrotor.validity import warn_model_validity

    seen = set()
    for params in vehicles:
        if params.fingerprint() not in seen:
            seen.add(params.fingerprint())
            warn_model_validity(params)


def _note_ignored(policy: GovernorName, kappa: KappaMethod, backend: Backend, lifting: Lifting) -> None:
    """A note for each option the chosen policy does not use (given away from its default)."""
    what = "--no-governor" if policy is GovernorName.none else f"--governor {policy.value}"
    uses_set = policy in (GovernorName.rg, GovernorName.cg, GovernorName.linear_rg)
    if kappa is not KappaMethod.exact and not uses_set:
        _note_line(f"--kappa {kappa.value} is ignored: {what} has no kappa to find.")
    if backend is not Backend.auto and policy not in (GovernorName.rg, GovernorName.linear_rg):
        _note_line(f"--backend {backend.value} is ignored: {what} does not run the governor's step.")
    if lifting is not Lifting.full and policy not in (GovernorName.rg, GovernorName.cg):
        _note_line(f"--lifting {lifting.value} is ignored: {what} uses no lifted set.")


def _note_line(message: str) -> None:
    sys.stderr.write(f"refgov: note: {_one_line(message)}\n")


def _one_line(message: object) -> str:
    return " ".join(str(message).split())


def _error_line(message: str) -> None:
    sys.stderr.write(f"refgov: error: {_one_line(message)}\n")


def _warning_line(message: str) -> None:
    sys.stderr.write(f"refgov: warning: {_one_line(message)}\n")


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:  # noqa: ANN001
    """``warnings.showwarning`` of the command line: one line, each text once, held until the
    command succeeds (a command that fails on bad input says that one line alone)."""
    from refgov.base.errors import RefgovWarning

    text = _one_line(message)
    if not issubclass(category, RefgovWarning):  # refgov's own are sentences; others name their kind
        text += f" ({category.__name__})"
    if text not in _SHOWN_WARNINGS:
        _SHOWN_WARNINGS.add(text)
        _HELD_WARNINGS.append(text)


_SHOWN_WARNINGS: set[str] = set()
_HELD_WARNINGS: list[str] = []


def _run(command, argv: list[str] | None):  # noqa: ANN001, ANN202
    """The command under the command line's warning policy and signal handling."""
    import warnings

    from refgov.base.interrupts import handle_interrupts

    with warnings.catch_warnings(), handle_interrupts():
        warnings.showwarning = _show_warning
        # A floating-point warning in refgov's own code means a number went out of range: an
        # error of the input's making, reported as one line (the test suite does the same).
        warnings.filterwarnings("error", category=RuntimeWarning, module=r"refgov(\.|$)")
        return command.main(args=argv, prog_name="refgov", standalone_mode=False)


def _usage_message(exc: Any) -> str:
    """A usage error in refgov's words: a bad choice as ``choose`` says it (with "did you mean"),
    the rest as the parser says it without its validation library's prefix."""
    from refgov.base.validate import did_you_mean

    param = getattr(exc, "param", None)
    descriptor = getattr(param, "type_descriptor", None)
    cause = exc.__cause__
    errors = getattr(cause, "errors", None)
    if descriptor is not None and getattr(descriptor, "is_choice", False) and callable(errors):
        given = errors()[0].get("input") if errors() else None
        names = [getattr(c, "value", c) for c in descriptor.choices or ()]
        option = "/".join(param.opts) or param.name
        return (f"{option} must be one of {', '.join(map(str, names))}; got {given!r}"
                f"{did_you_mean(given, names) or '.'}")
    if param is not None and callable(errors) and errors():
        error = errors()[0]
        option = "/".join(getattr(param, "opts", ()) or ()) or param.name
        given, kind, ctx = error.get("input"), error.get("type", ""), error.get("ctx") or {}
        bounds = {"greater_than_equal": (">=", "ge"), "greater_than": (">", "gt"),
                  "less_than_equal": ("<=", "le"), "less_than": ("<", "lt")}
        if kind in bounds and bounds[kind][1] in ctx:
            return f"{option} must be {bounds[kind][0]} {ctx[bounds[kind][1]]}; got {given!r}."
        if kind.endswith("_parsing"):
            return f"{option} must be {'an integer' if kind.startswith('int') else 'a number'}; got {given!r}."
    text = exc.format_message().replace("Value error, ", "")
    if text.startswith("Got unexpected extra argument"):
        text += "; flags such as --json take no value"
    return text


def _failure_status(exc: BaseException, click_exception: type[Exception]) -> int:
    """The exit status of a command that raised ``exc``, after its one line on stderr; ``exc``
    itself when it is none of the errors the command line reports (a bug: its traceback)."""
    from refgov.base.interrupts import interruption_behind

    interrupted = interruption_behind(exc)  # also an extension's ImportError from the signal
    if interrupted is not None:
        sys.stderr.write(f"refgov: {interrupted.message()}\n")
        return interrupted.exit_status
    if isinstance(exc, click_exception):
        if type(exc).__name__ == "NoArgsIsHelpError":  # `refgov` alone: its help is printed
            return 0
        _error_line(_usage_message(exc))
        return 2 if getattr(exc, "exit_code", 2) in (1, 2) else int(exc.exit_code)
    if isinstance(exc, RefgovError):
        _error_line(str(exc))
        return 2
    if isinstance(exc, OSError):  # unreadable config, unwritable output folder
        _error_line(f"{exc.strerror or exc}: {exc.filename}" if exc.filename else str(exc))
        return 2
    if isinstance(exc, (RuntimeWarning, FloatingPointError)):  # see _run
        _error_line(f"A number went out of range ({exc}); an input is too large or too small "
                    "to compute with.")
        return 2
    if isinstance(exc, KeyboardInterrupt):  # SIGINT outside the handled block
        sys.stderr.write("refgov: interrupted; nothing written\n")
        return 130
    raise exc


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``refgov`` script; returns the exit status.

    Usage errors and :class:`~refgov.base.errors.RefgovError` give one line on stderr and status 2;
    SIGINT and SIGTERM one line and status 130 or 143 (:class:`refgov.base.interrupts.Interrupted`).
    """
    try:
        from typer._click.exceptions import ClickException  # typer >= 0.26 vendors click
    except ImportError:  # pragma: no cover - older typer
        from click.exceptions import ClickException  # type: ignore[no-redef]

    _CACHE_WARNED.clear()  # "said once" means once per command
    _SHOWN_WARNINGS.clear()
    _HELD_WARNINGS.clear()
    command = typer.main.get_command(app)
    try:
        rv = _run(command, argv)
    except BaseException as exc:
        return _failure_status(exc, ClickException)
    for text in _HELD_WARNINGS:
        _warning_line(text)
    return rv if isinstance(rv, int) else 0


if __name__ == "__main__":  # pragma: no cover
    from refgov.base.interrupts import exit_process

    exit_process(main())  # the job is done: a signal during shutdown changes nothing
