"""What a robust design protects against: :class:`DisturbanceSpec`, the ``[disturbance]`` table.

The wind of a design is described by the same :class:`~refgov.quadrotor.wind_spec.WindSpec` a
flight flies (``wind = "steps:2"``), or by a per-axis box ``wind_max = [wx, wy]``; either way the
design uses the box, :attr:`DisturbanceSpec.wind_max`, and holds for every wind that stays in it
(any time course: steady, gusts, steps). A wind spec's box is :attr:`WindSpec.wind_max
<refgov.quadrotor.wind_spec.WindSpec.wind_max>`, the least per-axis bound of what
:func:`refgov.flight.wind.make_wind` builds from it. The bounds, the tube and the sets that use
the spec are :mod:`refgov.quadrotor.robust`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from refgov.base.errors import ConfigError
from refgov.base.options import InnerLoopLaw, MismatchModel, choose
from refgov.base.validate import finite_number, reject_unknown_keys
from refgov.quadrotor.wind_spec import WindSpec

__all__ = ["DisturbanceSpec"]

_DEFAULT_RATE_MAX_DEG_S = 220.0
_DEFAULT_INTERSAMPLE_POINTS = 2
#: ``model_mismatch = "rotorpy"``'s default inner rate: the RotorPy wrapper's controller step, 1 ms.
ROTORPY_INNER_RATE_HZ = 1000.0
#: ``model_mismatch = "crazyflow"``'s default inner rate: crazyflow's step, 500 Hz (our loop runs at it).
CRAZYFLOW_INNER_RATE_HZ = 500.0


def _finite(name: str, value: Any) -> float:
    return finite_number(f"'disturbance.{name}'", value)


def _wind_box(wind: Any) -> tuple[float, float]:
    """``wind_max`` given as two numbers, validated."""
    if isinstance(wind, (str, bytes)) or not isinstance(wind, (list, tuple, np.ndarray)) or len(wind) != 2:
        raise ConfigError(f"'disturbance.wind_max' must be two numbers [wx, wy] in m/s, got {wind!r}.")
    pair = tuple(_finite(f"wind_max[{i}]", w) for i, w in enumerate(wind))
    if min(pair) < 0.0:
        raise ConfigError(f"'disturbance.wind_max' must be >= 0, got {list(pair)!r}.")
    return pair  # type: ignore[return-value]


@dataclasses.dataclass(frozen=True)
class DisturbanceSpec:
    """What a robust design protects against (the ``[disturbance]`` table of a config file).

    Parameters
    ----------
    wind_max : (float, float), optional
        ``(wbar_x, wbar_y)``, m/s: the design holds for every horizontal wind with
        ``|w_x| <= wbar_x`` and ``|w_y| <= wbar_y`` (any time course: steady, gusts, steps).
        Default: the bound of ``wind`` if given, else ``(0, 0)``. After construction it is
        always the pair the design uses.
    model_mismatch : {"none", "nonlinear", "rotorpy", "crazyflow"}
        ``"nonlinear"`` also bounds what the design model leaves out of the full rigid body
        (:mod:`refgov.quadrotor.mismatch`), so the envelope holds on the nonlinear plant.
        ``"rotorpy"``: that, for RotorPy's vehicle as refgov's wrapper builds it: the tilt loop
        (``inner_loop`` defaults to ``"tilt"``) sampled at ``inner_rate_hz`` (default 1000, the
        wrapper's 1 ms controller) with the vehicle's ``tau_m`` as lagged rotor *speeds*
        (:func:`refgov.quadrotor.motor_lag.rotor_speed_terms`). Its own aerodynamics are off in
        the wrapper, which adds the paper's drag: the rigid body is the paper's.
        ``"crazyflow"``: the rigid body and crazyflow's ``cf2x_L250`` (its asymmetric rotor law
        against the vehicle's ``tau_m`` as a thrust lag, its yaw-torque curve, gyroscopic terms
        and body ``z`` drag: :mod:`refgov.quadrotor.crazyflow_rotors`), the tilt loop sampled at
        ``inner_rate_hz`` (default 500, crazyflow's step, at which our loop runs on it).
    rate_max_deg_s : float
        Body-rate limit ``|p|, |q| <= rate_max`` the robust sets also keep, deg/s (default 220,
        an autopilot's usual limit). It bounds how fast the angles can move between samples
        and is part of the region where the mismatch bounds hold.
    intersample_points : int
        Instants per sample period at which every constraint is imposed (at least 1: the sample
        itself); the margin between them shrinks like ``1 / intersample_points``.
    coning_max : float or None
        Only with ``model_mismatch = "nonlinear"``: a limit ``|q phi| <= coning_max`` (rad^2/s)
        the sets keep as extra quadratic rows. The product of pitch rate and roll drives the
        yaw of the rigid body (its Euler kinematics), which the design model does not have;
        bounding it bounds the yaw the plant's yaw loop lets through, and with it the mismatch.
        Default None: no rows, the bound is ``rate_max sin(phi_max)``. A circle of tilt
        amplitude ``a`` flown at ``Omega`` has ``|q phi|`` up to about ``a^2 Omega``.
    inner_loop : {"paper", "tilt"}
        Only with ``model_mismatch = "nonlinear"``: the rigid body's attitude loop the design is
        for. ``"paper"`` (default): the paper's torques on Euler pitch/roll and body rates
        (:mod:`refgov.quadrotor.mismatch`). ``"tilt"``: the heading-independent tilt loop
        (:mod:`refgov.quadrotor.tilt_loop`; bounds :mod:`refgov.quadrotor.tilt_mismatch`), whose
        yaw no longer rotates the thrust: the design that exists at the paper's 25 deg in 2 m/s
        of wind. The nonlinear plant then flies that loop.
    speed_max_mps : float or None
        Only with ``inner_loop = "tilt"``: rows ``|v_x|, |v_y| <= speed_max_mps`` (m/s) the sets
        keep. The mismatch grows with the speed (drag rotated by the yaw); bounding the speed
        bounds it where the governed flight is. Default None: no rows, the speed bound is what
        the dynamics allow.
    inner_rate_hz : float or None
        Only with ``inner_loop = "tilt"``: the design covers the loop sampled at this rate (Hz,
        ``Ts * rate`` a whole number) with its rotor commands held, as an autopilot runs it
        (:mod:`refgov.quadrotor.sampled_loop`); the nonlinear plant then flies it so. Default
        None: the continuous loop.
    wind : WindSpec or str or None
        The wind to design for, as flown (``"steps:2"``, ``"constant:2,0"``, ``"sine:1.5,4"``,
        ``"none"``; a spec string is parsed): ``wind_max`` is then its
        :attr:`~refgov.quadrotor.wind_spec.WindSpec.wind_max`. A ``wind_max`` given as well
        must equal that bound.

    Raises
    ------
    ConfigError
        On a negative, non-finite or malformed value (one sentence naming the key), a dryden
        ``wind`` (unbounded: design for a ``wind_max`` box and fly it clipped), or a
        ``wind_max`` that is not the bound of ``wind``.
    """

    wind_max: tuple[float, float] = None  # type: ignore[assignment]  # None: from wind, or (0, 0)
    model_mismatch: str = "none"
    rate_max_deg_s: float = _DEFAULT_RATE_MAX_DEG_S
    intersample_points: int = _DEFAULT_INTERSAMPLE_POINTS
    coning_max: float | None = None
    wind: WindSpec | None = None
    inner_loop: str = "paper"
    speed_max_mps: float | None = None
    inner_rate_hz: float | None = None

    def __post_init__(self) -> None:
        wind = self.wind
        if wind is not None:
            if not isinstance(wind, WindSpec):
                if not isinstance(wind, str):
                    raise ConfigError(f"'disturbance.wind' must be a wind spec string such as \"steps:2\", got {wind!r}.")
                wind = WindSpec.parse(wind)
            object.__setattr__(self, "wind", wind)
            derived = wind.wind_max
            if self.wind_max is not None and _wind_box(self.wind_max) != derived:
                raise ConfigError(
                    f"'disturbance.wind_max' = {list(_wind_box(self.wind_max))!r} is not the bound "
                    f"{list(derived)!r} m/s of 'disturbance.wind' = {wind.text!r}; give one of them."
                )
            object.__setattr__(self, "wind_max", derived)
        else:
            object.__setattr__(self, "wind_max", (0.0, 0.0) if self.wind_max is None else _wind_box(self.wind_max))
        object.__setattr__(self, "model_mismatch",
                           choose(MismatchModel, self.model_mismatch, "disturbance.model_mismatch").value)
        rate = _finite("rate_max_deg_s", self.rate_max_deg_s)
        if not rate > 0.0:
            raise ConfigError(f"'disturbance.rate_max_deg_s' must be positive, got {rate!r}.")
        object.__setattr__(self, "rate_max_deg_s", rate)
        points = self.intersample_points
        if isinstance(points, bool) or not isinstance(points, (int, np.integer)) or not 1 <= points <= 64:
            raise ConfigError(f"'disturbance.intersample_points' must be an integer in [1, 64], got {points!r}.")
        object.__setattr__(self, "intersample_points", int(points))
        if self.coning_max is not None:
            coning = _finite("coning_max", self.coning_max)
            if not coning > 0.0:
                raise ConfigError(f"'disturbance.coning_max' must be positive, got {coning!r}.")
            object.__setattr__(self, "coning_max", coning)
        loop = choose(InnerLoopLaw, self.inner_loop, "disturbance.inner_loop").value
        if self.model_mismatch in ("rotorpy", "crazyflow"):
            if loop == "paper":  # the default: their guarantees are the tilt loop's
                loop = "tilt"
            if self.inner_rate_hz is None:  # RotorPy's wrapper's controller every 1 ms, crazyflow's step 2 ms
                object.__setattr__(self, "inner_rate_hz", ROTORPY_INNER_RATE_HZ if self.model_mismatch == "rotorpy"
                                   else CRAZYFLOW_INNER_RATE_HZ)
        object.__setattr__(self, "inner_loop", loop)
        if loop != "paper" and self.model_mismatch == "none":
            raise ConfigError(
                f"'disturbance.inner_loop' = {loop!r} needs model_mismatch = \"nonlinear\" (the inner "
                "loop matters only when the design covers the rigid body).")
        if loop == "tilt" and self.coning_max is not None:
            raise ConfigError("'disturbance.coning_max' is for the paper's inner loop; the tilt loop "
                              "has no coning term to bound (leave it out).")
        if self.speed_max_mps is not None:
            if loop != "tilt":
                raise ConfigError("'disturbance.speed_max_mps' needs inner_loop = \"tilt\".")
            speed = _finite("speed_max_mps", self.speed_max_mps)
            if not speed > 0.0:
                raise ConfigError(f"'disturbance.speed_max_mps' must be positive, got {speed!r}.")
            object.__setattr__(self, "speed_max_mps", speed)
        if self.inner_rate_hz is not None:
            if loop != "tilt":
                raise ConfigError("'disturbance.inner_rate_hz' needs inner_loop = \"tilt\" (the paper "
                                  "loop's designs are for its continuous form).")
            rate_hz = _finite("inner_rate_hz", self.inner_rate_hz)
            if not rate_hz > 0.0:
                raise ConfigError(f"'disturbance.inner_rate_hz' must be positive, got {rate_hz!r}.")
            object.__setattr__(self, "inner_rate_hz", rate_hz)

    @classmethod
    def for_wind(cls, wind: WindSpec | str | Any, **options: Any) -> DisturbanceSpec:
        """The design for a wind as it is flown.

        Parameters
        ----------
        wind : WindSpec or str or Wind
            A spec (or spec string), or a flown :class:`refgov.flight.wind.Wind`: an unclipped
            one gives ``wind=wind.spec``, a clipped one the box ``wind_max = wind.wind_max``
            (its clip within the spec's bound; a clipped dryden wind is designed for its clip).
        **options
            The other fields (``model_mismatch``, ``rate_max_deg_s``, ...).

        Returns
        -------
        DisturbanceSpec

        Raises
        ------
        ConfigError
            As the constructor does (e.g. an unclipped dryden wind).
        """
        spec = getattr(wind, "spec", None)
        if isinstance(spec, WindSpec):  # a flown wind
            if getattr(wind, "clip", None) is not None:
                return cls(wind_max=wind.wind_max, **options)
            wind = spec
        return cls(wind=wind, **options)

    @property
    def is_none(self) -> bool:
        """Whether nothing is protected against (the nominal design)."""
        return self.wind_max == (0.0, 0.0) and self.model_mismatch == "none"

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> DisturbanceSpec:
        """Validate a ``[disturbance]`` table (unknown keys are errors).

        Parameters
        ----------
        data : Mapping
            The table: ``wind`` (a spec string) or ``wind_max`` (``[wx, wy]``), not both, and
            the other fields of the class.

        Returns
        -------
        DisturbanceSpec
        """
        if not isinstance(data, Mapping):
            raise ConfigError("[disturbance] must be a table.")
        known = {f.name for f in dataclasses.fields(cls)}
        reject_unknown_keys(data, known, "[disturbance] key(s)", list_known=sorted(known))
        if "wind" in data and "wind_max" in data:
            raise ConfigError(
                "[disturbance] takes 'wind' (a wind spec such as \"steps:2\") or 'wind_max' "
                f"([wx, wy] m/s), not both; got wind = {data['wind']!r} and wind_max = {data['wind_max']!r}."
            )
        return cls(**dict(data))

    def to_dict(self) -> dict[str, Any]:
        """Plain values (JSON/TOML friendly); ``from_mapping(to_dict())`` is exact."""
        wind: dict[str, Any] = {"wind_max": list(self.wind_max)} if self.wind is None else {"wind": self.wind.text}
        out = {**wind, "model_mismatch": self.model_mismatch,
               "rate_max_deg_s": self.rate_max_deg_s, "intersample_points": self.intersample_points}
        if self.coning_max is not None:  # TOML has no null: the key is left out
            out["coning_max"] = self.coning_max
        if self.inner_loop != "paper":  # left out at its default: old fingerprints stay valid
            out["inner_loop"] = self.inner_loop
        if self.speed_max_mps is not None:
            out["speed_max_mps"] = self.speed_max_mps
        if self.inner_rate_hz is not None:
            out["inner_rate_hz"] = self.inner_rate_hz
        return out

    def fingerprint(self) -> str:
        """sha256 of the canonical table (for cache keys)."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()

    def describe(self) -> str:
        """One phrase for messages, e.g. ``wind_max = [2, 2] m/s, model_mismatch = nonlinear``."""
        text = f"wind_max = [{self.wind_max[0]:g}, {self.wind_max[1]:g}] m/s"
        if self.wind is not None:
            text += f" (wind {self.wind.text})"
        if self.model_mismatch != "none":
            text += (f", model_mismatch = {self.model_mismatch}, rate_max_deg_s = "
                     f"{self.rate_max_deg_s:g}")
            if self.inner_loop != "paper":
                text += f", inner_loop = {self.inner_loop}"
            if self.speed_max_mps is not None:
                text += f", speed_max_mps = {self.speed_max_mps:g}"
            if self.inner_rate_hz is not None:
                text += f", inner_rate_hz = {self.inner_rate_hz:g}"
        return text

    @property
    def rate_max(self) -> float:
        """The body-rate limit, rad/s."""
        return math.radians(self.rate_max_deg_s)
