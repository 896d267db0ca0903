"""Wind spec strings: the kinds, :class:`WindSpec` (parse, canonical text, bound) and the checks of wind inputs.

A spec string such as ``"steps:1.2"`` or ``"dryden:0.8,3,-4"`` names a kind of wind and its
numbers; :meth:`WindSpec.parse` validates it and gives it one canonical text, and the keyword
options each kind takes (with their defaults) are listed here too. The same small checks of a
number, a seed and a clip bound serve the spec, the wind fields (:mod:`refgov.flight.wind`) and
the Dryden model (:mod:`refgov.flight.dryden`), so every bad input gets the same
:class:`~refgov.base.errors.ConfigError`.

The spec is a pure description, with no flight code, so it lives in the quadrotor layer: the
wind a flight flies (:func:`refgov.flight.wind.make_wind`) and the wind a robust design is
computed for (:class:`refgov.quadrotor.disturbance.DisturbanceSpec`, through
:attr:`WindSpec.wind_max`) are one object (issue 22). :mod:`refgov.flight.wind_spec` re-exports
this module.
"""

from __future__ import annotations

import dataclasses
import math
import re
from typing import Any

import numpy as np

from refgov.base.errors import ConfigError

__all__ = [
    "WIND_KINDS",
    "ROTORPY_NATIVE_KINDS",
    "VALID_WIND_FORMS",
    "WindSpec",
    "short_wind",
    "DRYDEN_DEFAULT_ALTITUDE_M",
    "DRYDEN_DEFAULT_AIRSPEED_MPS",
    "STEP_HOLD_RANGE_S",
]

#: Every kind of wind a spec string can name.
WIND_KINDS: tuple[str, ...] = ("none", "constant", "sine", "steps", "dryden")

#: Kinds for which RotorPy's ``rotorpy.wind.default_winds`` has an equivalent class.
ROTORPY_NATIVE_KINDS: tuple[str, ...] = ("none", "constant", "sine")

#: The forms of a wind spec, as error messages show them.
VALID_WIND_FORMS: str = "none, constant:WX,WY, sine:AMP,PERIOD, steps:MAX, dryden:SIGMA[,MEANX,MEANY]"

#: Default range of the hold durations of ``steps`` wind, s (each a whole number of samples).
STEP_HOLD_RANGE_S: tuple[float, float] = (0.5, 3.0)

#: Default altitude of the Dryden model, m (inside its low-altitude range, 10-1000 ft).
DRYDEN_DEFAULT_ALTITUDE_M: float = 10.0

#: Default airspeed of the frozen-turbulence time scale, m/s (the mean wind speed if larger).
DRYDEN_DEFAULT_AIRSPEED_MPS: float = 5.0

# Names of the numbers of each kind, in order (also the count each takes).
_FIELDS: dict[str, tuple[str, ...]] = {
    "none": (),
    "constant": ("WX", "WY"),
    "sine": ("AMP", "PERIOD"),
    "steps": ("MAX",),
    "dryden": ("SIGMA", "MEANX", "MEANY"),
}
_NONNEGATIVE = {"AMP", "MAX", "SIGMA"}
_POSITIVE = {"PERIOD"}

# Keyword options of make_wind per kind, with their defaults.
_OPTIONS: dict[str, dict[str, Any]] = {
    "none": {},
    "constant": {},
    "sine": {},
    "steps": {"vertices": False, "hold_min": STEP_HOLD_RANGE_S[0], "hold_max": STEP_HOLD_RANGE_S[1]},
    "dryden": {"altitude": DRYDEN_DEFAULT_ALTITUDE_M, "airspeed": DRYDEN_DEFAULT_AIRSPEED_MPS},
}

# A decimal number: optional sign, digits with an optional point (or a point and digits), an
# optional exponent. ASCII digits only (float() would also take '1_0', 'nan', 'inf' and others).
_NUMBER = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")


# --------------------------------------------------------------------------------------------
# Spec strings
# --------------------------------------------------------------------------------------------


def _format_number(value: float) -> str:
    """Shortest text that reads back as ``value`` exactly (``1.0`` -> ``'1'``)."""
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


def _spec_error(text: object, reason: str) -> ConfigError:
    return ConfigError(f"Wind spec {text!r} is invalid ({reason}); valid forms are {VALID_WIND_FORMS}.")


