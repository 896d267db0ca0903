"""Physical, aerodynamic and controller parameters of the quadrotor (paper Sec. II and IV).

:class:`QuadrotorParameters` is a frozen, validated dataclass: an instance that exists is a
consistent configuration (positive masses and inertias, Hurwitz gains, a rotor able to hover, ...).
Every bad value raises :class:`refgov.base.errors.ConfigError` with one sentence naming the field.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from refgov.core import reproducible
from refgov.base.constants import GRAVITY
from refgov.base.errors import ConfigError
from refgov.base.options import Layout, ReferenceDecay, values
from refgov.base.validate import finite_number, reject_unknown_keys
from refgov.io.inputs import read_toml

__all__ = ["QuadrotorParameters", "LAYOUTS", "REFERENCE_DECAYS"]

#: Rotor layouts understood by :func:`refgov.quadrotor.thrust.mixing_matrix`.
LAYOUTS: tuple[str, ...] = values(Layout)
#: Readings of the reference dynamics, Eq. (36).
REFERENCE_DECAYS: tuple[str, ...] = values(ReferenceDecay)

Matrix3 = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]
_ZERO3: Matrix3 = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

_SCALAR_FIELDS: tuple[str, ...] = (
    "d_x", "d_y", "k_p", "k1", "k2", "k3", "Ts", "beta", "T_max", "theta_max", "phi_max",
    "m", "J_xx", "J_yy", "J_zz", "l", "rho", "g", "thrust_margin", "angle_margin_deg",
)  # fmt: skip
#: The design-margin fields (left out of :meth:`QuadrotorParameters.fingerprint` while they are 0,
#: so that every fingerprint and cached set from before they existed stays valid).
_MARGIN_FIELDS: tuple[str, ...] = ("thrust_margin", "angle_margin_deg")
_MATRIX_FIELDS: tuple[str, ...] = ("A_aero", "B_aero")
#: The limits that may be given in rad or, with the suffix ``_deg``, in deg (TOML, mappings and
#: :meth:`QuadrotorParameters.replace` alike).
_ANGLE_LIMITS: tuple[str, ...] = ("theta_max", "phi_max", "tilt_max")
#: Optional fields, left out of :meth:`QuadrotorParameters.to_dict` (and so of the fingerprint)
#: while they are None: every configuration, fingerprint and cached set from before they existed
#: stays valid.
_OPTIONAL_FIELDS: tuple[str, ...] = ("tilt_max", "tau_m")
_STRING_FIELDS: dict[str, tuple[str, ...]] = {"layout": LAYOUTS, "reference_decay": REFERENCE_DECAYS}


def _as_float(name: str, value: Any) -> float:
    """Return ``value`` as a finite float or raise a ConfigError naming ``name``."""
    return finite_number(f"Parameter '{name}'", value, show_type=True)


def _as_matrix3(name: str, value: Any) -> Matrix3:
    """Return ``value`` as a 3x3 tuple of tuples of finite floats or raise a ConfigError."""
    if isinstance(value, (str, bytes)):
        raise ConfigError(f"Parameter '{name}' must be a 3x3 array of numbers, got a string.")
    try:
        rows = [list(r) for r in value]
    except TypeError:
        raise ConfigError(f"Parameter '{name}' must be a 3x3 array of numbers, got {value!r}.") from None
    if len(rows) != 3 or any(len(r) != 3 for r in rows):
        raise ConfigError(f"Parameter '{name}' must be a 3x3 array of numbers (3 rows of 3).")
    return tuple(  # type: ignore[return-value]
        tuple(_as_float(f"{name}[{i}][{j}]", x) for j, x in enumerate(r)) for i, r in enumerate(rows)
    )


def _is_hurwitz_cubic(a2: float, a1: float, a0: float) -> bool:
    """Routh-Hurwitz test of ``s^3 + a2 s^2 + a1 s + a0``."""
    return a2 > 0.0 and a0 > 0.0 and a2 * a1 > a0


def _is_hurwitz_quartic(a3: float, a2: float, a1: float, a0: float) -> bool:
    """Routh-Hurwitz test of ``s^4 + a3 s^3 + a2 s^2 + a1 s + a0``."""
    return (
        min(a3, a2, a1, a0) > 0.0
        and a3 * a2 > a1
        and a3 * a2 * a1 > a1 * a1 + a3 * a3 * a0
    )


#: Names a user may reach for, and the field each means (for "did you mean").
COMMON_NAMES: dict[str, str] = {
    "mass": "m", "arm": "l", "arm_length": "l", "thrust_max": "T_max", "tmax": "T_max",
    "pitch_max_deg": "theta_max_deg", "roll_max_deg": "phi_max_deg", "sample_time": "Ts",
    "ts": "Ts", "pitch_max": "theta_max", "roll_max": "phi_max", "tilt_deg": "tilt_max_deg",
}

#: The limits a TOML (and :meth:`QuadrotorParameters.replace`) may give in degrees.
DEGREE_KEYS: dict[str, str] = {f"{name}_deg": name for name in _ANGLE_LIMITS}


def _radians_of_limits(data: Mapping[str, Any]) -> dict[str, Any]:
    """``data`` with each angle limit given in deg (``<limit>_deg``) converted to rad."""
    out = dict(data)
    for name in _ANGLE_LIMITS:
        deg_key = f"{name}_deg"
        if deg_key in out:
            if name in out:
                raise ConfigError(f"Give either '{name}' (rad) or '{deg_key}' (deg), not both.")
            out[name] = math.radians(_as_float(deg_key, out.pop(deg_key)))
    return out


@dataclasses.dataclass(frozen=True)
class QuadrotorParameters:
    """Parameters of the simplified quadrotor model, its controllers and its envelope.

    Defaults are the table of docs/design.md section 2 (the paper's Sec. IV values, plus the mass,
    inertias and arm length that the paper omits).

    Parameters
    ----------
    d_x, d_y : float
        Mass-normalised rotor-drag coefficients, 1/s (Eqs. 4-5). Non-negative.
    A_aero : 3x3 array_like
        The paper's aerodynamic matrix ``A = [a_ij]`` (rotor drag and blade flapping on the
        rotation), N m s/m (torque per unit velocity). Stored as a tuple of tuples; see :attr:`A`.
    B_aero : 3x3 array_like
        The paper's matrix ``B = [b_ij]`` (rotational damping), N m s/rad. See :attr:`B`.
    k_p : float
        Position-loop gain of Eq. (14), 1/s. Positive.
    k1, k2, k3 : float
        Velocity-loop gains of Eq. (18), 1/s^3, 1/s^2, 1/s; ``s^3 + k3 s^2 + k2 s + k1`` must be
        Hurwitz, and so must the position-error polynomial after Eq. (27).
    Ts : float
        Sampling period of the governor (zero-order hold), s.
    beta : float
        Reference decay of Eq. (36): a per-sample factor in (0, 1) when ``reference_decay`` is
        ``"discrete"``, a rate in 1/s (> 0) when it is ``"continuous"``.
    T_max : float
        Largest thrust of one rotor, N. Must exceed the hover thrust ``m g / 4``.
    theta_max, phi_max : float
        Pitch and roll limits, rad, in (0, pi/2): ``|theta| <= theta_max``, ``|phi| <= phi_max``
        (a box in pitch/roll, whose corners tilt the thrust axis by
        ``acos(cos(theta_max) cos(phi_max))``, 34.8 deg for the default 25 deg each). Each keeps
        its own limit: a mapping that gives one of them alone, without ``tilt_max``, leaves the
        other at its value and says so in a warning.
    tilt_max : float or None
        Tilt limit, rad, in (0, pi/2), or None (default: no tilt limit beyond the box): the angle
        between the thrust axis and the vertical, ``acos(cos(theta) cos(phi))`` for ZYX Euler
        angles (PX4's ``MPC_TILTMAX_AIR``). The envelope is the intersection of the limits given;
        the design keeps the tilt by the rows of a polygon inscribed in the disc
        ``theta^2 + phi^2 <= tilt_max^2`` (:func:`refgov.quadrotor.thrust.tilt_constraint_rows`).
        TOML/mappings and :meth:`replace` may give any limit in deg instead: ``theta_max_deg``,
        ``phi_max_deg``, ``tilt_max_deg``.
    m : float
        Mass, kg.
    J_xx, J_yy, J_zz : float
        Diagonal inertia, kg m^2.
    l : float
        Arm length (rotor to centre), m.
    rho : float
        Torque-to-thrust ratio of a rotor (yaw torque per newton of thrust), m (Eq. 33).
    g : float
        Gravitational acceleration, m/s^2.
    layout : {"plus", "x"}
        Rotor layout of the mixing matrix (see :func:`refgov.quadrotor.thrust.mixing_matrix`).
    reference_decay : {"discrete", "continuous"}
        Reading of Eq. (36): ``v+ = beta v`` per sample, or ``v' = -beta v`` discretised exactly.
    thrust_margin : float
        Design margin on each rotor thrust, N (default 0): the sets are designed for
        ``thrust_margin <= T_i <= T_max - thrust_margin`` (see
        :func:`refgov.quadrotor.thrust.design_thrust_bounds`), buying robustness to model
        mismatch. Must leave the hover thrust strictly inside the tightened band. Reported
        violations are always measured against the true envelope ``[0, T_max]``.
    angle_margin_deg : float
        Design margin on pitch and roll, deg (default 0): the sets use
        ``|theta| <= theta_max - margin``, ``|phi| <= phi_max - margin`` (and the tilt
        ``tilt_max - margin``). Must be below every angle limit.
    tau_m : float or None
        Motor time constant, s, or None (default: ideal rotors, the thrust is the command). The
        rigid body (:class:`refgov.flight.plants.nonlinear.NonlinearPlant`) then lags each
        rotor's thrust, ``T' = (T_c - T) / tau_m``, and RotorPy lags each rotor's speed with it
        (its own model, ``omega' = (omega_c - omega) / tau_m``). The designs do not take it in:
        docs/robust-design.md says what a lag costs the guarantee.
    """

    d_x: float = 0.544
    d_y: float = 0.236
    A_aero: Matrix3 = _ZERO3
    B_aero: Matrix3 = _ZERO3
    k_p: float = 2.0
    k1: float = 467.0
    k2: float = 196.0
    k3: float = 24.0
    Ts: float = 0.01
    beta: float = 0.98
    T_max: float = 4.5
    theta_max: float = math.radians(25.0)
    phi_max: float = math.radians(25.0)
    tilt_max: float | None = None
    m: float = 0.61
    J_xx: float = 2.5e-3
    J_yy: float = 2.5e-3
    J_zz: float = 4.5e-3
    l: float = 0.14
    rho: float = 0.016
    g: float = GRAVITY
    layout: str = "plus"
    reference_decay: str = "discrete"
    thrust_margin: float = 0.0
    angle_margin_deg: float = 0.0
    tau_m: float | None = None

    # ------------------------------------------------------------------ validation
    def __post_init__(self) -> None:
        for name in _SCALAR_FIELDS:
            object.__setattr__(self, name, _as_float(name, getattr(self, name)))
        for name in _MATRIX_FIELDS:
            object.__setattr__(self, name, _as_matrix3(name, getattr(self, name)))
        for name, allowed in _STRING_FIELDS.items():
            value = getattr(self, name)
            if isinstance(value, (Layout, ReferenceDecay)):
                value = value.value  # stored as the plain string (fingerprints stay the same)
                object.__setattr__(self, name, value)
            if not isinstance(value, str) or value not in allowed:
                raise ConfigError(f"Parameter '{name}' must be one of {', '.join(allowed)}; got {value!r}.")
        for name in ("m", "J_xx", "J_yy", "J_zz", "l", "rho", "g", "Ts"):
            if getattr(self, name) <= 0.0:
                raise ConfigError(f"Parameter '{name}' must be positive, got {getattr(self, name)!r}.")
        for name in ("d_x", "d_y"):
            if getattr(self, name) < 0.0:
                raise ConfigError(f"Parameter '{name}' (rotor drag) must be non-negative, got {getattr(self, name)!r}.")
        if self.reference_decay == "discrete" and not 0.0 < self.beta < 1.0:
            raise ConfigError(f"Parameter 'beta' must lie in (0, 1) for the discrete reference decay, got {self.beta!r}.")
        if self.reference_decay == "continuous" and self.beta <= 0.0:
            raise ConfigError(f"Parameter 'beta' must be positive for the continuous reference decay, got {self.beta!r}.")
        if self.tilt_max is not None:
            object.__setattr__(self, "tilt_max", _as_float("tilt_max", self.tilt_max))
        if self.tau_m is not None:
            object.__setattr__(self, "tau_m", _as_float("tau_m", self.tau_m))
            if self.tau_m <= 0.0:
                raise ConfigError(f"Parameter 'tau_m' (motor time constant, s) must be positive, got {self.tau_m!r}.")
        for name in _ANGLE_LIMITS:
            value = getattr(self, name)
            if value is not None and not 0.0 < value < math.pi / 2:
                raise ConfigError(
                    f"Parameter '{name}' must lie in (0, 90) deg, got {math.degrees(value):.6g} deg."
                )
        if self.T_max <= self.hover_thrust:
            raise ConfigError(
                f"Parameter 'T_max' = {self.T_max:.6g} N must exceed the hover thrust m g / 4 = "
                f"{self.hover_thrust:.6g} N."
            )
        if self.thrust_margin < 0.0 or self.thrust_margin >= min(
            self.hover_thrust, self.T_max - self.hover_thrust
        ):
            raise ConfigError(
                f"Parameter 'thrust_margin' = {self.thrust_margin:.6g} N must lie in [0, "
                f"{min(self.hover_thrust, self.T_max - self.hover_thrust):.6g}) N, so that the hover "
                "thrust stays strictly inside the tightened band [margin, T_max - margin]."
            )
        angle_limit = math.degrees(min(v for v in (self.theta_max, self.phi_max, self.tilt_max)
                                       if v is not None))
        if self.angle_margin_deg < 0.0 or self.angle_margin_deg >= angle_limit:
            raise ConfigError(
                f"Parameter 'angle_margin_deg' = {self.angle_margin_deg:.6g} deg must lie in "
                f"[0, {angle_limit:.6g}) deg (below every angle limit)."
            )
        if not _is_hurwitz_cubic(self.k3, self.k2, self.k1):
            raise ConfigError(
                "Gains 'k1', 'k2', 'k3' do not make s^3 + k3 s^2 + k2 s + k1 Hurwitz "
                "(need k1 > 0, k3 > 0 and k2 k3 > k1)."
            )
        # Position-error polynomial after Eq. (27); it equals (s + k_p)(s^3 + k3 s^2 + k2 s + k1).
        kp, k1, k2, k3 = self.k_p, self.k1, self.k2, self.k3
        if not _is_hurwitz_quartic(k3 + kp, k2 + k3 * kp, k1 + k2 * kp, k1 * kp):
            raise ConfigError(
                f"Gain 'k_p' = {kp!r} makes the position-error polynomial after Eq. (27) non-Hurwitz "
                "(k_p must be positive)."
            )

    # ------------------------------------------------------------------ derived quantities
    @property
    def A(self) -> np.ndarray:
        """The aerodynamic matrix ``A = [a_ij]`` as a read-only (3, 3) array."""
        out = np.array(self.A_aero, dtype=float)
        out.flags.writeable = False
        return out

    @property
    def B(self) -> np.ndarray:
        """The damping matrix ``B = [b_ij]`` as a read-only (3, 3) array."""
        out = np.array(self.B_aero, dtype=float)
        out.flags.writeable = False
        return out

    @property
    def corner_tilt(self) -> float:
        """Tilt at the corners of the pitch/roll box, ``acos(cos(theta_max) cos(phi_max))``, rad:
        the largest tilt the box alone allows."""
        return math.acos(math.cos(self.theta_max) * math.cos(self.phi_max))

    @property
    def hover_thrust(self) -> float:
        """Thrust of one rotor in hover, ``m g / 4``, N."""
        return self.m * self.g / 4.0

    @property
    def decay_factor(self) -> float:
        """Per-sample factor of the fallback reference, ``v(k+1) = decay_factor * v(k)`` (Eq. 36)."""
        if self.reference_decay == "discrete":
            return self.beta
        return reproducible.exp(-self.beta * self.Ts)  # the same bits on every machine

    # ------------------------------------------------------------------ construction / export
    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> QuadrotorParameters:
        """Build parameters from a mapping of field names (missing fields take the defaults).

        Parameters
        ----------
        data : Mapping[str, Any]
            Field names of this class; ``theta_max_deg``, ``phi_max_deg`` and ``tilt_max_deg``
            (deg) may replace ``theta_max``, ``phi_max`` and ``tilt_max`` (rad).

        Returns
        -------
        QuadrotorParameters

        Raises
        ------
        ConfigError
            On unknown keys, on a limit given both in rad and deg, or on any invalid value.

        Warns
        -----
        UserWarning
            When the mapping limits pitch or roll alone (no ``tilt_max``): the other keeps its
            own limit, and the tilt may reach ``acos(cos(theta_max) cos(phi_max))``.
        """
        if not isinstance(data, Mapping):
            raise ConfigError(f"Quadrotor parameters must be a table/mapping, got {type(data).__name__}.")
        known = {f.name for f in dataclasses.fields(cls)}
        kwargs = _radians_of_limits(data)
        reject_unknown_keys(kwargs, known, "quadrotor parameter(s)", aliases=COMMON_NAMES)
        out = cls(**kwargs)
        given = [name for name in ("theta_max", "phi_max") if name in kwargs]
        if len(given) == 1 and out.tilt_max is None:
            other = "phi_max" if given[0] == "theta_max" else "theta_max"
            axis, other_axis = ("pitch", "roll") if given[0] == "theta_max" else ("roll", "pitch")
            key = given[0] if given[0] in data else f"{given[0]}_deg"
            warnings.warn(
                f"'{key}' limits {axis} only: {other_axis} keeps its own limit {other} = "
                f"{math.degrees(getattr(out, other)):.4g} deg, so the tilt may reach "
                f"{math.degrees(out.corner_tilt):.4g} deg; give '{other}_deg' too, or 'tilt_max_deg' "
                "for a limit on the tilt of the thrust axis.",
                UserWarning, stacklevel=2,
            )
        return out

    @classmethod
    def from_toml(cls, path: str | Path, *, table: str | None = None) -> QuadrotorParameters:
        """Read parameters from a TOML file.

        Parameters
        ----------
        path : str or Path
            The TOML file.
        table : str, optional
            Read the parameters from this top-level table (e.g. ``"quadrotor"``) instead of the
            document's top level. A missing table gives the defaults.

        Raises
        ------
        ConfigError
            If the file cannot be read, is not valid TOML (the parser's message is included),
            or holds unknown keys or invalid values.
        """
        doc = read_toml(path, "parameter file")
        if table is not None:
            doc = doc.get(table, {})
        return cls.from_mapping(doc)

    def to_dict(self) -> dict[str, Any]:
        """Return the parameters as plain Python floats, lists and strings (JSON/TOML friendly).

        Angles are in rad (keys ``theta_max``, ``phi_max``, ``tilt_max``); an optional field that
        is None (``tilt_max``) is left out. ``from_mapping(to_dict())`` is exact.
        """
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if value is None and f.name in _OPTIONAL_FIELDS:
                continue
            out[f.name] = [list(r) for r in value] if f.name in _MATRIX_FIELDS else value
        return out

    def to_toml(self) -> str:
        """Return a TOML document that :meth:`from_toml` reads back to an equal object."""
        lines = []
        for key, value in self.to_dict().items():
            if isinstance(value, str):
                lines.append(f'{key} = "{value}"')
            elif isinstance(value, list):
                rows = ", ".join("[" + ", ".join(repr(float(x)) for x in r) + "]" for r in value)
                lines.append(f"{key} = [{rows}]")
            else:
                lines.append(f"{key} = {float(value)!r}")
        return "\n".join(lines) + "\n"

    def replace(self, **changes: Any) -> QuadrotorParameters:
        """Return a copy with ``changes`` applied (validated again).

        Parameters
        ----------
        **changes
            Field names and their new values (the units of the fields); an angle limit may be
            given in deg as in :meth:`from_mapping` (``theta_max_deg``, ``phi_max_deg``,
            ``tilt_max_deg``).

        Raises
        ------
        ConfigError
            On an unknown field name, a limit given both in rad and deg, or an invalid value.
        """
        known = {f.name for f in dataclasses.fields(self)}
        changes = _radians_of_limits(changes)
        reject_unknown_keys(changes, known, "quadrotor parameter(s)", aliases=COMMON_NAMES)
        return dataclasses.replace(self, **changes)

    def fingerprint(self) -> str:
        """Return a stable sha256 hex digest of the canonical parameter dict (for cache keys).

        The design margins enter only when non-zero, so parameters without margins keep the
        fingerprint (and cached sets) they had before the margins existed.
        """
        data = self.to_dict()
        for name in _MARGIN_FIELDS:
            if data[name] == 0.0:
                del data[name]
        canonical = json.dumps(data, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canonical.encode("utf-8")).hexdigest()
