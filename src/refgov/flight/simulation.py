"""Sample-and-hold simulation of the governed quadrotor.

At each sample ``t_k = k Ts`` the engine computes the nominal reference ``v_nom = [r2, r1] / k1``
(Eqs. 22, 30) from the sampled state, asks a :class:`ReferencePolicy` (a reference governor, or
:class:`NominalPolicy`) for the reference ``v_k`` to apply, holds it until ``t_{k+1}`` and advances
the linear closed loop ``s' = F s + G v`` (:func:`refgov.quadrotor.model.plant_closed_loop`) by
its exact discretisation (one matrix exponential of the augmented ``[s; v]`` generator).

The plant is any :class:`refgov.flight.plants.base.Plant`: by default the design model itself
(:class:`refgov.flight.plants.design.DesignPlant`, one matrix-vector product per step), or the full
nonlinear rigid body, or RotorPy. The governor runs every ``Ts`` on the state the plant measures,
and the plant flies its own dynamics and inner loop over each interval; after the flight it
reports what it commanded and what happened between samples (:class:`~refgov.flight.plants.base.FlightRecord`).

A 3-D reference (:func:`refgov.quadrotor.flat_output.is_spatial`) also gives an altitude
``z_c(t)``: the engine samples it with ``v_z`` and ``a_z`` every ``Ts`` and hands the sample to
the plant before each interval (``hold_vertical(z_c, v_zc, a_zc)``, held like ``v``), whose
altitude loop follows it, ungoverned (the planar design has no altitude). A plant without
altitude (the planar design plant) refuses such a reference (:func:`require_altitude`).

A plant whose state and reference are not the planar ones says so with a ``layout``
(:class:`refgov.flight.plants.base.StateLayout`): the engine then takes its state size, its
reference size and its nominal reference from it. The 3-D design plant
(:class:`refgov.flight.plants.design_3d.DesignPlant3D`: 12 states, ``v = [v_lon, v_lat, v_zr]``)
flies a 3-D reference so, the altitude governed with the rest (docs/design-3d.md).

This module is long because the one engine keeps its input checks (state, reference, layout,
altitude) and the result's accessors beside its loop, rather than a second engine per layout.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np

from refgov.flight import metrics
from refgov.base.errors import ConfigError, RefgovError, RefgovWarning
from refgov.core.governors.polynomial import GovernorStep
from refgov.flight.metrics import ACTIVE_KAPPA_TOL, INTERSAMPLE_POINTS, intersample_fractions
from refgov.flight.plants.base import FlightRecord, Plant
from refgov.flight.plants.design import DesignPlant
from refgov.base.progress import PROGRESS_EVERY_SAMPLES
from refgov.quadrotor.control import reference_feedforward, reference_state_gains
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import envelope_violation, rotor_thrusts
from refgov.base.resources import DEFAULT_MAX_SAMPLES, check_samples, flight_samples
from refgov.quadrotor.flat_output import Trajectory, is_spatial, vertical_reference

__all__ = ["ReferencePolicy", "NominalPolicy", "SimulationResult", "simulate", "ACTIVE_KAPPA_TOL",
           "require_altitude"]


def require_altitude(plant: Any, trajectory: Any) -> None:
    """Refuse a 3-D ``trajectory`` on a ``plant`` without an altitude channel (``hold_vertical``).

    Raises
    ------
    ConfigError
        One sentence: the planar design model has no altitude, so a reference that climbs needs
        the 3-D design, or a rigid-body plant that follows the altitude ungoverned.
    """
    governs_altitude = getattr(getattr(plant, "layout", None), "references", 2) == 3
    if is_spatial(trajectory) and not callable(getattr(plant, "hold_vertical", None)) and not governs_altitude:
        name = getattr(plant, "name", type(plant).__name__)
        if name == "design":
            raise ConfigError("This reference climbs or descends, and the planar design plant has no "
                              "altitude: fly it on the 3-D design plant (refgov.flight.plants."
                              "design_3d.DesignPlant3D, what refgov simulate picks for a 3-D "
                              "reference), or on the nonlinear or rotorpy plant (the altitude "
                              "followed ungoverned).")
        raise ConfigError(f"This reference climbs or descends, and the {name!r} plant does not follow "
                          "an altitude reference; fly it on the nonlinear or rotorpy plant.")


@runtime_checkable
class ReferencePolicy(Protocol):
    """What decides the reference applied at each sample (a reference governor or the nominal).

    Methods
    -------
    reset(t0, s0, v_nom0) -> v0
        Start a run at time ``t0`` (s) from plant state ``s0`` (8,) with nominal reference
        ``v_nom0`` (2,); return the reference ``v0`` (2,) applied on ``[t0, t0 + Ts)`` (the paper's
        initialisation step).
    step(t, s, v_nom) -> GovernorStep or (v, kappa)
        At a later sample: the reference ``v`` (2,) to hold until the next sample and the
        governor's ``kappa`` in [0, 1] (1 = nominal passed unchanged), as a
        :class:`refgov.core.governors.GovernorStep` (``v, kappa, admissible``, the convention of every
        governor in refgov) or a plain ``(v, kappa)`` pair.

    Attributes
    ----------
    label : str, optional
        Name recorded as :attr:`SimulationResult.governor`.
    initial_kappa : float, optional
        Read after ``reset``: the ``kappa`` recorded at sample 0. When absent, it is 1 if
        ``v0`` equals ``v_nom0`` and 0 otherwise.
    last_step_seconds : float, optional
        Set by ``reset`` and ``step`` to their own measured cost, s; when present (and not None)
        it is recorded instead of the engine's ``time.perf_counter`` measurement around the call.
    """

    def reset(self, t0: float, s0: np.ndarray, v_nom0: np.ndarray) -> np.ndarray:
        """Initialise the policy and return the first reference (2,)."""
        ...

    def step(self, t: float, s: np.ndarray, v_nom: np.ndarray) -> GovernorStep | tuple[np.ndarray, float]:
        """Return the reference to apply from ``t`` on and its ``kappa``."""
        ...


class NominalPolicy:
    """No governor: the nominal reference is applied unchanged (``kappa = 1``).

    A missing nominal reference (non-finite ``v_nom``, as a
    :class:`refgov.quadrotor.trajectories.FailingReference` gives after its failure) is no command the
    inner loop can fly. The nominal controller then holds the last finite reference it applied:
    a sample-and-hold link that receives no new sample keeps the value it holds, so the drone
    settles to the velocity it was last commanded and keeps flying. ``kappa`` stays 1 (no
    governor acted).
    """

    label: str = "none"
    initial_kappa: float = 1.0

    def __init__(self) -> None:
        self._held: np.ndarray | None = None

    def reset(self, t0: float, s0: np.ndarray, v_nom0: np.ndarray) -> np.ndarray:
        """Return ``v_nom0``."""
        self._held = np.array(v_nom0, dtype=float)
        return v_nom0

    def step(self, t: float, s: np.ndarray, v_nom: np.ndarray) -> GovernorStep:
        """Return ``v_nom`` with ``kappa = 1``; the last finite reference when ``v_nom`` is missing."""
        if np.all(np.isfinite(v_nom)) or getattr(self, "_held", None) is None:
            self._held = np.array(v_nom, dtype=float)
            return GovernorStep(v_nom, 1.0, True)
        return GovernorStep(self._held.copy(), 1.0, True)


@dataclasses.dataclass
class SimulationResult:
    """Everything a run logged, one row per sample ``t_k = k Ts``, ``k = 0, ..., N-1`` (SI, rad).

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
        Nominal reference ``[r2, r1] / k1`` at ``t_k`` (Eqs. 22, 30), m/s; NaN where the
        reference stream had failed (:class:`refgov.quadrotor.trajectories.FailingReference`).
    kappa : ndarray, shape (N,)
        Governor's kappa (1 where inactive).
    ref : ndarray, shape (N, 2)
        ``[x_c, y_c]`` at ``t_k``, m (NaN where the reference stream had failed).
    record : FlightRecord
        What the plant reported: commanded (and applied) rotor thrusts, its own states, and its
        output between samples.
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
    design_states : ndarray, shape (N, 8) or (N, 10), or None
        The states the governor saw, when the plant's inner loop is exact in other coordinates
        than :attr:`s` (``inner_loop = "tilt"``: the tilt coordinates, and with motor lag the
        two lag states); None when they are :attr:`s`.
    vertical : ndarray, shape (N, 3), or None
        A 3-D reference's ``[z_c, v_zc, a_zc]`` handed to the plant at ``t_k`` (m, m/s, m/s^2);
        None for a planar one.
    altitude : ndarray, shape (N, 2), or None
        ``[z, v_z]`` the plant flew at ``t_k`` (m, m/s), with a 3-D reference; else None.
    """

    params: QuadrotorParameters
    trajectory: Trajectory
    t: np.ndarray
    s: np.ndarray
    v: np.ndarray
    v_nom: np.ndarray
    kappa: np.ndarray
    ref: np.ndarray
    record: FlightRecord
    step_seconds: np.ndarray
    wall_seconds: float
    s_end: np.ndarray
    governor: str = "none"
    scenario: str | None = None
    plant: str = "design"
    design_states: np.ndarray | None = None
    vertical: np.ndarray | None = None
    altitude: np.ndarray | None = None
    _dense: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = dataclasses.field(
        default_factory=dict, repr=False, compare=False
    )

    @property
    def samples(self) -> int:
        """Number of samples N."""
        return int(self.t.shape[0])

    @property
    def duration(self) -> float:
        """Simulated time ``N Ts``, s."""
        return self.samples * self.params.Ts

    @property
    def thrusts(self) -> np.ndarray:
        """Rotor thrusts commanded at ``t_k`` from ``(s_k, v_k)``, (N, 4), N: the quantity judged
        against the envelope (on the design plant, Eq. 34 itself)."""
        return self.record.thrusts

    @property
    def applied_thrusts(self) -> np.ndarray | None:
        """Rotor thrusts actually applied at ``t_k`` (after saturation), (N, 4), N; None where they
        equal :attr:`thrusts` (the design plant)."""
        return self.record.applied

    @property
    def wind(self) -> np.ndarray:
        """The horizontal wind ``(w_x, w_y)`` the plant flew in at ``t_k``, (N, 2), m/s (zeros in
        still air)."""
        if self.record.wind is None:
            return np.zeros((self.samples, 2))
        return self.record.wind

    @property
    def native_states(self) -> np.ndarray | None:
        """The plant's own full state at ``t_k`` (layout documented by the plant), or None."""
        return self.record.native_states

    @property
    def angles(self) -> tuple[np.ndarray, np.ndarray]:
        """Pitch and roll of the thrust axis at ``t_k`` (rad), each (N,): the plant's own
        (:attr:`FlightRecord.angles`, the 3-D design plant's ``atan(mu_x / mu_z)``...) when it
        reports them, else the state's ``theta, phi``."""
        own = self.record.angles
        if own is not None:
            return own[:, 0], own[:, 1]
        return self.s[:, 3], self.s[:, 6]

    @property
    def model_thrusts(self) -> np.ndarray:
        """Rotor thrusts Eq. (34) predicts from ``(s_k, v_k)`` (what the governor checked), (N, 4), N.

        Equal to :attr:`thrusts` on the design plant.
        """
        return rotor_thrusts(self.params, self.s, self.v)

    # ------------------------------------------------------------------ inter-sample
    @property
    def has_intersample(self) -> bool:
        """Whether :meth:`intersample` is available (the plant reported output between samples)."""
        return self.record.intersample is not None

    def _intersample(self, n_sub: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        frac = intersample_fractions(n_sub)
        n_sub = int(n_sub)
        if n_sub not in self._dense:
            if self.record.intersample is None:
                raise ConfigError(f"The {self.plant!r} plant gave no dense output between samples.")
            states, thrusts = self.record.intersample(frac)
            self._dense[n_sub] = (self.t[:, None] + frac[None, :] * self.params.Ts, states, thrusts)
        return self._dense[n_sub]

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
            The plant's dense output (on the design plant, the exact solution with ``v_k`` held).

        Raises
        ------
        ConfigError
            On a bad ``n_sub``, or when the plant gave no dense output.
        """
        t, s, _ = self._intersample(n_sub)
        return t.copy(), s.copy()

    def intersample_thrusts(self, n_sub: int) -> np.ndarray:
        """Rotor thrusts commanded at the points of :meth:`intersample` (``v_k`` held), (N, n_sub, 4), N.

        Parameters
        ----------
        n_sub : int
            Points per sample interval (strictly between samples).
        """
        return self._intersample(n_sub)[2].copy()

    def intersample_violation(self, n_sub: int) -> np.ndarray:
        """Envelope violation at the points of :meth:`intersample`, shape (N, n_sub).

        Parameters
        ----------
        n_sub : int
            Points per sample interval (strictly between samples).
        """
        _, s, T = self._intersample(n_sub)
        return envelope_violation(self.params, T, s[..., 3], s[..., 6])

    def max_intersample_violation(self, n_sub: int = INTERSAMPLE_POINTS) -> float | None:
        """Largest envelope excursion strictly between samples (N for thrusts, rad for angles).

        From ``n_sub`` points per interval of the dense output; on a plant without one, from its
        inner steps when it reported them (RotorPy); else None.

        Parameters
        ----------
        n_sub : int, default ``INTERSAMPLE_POINTS``
            Points per sample interval (strictly between samples).
        """
        return metrics.flight_metrics(self, intersample_points=n_sub)["max_intersample_violation"]

    # ------------------------------------------------------------------ metrics
    def tracking_error(self) -> np.ndarray:
        """Distance from the drone to the reference ``(x_c, y_c)`` per sample, shape (N,), m."""
        return np.hypot(self.s[:, 0] - self.ref[:, 0], self.s[:, 1] - self.ref[:, 1])

    def constraint_violation(self) -> np.ndarray:
        """Largest envelope violation per sample (0 inside), shape (N,); N for thrusts, rad for angles."""
        return envelope_violation(self.params, self.thrusts, *self.angles)

    def summary_metrics(self) -> dict[str, Any]:
        """The summary values this flight determines: :func:`refgov.flight.metrics.summary_metrics`."""
        return metrics.summary_metrics(self)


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


def _measured(s: Any, plant: Any, t: float, size: int = 8) -> np.ndarray:
    """The plant's measured state as a finite (size,) array, or a RefgovError naming the plant."""
    arr = np.asarray(s, dtype=float)
    if arr.shape != (size,) or not np.all(np.isfinite(arr)):
        name = getattr(plant, "name", type(plant).__name__)
        raise RefgovError(f"The {name!r} plant returned {arr!r} at t = {t:.6g} s; expected {size} finite numbers.")
    return arr.copy()


def _altitude(plant: Any, record: FlightRecord) -> np.ndarray | None:
    """``[z, v_z]`` per sample from the plant's native states (its ``altitude_of``), or None."""
    altitude_of = getattr(plant, "altitude_of", None)
    if not callable(altitude_of) or record.native_states is None:
        return None
    return np.asarray(altitude_of(record.native_states), dtype=float)


def _vertical_samples(trajectory: Any, t: np.ndarray) -> np.ndarray | None:
    """``[z_c, v_zc, a_zc]`` at the samples ``t`` (N, 3), or None for a planar trajectory.

    Where the stream has failed (NaN, :class:`refgov.quadrotor.trajectories.FailingReference`)
    the altitude loop holds the last finite altitude at rest (``v_zc = a_zc = 0``).
    """
    with np.errstate(over="ignore", invalid="ignore"):
        vert = vertical_reference(trajectory, t)
    if vert is None:
        return None
    Z = np.column_stack([vert.pos, vert.d1, vert.d2]).astype(float)
    bad = ~np.all(np.isfinite(Z), axis=1)
    if bad[0]:
        raise ConfigError("The reference's altitude is not finite at t = 0; the flight starts from it.")
    for k in np.flatnonzero(bad):
        Z[k] = (Z[k - 1, 0], 0.0, 0.0)
    return Z


def _check_state_size(policy: Any, plant: Any, size: int) -> None:
    """A governor's design state must be what the plant gives it (one line naming both): as many
    entries, the plant's positions standing where the design's references are."""
    design = getattr(policy, "design", None)
    Z1 = getattr(design, "Z1", None)
    if Z1 is None or Z1.dynamics.shape[0] == size:
        return
    name = getattr(plant, "name", type(plant).__name__)
    n = Z1.dynamics.shape[0]
    hint = (" (a design with motor lag carries the lag states: fly it on the nonlinear plant, whose "
            "tilt loop reports them)" if n == 10 else "")
    raise ConfigError(f"The design's state has {n} coordinates but the {name!r} plant gives {size}{hint}.")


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
    max_samples: int | None = DEFAULT_MAX_SAMPLES,
    progress: Callable[[int, int], None] | None = None,
) -> SimulationResult:
    """Fly the sample-and-hold closed loop.

    Parameters
    ----------
    params : QuadrotorParameters
    trajectory : Trajectory
        Reference ``(x_c, y_c)``.
    s0 : array_like, shape (8,) or (n,)
        Initial plant state ``[x, y, v_x, theta, q, v_y, phi, p]`` at t = 0; on a plant with a
        ``layout`` (:class:`refgov.flight.plants.base.StateLayout`) its ``n = layout.states``
        entries, or the 8 planar ones completed by ``layout.start``.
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
        What is flown between samples (:class:`refgov.flight.plants.base.Plant`, e.g. from
        :func:`refgov.flight.plants.make_plant`); default a :class:`~refgov.flight.plants.design.DesignPlant`
        of ``params``. It is reset to ``s0`` and advanced by ``plant.advance(v_k, Ts)``; the
        governor sees the states it returns (or its ``design_state()``, when that is not None), and its ``record`` gives the thrusts and the output
        between samples (a plant without ``record`` is judged by the model thrusts of Eq. 34).
    max_samples : int or None
        Refuse a flight of more samples (:func:`refgov.base.resources.check_samples`), before anything
        is allocated; None for no cap.
    progress : callable, optional
        ``progress(done, total)`` every :data:`refgov.base.progress.PROGRESS_EVERY_SAMPLES` samples
        (e.g. a :class:`refgov.base.progress.FlightProgress`).

    Returns
    -------
    SimulationResult

    Raises
    ------
    ConfigError
        On a malformed ``s0``, a duration shorter than one sample, or a nominal reference that is
        not finite at t = 0.
    refgov.base.errors.ResourceLimitError
        On more than ``max_samples`` samples.
    RefgovError
        If the policy returns a reference that is not two finite numbers, or the plant fails.

    Notes
    -----
    A trajectory may fail after t = 0 (NaN flat outputs, :class:`refgov.quadrotor.trajectories.FailingReference`):
    the nominal reference is then NaN, recorded as such and passed to the policy, which decides
    what to apply (a governor falls back, ``kappa = 0``; :class:`NominalPolicy` holds). Only the
    policy's output must be finite. At t = 0 the reference must be finite (the start needs it).
    """
    plant = DesignPlant(params) if plant is None else plant
    layout = getattr(plant, "layout", None)
    n_state = 8 if layout is None else int(layout.states)
    n_ref = 2 if layout is None else int(layout.references)
    s0 = _check_vector("s0", s0, n_state if np.size(s0) == n_state else 8)
    if isinstance(duration, bool) or not isinstance(duration, (int, float, np.integer, np.floating)):
        raise ConfigError(f"'duration' must be a number of seconds, got {duration!r}.")
    if not math.isfinite(float(duration)):
        raise ConfigError(f"'duration' must be finite, got {duration!r}.")
    Ts = params.Ts
    N = flight_samples(duration, Ts)
    if N < 1:
        raise ConfigError(f"'duration' = {duration!r} s is shorter than one sample (Ts = {Ts} s).")
    policy = NominalPolicy() if policy is None else policy
    if not (hasattr(plant, "reset") and hasattr(plant, "advance")):
        raise ConfigError(f"'plant' must have reset(s0) and advance(v, Ts) methods, got {plant!r}.")
    check_samples(N, max_samples=max_samples, plant=str(getattr(plant, "name", "")),
                  governed=not isinstance(policy, NominalPolicy))
    if not math.isfinite(N):
        raise ConfigError(f"'duration' = {duration!r} s is too many samples of Ts = {Ts} s to count.")
    N = int(N)
    trusted = bool(getattr(plant, "validated_output", False))

    # Everything that does not depend on the state is computed before the loop.
    t = np.arange(N) * Ts
    overrun = getattr(trajectory, "overrun_warning", None)  # a samples path flown past its end
    message = overrun(float(t[-1])) if callable(overrun) else None
    if message:
        import warnings

        warnings.warn(message, RefgovWarning, stacklevel=2)
    # A failed stream is NaN on purpose and a huge path may overflow: neither is worth a raw
    # NumPy warning; the start is checked just below and later samples go to the policy as NaN.
    with np.errstate(over="ignore", invalid="ignore"):
        flat = trajectory.flat(t)
        if layout is None:
            ff = reference_feedforward(params, flat) / params.k1  # (N, 2); NaN where the stream failed
        else:  # the layout's axes (the 3-D design's: x, y and z)
            ff = layout.feedforward(flat, vertical_reference(trajectory, t))
    if not np.all(np.isfinite(ff[0])):
        raise ConfigError("The reference trajectory is not finite at t = 0; the flight starts from it.")
    Gs = reference_state_gains(params) / params.k1 if layout is None else layout.gains  # (refs, states)
    require_altitude(plant, trajectory)
    Z = _vertical_samples(trajectory, t)  # (N, 3) or None
    if layout is not None and s0.size != n_state:
        s0 = layout.start(s0, None if Z is None else Z[0])
    with np.errstate(over="ignore", invalid="ignore"):  # checked at once
        v_nom0 = Gs @ s0[: Gs.shape[1]] + ff[0]
    if not np.all(np.isfinite(v_nom0)):
        raise ConfigError(f"The nominal reference at t = 0 is not finite ({v_nom0}): the start "
                          "state is too far from the reference to compute with.")

    S = np.empty((N, n_state))
    V = np.empty((N, n_ref))
    Vn = np.empty((N, n_ref))
    K = np.empty(N)
    dt = np.full(N, np.nan)
    clock = time.perf_counter
    own_timer = hasattr(policy, "last_step_seconds")

    # A plant whose inner loop is exact in other coordinates than the measured engine state (the
    # tilt loop) says so with design_state(): the governor and Eqs. (22), (30) use those, while
    # the recorded states, and the envelope judged on them, stay the measured ones.
    seen = getattr(plant, "design_state", None)

    wall0 = clock()
    # a rigid body's altitude loop follows z_c ungoverned; a layout of 3 references governs it
    hold = getattr(plant, "hold_vertical", None) if Z is not None else None
    if hold is not None:
        hold(*Z[0])  # before the reset: the plant starts at z_c(0)
    s = _measured(plant.reset(s0.copy()), plant, 0.0, n_state)
    first = None if seen is None else seen()
    # A design state may carry more than the 8 paper coordinates (motor lag: 10).
    G = None if first is None else np.empty((N, np.asarray(first).size))
    _check_state_size(policy, plant, n_state if G is None else G.shape[1])
    n_gain = Gs.shape[1]
    for k in range(N):
        if progress is not None and k % PROGRESS_EVERY_SAMPLES == 0:
            progress(k, N)
        S[k] = s
        if G is not None:
            s = G[k] = _measured(seen(), plant, float(t[k]), G.shape[1])
        v_nom = Gs @ s[:n_gain] + ff[k]  # Eqs. (22), (30) divided by k1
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
            out = policy.step(float(t[k]), s.copy(), v_nom.copy())
            c1 = clock()
            v, kappa = np.asarray(out[0], dtype=float), out[1]
            if own_timer and getattr(policy, "last_step_seconds", None) is not None:
                c0, c1 = 0.0, float(policy.last_step_seconds)  # type: ignore[attr-defined]
        if record_step_times:
            dt[k] = c1 - c0
        if v.shape != (n_ref,) or not (math.isfinite(v[0]) and math.isfinite(v[1])
                                        and (n_ref == 2 or bool(np.all(np.isfinite(v[2:]))))):
            raise RefgovError(f"The reference policy returned {v!r} at t = {t[k]:.6g} s; expected "
                              f"{n_ref} finite numbers.")
        V[k] = v
        K[k] = kappa
        if hold is not None:
            hold(*Z[k])
        s = plant.advance(v.copy(), Ts)
        if not trusted:
            s = _measured(s, plant, float(t[k]) + Ts, n_state)
    wall = clock() - wall0
    if progress is not None:
        progress(N, N)

    if hasattr(plant, "record"):
        record = plant.record(S, V)
    else:  # a plant without a flight record is judged by the model thrusts of Eq. (34)
        record = FlightRecord(thrusts=rotor_thrusts(params, S, V))

    result = SimulationResult(
        params=params,
        trajectory=trajectory,
        t=t,
        s=S,
        v=V,
        v_nom=Vn,
        kappa=K,
        ref=np.asarray(flat.pos, dtype=float),
        record=record,
        step_seconds=dt,
        wall_seconds=wall,
        s_end=np.array(s, dtype=float),
        governor=str(getattr(policy, "label", type(policy).__name__)),
        scenario=scenario,
        plant=str(getattr(plant, "name", type(plant).__name__)),
        design_states=G,
        vertical=Z,
        altitude=_altitude(plant, record) if Z is not None else None,
    )
    if dense:
        result.intersample(10 if dense is True else int(dense))
    return result
