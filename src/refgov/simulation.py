"""Sample-and-hold simulation of the governed quadrotor.

At each sample ``t_k = k Ts`` the engine computes the nominal reference ``v_nom = [r2, r1] / k1``
(Eqs. 22, 30) from the sampled state, asks a :class:`ReferencePolicy` (a reference governor, or
:class:`NominalPolicy`) for the reference ``v_k`` to apply, holds it until ``t_{k+1}`` and advances
the linear closed loop ``s' = F s + G v`` (:func:`refgov.quadrotor.model.plant_closed_loop`) by
its exact discretisation (one matrix exponential of the augmented ``[s; v]`` generator).

With ``plant=`` another :class:`refgov.plants.base.Plant` (the full nonlinear rigid body, RotorPy)
replaces that step: the governor still runs every ``Ts`` on the state the plant measures, and the
plant flies its own dynamics and inner loop over the interval. The design plant (``plant=None``)
keeps its fast path, with no per-sample overhead.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, Protocol, runtime_checkable

import numpy as np
from scipy.linalg import expm

from refgov.constants import VIOLATION_TOL
from refgov.errors import ConfigError, RefgovError
from refgov.plants.base import Plant, PlantInterval
from refgov.plants.design import DesignPlant
from refgov.quadrotor.control import reference_feedforward, reference_state_gains
from refgov.quadrotor.model import augmented_generator
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import envelope_violation, rotor_thrusts
from refgov.trajectories import Trajectory

__all__ = ["ReferencePolicy", "NominalPolicy", "SimulationResult", "simulate", "ACTIVE_KAPPA_TOL"]

#: A sample counts as governed when ``kappa < 1 - ACTIVE_KAPPA_TOL``.
ACTIVE_KAPPA_TOL: float = 1e-9
#: Length of the final window of the tracking metrics, s.
FINAL_WINDOW_S: float = 5.0
#: Points per hold interval used for ``max_intersample_violation`` in the summary.
INTERSAMPLE_POINTS: int = 10


@runtime_checkable
class ReferencePolicy(Protocol):
    """What decides the reference applied at each sample (a reference governor or the nominal).

    Methods
    -------
    reset(t0, s0, v_nom0) -> v0
        Start a run at time ``t0`` (s) from plant state ``s0`` (8,) with nominal reference
        ``v_nom0`` (2,); return the reference ``v0`` (2,) applied on ``[t0, t0 + Ts)`` (the paper's
        initialisation step).
    step(t, s, v_nom) -> (v, kappa)
        At a later sample: return the reference ``v`` (2,) to hold until the next sample and the
        governor's ``kappa`` in [0, 1] (1 = nominal passed unchanged).

    Optional attributes
    -------------------
    label : str
        Name recorded as :attr:`SimulationResult.governor`.
    initial_kappa : float
        Read after ``reset``: the ``kappa`` recorded at sample 0. When absent, it is 1 if
        ``v0`` equals ``v_nom0`` and 0 otherwise.
    last_step_seconds : float
        Set by ``reset`` and ``step`` to their own measured cost, s; when present (and not None)
        it is recorded instead of the engine's ``time.perf_counter`` measurement around the call.
    """

    def reset(self, t0: float, s0: np.ndarray, v_nom0: np.ndarray) -> np.ndarray:
        """Initialise the policy and return the first reference (2,)."""
        ...

    def step(self, t: float, s: np.ndarray, v_nom: np.ndarray) -> tuple[np.ndarray, float]:
        """Return the reference to apply from ``t`` on and its ``kappa``."""
        ...


class NominalPolicy:
    """No governor: the nominal reference is applied unchanged (``kappa = 1``)."""

    label: str = "none"
    initial_kappa: float = 1.0

    def reset(self, t0: float, s0: np.ndarray, v_nom0: np.ndarray) -> np.ndarray:
        """Return ``v_nom0``."""
        return v_nom0

    def step(self, t: float, s: np.ndarray, v_nom: np.ndarray) -> tuple[np.ndarray, float]:
        """Return ``(v_nom, 1.0)``."""
        return v_nom, 1.0


def _transition(params: QuadrotorParameters, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact transition over ``h`` s with ``v`` held: ``s(t+h) = Phi s(t) + Gamma v``."""
    E = expm(augmented_generator(params) * h)
    return E[:8, :8], E[:8, 8:]