def _check_values(kind: str, values: tuple[float, ...], text: object) -> None:
    for name, value in zip(_FIELDS[kind], values):
        if not math.isfinite(value):
            raise _spec_error(text, f"{name} must be finite, got {_format_number(value)}")
        if name in _NONNEGATIVE and value < 0.0:
            raise _spec_error(text, f"{name} must be >= 0, got {_format_number(value)}")
        if name in _POSITIVE and value <= 0.0:
            raise _spec_error(text, f"{name} must be > 0, got {_format_number(value)}")


@dataclasses.dataclass(frozen=True)
class WindSpec:
    """A parsed, validated wind spec.

    Attributes
    ----------
    kind : str
        One of :data:`WIND_KINDS`.
    values : tuple of float
        The numbers of the kind, SI: ``()`` for none, ``(WX, WY)`` m/s for constant,
        ``(AMP, PERIOD)`` m/s and s for sine, ``(MAX,)`` m/s for steps and ``(SIGMA, MEANX,
        MEANY)`` m/s for dryden (the mean is ``(0, 0)`` when the spec omits it).
    text : str
        The canonical spec string, e.g. ``"constant:1.5,-0.5"``: the kind in lower case, each
        number in the shortest form that reads back exactly, no spaces, and for dryden the mean
        only when it is not zero. ``WindSpec.parse(spec.text) == spec``. Computed when not given.

    Raises
    ------
    ConfigError
        An unknown kind, a wrong count of numbers, a non-finite number, a negative AMP, MAX or
        SIGMA, a PERIOD <= 0, or a ``text`` that is not the canonical form of kind and values.
    """

    kind: str
    values: tuple[float, ...]
    text: str = ""

    def __post_init__(self) -> None:
        if self.kind not in WIND_KINDS:
            raise _spec_error(self.kind, f"unknown kind {self.kind!r}")
        try:
            values = tuple(float(v) + 0.0 for v in self.values)  # + 0.0 turns -0.0 into 0.0
        except (TypeError, ValueError):
            raise _spec_error(self.kind, f"values {self.values!r} are not numbers") from None
        if self.kind == "dryden" and len(values) == 1:
            values = (values[0], 0.0, 0.0)
        if len(values) != len(_FIELDS[self.kind]):
            raise _spec_error(self.kind, f"{self.kind!r} takes {len(_FIELDS[self.kind])} numbers, got {len(values)}")
        _check_values(self.kind, values, self.kind)
        object.__setattr__(self, "values", values)
        canonical = self._canonical_text()
        if self.text and self.text != canonical:
            raise ConfigError(
                f"WindSpec 'text' must be the canonical form {canonical!r} of its kind and values, got {self.text!r}."
            )
        object.__setattr__(self, "text", canonical)

    def _canonical_text(self) -> str:
        values = self.values
        if self.kind == "dryden" and values[1] == 0.0 and values[2] == 0.0:
            values = values[:1]
        if not values:
            return self.kind
        return f"{self.kind}:" + ",".join(_format_number(v) for v in values)

    def __str__(self) -> str:
        return self.text

    @property
    def short(self) -> str:
        """The spec for printed output: each number to 3 significant digits (``constant:1.23,-0.5``).

        :attr:`text` is exact (a campaign flight is replayed from it); this one is for people.
        """
        values = self.values
        if self.kind == "dryden" and values[1] == 0.0 and values[2] == 0.0:
            values = values[:1]
        if not values:
            return self.kind
        return f"{self.kind}:" + ",".join(f"{v:.3g}".replace("e+0", "e").replace("e-0", "e-")
                                          for v in values)

    @classmethod
    def parse(cls, text: str) -> WindSpec:
        """Parse a spec string such as ``"constant:1.5,-0.5"`` or ``" Sine : 2 , 4 "``.

        Parameters
        ----------
        text : str
            ``none``, ``constant:WX,WY``, ``sine:AMP,PERIOD``, ``steps:MAX`` or
            ``dryden:SIGMA[,MEANX,MEANY]`` (m/s and s). The kind is case-insensitive; spaces
            around the kind and the numbers are ignored.

        Returns
        -------
        WindSpec

        Raises
        ------
        ConfigError
            On anything malformed (unknown kind, wrong count of numbers, a number that is not a
            plain decimal, non-finite, negative AMP/MAX/SIGMA, PERIOD <= 0), in one sentence that
            quotes ``text`` and lists the valid forms.
        """
        if not isinstance(text, str):
            raise _spec_error(text, "it must be a string")
        kind, colon, rest = text.strip().partition(":")
        kind = kind.strip().lower()
        if kind not in WIND_KINDS:
            raise _spec_error(text, f"unknown kind {kind!r}")
        fields = _FIELDS[kind]
        if not colon:
            if fields:
                raise _spec_error(text, f"{kind!r} needs numbers after a colon")
            return cls(kind, ())
        if not fields:
            raise _spec_error(text, f"{kind!r} takes no numbers")
        items = [item.strip() for item in rest.split(",")]
        for item in items:
            if not _NUMBER.fullmatch(item):
                raise _spec_error(text, f"{item!r} is not a number")
        allowed = (1, 3) if kind == "dryden" else (len(fields),)
        if len(items) not in allowed:
            names = "SIGMA[,MEANX,MEANY]" if kind == "dryden" else ",".join(fields)
            raise _spec_error(text, f"{kind!r} takes {names}, got {len(items)} number(s)")
        values = tuple(float(item) for item in items)
        if kind == "dryden" and len(values) == 1:
            values = (values[0], 0.0, 0.0)
        _check_values(kind, values, text)
        return cls(kind, values)

    def bound(self) -> tuple[float, float] | None:
        """``(sup |w_x|, sup |w_y|)`` over all time, m/s, for the bounded kinds; None for dryden.

        The bound is the least one that holds for every seed: none ``(0, 0)``; constant
        ``(|WX|, |WY|)``; sine ``(AMP, AMP)`` (attained at ``t = PERIOD/4`` and ``t = 0``);
        steps ``(MAX, MAX)`` (every value is drawn from ``[-MAX, MAX]``, or is ``+-MAX``).
        Dryden gusts are Gaussian, so no finite bound holds; clip them (:meth:`Wind.clipped`)
        when one is needed.
        """
        if self.kind == "none":
            return (0.0, 0.0)
        if self.kind == "constant":
            return (abs(self.values[0]), abs(self.values[1]))
        if self.kind in ("sine", "steps"):
            return (self.values[0], self.values[0])
        return None

    @property
    def wind_max(self) -> tuple[float, float]:
        """The per-axis box a robust design needs, m/s: :meth:`bound` of a bounded kind.

        ``make_wind(spec, ...).velocity(t)`` stays in ``[-wx, wx] x [-wy, wy]`` for every seed,
        time and option, and the box is the least one (reached exactly by constant and sine, and
        to within the draws by steps: uniform in ``[-MAX, MAX]``, or ``+-MAX`` with vertices).

        Raises
        ------
        ConfigError
            For dryden: its gusts are Gaussian, so no box holds them; the design needs a bounded
            wind or a clip (design for ``wind_max = [bx, by]`` and fly the wind with
            ``clip=(bx, by)``).
        """
        bound = self.bound()
        if bound is None:
            raise ConfigError(
                f"The wind {self.text!r} has no bound (Dryden gusts are Gaussian): a robust design "
                "needs a bounded wind (none, constant, sine, steps) or a clip; design for "
                "wind_max = [bx, by] and fly the wind clipped to it (make_wind(..., clip=(bx, by)))."
            )
        return bound


