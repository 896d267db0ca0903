"""The process that runs crazyflow for :class:`refgov.flight.plants.crazyflow_plant.CrazyflowPlant`.

crazyflow needs SciPy's array-API mode (``SCIPY_ARRAY_API=1``), which SciPy reads once, when it
is first imported; crazyflow refuses to load in a process that imported SciPy without it, and
setting it would change SciPy for the whole of refgov. So crazyflow lives in a child process
started with the flag (``python -m refgov.flight.plants._crazyflow_worker FREQ DRONE
INTEGRATOR``), which also runs our inner loop at crazyflow's frequency, and the parent never
imports crazyflow or JAX.

Protocol: pickled messages on stdin/stdout (the real stdout is kept for it; stray prints go to
stderr). On start the worker sends ``("ready", info)``; then it answers each request
``(verb, *args)`` with ``("ok", result)`` or ``("error", text)``: ``configure`` (params,
inner options), ``reset`` (s0, z_ref), ``advance`` (v, n_inner, winds (n_inner, 3)), ``wrench`` (thrusts: crazyflow's own
force and torques, for the tests), ``rotor_rate`` (its rotor law, for the tests), ``fly_own`` (crazyflow's own controller on a reference),
``stop``.
"""

from __future__ import annotations

import os
import pickle
import sys
from typing import Any

import numpy as np

from refgov.flight.plants.quaternions import native_from_quaternion, quaternion_xyzw

#: Our rotor i (:func:`refgov.quadrotor.thrust.rotor_positions`, layout "x") is crazyflow's
#: rotor CF_ORDER.index(i): crazyflow's rotors 1-4 sit at (L, -L), (-L, -L), (-L, L), (L, L)
#: with yaw signs -, +, -, + (its mixing matrix), ours at (h, h) +, (h, -h) -, (-h, -h) +,
#: (-h, h) -. T_cf = T_ours[CF_ORDER].
CF_ORDER: tuple[int, ...] = (1, 2, 3, 0)


def quat_to_native12(pos: np.ndarray, vel: np.ndarray, quat: np.ndarray, w: np.ndarray) -> np.ndarray:
    """crazyflow's state to ``[x, y, z, v_x, v_y, v_z, phi, theta, psi, p, q, r]`` (ZYX Euler)."""
    return native_from_quaternion(pos, vel, quat, w)


