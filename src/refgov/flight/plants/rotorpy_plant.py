"""RotorPy as an independent plant (docs/design.md section 8; optional extra ``refgov[rotorpy]``).

RotorPy (PyPI ``rotorpy``) integrates its own multirotor model: quaternion attitude, first-order
motor dynamics (time constant ``tau_m``), rotor speeds clipped to ``[0, omega_max]``. We build a
'+' vehicle with rotor positions ``(0, l), (l, 0), (0, -l), (-l, 0)`` and spin directions
``+1, -1, +1, -1``, so that its allocation matrix ``f_to_TM`` is Eq. (33) (thrust coefficient
``k_eta`` from RotorPy's default Hummingbird parameters, yaw-moment coefficient
``k_m = rho k_eta``, ``omega_max = sqrt(T_max / k_eta)`` so each rotor saturates at
``[0, T_max]``), with our mass, inertia and arm. RotorPy's own drag is isotropic and grows with
rotor speed, so its drag parameters are zeroed and a subclass of ``Multirotor`` adds the paper's
``-m D v_body`` (``D = diag(d_x, d_y, 0)``) and ``-A v_body - B Omega`` to the body wrench.

Our inner loop (:class:`refgov.flight.plants.nonlinear.InnerLoop`: the paper's torques, altitude and yaw
loops) drives it through ``control_abstraction='cmd_ctbm'`` (collective thrust and body moments)
as a RotorPy controller (:class:`RefgovCtbmController`, ``update(t, state, flat)``); the vehicle
is stepped with ``vehicle.step(state, control, dt)``, the controller once per inner step ``dt``
(``inner_dt``, default 1 ms: measured, the paper's loop with its outputs held for 10 ms still
flies but tracks worse and violates more, see the report). The governor runs every ``Ts``.

RotorPy is imported lazily; ``rotorpy.wind.dryden_winds`` (which imports torch) is never
imported. No world is needed since we step the vehicle ourselves.

Native state (17,): ``[x(3), v(3), quaternion (x, y, z, w), body rates (3), rotor speeds (4)]``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from refgov.base.errors import ConfigError, RefgovError
from refgov.flight.plants.base import FlightRecord, PlantInterval, record_from_intervals
from refgov.flight.plants.nonlinear import InnerLoop
from refgov.flight.plants.quaternions import native_from_quaternion, quaternion_xyzw
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.tilt_loop import tilt_acceleration, tilt_design_state

__all__ = [
    "RotorPyPlant",
    "RefgovCtbmController",
    "rotorpy_quad_params",
    "make_rotorpy_vehicle",
    "DEFAULT_K_ETA",
    "DEFAULT_TAU_M",
]

#: RotorPy's default (Hummingbird) thrust coefficient, N/(rad/s)^2, and motor time constant, s.
DEFAULT_K_ETA: float = 5.57e-06
DEFAULT_TAU_M: float = 0.005

_INSTALL_HINT = "The 'rotorpy' plant needs RotorPy: pip install refgov[rotorpy]"
_VEHICLE_CLASS: Any = None


def _multirotor_base() -> Any:
    try:
        from rotorpy.vehicles.multirotor import Multirotor
    except ImportError as exc:  # pragma: no cover - the test set-up installs the extra
        raise ConfigError(f"{_INSTALL_HINT} ({exc}).") from None
    return Multirotor


def _vehicle_class() -> Any:
    """The ``Multirotor`` subclass with the paper's anisotropic drag (built once, lazily)."""
    global _VEHICLE_CLASS
    if _VEHICLE_CLASS is None:
        Multirotor = _multirotor_base()

        class PaperDragMultirotor(Multirotor):  # type: ignore[misc, valid-type]
            """RotorPy multirotor plus ``-m D v_body`` and ``-A v_body - B Omega`` (paper Sec. II-A)."""

            def __init__(self, quad_params: dict, *args: Any, paper_D: np.ndarray, paper_A: np.ndarray,
                         paper_B: np.ndarray, **kwargs: Any) -> None:
                super().__init__(quad_params, *args, **kwargs)
                self.paper_D = np.asarray(paper_D, dtype=float)
                self.paper_A = np.asarray(paper_A, dtype=float)
                self.paper_B = np.asarray(paper_B, dtype=float)

            def compute_body_wrench(self, body_rates, rotor_speeds, body_airspeed_vector):  # type: ignore[no-untyped-def]
                F, M = super().compute_body_wrench(body_rates, rotor_speeds, body_airspeed_vector)
                F = F - self.mass * (self.paper_D @ body_airspeed_vector)
                M = M - self.paper_A @ body_airspeed_vector - self.paper_B @ body_rates
                return F, M

        _VEHICLE_CLASS = PaperDragMultirotor
    return _VEHICLE_CLASS