# --------------------------------------------------------------------------------------------
# Validation helpers
# --------------------------------------------------------------------------------------------


def _real(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ConfigError(f"Wind '{name}' must be a number, got {value!r}.")
    out = float(value)
    if not math.isfinite(out):
        raise ConfigError(f"Wind '{name}' must be finite, got {out!r}.")
    return out


def _positive(name: str, value: object) -> float:
    out = _real(name, value)
    if out <= 0.0:
        raise ConfigError(f"Wind '{name}' must be positive, got {out!r}.")
    return out


def _clip_bound(bound: object) -> tuple[float, float]:
    try:
        bx, by = bound  # type: ignore[misc]
    except (TypeError, ValueError):
        raise ConfigError(f"Wind clip bound must be a pair (b_x, b_y) in m/s, got {bound!r}.") from None
    out = (_real("clip[0]", bx), _real("clip[1]", by))
    if out[0] < 0.0 or out[1] < 0.0:
        raise ConfigError(f"Wind clip bound must be >= 0 m/s on both axes, got {bound!r}.")
    return out


def _seed(seed: object) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or int(seed) < 0:
        raise ConfigError(f"Wind 'seed' must be a non-negative integer, got {seed!r}.")
    return int(seed)


def short_wind(text: str) -> str:
    """:attr:`WindSpec.short` of a spec string (the string itself when it does not parse).

    Parameters
    ----------
    text : str
        A wind spec, e.g. a campaign row's exact ``wind``.

    Returns
    -------
    str
    """
    try:
        return WindSpec.parse(text).short
    except ConfigError:
        return str(text)
