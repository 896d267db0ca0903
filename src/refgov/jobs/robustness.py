"""Nominal against robust designs in wind and on the rigid body: the robustness study.

Two pairs of designs are compared, each flown under the same winds:

- on the **design plant**, at the paper's 25 deg envelope: the nominal sets against the sets
  robust to every horizontal wind ``|w_x|, |w_y| <= 2 m/s`` (:data:`WIND_ROBUST`);
- on the **nonlinear plant** (the rigid body with its continuous inner loop) and on **RotorPy**,
  at a 15 deg envelope: the nominal sets against the sets robust to wind ``<= 1 m/s`` *and* the
  rigid body's mismatch with the design model (:data:`MISMATCH_ROBUST`). At 25 deg the derived
  mismatch is too large for any robust set (the design says so, naming what to lower), so the
  guarantee on the rigid body is offered at 15 deg, 90 deg/s.

Winds are drawn per kind and strength (:func:`study_wind`): steady, sinusoidal, random steps and
Dryden gusts clipped to the strength. :func:`random_flights` draws flights over trajectories
(circle, ramped circle, lemniscate), starts (offset, velocity) and winds within the bound;
:func:`price_table` measures what robustness costs in tracking. The demo runs a short version
(:func:`demo_section`); ``refgov robust`` the whole study.

This module is long because it is one study: the cases, the wind recipes, the random flights, the
tables, the figure and the markdown all read the same case list and rows, and the demo's section is
a short run of the same functions.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from refgov.base.formatting import format_cell
from refgov.io.cache import CacheSetting
from refgov.quadrotor.config import ScenarioOverrides
from refgov.base.interrupts import process_pool
from refgov.flight.metrics import FINAL_WINDOW_S, flight_metrics
from refgov.quadrotor.design import EnvelopeDesign, design_envelope
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.robust import DisturbanceSpec
from refgov.quadrotor.scenarios import CUSTOM
from refgov.quadrotor.trajectories import Circle, Lemniscate, RampedCircle

__all__ = [
    "MISMATCH_ENVELOPE_DEG",
    "MISMATCH_ROBUST",
    "WIND_KINDS",
    "WIND_ROBUST",
    "Case",
    "demo_section",
    "feasible_rate_in_wind",
    "mismatch_parameters",
    "price_table",
    "random_flights",
    "run_study",
    "study_cases",
    "study_wind",
    "wind_table",
]

#: The wind-robust design of the design-plant comparison.
WIND_ROBUST = DisturbanceSpec(wind_max=(2.0, 2.0))
#: Pitch and roll limit of the rigid-body comparison, deg (the largest on our grid with a robust
#: design for 1 m/s of wind plus the mismatch at 90 deg/s; see docs/robust-design.md).
MISMATCH_ENVELOPE_DEG = 15.0
#: The rigid-body design: wind ``<= 1 m/s`` plus the mismatch, body rates kept within 90 deg/s.
MISMATCH_ROBUST = DisturbanceSpec(wind_max=(1.0, 1.0), model_mismatch="nonlinear", rate_max_deg_s=90.0)
#: The rigid-body design at the paper's 25 deg: the tilt inner loop, 2 m/s of wind plus its
#: mismatch, body rates within 75 deg/s and speeds within 3 m/s (docs/robust-design.md).
TILT_ROBUST = DisturbanceSpec(wind_max=(2.0, 2.0), model_mismatch="nonlinear", inner_loop="tilt",
                              rate_max_deg_s=75.0, speed_max_mps=3.0)
#: Relative tolerance of "tracked" in the price (the sweep's).
TRACKED_TOLERANCE = 0.05
#: Wind kinds of the tables, in order.
WIND_KINDS: tuple[str, ...] = ("constant", "sine", "steps", "dryden")


def mismatch_parameters(params: QuadrotorParameters) -> QuadrotorParameters:
    """``params`` with pitch and roll limited to :data:`MISMATCH_ENVELOPE_DEG`."""
    limit = math.radians(MISMATCH_ENVELOPE_DEG)
    return dataclasses.replace(params, theta_max=min(params.theta_max, limit),
                               phi_max=min(params.phi_max, limit))


@dataclasses.dataclass(frozen=True)
class Case:
    """One design flown on one plant: ``label`` (``nominal`` or ``robust``), the vehicle it was
    designed for and the disturbance (None: nominal)."""

    label: str
    plant: str
    params: QuadrotorParameters
    disturbance: DisturbanceSpec | None

    def design(self, cache: CacheSetting = None) -> EnvelopeDesign:
        """The case's sets (from the cache when there)."""
        return design_envelope(self.params, cache=cache, disturbance=self.disturbance)

    @property
    def wind_max(self) -> float:
        """The wind bound the robust partner of this case is designed for, m/s."""
        spec = WIND_ROBUST if self.plant == "design" else MISMATCH_ROBUST
        return float(max(spec.wind_max))


