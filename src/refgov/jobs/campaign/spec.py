"""What a campaign flies: a TOML file of distributions, validated, and its seeded draws.

A campaign draws ``count`` random *cases* (a vehicle, a trajectory, a start and a wind) from one
``seed`` and flies each case on every plant of ``plants`` with every design of ``designs``: it
has ``count x len(plants) x len(designs)`` flights with the default ``policies = ["rg"]`` (each
further set-based policy adds a flight per governed design, each other policy one per case and
plant). Case ``i`` draws from its own generator,
``SeedSequence(seed, spawn_key=(i,))``, so a larger count adds cases without changing the first
ones, and a flight is rebuilt exactly from the spec and its case number alone.

Every key has a default, so this file is a whole campaign::

    count = 300
    seed = 7
    duration_s = 10.0
    plants = ["design", "nonlinear"]

All keys, with their defaults (SI units; angles in rad)::

    count = 100                   # cases (>= 1)
    seed = 0                      # >= 0
    duration_s = 20.0             # every flight, s
    plants = ["design"]           # design, nonlinear, rotorpy, crazyflow (its Crazyflie only:
                                  # [parameters] of examples/crazyflie.toml)
    designs = ["nominal"]         # "nominal" (the sets of design_envelope), "none" (no governor),
                                  # or a robust design {wind_max = [2.0, 2.0], model_mismatch = ...}
    policies = ["rg"]             # rg, cg, linear-rg (each flies every design but "none"); clamp,
                                  # erg, cbf (no set: each flies once, with the "nominal" entry)
    kappa_method = "exact"        # or "bisection", or a list to draw from
    lifting = "full"              # or "minimal"
    initialisation = "minimise"   # the governor's first sample: the paper's, or "update"
    implementation = "compiled"   # compiled loops (refgov[fast]); "compiled-c": the same loops
                                  # stepping the governor's C export (host cc, exact kappa only);
                                  # "reference": simulate + solve_ivp

    [parameters]                  # the base vehicle: QuadrotorParameters fields
    [vehicles]                    # lists of values; every combination is a vehicle, each case
    m = [0.61]                    # draws one (each vehicle needs its own set design); the
    d_x = [0.544]                 # config's names: any numeric QuadrotorParameters field, and
                                  # theta_max_deg / phi_max_deg (mass is read as m)

    [trajectory]
    kinds = ["circle", "ramp", "lemniscate", "waypoints"]    # each case draws one
    circle = { radius = [1.0, 2.5], rate = [0.5, 2.5], phase = [0.0, 6.283185307179586] }
    ramp = { radius = [1.0, 2.5], rate_start = [0.3, 1.0], rate_end = [1.0, 2.5],
             ramp_duration = [5.0, 15.0], phase = [0.0, 6.283185307179586] }
    lemniscate = { scale = [1.5, 3.0], rate = [0.3, 1.0], phase = [0.0, 6.283185307179586] }
    waypoints = { points = [3, 6], extent = [1.0, 4.0], speed = [0.5, 2.5] }
                                  # points: how many (an integer range); each uniform in the
                                  # square [-extent, extent]^2; flown at the cruise speed
                                  # 3-D kinds (not drawn unless named in kinds; they fly the
                                  # 3-D design wherever refgov simulate would: the design plant,
                                  # nominal or robust; the rigid bodies in still air, nominal;
                                  # docs/three-dimensions.md):
    helix = { radius = [1.0, 2.5], rate = [0.5, 2.5], climb_rate = [-4.0, 4.0],
              ramp_duration = [1.5, 4.0], phase = [0.0, 6.283185307179586] }
                                  # both rates ramp up over ramp_duration (refgov's helix)
    climb = { height = [1.0, 4.0], speed = [1.0, 4.0], accel = [2.0, 9.0] }
                                  # up by height and back down, rest to rest (m, m/s, m/s^2)
    waypoints_3d = { points = [3, 6], extent = [1.0, 4.0], height = [0.5, 3.0], speed = [0.5, 2.5] }
                                  # as waypoints, each z uniform in [0, height]

    [start]
    offset = [0.0, 0.5]           # distance from the reference at t = 0, m; direction uniform
    velocity = 0.0                # speed at t = 0, m/s; direction uniform

    [wind]
    kinds = ["none"]              # none, constant, steps, dryden, sine; each case draws one
    constant = [0.0, 2.0]         # speed |w|, m/s; direction uniform
    steps = [0.0, 2.0]            # MAX, m/s (refgov.flight.wind: steps:MAX)
    dryden = [0.0, 1.0]           # SIGMA, m/s (dryden:SIGMA)
    sine = { amplitude = [0.0, 2.0], period = [2.0, 10.0] }   # m/s, s

A drawn quantity is a number (fixed), a pair ``[low, high]`` (uniform), or a table naming its
distribution: ``{ distribution = "uniform", low = 0.5, high = 2.5 }``, ``"loguniform"`` (``low >
0``), ``{ distribution = "choice", values = [1.0, 2.0] }`` or ``{ distribution = "fixed", value =
1.0 }``. Bad input -- an unknown key or distribution, a range whose low end lies above its high
end, a count below 1, a plant that is not installed -- raises :class:`~refgov.base.errors.ConfigError`
with one sentence naming the key.

The drawn numbers are :mod:`refgov.jobs.campaign.distributions` and what a case and a flight are
:mod:`refgov.jobs.campaign.cases`; their public names are importable from here too.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from refgov.base.errors import ConfigError
from refgov.base.extras import available
from refgov.base.options import GovernorName, Initialisation, KappaMethod, Lifting, PlantName, values
from refgov.quadrotor.parameters import DEGREE_KEYS, QuadrotorParameters
from refgov.io.inputs import read_toml
from refgov.jobs.campaign.cases import CAMPAIGN_VERSION, SPATIAL_KINDS, Case, DesignChoice, Flight
from refgov.jobs.campaign.distributions import (
    DISTRIBUTIONS,
    Distribution,
    _check_keys,
    _choice,
    _error,
    _integer,
    _names,
    _number,
    _table_of_distributions,
)

__all__ = [
    "CAMPAIGN_VERSION",
    "DISTRIBUTIONS",
    "IMPLEMENTATIONS",
    "SPATIAL_KINDS",
    "TRAJECTORY_KINDS",
    "WIND_KINDS",
    "CampaignSpec",
    "Case",
    "DesignChoice",
    "Distribution",
    "Flight",
    "fastest_implementation",
    "load_campaign",
]

#: Most flights one campaign lists (``count x plants x designs``): its flights are expanded in
#: memory and its table written whole; split a larger study into campaigns of other seeds.
MAX_CAMPAIGN_FLIGHTS: int = 1_000_000

#: How the design and nonlinear plants are flown: the compiled loops (with the governor's numba
#: kernel, or with its float64 C export built by the host compiler: the same answers, a flight
#: 1.8 to 3 times faster), or ``simulate``.
IMPLEMENTATIONS: tuple[str, ...] = ("compiled", "compiled-c", "reference")

_TWO_PI = 2.0 * math.pi


def fastest_implementation() -> str:
    """The fastest implementation this machine can fly: ``"compiled-c"`` with numba and a C
    compiler, ``"compiled"`` with numba alone, else ``"reference"``."""
    if not available("numba"):
        return "reference"
    from refgov.export.build import host_compiler

    try:
        host_compiler()
    except ConfigError:
        return "compiled"
    return "compiled-c"

#: Trajectory kinds and the defaults of their drawn keys (m, rad/s, rad, s, m/s).
TRAJECTORY_KINDS: dict[str, dict[str, Any]] = {
    "circle": {"radius": [1.0, 2.5], "rate": [0.5, 2.5], "phase": [0.0, _TWO_PI]},
    "ramp": {"radius": [1.0, 2.5], "rate_start": [0.3, 1.0], "rate_end": [1.0, 2.5],
             "ramp_duration": [5.0, 15.0], "phase": [0.0, _TWO_PI]},
    "lemniscate": {"scale": [1.5, 3.0], "rate": [0.3, 1.0], "phase": [0.0, _TWO_PI]},
    "waypoints": {"points": [3, 6], "extent": [1.0, 4.0], "speed": [0.5, 2.5]},
    "helix": {"radius": [1.0, 2.5], "rate": [0.5, 2.5], "climb_rate": [-4.0, 4.0],
              "ramp_duration": [1.5, 4.0], "phase": [0.0, _TWO_PI]},
    "climb": {"height": [1.0, 4.0], "speed": [1.0, 4.0], "accel": [2.0, 9.0]},
    "waypoints_3d": {"points": [3, 6], "extent": [1.0, 4.0], "height": [0.5, 3.0], "speed": [0.5, 2.5]},
}
#: Which drawn trajectory keys must be positive, and which are integers.

#: Wind kinds and the defaults of what each draws (m/s, s).
WIND_KINDS: dict[str, Any] = {
    "none": None,
    "constant": [0.0, 2.0],
    "steps": [0.0, 2.0],
    "dryden": [0.0, 1.0],
    "sine": {"amplitude": [0.0, 2.0], "period": [2.0, 10.0]},
}

_TOP_KEYS = (
    "count", "seed", "duration_s", "plants", "designs", "kappa_method", "lifting",
    "initialisation", "implementation", "parameters", "vehicles", "trajectory", "start", "wind",
    "policies",
)
#: The policies a campaign flies (``none`` is the design ``"none"``), and those built on a set.
CAMPAIGN_POLICIES: tuple[str, ...] = tuple(p for p in values(GovernorName) if p != "none")
SET_POLICIES: tuple[str, ...] = ("rg", "cg", "linear-rg")
_DEFAULT_TRAJECTORY_KINDS = ("circle", "ramp", "lemniscate", "waypoints")
#: Names of the vehicle lists that are not field names of QuadrotorParameters.
_VEHICLE_ALIASES = {"mass": "m"}


# ------------------------------------------------------------------------------ the spec
@dataclasses.dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign (module docstring for the keys and their defaults).

    Build one with :meth:`from_mapping` or :meth:`from_toml`; :meth:`cases` draws the cases and
    :meth:`flights` lists every flight in a stable order (case, then plant, then design).
    """

    count: int = 100
    seed: int = 0
    duration_s: float = 20.0
    plants: tuple[str, ...] = ("design",)
    designs: tuple[DesignChoice, ...] = (DesignChoice("nominal"),)
    kappa_methods: tuple[str, ...] = ("exact",)
    lifting: str = "full"
    initialisation: str = "minimise"
    implementation: str = "compiled"
    parameters: QuadrotorParameters = dataclasses.field(default_factory=QuadrotorParameters)
    vehicles: tuple[tuple[str, tuple[float, ...]], ...] = ()
    trajectory_kinds: tuple[str, ...] = _DEFAULT_TRAJECTORY_KINDS
    trajectory: tuple[tuple[str, tuple[tuple[str, Distribution], ...]], ...] = ()
    start_offset: Distribution = Distribution("uniform", (0.0, 0.5))
    start_velocity: Distribution = Distribution("fixed", (0.0,))
    wind_kinds: tuple[str, ...] = ("none",)
    wind: tuple[tuple[str, Any], ...] = ()
    policies: tuple[str, ...] = ("rg",)

    def design_policies(self) -> list[tuple[DesignChoice, str]]:
        """The (design, policy) pairs flown per case and plant, in order: every design with every
        set-based policy (``"none"`` alone), then every other policy with the ``"nominal"`` entry."""
        pairs: list[tuple[DesignChoice, str]] = []
        for d in self.designs:
            if not d.governed:
                pairs.append((d, "none"))
                continue
            pairs += [(d, p) for p in self.policies if p in SET_POLICIES]
        nominal = [d for d in self.designs if d.name == "nominal"]
        pairs += [(nominal[0], p) for p in self.policies if p not in SET_POLICIES and nominal]
        return pairs

    def __post_init__(self) -> None:
        if not self.trajectory:
            object.__setattr__(self, "trajectory", tuple(
                (kind, _table_of_distributions(f"trajectory.{kind}", None, defaults))
                for kind, defaults in TRAJECTORY_KINDS.items()))
        if not self.wind:
            object.__setattr__(self, "wind", _wind_tables(None))
        _integer("count", self.count, 1)
        _integer("seed", self.seed, 0)
        others = [p for p in self.policies if p not in SET_POLICIES]
        if others and not any(d.name == "nominal" for d in self.designs):
            raise _error("policies", f"names {', '.join(others)}, which fly with the \"nominal\" "
                                     "entry of designs; add it.")
        if others and self.implementation == "compiled-c":
            raise _error("policies", f"{', '.join(others)} have no C export: use implementation = "
                                     "\"compiled\" or \"reference\".")
        total = self.flight_count
        if total > MAX_CAMPAIGN_FLIGHTS:
            raise _error("count", f"gives {total:,} flights ({self.count:,} cases x {len(self.plants)} "
                                  f"plant(s) x {len(self.designs)} design(s)), beyond the "
                                  f"{MAX_CAMPAIGN_FLIGHTS:,} one campaign holds; split it into "
                                  "campaigns of other seeds.")
        duration = _number("duration_s", self.duration_s)
        if duration < self.parameters.Ts:
            raise _error("duration_s", f"must be at least one sample ({self.parameters.Ts} s), got {duration!r}.")
        for plant in self.plants:
            if plant in ("rotorpy", "crazyflow") and not available(plant):
                raise _error("plants", f"names '{plant}', which is not installed: pip install 'refgov[{plant}]'.")
        if self.implementation in ("compiled", "compiled-c") and not available("numba"):
            raise _error("implementation", f"'{self.implementation}' needs numba, which is not installed: "
                                           "pip install 'refgov[fast]' (or implementation = \"reference\").")
        if self.implementation == "compiled-c":
            if set(self.kappa_methods) != {"exact"}:
                raise _error("implementation", "'compiled-c' steps the C export, which implements the "
                                               "exact kappa only (kappa_method = \"exact\").")
            from refgov.export.build import host_compiler

            try:
                host_compiler()
            except ConfigError:
                raise _error("implementation", "'compiled-c' needs a C compiler ($CC, or cc on the "
                                               "PATH); implementation = \"compiled\" needs none.") from None
        for d in self.designs:
            if d.name == "robust":
                from refgov.jobs.campaign.designs import check_disturbance

                check_disturbance(d.disturbance_mapping() or {}, "designs")
        self._check_limits(self.vehicle_list())  # every combination must be a valid vehicle

    def _check_limits(self, vehicles: Sequence[QuadrotorParameters]) -> None:
        """Refuse draws beyond the physical limits of :mod:`refgov.quadrotor.limits`, judged on the
        distributions' upper ends: a wind beyond the strongest gust measured, a start speed beyond
        the slowest vehicle's top speed (plus that wind), a start offset beyond what it covers in
        the flight at that speed, and trajectories farther out or faster than refgov flies. Each
        flight is checked again, exactly, before it flies (:func:`refgov.quadrotor.limits.check_start`)."""
        from refgov.quadrotor.limits import (
            MAX_POSITION_M, SPEED_CEILING_MPS, WIND_CEILING_MPS, start_speed_limits,
        )

        tables = dict(self.wind)
        wind_top = 0.0
        for kind in self.wind_kinds:
            if kind == "none":
                continue
            key, top = (f"wind.{kind}", tables[kind].upper) if kind != "sine" else (
                "wind.sine.amplitude", dict(tables[kind])["amplitude"].upper)
            if top > WIND_CEILING_MPS:
                raise _error(key, f"draws up to {top:.4g} m/s, beyond the {WIND_CEILING_MPS:g} m/s of "
                                  "the strongest gust ever measured (docs/input-limits.md).")
            wind_top = max(wind_top, top * (3.0 if kind == "dryden" else 1.0))  # sigma: 3-sigma gusts
        speed = min(min(start_speed_limits(v, wind_top)) for v in vehicles)
        if self.start_velocity.upper > speed:
            raise _error("start.velocity", f"draws up to {self.start_velocity.upper:.4g} m/s, faster than "
                                           f"the {speed:.4g} m/s the slowest vehicle can fly (its top "
                                           "speed from 4 T_max, m and d; docs/input-limits.md).")
        if self.start_offset.upper > speed * self.duration_s:
            raise _error("start.offset", f"draws up to {self.start_offset.upper:.4g} m, farther than the "
                                         f"{speed * self.duration_s:.4g} m the slowest vehicle covers in "
                                         f"the {self.duration_s:g} s flight at its top speed "
                                         "(docs/input-limits.md).")
        trajectories = dict(self.trajectory)
        for kind in self.trajectory_kinds:
            d = {name: dist.upper for name, dist in trajectories[kind]}
            size = max(d.get("radius", 0.0), d.get("scale", 0.0), d.get("extent", 0.0))
            fastest = {"circle": d.get("radius", 0.0) * abs(d.get("rate", 0.0)),
                       "ramp": d.get("radius", 0.0) * max(abs(d.get("rate_start", 0.0)),
                                                          abs(d.get("rate_end", 0.0))),
                       "lemniscate": d.get("scale", 0.0) * abs(d.get("rate", 0.0)),
                       "waypoints": d.get("speed", 0.0),
                       "helix": math.hypot(d.get("radius", 0.0) * abs(d.get("rate", 0.0)),
                                           abs(d.get("climb_rate", 0.0))),
                       "climb": d.get("speed", 0.0), "waypoints_3d": d.get("speed", 0.0)}[kind]
            size = max(size, d.get("height", 0.0))
            if not size <= MAX_POSITION_M:
                raise _error(f"trajectory.{kind}", f"reaches {size:.4g} m from its centre, beyond the "
                                                   f"{MAX_POSITION_M:.0e} m within which refgov computes "
                                                   "positions (docs/input-limits.md).")
            if not fastest <= SPEED_CEILING_MPS:
                raise _error(f"trajectory.{kind}", f"moves at up to {fastest:.4g} m/s, faster than sound "
                                                   f"({SPEED_CEILING_MPS:g} m/s): no rotorcraft can follow "
                                                   "it (docs/input-limits.md).")

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> CampaignSpec:
        """Build a spec from the TOML layout of the module docstring.

        Raises
        ------
        ConfigError
            One sentence naming the offending key.
        """
        data = _check_keys("", data, _TOP_KEYS)
        kwargs: dict[str, Any] = {}
        if "count" in data:
            kwargs["count"] = _integer("count", data["count"], 1)
        if "seed" in data:
            kwargs["seed"] = _integer("seed", data["seed"], 0)
        if "duration_s" in data:
            d = _number("duration_s", data["duration_s"])
            if d <= 0.0:
                raise _error("duration_s", f"must be positive, got {d!r}.")
            kwargs["duration_s"] = d
        kwargs["plants"] = _names("plants", data.get("plants"), values(PlantName), default=("design",))
        if "designs" in data:
            raw = data["designs"]
            if not isinstance(raw, (list, tuple)) or not raw:
                raise _error("designs", f"must be a non-empty list, got {raw!r}.")
            designs = tuple(DesignChoice.parse(f"designs[{i}]", v) for i, v in enumerate(raw))
            if len({d.label for d in designs}) != len(designs):
                raise _error("designs", "repeats a design.")
            kwargs["designs"] = designs
        kwargs["policies"] = _names("policies", data.get("policies"), CAMPAIGN_POLICIES, default=("rg",))
        kwargs["kappa_methods"] = _names("kappa_method", data.get("kappa_method"),
                                         values(KappaMethod), default=("exact",))
        kwargs["lifting"] = _choice("lifting", data.get("lifting"), values(Lifting), "full")
        kwargs["initialisation"] = _choice("initialisation", data.get("initialisation"),
                                           values(Initialisation), "minimise")
        kwargs["implementation"] = _choice("implementation", data.get("implementation"),
                                           IMPLEMENTATIONS, "compiled")
        if "parameters" in data:
            if not isinstance(data["parameters"], Mapping):
                raise _error("parameters", "must be a table of QuadrotorParameters fields.")
            try:
                kwargs["parameters"] = QuadrotorParameters.from_mapping(data["parameters"])
            except ConfigError as exc:
                raise _error("parameters", f"is invalid: {exc}") from None
        if "vehicles" in data:
            kwargs["vehicles"] = _vehicle_lists(data["vehicles"])
        if "trajectory" in data:
            table = _check_keys("trajectory", data["trajectory"], ("kinds",) + tuple(TRAJECTORY_KINDS))
            kwargs["trajectory_kinds"] = _names("trajectory.kinds", table.get("kinds"),
                                                tuple(TRAJECTORY_KINDS), default=_DEFAULT_TRAJECTORY_KINDS)
            kwargs["trajectory"] = tuple(
                (kind, _table_of_distributions(f"trajectory.{kind}", table.get(kind), defaults))
                for kind, defaults in TRAJECTORY_KINDS.items())
        if "start" in data:
            table = _check_keys("start", data["start"], ("offset", "velocity"))
            if "offset" in table:
                kwargs["start_offset"] = Distribution.parse("start.offset", table["offset"], nonnegative=True)
            if "velocity" in table:
                kwargs["start_velocity"] = Distribution.parse("start.velocity", table["velocity"], nonnegative=True)
        if "wind" in data:
            table = _check_keys("wind", data["wind"], ("kinds",) + tuple(WIND_KINDS))
            kwargs["wind_kinds"] = _names("wind.kinds", table.get("kinds"), tuple(WIND_KINDS), default=("none",))
            kwargs["wind"] = _wind_tables(table)
        return cls(**kwargs)

    @classmethod
    def from_toml(cls, path: str | Path) -> CampaignSpec:
        """Read a campaign file (ConfigError if unreadable, not TOML, or invalid)."""
        return cls.from_mapping(read_toml(path, "campaign file"))

    def to_dict(self) -> dict[str, Any]:
        """Every key with its value, defaults included: ``from_mapping(to_dict())`` is equal."""
        return {
            "count": self.count, "seed": self.seed, "duration_s": self.duration_s,
            "plants": list(self.plants), "designs": [d.to_value() for d in self.designs],
            "policies": list(self.policies),
            "kappa_method": list(self.kappa_methods), "lifting": self.lifting,
            "initialisation": self.initialisation, "implementation": self.implementation,
            "parameters": self.parameters.to_dict(),
            "vehicles": {name: list(vals) for name, vals in self.vehicles},
            "trajectory": {"kinds": list(self.trajectory_kinds),
                           **{kind: {k: d.to_value() for k, d in table} for kind, table in self.trajectory}},
            "start": {"offset": self.start_offset.to_value(), "velocity": self.start_velocity.to_value()},
            "wind": {"kinds": list(self.wind_kinds),
                     **{kind: (None if d is None else d.to_value() if isinstance(d, Distribution)
                               else {k: x.to_value() for k, x in d})
                        for kind, d in self.wind if kind != "none"}},
        }

    # ------------------------------------------------------------------ expansion
    @property
    def flight_count(self) -> int:
        """Flights of the campaign, ``count x len(plants) x len(design_policies())`` (without
        listing them)."""
        return self.count * len(self.plants) * len(self.design_policies())

    def vehicle_list(self) -> list[QuadrotorParameters]:
        """The distinct vehicles: the base parameters with every combination of the lists.

        Raises
        ------
        ConfigError
            When a combination is not a valid vehicle (the message names the values).
        """
        if not self.vehicles:
            return [self.parameters]
        names = [n for n, _ in self.vehicles]
        out = []
        for combo in itertools.product(*(vals for _, vals in self.vehicles)):
            changes = {_VEHICLE_ALIASES.get(n, n): v for n, v in zip(names, combo)}
            try:
                out.append(self.parameters.replace(**changes))
            except ConfigError as exc:
                shown = ", ".join(f"{n} = {v:g}" for n, v in zip(names, combo))
                raise _error("vehicles", f"combination {shown} is not a valid vehicle: {exc}") from None
        return out

    def cases(self) -> list[Case]:
        """Every case, in order (each from its own generator, see the module docstring)."""
        vehicles = self.vehicle_list()
        trajectory = dict(self.trajectory)
        wind = dict(self.wind)
        out = []
        for i in range(self.count):
            rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(i,)))
            vehicle = vehicles[int(rng.integers(len(vehicles)))]
            kind = self.trajectory_kinds[int(rng.integers(len(self.trajectory_kinds)))]
            drawn = [(name, d.draw(rng)) for name, d in trajectory[kind]]
            if kind == "waypoints":
                table = dict(drawn)
                n, extent = int(table["points"]), table["extent"]
                xy = rng.uniform(-extent, extent, size=(n, 2))
                drawn += [(f"{axis}{j}", float(xy[j, a])) for j in range(n) for a, axis in enumerate("xy")]
            elif kind == "waypoints_3d":
                table = dict(drawn)
                n, extent = int(table["points"]), table["extent"]
                xyz = rng.uniform(-extent, extent, size=(n, 3))
                xyz[:, 2] = rng.uniform(0.0, table["height"], size=n)
                drawn += [(f"{axis}{j}", float(xyz[j, a])) for j in range(n) for a, axis in enumerate("xyz")]
            offset = _polar(self.start_offset.draw(rng), rng)
            velocity = _polar(self.start_velocity.draw(rng), rng)
            wind_kind = self.wind_kinds[int(rng.integers(len(self.wind_kinds)))]
            strength, spec = _draw_wind(wind_kind, wind[wind_kind], rng)
            kappa = self.kappa_methods[int(rng.integers(len(self.kappa_methods)))]
            seed = int(rng.integers(2**31 - 1))
            out.append(Case(i, seed, vehicle, kind, tuple(drawn), offset, velocity, wind_kind,
                            strength, spec, kappa))
        return out

    def flights(self) -> list[Flight]:
        """Every flight, in order: case, then plant, then (design, policy) of
        :meth:`design_policies`. The compiled loops step rg only and fly planar references: the
        other policies and the 3-D cases fly through ``simulate`` (implementation ``"reference"``)."""
        out = []
        pairs = self.design_policies()
        for case in self.cases():
            for plant in self.plants:
                for design, policy in pairs:
                    # the compiled loops are planar: 3-D cases fly through simulate
                    implementation = ("reference" if plant in ("rotorpy", "crazyflow") or policy not in ("rg", "none")
                                      or case.spatial else self.implementation)
                    out.append(Flight(case, plant, design, self.lifting, self.initialisation,
                                      implementation, self.duration_s,
                                      policy="rg" if policy == "none" else policy))
        return out


