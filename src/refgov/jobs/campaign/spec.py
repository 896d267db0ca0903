"""What a campaign flies: a TOML file of distributions, validated, and its seeded draws.

A campaign draws ``count`` random *cases* (a vehicle, a trajectory, a start and a wind) from one
``seed`` and flies each case on every plant of ``plants`` with every design of ``designs``: it
has ``count x len(plants) x len(designs)`` flights. Case ``i`` draws from its own generator,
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
    plants = ["design"]           # design, nonlinear, rotorpy
    designs = ["nominal"]         # "nominal" (the sets of design_envelope), "none" (no governor),
                                  # or a robust design {wind_max = [2.0, 2.0], model_mismatch = ...}
    kappa_method = "exact"        # or "bisection", or a list to draw from
    lifting = "full"              # or "minimal"
    initialisation = "minimise"   # the governor's first sample: the paper's, or "update"
    implementation = "compiled"   # compiled loops (refgov[fast]); "compiled-c": the same loops
                                  # stepping the governor's C export (host cc, exact kappa only);
                                  # "reference": simulate + solve_ivp

    [parameters]                  # the base vehicle: QuadrotorParameters fields
    [vehicles]                    # lists of values; every combination is a vehicle, each case
    mass = [0.61]                 # draws one (each vehicle needs its own set design)
    d_x = [0.544]                 # (any numeric QuadrotorParameters field may be listed)

    [trajectory]
    kinds = ["circle", "ramp", "lemniscate", "waypoints"]    # each case draws one
    circle = { radius = [1.0, 2.5], rate = [0.5, 2.5], phase = [0.0, 6.283185307179586] }
    ramp = { radius = [1.0, 2.5], rate_start = [0.3, 1.0], rate_end = [1.0, 2.5],
             ramp_duration = [5.0, 15.0], phase = [0.0, 6.283185307179586] }
    lemniscate = { scale = [1.5, 3.0], rate = [0.3, 1.0], phase = [0.0, 6.283185307179586] }
    waypoints = { points = [3, 6], extent = [1.0, 4.0], speed = [0.5, 2.5] }
                                  # points: how many (an integer range); each uniform in the
                                  # square [-extent, extent]^2; flown at the cruise speed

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
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from refgov.base.errors import ConfigError
from refgov.base.extras import available
from refgov.base.options import Initialisation, KappaMethod, Lifting, PlantName, values
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.robust import DisturbanceSpec
from refgov.io.inputs import read_toml

__all__ = [
    "CAMPAIGN_VERSION",
    "DISTRIBUTIONS",
    "IMPLEMENTATIONS",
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

#: Bump when what a flight's row means changes: old journal entries then match no flight.
CAMPAIGN_VERSION = 1

#: Names of the distributions a drawn quantity may name.
DISTRIBUTIONS: tuple[str, ...] = ("fixed", "uniform", "loguniform", "choice")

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
}
#: Which drawn trajectory keys must be positive, and which are integers.
_POSITIVE_KEYS = {"radius", "ramp_duration", "scale", "extent", "speed"}
_INTEGER_KEYS = {"points"}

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
)
_DEFAULT_TRAJECTORY_KINDS = ("circle", "ramp", "lemniscate", "waypoints")
#: A robust design's keys (the disturbance table of the robust design).
_DISTURBANCE_KEYS = tuple(f.name for f in dataclasses.fields(DisturbanceSpec))
#: Names of the vehicle lists that are not field names of QuadrotorParameters.
_VEHICLE_ALIASES = {"mass": "m"}


def _error(key: str, message: str) -> ConfigError:
    return ConfigError(f"Campaign key '{key}' {message}")


def _number(key: str, value: Any) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise _error(key, f"must be a number, got {value!r}.")
    out = float(value)
    if not math.isfinite(out):
        raise _error(key, f"must be finite, got {out!r}.")
    return out


def _integer(key: str, value: Any, minimum: int) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise _error(key, f"must be an integer, got {value!r}.")
    if value < minimum:
        raise _error(key, f"must be at least {minimum}, got {value!r}.")
    return int(value)


def _check_keys(key: str, table: Any, known: Sequence[str]) -> Mapping[str, Any]:
    if not isinstance(table, Mapping):
        raise _error(key, f"must be a table, got {table!r}.")
    unknown = sorted(str(k) for k in table if k not in known)
    if unknown:
        where = f"'{key}.{unknown[0]}'" if key else f"'{unknown[0]}'"
        raise ConfigError(f"Unknown campaign key {where} (known here: {', '.join(known)}).")
    return table


def _names(key: str, value: Any, allowed: Sequence[str], *, default: Sequence[str]) -> tuple[str, ...]:
    """A non-empty list of distinct names from ``allowed`` (a single name is a list of one)."""
    if value is None:
        return tuple(default)
    items = [value] if isinstance(value, str) else value
    if not isinstance(items, (list, tuple)) or not items:
        raise _error(key, f"must be a non-empty list of names, got {value!r}.")
    for item in items:
        if not isinstance(item, str) or item not in allowed:
            raise _error(key, f"must name one of {', '.join(allowed)}; got {item!r}.")
    if len(set(items)) != len(items):
        raise _error(key, f"repeats a name: {list(items)}.")
    return tuple(items)


def _choice(key: str, value: Any, allowed: Sequence[str], default: str) -> str:
    if value is None:
        return default
    if not isinstance(value, str) or value not in allowed:
        raise _error(key, f"must be one of {', '.join(allowed)}; got {value!r}.")
    return value


# ------------------------------------------------------------------------------ distributions
@dataclasses.dataclass(frozen=True)
class Distribution:
    """A drawn number: ``fixed`` (``values = (v,)``), ``uniform`` or ``loguniform`` (``(low,
    high)``), or ``choice`` (the values). Integer quantities draw whole numbers (``uniform``: every
    integer in ``[low, high]`` equally likely).

    Attributes
    ----------
    kind : str
        One of :data:`DISTRIBUTIONS`.
    values : tuple of float
    integer : bool
    """

    kind: str
    values: tuple[float, ...]
    integer: bool = False

    @classmethod
    def parse(cls, key: str, value: Any, *, positive: bool = False, nonnegative: bool = False,
              integer: bool = False) -> Distribution:
        """Read a drawn quantity (module docstring for the forms).

        Raises
        ------
        ConfigError
            Naming ``key``: an unknown distribution, a malformed form, ``low > high``, a value out
            of range (``positive``, ``nonnegative``) or not whole (``integer``).
        """
        if isinstance(value, Mapping):
            kind = value.get("distribution")
            if kind not in DISTRIBUTIONS:
                raise _error(key, f"names an unknown distribution {kind!r} (known: {', '.join(DISTRIBUTIONS)}).")
            needed = {"fixed": ("value",), "uniform": ("low", "high"), "loguniform": ("low", "high"),
                      "choice": ("values",)}[kind]
            _check_keys(key, value, ("distribution",) + needed)
            missing = [k for k in needed if k not in value]
            if missing:
                raise _error(key, f"({kind}) needs '{missing[0]}'.")
            if kind == "choice":
                raw = value["values"]
                if not isinstance(raw, (list, tuple)) or not raw:
                    raise _error(key, f"(choice) needs a non-empty list of values, got {raw!r}.")
                numbers = tuple(_number(f"{key}.values[{i}]", v) for i, v in enumerate(raw))
            else:
                numbers = tuple(_number(f"{key}.{k}", value[k]) for k in needed)
        elif isinstance(value, (list, tuple)):
            if len(value) != 2:
                raise _error(key, f"must be a number, a range [low, high] or a distribution table, got {value!r}.")
            kind, numbers = "uniform", (_number(f"{key}[0]", value[0]), _number(f"{key}[1]", value[1]))
        else:
            kind, numbers = "fixed", (_number(key, value),)
        if kind in ("uniform", "loguniform") and numbers[0] > numbers[1]:
            raise _error(key, f"is a range whose low end {numbers[0]!r} lies above its high end {numbers[1]!r}.")
        if kind == "loguniform" and numbers[0] <= 0.0:
            raise _error(key, f"(loguniform) needs low > 0, got {numbers[0]!r}.")
        for v in numbers:
            if positive and v <= 0.0:
                raise _error(key, f"must be positive, got {v!r}.")
            if nonnegative and v < 0.0:
                raise _error(key, f"must be >= 0, got {v!r}.")
            if integer and v != math.floor(v):
                raise _error(key, f"must hold whole numbers, got {v!r}.")
        if integer and kind == "loguniform":
            raise _error(key, "is a count: use a number, [low, high], or a choice.")
        return cls(kind, numbers, integer)

    def draw(self, rng: np.random.Generator) -> float:
        """One value (a float; whole for integer quantities)."""
        if self.kind == "fixed":
            return self.values[0]
        if self.kind == "choice":
            return self.values[int(rng.integers(len(self.values)))]
        low, high = self.values
        if self.integer:
            return float(rng.integers(int(low), int(high) + 1))
        if self.kind == "loguniform":
            return float(math.exp(rng.uniform(math.log(low), math.log(high))))
        return float(rng.uniform(low, high))

    def to_value(self) -> Any:
        """The TOML/JSON form :meth:`parse` reads back to an equal object."""
        if self.kind == "fixed":
            return self.values[0]
        if self.kind == "uniform":
            return list(self.values)
        if self.kind == "loguniform":
            return {"distribution": "loguniform", "low": self.values[0], "high": self.values[1]}
        return {"distribution": "choice", "values": list(self.values)}

    @property
    def upper(self) -> float:
        """The largest value it can draw."""
        return max(self.values)


def _table_of_distributions(key: str, table: Any, defaults: Mapping[str, Any]
                            ) -> tuple[tuple[str, Distribution], ...]:
    table = {} if table is None else _check_keys(key, table, tuple(defaults))
    out = []
    for name, default in defaults.items():
        out.append((name, Distribution.parse(
            f"{key}.{name}", table.get(name, default), positive=name in _POSITIVE_KEYS,
            integer=name in _INTEGER_KEYS,
            nonnegative=name in ("amplitude",),
        )))
    if key.endswith("waypoints"):
        points = dict(out)["points"]
        if min(points.values) < 2:
            raise _error(f"{key}.points", f"must be at least 2, got {min(points.values)!r}.")
    return tuple(out)


# ------------------------------------------------------------------------------ designs
@dataclasses.dataclass(frozen=True)
class DesignChoice:
    """What governs a flight: the nominal sets, none, or a robust design for a disturbance.

    Attributes
    ----------
    name : str
        ``"nominal"``, ``"none"`` or ``"robust"``.
    disturbance : tuple of (str, Any) or None
        The robust design's table (sorted items, lists as tuples); None otherwise.
    """

    name: str
    disturbance: tuple[tuple[str, Any], ...] | None = None

    @classmethod
    def parse(cls, key: str, value: Any) -> DesignChoice:
        """``"nominal"``, ``"none"`` or a disturbance table (its keys checked)."""
        if isinstance(value, str):
            if value not in ("nominal", "none"):
                raise _error(key, f"must be \"nominal\", \"none\" or a robust-design table, got {value!r}.")
            return cls(value)
        if isinstance(value, Mapping):
            table = _check_keys(key, value, _DISTURBANCE_KEYS)
            if not table:
                raise _error(key, "is an empty robust-design table.")
            frozen = tuple(sorted((str(k), _freeze(v)) for k, v in table.items()))
            return cls("robust", frozen)
        raise _error(key, f"must be \"nominal\", \"none\" or a robust-design table, got {value!r}.")

    @property
    def governed(self) -> bool:
        """Whether a governor flies (every design but ``"none"``)."""
        return self.name != "none"

    @property
    def label(self) -> str:
        """The ``design`` column: ``nominal``, ``none`` or ``robust(key=value;...)``."""
        if self.disturbance is None:
            return self.name
        return "robust(" + ";".join(f"{k}={json.dumps(_thaw(v))}" for k, v in self.disturbance) + ")"

    def disturbance_mapping(self) -> dict[str, Any] | None:
        """The disturbance table as plain values (None for nominal and none)."""
        return None if self.disturbance is None else {k: _thaw(v) for k, v in self.disturbance}

    def to_value(self) -> Any:
        """The TOML/JSON form."""
        return self.disturbance_mapping() if self.disturbance is not None else self.name


def _freeze(value: Any) -> Any:
    if isinstance(value, (list, tuple)):
        return tuple(_freeze(v) for v in value)
    if isinstance(value, Mapping):
        return tuple(sorted((str(k), _freeze(v)) for k, v in value.items()))
    return value


def _thaw(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_thaw(v) for v in value]
    return value


# ------------------------------------------------------------------------------ cases, flights
@dataclasses.dataclass(frozen=True)
class Case:
    """One random draw: a vehicle, a trajectory, a start and a wind.

    Attributes
    ----------
    index : int
        The case number (its generator is ``SeedSequence(seed, spawn_key=(index,))``).
    seed : int
        The seed of the case's random wind (drawn from the case's generator).
    vehicle : QuadrotorParameters
    trajectory_kind : str
    trajectory : tuple of (str, float)
        The drawn trajectory keys (waypoints: ``points``, ``extent``, ``speed``, and the drawn
        coordinates as ``x0, y0, x1, y1, ...``).
    offset, velocity : (float, float)
        Start position minus the reference at t = 0 (m), and the start velocity (m/s).
    wind_kind : str
    wind_strength : float
        The drawn wind number: |w| (constant), MAX (steps), SIGMA (dryden), AMP (sine), m/s.
    wind_spec : str
        The :class:`refgov.flight.wind.WindSpec` text flown (``"none"`` in still air).
    kappa_method : str
    """

    index: int
    seed: int
    vehicle: QuadrotorParameters
    trajectory_kind: str
    trajectory: tuple[tuple[str, float], ...]
    offset: tuple[float, float]
    velocity: tuple[float, float]
    wind_kind: str
    wind_strength: float
    wind_spec: str
    kappa_method: str

    def trajectory_value(self, name: str) -> float:
        """A drawn trajectory number (NaN when this kind has none of that name)."""
        return dict(self.trajectory).get(name, float("nan"))

    def waypoints(self) -> np.ndarray:
        """The drawn waypoints, (n, 2), m (waypoints kind only)."""
        d = dict(self.trajectory)
        n = int(d["points"])
        return np.array([[d[f"x{i}"], d[f"y{i}"]] for i in range(n)])

    def build_trajectory(self) -> Any:
        """The :class:`refgov.quadrotor.trajectories.Trajectory` of this case."""
        from refgov.quadrotor.trajectories import Circle, Lemniscate, MinimumSnapPath, RampedCircle

        d = dict(self.trajectory)
        if self.trajectory_kind == "circle":
            return Circle(d["radius"], d["rate"], phase=d["phase"])
        if self.trajectory_kind == "ramp":
            return RampedCircle(d["radius"], d["rate_start"], d["rate_end"], d["ramp_duration"],
                                phase=d["phase"])
        if self.trajectory_kind == "lemniscate":
            return Lemniscate(d["scale"], d["rate"], phase=d["phase"])
        return MinimumSnapPath.from_speed(self.waypoints(), d["speed"])

    def initial_state(self, trajectory: Any) -> np.ndarray:
        """At the reference's position at t = 0 plus the offset, with the drawn velocity."""
        s0 = np.zeros(8)
        s0[:2] = np.asarray(trajectory.flat(0.0).pos, dtype=float) + np.asarray(self.offset)
        s0[2], s0[5] = self.velocity
        return s0

    def describe(self) -> dict[str, Any]:
        """Plain values of everything drawn (for ids and rows)."""
        return {
            "case": self.index, "seed": self.seed, "vehicle": self.vehicle.fingerprint(),
            "trajectory": self.trajectory_kind,
            "trajectory_values": [[k, repr(float(v))] for k, v in self.trajectory],
            "offset": [repr(float(o)) for o in self.offset],
            "velocity": [repr(float(o)) for o in self.velocity],
            "wind": self.wind_spec, "kappa_method": self.kappa_method,
        }