def study_cases(params: QuadrotorParameters, plants: Sequence[str] = ("design", "nonlinear")) -> list[Case]:
    """Nominal and robust, per plant (the design plant at ``params``' envelope with
    :data:`WIND_ROBUST`; the others at :func:`mismatch_parameters` with :data:`MISMATCH_ROBUST`)."""
    out = []
    for plant in plants:
        if plant == "design":
            out += [Case("nominal", plant, params, None), Case("robust", plant, params, WIND_ROBUST)]
        else:
            mp = mismatch_parameters(params)
            out += [Case("nominal", plant, mp, None), Case("robust", plant, mp, MISMATCH_ROBUST)]
    return out


@dataclasses.dataclass(frozen=True)
class WindRecipe:
    """How to draw a wind (picklable, unlike some winds): :func:`refgov.flight.wind.make_wind`'s
    arguments. ``kind`` and ``strength`` (m/s) say which table cell it belongs to."""

    spec: str
    kind: str
    strength: float
    seed: int = 0
    clip: tuple[float, float] | None = None
    vertices: bool = False

    def build(self, duration: float, Ts: float) -> Any:
        """The wind (None for still air)."""
        from refgov.flight.wind import make_wind

        if self.spec == "none":
            return None
        options = {"vertices": True} if self.vertices else {}
        return make_wind(self.spec, seed=self.seed, duration=duration, sample_time=Ts,
                         clip=self.clip, **options)


def study_wind(kind: str, strength: float, seed: int = 0) -> WindRecipe:
    """The wind of one table cell.

    ``constant``: ``(s, -s)``; ``sine``: amplitude ``s``, period 3 s; ``steps``: random steps
    within ``+-s``; ``dryden``: gusts of RMS ``s / 2`` about a mean ``(s / 2, -s / 2)``, clipped
    to ``+-s`` per axis. Strength 0 is still air.
    """
    s = float(strength)
    if s == 0.0:
        return WindRecipe("none", "none", 0.0)
    if kind == "constant":
        return WindRecipe(f"constant:{s:g},{-s:g}", kind, s)
    if kind == "sine":
        return WindRecipe(f"sine:{s:g},3", kind, s)
    if kind == "steps":
        return WindRecipe(f"steps:{s:g}", kind, s, seed)
    if kind == "dryden":
        return WindRecipe(f"dryden:{s / 2:g},{s / 2:g},{-s / 2:g}", kind, s, seed, (s, s))
    raise ValueError(f"unknown wind kind {kind!r}")


def _row(case: Case, design: EnvelopeDesign, scenario: Any, recipe: WindRecipe, seed: int,
         overrides: ScenarioOverrides | None = None) -> dict[str, Any]:
    """Fly one governed flight; its metrics (a worker task)."""
    from refgov.jobs.runs import run_scenario
    from refgov.quadrotor.scenarios import get_scenario

    duration = (overrides.duration if overrides is not None and overrides.duration is not None
                else get_scenario(scenario).duration if isinstance(scenario, str) else scenario.duration)
    wind = recipe.build(duration, case.params.Ts)
    run = run_scenario(scenario, case.params, design=design, plant=case.plant, wind=wind, seed=seed,
                       with_ungoverned=False, overrides=overrides)
    m = flight_metrics(run.result)
    s = run.summary
    return {
        "design": case.label, "plant": case.plant, "scenario": run.scenario.name,
        "wind": s["wind"], "kind": recipe.kind, "strength_mps": recipe.strength,
        "max_wind_mps": s["max_wind_mps"],
        "violations": int(m["violations"]),
        "max_excess": m["max_excess"],
        "max_intersample_excess": m["max_intersample_excess"],
        "max_angle_deg": math.degrees(m["max_angle_rad"]),
        "limit_deg": math.degrees(case.params.theta_max),
        "inadmissible_steps": int(s.get("inadmissible_steps", 0)),
        "rms_tracking_error_last_5s_m": m["rms_tracking_error_final_window_m"],
        "governor_active_fraction": m["governor_active_fraction"],
        "wall_seconds": m["wall_seconds"],
    }


def _run_all(tasks: list[tuple[Any, ...]], workers: int,
             progress: Callable[[int, int], None] | None) -> list[dict[str, Any]]:
    out: list[dict[str, Any] | None] = [None] * len(tasks)
    if workers <= 1:
        for i, t in enumerate(tasks):
            out[i] = _row(*t)
            if progress:
                progress(i + 1, len(tasks))
        return [r for r in out if r is not None]
    with process_pool(workers) as pool:  # stopped at once on Ctrl-C or an error
        futures = [pool.submit(_row, *t) for t in tasks]
        for i, f in enumerate(futures):
            out[i] = f.result()
            if progress:
                progress(i + 1, len(tasks))
    return [r for r in out if r is not None]


