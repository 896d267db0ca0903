"""Compiled flights: the whole closed loop in one numba function, on the design and nonlinear plants.

:func:`refgov.flight.simulation.simulate` is the readable reference: a Python loop that asks a policy
for each reference and a plant for each interval. The two functions here fly the same flights
with the loop compiled (``refgov[fast]``, numba):

- :func:`fly_design`: the design plant. The feedforward comes from the trajectory's flat outputs
  sampled before the loop (as ``simulate`` does), each step is the exact zero-order-hold
  transition of :class:`refgov.flight.plants.design.DesignPlant` (wind held per sample), and the
  governor's step is its own compiled kernel (:func:`refgov.core.governors._numba_kernels.grouped_step`,
  called, not copied: the grouped static scan, no state between samples), or, for a governor with ``backend="c"``, the
  float64 C export's ``refgov_step`` called through its pointer. Same flight as ``simulate`` with
  the same governor to round-off (the tests compare states, references, kappa and thrusts to
  1e-12).
- :func:`fly_nonlinear`: the rigid body of :class:`refgov.flight.plants.nonlinear.NonlinearPlant`
  (``rhs``, saturation, wind on ``v - w``) with the inner loop sampled at ``inner_rate_hz`` (its
  wrench polynomial and mixing matrix passed in as arrays), integrated by classic Runge-Kutta at
  a fixed step (:data:`RK4_STEP_S`) instead of ``solve_ivp``; the wind is evaluated once, on the
  grid of the stage times, from the :class:`refgov.flight.wind.Wind` object. It agrees with the
  ``solve_ivp`` path (``make_plant("nonlinear", params, inner_rate_hz=1000)``) to 1e-6 in state
  over a governed paper-c flight (test).

In both the policy's start-up (the paper's initialisation, SLSQP: :meth:`EnvelopeGovernor.reset`)
runs in Python, exactly as in ``simulate``; every later step runs compiled. Both return a
:class:`~refgov.flight.simulation.SimulationResult`, judged by :mod:`refgov.flight.metrics` like any other
flight, except that the largest envelope excess between samples comes compiled too (the record's
``intersample_excess``, :mod:`refgov.flight._compiled_judging`: without the dense arrays, the
same number as NumPy on ``intersample`` to round-off; the design loop judges each block of
intervals as it flies it). Per-step times are not measured inside the compiled loop
(``step_seconds`` is NaN, so ``rg_step_us_median`` is None); ``wall_seconds`` is the whole loop,
start-up (and, on the design plant, the judging between samples) included.

This module is long because it prepares, from the library's own objects, every array the two
compiled loops read (the design flight's judging tables among them), beside their input checks.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from refgov.base.errors import ConfigError, RefgovError
from refgov.base.extras import announce_compiling, require
from refgov.flight.metrics import INTERSAMPLE_POINTS, intersample_fractions
from refgov.flight.plants.base import FlightRecord, wind_fields
from refgov.flight.plants.design import DesignPlant
from refgov.flight.plants.nonlinear import InnerLoop, engine_to_native, native_to_engine
from refgov.quadrotor.control import (
    IPHI,
    ITHETA,
    reference_feedforward,
    reference_state_gains,
    wind_collective_term,
    wrench_polynomial,
)
from refgov.quadrotor.model import MONOMIALS, design_state
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import mixing_matrix, rotor_thrusts
from refgov.quadrotor.tilt_loop import tilt_design_state
from refgov.flight.simulation import SimulationResult, _check_vector
from refgov.quadrotor.flat_output import Trajectory

__all__ = ["RK4_STEP_S", "NONLINEAR_INNER_RATE_HZ", "fly_design", "fly_nonlinear", "kernels"]

#: Step of the fixed-step Runge-Kutta integration of the nonlinear plant, s: two per 1 ms inner
#: sample. Measured on governed paper-c (20 s) against ``solve_ivp`` (rtol 1e-8, atol 1e-10):
#: 1.4e-11 in state still air, 5.6e-11 in Dryden wind (0.25 ms: 2.2e-11; 1 ms: 5.0e-11), i.e. the
#: reference's own error; the test holds it to 1e-6.
RK4_STEP_S: float = 0.5e-3

#: Rate of the nonlinear plant's sampled inner loop in compiled flights (and in campaigns), Hz.
NONLINEAR_INNER_RATE_HZ: float = 1000.0


@functools.cache
def kernels() -> Any:
    """The compiled kernels module (imports numba; a ConfigError naming ``refgov[fast]`` without it).

    The first call in a process says when numba is about to compile the loops; later calls
    return the module (a campaign worker asks once per flight)."""
    require("numba", "fast", "A compiled flight loop")  # raises (and is not cached) without numba
    from refgov.flight import _compiled_kernels as _kernels

    announce_compiling("the flight loops", _kernels.design_loop, _kernels.nonlinear_loop)
    return _kernels


def loops_are_cold() -> bool:
    """Whether :func:`kernels` would compile the loops here (numba's cache has neither; False
    without numba): a campaign then lets one worker compile them before the others load them."""
    from refgov.base.extras import available, numba_cache_is_cold

    if not available("numba"):
        return False
    from refgov.flight import _compiled_kernels as _kernels

    return numba_cache_is_cold(_kernels.design_loop, _kernels.nonlinear_loop)


def tilt_kernels() -> Any:
    """The compiled tilt-loop flight (imports numba; a ConfigError naming ``refgov[fast]`` without it)."""
    require("numba", "fast", "A compiled flight loop")
    from refgov.flight import _compiled_tilt

    return _compiled_tilt


def judging() -> Any:
    """The compiled judging module (imports numba; a ConfigError naming ``refgov[fast]`` without it)."""
    require("numba", "fast", "The compiled judging of a flight")
    from refgov.flight import _compiled_judging as _judging

    return _judging


class _JudgingSources(NamedTuple):
    """What judging a design flight between samples reads from the library, per vehicle.

    At each point the kernel computes the outputs ``[s, v][sources]``: the design state of
    :func:`design_state` first (``z_i = [s, v][sources[i]]``, ``i < 8``), then pitch, roll and
    the states the wind's collective term reads, when not already among them.
    """

    sources: np.ndarray  # (n_out,) indices into [s (8), v (2)]
    o_theta: int  # the outputs that are pitch and roll
    o_phi: int
    wind_out: np.ndarray  # (n_w,) the outputs y the wind term is linear in, and its
    wind_Q: np.ndarray  # (n_w, 2) coefficients: the term is sum_n,b wind_Q[n, b] y_n w_b, N
    C: np.ndarray  # (4, K) the wrench polynomial's coefficients, rows [m c, tau1, tau2, tau3]
    factor_start: np.ndarray  # its monomials over z as factor lists (_judging.design_intersample_excess)
    factor_var: np.ndarray
    factor_power: np.ndarray
    Minv: np.ndarray  # (4, 4) M_eff^{-1}, Eq. (32)


@functools.lru_cache(maxsize=16)
def _judging_sources(params: QuadrotorParameters) -> _JudgingSources:
    """The :class:`_JudgingSources` of a vehicle: :func:`wrench_polynomial` (the polynomial
    ``thrust.wrench`` evaluates), :func:`design_state`, :func:`wind_collective_term` (bilinear in
    ``(s, w)``, so its coefficients are its values at unit vectors) and :func:`mixing_matrix`."""
    z_from = design_state(np.arange(8.0), np.array([8.0, 9.0])).astype(np.int64)  # z_i = [s, v][z_from[i]]
    wind_Q = wind_collective_term(params, np.eye(8)[:, None, :], np.eye(2)[None, :, :])  # (8, 2)
    wind_states = [int(a) for a in np.flatnonzero(np.any(wind_Q != 0.0, axis=1))]
    sources = [int(i) for i in z_from]
    for a in [ITHETA, IPHI, *wind_states]:
        if a not in sources:
            sources.append(a)
    wrench = wrench_polynomial(params)
    powers = np.asarray(wrench.exponents, dtype=np.int64)
    nonzero = powers != 0  # each monomial's factors, in the order evaluate_polynomial multiplies them
    found = _JudgingSources(
        sources=np.array(sources, dtype=np.int64),
        o_theta=sources.index(ITHETA),
        o_phi=sources.index(IPHI),
        wind_out=np.array([sources.index(a) for a in wind_states], dtype=np.int64),
        wind_Q=np.ascontiguousarray(wind_Q[wind_states]),
        C=np.ascontiguousarray(wrench.coefficients, dtype=float),
        factor_start=np.concatenate([[0], np.cumsum(np.count_nonzero(nonzero, axis=1))]).astype(np.int64),
        factor_var=np.ascontiguousarray(np.nonzero(nonzero)[1], dtype=np.int64),
        factor_power=np.ascontiguousarray(powers[nonzero]),
        Minv=np.linalg.inv(mixing_matrix(params)),
    )
    for a in found:
        if isinstance(a, np.ndarray):
            a.setflags(write=False)  # shared between flights
    return found


def _fraction_maps(plant: DesignPlant, src: _JudgingSources, frac: np.ndarray, n_u: int) -> np.ndarray:
    """``L`` of :func:`refgov.flight._compiled_judging.judge_block`: ``[s, v]`` at each fraction
    of ``Ts`` as a linear map of ``[s_k, u_k]`` (the plant's exact transitions), at the judged
    outputs, (8 + n_u, n_out, n_sub)."""
    Ts = plant.params.Ts
    pairs = [plant.transition(f * Ts) for f in np.asarray(frac, dtype=float)]
    full = np.zeros((len(pairs), 10, 8 + n_u))
    for j, (Phi, Gamma) in enumerate(pairs):
        full[j, :8, :8], full[j, :8, 8:] = Phi, Gamma
    full[:, 8, 8], full[:, 9, 9] = 1.0, 1.0
    return np.ascontiguousarray(full[:, src.sources, :].transpose(2, 1, 0))


def _envelope(params: QuadrotorParameters) -> tuple[float, float, float, float]:
    """``(T_max, theta_max, phi_max, tilt_max)``, ``tilt_max = inf`` without a tilt limit."""
    return (float(params.T_max), float(params.theta_max), float(params.phi_max),
            math.inf if params.tilt_max is None else float(params.tilt_max))


def _wind_coefficients(src: _JudgingSources, W: np.ndarray | None, N: int) -> tuple[np.ndarray, np.ndarray]:
    """``(wind_out, wind_q)`` of the judging kernels: none in still air (``W`` None)."""
    if W is None:
        return src.wind_out[:0], np.zeros((0, N))
    return src.wind_out, np.ascontiguousarray(src.wind_Q @ W.T)


def _design_intersample_excess(plant: DesignPlant, S: np.ndarray, V: np.ndarray,
                               W: np.ndarray | None) -> Callable[[np.ndarray], float]:
    """``intersample_excess(frac)`` of a design flight: the maximum of ``envelope_excess`` over
    what ``plant.record(S, V).intersample(frac)`` gives (states, Eq. (34) thrusts), compiled and
    without those arrays.

    The states at ``t_k + f Ts`` are ``Phi_f s_k + Gamma_f u_k`` with the plant's own exact
    transitions (:meth:`DesignPlant.transition`), ``u_k = [v_k, w_k]`` with ``W`` (N, 2) the wind
    held per sample (None: still air); the rest is :func:`_judging_sources`.
    """
    params = plant.params

    def intersample_excess(frac: np.ndarray) -> float:
        src = _judging_sources(params)
        S_ = np.ascontiguousarray(S, dtype=float)
        U = np.ascontiguousarray(V if W is None else np.hstack([V, W]), dtype=float)
        L = _fraction_maps(plant, src, frac, U.shape[1])
        wind_out, wind_q = _wind_coefficients(src, W, S_.shape[0])
        return float(judging().design_intersample_excess(
            L, S_, U, src.C, src.factor_start, src.factor_var, src.factor_power, src.Minv,
            wind_out, wind_q, src.o_theta, src.o_phi, *_envelope(params),
        ))

    return intersample_excess


class _DesignTables(NamedTuple):
    """What every compiled design flight of one vehicle (in still air, or in a wind) hands the
    loop besides its own arrays."""

    plant: DesignPlant  # for its transitions only: they depend on whether there is wind, not which
    Phi: np.ndarray
    Gamma: np.ndarray
    judging: tuple[np.ndarray, ...]  # design_loop's judging tables, at INTERSAMPLE_POINTS points
    o_angles: tuple[int, int]
    envelope: tuple[float, float, float, float]


# By (id(params), windy): the parameters object itself is kept with its tables and compared by
# identity, as equal parameters may still differ in the sign of a zero.
_DESIGN_TABLES: dict[tuple[int, bool], tuple[QuadrotorParameters, _DesignTables]] = {}


def _design_tables(params: QuadrotorParameters, wind: Any) -> _DesignTables:
    """The :class:`_DesignTables` of ``params`` in still air (``wind`` None) or in a wind, built
    by the first flight that needs them (a DesignPlant and its transitions cost ~0.2 ms)."""
    key = (id(params), wind is not None)
    hit = _DESIGN_TABLES.get(key)
    if hit is not None and hit[0] is params:
        return hit[1]
    plant = DesignPlant(params, wind=wind)
    Phi, Gamma = plant.transition(params.Ts)
    src = _judging_sources(params)
    frac = intersample_fractions(INTERSAMPLE_POINTS)
    L = _fraction_maps(plant, src, frac, Gamma.shape[1])
    tables = _DesignTables(
        plant=plant, Phi=np.ascontiguousarray(Phi), Gamma=np.ascontiguousarray(Gamma),
        judging=(L, src.C, judging().single_coordinates(src.factor_start, src.factor_var, src.factor_power),
                 src.factor_start, src.factor_var, src.factor_power, src.Minv,
                 src.wind_out if wind is not None else src.wind_out[:0]),
        o_angles=(src.o_theta, src.o_phi), envelope=_envelope(params),
    )
    if len(_DESIGN_TABLES) >= 16:
        _DESIGN_TABLES.clear()
    _DESIGN_TABLES[key] = (params, tables)
    return tables


def _design_record(plant: DesignPlant, S: np.ndarray, V: np.ndarray, W: np.ndarray | None,
                   wind: Any = None, wind_q: np.ndarray | None = None,
                   excess: float | None = None) -> FlightRecord:
    """:meth:`DesignPlant.record` of a compiled flight: the same fields, the Eq. (34) thrusts at
    the samples compiled (:func:`refgov.flight._compiled_judging.design_sample_thrusts`, the
    same to round-off), ``W`` the wind the loop held (None: still air; ``wind`` the Wind it came
    from, default the plant's) and ``intersample_excess`` compiled: ``excess`` (the loop's own,
    judged as it flew) at :data:`INTERSAMPLE_POINTS` points, a pass over the flight at other
    fractions; ``intersample`` as the plant's own (NumPy, on demand)."""
    params, Ts = plant.params, plant.params.Ts
    src = _judging_sources(params)
    U = V if W is None else np.hstack([V, W])
    wind_out = src.wind_out if W is not None else src.wind_out[:0]
    if wind_q is None:
        wind_out, wind_q = _wind_coefficients(src, W, S.shape[0])
    T = np.empty((S.shape[0], 4))
    judging().design_sample_thrusts(S, U, src.sources, src.C, src.factor_start, src.factor_var,
                                    src.factor_power, src.Minv, wind_out, wind_q, T)
    fields: dict[str, Any] = {}
    if W is not None:  # wind_fields' entries, from the wind the loop held (the plant's record too)
        fields = {"wind": W, "wind_spec": str((plant.wind if wind is None else wind).spec.text),
                  "max_wind_mps": float(np.max(np.abs(W), initial=0.0))}

    def intersample(frac: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # DesignPlant.record's
        pairs = [plant.transition(f * Ts) for f in np.asarray(frac, dtype=float)]
        Phi = np.stack([p[0] for p in pairs])  # (n_sub, 8, 8)
        Gam = np.stack([p[1] for p in pairs])  # (n_sub, 8, inputs)
        states = np.einsum("jab,kb->kja", Phi, S) + np.einsum("jab,kb->kja", Gam, U)
        held = None if W is None else W[:, None, :]
        return states, rotor_thrusts(params, states, V[:, None, :], held)

    judged = _design_intersample_excess(plant, S, V, W)
    if excess is not None:
        default = intersample_fractions(INTERSAMPLE_POINTS)

        def intersample_excess(frac: np.ndarray) -> float:
            asked = np.asarray(frac, dtype=float)
            if asked.shape == default.shape and np.array_equal(asked, default):
                return excess
            return judged(asked)
    else:
        intersample_excess = judged
    return FlightRecord(thrusts=T, intersample=intersample,
                        intersample_excess=intersample_excess, **fields)


def _whole(name: str, value: float) -> int:
    n = round(value)
    if n < 1 or abs(value - n) > 1e-9 * max(1.0, abs(value)):
        raise ConfigError(f"'{name}' must divide the sample time into a whole number of steps, got {value!r} steps.")
    return int(n)


def _samples(params: QuadrotorParameters, duration: float) -> int:
    if isinstance(duration, bool) or not isinstance(duration, (int, float, np.integer, np.floating)):
        raise ConfigError(f"'duration' must be a number of seconds, got {duration!r}.")
    N = int(round(float(duration) / params.Ts)) if math.isfinite(float(duration)) else 0
    if N < 1:
        raise ConfigError(f"'duration' = {duration!r} s is shorter than one sample (Ts = {params.Ts} s).")
    return N


def _start(policy: Any, params: QuadrotorParameters, trajectory: Trajectory, s0: np.ndarray,
           N: int, flat: Any = None) -> tuple[np.ndarray, Any, np.ndarray, np.ndarray, np.ndarray, Any, Any]:
    """What ``simulate`` computes before its loop: sample times, flat outputs (``flat``: the
    caller's ``trajectory.flat(t)``, when it has them), feedforward, gains and ``v_nom(0)``; the
    governor's kernel arguments (None without a policy, placeholders when it steps in C) and its
    C step (the ctypes ``refgov_step`` of a float64 export, or None)."""
    Ts = params.Ts
    t = np.arange(N) * Ts
    if flat is None:
        flat = trajectory.flat(t)
    elif np.shape(flat.pos) != (N, 2):
        raise ConfigError(f"'flat' must hold the trajectory at the flight's {N} samples.")
    ff = np.ascontiguousarray(reference_feedforward(params, flat) / params.k1)  # (N, 2)
    Gs = np.ascontiguousarray(reference_state_gains(params) / params.k1)  # (2, 8)
    v_nom0 = Gs @ s0 + ff[0]  # Eqs. (22), (30) divided by k1, as simulate computes it
    if policy is None:
        return t, flat, ff, Gs, v_nom0, None, None
    compiled = getattr(policy, "c_governor", None)
    if compiled is not None:
        if compiled.precision != "float64":
            raise ConfigError("A compiled flight steps a C export in float64 only (backend 'c', "
                              "not 'c-float32').")
        return t, flat, ff, Gs, v_nom0, _placeholders(), compiled.step_function
    governor = getattr(policy, "governor", None)
    args = governor.kernel_arguments() if governor is not None else None
    if args is None:
        raise ConfigError("A compiled flight needs an EnvelopeGovernor with the numba backend "
                          "(refgov[fast]) or the C backend.")
    return t, flat, ff, Gs, v_nom0, args, None


def _reset(policy: Any, t0: float, s0: np.ndarray, v_nom0: np.ndarray) -> tuple[np.ndarray, float]:
    if policy is None:
        return v_nom0.copy(), 1.0
    v0 = np.asarray(policy.reset(t0, s0.copy(), v_nom0.copy()), dtype=float)
    return v0, float(policy.initial_kappa)


def _placeholders() -> tuple[tuple[Any, ...], tuple[Any, ...], tuple[Any, ...], np.ndarray]:
    """Typed stand-ins for the kernel arguments of an ungoverned flight (never read)."""
    i, f = np.zeros(1, dtype=np.int64), np.zeros(1)
    arrays = (i, i, f, f, i, i, i, i, i, i, f, i, f, f)
    cache = (f, i, f, i)
    settings = (False, 1e-6, 1, 1, 2.0, 1e-9, 1e-9, 1e-12, 1e-15)
    return arrays, cache, settings, np.zeros(2, dtype=np.int64)


def fly_design(
    params: QuadrotorParameters,
    trajectory: Trajectory,
    s0: Any,
    duration: float,
    policy: Any = None,
    *,
    wind: Any = None,
    scenario: str | None = None,
    flat: Any = None,
) -> SimulationResult:
    """The flight ``simulate(params, trajectory, s0, duration, policy, plant=DesignPlant(params,
    wind=wind))`` gives, with the loop compiled.

    Parameters
    ----------
    params : QuadrotorParameters
    trajectory : Trajectory
    s0 : array_like, shape (8,)
        Engine state at t = 0.
    duration : float
        s (``round(duration / Ts)`` samples).
    policy : EnvelopeGovernor, optional
        The governor (its numba backend); None flies the nominal reference (``kappa = 1``).
    wind : refgov.flight.wind.Wind, optional
        Held at its value at each sample's start, as the design plant does.
    scenario : str, optional
        Recorded in the result.
    flat : FlatOutput, optional
        ``trajectory.flat(t)`` at the flight's samples ``t = k Ts``, when the caller has it
        (a campaign flight computes it once); default: computed here.

    Returns
    -------
    SimulationResult
        Its record is the design plant's own (:meth:`DesignPlant.record`: Eq. (34) thrusts and
        the exact states between samples), with the thrusts at the samples and
        ``intersample_excess`` compiled (:func:`_design_record`).

    Raises
    ------
    ConfigError
        On bad input, or a policy that is not a governor with the numba backend.
    refgov.base.errors.InfeasibleStartError
        From the governor's start-up, as in ``simulate``.
    """
    k = kernels()
    s0 = _check_vector("s0", s0, 8)
    N = _samples(params, duration)
    tables = _design_tables(params, wind)
    t, flat, ff, Gs, v_nom0, args, c_step = _start(policy, params, trajectory, s0, N, flat)
    wall0 = time.perf_counter()  # as simulate: the loop, the reset and the wind included
    W = np.asarray(wind.velocity(t), dtype=float) if wind is not None else np.zeros((N, 2))
    v0, kappa0 = _reset(policy, float(t[0]), s0, v_nom0)
    arrays, cache, settings, stats = args if args is not None else _placeholders()
    S, V, Vn, K = np.empty((N, 8)), np.empty((N, 2)), np.empty((N, 2)), np.empty(N)
    Vn[0], K[0] = v_nom0, kappa0
    _, wind_q = _wind_coefficients(_judging_sources(params), W if wind is not None else None, N)
    s_end, inadmissible, excess = k.design_loop(
        tables.Phi, tables.Gamma, np.ascontiguousarray(W), Gs, ff,
        s0, v0, policy is not None, c_step, arrays, cache, settings, stats, S, V, Vn, K,
        tables.judging, wind_q, tables.o_angles, tables.envelope,
    )
    wall = time.perf_counter() - wall0
    if policy is not None:
        policy.inadmissible_steps = int(inadmissible)
    record = _design_record(tables.plant, S, V, W if wind is not None else None, wind=wind,
                            wind_q=wind_q, excess=float(excess))
    return SimulationResult(
        params=params, trajectory=trajectory, t=t, s=S, v=V, v_nom=Vn, kappa=K,
        ref=np.asarray(flat.pos, dtype=float), record=record,
        step_seconds=np.full(N, np.nan), wall_seconds=wall, s_end=np.array(s_end),
        governor=str(getattr(policy, "label", "none")), scenario=scenario, plant="design",
    )


def _dense_layout(Ts: float, n_inner: int, n_rk: int, points: int) -> tuple[np.ndarray, ...]:
    """Where the dense points ``t_k + j Ts / (points + 1)`` fall: RK step, fraction, inner piece."""
    frac = intersample_fractions(points)
    tau = frac * Ts
    h_rk, h_inner = Ts / (n_inner * n_rk), Ts / n_inner
    step = np.minimum(np.floor(tau / h_rk).astype(np.int64), n_inner * n_rk - 1)
    theta = tau / h_rk - step
    # the thrust held on the inner piece containing tau (as NonlinearPlant's dense output)
    piece = np.minimum((tau / h_inner).astype(np.int64), n_inner - 1)
    return frac, step, theta, piece


def fly_nonlinear(
    params: QuadrotorParameters,
    trajectory: Trajectory,
    s0: Any,
    duration: float,
    policy: Any = None,
    *,
    wind: Any = None,
    inner_rate_hz: float | None = None,
    step_s: float = RK4_STEP_S,
    intersample_points: int = INTERSAMPLE_POINTS,
    scenario: str | None = None,
    flat: Any = None,
    **inner: Any,
) -> SimulationResult:
    """The flight on ``make_plant("nonlinear", params, inner_rate_hz=..., wind=...)``, compiled,
    with fixed-step RK4 in place of ``solve_ivp``.

    Parameters
    ----------
    params, trajectory, s0, duration, policy, wind, scenario, flat
        As for :func:`fly_design`; the wind acts on ``v - w`` at every stage time.
    inner_rate_hz : float or None
        Rate of the sampled inner loop, Hz (``Ts * rate`` a whole number). None (default): the
        paper loop at ``NONLINEAR_INNER_RATE_HZ``, the tilt loop continuous (evaluated at every
        RK stage); a rate samples the tilt loop too (what a design with that ``inner_rate_hz``
        covers).
    step_s : float
        Runge-Kutta step, s; must divide the inner loop's period (a sampled tilt loop faster
        than ``1 / step_s`` steps at its own period).
    intersample_points : int
        Dense points per interval kept for :meth:`SimulationResult.intersample` (cubic Hermite
        on the RK step that holds them, with the thrust commanded on that inner piece, as the
        ``solve_ivp`` path reports); other counts are refused there.
    **inner
        Options of :class:`refgov.flight.plants.nonlinear.InnerLoop`: ``thrust_law``, ``rate_feedback``,
        ``z_ref``, ``k_z``, ``k_vz``, ``k_psi``, ``k_r``, ``inner_loop``.

    Returns
    -------
    SimulationResult
        Record: commanded and applied rotor thrusts, native states, the dense output (and its
        largest envelope excess, ``intersample_excess``, compiled), the wind.

    Raises
    ------
    ConfigError
        On bad input or options, or a vehicle with a motor lag (``params.tau_m``).
    refgov.base.errors.RefgovError
        When the vehicle tips over (the Euler angles reach their singularity) or the state stops
        being finite, with the message of the ``solve_ivp`` plant.
    """
    if params.tau_m is not None:
        raise ConfigError(f"The compiled rigid body has ideal rotors: a vehicle with tau_m = {params.tau_m:g} s "
                          "flies on the solve_ivp plant (make_plant('nonlinear', ...)).")
    kern = kernels()
    s0 = _check_vector("s0", s0, 8)
    N = _samples(params, duration)
    Ts = params.Ts
    try:
        loop = InnerLoop(params, **inner)
    except TypeError as exc:
        raise ConfigError(f"Bad option for the nonlinear inner loop: {exc}.") from None
    tilt_sampled = loop.law == "tilt" and inner_rate_hz is not None
    if inner_rate_hz is None:
        inner_rate_hz = NONLINEAR_INNER_RATE_HZ
    if isinstance(inner_rate_hz, bool) or not isinstance(inner_rate_hz, (int, float)) \
            or not (math.isfinite(inner_rate_hz) and inner_rate_hz > 0):
        raise ConfigError(f"'inner_rate_hz' must be a positive number, got {inner_rate_hz!r}.")
    if isinstance(step_s, bool) or not isinstance(step_s, (int, float)) or not step_s > 0:
        raise ConfigError(f"'step_s' must be a positive number of seconds, got {step_s!r}.")
    hold_steps = 0
    if tilt_sampled:  # the law at the inner samples, held over hold_steps RK steps
        n_hold = _whole("inner_rate_hz", Ts * float(inner_rate_hz))
        hold_steps = max(1, round(Ts / n_hold / float(step_s)))
        n_rk = n_hold * hold_steps
        inner_rate_hz = 1.0 / Ts
    elif loop.law == "tilt":  # continuous: the law at every RK stage, one "inner piece"
        inner_rate_hz = 1.0 / Ts
    n_inner = _whole("inner_rate_hz", Ts * float(inner_rate_hz))
    if not tilt_sampled:
        n_rk = _whole("step_s", Ts / n_inner / float(step_s))
    if isinstance(intersample_points, bool) or not isinstance(intersample_points, (int, np.integer)) \
            or intersample_points < 1:
        raise ConfigError(f"'intersample_points' must be a positive integer, got {intersample_points!r}.")
    frac, d_step, d_theta, d_piece = _dense_layout(Ts, n_inner, n_rk, int(intersample_points))
    p = params
    body = np.array([p.m, p.g, p.d_x, p.d_y, p.J_xx, p.J_yy, p.J_zz])
    loop_settings = np.array([
        1.0 if loop.thrust_law == "eq10" else 0.0, 1.0 if loop.rate_feedback == "euler" else 0.0,
        loop.z_ref, loop.k_z, loop.k_vz, loop.k_psi, loop.k_r,
    ])
    M = mixing_matrix(p)
    Minv = np.linalg.inv(M)
    C = np.ascontiguousarray(loop._wrench)  # wrench_polynomial(params).coefficients
    exponents = np.ascontiguousarray(MONOMIALS, dtype=np.int64)

    t, flat, ff, Gs, v_nom0, args, c_step = _start(policy, params, trajectory, s0, N, flat)
    wall0 = time.perf_counter()  # as simulate: the loop, the reset and the wind included
    n_total = N * n_inner * n_rk
    if wind is not None:
        stage_t = np.arange(2 * n_total + 1) * (0.5 * Ts / (n_inner * n_rk))
        W = np.ascontiguousarray(wind.velocity(stage_t), dtype=float)
    else:
        W = np.zeros((1, 2))
    X0 = engine_to_native(s0, loop.z_ref)
    s_start = native_to_engine(X0)
    if loop.law == "tilt":  # the governor sees the tilt coordinates, as simulate gives them
        s_start = tilt_design_state(X0)
        v_nom0 = Gs @ s_start + ff[0]
    v0, kappa0 = _reset(policy, float(t[0]), s_start, v_nom0)
    arrays, cache, settings, stats = args if args is not None else _placeholders()
    S, V, Vn, K = np.empty((N, 8)), np.empty((N, 2)), np.empty((N, 2)), np.empty(N)
    Xn, T_cmd, T_app = np.empty((N, 12)), np.empty((N, 4)), np.empty((N, 4))
    n_sub = int(intersample_points)
    dense_S, dense_T = np.empty((N, n_sub, 8)), np.empty((N, n_sub, 4))
    Vn[0], K[0] = v_nom0, kappa0
    G = None
    if loop.law == "tilt":
        G = np.empty((N, 8))
        X_end, inadmissible, flown, status = tilt_kernels().tilt_loop(
            Gs, ff, X0, v0, policy is not None, c_step, arrays, cache, settings, stats,
            C, exponents, np.array([loop.z_ref, loop.k_z, loop.k_vz, loop.k_psi, loop.k_r]), body,
            np.ascontiguousarray(p.A), np.ascontiguousarray(p.B), M, Minv, float(p.T_max), float(Ts),
            n_rk, hold_steps, W, wind is not None, d_step, d_theta, S, G, V, Vn, K, Xn, T_cmd, T_app,
            dense_S, dense_T,
        )
    else:
        X_end, inadmissible, flown, status = kern.nonlinear_loop(
            Gs, ff, X0, v0, policy is not None, c_step, arrays, cache, settings, stats,
            C, exponents, loop_settings, body, np.ascontiguousarray(p.A), np.ascontiguousarray(p.B),
            M, Minv, float(p.T_max), float(Ts), n_inner, n_rk, W, wind is not None,
            d_step, d_theta, d_piece, S, V, Vn, K, Xn, T_cmd, T_app, dense_S, dense_T,
        )
    wall = time.perf_counter() - wall0
    if status == kern.STATUS_TIPPED_OVER:
        raise RefgovError(
            f"The nonlinear plant tipped over (pitch {math.degrees(X_end[7]):.1f} deg, roll "
            f"{math.degrees(X_end[6]):.1f} deg): the Euler angles are singular."
        )
    if status != kern.STATUS_OK:
        raise RefgovError(f"The 'nonlinear' plant returned a non-finite state at t = {flown * Ts:.6g} s.")
    if policy is not None:
        policy.inadmissible_steps = int(inadmissible)

    def intersample(asked: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        asked = np.asarray(asked, dtype=float)
        if asked.shape != frac.shape or not np.allclose(asked, frac, rtol=0.0, atol=1e-12):
            raise ConfigError(
                f"This compiled flight kept its dense output at {frac.size} points per interval; "
                f"fly it with intersample_points={asked.size} (or with simulate) for others."
            )
        return dense_S, dense_T

    def intersample_excess(asked: np.ndarray) -> float:
        states, thrusts = intersample(asked)  # the kept dense output, not a copy
        return float(judging().max_envelope_excess(states, thrusts, ITHETA, IPHI, float(p.T_max),
                                                   float(p.theta_max), float(p.phi_max),
                                                   math.inf if p.tilt_max is None else float(p.tilt_max)))

    record = FlightRecord(thrusts=T_cmd, applied=T_app, native_states=Xn, intersample=intersample,
                          intersample_excess=intersample_excess, **wind_fields(wind, N, Ts))
    return SimulationResult(
        params=params, trajectory=trajectory, t=t, s=S, v=V, v_nom=Vn, kappa=K,
        ref=np.asarray(flat.pos, dtype=float), record=record,
        step_seconds=np.full(N, np.nan), wall_seconds=wall, s_end=native_to_engine(X_end),
        governor=str(getattr(policy, "label", "none")), scenario=scenario, plant="nonlinear",
        design_states=G,
    )