def rotorpy_quad_params(
    params: QuadrotorParameters, *, k_eta: float = DEFAULT_K_ETA, tau_m: float = DEFAULT_TAU_M
) -> dict[str, Any]:
    """RotorPy's ``quad_params`` for our '+' vehicle (module docstring), SI units."""
    if params.layout != "plus":
        raise ConfigError("The 'rotorpy' plant builds the paper's '+' vehicle; set layout = \"plus\".")
    for name, value in (("k_eta", k_eta), ("tau_m", tau_m)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ConfigError(f"'{name}' must be a positive number, got {value!r}.")
    l = params.l
    return {
        "mass": params.m, "Ixx": params.J_xx, "Iyy": params.J_yy, "Izz": params.J_zz,
        "Ixy": 0.0, "Iyz": 0.0, "Ixz": 0.0,
        "num_rotors": 4, "rotor_radius": 0.1,
        "rotor_pos": {"r1": np.array([0.0, l, 0.0]), "r2": np.array([l, 0.0, 0.0]),
                      "r3": np.array([0.0, -l, 0.0]), "r4": np.array([-l, 0.0, 0.0])},
        "rotor_directions": np.array([1, -1, 1, -1]),
        "rI": np.zeros(3),
        "c_Dx": 0.0, "c_Dy": 0.0, "c_Dz": 0.0,
        "k_eta": float(k_eta), "k_m": params.rho * float(k_eta),
        "k_d": 0.0, "k_z": 0.0, "k_h": 0.0, "k_flap": 0.0,
        "tau_m": float(tau_m), "rotor_speed_min": 0.0,
        "rotor_speed_max": math.sqrt(params.T_max / float(k_eta)), "motor_noise_std": 0.0,
    }  # fmt: skip


def make_rotorpy_vehicle(
    params: QuadrotorParameters,
    *,
    k_eta: float = DEFAULT_K_ETA,
    tau_m: float = DEFAULT_TAU_M,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    control_abstraction: str = "cmd_ctbm",
) -> Any:
    """The RotorPy vehicle (``cmd_ctbm``, or ``cmd_motor_speeds`` for a speed lead; paper drag
    added, its own aero off), ready to step."""
    cls = _vehicle_class()
    D = np.diag([params.d_x, params.d_y, 0.0])
    return cls(
        rotorpy_quad_params(params, k_eta=k_eta, tau_m=tau_m),
        control_abstraction=control_abstraction,
        aero=False,
        enable_ground=False,
        integrator_kwargs={"method": "RK45", "rtol": rtol, "atol": atol},
        paper_D=D, paper_A=params.A, paper_B=params.B,
    )


def _native12(state: dict[str, np.ndarray]) -> np.ndarray:
    """RotorPy state dict to ``[x, y, z, v_x, v_y, v_z, phi, theta, psi, p, q, r]`` (ZYX Euler)."""
    return native_from_quaternion(state["x"], state["v"], state["q"], state["w"])


def _engine(X12: np.ndarray) -> np.ndarray:
    return X12[[0, 1, 3, 7, 10, 4, 6, 9]]


class RefgovCtbmController:
    """Our inner loop as a RotorPy controller (``cmd_ctbm``): ``update(t, state, flat)``.

    The reference ``v`` it tracks is set by the plant at every governor sample (:attr:`v`).
    """

    def __init__(self, inner: InnerLoop, applied: Any = None, speed_command: Any = None) -> None:
        self.inner = inner
        self.v = np.zeros(2)
        self.applied = applied  # state -> the wrench its rotor speeds give (the tilt loop's leads)
        self.speed_command = speed_command  # (state, wrench) -> rotor speeds (the speed lead)

    def update(self, t: float, state: dict[str, np.ndarray], flat: Any = None) -> dict[str, Any]:
        """``{'cmd_thrust': m c (N), 'cmd_moment': [tau1, tau2, tau3] (N m)}`` at RotorPy ``state``,
        and with a speed lead ``'cmd_motor_speeds'`` (rad/s), what the vehicle is then given."""
        del t, flat
        W = self.inner.wrench(_native12(state), self.v, None if self.applied is None else self.applied(state))
        out = {"cmd_thrust": float(W[0]), "cmd_moment": W[1:].copy()}
        if self.speed_command is not None:
            out["cmd_motor_speeds"] = self.speed_command(state, W)
        return out


class RotorPyPlant:
    """RotorPy's multirotor flown by our inner loop, the governor every ``Ts`` (module docstring).

    Parameters
    ----------
    params : QuadrotorParameters
    inner_dt : float
        Step of the inner loop and of ``vehicle.step``, s; must divide ``Ts``. Default 1 ms.
    k_eta : float
        Thrust coefficient, N/(rad/s)^2; RotorPy's default (Hummingbird).
    tau_m : float, optional
        Motor time constant of the rotor-speed lag, s: the vehicle's ``tau_m`` when it has one
        (:class:`refgov.quadrotor.parameters.QuadrotorParameters`), else RotorPy's Hummingbird
        value ``DEFAULT_TAU_M`` (5 ms; its Crazyflie has 72 ms).
    rtol, atol : float
        Tolerances of RotorPy's ``solve_ivp`` call in each step.
    speed_lead : bool
        With the tilt loop and the vehicle's ``tau_m``: command the rotor *speeds*
        (``cmd_motor_speeds``) where the thrust curve's tangent at the measured speed reaches the
        thrust-lag command ``T*``, ``omega_c = (omega^2 + T* / k) / (2 omega)``, so that RotorPy's
        speed lag delivers the thrust lag the lagged design carries up to a bounded residual
        (:func:`refgov.quadrotor.motor_lag.rotor_speed_terms`; ``model_mismatch = "rotorpy"``).
        Default False: RotorPy converts the commanded thrusts itself (``cmd_ctbm``).
    wind : refgov.flight.wind.Wind or RotorPy wind profile, optional
        Horizontal wind: a :class:`refgov.flight.wind.Wind`, or any of RotorPy's own profiles
        (``NoWind``, ``ConstantWind``, ``SinusoidWind``, ``LadderWind``: an object with
        ``update(t, position)`` returning the world-frame wind). It is held for each inner
        step, as RotorPy's own simulator does, and RotorPy's body airspeed ``R^T (v - wind)``
        carries it into the drag.
    **inner_options
        ``thrust_law``, ``z_ref``, ``k_z``, ``k_vz``, ``k_psi``, ``k_r``, ``inner_loop`` of
        :class:`refgov.flight.plants.nonlinear.InnerLoop`.

    Attributes
    ----------
    name : str
        ``"rotorpy"``.
    vehicle
        The RotorPy ``Multirotor`` (subclass).
    last_interval : PlantInterval or None
        ``thrusts``: commanded rotor thrusts at the interval start (RotorPy's allocation
        ``TM_to_f`` of the commanded wrench, before saturation); ``applied``: the rotor thrusts of
        its motor states there, ``k_eta omega^2``; ``substeps``: the inner steps.
    """

    name = "rotorpy"

    def __init__(
        self,
        params: QuadrotorParameters,
        *,
        inner_dt: float = 1e-3,
        k_eta: float = DEFAULT_K_ETA,
        tau_m: float | None = None,
        rtol: float = 1e-8,
        atol: float = 1e-10,
        wind: Any = None,
        speed_lead: bool = False,
        **inner_options: Any,
    ) -> None:
        if isinstance(inner_dt, bool) or not isinstance(inner_dt, (int, float)) or not inner_dt > 0:
            raise ConfigError(f"'inner_dt' must be a positive number of seconds, got {inner_dt!r}.")
        n = params.Ts / float(inner_dt)
        if abs(n - round(n)) > 1e-9 or round(n) < 1:
            raise ConfigError(f"'inner_dt' = {inner_dt!r} s must divide Ts = {params.Ts} s.")
        self.params = params
        self.n_inner = int(round(n))
        self.inner_dt = params.Ts / self.n_inner
        self.inner = InnerLoop(params, **inner_options)
        if tau_m is None:
            tau_m = DEFAULT_TAU_M if params.tau_m is None else params.tau_m
        self.tau_m = float(tau_m)
        # With the vehicle's tau_m the tilt loop leads the motors from the wrench the rotor speeds
        # give; with speed_lead it also commands the speeds that make their lag a thrust lag.
        self._leads = self.inner.law == "tilt" and params.tau_m is not None
        if not isinstance(speed_lead, bool):
            raise ConfigError(f"'speed_lead' must be true or false, got {speed_lead!r}.")
        if speed_lead and not self._leads:
            raise ConfigError("'speed_lead' needs inner_loop = \"tilt\" and the vehicle's tau_m.")
        self.speed_lead = speed_lead
        self.vehicle = make_rotorpy_vehicle(params, k_eta=k_eta, tau_m=tau_m, rtol=rtol, atol=atol,
                                            control_abstraction="cmd_motor_speeds" if speed_lead else "cmd_ctbm")
        self.k_eta = float(k_eta)
        self.controller = RefgovCtbmController(self.inner, self.applied_wrench if self._leads else None,
                                               self.speed_command if speed_lead else None)
        if wind is not None and not (hasattr(wind, "velocity") or hasattr(wind, "update")):
            raise ConfigError(f"'wind' must be a refgov Wind or a RotorPy wind profile, got {wind!r}.")
        self.wind = wind
        self._max_wind = 0.0
        self.state: dict[str, np.ndarray] = {}
        self.time = 0.0
        self.last_interval: PlantInterval | None = None
        self._intervals: list[PlantInterval] = []

    def commanded_thrusts(self, control: dict[str, Any]) -> np.ndarray:
        """Rotor thrusts RotorPy's allocation gives the commanded wrench, before saturation, N;
        with a speed lead, the thrusts ``k omega_c |omega_c|`` of the commanded speeds."""
        if "cmd_motor_speeds" in control:
            w = np.asarray(control["cmd_motor_speeds"], dtype=float)
            return self.k_eta * w * np.abs(w)
        TM = np.concatenate(([control["cmd_thrust"]], control["cmd_moment"]))
        return self.vehicle.TM_to_f @ TM

    def speed_command(self, state: dict[str, np.ndarray], wrench: np.ndarray) -> np.ndarray:
        """The speed lead: ``omega_c = (omega^2 + T* / k) / (2 omega)`` per rotor, ``T*`` the
        rotor thrusts of the commanded ``wrench`` (the thrust-lag command), rad/s."""
        omega = np.asarray(state["rotor_speeds"], dtype=float)
        if np.any(omega <= 0.0):
            raise RefgovError("The rotorpy plant's speed lead needs spinning rotors (a rotor speed reached 0).")
        T_star = self.vehicle.TM_to_f @ np.asarray(wrench, dtype=float)
        return (omega * omega + T_star / self.k_eta) / (2.0 * omega)

    def native_state(self) -> np.ndarray:
        """Current native state (17,) ``[x, v, q (xyzw), w, rotor speeds]``."""
        st = self.state
        return np.concatenate([st["x"], st["v"], st["q"], st["w"], st["rotor_speeds"]]).astype(float)

    def reset(self, s0: np.ndarray) -> np.ndarray:
        """Start at engine state ``s0`` (8,), altitude ``z_ref``, yaw 0, rotors at hover speed."""
        s0 = np.asarray(s0, dtype=float)
        if s0.shape != (8,):
            raise ConfigError(f"'s0' must have shape (8,), got {s0.shape}.")
        x, y, vx, theta, q, vy, phi, pr = s0
        hover = math.sqrt(self.params.hover_thrust / self.k_eta)
        self.state = {
            "x": np.array([x, y, self.inner.z_ref]),
            "v": np.array([vx, vy, 0.0]),
            "q": quaternion_xyzw(phi, theta, 0.0),
            "w": np.array([pr, q, 0.0]),
            "wind": np.zeros(3),
            "rotor_speeds": np.full(4, hover),
        }
        self.time = 0.0
        self.last_interval = None
        self._intervals = []
        self._max_wind = 0.0
        self._winds: list[np.ndarray] = []
        return _engine(_native12(self.state))

    def hold_vertical(self, z_c: float, v_zc: float, a_zc: float) -> None:
        """A 3-D reference's altitude for the next interval, followed by the inner loop's altitude
        loop with its feedforward (:meth:`refgov.flight.plants.nonlinear.InnerLoop.hold_vertical`);
        called before :meth:`reset`, ``z_c`` is also the start altitude."""
        self.inner.hold_vertical(z_c, v_zc, a_zc)

    @staticmethod
    def altitude_of(native: np.ndarray) -> np.ndarray:
        """``[z, v_z]`` of native states ``(..., 17)`` (``[x, v, q, w, rotor speeds]``), m and m/s."""
        return np.asarray(native, dtype=float)[..., [2, 5]]

    def applied_wrench(self, state: dict[str, np.ndarray]) -> np.ndarray:
        """``[m c, tau1, tau2, tau3]`` the rotor speeds of ``state`` give (``f_to_TM k_eta omega^2``), N, N m."""
        return self.vehicle.f_to_TM @ (self.k_eta * np.asarray(state["rotor_speeds"], dtype=float) ** 2)

    def design_state(self) -> np.ndarray | None:
        """With ``inner_loop = "tilt"`` the tilt coordinates the governor sees
        (:func:`refgov.quadrotor.tilt_loop.tilt_design_state`), and with the vehicle's ``tau_m``
        the lag states the rotor speeds give (10,); None for the paper's loop (the governor sees
        the measured engine state)."""
        if self.inner.law != "tilt":
            return None
        X = _native12(self.state)
        if not self._leads:
            return tilt_design_state(X)
        torques = self.applied_wrench(self.state)[1:3]
        return np.concatenate([tilt_design_state(X), tilt_acceleration(self.params, X, torques)])

    def _wind_at(self, t: float) -> np.ndarray:
        """World-frame wind (3,) at time ``t``, m/s."""
        if self.wind is None:
            return np.zeros(3)
        if hasattr(self.wind, "velocity"):  # a refgov Wind
            w = self.wind.velocity(t)
            return np.array([w[0], w[1], 0.0])
        return np.asarray(self.wind.update(t, self.state["x"]), dtype=float).reshape(3)

    def record(self, S: np.ndarray, V: np.ndarray) -> FlightRecord:
        """Commanded rotor thrusts (RotorPy's allocation, before saturation), the motors' thrusts,
        native states, the inner steps since the reset, and the wind it was given at each inner
        step."""
        del S, V
        record = record_from_intervals(self._intervals, self.params.Ts)
        if self.wind is not None and self._winds:
            record.wind = np.array(self._winds)[:, :2]
            spec = getattr(self.wind, "spec", None)
            record.wind_spec = str(spec.text) if spec is not None else type(self.wind).__name__
            record.max_wind_mps = self._max_wind
        return record

    def advance(self, v: np.ndarray, Ts: float) -> np.ndarray:
        """Step RotorPy ``n_inner`` times over ``Ts`` s with ``v`` held; return the measured state (8,)."""
        if abs(Ts - self.params.Ts) > 1e-12:
            raise ConfigError(f"The rotorpy plant steps Ts = {self.params.Ts} s, got {Ts!r}.")
        self.controller.v = np.array(v, dtype=float)
        native0 = self.native_state()
        applied0 = self.k_eta * self.state["rotor_speeds"] ** 2
        taus, ss, Ts_cmd = [], [], []
        T_cmd0 = None
        for j in range(self.n_inner):
            wind = self._wind_at(self.time)
            self.state["wind"] = wind
            if j == 0:
                self._winds.append(wind)
            self._max_wind = max(self._max_wind, float(np.max(np.abs(wind[:2]))))
            control = self.controller.update(self.time, self.state, None)
            T_cmd = self.commanded_thrusts(control)
            if j == 0:
                T_cmd0 = T_cmd
            else:
                taus.append(j * self.inner_dt)
                ss.append(_engine(_native12(self.state)))
                Ts_cmd.append(T_cmd)
            self.state = self.vehicle.step(self.state, control, self.inner_dt)
            self.time += self.inner_dt
        X12 = _native12(self.state)
        if not np.all(np.isfinite(X12)):
            raise RefgovError(f"The rotorpy plant diverged at t = {self.time:.6g} s.")
        sub = (np.array(taus), np.array(ss).reshape(-1, 8), np.array(Ts_cmd).reshape(-1, 4)) if taus else None
        self.last_interval = PlantInterval(
            thrusts=np.asarray(T_cmd0, dtype=float), applied=applied0, native_state=native0, substeps=sub
        )
        self._intervals.append(self.last_interval)
        return _engine(X12)