def _polar(radius: float, rng: np.random.Generator) -> tuple[float, float]:
    """``radius (cos a, sin a)`` with ``a`` uniform in [0, 2 pi) (drawn even for radius 0)."""
    angle = float(rng.uniform(0.0, _TWO_PI))
    return (float(radius * math.cos(angle)), float(radius * math.sin(angle)))


def _draw_wind(kind: str, table: Any, rng: np.random.Generator) -> tuple[float, str]:
    from refgov.quadrotor.wind_spec import WindSpec

    if kind == "none":
        return 0.0, "none"
    if kind == "sine":
        d = dict(table)
        amplitude, period = d["amplitude"].draw(rng), d["period"].draw(rng)
        return amplitude, WindSpec("sine", (amplitude, period)).text
    strength = table.draw(rng)
    if kind == "constant":
        wx, wy = _polar(strength, rng)
        return strength, WindSpec("constant", (wx, wy)).text
    return strength, WindSpec(kind, (strength,)).text


def _wind_tables(table: Mapping[str, Any] | None) -> tuple[tuple[str, Any], ...]:
    table = table or {}
    out: list[tuple[str, Any]] = [("none", None)]
    for kind, default in WIND_KINDS.items():
        if kind == "none":
            continue
        if kind == "sine":
            out.append((kind, _table_of_distributions("wind.sine", table.get("sine"), default)))
            sine = dict(out[-1][1])
            if min(sine["period"].values) <= 0.0:
                raise _error("wind.sine.period", f"must be positive, got {min(sine['period'].values)!r}.")
        else:
            out.append((kind, Distribution.parse(f"wind.{kind}", table.get(kind, default), nonnegative=True)))
    return tuple(out)


