"""The plant protocol of the sample-and-hold engine, and what a plant reports about a flight.

A *plant* is what :func:`refgov.flight.simulation.simulate` flies: the governor and the nominal
reference run every ``Ts`` on the state the plant returns, and the plant advances its own
dynamics (with its own inner loop) over each hold interval with the reference ``v`` held.

States exchanged with the engine are always in the engine's convention
``s = [x, y, v_x, theta, q, v_y, phi, p]`` (m, m, m/s, rad, rad/s, m/s, rad, rad/s): world-frame
position and horizontal velocity, ZYX Euler pitch ``theta`` and roll ``phi``, body rates
``q`` (about body y) and ``p`` (about body x) -- what an autopilot measures.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["FlightRecord", "Plant", "PlantInterval", "StateLayout", "record_from_intervals", "wind_fields"]


@dataclasses.dataclass
class FlightRecord:
    """What a plant reports after a flight of ``N`` samples, one row per sample ``t_k``.

    Attributes
    ----------
    thrusts : ndarray, shape (N, 4)
        Rotor thrusts *commanded* at ``t_k`` (from the state at ``t_k`` and ``v_k``), before any
        saturation, N: the quantity judged against the envelope.
    applied : ndarray, shape (N, 4), or None
        Rotor thrusts actually applied at ``t_k`` (after saturation; for RotorPy those of its
        motor states), N; None where they equal :attr:`thrusts` (the design plant).
    native_states : ndarray, shape (N, n), or None
        The plant's own full state at ``t_k`` (layout documented by the plant); None when it is
        the engine state itself.
    intersample : callable or None
        ``intersample(frac) -> (s, T)`` for fractions ``frac`` (n_sub,) of ``Ts`` in (0, 1):
        engine states (N, n_sub, 8) and commanded rotor thrusts (N, n_sub, 4) inside every hold
        interval; None when the plant has no output between samples.
    substeps : tuple of ndarray or None
        ``(s (M, 8), T (M, 4))`` at the plant's own inner steps strictly inside the intervals,
        when it has no dense output but steps finer than ``Ts`` (RotorPy).
    intersample_excess : callable or None
        ``intersample_excess(frac) -> float``: the largest envelope excess
        (:func:`refgov.quadrotor.thrust.envelope_excess`) over the points of ``intersample(frac)``,
        computed without building them (the compiled flights of :mod:`refgov.flight.compiled`);
        None: :mod:`refgov.flight.metrics` judges the dense output itself.
    wind : ndarray, shape (N, 2), or None
        The horizontal wind ``(w_x, w_y)`` at ``t_k``, m/s (None: still air).
    wind_spec : str
        What the wind was (:attr:`refgov.flight.wind.WindSpec.text`; ``"none"`` in still air).
    max_wind_mps : float
        Largest ``|w_x|`` or ``|w_y|`` the plant flew in, m/s.
    angles : ndarray, shape (N, 2), or None
        The thrust axis's pitch and roll at ``t_k`` (rad) when they are not the engine state's
        ``theta, phi`` (the 3-D design plant, whose chain coordinates are ``mu / g``); None:
        they are.
    """

    thrusts: np.ndarray
    applied: np.ndarray | None = None
    native_states: np.ndarray | None = None
    intersample: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None
    substeps: tuple[np.ndarray, np.ndarray] | None = None
    intersample_excess: Callable[[np.ndarray], float] | None = None
    wind: np.ndarray | None = None
    wind_spec: str = "none"
    max_wind_mps: float = 0.0
    angles: np.ndarray | None = None


@dataclasses.dataclass
class PlantInterval:
    """What a plant that integrates interval by interval keeps about ``[t_k, t_k + Ts)``.

    Attributes
    ----------
    thrusts : ndarray, shape (4,)
        Commanded rotor thrusts at ``t_k``, before saturation, N.
    applied : ndarray, shape (4,) or None
        Applied rotor thrusts at ``t_k``, N.
    native_state : ndarray
        The plant's own full state at ``t_k``.
    dense : callable or None
        ``dense(tau) -> (s, T)`` for offsets ``tau`` (n,) in ``[0, Ts]`` s after ``t_k``: engine
        states (n, 8) and commanded rotor thrusts (n, 4).
    substeps : tuple of ndarray or None
        ``(tau (n,), s (n, 8), T (n, 4))`` at the plant's inner steps strictly inside the interval.
    """

    thrusts: np.ndarray
    applied: np.ndarray | None
    native_state: np.ndarray
    dense: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None
    substeps: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None


def record_from_intervals(
    intervals: Sequence[PlantInterval], Ts: float, wind: Any = None
) -> FlightRecord:
    """A :class:`FlightRecord` from per-interval records (one per sample, in order).

    ``wind`` is the plant's :class:`refgov.flight.wind.Wind` (or None), sampled at ``t_k`` and searched
    for its largest value over the flight.
    """
    intervals = list(intervals)
    applied = (
        np.array([iv.applied for iv in intervals], dtype=float)
        if intervals and all(iv.applied is not None for iv in intervals)
        else None
    )
    def dense_states(frac: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pairs = [iv.dense(np.asarray(frac) * Ts) for iv in intervals]  # type: ignore[misc]
        return np.stack([p[0] for p in pairs]), np.stack([p[1] for p in pairs])

    intersample = dense_states if intervals and all(iv.dense is not None for iv in intervals) else None

    subs = [iv.substeps for iv in intervals if iv.substeps is not None]
    substeps = (
        (np.concatenate([x[1] for x in subs]), np.concatenate([x[2] for x in subs]))
        if subs
        else None
    )
    return FlightRecord(
        thrusts=np.array([iv.thrusts for iv in intervals], dtype=float).reshape(-1, 4),
        applied=applied,
        native_states=np.array([iv.native_state for iv in intervals], dtype=float),
        intersample=intersample,
        substeps=substeps,
        **wind_fields(wind, len(intervals), Ts),
    )


def wind_fields(wind: Any, samples: int, Ts: float) -> dict[str, Any]:
    """The wind entries of a :class:`FlightRecord` for a flight of ``samples`` samples of ``Ts``.

    ``wind`` is a :class:`refgov.flight.wind.Wind`, or None for still air. The largest value is the
    wind's own over ``[0, samples Ts]`` (exact for the analytic kinds).
    """
    if wind is None or samples == 0:
        return {}
    t = np.arange(samples) * Ts
    return {
        "wind": np.asarray(wind.velocity(t), dtype=float),
        "wind_spec": str(wind.spec.text),
        "max_wind_mps": float(wind.max_abs(0.0, samples * Ts)),
    }


@runtime_checkable
class Plant(Protocol):
    """What the engine advances between samples (:func:`refgov.flight.simulation.simulate`, ``plant=``).

    Attributes
    ----------
    name : str
        Recorded as :attr:`SimulationResult.plant` and the summary's ``plant`` (``"design"``,
        ``"nonlinear"``, ``"rotorpy"``).

    Methods
    -------
    reset(s0) -> s
        Put the plant at engine state ``s0`` (8,) (at rest in the coordinates the engine does not
        see: altitude at its set-point, yaw 0); return the measured state (8,).
    advance(v, Ts) -> s
        Hold the reference ``v = [v_lon, v_lat]`` (m/s) for ``Ts`` s and return the measured state
        (8,) at the end of the interval.
    record(S, V) -> FlightRecord
        After the flight: what happened, given the sample states ``S`` (N, 8) and references
        ``V`` (N, 2) the engine logged since the last ``reset``.
    design_state() -> s or None
        Optional: when the plant's inner loop is exact in other coordinates than the measured
        state (the tilt loop), those coordinates (8,) at the current state, which the governor
        and the nominal reference then use; None (or no method) when they are the measured state.
    """

    name: str

    def reset(self, s0: np.ndarray) -> np.ndarray:
        """Start from engine state ``s0``; return the measured state."""
        ...

    def advance(self, v: np.ndarray, Ts: float) -> np.ndarray:
        """Advance over one hold interval with ``v`` held; return the measured state."""
        ...

    def record(self, S: np.ndarray, V: np.ndarray) -> FlightRecord:
        """What the plant reports about the flight since the last reset."""
        ...


@dataclasses.dataclass(frozen=True)
class StateLayout:
    """The engine state and reference a plant exchanges, when they are not the planar ones.

    The planar plants exchange ``s`` (8,) and ``v = [v_lon, v_lat]``; a plant with a
    ``layout`` attribute (the 3-D design plant, :mod:`refgov.flight.plants.design_3d`) says
    here how large its state and reference are and how the nominal reference is computed on
    them, and :func:`refgov.flight.simulation.simulate` asks it instead of assuming the planar
    layout.

    Attributes
    ----------
    states : int
        Size of the measured state.
    references : int
        Size of the governed reference.
    gains : ndarray, shape (references, states)
        The state part of the nominal reference, ``v_nom = gains @ s + feedforward``, divided
        by ``k1`` (Eqs. 22, 30 on every axis).
    feedforward : callable
        ``feedforward(flat, vertical) -> (N, references)``: the trajectory part, from the
        planar :class:`~refgov.quadrotor.flat_output.FlatOutput` and the
        :class:`~refgov.quadrotor.flat_output.VerticalOutput` (None for a planar reference),
        divided by ``k1``.
    start : callable
        ``start(s0, vertical0) -> s``: the layout's start from the planar start ``s0`` (8,)
        and the altitude reference ``[z_c, v_zc, a_zc]`` at ``t = 0`` (None when planar).
    """

    states: int
    references: int
    gains: np.ndarray = dataclasses.field(repr=False)
    feedforward: Callable[[Any, Any], np.ndarray] = dataclasses.field(repr=False)
    start: Callable[[np.ndarray, Any], np.ndarray] = dataclasses.field(repr=False)