@dataclasses.dataclass
class SimulationResult:
    """Everything a run logged, one row per sample ``t_k = k Ts``, ``k = 0 .. N-1`` (SI, rad).

    Attributes
    ----------
    params : QuadrotorParameters
    trajectory : Trajectory
    t : ndarray, shape (N,)
        Sample times, s.
    s : ndarray, shape (N, 8)
        Plant state ``[x, y, v_x, theta, q, v_y, phi, p]`` at ``t_k``.
    v : ndarray, shape (N, 2)
        Reference ``[v_lon, v_lat]`` applied (held) on ``[t_k, t_k + Ts)``, m/s.
    v_nom : ndarray, shape (N, 2)
        Nominal reference ``[r2, r1] / k1`` at ``t_k`` (Eqs. 22, 30), m/s.
    kappa : ndarray, shape (N,)
        Governor's kappa (1 where inactive).
    ref : ndarray, shape (N, 2)
        ``[x_c, y_c]`` at ``t_k``, m.
    thrusts : ndarray, shape (N, 4)
        Rotor thrusts from ``(s_k, v_k)``, the pair the governor checked (Eq. 34), N.
    step_seconds : ndarray, shape (N,)
        Time of each policy call (``reset`` at k = 0, ``step`` after), s; NaN when not recorded.
    wall_seconds : float
        Wall time of the flight loop alone, s.
    s_end : ndarray, shape (8,)
        State at ``t = N Ts`` (after the last hold interval).
    governor : str
        Label of the policy.
    scenario : str or None
        Scenario name, when the run came from one.
    plant : str
        Name of the plant flown (``"design"``, ``"nonlinear"``, ``"rotorpy"``).
    applied_thrusts : ndarray, shape (N, 4), or None
        Rotor thrusts actually applied at ``t_k`` (after saturation), N; None on the design plant,
        where they equal :attr:`thrusts`. On the other plants :attr:`thrusts` holds what the
        inner loop *commanded* at ``t_k`` (before saturation) -- the quantity judged against the
        envelope -- and :attr:`model_thrusts` what Eq. (34) predicts from ``(s_k, v_k)``.
    native_states : ndarray, shape (N, n), or None
        The plant's own full state at ``t_k`` (layout documented by the plant); None on the design
        plant.
    """

    params: QuadrotorParameters
    trajectory: Trajectory
    t: np.ndarray
    s: np.ndarray
    v: np.ndarray
    v_nom: np.ndarray
    kappa: np.ndarray
    ref: np.ndarray
    thrusts: np.ndarray
    step_seconds: np.ndarray
    wall_seconds: float
    s_end: np.ndarray
    governor: str = "none"
    scenario: str | None = None
    plant: str = "design"
    applied_thrusts: np.ndarray | None = None
    native_states: np.ndarray | None = None
    _dense: dict[int, tuple[np.ndarray, np.ndarray]] = dataclasses.field(
        default_factory=dict, repr=False, compare=False
    )
    _intervals: list[PlantInterval] | None = dataclasses.field(default=None, repr=False, compare=False)
    _dense_thrusts: dict[int, np.ndarray] = dataclasses.field(default_factory=dict, repr=False, compare=False)

    @property
    def samples(self) -> int:
        """Number of samples N."""
        return int(self.t.shape[0])

    @property
    def duration(self) -> float:
        """Simulated time ``N Ts``, s."""
        return self.samples * self.params.Ts

    # ------------------------------------------------------------------ inter-sample
    @property
    def model_thrusts(self) -> np.ndarray:
        """Rotor thrusts Eq. (34) predicts from ``(s_k, v_k)`` (what the governor checked), (N, 4), N.

        Equal to :attr:`thrusts` on the design plant.
        """
        return rotor_thrusts(self.params, self.s, self.v)

    @property
    def has_intersample(self) -> bool:
        """Whether :meth:`intersample` is available (always on the design plant; on another
        plant when it gave dense output for every interval)."""
        if self._intervals is None:
            return self.plant == "design"
        return all(iv.dense is not None for iv in self._intervals)

    def intersample(self, n_sub: int) -> tuple[np.ndarray, np.ndarray]:
        """States strictly inside each hold interval.

        Parameters
        ----------
        n_sub : int
            Number of points per interval, at ``t_k + j Ts / (n_sub + 1)``, ``j = 1 .. n_sub``
            (with the samples they form a uniform grid of step ``Ts / (n_sub + 1)``).

        Returns
        -------
        t : ndarray, shape (N, n_sub)
            s.
        s : ndarray, shape (N, n_sub, 8)
            On the design plant the exact solution with ``v_k`` held; on another plant its
            dense output.

        Raises
        ------
        ConfigError
            On a bad ``n_sub``, or when the plant gave no dense output.
        """
        if isinstance(n_sub, bool) or not isinstance(n_sub, (int, np.integer)) or n_sub < 1:
            raise ConfigError(f"'n_sub' must be a positive integer, got {n_sub!r}.")
        n_sub = int(n_sub)
        if n_sub not in self._dense:
            Ts = self.params.Ts
            frac = np.arange(1, n_sub + 1) / (n_sub + 1)
            if self._intervals is None:
                Phis, Gams = zip(*(_transition(self.params, f * Ts) for f in frac))
                Phi = np.stack(Phis)  # (n_sub, 8, 8)
                Gam = np.stack(Gams)  # (n_sub, 8, 2)
                states = np.einsum("jab,kb->kja", Phi, self.s) + np.einsum("jab,kb->kja", Gam, self.v)
            else:
                if not self.has_intersample:
                    raise ConfigError(f"The {self.plant!r} plant gave no dense output between samples.")
                pairs = [iv.dense(frac * Ts) for iv in self._intervals]  # type: ignore[misc]
                states = np.stack([p[0] for p in pairs])
                self._dense_thrusts[n_sub] = np.stack([p[1] for p in pairs])
            self._dense[n_sub] = (self.t[:, None] + frac[None, :] * Ts, states)
        t, s = self._dense[n_sub]
        return t.copy(), s.copy()

    def intersample_thrusts(self, n_sub: int) -> np.ndarray:
        """Rotor thrusts at the points of :meth:`intersample` (``v_k`` held), shape (N, n_sub, 4), N.

        On the design plant from Eq. (34); on another plant what its inner loop commands there
        (before saturation).
        """
        _, s = self.intersample(n_sub)
        if self._intervals is not None:
            return self._dense_thrusts[int(n_sub)].copy()
        return rotor_thrusts(self.params, s, self.v[:, None, :])

    def intersample_violation(self, n_sub: int) -> np.ndarray:
        """Envelope violation at the points of :meth:`intersample`, shape (N, n_sub)."""
        _, s = self.intersample(n_sub)
        T = self.intersample_thrusts(n_sub)
        return envelope_violation(self.params, T, s[..., 3], s[..., 6])

    def max_intersample_violation(self, n_sub: int = INTERSAMPLE_POINTS) -> float | None:
        """Largest envelope excursion strictly between samples (N for thrusts, rad for angles).

        From :meth:`intersample_violation` with ``n_sub`` points per interval; on a plant with no
        dense output, from its inner steps when it reported them (RotorPy); else None.
        """
        if self.has_intersample:
            return float(np.max(self.intersample_violation(n_sub)))
        subs = [iv.substeps for iv in (self._intervals or []) if iv.substeps is not None]
        if not subs:
            return None
        s = np.concatenate([x[1] for x in subs])
        T = np.concatenate([x[2] for x in subs])
        return float(np.max(envelope_violation(self.params, T, s[:, 3], s[:, 6]), initial=0.0))

    # ------------------------------------------------------------------ metrics
    def tracking_error(self) -> np.ndarray:
        """Distance from the drone to the reference ``(x_c, y_c)`` per sample, shape (N,), m."""
        return np.hypot(self.s[:, 0] - self.ref[:, 0], self.s[:, 1] - self.ref[:, 1])

    def constraint_violation(self) -> np.ndarray:
        """Largest envelope violation per sample (0 inside), shape (N,); N for thrusts, rad for angles."""
        return envelope_violation(self.params, self.thrusts, self.s[:, 3], self.s[:, 6])

    def _final_window(self) -> slice:
        n = max(1, min(self.samples, int(round(FINAL_WINDOW_S / self.params.Ts))))
        return slice(self.samples - n, self.samples)

    def summary_metrics(self) -> dict[str, Any]:
        """The DESIGN.md section 6 summary values that the simulation determines.

        Keys: ``scenario, governor, duration_s, samples, governor_active_fraction,
        min_rotor_thrust_N, max_rotor_thrust_N, max_abs_pitch_deg, max_abs_roll_deg, violations,
        max_violation, rms_tracking_error_m, final_mean_radius_m, wall_seconds,
        rg_step_us_median, plant, max_intersample_violation``. The tracking metrics use the last 5 s (or the whole run if shorter);
        the mean radius is about ``trajectory.center`` (the origin if the trajectory has none).
        ``rg_step_us_median`` is the median of the ``step`` calls (sample 0, the reset, excluded),
        in microseconds, or None when no time was recorded. ``max_intersample_violation`` is
        :meth:`max_intersample_violation` (10 points per interval; None when the plant gives no
        output between samples). Thrust metrics use :attr:`thrusts` (on a non-design plant: what
        the inner loop commanded), violations are against the true envelope. Values are plain
        Python types.
        """
        viol = self.constraint_violation()
        win = self._final_window()
        err = self.tracking_error()[win]
        center = np.asarray(getattr(self.trajectory, "center", (0.0, 0.0)), dtype=float)
        radius = np.hypot(self.s[win, 0] - center[0], self.s[win, 1] - center[1])
        steps = self.step_seconds[1:] if self.samples > 1 else self.step_seconds
        steps = steps[np.isfinite(steps)]
        return {
            "scenario": self.scenario,
            "governor": self.governor,
            "duration_s": float(self.duration),
            "samples": self.samples,
            "governor_active_fraction": float(np.mean(self.kappa < 1.0 - ACTIVE_KAPPA_TOL)),
            "min_rotor_thrust_N": float(np.min(self.thrusts)),
            "max_rotor_thrust_N": float(np.max(self.thrusts)),
            "max_abs_pitch_deg": float(np.degrees(np.max(np.abs(self.s[:, 3])))),
            "max_abs_roll_deg": float(np.degrees(np.max(np.abs(self.s[:, 6])))),
            "violations": int(np.count_nonzero(viol > VIOLATION_TOL)),
            "max_violation": float(np.max(viol)),
            "rms_tracking_error_m": float(np.sqrt(np.mean(err**2))),
            "final_mean_radius_m": float(np.mean(radius)),
            "wall_seconds": float(self.wall_seconds),
            "rg_step_us_median": float(np.median(steps) * 1e6) if steps.size else None,
            "plant": self.plant,
            "max_intersample_violation": self.max_intersample_violation(),
        }


