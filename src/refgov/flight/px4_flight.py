"""Flights of the PX4-style cascade: the position setpoint streamed, governed or not (docs/px4-cascade.md).

At each sample ``t_k = k Ts`` the nominal setpoint is the trajectory's position ``r_nom(t_k)``
(what a companion computer streams in offboard mode). Governed, the setpoint applied is
``r(k) = r(k-1) + kappa (r_nom(k) - r(k-1))`` with the largest safe kappa: the generic
:class:`refgov.core.governors.PolynomialReferenceGovernor` on the design's ``O_inf,Z``, over the
design state of :func:`refgov.flight.plants.px4_cascade.px4_design_state` (the reference
coordinate is the setpoint's step). Ungoverned, ``r(k) = r_nom(k)``. The vehicle starts at
rest, hovering at ``r(-1)`` = its own position.

The envelope is judged at the samples, on the true limits (:func:`refgov.quadrotor.thrust.envelope_excess`:
rotor thrusts in ``[0, T_max]``, pitch, roll and the tilt).
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np

from refgov.base.errors import ConfigError
from refgov.flight.plants.px4_cascade import Px4DesignPlant, px4_design_state
from refgov.quadrotor.design import EnvelopeDesign
from refgov.quadrotor.flat_output import Trajectory
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.px4_cascade import Px4Gains
from refgov.quadrotor.thrust import envelope_excess

__all__ = ["Px4Flight", "fly_px4"]

#: Positions of the design state's non-reference coordinates (the governor's ``x``).
_STATE = np.array([i for i in range(14) if i not in (6, 13)])


@dataclasses.dataclass
class Px4Flight:
    """One flight of the cascade, one row per sample.

    Attributes
    ----------
    t : ndarray, shape (N,)
        s.
    s : ndarray, shape (N, 12)
        The plant state at the samples (:data:`refgov.flight.plants.px4_cascade.PX4_PLANT_STATE`).
    r : ndarray, shape (N, 2)
        The setpoint applied from each sample, m.
    r_nom : ndarray, shape (N, 2)
        The trajectory's position (the nominal setpoint), m.
    kappa : ndarray, shape (N,)
        The governor's kappa (1 ungoverned).
    thrusts : ndarray, shape (N, 4)
        Rotor thrusts at the samples, N.
    excess : ndarray, shape (N,)
        Largest excess over the true envelope (negative inside).
    plant : str
    governed : bool
    inadmissible : int
        Samples at which even kappa = 0 was outside the set.
    step_seconds : float
        The governor's slowest step, s (0 ungoverned).
    saturated : int or None
        Samples at which PX4's position loop saturated (the nonlinear plant; None on the design
        plant, which has no saturation; there the setpoint tilt says where PX4's would act).
    inner_excess : float or None
        The largest envelope excess between the samples too: over every inner step (the rigid
        body, RotorPy), at 10 points per interval (the design plant).
    """

    t: np.ndarray
    s: np.ndarray
    r: np.ndarray
    r_nom: np.ndarray
    kappa: np.ndarray
    thrusts: np.ndarray
    excess: np.ndarray
    plant: str
    governed: bool
    inadmissible: int = 0
    step_seconds: float = 0.0
    saturated: int | None = None
    inner_excess: float | None = None

    @property
    def violating_samples(self) -> int:
        """Samples outside the true envelope."""
        return int(np.count_nonzero(self.excess > 0.0))

    def summary(self) -> dict[str, Any]:
        """The flight's numbers, each meaning one thing."""
        err = np.linalg.norm(self.s[:, [0, 6]] - self.r_nom, axis=1)
        return {
            "controller": "px4",
            "plant": self.plant,
            "governor": "rg" if self.governed else "none",
            "samples": int(self.t.size),
            "violating_samples": self.violating_samples,
            "max_envelope_excess": float(np.max(self.excess)),
            "max_thrust_N": float(np.max(self.thrusts)),
            "min_thrust_N": float(np.min(self.thrusts)),
            "max_tilt_deg": float(np.degrees(np.max(np.arccos(
                np.cos(self.s[:, 3]) * np.cos(self.s[:, 9]))))),
            "min_kappa": float(np.min(self.kappa)),
            "rms_tracking_error_m": float(np.sqrt(np.mean(err**2))),
            "inadmissible_samples": int(self.inadmissible),
            "max_step_ms": 1e3 * self.step_seconds,
            "saturated_samples": self.saturated,
            "max_inner_step_excess": self.inner_excess,
        }