@dataclasses.dataclass(frozen=True)
class Flight:
    """One flight: a case on one plant with one design.

    Attributes
    ----------
    case : Case
    plant : str
    design : DesignChoice
    lifting, initialisation, implementation : str
        ``implementation`` is ``"reference"`` on RotorPy (it has no compiled loop).
    duration_s : float
    id : str
        Stable hash of everything above (and :data:`CAMPAIGN_VERSION`).
    """

    case: Case
    plant: str
    design: DesignChoice
    lifting: str
    initialisation: str
    implementation: str
    duration_s: float
    id: str = ""

    def __post_init__(self) -> None:
        if not self.id:
            canonical = json.dumps({
                "version": CAMPAIGN_VERSION, "case": self.case.describe(), "plant": self.plant,
                "design": self.design.label, "lifting": self.lifting,
                "initialisation": self.initialisation, "implementation": self.implementation,
                "duration_s": repr(float(self.duration_s)),
            }, sort_keys=True, separators=(",", ":"))
            object.__setattr__(self, "id", hashlib.sha256(canonical.encode()).hexdigest()[:16])

    @property
    def design_key(self) -> str | None:
        """What identifies the flight's set design: (vehicle, lifting, disturbance); None without one."""
        if not self.design.governed:
            return None
        return design_key(self.case.vehicle, self.lifting, self.design.disturbance_mapping())


