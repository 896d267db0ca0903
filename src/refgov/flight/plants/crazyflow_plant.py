"""crazyflow's Crazyflie as an independent plant (docs/crazyflow.md; extra ``refgov[crazyflow]``).

crazyflow (PyPI ``crazyflow``, MIT, JAX + MuJoCo) simulates Crazyflies with its own identified
models. This plant flies its ``first_principles`` dynamics of the ``cf2x_L250`` vehicle (thrust
and yaw torque quadratic in rotor speed, a body-frame linear drag matrix, asymmetric first-order
rotor spin-up and spin-down, propeller gyroscopic terms) with ``Control.rotor_vel``:

- our inner loop (:class:`refgov.flight.plants.nonlinear.InnerLoop`: the paper's torques, the
  altitude and yaw loops, or the tilt loop) runs at crazyflow's frequency (default 500 Hz, so
  ``Ts * freq`` steps per governor sample) on crazyflow's state (ZYX Euler angles of its
  quaternion, its body rates);
- its wrench is turned into our rotor thrusts by Eq. (32) inverted (layout "x"), the rotors
  renumbered to crazyflow's (``CF_ORDER``), and each thrust into a rotor speed by crazyflow's own
  ``motor_force2rotor_vel`` (the inverse of its ``rpm2thrust``); crazyflow clips the command to
  its ``[thrust_min, thrust_max]`` and its rotors follow it with their lag;
- the wind is an external force (crazyflow's disturbance input ``states.force``, world frame):
  crazyflow's drag sees the ground velocity, so the wind adds ``m R D R^T w`` (and the paper's
  aerodynamic torque ``A R^T w``), making the paper's drag act on the air-relative velocity;
- the rotors start at hover speed (the reset writes ``states.rotor_vel``; crazyflow's own reset
  starts them at 0 RPM, which would show a spin-up at every start).

crazyflow needs SciPy's array-API mode, which SciPy fixes at its first import: it cannot be
loaded into a process that has imported SciPy (refgov has), and switching the mode would change
SciPy for all of refgov. So it runs in a child process (:mod:`._crazyflow_worker`, started with
``SCIPY_ARRAY_API=1``; one per process and configuration, reused by every plant and flight, ended
at exit); this process never imports crazyflow or JAX.

The vehicle must be crazyflow's: a configuration whose mass, inertia, arm, thrust limit, torque
ratio, drag or layout differ from crazyflow's parameters (:func:`crazyflie_fields`, what
``scripts/crazyflie_params.py`` writes to ``examples/crazyflie.toml``) is refused in one line
unless ``allow_mismatch=True`` (then the governor is designed for one vehicle and flies another).

Native state (17,): ``[pos (3), vel (3), quaternion (x, y, z, w), body rates (3), rotor speeds
(4, RPM, crazyflow's rotor order)]``.
"""

from __future__ import annotations

import atexit
import math
import os
import pickle
import subprocess
import sys
import tempfile
from collections.abc import Mapping
from typing import Any

import numpy as np

from refgov.base.errors import ConfigError, RefgovError
from refgov.base.extras import available
from refgov.flight.plants._crazyflow_worker import CF_ORDER, quat_to_native12
from refgov.flight.plants.base import FlightRecord, PlantInterval, record_from_intervals
from refgov.flight.plants.nonlinear import native_to_engine
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import mixing_matrix
from refgov.quadrotor.tilt_loop import tilt_acceleration, tilt_design_state

__all__ = ["CrazyflowPlant", "crazyflie_fields", "vehicle_mismatch", "fly_crazyflow_controller", "DRONE", "CF_ORDER"]

#: The crazyflow vehicle flown.
DRONE: str = "cf2x_L250"
_INSTALL_HINT = "The 'crazyflow' plant needs crazyflow, which is not installed: pip install 'refgov[crazyflow]'."
#: The fields compared with crazyflow's parameters, and their relative tolerance (the TOML holds
#: them to 17 digits; 1e-6 leaves room for a hand-rounded copy, not for another vehicle).
CHECKED_FIELDS: tuple[str, ...] = ("m", "J_xx", "J_yy", "J_zz", "l", "T_max", "rho", "d_x", "d_y")
MATCH_RTOL: float = 1e-6