def _vehicle_lists(table: Any) -> tuple[tuple[str, tuple[float, ...]], ...]:
    fields = {f.name: f for f in dataclasses.fields(QuadrotorParameters)}
    numeric = sorted(n for n, f in fields.items() if f.type in ("float", float))
    # the config's own names (m, theta_max_deg, ...: QuadrotorParameters.replace takes them all)
    # and the older alias mass
    known = tuple(sorted(_VEHICLE_ALIASES)) + tuple(numeric) + tuple(DEGREE_KEYS)
    table = _check_keys("vehicles", table, known)
    for alias, name in _VEHICLE_ALIASES.items():
        if alias in table and name in table:
            raise _error(f"vehicles.{alias}", f"and 'vehicles.{name}' name the same field; give one.")
    out = []
    for name, raw in table.items():
        key = f"vehicles.{name}"
        if isinstance(raw, (int, float)) and not isinstance(raw, bool):
            raw = [raw]
        if not isinstance(raw, (list, tuple)) or not raw:
            raise _error(key, f"must be a non-empty list of values, got {raw!r}.")
        vals = tuple(_number(f"{key}[{i}]", v) for i, v in enumerate(raw))
        if len(set(vals)) != len(vals):
            raise _error(key, f"repeats a value: {list(vals)}.")
        out.append((str(name), vals))
    return tuple(out)


def load_campaign(path: str | Path) -> CampaignSpec:
    """The campaign of a TOML file (:meth:`CampaignSpec.from_toml`)."""
    return CampaignSpec.from_toml(path)