def wind_table(
    cases: Sequence[Case], scenarios: Sequence[str], kinds: Sequence[str], strengths: Sequence[float],
    *, seed: int = 0, workers: int = 2, cache: CacheSetting = None, duration: float | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[dict[str, Any]]:
    """Every case on every scenario under every wind kind and strength (governed flights).

    Strength 0 is flown once per case and scenario (still air, whatever the kind). ``duration``
    (s) shortens every flight (None: the scenarios' own).
    """
    designs = {id(c): c.design(cache) for c in cases}
    overrides = None if duration is None else ScenarioOverrides(duration=duration)
    tasks = [(c, designs[id(c)], sc, study_wind(kind, s, seed), seed, overrides)
             for c in cases for sc in scenarios for s in strengths
             for kind in (kinds[:1] if s == 0.0 else kinds)]
    return _run_all(tasks, workers, progress)


# ---------------------------------------------------------------------------- random flights
def _random_flight(rng: np.random.Generator, wind_max: float) -> tuple[Any, ScenarioOverrides, WindRecipe, dict[str, Any]]:
    """One draw: trajectory, start, wind (all within the bound), and its description."""
    kind = rng.choice(["circle", "ramp", "lemniscate"])
    duration = 20.0
    if kind == "circle":
        radius, rate = rng.uniform(0.8, 2.5), rng.uniform(0.5, 2.2) * rng.choice([-1.0, 1.0])
        traj, what = Circle(radius, rate), {"radius_m": radius, "rate_rad_s": rate}
    elif kind == "ramp":
        radius, rate = rng.uniform(0.8, 2.5), rng.uniform(1.0, 2.5)
        traj = RampedCircle(radius, 0.3, rate, ramp_duration=12.0)
        what = {"radius_m": radius, "rate_rad_s": rate}
    else:
        scale, rate = rng.uniform(1.0, 3.0), rng.uniform(0.4, 1.5)
        traj, what = Lemniscate(scale, rate), {"radius_m": scale, "rate_rad_s": rate}
    offset = tuple(float(x) for x in rng.uniform(-1.0, 1.0, 2))
    velocity = tuple(float(x) for x in rng.uniform(-1.0, 1.0, 2))
    strength = float(rng.uniform(0.0, wind_max))
    wkind = str(rng.choice(WIND_KINDS))
    seed = int(rng.integers(0, 2**31 - 1))
    if wkind == "steps":  # half of them at the vertices of the bound
        strength = wind_max
        wind = WindRecipe(f"steps:{wind_max:g}", "steps", wind_max, seed,
                          vertices=bool(rng.uniform() < 0.5))
    else:
        wind = study_wind(wkind, strength, seed)
    overrides = ScenarioOverrides(start_offset=offset, start_velocity=velocity, duration=duration,
                                  trajectory=traj)
    what.update({"trajectory": str(kind), "offset_m": list(offset), "velocity_mps": list(velocity),
                 "wind_kind": wkind, "wind_strength_mps": strength})
    return CUSTOM, overrides, wind, what


def random_flights(
    case: Case, count: int, *, seed: int = 0, workers: int = 2, cache: CacheSetting = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[dict[str, Any]]:
    """``count`` seeded random flights of ``case`` (trajectories, starts and winds within the
    bound of its robust partner), governed; one row each.

    A draw whose start admits no reference (:class:`refgov.base.errors.InfeasibleStartError`: a fast
    start far from the path) is recorded as such and not flown.
    """
    design = case.design(cache)
    rng = np.random.default_rng(seed)
    draws = [_random_flight(rng, case.wind_max) for _ in range(count)]
    tasks = [(case, design, sc, wind, seed + i, ov) for i, (sc, ov, wind, _) in enumerate(draws)]
    rows = _run_all_safe(tasks, workers, progress)
    for r, (_, _, _, what) in zip(rows, draws):
        r.update(what)
    return rows


def _row_safe(*task: Any) -> dict[str, Any]:
    from refgov.base.errors import InfeasibleStartError

    try:
        return {**_row(*task), "flown": True}
    except InfeasibleStartError as exc:
        return {"design": task[0].label, "plant": task[0].plant, "flown": False, "reason": str(exc)}


def _run_all_safe(tasks: list[tuple[Any, ...]], workers: int,
                  progress: Callable[[int, int], None] | None) -> list[dict[str, Any]]:
    if workers <= 1:
        out = []
        for i, t in enumerate(tasks):
            out.append(_row_safe(*t))
            if progress:
                progress(i + 1, len(tasks))
        return out
    with process_pool(workers) as pool:  # stopped at once on Ctrl-C or an error
        futures = [pool.submit(_row_safe, *t) for t in tasks]
        out = []
        for i, f in enumerate(futures):
            out.append(f.result())
            if progress:
                progress(i + 1, len(tasks))
        return out


# ---------------------------------------------------------------------------- the price
def feasible_rate_in_wind(radius: float, params: QuadrotorParameters, wind: float) -> float:
    """The largest rate on a circle of ``radius`` that the tilt limits allow in a steady wind of
    ``wind`` m/s on each axis, rad/s (0 if none).

    In a steady wind the drag acts on ``v - w``, so the circle needs ``theta = (x'' + d_x (x' -
    w_x)) / g``: the still-air sinusoid plus the constant ``-d_x w_x / g``. The limit left to the
    sinusoid is ``theta_max - d_x w / g`` (and ``phi_max - d_y w / g``); the rate follows as in
    :func:`refgov.jobs.sweep.physics.feasible_rate`.
    """
    from refgov.jobs.sweep.physics import _rate_for_tilt

    left_x = params.theta_max - params.d_x * wind / params.g
    left_y = params.phi_max - params.d_y * wind / params.g
    if min(left_x, left_y) <= 0.0:
        return 0.0
    return min(_rate_for_tilt(radius, params.d_x, left_x, params.g),
               _rate_for_tilt(radius, params.d_y, left_y, params.g))


def _tracked(case: Case, design: EnvelopeDesign, radius: float, rate: float,
             wind: float = 0.0) -> dict[str, Any]:
    """Fly the circle from rest on it in the steady wind ``(wind, -wind)``, governed and not;
    whether the governed flight tracked it.

    Tracked: final rate and speed within :data:`TRACKED_TOLERANCE` of the commanded ones, and an
    rms error at most ``TRACKED_TOLERANCE * radius`` above the ungoverned flight's in the same
    wind (in a steady wind the controller, which has no integral action, flies the circle off its
    centre; in still air the ungoverned error is about 0 and this is the sweep's test).
    """
    from refgov.jobs.runs import run_scenario
    from refgov.jobs.sweep.flight import flight_metrics as sweep_metrics
    from refgov.jobs.sweep.spec import SweepPoint

    overrides = ScenarioOverrides(start_offset=(0.0, 0.0), duration=30.0,
                                  trajectory=Circle(radius, rate))
    run = run_scenario(CUSTOM, case.params, design=design, plant=case.plant, overrides=overrides,
                       wind=study_wind("constant", wind).spec)
    point = SweepPoint(radius=radius, rate=rate, offset=(0.0, 0.0), params=case.params,
                       duration_s=30.0, window_s=FINAL_WINDOW_S, kappa_method="exact", lifting="full")
    m = sweep_metrics(run.result, point, TRACKED_TOLERANCE)
    free = sweep_metrics(run.ungoverned, point, TRACKED_TOLERANCE)
    tracked = (abs(m["rate_ratio"] - 1.0) <= TRACKED_TOLERANCE
               and abs(m["speed_ratio"] - 1.0) <= TRACKED_TOLERANCE
               and m["rms_tracking_error_final_window_m"]
               <= free["rms_tracking_error_final_window_m"] + TRACKED_TOLERANCE * radius)
    return {"rate_rad_s": rate, "tracked": bool(tracked), "violations": int(m["violations"]),
            "final_mean_radius_m": m["final_mean_radius_m"], "rms_tracking_error_last_5s_m": m["rms_tracking_error_final_window_m"],
            "ungoverned_rms_tracking_error_last_5s_m": free["rms_tracking_error_final_window_m"]}


def price_table(
    params: QuadrotorParameters, winds: Sequence[float] = (0.0, 1.0, 2.0, 3.0), *,
    radius: float = 1.8, rates: Sequence[float] | None = None, workers: int = 2,
    cache: CacheSetting = None, progress: Callable[[int, int], None] | None = None,
) -> list[dict[str, Any]]:
    """The largest rate tracked on the circle of ``radius`` by the design robust to each
    ``wind_max`` (0: the nominal design), flown in the steady wind ``(wind_max, -wind_max)``,
    beside the physical boundary in that wind (:func:`feasible_rate_in_wind`) and the rate the
    nominal design tracks in still air. Every flight's violations are counted (0 expected: the
    wind is within each design's bound)."""
    rates = tuple(rates) if rates is not None else tuple(np.round(np.arange(0.9, 1.66, 0.05), 2))
    cases = [Case("nominal" if w == 0 else f"robust {w:g} m/s", "design", params,
                  None if w == 0 else DisturbanceSpec(wind_max=(w, w))) for w in winds]
    designs = [c.design(cache) for c in cases]
    tasks = [(c, d, radius, float(r), float(w)) for w, c, d in zip(winds, cases, designs) for r in rates]
    results: list[dict[str, Any]] = []
    if workers <= 1:
        for i, t in enumerate(tasks):
            results.append(_tracked(*t))
            if progress:
                progress(i + 1, len(tasks))
    else:
        with process_pool(workers) as pool:  # stopped at once on Ctrl-C or an error
            futures = [pool.submit(_tracked, *t) for t in tasks]
            for i, f in enumerate(futures):
                results.append(f.result())
                if progress:
                    progress(i + 1, len(tasks))
    out = []
    for k, (w, c) in enumerate(zip(winds, cases)):
        mine = results[k * len(rates):(k + 1) * len(rates)]
        tracked = [r["rate_rad_s"] for r in mine if r["tracked"]]
        out.append({
            "wind_max_mps": float(w), "design": c.label, "flown_wind": study_wind("constant", w).spec,
            "largest_tracked_rate_rad_s": max(tracked) if tracked else None,
            "physical_rate_in_wind_rad_s": feasible_rate_in_wind(radius, params, float(w)),
            "physical_rate_still_air_rad_s": feasible_rate_in_wind(radius, params, 0.0),
            "violations": int(sum(r["violations"] for r in mine)),
        })
    return out


# ---------------------------------------------------------------------------- the report
def _count(rows: Sequence[dict[str, Any]], **match: Any) -> int:
    return int(sum(r["violations"] for r in rows if all(r.get(k) == v for k, v in match.items())))


def strengths_all(rows: Sequence[dict[str, Any]], plant: str) -> list[float]:
    """The wind strengths flown on ``plant``."""
    return sorted({r["strength_mps"] for r in rows if r["plant"] == plant})


def violation_figure(rows: Sequence[dict[str, Any]], path: Path) -> Path:
    """Violating samples against wind strength, nominal and robust, one panel per plant."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from refgov.io.results import save_figure

    plants = list(dict.fromkeys(r["plant"] for r in rows))
    fig, axes = plt.subplots(1, len(plants), figsize=(4.2 * len(plants), 3.4), squeeze=False)
    for ax, plant in zip(axes[0], plants):
        for label, style in (("nominal", "o-"), ("robust", "s-")):
            mine = [r for r in rows if r["plant"] == plant and r["design"] == label]
            strengths = sorted({r["strength_mps"] for r in mine})
            counts = [_count(mine, strength_mps=s) for s in strengths]
            ax.plot(strengths, counts, style, label=f"{label} design")
        limit = next(r["limit_deg"] for r in rows if r["plant"] == plant)
        ax.set_title(f"{plant} plant ({limit:.0f} deg envelope)")
        ax.set_xlabel("wind strength [m/s]")
        ax.set_xlim(left=-0.05 * max(max(strengths_all(rows, plant)), 1.0))
        ax.set_ylabel("violating samples (all kinds)")
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    out = save_figure(fig, path)
    plt.close(fig)
    return out


def wind_markdown(rows: Sequence[dict[str, Any]]) -> str:
    """One line per plant, design and strength: violating samples per wind kind."""
    kinds = ["none", *WIND_KINDS]
    head = ("| plant | design | wind [m/s] | " + " | ".join(kinds) + " | steps outside the set | "
            "worst margin left [rad or N] |")
    lines = [head, "|" + "---|" * (len(kinds) + 5)]
    keys = sorted({(r["plant"], r["design"], r["strength_mps"]) for r in rows},
                  key=lambda k: (k[0] != "design", k[0], k[1], k[2]))
    for plant, design, s in keys:
        mine = [r for r in rows if (r["plant"], r["design"], r["strength_mps"]) == (plant, design, s)]
        cells = []
        for kind in kinds:
            sub = [r for r in mine if r["kind"] == kind]
            cells.append(str(sum(r["violations"] for r in sub)) if sub else "")
        outside = sum(r["inadmissible_steps"] for r in mine)
        worst = max(max(r["max_excess"], r["max_intersample_excess"] or -np.inf) for r in mine)
        lines.append(f"| {plant} | {design} | {s:g} | " + " | ".join(cells) + f" | {outside} | "
                     f"{-worst:.3g} |")
    return "\n".join(lines)


#: Length of the demo's RotorPy flights, s (RotorPy flies about 2 to 4 s per simulated second).
DEMO_ROTORPY_DURATION_S = 6.0


def demo_section(params: QuadrotorParameters, out: Path, *, plants: Sequence[str] = ("nonlinear",),
                 workers: int = 2, cache: CacheSetting = None,
                 progress: Callable[[int, int], None] | None = None) -> str:
    """The demo's "Wind and model mismatch" section (short: paper-c; on the design plant every
    wind kind at 1 and 2 m/s, on the nonlinear plant still air and 1 m/s steps, on RotorPy the
    same over :data:`DEMO_ROTORPY_DURATION_S`)."""
    started = time.perf_counter()
    cases = study_cases(params, ("design", *plants))
    rows = []
    design_cases = [c for c in cases if c.plant == "design"]
    rows += wind_table(design_cases, ["paper-c"], WIND_KINDS, (0.0, 1.0, 2.0), workers=workers,
                       cache=cache, progress=progress)
    nonlinear = [c for c in cases if c.plant == "nonlinear"]
    if nonlinear:
        rows += wind_table(nonlinear, ["paper-c"], ("steps",), (0.0, 1.0), workers=workers,
                           cache=cache, progress=progress)
    tilt = [Case("robust, tilt loop", "nonlinear", params, TILT_ROBUST)] if nonlinear else []
    if tilt:
        rows += wind_table(tilt, ["paper-c"], ("constant", "steps"), (0.0, 2.0), workers=workers,
                           cache=cache, progress=progress)
    rotorpy = [c for c in cases if c.plant == "rotorpy"]
    if rotorpy:
        rows += wind_table(rotorpy, ["paper-c"], ("steps",), (0.0, 1.0), workers=workers, cache=cache,
                           duration=DEMO_ROTORPY_DURATION_S, progress=progress)
    other = nonlinear + rotorpy
    figure = violation_figure(rows, Path(out) / "figures" / "robust_violations.png")
    robust_design = next(c for c in design_cases if c.label == "robust").design(cache)
    info = robust_design.robust
    text = [
        "## Wind and model mismatch",
        "",
        "The nominal sets are exact for the design model in still air. The robust sets hold for "
        "every wind within a bound (any time course: steady, gusts, steps), between samples "
        "too, and, with `model_mismatch = \"nonlinear\"`, for what the rigid body adds to the "
        "design model (docs/robust-design.md). Governed paper-c, violating samples per wind "
        "kind (constant, sine of period 3 s, random steps, Dryden gusts clipped to the strength); "
        "the margin is the least distance to the true envelope over the flights, at the samples "
        "and between them (negative: exceeded; the nominal sets in still air only between "
        "samples, by 1e-4):",
        "",
        wind_markdown(rows),
        "",
        f"![violations against wind]({figure.relative_to(out).as_posix()})",
        "",
        f"The design plant's robust design is for |w| <= {WIND_ROBUST.wind_max[0]:g} m/s per axis "
        f"at {math.degrees(params.theta_max):.0f} deg: {robust_design.Z.rows} rows "
        f"(nominal: see the set table), worst remaining margin {info.worst_margin_Z:.2f} of a "
        f"row's, inter-sample margins {info.margins['thrust_N']:.3f} N and "
        f"{math.degrees(info.margins['angle_rad']):.3f} deg.",
    ]
    if other:
        text += [
            "",
            f"On the rigid body the sets are designed at {MISMATCH_ENVELOPE_DEG:g} deg with body "
            f"rates within {MISMATCH_ROBUST.rate_max_deg_s:g} deg/s and wind within "
            f"{MISMATCH_ROBUST.wind_max[0]:g} m/s: at the paper's 25 deg the mismatch the design "
            "derives for the paper's inner loop (chiefly the yaw that the Euler kinematics let "
            "through) is too large for any robust set. The nominal row flies the nominal sets of the same 15 deg envelope.",
        ]
    if tilt:
        tinfo = tilt[0].design(cache).robust
        text += [
            "",
            f"The \"robust, tilt loop\" row is the rigid body at the paper's "
            f"{math.degrees(params.theta_max):.0f} deg flown by the heading-independent tilt loop "
            f"(`inner_loop = \"tilt\"`), designed for {TILT_ROBUST.wind_max[0]:g} m/s of wind plus "
            f"its mismatch, body rates within {TILT_ROBUST.rate_max_deg_s:g} deg/s and speeds within "
            f"{TILT_ROBUST.speed_max_mps:g} m/s: {tilt[0].design(cache).Z.rows} rows, worst "
            f"remaining margin {tinfo.worst_margin_Z:.2f}. With that loop the yaw no longer rotates "
            "the thrust, the term that kept the paper's loop at 15 deg.",
        ]
    if rotorpy:
        text += [
            "",
            f"RotorPy ({DEMO_ROTORPY_DURATION_S:g} s of paper-c) flies these rigid-body designs, "
            "whose bounds leave out its 5 ms motor lag: \"steps outside the set\" counts the "
            "samples where that shows. A design with `model_mismatch = \"rotorpy\"` covers its "
            "lagged rotor speeds and 1 ms controller (20 deg in 1 m/s; the paper's 25 deg in 1 m/s "
            "with a 45 deg/s rate limit and speed rows at 1.5 m/s: docs/robust-design.md).",
        ]
    text += ["", f"({time.perf_counter() - started:.0f} s.)", ""]
    return "\n".join(text)


# ---------------------------------------------------------------------------- the whole study
def _rows_csv(path: Path, rows: Sequence[dict[str, Any]]) -> Path:
    """A table of dict rows (the union of their keys) as CSV, written atomically."""
    import csv
    import io

    from refgov.io.results import write_text_atomic

    keys = list(dict.fromkeys(k for r in rows for k in r))
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=keys, lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in keys})
    return write_text_atomic(path, buf.getvalue())


def run_study(
    params: QuadrotorParameters, out: str | Path, *, plants: Sequence[str] = ("design", "nonlinear"),
    flights: int = 200, price: bool = True, seed: int = 0, workers: int = 2,
    cache: CacheSetting = None, progress: bool = True, quick: bool = False,
) -> dict[str, Any]:
    """The whole study: the wind table (paper-a, b, c and ramp, every kind, three strengths within
    the bound and one beyond it; on RotorPy paper-c in still air, constant and stepped wind at the
    bound), ``flights`` random flights per plant with the robust design (and as many with the
    nominal one on the design plant, for contrast), and the price.

    Writes ``wind_table.csv``, ``random_flights.csv``, ``price.json``, ``summary.json``,
    ``robust.md`` and ``figures/robust_violations.png`` into ``out``; returns the summary.
    ``quick``: the wind table on paper-c only, in still air and under constant and stepped wind
    at the bound (a few minutes less).
    """
    from rich.progress import Progress

    from refgov.base.progress import job_progress
    from refgov.io.results import write_json, write_text_atomic

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    cases = study_cases(params, plants)
    summary: dict[str, Any] = {"plants": list(plants), "seed": seed, "quick": quick}
    with job_progress(progress, "robust", "flights", *Progress.get_default_columns(),
                      transient=False) as bar:
        def tick(task: Any) -> Callable[[int, int], None]:
            return lambda i, n: bar.update(task, completed=i, total=n)

        rows: list[dict[str, Any]] = []
        for plant in plants:
            mine = [c for c in cases if c.plant == plant]
            bound = mine[0].wind_max
            if plant == "rotorpy" or quick:  # RotorPy: 2 to 4 s of computing per simulated second
                scenarios, kinds, strengths = ["paper-c"], ("constant", "steps"), (0.0, bound)
            else:
                scenarios, kinds = ["paper-a", "paper-b", "paper-c", "ramp"], WIND_KINDS
                strengths = (0.0, bound / 2, bound, 1.5 * bound)
            task = bar.add_task(f"wind table, {plant} plant")
            rows += wind_table(mine, scenarios, kinds, strengths, seed=seed, workers=workers,
                               cache=cache, progress=tick(task))
        _rows_csv(out / "wind_table.csv", rows)
        violation_figure([r for r in rows if r["scenario"] == "paper-c"],
                         out / "figures" / "robust_violations.png")
        within = [r for r in rows if r["design"] == "robust" and r["strength_mps"] <= _bound_of(r)]
        summary["wind_table"] = {
            "flights": len(rows),
            "robust_within_bound": {"flights": len(within), "violations": sum(r["violations"] for r in within),
                                    "steps_outside_the_set": sum(r["inadmissible_steps"] for r in within)},
            "nominal_with_wind": {"flights": sum(1 for r in rows if r["design"] == "nominal" and r["strength_mps"] > 0),
                                  "violations": sum(r["violations"] for r in rows
                                                    if r["design"] == "nominal" and r["strength_mps"] > 0)},
        }
        random_rows: list[dict[str, Any]] = []
        for c in cases:
            if flights <= 0 or (c.label == "nominal" and c.plant != "design") or c.plant == "rotorpy":
                continue
            task = bar.add_task(f"random flights, {c.label}, {c.plant} plant")
            random_rows += random_flights(c, flights, seed=seed, workers=workers, cache=cache,
                                          progress=tick(task))
        if random_rows:
            _rows_csv(out / "random_flights.csv", random_rows)
            summary["random_flights"] = _random_summary(random_rows)
        if price and "design" in plants:
            task = bar.add_task("price: largest tracked rate on R = 1.8 m")
            table = price_table(params, workers=workers, cache=cache, progress=tick(task))
            tracking = _tracking_price(params, workers=workers, cache=cache)
            write_json(out / "price.json", {"rate": table, "tracking": tracking})
            summary["price"] = {"rate": table, "tracking": tracking}
    summary["seconds"] = time.perf_counter() - started
    write_json(out / "summary.json", summary)
    write_text_atomic(out / "robust.md", study_markdown(rows, summary) + "\n")
    return summary


def _bound_of(row: dict[str, Any]) -> float:
    return float(max((WIND_ROBUST if row["plant"] == "design" else MISMATCH_ROBUST).wind_max))


def _random_summary(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key in sorted({(r["design"], r["plant"]) for r in rows}):
        mine = [r for r in rows if (r["design"], r["plant"]) == key]
        flown = [r for r in mine if r.get("flown")]
        worst = max((max(r["max_excess"], r["max_intersample_excess"] or -np.inf) for r in flown),
                    default=None)
        out[f"{key[0]} on {key[1]}"] = {
            "drawn": len(mine), "flown": len(flown),
            "no_admissible_start": len(mine) - len(flown),
            "violating_flights": sum(1 for r in flown if r["violations"] > 0),
            "violations": sum(r["violations"] for r in flown),
            "steps_outside_the_set": sum(r["inadmissible_steps"] for r in flown),
            "worst_margin": None if worst is None else -worst,
            "largest_angle_deg": max((r["max_angle_deg"] for r in flown), default=None),
        }
    return out


def _tracking_price(params: QuadrotorParameters, *, workers: int, cache: CacheSetting) -> list[dict[str, Any]]:
    """paper-a and paper-b in still air, nominal against the wind-robust design."""
    cases = study_cases(params, ("design",))
    rows = wind_table(cases, ["paper-a", "paper-b"], ("constant",), (0.0,), workers=workers, cache=cache)
    return [{k: r[k] for k in ("design", "scenario", "rms_tracking_error_last_5s_m", "governor_active_fraction",
                               "violations")} for r in rows]


def study_markdown(rows: Sequence[dict[str, Any]], summary: dict[str, Any]) -> str:
    """``robust.md``: the wind table per plant, the random flights and the price."""
    text = ["# Robust against nominal designs", "",
            f"Whole study: {summary.get('seconds', 0.0):.0f} s.", "",
            "## Violating samples per wind kind (all scenarios of the plant)", "", wind_markdown(rows), "",
            "![violations against wind](figures/robust_violations.png)", ""]
    if "random_flights" in summary:
        text += ["## Random flights", "",
                 "| design | drawn | flown | no admissible start | violating flights | violating samples "
                 "| steps outside the set | worst margin | largest pitch/roll [deg] |",
                 "|---|---|---|---|---|---|---|---|---|"]
        for name, s in summary["random_flights"].items():
            text.append(f"| {name} | {s['drawn']} | {s['flown']} | {s['no_admissible_start']} | "
                        f"{s['violating_flights']} | {s['violations']} | {s['steps_outside_the_set']} | "
                        f"{_fmt3(s['worst_margin'])} | {_fmt3(s['largest_angle_deg'])} |")
        text.append("")
    if "price" in summary:
        text += ["## The price", "", "Largest rate tracked on R = 1.8 m by the design robust to each "
                 "wind bound, flown in a steady wind of that strength on both axes, beside the "
                 "physical boundary of the tilt limit in that wind (tracked: final rate and speed "
                 "within 5 % and an rms error at most 5 % of R above the ungoverned flight's in the "
                 "same wind, which the controller, without integral action, flies off centre; so "
                 "slightly past the boundary can count):", "",
                 "| wind_max [m/s] | design | flown in | largest tracked [rad/s] | physical in that "
                 "wind [rad/s] | violating samples |", "|---|---|---|---|---|---|"]
        for r in summary["price"]["rate"]:
            text.append(f"| {r['wind_max_mps']:g} | {r['design']} | {r['flown_wind']} | "
                        f"{_fmt3(r['largest_tracked_rate_rad_s'])} | "
                        f"{r['physical_rate_in_wind_rad_s']:.3f} | {r['violations']} |")
        text += ["", "| scenario | design | rms error, last 5 s [m] | governor active |", "|---|---|---|---|"]
        for r in summary["price"]["tracking"]:
            text.append(f"| {r['scenario']} | {r['design']} | {r['rms_tracking_error_last_5s_m']:.3f} | "
                        f"{100 * r['governor_active_fraction']:.0f} % |")
    return "\n".join(text)


def _fmt3(value: Any) -> str:
    return format_cell(value, "{:.3g}", missing="n/a")