def fly_px4(
    params: QuadrotorParameters,
    gains: Px4Gains,
    trajectory: Trajectory,
    duration: float,
    *,
    design: EnvelopeDesign | None = None,
    start_offset: tuple[float, float] = (0.0, 0.0),
    plant: Any = None,
) -> Px4Flight:
    """Fly the cascade along ``trajectory``'s positions for ``duration`` s.

    Parameters
    ----------
    params : QuadrotorParameters
    gains : Px4Gains
    trajectory : Trajectory
        The nominal setpoints are its positions at the samples.
    duration : float
        s.
    design : EnvelopeDesign, optional
        The cascade's sets (:func:`refgov.quadrotor.design.design_envelope` with
        :func:`refgov.quadrotor.px4_cascade.px4_loop`): governed; None: ungoverned.
    start_offset : (float, float)
        Start position minus the trajectory's at t = 0, m; the vehicle starts at rest.
    plant : Px4DesignPlant or Px4NonlinearPlant, optional
        Default: the design plant of ``params`` and ``gains``.

    Returns
    -------
    Px4Flight

    Raises
    ------
    ConfigError
        If the design is not the cascade's, or ``duration`` is not positive.
    """
    if not duration > 0.0:
        raise ConfigError(f"'duration' must be positive, got {duration!r}.")
    if design is not None and design.controller != "px4":
        raise ConfigError(f"the design is for the {design.controller!r} controller, not the PX4 cascade")
    plant = Px4DesignPlant(params, gains) if plant is None else plant
    Ts = params.Ts
    N = int(round(duration / Ts)) + 1
    t = np.arange(N) * Ts
    r_nom = np.asarray(trajectory.flat(t).pos, dtype=float).reshape(N, 2)
    s0 = np.zeros(12)
    s0[[0, 6]] = r_nom[0] + np.asarray(start_offset, dtype=float)
    s = plant.reset(s0)
    governor = None if design is None else design.reference_governor()
    S = np.empty((N, 12))
    R = np.empty((N, 2))
    kappa = np.ones(N)
    r_prev = s0[[0, 6]].copy()  # hovering where it starts
    inadmissible, slowest = 0, 0.0
    for k in range(N):
        S[k] = s
        if governor is None:  # a missing setpoint (NaN): the autopilot holds the last one
            r = r_nom[k] if np.all(np.isfinite(r_nom[k])) else r_prev
        else:
            z = px4_design_state(s, r_prev, r_prev)
            start = time.perf_counter()
            step = governor.step(z[_STATE], np.zeros(2), r_nom[k] - r_prev)
            slowest = max(slowest, time.perf_counter() - start)
            inadmissible += not step.admissible
            r = r_prev + step.v
            kappa[k] = step.kappa
        R[k] = r
        r_prev = r
        if k + 1 < N:
            s = plant.advance(r)
    thrusts = plant.thrusts(S, R)
    excess = envelope_excess(params, thrusts, S[:, 3], S[:, 9])
    inner = getattr(plant, "worst_inner_excess", None)
    if hasattr(plant, "intersample_excess"):  # the design plant: its exact motion between samples
        between = plant.intersample_excess(S, R)
        inner = float(max(np.max(between), np.max(excess)))
    return Px4Flight(t, S, R, r_nom, kappa, thrusts, excess, plant.name, governor is not None,
                     inadmissible, slowest, getattr(plant, "saturated_samples", None), inner)