def crazyflie_fields(cf: Mapping[str, Any]) -> dict[str, Any]:
    """refgov's vehicle fields from crazyflow's ``load_params`` of a first-principles model.

    ``m`` is its mass; ``J_*`` the diagonal of ``J``; ``l = sqrt(2) L`` (``L`` is the rotor's
    distance to each body axis of the "x" vehicle); ``T_max = thrust_max``; ``rho`` the yaw
    torque per newton at hover, ``rpm2torque(w_h) / rpm2thrust(w_h)`` (crazyflow's ratio varies
    with speed; Eq. 33 has one); ``d_x, d_y`` its drag matrix's horizontal entries over the mass
    (1/s); ``g`` its gravity.

    Parameters
    ----------
    cf : Mapping
        crazyflow's parameters (``mass``, ``J``, ``L``, ``thrust_max``, ``rpm2thrust``,
        ``rpm2torque``, ``drag_matrix``, ``gravity_vec``).

    Returns
    -------
    dict
        Field names of :class:`QuadrotorParameters` and their values (plain floats).
    """
    m = float(np.asarray(cf["mass"]))
    J = np.asarray(cf["J"], dtype=float)
    k0, k1, k2 = (float(x) for x in np.asarray(cf["rpm2thrust"], dtype=float).reshape(-1))
    c0, c1, c2 = (float(x) for x in np.asarray(cf["rpm2torque"], dtype=float).reshape(-1))
    g = -float(np.asarray(cf["gravity_vec"], dtype=float).reshape(-1)[2])
    hover = m * g / 4.0
    w_h = (-k1 + math.sqrt(k1 * k1 - 4.0 * k2 * (k0 - hover))) / (2.0 * k2)  # rpm2thrust(w_h) = hover
    drag = np.asarray(cf["drag_matrix"], dtype=float)
    return {
        "m": m, "J_xx": float(J[0, 0]), "J_yy": float(J[1, 1]), "J_zz": float(J[2, 2]),
        "l": math.sqrt(2.0) * float(np.asarray(cf["L"]).reshape(-1)[0]),
        "T_max": float(np.asarray(cf["thrust_max"])),
        "rho": (c0 + c1 * w_h + c2 * w_h * w_h) / hover,
        "d_x": -float(drag[0, 0]) / m, "d_y": -float(drag[1, 1]) / m,
        "g": g, "layout": "x",
    }  # fmt: skip


def vehicle_mismatch(params: QuadrotorParameters, cf: Mapping[str, Any]) -> list[str]:
    """Where ``params`` is not crazyflow's vehicle: one phrase per differing field.

    Parameters
    ----------
    params : QuadrotorParameters
    cf : Mapping
        crazyflow's parameters (see :func:`crazyflie_fields`).

    Returns
    -------
    list of str
        Empty when every field of :data:`CHECKED_FIELDS` agrees to :data:`MATCH_RTOL` and the
        layout is "x".
    """
    want = crazyflie_fields(cf)
    out = [] if params.layout == "x" else [f"layout {params.layout!r} (crazyflow's is 'x')"]
    for name in CHECKED_FIELDS:
        have = float(getattr(params, name))
        if not math.isclose(have, want[name], rel_tol=MATCH_RTOL, abs_tol=0.0):
            out.append(f"{name} = {have:.6g} (crazyflow's {want[name]:.6g})")
    return out


