"""A campaign's drawn numbers: :class:`Distribution` and the checks of the TOML values behind them.

A campaign key that is drawn names a distribution (``fixed``, ``uniform``, ``loguniform`` or
``choice``) with its numbers; :class:`Distribution` validates it and draws from a generator, and
a table of such keys (a trajectory kind's, say) is read with its defaults by
:func:`_table_of_distributions`. The one-sentence checks of a key (a number, an integer, known
keys, a list of names, one choice) live here too, so that every bad campaign file gets the same
:class:`~refgov.base.errors.ConfigError` naming the key.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from refgov.base.errors import ConfigError
from refgov.base.validate import did_you_mean, finite_number

__all__ = ["DISTRIBUTIONS", "Distribution"]

#: Names of the distributions a drawn quantity may name.
DISTRIBUTIONS: tuple[str, ...] = ("fixed", "uniform", "loguniform", "choice")
_POSITIVE_KEYS = {"radius", "ramp_duration", "scale", "extent", "speed"}
_INTEGER_KEYS = {"points"}


def _error(key: str, message: str) -> ConfigError:
    return ConfigError(f"Campaign key '{key}' {message}")


def _number(key: str, value: Any) -> float:
    return finite_number(f"Campaign key '{key}'", value)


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
        hint = did_you_mean(unknown[0], known)
        raise ConfigError(f"Unknown campaign key {where} (known here: {', '.join(known)}){hint or '.'}")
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