class _Runner:
    """crazyflow's Sim (one world, one drone, ``Control.rotor_vel``) and our inner loop."""

    def __init__(self, freq: int, drone: str, integrator: str) -> None:
        import crazyflow  # noqa: F401  (first: its check of SCIPY_ARRAY_API)
        from crazyflow import Control, Drone, Dynamics, Sim
        from crazyflow.control.transform import motor_force2rotor_vel
        from crazyflow.dynamics import load_params
        from crazyflow.sim.integration import Integrator

        dyn = Dynamics.first_principles
        self.p = {k: np.asarray(v, dtype=float) for k, v in load_params(dyn, Drone[drone]).items()}
        self.sim = Sim(drone=Drone[drone], dynamics=dyn, control=Control.rotor_vel, freq=int(freq),
                       integrator=Integrator[integrator])
        self.sim.reset()
        self.freq = int(freq)
        self.k = self.p["rpm2thrust"].reshape(-1)
        self._f2rpm = motor_force2rotor_vel
        self.inner: Any = None
        self.Minv = np.eye(4)
        self.D = np.zeros((3, 3))
        self.A = np.zeros((3, 3))
        self.mass = float(self.p["mass"])
        self._set_and_step = self._compiled_step()
        self._warm_up()
        self.info = {"params": self.p, "freq": self.freq, "version": crazyflow.__version__,
                     "drone": drone, "integrator": integrator}

    def _compiled_step(self) -> Any:
        import jax
        import jax.numpy as jnp

        step = self.sim._step  # crazyflow's own compiled pipeline (Sim.step calls it)

        @jax.jit
        def set_and_step(data: Any, rpm: Any, force: Any, torque: Any) -> Any:
            dtype = data.states.pos.dtype
            states = data.states.replace(force=force.astype(dtype), torque=torque.astype(dtype))
            data = data.replace(states=states, controls=data.controls.replace(rotor_vel=rpm.astype(dtype)))
            data = step(data, n_steps=1)
            s = data.states
            return data, jnp.concatenate([s.pos[0, 0], s.vel[0, 0], s.quat[0, 0], s.ang_vel[0, 0], s.rotor_vel[0, 0]])

        return set_and_step

    def _warm_up(self) -> None:
        """Compile crazyflow's step now (JAX traces it on the first calls after a reset: ~1 s),
        so that a flight's time is its own."""
        hover = self.mass * 9.81 / 4
        self.reset(np.zeros(8), 1.0, hover)
        for _ in range(3):
            self._step(self.rpm(np.full(4, hover)), np.zeros(3), np.zeros(3))
        self.sim.reset()

    def _step(self, rpm_cf: np.ndarray, force: np.ndarray, torque: np.ndarray) -> np.ndarray:
        """One crazyflow step with rotor speeds ``rpm_cf`` (its order) and the disturbance force
        and torque (world frame, N and N m) held over it; returns the native state after it.

        What ``rotor_vel_control`` and ``step`` do, with ``states.force``/``torque`` set, in one
        compiled call (four host-to-device copies a step cost twice the step itself)."""
        self.sim.data, native = self._set_and_step(self.sim.data, rpm_cf.reshape(1, 1, 4),
                                                   force.reshape(1, 1, 3), torque.reshape(1, 1, 3))
        return np.asarray(native, dtype=float)

    def rpm(self, thrust: np.ndarray) -> np.ndarray:
        """crazyflow's rotor speed (RPM) for each thrust (N), through its own ``rpm2thrust``;
        thrusts below the curve's zero are sent as 0 N (crazyflow clips to its limits anyway)."""
        return np.asarray(self._f2rpm(np.maximum(thrust, 0.0), self.k), dtype=float)

    def thrust(self, rpm: np.ndarray) -> np.ndarray:
        """Rotor thrusts (N) of rotor speeds (RPM): ``k0 + k1 w + k2 w^2``."""
        k0, k1, k2 = self.k
        return k0 + k1 * rpm + k2 * rpm * rpm

    def configure(self, params: Any, options: dict[str, Any]) -> None:
        from refgov.flight.plants.nonlinear import InnerLoop
        from refgov.quadrotor.thrust import mixing_matrix

        self.inner = InnerLoop(params, **options)
        self.M = mixing_matrix(params)
        self.Minv = np.linalg.inv(self.M)
        self.tau_m = params.tau_m  # with it the tilt loop takes the applied wrench (its leads)
        self.D = np.diag([params.d_x, params.d_y, 0.0])
        self.A = np.asarray(params.A, dtype=float)
        self.mass = float(params.m)

    def _states(self) -> tuple[np.ndarray, ...]:
        s = self.sim.data.states
        import jax

        pos, vel, quat, w, rpm = jax.device_get((s.pos, s.vel, s.quat, s.ang_vel, s.rotor_vel))
        return (np.asarray(pos, float)[0, 0], np.asarray(vel, float)[0, 0], np.asarray(quat, float)[0, 0],
                np.asarray(w, float)[0, 0], np.asarray(rpm, float)[0, 0])

    def reset(self, s0: np.ndarray, z_ref: float, hover: float) -> np.ndarray:
        """Engine state ``s0`` at ``z_ref``, yaw 0, rotors at the speed of ``hover`` N each."""
        import jax.numpy as jnp

        self.sim.reset()
        x, y, vx, theta, q, vy, phi, pr = (float(a) for a in s0)
        st = self.sim.data.states
        dtype = st.pos.dtype
        st = st.replace(
            pos=jnp.asarray([[[x, y, z_ref]]], dtype=dtype),
            vel=jnp.asarray([[[vx, vy, 0.0]]], dtype=dtype),
            quat=jnp.asarray(quaternion_xyzw(phi, theta, 0.0).reshape(1, 1, 4), dtype=dtype),
            ang_vel=jnp.asarray([[[pr, q, 0.0]]], dtype=dtype),
            rotor_vel=jnp.asarray(np.full((1, 1, 4), float(self.rpm(np.array([hover]))[0])), dtype=dtype),
            force=jnp.zeros((1, 1, 3), dtype=dtype), torque=jnp.zeros((1, 1, 3), dtype=dtype),
        )
        self.sim.data = self.sim.data.replace(states=st)
        return self.native()

    def native(self) -> np.ndarray:
        """``[pos, vel, quat (xyzw), ang_vel (body), rotor_vel (RPM, crazyflow's order)]`` (17,)."""
        return np.concatenate(self._states())

    def advance(self, v: np.ndarray, n_inner: int, winds: np.ndarray) -> dict[str, np.ndarray]:
        """``n_inner`` steps with ``v`` held; ``winds`` (n_inner, 3) world wind at each step, m/s."""
        inv = np.argsort(CF_ORDER)  # crazyflow's order back to ours
        natives, T_cmd, X12s = [], [], []
        nat = self.native()
        for j in range(n_inner):
            pos, vel, quat, w = nat[0:3], nat[3:6], nat[6:10], nat[10:13]
            X = quat_to_native12(pos, vel, quat, w)
            natives.append(nat)
            X12s.append(X)
            applied = None if getattr(self, "tau_m", None) is None else self.M @ self.thrust(nat[13:17])[inv]
            T = self.Minv @ self.inner.wrench(X, v, applied)  # Eq. (32) inverted: our rotors' thrusts
            T_cmd.append(T)
            wind = winds[j]
            force = torque = np.zeros(3)
            if np.any(wind):
                # The paper's drag acts on the air-relative velocity, m R D R^T (v - w); crazyflow's
                # own drag sees the ground velocity, so the wind adds m R D R^T w (world frame) and
                # the aerodynamic torque's part A R^T w (body; crazyflow takes world torques).
                R = _rotation(quat)
                wb = R.T @ wind
                force = self.mass * (R @ (self.D @ wb))
                torque = R @ (self.A @ wb)
            nat = self._step(self.rpm(T[list(CF_ORDER)]), force, torque)
        natives_a = np.array(natives)
        applied = self.thrust(natives_a[:, 13:17])[:, inv]
        end = nat
        return {"native": natives_a, "T_cmd": np.array(T_cmd), "applied": applied, "X12": np.array(X12s),
                "end": end, "end12": quat_to_native12(end[0:3], end[3:6], end[6:10], end[10:13])}


    def wrench(self, thrusts: np.ndarray) -> np.ndarray:
        """``[F_z, tau_x, tau_y, tau_z]`` (N, N m, body) of crazyflow's own ``first_principles``
        dynamics at rest, level, rotors steady at the speeds of our rotor ``thrusts`` (4,)."""
        from crazyflow.dynamics.first_principles.dynamics import dynamics

        rpm = self.rpm(np.asarray(thrusts, dtype=float)[list(CF_ORDER)])
        p = {k: v for k, v in self.p.items() if k not in ("thrust_min", "thrust_max")}
        z3 = np.zeros(3)
        _, _, vel_dot, w_dot, _ = dynamics(z3, np.array([0.0, 0.0, 0.0, 1.0]), z3, z3, rpm, rpm, **p)
        F = self.mass * (np.asarray(vel_dot) - p["gravity_vec"])
        return np.concatenate(([F[2]], p["J"] @ np.asarray(w_dot)))


    def rotor_rate(self, cmd: np.ndarray, rotor_vel: np.ndarray) -> np.ndarray:
        """crazyflow's own ``rotor_vel_dot`` (RPM/s) of its ``first_principles`` dynamics at
        commands ``cmd`` and speeds ``rotor_vel`` (RPM, (n, 4) each; level, at rest)."""
        from crazyflow.dynamics.first_principles.dynamics import dynamics

        p = {k: v for k, v in self.p.items() if k not in ("thrust_min", "thrust_max")}
        z3 = np.zeros(3)
        out = [np.asarray(dynamics(z3, np.array([0.0, 0.0, 0.0, 1.0]), z3, z3, c, w, **p)[4], dtype=float)
               for c, w in zip(np.asarray(cmd, dtype=float), np.asarray(rotor_vel, dtype=float))]
        return np.array(out)

    def fly_own(self, cmds: np.ndarray, n_inner: int, s0: np.ndarray, z_ref: float,
                hover: float) -> dict[str, np.ndarray]:
        """crazyflow's own controller (``Control.state``: its Mellinger cascade, state loop at
        100 Hz) given the full-state commands ``cmds`` (N, 16) one per governor sample, held for
        ``n_inner`` steps each; from engine state ``s0`` at ``z_ref``, rotors at hover speed."""
        import jax.numpy as jnp
        from crazyflow import Control, Drone, Dynamics, Sim
        from crazyflow.sim.integration import Integrator

        if getattr(self, "own", None) is None:
            self.own = Sim(drone=Drone[self.info["drone"]], dynamics=Dynamics.first_principles,
                           control=Control.state, freq=self.freq, integrator=Integrator[self.info["integrator"]])
        sim = self.own
        sim.reset()
        x, y, vx, theta, q, vy, phi, pr = (float(a) for a in s0)
        st = sim.data.states
        dtype = st.pos.dtype
        st = st.replace(
            pos=jnp.asarray([[[x, y, z_ref]]], dtype=dtype), vel=jnp.asarray([[[vx, vy, 0.0]]], dtype=dtype),
            quat=jnp.asarray(quaternion_xyzw(phi, theta, 0.0).reshape(1, 1, 4), dtype=dtype),
            ang_vel=jnp.asarray([[[pr, q, 0.0]]], dtype=dtype),
            rotor_vel=jnp.asarray(np.full((1, 1, 4), float(self.rpm(np.array([hover]))[0])), dtype=dtype))
        sim.data = sim.data.replace(states=st)
        inv = np.argsort(CF_ORDER)
        natives, rotor_cmd = [], []
        for cmd in np.asarray(cmds, dtype=float):
            sim.state_control(jnp.asarray(cmd.reshape(1, 1, 16), dtype=dtype))
            for _ in range(n_inner):
                sim.step(1)
                s = sim.data.states
                natives.append(np.concatenate([np.asarray(a, dtype=float)[0, 0] for a in
                                               (s.pos, s.vel, s.quat, s.ang_vel, s.rotor_vel)]))
                rotor_cmd.append(np.asarray(sim.data.controls.rotor_vel, dtype=float)[0, 0])
        natives_a = np.array(natives)
        return {"native": natives_a, "T_cmd": self.thrust(np.array(rotor_cmd))[:, inv]}