def design_key(params: QuadrotorParameters, lifting: str, disturbance: Mapping[str, Any] | None) -> str:
    """A stable key of the design ``(params, lifting, disturbance)``: flights sharing it share one set."""
    canonical = json.dumps({"vehicle": params.fingerprint(), "lifting": lifting,
                            "disturbance": disturbance}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()[:20]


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

    def __post_init__(self) -> None:
        if not self.trajectory:
            object.__setattr__(self, "trajectory", tuple(
                (kind, _table_of_distributions(f"trajectory.{kind}", None, defaults))
                for kind, defaults in TRAJECTORY_KINDS.items()))
        if not self.wind:
            object.__setattr__(self, "wind", _wind_tables(None))
        _integer("count", self.count, 1)
        _integer("seed", self.seed, 0)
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
            if plant == "rotorpy" and not available("rotorpy"):
                raise _error("plants", "names 'rotorpy', which is not installed: pip install 'refgov[rotorpy]'.")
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
                       "waypoints": d.get("speed", 0.0)}[kind]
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
        """Flights of the campaign, ``count x len(plants) x len(designs)`` (without listing them)."""
        return self.count * len(self.plants) * len(self.designs)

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
        """Every flight, in order: case, then plant, then design."""
        out = []
        for case in self.cases():
            for plant in self.plants:
                implementation = "reference" if plant == "rotorpy" else self.implementation
                for design in self.designs:
                    out.append(Flight(case, plant, design, self.lifting, self.initialisation,
                                      implementation, self.duration_s))
        return out


def _polar(radius: float, rng: np.random.Generator) -> tuple[float, float]:
    """``radius (cos a, sin a)`` with ``a`` uniform in [0, 2 pi) (drawn even for radius 0)."""
    angle = float(rng.uniform(0.0, _TWO_PI))
    return (float(radius * math.cos(angle)), float(radius * math.sin(angle)))


def _draw_wind(kind: str, table: Any, rng: np.random.Generator) -> tuple[float, str]:
    from refgov.flight.wind_spec import WindSpec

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
    known = tuple(sorted(_VEHICLE_ALIASES)) + tuple(numeric)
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
