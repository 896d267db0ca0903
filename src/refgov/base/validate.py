"""One validator per kind of input value: a finite number, a pair of them, a table's keys.

Every reader of user input (config files, sweep and campaign specs, trajectory tables, keyword
arguments) checks its values with these, so that one kind of value is refused the same way
everywhere, each with a :class:`~refgov.base.errors.ConfigError` whose message names the value
by the caller's ``label`` (``"Parameter 'm'"``, ``"'trajectory.radius'"``, ``"Sweep setting
'duration_s'"``):

- :func:`finite_number`: ``"<label> must be a number, got <value>."`` (a bool is no number) or
  ``"<label> must be finite, got <value>."``;
- :func:`number_pair`: ``"<label> must be <what>, got <value>."`` for anything but a list (or
  tuple) of two, then each number by :func:`finite_number` under ``item_label(i)``, or (no
  ``item_label``) the one message for a bad number too;
- :func:`unknown_keys` and :func:`reject_unknown_keys`: ``"Unknown <what>: a, b."``, optionally
  with ``" (known: ...)"``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from refgov.base.errors import ConfigError

__all__ = ["did_you_mean", "finite_number", "number_pair", "positive_number", "reject_unknown_keys",
           "unknown_keys"]

#: What counts as a number (a bool, and NumPy's bool, do not).
NUMBER_TYPES: tuple[type, ...] = (int, float, np.integer, np.floating)


def finite_number(label: str, value: Any, *, show_type: bool = False) -> float:
    """``value`` as a finite float, else ConfigError naming ``label``.

    ``show_type`` puts the type's name before the value in the "must be a number" message
    (``"got str 'a'"``).
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, NUMBER_TYPES):
        got = f"{type(value).__name__} {value!r}" if show_type else repr(value)
        raise ConfigError(f"{label} must be a number, got {got}.")
    out = float(value)
    if not math.isfinite(out):
        raise ConfigError(f"{label} must be finite, got {out!r}.")
    return out


def positive_number(label: str, value: Any) -> float:
    """``value`` as a finite float > 0, else ConfigError naming ``label``."""
    out = finite_number(label, value)
    if not out > 0.0:
        raise ConfigError(f"{label} must be positive, got {out!r}.")
    return out


def number_pair(label: str, value: Any, *, what: str = "a pair of numbers",
                item_label: Callable[[int], str] | None = None,
                sequences: tuple[type, ...] = (list, tuple)) -> tuple[float, float]:
    """``value`` as two finite floats, else ConfigError ``"<label> must be <what>, got ..."``.

    Parameters
    ----------
    item_label
        The label of item ``i`` (``lambda i: f"'offset[{i}]'"``), for a bad number's own message;
        None: a bad number gets the pair's message.
    sequences
        What may hold the pair (never a string).
    """
    if isinstance(value, (str, bytes)) or not isinstance(value, sequences) or len(value) != 2:
        raise ConfigError(f"{label} must be {what}, got {value!r}.")
    if item_label is None:
        try:
            return finite_number(label, value[0]), finite_number(label, value[1])
        except ConfigError:
            raise ConfigError(f"{label} must be {what}, got {value!r}.") from None
    return finite_number(item_label(0), value[0]), finite_number(item_label(1), value[1])


def unknown_keys(data: Iterable[Any], known: Iterable[Any], *, skip: Iterable[Any] = ()) -> list[str]:
    """The keys of ``data`` that are not in ``known`` (nor in ``skip``), as sorted strings."""
    allowed = set(known) | set(skip)
    return sorted(str(k) for k in data if k not in allowed)


def did_you_mean(word: Any, known: Iterable[Any], shown: str = "'{}'") -> str:
    """``"; did you mean 'x'?"`` for the known name closest to ``word`` (difflib's ratio >= 0.6;
    ``shown`` formats it), or ``""`` when none is close."""
    import difflib

    names = [str(k) for k in known]
    close = difflib.get_close_matches(str(word), names, n=1, cutoff=0.6)
    return f"; did you mean {shown.format(close[0])}?" if close else ""


def reject_unknown_keys(data: Iterable[Any], known: Iterable[Any], what: str, *,
                        list_known: Iterable[str] | None = None,
                        aliases: dict[str, str] | None = None) -> None:
    """ConfigError ``"Unknown <what>: a, b."`` if ``data`` has keys outside ``known``.

    ``list_known`` (the known keys in the order to show them) adds ``" (known: ...)"``; a known
    key close to the first unknown one (or, in ``aliases``, the one it stands for) adds
    ``"; did you mean 'x'?"``.
    """
    known = list(known)
    unknown = unknown_keys(data, known)
    if unknown:
        tail = f" (known: {', '.join(list_known)})" if list_known is not None else ""
        alias = (aliases or {}).get(unknown[0])
        hint = f"; did you mean '{alias}'?" if alias else did_you_mean(unknown[0], sorted(str(k) for k in known))
        raise ConfigError(f"Unknown {what}: {', '.join(unknown)}{tail}{hint}.".replace("?.", "?"))
