"""A PX4-style multicopter cascade as the governor's closed loop (docs/px4-cascade.md).

PX4's multicopter controller is a cascade (``PositionControl.cpp``, ``AttitudeControl.cpp``,
``RateControl.cpp``), per horizontal axis:

1. position P: ``v_sp = MPC_XY_P (r - x)``;
2. velocity PID to an acceleration setpoint, derivative on the measured acceleration:
   ``a_sp = P (v_sp - v) + xi_v - D v'``, ``xi_v += I (v_sp - v) dt`` (the ``MPC_XY_VEL_*_ACC``
   gains, m/s^2 per m/s, per m, per m/s^2);
3. the acceleration setpoint to a thrust vector: the tilt ``tan(tilt_sp) = |a_sp| / g``
   (limited to ``MPC_TILTMAX_AIR``), the collective holding the altitude;
4. attitude P (quaternion error; at small angles ``w_sp = MC_PITCH_P (theta_sp - theta)``);
5. rate PID with derivative on the measured rate, to a normalised torque:
   ``u = K (P (w_sp - w) + xi_w - D w')``, ``xi_w += K I (w_sp - w) dt`` (``MC_*RATE_*``);
6. the mixer: the normalised torque times the vehicle's torque authority
   (:func:`torque_authority`, PX4's normalisation of the allocation matrix), then rotor thrusts.

Linearised at hover, planar and at constant altitude as the paper's model (Eqs. 2-9 with
``A = B = 0``): ``v_x' = g theta - d_x v_x``, ``v_y' = -g phi - d_y v_y``, ``J q' = tau_2``,
``J p' = tau_1``. The position and velocity loops are sampled at ``Ts`` (PX4's position loop);
the attitude and rate loops are continuous inside a sample (they run at the inner rate, 250 Hz
and more). The reference input is the position setpoint.

**The design state.** A position setpoint governor is translation invariant: only the vehicle's
position relative to its setpoint matters. Per axis the design state is
``[e, v, xi_v, angle, rate, xi_w, Delta]`` with ``e = x - r(k-1)`` (the position relative to the
setpoint applied at the previous sample) and the reference coordinate ``Delta = r(k) - r(k-1)``,
the step of the setpoint, whose fallback is ``Delta+ = 0`` (decay 0: the setpoint is held). The
controller sees ``x - r(k) = e - Delta``; after one sample ``e+ = x(k+1) - r(k)``. So the
governor's update ``Delta = kappa (r_nom(k) - r(k-1))`` is the classic ``r(k) = r(k-1) +
kappa (r_nom - r(k-1))`` and kappa = 0 (hold the setpoint) is always admissible from an
admissible state. ``z = [X_lon, X_lat]``, 14 coordinates, references at 6 and 13.

**The constraints.** The rotor thrusts ``T = M_eff^-1 [m g (1 + theta^2/2 + phi^2/2), tau_1,
tau_2, 0]`` (the collective ``m g / (cos theta cos phi)`` to second order, as Eq. 34) are
quadratic in ``z``; linear rows keep pitch and roll, the tilt polygon, and every saturation of
PX4's cascade inactive, so the linear model stays exact: the setpoint tilt
(``|a_sp| / g <= tan(MPC_TILTMAX_AIR)``), the horizontal velocity setpoint
(``|v_sp| <= MPC_XY_VEL_MAX``, also at ``e`` alone, which bounds the set and is implied along
every governed flight), the rate setpoints (``MC_*RATE_MAX``) and the rate integrators
(``MC_*_INT_LIM``).
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from refgov.base.errors import ConfigError
from refgov.base.validate import did_you_mean
from refgov.core.systems import zoh_discretise
from refgov.io.params_file import read_params_file
from refgov.quadrotor.loop import ClosedLoop
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import (
    design_angle_bounds,
    design_tilt_bound,
    mixing_matrix,
    tilt_polygon,
    torque_bounds,
)

__all__ = [
    "CONTROLLER_KINDS",
    "PX4_DEFAULTS",
    "PX4_STATE_NAMES",
    "PX4_REFERENCE_INDEX",
    "Px4Gains",
    "AxisLoop",
    "axis_loops",
    "check_px4_loops",
    "controller_from_mapping",
    "px4_loop",
    "torque_authority",
]

#: The ``[controller] kind`` values.
CONTROLLER_KINDS: tuple[str, ...] = ("paper", "px4")

#: The parameters read, with PX4's defaults (``*_params.c`` / ``module.yaml`` of PX4-Autopilot),
#: in PX4's units: gains as PX4 documents them, MPC_TILTMAX_AIR and MC_*RATE_MAX in deg and deg/s,
#: MPC_THR_HOVER normalised (0..1), MPC_XY_VEL_MAX m/s, MC_*_INT_LIM normalised torque.
PX4_DEFAULTS: dict[str, float] = {
    "MPC_XY_P": 0.95, "MPC_XY_VEL_P_ACC": 1.8, "MPC_XY_VEL_I_ACC": 0.4, "MPC_XY_VEL_D_ACC": 0.2,
    "MPC_Z_P": 1.0, "MPC_Z_VEL_P_ACC": 4.0, "MPC_Z_VEL_I_ACC": 2.0, "MPC_Z_VEL_D_ACC": 0.0,
    "MC_ROLL_P": 6.5, "MC_PITCH_P": 6.5, "MC_YAW_P": 2.8,
    "MC_ROLLRATE_P": 0.15, "MC_ROLLRATE_I": 0.2, "MC_ROLLRATE_D": 0.003, "MC_ROLLRATE_K": 1.0,
    "MC_PITCHRATE_P": 0.15, "MC_PITCHRATE_I": 0.2, "MC_PITCHRATE_D": 0.003, "MC_PITCHRATE_K": 1.0,
    "MC_YAWRATE_P": 0.2, "MC_YAWRATE_I": 0.1, "MC_YAWRATE_D": 0.0, "MC_YAWRATE_K": 1.0,
    "MPC_THR_HOVER": 0.5, "MPC_TILTMAX_AIR": 45.0, "MPC_XY_VEL_MAX": 12.0,
    "MC_ROLLRATE_MAX": 220.0, "MC_PITCHRATE_MAX": 220.0, "MC_YAWRATE_MAX": 200.0,
    "MC_RR_INT_LIM": 0.3, "MC_PR_INT_LIM": 0.3, "MC_YR_INT_LIM": 0.3,
}  # fmt: skip
#: Names that must be positive (a zero would open the loop); the others may be 0.
_POSITIVE = ("MPC_XY_P", "MPC_XY_VEL_P_ACC", "MPC_Z_P", "MPC_Z_VEL_P_ACC", "MC_ROLL_P",
             "MC_PITCH_P", "MC_YAW_P", "MC_ROLLRATE_P", "MC_PITCHRATE_P", "MC_YAWRATE_P",
             "MC_ROLLRATE_K", "MC_PITCHRATE_K", "MC_YAWRATE_K", "MPC_XY_VEL_MAX",
             "MC_ROLLRATE_MAX", "MC_PITCHRATE_MAX", "MC_YAWRATE_MAX", "MC_RR_INT_LIM",
             "MC_PR_INT_LIM", "MC_YR_INT_LIM")

_AXIS = ("e", "v", "xi_v", "angle", "rate", "xi_w", "Delta")
#: Names of the design state ``z = [X_lon, X_lat]`` of the cascade.
PX4_STATE_NAMES: tuple[str, ...] = (
    "e_x", "v_x", "xi_vx", "theta", "q", "xi_q", "Delta_x",
    "e_y", "v_y", "xi_vy", "phi", "p", "xi_p", "Delta_y",
)
#: Positions of the setpoint steps ``Delta_x, Delta_y`` in the design state.
PX4_REFERENCE_INDEX: tuple[int, int] = (6, 13)


@dataclass(frozen=True)
class Px4Gains:
    """The cascade's parameters, in PX4's names and units.

    Attributes
    ----------
    values : dict of str to float
        Every name of :data:`PX4_DEFAULTS`, from the file (or the table's overrides, or PX4's
        default when the file does not hold it).
    source : str
        The file read ("" for PX4's defaults alone).
    ignored : tuple of str
        The file's names this controller does not read.
    defaulted : tuple of str
        The names the file did not hold (PX4's defaults used).
    """

    values: Mapping[str, float] = field(default_factory=lambda: dict(PX4_DEFAULTS))
    source: str = ""
    ignored: tuple[str, ...] = ()
    defaulted: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        merged = dict(PX4_DEFAULTS)
        merged.update({k: float(v) for k, v in self.values.items()})
        where = f" ({self.source})" if self.source else ""
        for name, value in merged.items():
            if not math.isfinite(value):
                raise ConfigError(f"PX4 parameter {name} = {value!r}{where} is not finite.")
            if value < 0.0 or (name in _POSITIVE and value == 0.0):
                need = "positive" if name in _POSITIVE else "non-negative"
                raise ConfigError(f"PX4 parameter {name} = {value:g}{where} must be {need}.")
        tilt = merged["MPC_TILTMAX_AIR"]
        if not 0.0 < tilt < 90.0:
            raise ConfigError(f"PX4 parameter MPC_TILTMAX_AIR = {tilt:g} deg{where} must lie in (0, 90) deg.")
        hover = merged["MPC_THR_HOVER"]
        if not 0.0 < hover < 1.0:
            raise ConfigError(f"PX4 parameter MPC_THR_HOVER = {hover:g}{where} must lie in (0, 1) "
                              "(normalised thrust).")
        object.__setattr__(self, "values", merged)

    def __getitem__(self, name: str) -> float:
        return self.values[name]

    @property
    def tilt_max(self) -> float:
        """``MPC_TILTMAX_AIR`` in rad."""
        return math.radians(self["MPC_TILTMAX_AIR"])

    def fingerprint(self) -> str:
        """A digest of the values (what the sets depend on), for cache keys and files."""
        text = json.dumps({k: repr(v) for k, v in sorted(self.values.items())}, sort_keys=True)
        return hashlib.sha256(f"px4|{text}".encode()).hexdigest()

    def report(self) -> str:
        """One line: what was read, what was ignored, what took PX4's default."""
        parts = [f"PX4 cascade: {len(PX4_DEFAULTS) - len(self.defaulted)} parameters read"
                 + (f" from {self.source}" if self.source else "")]
        if self.ignored:
            shown = ", ".join(self.ignored[:6]) + (", ..." if len(self.ignored) > 6 else "")
            parts.append(f"{len(self.ignored)} ignored ({shown})")
        if self.defaulted:
            parts.append(f"PX4 defaults for {', '.join(self.defaulted)}")
        return "; ".join(parts)


def controller_from_mapping(data: Any, base_dir: str | Path | None = None) -> Px4Gains | None:
    """Validate a config's ``[controller]`` table: None for ``kind = "paper"``.

    ``kind = "px4"`` reads ``params = "FILE"`` (a QGroundControl ``.params`` file, relative to
    ``base_dir``) and takes any PX4 name of :data:`PX4_DEFAULTS` given in the table itself as an
    override of the file's value (``MPC_TILTMAX_AIR = 25.0``).

    Parameters
    ----------
    data : Mapping
        The table.
    base_dir : str or Path, optional
        The folder relative file names are taken from (the config file's).

    Returns
    -------
    Px4Gains or None

    Raises
    ------
    ConfigError
        On an unknown kind or key, a missing or unreadable params file, or a value
        :class:`Px4Gains` refuses.
    """
    if not isinstance(data, Mapping):
        raise ConfigError("[controller] must be a table")
    kind = data.get("kind", "paper")
    if kind not in CONTROLLER_KINDS:
        hint = did_you_mean(kind, CONTROLLER_KINDS) if isinstance(kind, str) else ""
        raise ConfigError(f"unknown controller kind {kind!r} in [controller] (the kinds are "
                          f"{', '.join(CONTROLLER_KINDS)}){hint or '.'}")
    if kind == "paper":
        extra = sorted(set(data) - {"kind"})
        if extra:
            raise ConfigError(f"[controller] kind = 'paper' takes no other key, got {', '.join(extra)}.")
        return None
    overrides: dict[str, float] = {}
    for key, value in data.items():
        if key in ("kind", "params"):
            continue
        if key not in PX4_DEFAULTS:
            hint = did_you_mean(key, tuple(PX4_DEFAULTS) + ("params",))
            raise ConfigError(f"unknown key {key!r} in [controller] (kind, params, or a PX4 "
                              f"parameter this controller reads){hint or '.'}")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"[controller] {key} must be a number, got {value!r}.")
        overrides[key] = float(value)
    values: dict[str, float] = {}
    source, ignored = "", ()
    if "params" in data:
        name = data["params"]
        if not isinstance(name, str) or not name:
            raise ConfigError(f"[controller] params must be a file name, got {name!r}.")
        path = Path(name)
        if not path.is_absolute() and base_dir is not None:
            path = Path(base_dir) / path
        read = read_params_file(path)
        values = {k: v for k, v in read.values.items() if k in PX4_DEFAULTS}
        ignored = tuple(k for k in read.values if k not in PX4_DEFAULTS)
        source = str(path)
    elif not overrides:
        raise ConfigError("[controller] kind = 'px4' needs params = \"FILE\" (a QGroundControl "
                          ".params file; examples/px4-defaults.params holds PX4's defaults).")
    defaulted = tuple(k for k in PX4_DEFAULTS if k not in values and k not in overrides)
    values.update(overrides)
    return Px4Gains(values, source, ignored, defaulted if source else ())


def torque_authority(params: QuadrotorParameters) -> np.ndarray:
    """Torque per unit of PX4's normalised roll, pitch and yaw torque, N m.

    PX4's allocator (``ControlAllocationPseudoInverse``) inverts the effectiveness matrix (rotor
    thrust ``T_max`` per unit output, :func:`refgov.quadrotor.thrust.mixing_matrix`) and divides
    the roll and pitch columns by ``sqrt(max(|c_roll|^2, |c_pitch|^2) / (n / 2))``, the yaw column by
    its largest entry; a normalised torque ``u`` is then the torque ``u`` times the inverse of
    that scale. For a '+' or 'x' quadrotor the roll and pitch authority is ``2 l T_max``.

    Parameters
    ----------
    params : QuadrotorParameters

    Returns
    -------
    ndarray, shape (3,)
        Roll, pitch, yaw authority, N m.
    """
    mix = np.linalg.inv(params.T_max * mixing_matrix(params))  # columns: thrust, roll, pitch, yaw
    n = mix.shape[0]
    rp = math.sqrt(max(float(mix[:, 1] @ mix[:, 1]), float(mix[:, 2] @ mix[:, 2])) / (n / 2.0))
    yaw = float(np.max(mix[:, 3]))
    return np.array([1.0 / rp, 1.0 / rp, 1.0 / yaw])


@dataclass(frozen=True)
class AxisLoop:
    """One horizontal axis of the linearised cascade.

    Attributes
    ----------
    name : str
        ``"x (pitch)"`` or ``"y (roll)"``.
    sign : float
        ``+1`` (``v_x' = g theta``) or ``-1`` (``v_y' = -g phi``).
    drag : float
        ``d_x`` or ``d_y``, 1/s.
    inner : ndarray, shape (5, 5)
    inner_input : ndarray, shape (5, 1)
        The continuous attitude-and-rate loop over ``[x - r, v, angle, rate, xi_w]`` with the
        angle setpoint held: ``w' = inner w + inner_input angle_sp``.
    torque : ndarray, shape (6,)
        The torque ``J rate'`` at the sample over ``[e_c, v, xi_v, angle, rate, xi_w]``
        (``e_c = x - r``), N m.
    angle_sp : ndarray, shape (6,)
        The angle setpoint ``sign a_sp / g`` over the same.
    rate_sp : ndarray, shape (6,)
        The rate setpoint over the same.
    """

    name: str
    sign: float
    drag: float
    inner: np.ndarray
    inner_input: np.ndarray
    torque: np.ndarray
    angle_sp: np.ndarray
    rate_sp: np.ndarray


def axis_loops(params: QuadrotorParameters, gains: Px4Gains) -> tuple[AxisLoop, AxisLoop]:
    """The two horizontal axes of the cascade, linearised at hover (module docstring).

    Parameters
    ----------
    params : QuadrotorParameters
    gains : Px4Gains

    Returns
    -------
    lon, lat : AxisLoop
    """
    tau = torque_authority(params)
    g = params.g
    out = []
    for name, sign, drag, J, auth, prefix, att in (
        ("x (pitch)", 1.0, params.d_x, params.J_yy, tau[1], "MC_PITCHRATE", "MC_PITCH_P"),
        ("y (roll)", -1.0, params.d_y, params.J_xx, tau[0], "MC_ROLLRATE", "MC_ROLL_P"),
    ):
        K = gains[f"{prefix}_K"]
        P, I, D = K * gains[f"{prefix}_P"], K * gains[f"{prefix}_I"], K * gains[f"{prefix}_D"]
        ka = gains[att]
        # Derivative on the measured rate: J w' = auth (P e_w + xi - D w') has w' on both sides;
        # solved, w' = c (P e_w + xi) with c = auth / (J + auth D).
        c = auth / (J + auth * D)
        # w = [x - r, v, angle, rate, xi_w]; e_w = ka (angle_sp - angle) - rate.
        F = np.zeros((5, 5))
        Gin = np.zeros((5, 1))
        F[0, 1] = 1.0
        F[1, 1], F[1, 2] = -drag, sign * g
        F[2, 3] = 1.0
        F[3, 2], F[3, 3], F[3, 4] = -c * P * ka, -c * P, c
        Gin[3, 0] = c * P * ka
        F[4, 2], F[4, 3] = -I * ka, -I
        Gin[4, 0] = I * ka
        kp, vp, vd = gains["MPC_XY_P"], gains["MPC_XY_VEL_P_ACC"], gains["MPC_XY_VEL_D_ACC"]
        # a_sp over [e_c, v, xi_v, angle, rate, xi_w]: P (-kp e_c - v) + xi_v - D (sign g angle - drag v)
        a_sp = np.array([-vp * kp, -vp + vd * drag, 1.0, -vd * sign * g, 0.0, 0.0])
        angle_sp = sign * a_sp / g
        rate_sp = ka * (angle_sp - np.eye(6)[3])
        e_w = rate_sp - np.eye(6)[4]
        torque = J * c * (P * e_w + np.eye(6)[5])
        out.append(AxisLoop(name, sign, drag, F, Gin, torque, angle_sp, rate_sp))
    return out[0], out[1]


def _axis_design(loop: AxisLoop, gains: Px4Gains, Ts: float) -> np.ndarray:
    """The sampled axis ``[e, v, xi_v, angle, rate, xi_w, Delta] -> next`` (7, 7)."""
    Phi, Gam = zoh_discretise(loop.inner, loop.inner_input, Ts)
    # At the sample: the controller's state c = [e - Delta, v, xi_v, angle, rate, xi_w].
    C = np.zeros((6, 7))
    C[:, :6] = np.eye(6)
    C[0, 6] = -1.0
    kp, vi = gains["MPC_XY_P"], gains["MPC_XY_VEL_I_ACC"]
    A = np.zeros((7, 7))
    inner_of_c = np.zeros((5, 6))  # w(0) = [e_c, v, angle, rate, xi_w]
    inner_of_c[0, 0] = inner_of_c[1, 1] = inner_of_c[2, 3] = inner_of_c[3, 4] = inner_of_c[4, 5] = 1.0
    w_next = Phi @ inner_of_c @ C + Gam @ (loop.angle_sp @ C)[None, :]
    A[[0, 1, 3, 4, 5], :] = w_next  # e+ = x(k+1) - r(k): the new previous setpoint is r(k)
    # xi_v+ = xi_v + I Ts (v_sp - v), v_sp = -kp e_c (PX4's forward-Euler integrator)
    A[2] = C[2] + vi * Ts * (-kp * C[0] - C[1])
    return A  # row 6 (Delta+) stays 0: the setpoint is held


def _spectral_radius(M: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def check_px4_loops(params: QuadrotorParameters, gains: Px4Gains) -> None:
    """Refuse gains that leave a loop of the linearised cascade unstable.

    Innermost first, each loop over one sample ``Ts`` with the loops outside it open: the rate
    loops (roll, pitch, yaw), the attitude loops, the horizontal velocity and position loops
    (sampled at ``Ts``), the altitude velocity and position loops.

    Parameters
    ----------
    params : QuadrotorParameters
    gains : Px4Gains

    Raises
    ------
    ConfigError
        Naming the first unstable loop, its parameters and its spectral radius over ``Ts``.
    """
    Ts = params.Ts
    tau = torque_authority(params)

    def refuse(what: str, names: str, radius: float) -> None:
        raise ConfigError(f"the linearised {what} loop ({names}) is unstable: spectral radius "
                          f"{radius:.6g} >= 1 over Ts = {Ts:g} s.")

    inertia = {"ROLL": params.J_xx, "PITCH": params.J_yy, "YAW": params.J_zz}
    auth = {"ROLL": tau[0], "PITCH": tau[1], "YAW": tau[2]}
    for stage in ("rate", "attitude"):
        for axis in ("ROLL", "PITCH", "YAW"):
            K = gains[f"MC_{axis}RATE_K"]
            P, I, D = (K * gains[f"MC_{axis}RATE_{x}"] for x in "PID")
            c = auth[axis] / (inertia[axis] + auth[axis] * D)
            ka = gains[f"MC_{axis}_P"] if stage == "attitude" else 0.0
            # [angle, rate, xi]: rate' = c (P e + xi), xi' = I e, e = -ka angle - rate
            F = np.array([[0.0, 1.0, 0.0], [-c * P * ka, -c * P, c], [-I * ka, -I, 0.0]])
            M = F[1:, 1:] if stage == "rate" else F
            radius = _spectral_radius(zoh_discretise(M, np.zeros((M.shape[0], 1)), Ts)[0])
            if radius >= 1.0:
                names = f"MC_{axis}RATE_*" if stage == "rate" else f"MC_{axis}_P with MC_{axis}RATE_*"
                refuse(f"{axis.lower()} {stage}", names, radius)
    lon, lat = axis_loops(params, gains)
    for loop in (lon, lat):
        A = _axis_design(loop, gains, Ts)
        # the velocity loop alone: no position error (rows and columns of e and Delta dropped)
        vel = A[1:6, 1:6]
        for what, names, M in (("velocity", "MPC_XY_VEL_*_ACC", vel), ("position", "MPC_XY_P", A[:6, :6])):
            radius = _spectral_radius(M)
            if radius >= 1.0:
                refuse(f"{loop.name} {what}", names, radius)
    # Altitude: z'' = a_z (the collective holds it; the same PID, sampled): [e_z, v_z, xi_z].
    kp, vp, vi, vd = (gains[f"MPC_Z_{n}"] for n in ("P", "VEL_P_ACC", "VEL_I_ACC", "VEL_D_ACC"))
    for what, names, use_p in (("altitude velocity", "MPC_Z_VEL_*_ACC", 0.0), ("altitude", "MPC_Z_P", 1.0)):
        # a = (vp (-kp e - v) + xi) / (1 + vd) (derivative on the measured a), held over Ts
        a = np.array([-vp * kp * use_p, -vp, 1.0]) / (1.0 + vd)
        M = np.array([[1.0, Ts, 0.0], [0.0, 1.0, 0.0], [-vi * Ts * kp * use_p, -vi * Ts, 1.0]])
        M[0] += 0.5 * Ts * Ts * a
        M[1] += Ts * a
        if use_p == 0.0:
            M = M[1:, 1:]
        radius = _spectral_radius(M)
        if radius >= 1.0:
            refuse(what, names, radius)


def _polygon_rows(radius: float, n: int, i: np.ndarray, j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The inscribed 16-gon of :func:`refgov.quadrotor.thrust.tilt_polygon` over ``(i @ z, j @ z)``."""
    normals, offsets, _ = tilt_polygon(radius)
    H = normals[:, :1] * i[None, :] + normals[:, 1:] * j[None, :]
    assert H.shape[1] == n
    return H, offsets


def px4_loop(params: QuadrotorParameters, gains: Px4Gains) -> ClosedLoop:
    """The cascade's closed loop for the design (module docstring).

    Parameters
    ----------
    params : QuadrotorParameters
        The vehicle (and ``Ts``, the position loop's and governor's period); ``A_aero`` and
        ``B_aero`` must be 0 (the linearisation at hover leaves them out).
    gains : Px4Gains

    Returns
    -------
    ClosedLoop
        ``z`` of 14 coordinates (:data:`PX4_STATE_NAMES`), references at 6 and 13, decay 0.

    Raises
    ------
    ConfigError
        If a loop is unstable (:func:`check_px4_loops`) or the aerodynamic matrices are not 0.
    """
    if any(v != 0.0 for row in params.A_aero + params.B_aero for v in row):
        raise ConfigError("the PX4 cascade design takes A_aero = B_aero = 0 (its linearisation "
                          "at hover keeps the rotor drag d_x, d_y only).")
    check_px4_loops(params, gains)
    lon, lat = axis_loops(params, gains)
    n = 14
    A = np.zeros((n, n))
    A[:7, :7] = _axis_design(lon, gains, params.Ts)
    A[7:, 7:] = _axis_design(lat, gains, params.Ts)

    def over_z(row6: np.ndarray, axis: int) -> np.ndarray:
        """A row over one axis's controller state [e_c, v, xi_v, angle, rate, xi_w] -> over z."""
        out = np.zeros(n)
        o = 7 * axis
        out[o:o + 6] = row6
        out[o + 6] = -row6[0]  # e_c = e - Delta
        return out

    unit = np.eye(n)
    theta, phi = unit[3], unit[10]
    tau2, tau1 = over_z(lon.torque, 0), over_z(lat.torque, 1)
    # Rotor thrusts: M_eff^-1 [m g (1 + theta^2/2 + phi^2/2), tau1, tau2, 0].
    exps = np.zeros((1 + n + 2, n), dtype=int)
    exps[1:1 + n] = np.eye(n, dtype=int)
    exps[1 + n, 3] = 2
    exps[2 + n, 10] = 2
    W = np.zeros((4, exps.shape[0]))
    W[0, 0] = params.m * params.g
    W[0, 1 + n] = W[0, 2 + n] = 0.5 * params.m * params.g
    W[1, 1:1 + n] = tau1
    W[2, 1:1 + n] = tau2
    coeffs = np.linalg.solve(mixing_matrix(params), W)

    rows: list[np.ndarray] = []
    rhs: list[np.ndarray] = []

    def pair(row: np.ndarray, bound: float) -> None:
        rows.append(np.vstack([row, -row]))
        rhs.append(np.array([bound, bound]))

    theta_lim, phi_lim = design_angle_bounds(params)
    pair(theta, theta_lim)
    pair(phi, phi_lim)
    tilt = design_tilt_bound(params)
    if tilt is not None:
        H, h = _polygon_rows(tilt, n, theta, phi)
        rows.append(H)
        rhs.append(h)
    # PX4's limitTilt: |a_sp| / g <= tan(MPC_TILTMAX_AIR), i.e. the setpoint angles in a disc.
    H, h = _polygon_rows(math.tan(gains.tilt_max), n, over_z(lon.angle_sp, 0), over_z(lat.angle_sp, 1))
    rows.append(H)
    rhs.append(h)
    # constrainXY: |v_sp| = MPC_XY_P |x - r| <= MPC_XY_VEL_MAX, at r(k) and at r(k-1).
    reach = gains["MPC_XY_VEL_MAX"] / gains["MPC_XY_P"]
    e_cx, e_cy = over_z(np.eye(6)[0], 0), over_z(np.eye(6)[0], 1)
    for i, j in ((e_cx, e_cy), (unit[0], unit[7])):
        # a square inscribed in the disc (sound, 4 rows): the reach is rarely what binds
        pair(i, reach / math.sqrt(2.0))
        pair(j, reach / math.sqrt(2.0))
    for loop, axis, prefix, lim in ((lon, 0, "MC_PITCHRATE_MAX", "MC_PR_INT_LIM"),
                                     (lat, 1, "MC_ROLLRATE_MAX", "MC_RR_INT_LIM")):
        pair(over_z(loop.rate_sp, axis), math.radians(gains[prefix]))
        pair(unit[7 * axis + 5], gains[lim])
    b1, b2 = torque_bounds(params)
    pair(tau1, b1)
    pair(tau2, b2)
    return ClosedLoop(
        name="px4", dynamics=A, reference_index=PX4_REFERENCE_INDEX, decay=(0.0, 0.0),
        thrust_coefficients=coeffs, thrust_exponents=exps, linear_H=np.vstack(rows),
        linear_h=np.concatenate(rhs), state_names=PX4_STATE_NAMES,
        fingerprint=gains.fingerprint(),
    )