def _check_vector(name: str, value: Any, n: int) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"'{name}' must be an array of {n} numbers, got {value!r}.") from None
    if arr.shape != (n,):
        raise ConfigError(f"'{name}' must have shape ({n},), got {arr.shape}.")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"'{name}' must be finite, got {arr}.")
    return arr


def _measured(s: Any, plant: Any, t: float) -> np.ndarray:
    """The plant's measured state as a finite (8,) array, or a RefgovError naming the plant."""
    arr = np.asarray(s, dtype=float)
    if arr.shape != (8,) or not np.all(np.isfinite(arr)):
        name = getattr(plant, "name", type(plant).__name__)
        raise RefgovError(f"The {name!r} plant returned {arr!r} at t = {t:.6g} s; expected 8 finite numbers.")
    return arr.copy()


def simulate(
    params: QuadrotorParameters,
    trajectory: Trajectory,
    s0: np.ndarray,
    duration: float,
    policy: ReferencePolicy | None = None,
    *,
    dense: bool | int = False,
    record_step_times: bool = True,
    scenario: str | None = None,
    plant: Plant | None = None,
) -> SimulationResult:
    """Fly the sample-and-hold closed loop.

    Parameters
    ----------
    params : QuadrotorParameters
    trajectory : Trajectory
        Reference ``(x_c, y_c)``.
    s0 : array_like, shape (8,)
        Initial plant state ``[x, y, v_x, theta, q, v_y, phi, p]`` at t = 0.
    duration : float
        s; the run has ``N = round(duration / Ts)`` samples ``t_k = k Ts``, k = 0 .. N-1.
    policy : ReferencePolicy, optional
        Default :class:`NominalPolicy` (no governor).
    dense : bool or int
        Precompute :meth:`SimulationResult.intersample` with this many points per interval
        (True means 10); False (default) leaves it to be computed on demand.
    record_step_times : bool
        Time each policy call with ``time.perf_counter`` (default True); otherwise NaN.
    scenario : str, optional
        Recorded in the result.
    plant : Plant, optional
        What is flown between samples (:class:`refgov.plants.base.Plant`, e.g. from
        :func:`refgov.plants.make_plant`). None (default) or a :class:`DesignPlant` of the same
        parameters: the exact linear closed loop on the fast path. Another plant is reset to
        ``s0`` and advanced by ``plant.advance(v_k, Ts)``; the governor sees the states it returns.

    Returns
    -------
    SimulationResult

    Raises
    ------
    ConfigError
        On a malformed ``s0`` or a duration shorter than one sample.
    RefgovError
        If the policy returns a reference that is not two finite numbers, or the plant fails.
    """
    s0 = _check_vector("s0", s0, 8)
    if isinstance(duration, bool) or not isinstance(duration, (int, float, np.integer, np.floating)):
        raise ConfigError(f"'duration' must be a number of seconds, got {duration!r}.")
    if not math.isfinite(float(duration)):
        raise ConfigError(f"'duration' must be finite, got {duration!r}.")
    Ts = params.Ts
    N = int(round(float(duration) / Ts))
    if N < 1:
        raise ConfigError(f"'duration' = {duration!r} s is shorter than one sample (Ts = {Ts} s).")
    policy = NominalPolicy() if policy is None else policy
    if isinstance(plant, DesignPlant) and plant.params == params:
        plant = None  # the design plant's fast path
    if plant is not None and not (hasattr(plant, "reset") and hasattr(plant, "advance")):
        raise ConfigError(f"'plant' must have reset(s0) and advance(v, Ts) methods, got {plant!r}.")

    # Everything that does not depend on the state is computed before the loop.
    t = np.arange(N) * Ts
    flat = trajectory.flat(t)
    ff = reference_feedforward(params, flat) / params.k1  # (N, 2)
    Gs = reference_state_gains(params) / params.k1  # (2, 8)
    Phi, Gam = _transition(params, Ts)

    S = np.empty((N, 8))
    V = np.empty((N, 2))
    Vn = np.empty((N, 2))
    K = np.empty(N)
    dt = np.full(N, np.nan)
    clock = time.perf_counter
    own_timer = hasattr(policy, "last_step_seconds")

    intervals: list[PlantInterval] | None = None
    wall0 = clock()
    if plant is None:
        s = s0.copy()
    else:
        s = _measured(plant.reset(s0.copy()), plant, 0.0)
        intervals = []
    for k in range(N):
        S[k] = s
        v_nom = Gs @ s + ff[k]  # Eqs. (22), (30) divided by k1
        Vn[k] = v_nom
        if k == 0:
            c0 = clock()
            v = policy.reset(float(t[0]), s.copy(), v_nom.copy())
            c1 = clock()
            v = np.asarray(v, dtype=float)
            if own_timer and getattr(policy, "last_step_seconds", None) is not None:
                c0, c1 = 0.0, float(policy.last_step_seconds)  # type: ignore[attr-defined]
            kappa = getattr(policy, "initial_kappa", None)
            if kappa is None:
                kappa = 1.0 if np.array_equal(v, v_nom) else 0.0
        else:
            c0 = clock()
            v, kappa = policy.step(float(t[k]), s.copy(), v_nom.copy())
            c1 = clock()
            v = np.asarray(v, dtype=float)
            if own_timer and getattr(policy, "last_step_seconds", None) is not None:
                c0, c1 = 0.0, float(policy.last_step_seconds)  # type: ignore[attr-defined]
        if record_step_times:
            dt[k] = c1 - c0
        if v.shape != (2,) or not (math.isfinite(v[0]) and math.isfinite(v[1])):
            raise RefgovError(f"The reference policy returned {v!r} at t = {t[k]:.6g} s; expected 2 finite numbers.")
        V[k] = v
        K[k] = kappa
        if plant is None:
            s = Phi @ s + Gam @ v  # exact ZOH step of s' = F s + G v
        else:
            s = _measured(plant.advance(v.copy(), Ts), plant, float(t[k]) + Ts)
            rec = getattr(plant, "last_interval", None)
            if rec is not None:
                intervals.append(rec)  # type: ignore[union-attr]
    wall = clock() - wall0

    thrusts = rotor_thrusts(params, S, V)
    applied = native_states = None
    if intervals is not None and len(intervals) == N:
        thrusts = np.array([iv.thrusts for iv in intervals], dtype=float)
        if all(iv.applied is not None for iv in intervals):
            applied = np.array([iv.applied for iv in intervals], dtype=float)
        native_states = np.array([iv.native_state for iv in intervals], dtype=float)
    elif intervals is not None:
        intervals = None  # a plant without interval records: model thrusts, no dense output

    result = SimulationResult(
        params=params,
        trajectory=trajectory,
        t=t,
        s=S,
        v=V,
        v_nom=Vn,
        kappa=K,
        ref=np.asarray(flat.pos, dtype=float),
        thrusts=thrusts,
        step_seconds=dt,
        wall_seconds=wall,
        s_end=s,
        governor=str(getattr(policy, "label", type(policy).__name__)),
        scenario=scenario,
        plant="design" if plant is None else str(getattr(plant, "name", type(plant).__name__)),
        applied_thrusts=applied,
        native_states=native_states,
        _intervals=intervals,
    )
    if dense:
        result.intersample(10 if dense is True else int(dense))
    return result
