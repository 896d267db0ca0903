"""What a sweep flies: the grid (or random sample) of circles, vehicles and start offsets.

A :class:`SweepSpec` is a frozen, validated description; :meth:`SweepSpec.points` expands it
into :class:`SweepPoint` objects, each one circle flown twice (governed and ungoverned) by one
vehicle from one start. Every point carries a stable id, a hash of everything that determines
its flights, so that a journal of finished points can be resumed safely (a changed vehicle,
duration or governor setting gives a new id, never a stale result).

The ``--grid FILE`` of ``refgov sweep`` is TOML::

    duration_s = 20.0            # every flight, s
    window_s = 5.0               # final window of the tracking metrics, s
    tracked_tolerance = 0.05     # "tracked": rate, speed within 5 %, rms error within 5 % of R
    kappa_method = "exact"       # or "bisection"
    lifting = "full"             # or "minimal"
    governor = "rg"              # or cg, linear-rg, clamp, none, erg, cbf (refgov.flight.policies)

    [grid]
    radius = [1.0, 1.8, 2.5]                   # m
    rate = { start = 0.5, stop = 2.5, num = 21 }  # rad/s; a list works too
    mass = [0.61, 0.8]                         # kg, optional (default: the vehicle's)
    d_x = [0.544]                              # 1/s, optional
    d_y = [0.236]                              # 1/s, optional
    offset = [[0.0, 0.0], [0.5, 0.5]]          # start minus reference at t = 0, m

    # or, instead of [grid], a random sample:
    [random]
    count = 100
    seed = 1
    radius_range = [1.0, 2.5]    # uniform, m
    rate_range = [0.5, 2.5]      # uniform, rad/s
    offset_range = [0.0, 0.5]    # each of x and y uniform in this range, m
    mass = [0.61, 0.8]           # vehicle axes: drawn from these values

Vehicle axes are lists of values in both modes because each distinct vehicle needs its own set
design (seconds to minutes, then cached); a continuous random mass would design one per point.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from refgov.base.errors import ConfigError
from refgov.base.options import GovernorName, KappaMethod, Lifting, values
from refgov.base.validate import finite_number, number_pair, reject_unknown_keys
from refgov.io.inputs import read_toml
from refgov.quadrotor.parameters import QuadrotorParameters


__all__ = [
    "DEFAULT_RADII",
    "DEFAULT_RATES",
    "MAX_SWEEP_POINTS",
    "RandomSample",
    "SweepPoint",
    "SweepSpec",
    "SWEEP_VERSION",
    "load_spec",
]

#: Bump when what a point's row means changes (new metrics, other definitions): old journal
#: entries then no longer match any point and are flown again.
SWEEP_VERSION = 4  # 3: one meaning per name (refgov.flight.metrics): max_angle/max_tilt, violation/excess;
# 4: rms_tracking_error_final_window_m, max_thrust_violation_N and max_angle_violation_rad (issue 24)

#: Default circle radii, m (the paper's 1.8 m between a tighter and a wider circle).
DEFAULT_RADII: tuple[float, ...] = (1.0, 1.8, 2.5)
#: Default angular rates, rad/s: 0.5 to 2.5 in steps of 0.1 (the paper's 1 and 2 included).
DEFAULT_RATES: tuple[float, ...] = tuple(round(0.5 + 0.1 * i, 10) for i in range(21))

#: Most points one sweep flies (each is two flights; a sweep is resumable, but its points are
#: listed in memory and its table written whole): split a larger map into several grids.
MAX_SWEEP_POINTS: int = 100_000

_KAPPA_METHODS = values(KappaMethod)
_LIFTINGS = values(Lifting)
_GOVERNORS = values(GovernorName)
_TOP_KEYS = ("duration_s", "window_s", "tracked_tolerance", "kappa_method", "lifting", "governor",
             "grid", "random")
_GRID_KEYS = ("radius", "rate", "mass", "d_x", "d_y", "offset")
_RANDOM_KEYS = ("count", "seed", "radius_range", "rate_range", "offset_range", "mass", "d_x", "d_y")


def _number(name: str, value: Any) -> float:
    return finite_number(f"Sweep setting '{name}'", value)


def _integer(name: str, value: Any) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ConfigError(f"Sweep setting '{name}' must be an integer, got {value!r}.")
    return int(value)


def _values(name: str, value: Any, *, positive: bool = False, nonneg: bool = False,
            allow_empty: bool = False) -> tuple[float, ...]:
    """A tuple of distinct finite numbers (from a list or a ``{start, stop, num}`` table)."""
    if isinstance(value, Mapping):
        unknown = sorted(set(value) - {"start", "stop", "num"})
        if unknown or not {"start", "stop", "num"} <= set(value):
            raise ConfigError(
                f"Sweep axis '{name}' as a table needs exactly the keys start, stop and num."
            )
        num = _integer(f"{name}.num", value["num"])
        if not 1 <= num <= MAX_SWEEP_POINTS:
            raise ConfigError(f"Sweep axis '{name}' needs num in [1, {MAX_SWEEP_POINTS:,}], got {num}.")
        start, stop = _number(f"{name}.start", value["start"]), _number(f"{name}.stop", value["stop"])
        value = [round(float(x), 10) for x in np.linspace(start, stop, num)]
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)):
        raise ConfigError(f"Sweep axis '{name}' must be a list of numbers, got {value!r}.")
    out = tuple(_number(f"{name}[{i}]", v) for i, v in enumerate(value))
    if not out and not allow_empty:
        raise ConfigError(f"Sweep axis '{name}' must hold at least one value.")
    if len(set(out)) != len(out):
        raise ConfigError(f"Sweep axis '{name}' repeats a value: {list(out)}.")
    for v in out:
        if positive and v <= 0.0:
            raise ConfigError(f"Sweep axis '{name}' must hold positive values, got {v!r}.")
        if nonneg and v < 0.0:
            raise ConfigError(f"Sweep axis '{name}' must hold non-negative values, got {v!r}.")
    return out


def _pair(name: str, value: Any) -> tuple[float, float]:
    return number_pair(f"Sweep setting '{name}'", value, sequences=(Sequence, np.ndarray),
                       item_label=lambda i: f"Sweep setting '{name}[{i}]'")


def _range(name: str, value: Any, *, positive: bool = False) -> tuple[float, float]:
    lo, hi = _pair(name, value)
    if lo > hi:
        raise ConfigError(f"Sweep range '{name}' must be [low, high] with low <= high, got {[lo, hi]}.")
    if positive and lo <= 0.0:
        raise ConfigError(f"Sweep range '{name}' must be positive, got {[lo, hi]}.")
    return (lo, hi)


@dataclasses.dataclass(frozen=True)
class RandomSample:
    """A random sample of circles and starts instead of a grid (uniform, reproducible).

    Parameters
    ----------
    count : int
        Number of points (>= 1).
    seed : int
        Seed of :func:`numpy.random.default_rng`; the same seed gives the same points.
    radius_range, rate_range : (float, float)
        Uniform ranges of the radius (m) and the angular rate (rad/s), positive.
    offset_range : (float, float)
        Each start-offset coordinate is uniform in this range, m.
    """

    count: int
    seed: int = 0
    radius_range: tuple[float, float] = (1.0, 2.5)
    rate_range: tuple[float, float] = (0.5, 2.5)
    offset_range: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        count = _integer("random.count", self.count)
        if not 1 <= count <= MAX_SWEEP_POINTS:
            raise ConfigError(f"Sweep setting 'random.count' must lie in [1, {MAX_SWEEP_POINTS:,}], "
                              f"got {count}.")
        object.__setattr__(self, "count", count)
        seed = _integer("random.seed", self.seed)
        if seed < 0:  # numpy's generators take non-negative seeds only
            raise ConfigError(f"Sweep setting 'random.seed' must be >= 0, got {seed}.")
        object.__setattr__(self, "seed", seed)
        object.__setattr__(self, "radius_range", _range("random.radius_range", self.radius_range, positive=True))
        object.__setattr__(self, "rate_range", _range("random.rate_range", self.rate_range, positive=True))
        object.__setattr__(self, "offset_range", _range("random.offset_range", self.offset_range))


@dataclasses.dataclass(frozen=True)
class SweepPoint:
    """One circle flown by one vehicle from one start (twice: governed and ungoverned).

    Attributes
    ----------
    radius, rate : float
        The circle ``R [cos(w t), sin(w t)]`` about the origin, m and rad/s.
    offset : (float, float)
        Start position minus the reference at t = 0, m; the drone starts at rest there.
    params : QuadrotorParameters
        The vehicle (the base parameters with this point's mass and drag).
    duration_s, window_s : float
        Flight length and final metrics window, s.
    kappa_method, lifting : str
        Governor settings.
    id : str
        Stable hash of all of the above (and :data:`SWEEP_VERSION`).
    """

    radius: float
    rate: float
    offset: tuple[float, float]
    params: QuadrotorParameters
    duration_s: float
    window_s: float
    kappa_method: str
    lifting: str
    id: str = ""
    governor: str = "rg"

    def __post_init__(self) -> None:
        if not self.id:
            object.__setattr__(self, "id", self._compute_id())

    def _compute_id(self) -> str:
        fields = {
            "version": SWEEP_VERSION,
            "vehicle": self.params.fingerprint(),
            "radius": repr(float(self.radius)),
            "rate": repr(float(self.rate)),
            "offset": [repr(float(o)) for o in self.offset],
            "duration_s": repr(float(self.duration_s)),
            "window_s": repr(float(self.window_s)),
            "kappa_method": self.kappa_method,
            "lifting": self.lifting,
        }
        if self.governor != "rg":  # the paper's governor keeps the ids it always had
            fields["governor"] = self.governor
        canonical = json.dumps(fields, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canonical.encode()).hexdigest()[:20]

    @property
    def vehicle_key(self) -> str:
        """Fingerprint of the vehicle: points sharing it share one set design."""
        return self.params.fingerprint()

    def describe(self) -> dict[str, Any]:
        """The point's own columns of the table (SI units)."""
        return {
            "id": self.id,
            "radius_m": self.radius,
            "rate_rad_s": self.rate,
            "mass_kg": self.params.m,
            "d_x_per_s": self.params.d_x,
            "d_y_per_s": self.params.d_y,
            "offset_x_m": self.offset[0],
            "offset_y_m": self.offset[1],
            "duration_s": self.duration_s,
        }


def _check_table(table: Any, name: str, what: str, known: Sequence[str]) -> None:
    """A ``[name]`` section must be a table of known keys."""
    if not isinstance(table, Mapping):
        raise ConfigError(f"Sweep section [{name}] must be a table.")
    reject_unknown_keys(table, known, f"[{name}] {what}", list_known=known)


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """The sweep: axes of a grid (or a random sample), flight length and governor settings.

    Parameters
    ----------
    radius, rate : tuple of float
        Circle radii (m, > 0) and angular rates (rad/s, > 0) of the grid.
    mass, d_x, d_y : tuple of float
        Vehicle axes (kg; 1/s); empty means the base vehicle's value. In random mode the values
        are drawn from these lists.
    offset : tuple of (float, float)
        Start offsets of the grid, m.
    duration_s : float
        Length of every flight, s (default 20).
    window_s : float
        Final window of the tracking and achieved-motion metrics, s (default 5, <= duration).
    tracked_tolerance : float
        A flight "tracks" its circle when its final angular rate and its final speed are both
        within this fraction of the commanded ones and its rms distance to the reference point
        is within this fraction of R (default 0.05). The rate alone would not do: pushed past
        the boundary, the governed drone keeps the rate on a smaller circle.
    kappa_method, lifting : str
        Governor settings (see :class:`refgov.quadrotor.governor.EnvelopeGovernor` and
        :func:`refgov.quadrotor.design.design_envelope`).
    governor : str
        The policy of the governed flight (:func:`refgov.flight.policies.make_policy`):
        ``rg`` (default), ``cg``, ``linear-rg``, ``clamp`` or ``none``.
    random : RandomSample, optional
        Fly a random sample instead of the grid of ``radius x rate x offset``.

    Raises
    ------
    ConfigError
        On any invalid value (one sentence naming the setting).
    """

    radius: tuple[float, ...] = DEFAULT_RADII
    rate: tuple[float, ...] = DEFAULT_RATES
    mass: tuple[float, ...] = ()
    d_x: tuple[float, ...] = ()
    d_y: tuple[float, ...] = ()
    offset: tuple[tuple[float, float], ...] = ((0.0, 0.0),)
    duration_s: float = 20.0
    window_s: float = 5.0
    tracked_tolerance: float = 0.05
    kappa_method: str = "exact"
    lifting: str = "full"
    random: RandomSample | None = None
    governor: str = "rg"

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        set_("radius", _values("radius", self.radius, positive=True))
        set_("rate", _values("rate", self.rate, positive=True))
        set_("mass", _values("mass", self.mass, positive=True, allow_empty=True))
        set_("d_x", _values("d_x", self.d_x, nonneg=True, allow_empty=True))
        set_("d_y", _values("d_y", self.d_y, nonneg=True, allow_empty=True))
        if isinstance(self.offset, (str, bytes)) or not isinstance(self.offset, (Sequence, np.ndarray)):
            raise ConfigError(f"Sweep axis 'offset' must be a list of [x, y] pairs, got {self.offset!r}.")
        offsets = tuple(_pair(f"offset[{i}]", o) for i, o in enumerate(self.offset))
        if not offsets:
            raise ConfigError("Sweep axis 'offset' must hold at least one [x, y] pair.")
        if len(set(offsets)) != len(offsets):
            raise ConfigError(f"Sweep axis 'offset' repeats a pair: {[list(o) for o in offsets]}.")
        set_("offset", offsets)
        duration = _number("duration_s", self.duration_s)
        window = _number("window_s", self.window_s)
        if duration <= 0.0:
            raise ConfigError(f"Sweep setting 'duration_s' must be positive, got {duration!r}.")
        if not 0.0 < window <= duration:
            raise ConfigError(
                f"Sweep setting 'window_s' must lie in (0, duration_s = {duration:g}], got {window!r}."
            )
        set_("duration_s", duration)
        set_("window_s", window)
        tol = _number("tracked_tolerance", self.tracked_tolerance)
        if not 0.0 < tol < 1.0:
            raise ConfigError(f"Sweep setting 'tracked_tolerance' must lie in (0, 1), got {tol!r}.")
        set_("tracked_tolerance", tol)
        if self.kappa_method not in _KAPPA_METHODS:
            raise ConfigError(
                f"Sweep setting 'kappa_method' must be one of {', '.join(_KAPPA_METHODS)}, got {self.kappa_method!r}."
            )
        if self.lifting not in _LIFTINGS:
            raise ConfigError(
                f"Sweep setting 'lifting' must be one of {', '.join(_LIFTINGS)}, got {self.lifting!r}."
            )
        if self.governor not in _GOVERNORS:
            raise ConfigError(
                f"Sweep setting 'governor' must be one of {', '.join(_GOVERNORS)}, got {self.governor!r}."
            )
        if self.random is not None and not isinstance(self.random, RandomSample):
            raise ConfigError("Sweep setting 'random' must be a RandomSample.")
        vehicles = max(len(self.mass), 1) * max(len(self.d_x), 1) * max(len(self.d_y), 1)
        total = (len(self.radius) * len(self.rate) * len(self.offset) * vehicles
                 if self.random is None else self.random.count)
        for count, what in ((total, "points"), (vehicles, "vehicles")):
            if count > MAX_SWEEP_POINTS:  # counted before a single point is made
                raise ConfigError(f"The sweep has {count:,} {what}, more than the "
                                  f"{MAX_SWEEP_POINTS:,} one sweep flies; split it into several grids.")

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> SweepSpec:
        """Build a spec from the TOML layout of the module docstring.

        Raises
        ------
        ConfigError
            On unknown keys, on both ``[grid]`` and ``[random]``, or on any invalid value.
        """
        if not isinstance(data, Mapping):
            raise ConfigError(f"A sweep grid must be a table, got {type(data).__name__}.")
        unknown = sorted(str(k) for k in data if k not in _TOP_KEYS)
        if unknown:
            raise ConfigError(
                f"Unknown sweep setting(s): {', '.join(unknown)} (known: {', '.join(_TOP_KEYS)})."
            )
        kwargs: dict[str, Any] = {k: data[k] for k in _TOP_KEYS[:6] if k in data}
        grid, rnd = data.get("grid"), data.get("random")
        if grid is not None and rnd is not None:
            raise ConfigError("A sweep grid file must hold either [grid] or [random], not both.")
        if grid is not None:
            _check_table(grid, "grid", "axis/axes", _GRID_KEYS)
            kwargs.update(grid)
        if rnd is not None:
            _check_table(rnd, "random", "setting(s)", _RANDOM_KEYS)
            if "count" not in rnd:
                raise ConfigError("Sweep section [random] needs 'count'.")
            kwargs.update({k: rnd[k] for k in ("mass", "d_x", "d_y") if k in rnd})
            kwargs["random"] = RandomSample(**{k: rnd[k] for k in _RANDOM_KEYS[:5] if k in rnd})
        return cls(**kwargs)

    @classmethod
    def from_toml(cls, path: str | Path) -> SweepSpec:
        """Read a ``--grid FILE``.

        Raises
        ------
        ConfigError
            If the file cannot be read, is not TOML, or holds a bad value.
        """
        return cls.from_mapping(read_toml(path, "sweep grid file"))

    def to_dict(self) -> dict[str, Any]:
        """Plain values (for ``summary.json``)."""
        out = dataclasses.asdict(self)
        out["offset"] = [list(o) for o in self.offset]
        return out

    # ------------------------------------------------------------------ expansion
    def vehicles(self, base: QuadrotorParameters) -> list[QuadrotorParameters]:
        """The distinct vehicles: ``base`` with every combination of the mass and drag axes.

        Raises
        ------
        ConfigError
            When a combination is not a valid vehicle (e.g. a mass whose hover thrust exceeds
            ``T_max``); the message names the sweep values.
        """
        out = []
        for m in self.mass or (base.m,):
            for dx in self.d_x or (base.d_x,):
                for dy in self.d_y or (base.d_y,):
                    try:
                        out.append(base.replace(m=m, d_x=dx, d_y=dy))
                    except ConfigError as exc:
                        raise ConfigError(
                            f"Sweep vehicle mass = {m:g} kg, d_x = {dx:g}, d_y = {dy:g} is invalid: {exc}"
                        ) from None
        return out

    def points(self, base: QuadrotorParameters | None = None) -> list[SweepPoint]:
        """Every point, in a stable order (vehicle, offset, radius, rate for a grid).

        Parameters
        ----------
        base
            The vehicle the axes modify (default :class:`QuadrotorParameters()`).
        """
        base = QuadrotorParameters() if base is None else base
        vehicles = self.vehicles(base)
        common = dict(duration_s=self.duration_s, window_s=self.window_s,
                      kappa_method=self.kappa_method, lifting=self.lifting, governor=self.governor)
        if self.random is None:
            return [
                SweepPoint(r, w, off, veh, **common)
                for veh in vehicles for off in self.offset for r in self.radius for w in self.rate
            ]
        rs = self.random
        rng = np.random.default_rng(rs.seed)
        radii = rng.uniform(*rs.radius_range, rs.count)
        rates = rng.uniform(*rs.rate_range, rs.count)
        offs = rng.uniform(*rs.offset_range, (rs.count, 2))
        which = rng.integers(0, len(vehicles), rs.count)
        return [
            SweepPoint(round(float(radii[i]), 10), round(float(rates[i]), 10),
                       (round(float(offs[i, 0]), 10), round(float(offs[i, 1]), 10)),
                       vehicles[int(which[i])], **common)
            for i in range(rs.count)
        ]


def load_spec(path: str | Path | None) -> SweepSpec:
    """The spec of ``--grid FILE``, or the built-in default grid when ``path`` is None."""
    return SweepSpec() if path is None else SweepSpec.from_toml(path)