def _rotation(quat: np.ndarray) -> np.ndarray:
    """Body-to-world rotation matrix of the unit quaternion ``[x, y, z, w]``."""
    x, y, z, w = (float(a) for a in quat / np.linalg.norm(quat))
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def main(argv: list[str]) -> int:
    """Serve requests until ``stop`` or end of input (module docstring)."""
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # anything printed (crazyflow, MuJoCo) goes to stderr, not into the protocol
    inp = sys.stdin.buffer
    freq, drone, integrator = int(argv[0]), argv[1], argv[2]
    if len(argv) > 3 and argv[3] == "x64":
        import jax

        jax.config.update("jax_enable_x64", True)
    try:
        runner = _Runner(freq, drone, integrator)
    except Exception as exc:  # noqa: BLE001 - reported to the parent as one line
        pickle.dump(("error", f"{type(exc).__name__}: {exc}"), out)
        out.flush()
        return 1
    pickle.dump(("ready", runner.info), out)
    out.flush()
    while True:
        try:
            msg = pickle.load(inp)
        except EOFError:
            return 0
        verb, args = msg[0], msg[1:]
        if verb == "stop":
            return 0
        if verb not in ("configure", "reset", "advance", "native", "wrench", "rotor_rate", "fly_own"):
            reply: Any = ("error", f"unknown request {verb!r}")
        else:
            try:
                reply = ("ok", getattr(runner, verb)(*args))
            except Exception as exc:  # noqa: BLE001 - reported to the parent as one line
                reply = ("error", f"{type(exc).__name__}: {exc}")
        pickle.dump(reply, out, protocol=pickle.HIGHEST_PROTOCOL)
        out.flush()


if __name__ == "__main__":  # pragma: no cover - run as a child process
    sys.exit(main(sys.argv[1:]))
