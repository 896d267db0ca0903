"""The winds in RotorPy's terms: a :class:`~refgov.flight.wind.Wind` behind RotorPy's interface, and RotorPy's own classes.

RotorPy's multirotor asks its wind profile for ``update(t, position)``; :class:`RotorPyWind`
answers that for any refgov wind (duck-typed, RotorPy is not imported), and
:func:`rotorpy_wind_from_spec` builds RotorPy's own wind class for the kinds it has (none,
constant, sine), importing RotorPy only when called.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from refgov.base.errors import ConfigError
from refgov.quadrotor.wind_spec import ROTORPY_NATIVE_KINDS, WindSpec

if TYPE_CHECKING:
    from refgov.flight.wind import Wind

__all__ = ["RotorPyWind", "rotorpy_wind_from_spec"]


class RotorPyWind:
    """A :class:`Wind` with the interface of RotorPy's wind profiles (duck-typed, no import).

    ``update(t, position)`` returns ``[w_x, w_y, 0.0]`` (m/s, world frame) at time ``t``; the
    field is uniform, so ``position`` is ignored.
    """

    def __init__(self, wind: Wind) -> None:
        self.wind = wind

    def update(self, t: float, position: object = None) -> np.ndarray:
        """Wind at time ``t`` (s): ``np.array([w_x, w_y, 0.0])``, m/s."""
        w = self.wind.velocity(float(t))
        return np.array([w[0], w[1], 0.0])

    def __repr__(self) -> str:
        return f"RotorPyWind({self.wind!r})"


def rotorpy_wind_from_spec(spec: str | WindSpec) -> object:
    """RotorPy's own wind class equal to the spec's wind, for none, constant and sine.

    ``none`` -> ``NoWind()``; ``constant:WX,WY`` -> ``ConstantWind(WX, WY, 0)``;
    ``sine:AMP,PERIOD`` -> ``SinusoidWind([AMP, AMP, 0], [1/P, 1/P, 1/P], [0, P/4, 0])`` (RotorPy's
    phase is a time offset, s: ``A sin(2 pi f (t + p))``, and ``sin(2 pi (t + P/4)/P) =
    cos(2 pi t / P)``). RotorPy is imported here, never at module level (and never its
    ``dryden_winds``, which needs torch).

    Raises
    ------
    ConfigError
        For steps and dryden (no RotorPy class fits: use ``make_wind(...).rotorpy()``), on a
        malformed spec, or when RotorPy is not installed.
    """
    parsed = spec if isinstance(spec, WindSpec) else WindSpec.parse(spec)
    if parsed.kind not in ROTORPY_NATIVE_KINDS:
        raise ConfigError(
            f"No RotorPy wind class matches {parsed.text!r} (only {', '.join(ROTORPY_NATIVE_KINDS)} do); "
            f"use make_wind(...).rotorpy()."
        )
    try:
        from rotorpy.wind import default_winds
    except ImportError as exc:
        raise ConfigError(f"RotorPy's winds need RotorPy: pip install refgov[rotorpy] ({exc}).") from None
    if parsed.kind == "none":
        return default_winds.NoWind()
    if parsed.kind == "constant":
        return default_winds.ConstantWind(parsed.values[0], parsed.values[1], 0.0)
    amplitude, period = parsed.values
    return default_winds.SinusoidWind(
        amplitudes=np.array([amplitude, amplitude, 0.0]),
        frequencies=np.full(3, 1.0 / period),
        phase=np.array([0.0, 0.25 * period, 0.0]),
    )
