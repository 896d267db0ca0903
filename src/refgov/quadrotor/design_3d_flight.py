"""Flights of the 3-D design model itself: the check that its sets keep the envelope.

:func:`fly_design_3d` advances the exact linear closed loop of
:func:`refgov.quadrotor.design_3d.plant_closed_loop_3d` (one zero-order-hold step per sample, the
design plant of the 3-D model), with the reference governed on ``O_inf,Z`` by
:class:`refgov.core.governors.PolynomialReferenceGovernor` (``from_set``) or applied as it is
(ungoverned), and judges every sample against the model's envelope
(:func:`refgov.quadrotor.design_3d.envelope_excess_3d`).

:class:`SpiralReference` is the reference these checks fly: a circle of ``radius`` at ``rate``
whose altitude climbs (or dives) at ``climb_rate`` after a smooth start, with exact derivatives
to the 4th, as a :class:`refgov.quadrotor.flat_output.FlatOutput` of three columns.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from refgov.base.constants import VIOLATION_TOL
from refgov.base.errors import ConfigError
from refgov.base.validate import finite_number
from refgov.core.systems import zoh_discretise
from refgov.quadrotor.design_3d import (
    REFERENCE_INDEX_3D,
    S_ALTITUDE,
    design_state_3d,
    envelope_excess_3d,
    nominal_reference_3d,
    plant_closed_loop_3d,
)
from refgov.quadrotor.design_3d_sets import Design3D
from refgov.quadrotor.flat_output import FlatOutput

__all__ = ["Flight3D", "SpiralReference", "fly_design_3d"]


@dataclass(frozen=True)
class SpiralReference:
    """``[R cos(w t), R sin(w t), z0 + h(t)]``: a circle with a climb (``climb_rate > 0``) or a
    dive (``< 0``); ``h(t) = climb_rate (t - T (1 - exp(-t / T)))`` with ``T = ramp_s`` reaches
    the climb rate smoothly (``h' = climb_rate (1 - exp(-t / T))``), ``T = 0`` at once.

    Parameters
    ----------
    radius : float
        m.
    rate : float
        rad/s.
    climb_rate : float
        m/s (negative: descending).
    ramp_s : float
        s, >= 0.
    altitude : float
        ``z0``, m.
    """

    radius: float
    rate: float
    climb_rate: float
    ramp_s: float = 0.0
    altitude: float = 0.0

    def __post_init__(self) -> None:
        for name in ("radius", "rate", "climb_rate", "ramp_s", "altitude"):
            finite_number(f"SpiralReference {name}", getattr(self, name))
        if self.ramp_s < 0.0:
            raise ConfigError(f"SpiralReference ramp_s must be >= 0, got {self.ramp_s}")

    def flat(self, t: float | np.ndarray) -> FlatOutput:
        """Position and derivatives to the 4th at ``t`` (s), each of shape ``t.shape + (3,)``."""
        t = np.asarray(t, dtype=float)
        R, w, c, T = self.radius, self.rate, self.climb_rate, self.ramp_s
        cos, sin = np.cos(w * t), np.sin(w * t)
        xy = [np.stack([R * cos, R * sin], -1), np.stack([-R * w * sin, R * w * cos], -1),
              np.stack([-R * w**2 * cos, -R * w**2 * sin], -1),
              np.stack([R * w**3 * sin, -R * w**3 * cos], -1),
              np.stack([R * w**4 * cos, R * w**4 * sin], -1)]
        if T > 0.0:
            e = np.exp(-t / T)
            zs = [self.altitude + c * (t - T * (1.0 - e)), c * (1.0 - e), c * e / T,
                  -c * e / T**2, c * e / T**3]
        else:
            zs = [self.altitude + c * t, np.full(t.shape, c)] + [np.zeros(t.shape)] * 3
        out = [np.concatenate([a, np.asarray(b)[..., None]], -1) for a, b in zip(xy, zs)]
        return FlatOutput(*out)


@dataclass(frozen=True)
class Flight3D:
    """A flight of the 3-D design plant.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample times, s.
    states : ndarray, shape (N, 12)
        Plant state at each sample (:data:`refgov.quadrotor.design_3d.PLANT_STATE_NAMES_3D`).
    references, nominal : ndarray, shape (N, 3)
        Applied and nominal ``[v_lon, v_lat, v_zr]`` from each sample on, m/s.
    kappa : ndarray, shape (N,)
        1 where ungoverned.
    excess : ndarray, shape (N,)
        :func:`refgov.quadrotor.design_3d.envelope_excess_3d` of ``(s_k, v_k)``: N or rad,
        negative inside.
    altitude_error : ndarray, shape (N,)
        ``z - z_c``, m.
    step_seconds : ndarray, shape (N,)
        Wall time of each governor step (0 ungoverned).
    inadmissible_steps : int
        Steps at which even kappa = 0 was outside ``O_inf,Z`` (0 on this exact plant).
    """

    t: np.ndarray = field(repr=False)
    states: np.ndarray = field(repr=False)
    references: np.ndarray = field(repr=False)
    nominal: np.ndarray = field(repr=False)
    kappa: np.ndarray = field(repr=False)
    excess: np.ndarray = field(repr=False)
    altitude_error: np.ndarray = field(repr=False)
    step_seconds: np.ndarray = field(repr=False)
    inadmissible_steps: int = 0

    @property
    def violations(self) -> int:
        """Samples whose excess passes :data:`refgov.base.constants.VIOLATION_TOL`."""
        return int(np.count_nonzero(self.excess > VIOLATION_TOL))


def fly_design_3d(
    design: Design3D,
    reference: SpiralReference,
    duration: float,
    *,
    governed: bool = True,
    backend: str = "numpy",
) -> Flight3D:
    """Fly ``reference`` for ``duration`` s on the exact 3-D design plant, governed or not.

    The drone starts at rest at the reference's point at ``t = 0``; the governor starts from
    ``v = 0`` (admissible at rest) and updates every ``Ts``.

    Parameters
    ----------
    design : Design3D
    reference : SpiralReference
        Or any object whose ``flat(t)`` returns three-column :class:`FlatOutput` arrays.
    duration : float
        s, > 0.
    governed : bool, default True
    backend : {"numpy", "numba", "auto"}, default "numpy"
        The governor's kernels.

    Returns
    -------
    Flight3D

    Raises
    ------
    ConfigError
        A duration that is not a positive number, or a reference without a ``z`` column.
    """
    params = design.params
    duration = finite_number("duration", duration)
    if duration <= 0.0:
        raise ConfigError(f"duration must be > 0, got {duration}")
    n = int(round(duration / params.Ts))
    F, G = plant_closed_loop_3d(params)
    Ad, Bd = zoh_discretise(F, G, params.Ts)
    governor = design.reference_governor(backend=backend) if governed else None
    state_index = [i for i in range(12) if i not in REFERENCE_INDEX_3D]
    t = np.arange(n) * params.Ts
    flat = reference.flat(t)
    if np.shape(flat.pos) != (n, 3):
        raise ConfigError(f"the 3-D flight needs a reference of three columns (x, y, z), got "
                          f"positions of shape {np.shape(flat.pos)} for {n} samples")
    s = np.zeros(12)
    s[[0, 1, S_ALTITUDE]] = flat.pos[0]
    S = np.empty((n, 12))
    V = np.empty((n, 3))
    V_nom = np.empty((n, 3))
    kappa = np.ones(n)
    seconds = np.zeros(n)
    v = np.zeros(3)
    bad = 0
    for k in range(n):
        S[k] = s
        fk = FlatOutput(*(a[k] for a in flat.as_array()))
        V_nom[k] = nominal_reference_3d(params, s, fk)
        if governor is not None:
            x = design_state_3d(s, v)[state_index]
            start = time.perf_counter()
            v, kappa[k], admissible = governor.step_trusted(x, v, V_nom[k])
            seconds[k] = time.perf_counter() - start
            bad += not admissible
        else:
            v = V_nom[k]
        V[k] = v
        s = Ad @ s + Bd @ v
    excess = envelope_excess_3d(params, design_state_3d(S, V))
    return Flight3D(t, S, V, V_nom, kappa, excess, S[:, S_ALTITUDE] - flat.pos[:, 2], seconds, bad)