class _Worker:
    """The child process running crazyflow (:mod:`._crazyflow_worker`), one request at a time."""

    def __init__(self, freq: int, drone: str, integrator: str, x64: bool) -> None:
        env = dict(os.environ, SCIPY_ARRAY_API="1", JAX_PLATFORMS="cpu")
        src = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
        paths = [src] + [os.path.abspath(p) for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
        env["PYTHONPATH"] = os.pathsep.join(paths)
        self._log = tempfile.TemporaryFile()
        # Its own folder: MuJoCo writes MUJOCO_LOG.TXT into the working directory.
        self._dir = tempfile.TemporaryDirectory(prefix="refgov-crazyflow-")
        args = [str(freq), drone, integrator] + (["x64"] if x64 else [])
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "refgov.flight.plants._crazyflow_worker", *args],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self._log, env=env, cwd=self._dir.name,
        )
        self.pid = os.getpid()
        kind, info = self._read()
        if kind != "ready":
            self.close()
            raise RefgovError(f"crazyflow could not start: {info}")
        self.info: dict[str, Any] = info

    def _read(self) -> tuple[str, Any]:
        assert self.proc.stdout is not None
        try:
            return pickle.load(self.proc.stdout)
        except (EOFError, pickle.UnpicklingError):
            self._log.seek(0)
            lines = [ln for ln in self._log.read().decode(errors="replace").splitlines() if ln.strip()]
            raise RefgovError("The crazyflow process ended" + (f": {lines[-1]}" if lines else ".")) from None

    def call(self, verb: str, *args: Any) -> Any:
        """Send one request and return its result (RefgovError with crazyflow's message)."""
        assert self.proc.stdin is not None
        try:
            pickle.dump((verb, *args), self.proc.stdin, protocol=pickle.HIGHEST_PROTOCOL)
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError):
            self._read()  # raises with the process's last words
        kind, result = self._read()
        if kind != "ok":
            raise RefgovError(f"crazyflow failed: {result}")
        return result

    def close(self) -> None:
        """End the child process (it stops at the end of its input)."""
        if self.proc.poll() is None:
            try:
                assert self.proc.stdin is not None
                self.proc.stdin.close()
                self.proc.wait(timeout=10)
            except (OSError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        self._dir.cleanup()


_WORKERS: dict[tuple[Any, ...], _Worker] = {}


def _worker(freq: int, drone: str, integrator: str, x64: bool) -> _Worker:
    """The worker of this process for this configuration, started on first use."""
    key = (os.getpid(), freq, drone, integrator, x64)
    w = _WORKERS.get(key)
    if w is None or w.proc.poll() is not None:
        if not available("crazyflow"):
            raise ConfigError(_INSTALL_HINT)
        w = _WORKERS[key] = _Worker(freq, drone, integrator, x64)
    return w


@atexit.register
def close_workers() -> None:
    """End every crazyflow process this process started."""
    for key, w in list(_WORKERS.items()):
        if key[0] == os.getpid():
            w.close()
        del _WORKERS[key]


class CrazyflowPlant:
    """crazyflow's Crazyflie flown by our inner loop, the governor every ``Ts`` (module docstring).

    Parameters
    ----------
    params : QuadrotorParameters
        Must be crazyflow's vehicle (``examples/crazyflie.toml``) unless ``allow_mismatch``.
    freq : int
        crazyflow's step frequency, Hz, at which our inner loop runs too; ``Ts * freq`` must be a
        positive integer. Default 500 (crazyflow's).
    integrator : {"euler", "rk4", "symplectic_euler"}
        crazyflow's integrator (its default: "euler").
    x64 : bool
        Run JAX in double precision (default True; crazyflow's default is single).
    allow_mismatch : bool
        Fly crazyflow's vehicle even when ``params`` describe another one.
    wind : refgov.flight.wind.Wind, optional
        The horizontal wind (module docstring), held over each of crazyflow's steps.
    **inner_options
        ``thrust_law``, ``z_ref`` (default 1 m, off crazyflow's floor), ``k_z``, ``k_vz``,
        ``k_psi``, ``k_r``, ``inner_loop`` of :class:`refgov.flight.plants.nonlinear.InnerLoop`.

    Attributes
    ----------
    name : str
        ``"crazyflow"``.
    crazyflow_params : dict
        crazyflow's parameters of the vehicle (arrays).
    last_interval : PlantInterval or None
        ``thrusts``: our rotor thrusts commanded at the interval start (before crazyflow's clip
        and its rotor lag); ``applied``: the thrusts of crazyflow's rotor speeds there;
        ``substeps``: the inner steps.
    """

    name = "crazyflow"

    def __init__(
        self,
        params: QuadrotorParameters,
        *,
        freq: int = 500,
        integrator: str = "euler",
        x64: bool = True,
        allow_mismatch: bool = False,
        wind: Any = None,
        **inner_options: Any,
    ) -> None:
        if isinstance(freq, bool) or not isinstance(freq, (int, np.integer)) or freq <= 0:
            raise ConfigError(f"'freq' must be a positive whole number of Hz, got {freq!r}.")
        n = params.Ts * int(freq)
        if abs(n - round(n)) > 1e-9 or round(n) < 1:
            raise ConfigError(f"'freq' = {freq} Hz must make Ts * freq a whole number (Ts = {params.Ts} s).")
        if integrator not in ("euler", "rk4", "symplectic_euler"):
            raise ConfigError(f"'integrator' must be euler, rk4 or symplectic_euler, got {integrator!r}.")
        if wind is not None and not hasattr(wind, "velocity"):
            raise ConfigError(f"'wind' must be a refgov Wind, got {wind!r}.")
        self.params = params
        self.n_inner = int(round(n))
        self.inner_dt = params.Ts / self.n_inner
        self.freq = int(freq)
        self.wind = wind
        options = {"z_ref": 1.0, **inner_options}
        from refgov.flight.plants.nonlinear import InnerLoop

        InnerLoop(params, **options)  # the options checked here, where errors are ConfigErrors
        self.inner_law = options.get("inner_loop", "paper")
        self.z_ref = float(options["z_ref"])
        self._worker = _worker(self.freq, DRONE, integrator, bool(x64))
        self.crazyflow_params: dict[str, Any] = self._worker.info["params"]
        if not allow_mismatch:
            bad = vehicle_mismatch(params, self.crazyflow_params)
            if bad:
                more = f" and {len(bad) - 2} more" if len(bad) > 2 else ""
                raise ConfigError(f"The vehicle is not crazyflow's {DRONE}: {'; '.join(bad[:2])}{more}; use "
                                  "examples/crazyflie.toml, or allow_mismatch=True to fly it anyway.")
        if params.layout != "x":  # allowed a mismatch, but our rotors map onto its "x" ones only
            raise ConfigError('The \'crazyflow\' plant flies the Crazyflie, an "x" vehicle; set layout = "x".')
        self._options = options
        self._X12 = np.zeros(12)
        self._rpm = np.zeros(4)
        self.time = 0.0
        self.last_interval: PlantInterval | None = None
        self._intervals: list[PlantInterval] = []

    def reset(self, s0: np.ndarray) -> np.ndarray:
        """Start at engine state ``s0`` (8,), altitude ``z_ref``, yaw 0, rotors at hover speed."""
        s0 = np.asarray(s0, dtype=float)
        if s0.shape != (8,):
            raise ConfigError(f"'s0' must have shape (8,), got {s0.shape}.")
        self._worker.call("configure", self.params, self._options)
        native = self._worker.call("reset", s0, self.z_ref, self.params.hover_thrust)
        self._X12 = quat_to_native12(native[0:3], native[3:6], native[6:10], native[10:13])
        self._rpm = np.asarray(native[13:17], dtype=float)
        self.time = 0.0
        self.last_interval = None
        self._intervals = []
        return native_to_engine(self._X12)

    def crazyflow_wrench(self, thrusts: np.ndarray) -> np.ndarray:
        """crazyflow's own ``[F_z, tau_x, tau_y, tau_z]`` (N, N m) of our rotor ``thrusts`` (4,),
        level and at rest, its rotors steady at those thrusts' speeds: Eq. (32) on its model."""
        return np.asarray(self._worker.call("wrench", np.asarray(thrusts, dtype=float)), dtype=float)

    def design_state(self) -> np.ndarray | None:
        """With ``inner_loop = "tilt"`` the tilt coordinates the governor sees (and with the
        vehicle's ``tau_m`` the lag states the torques of crazyflow's rotor speeds give, 10); None
        otherwise."""
        if self.inner_law != "tilt":
            return None
        z = tilt_design_state(self._X12)
        if self.params.tau_m is None:
            return z
        k0, k1, k2 = np.asarray(self.crazyflow_params["rpm2thrust"], dtype=float).reshape(-1)
        T = (k0 + k1 * self._rpm + k2 * self._rpm * self._rpm)[np.argsort(CF_ORDER)]  # our rotor order
        return np.concatenate([z, tilt_acceleration(self.params, self._X12, (mixing_matrix(self.params) @ T)[1:3])])

    def rotor_rate(self, cmd: np.ndarray, rotor_vel: np.ndarray) -> np.ndarray:
        """crazyflow's own rotor law ``w'`` (RPM/s) at commands and speeds (RPM, (n, 4)), for the tests."""
        return np.asarray(self._worker.call("rotor_rate", np.asarray(cmd, float), np.asarray(rotor_vel, float)))

    def _winds(self) -> np.ndarray:
        """World wind (n_inner, 3) at each of crazyflow's steps of the coming interval, m/s."""
        out = np.zeros((self.n_inner, 3))
        if self.wind is not None:
            t = self.time + self.inner_dt * np.arange(self.n_inner)
            out[:, :2] = np.asarray(self.wind.velocity(t), dtype=float).reshape(self.n_inner, 2)
        return out

    def advance(self, v: np.ndarray, Ts: float) -> np.ndarray:
        """Step crazyflow ``Ts * freq`` times with ``v`` held; return the measured state (8,)."""
        if abs(Ts - self.params.Ts) > 1e-12:
            raise ConfigError(f"The crazyflow plant steps Ts = {self.params.Ts} s, got {Ts!r}.")
        out = self._worker.call("advance", np.array(v, dtype=float), self.n_inner, self._winds())
        X12 = out["end12"]
        if not np.all(np.isfinite(X12)):
            raise RefgovError(f"The crazyflow plant diverged at t = {self.time + Ts:.6g} s.")
        sub = None
        if self.n_inner > 1:
            taus = self.inner_dt * np.arange(1, self.n_inner)
            sub = (taus, native_to_engine(out["X12"][1:]), out["T_cmd"][1:])
        self.last_interval = PlantInterval(thrusts=out["T_cmd"][0], applied=out["applied"][0],
                                           native_state=out["native"][0], substeps=sub)
        self._intervals.append(self.last_interval)
        self._X12 = X12
        self._rpm = np.asarray(out["end"][13:17], dtype=float)
        self.time += Ts
        return native_to_engine(X12)

    def record(self, S: np.ndarray, V: np.ndarray) -> FlightRecord:
        """Commanded rotor thrusts (before crazyflow's clip), the thrusts of its rotor speeds,
        its native states, the inner steps, and the wind at each sample."""
        del S, V
        return record_from_intervals(self._intervals, self.params.Ts, self.wind)


def fly_crazyflow_controller(
    params: QuadrotorParameters,
    trajectory: Any,
    s0: np.ndarray,
    duration: float,
    *,
    freq: int = 500,
    integrator: str = "euler",
    z_ref: float = 1.0,
) -> dict[str, Any]:
    """crazyflow's own controller flying ``trajectory`` ungoverned, as its users fly it.

    ``Control.state`` (its Mellinger cascade: state loop 100 Hz, attitude 500 Hz) is given the
    reference's position, velocity and acceleration (yaw 0, altitude ``z_ref``) at every ``Ts``,
    from engine state ``s0`` with the rotors at hover speed. The envelope is ``params``' (judged
    as refgov's flights are: angles of its quaternion, thrusts of its rotor commands).

    Parameters
    ----------
    params : QuadrotorParameters
        The vehicle (its ``Ts`` and limits); crazyflow flies its own model whatever it says.
    trajectory : Trajectory
        The reference (``flat(t)``: ``pos``, ``d1``, ``d2``).
    s0 : ndarray, shape (8,)
        Start in the engine's coordinates.
    duration : float
        s.
    freq : int
        crazyflow's frequency, Hz.
    integrator : str
        crazyflow's integrator.
    z_ref : float
        Altitude, m.

    Returns
    -------
    dict
        ``samples``, ``violations`` (samples over the envelope by more than
        :data:`refgov.base.constants.VIOLATION_TOL`), ``max_intersample_violation`` (over all of
        crazyflow's steps), ``max_abs_pitch_deg``, ``max_abs_roll_deg``, ``max_tilt_deg``,
        ``min_rotor_thrust_N``, ``max_rotor_thrust_N``, ``rms_tracking_error_m``, ``wall_seconds``.

    Raises
    ------
    ConfigError
        When crazyflow is not installed.
    """
    import time

    from refgov.base.constants import VIOLATION_TOL
    from refgov.quadrotor.thrust import envelope_violation

    N = int(round(duration / params.Ts))
    n_inner = int(round(params.Ts * freq))
    t = np.arange(N) * params.Ts
    flat = trajectory.flat(t)
    cmds = np.zeros((N, 16))
    cmds[:, 0:2], cmds[:, 2] = np.asarray(flat.pos), z_ref
    cmds[:, 3:5], cmds[:, 6:8] = np.asarray(flat.d1), np.asarray(flat.d2)
    cmds[:, 12] = 1.0  # quaternion (x, y, z, w) of yaw 0
    worker = _worker(int(freq), DRONE, integrator, True)
    start = time.perf_counter()
    out = worker.call("fly_own", cmds, n_inner, np.asarray(s0, dtype=float), float(z_ref), params.hover_thrust)
    wall = time.perf_counter() - start
    nat = out["native"]
    X = np.array([quat_to_native12(n[0:3], n[3:6], n[6:10], n[10:13]) for n in nat])
    theta, phi = X[:, 7], X[:, 6]
    viol = envelope_violation(params, out["T_cmd"], theta, phi)
    at_samples = viol[n_inner - 1 :: n_inner]  # the states at t_1 .. t_N
    err = np.hypot(*(X[n_inner - 1 :: n_inner, 0:2] - np.asarray(trajectory.flat(t + params.Ts).pos)).T)
    return {
        "samples": N, "violations": int(np.count_nonzero(at_samples > VIOLATION_TOL)),
        "max_intersample_violation": float(viol.max()),
        "max_abs_pitch_deg": float(np.degrees(np.abs(theta).max())),
        "max_abs_roll_deg": float(np.degrees(np.abs(phi).max())),
        "max_tilt_deg": float(np.degrees(np.arccos(np.clip(np.cos(theta) * np.cos(phi), -1, 1)).max())),
        "min_rotor_thrust_N": float(out["T_cmd"].min()), "max_rotor_thrust_N": float(out["T_cmd"].max()),
        "rms_tracking_error_m": float(np.sqrt(np.mean(err**2))), "wall_seconds": wall,
    }  # fmt: skip
