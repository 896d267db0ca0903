"""The paper's reference governor in the quadrotor's loop (Sec. III C).

:class:`EnvelopeGovernor` is a :class:`refgov.flight.simulation.ReferencePolicy`: at every sample it
takes the plant state ``s = [x, y, v_x, theta, q, v_y, phi, p]`` and the nominal reference
``v_nom = (r2, r1) / k1`` (Eqs. 22, 30) and returns the governed reference and its kappa, from
the generic :class:`refgov.core.governors.PolynomialReferenceGovernor` on ``O_inf,Z``.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from refgov.core.governors import GovernorStep, PolynomialReferenceGovernor
from refgov.base.errors import ConfigError
from refgov.base.options import Backend, Initialisation, KappaMethod, choose, values
from refgov.quadrotor.design import EnvelopeDesign

#: Positions in the plant state ``s`` of the design state's non-reference coordinates
#: ``[v_x, theta, q, v_y, phi, p]`` (the design state minus v_lon, v_lat), and with motor lag
#: the lag states after them (a tilt plant's 10-entry design state).
_PLANT_TO_DESIGN = slice(2, None)

INITIALISATIONS = values(Initialisation)


class EnvelopeGovernor:
    """Flight-envelope protection: the paper's governor as a simulation policy.

    Parameters
    ----------
    design
        The sets (only ``O_inf,Z`` is used on-line).
    kappa_method
        ``"exact"`` (closed form, default) or ``"bisection"`` (the paper's method).
    initialisation
        ``"minimise"`` (default, the paper's start-up: ``min ||v - v_nom(0)||`` over admissible
        v, multi-start SLSQP, a few ms), ``"segment"`` (the update law's exact kappa from an
        admissible anchor, the current velocity or 0: admissible by construction, well under a
        millisecond, not the closest reference) or ``"update"`` (the ordinary update law from
        ``v(-1) = 0``, admissible whenever the drone starts at rest).
    backend
        ``"auto"`` (numba when installed), ``"numpy"`` or ``"numba"`` for the Python governor;
        or a C export compiled with the host compiler: ``"c"`` (float64, the same answers) or
        ``"c-float32"`` (sound float32), whose step is then given as ``compiled``. The C code
        replaces the step; the start-up step stays in Python.
    governor
        The generic governor to run instead of ``design.reference_governor(...)`` (anything with
        ``step``, ``step_trusted``, ``initialise`` and ``kappa_method``, e.g. a
        :class:`refgov.core.governors.command.CommandGovernor`); ``kappa_method`` and ``backend`` are
        then not used.
    label
        The ``governor`` field of the summary (default ``"rg-<kappa method>"``).
    compiled
        For ``backend="c"`` or ``"c-float32"``: the compiled step
        (:func:`refgov.export.build.c_governor` of this design, backend and kappa method), which
        this layer does not build itself (the export sits above it);
        :func:`refgov.flight.policies.envelope_governor` builds both.

    Attributes
    ----------
    label : str
        ``"rg-exact"`` or ``"rg-bisection"`` unless given: the ``governor`` field of the summary.
    initial_kappa : float
        The kappa recorded at sample 0: the update law's kappa for ``"update"``; for
        ``"minimise"``, 1 when ``v_nom(0)`` was admissible and 0 otherwise.
    last_step_seconds : float or None
        Time of the last :meth:`step`, s, measured around the governor's own work.
    inadmissible_steps : int
        Samples at which even kappa = 0 was outside the set (never, on the design model).
    """

    def __init__(
        self,
        design: EnvelopeDesign,
        kappa_method: str | KappaMethod = "exact",
        initialisation: str | Initialisation = "minimise",
        backend: str | Backend = "auto",
        *,
        governor: Any = None,
        label: str | None = None,
        compiled: Any = None,
    ) -> None:
        self.design = design
        self.initialisation = choose(Initialisation, initialisation, "initialisation").value
        backend = choose(Backend, backend, "backend")
        uses_c = governor is None and backend in (Backend.c, Backend.c_float32)
        if governor is None:
            self._governor = design.reference_governor(kappa_method, "auto" if uses_c else backend)
        else:
            self._governor = governor
        if self.initialisation == "segment":
            # the paper's governor does the start-up (inside cg too); set on this instance only
            paper = getattr(self._governor, "governor", self._governor)
            if not hasattr(paper, "start_method"):
                raise ConfigError("initialisation 'segment' needs the paper's governor underneath")
            paper.start_method = "segment"
        self.kappa_method = self._governor.kappa_method
        self.label = f"rg-{self.kappa_method}" if label is None else str(label)
        if compiled is not None and not uses_c:
            raise ConfigError(f"a compiled step is for backend 'c' or 'c-float32', not {backend.value!r}")
        if uses_c:  # the compiled export takes over the step
            if compiled is None:
                raise ConfigError(f"backend {backend.value!r} needs its compiled step (compiled=): "
                                  "refgov.flight.policies.envelope_governor builds both")
            self._c_governor = compiled
            self._c_governor.attach(self._governor)  # its step_trusted and initialise
            if label is None:
                self.label += f"-{backend.value}"
        self.initial_kappa = 1.0
        self.last_step_seconds: float | None = None
        self.inadmissible_steps = 0
        # The design says which plant coordinates its governor takes (the 3-D design: the
        # plant state without x, y and z) and which of them are the velocities (the anchors of
        # the "segment" start); the planar default is s[2:] and (v_x, v_y).
        self._index = getattr(design, "plant_to_design", _PLANT_TO_DESIGN)
        self._velocities = list(getattr(design, "velocity_index", (0, 3)))
        self._v = np.zeros(len(getattr(getattr(design, "Z", None), "reference_index", (3, 7))))

    @property
    def governor(self) -> PolynomialReferenceGovernor | Any:
        """The generic governor underneath."""
        return self._governor

    @property
    def c_governor(self) -> Any:
        """The compiled C export that steps this governor (``backend="c"`` or ``"c-float32"``,
        :class:`refgov.export.build.CGovernor`), or None."""
        return getattr(self, "_c_governor", None)

    def reset(self, t0: float, s0: np.ndarray, v_nom0: np.ndarray) -> np.ndarray:
        """Start a run: the reference applied on ``[t0, t0 + Ts)``.

        Parameters
        ----------
        t0 : float
            Start time, s (unused: the governor is time-invariant).
        s0 : numpy.ndarray, shape (8,)
            The plant state at the start (SI units, angles in rad).
        v_nom0 : numpy.ndarray, shape (2,)
            The nominal velocity reference at the start, m/s.

        Raises
        ------
        refgov.base.errors.InfeasibleStartError
            If no admissible reference exists for the starting state.
        """
        del t0
        x = np.asarray(s0, dtype=float)[self._index]
        v_nom0 = np.asarray(v_nom0, dtype=float)
        self.inadmissible_steps = 0
        start = time.perf_counter()
        if self.initialisation == "update":
            step = self._governor.step(x, np.zeros(self._v.size), v_nom0)
            if step.admissible:
                self._v, self.initial_kappa = step.v, step.kappa
                self.last_step_seconds = time.perf_counter() - start
                return self._v.copy()
        if self.initialisation == "segment":  # anchors: hold the current velocity, then 0
            v0 = self._governor.initialise(x, v_nom0, x[self._velocities])
        else:
            v0 = self._governor.initialise(x, v_nom0)
        self.initial_kappa = 1.0 if np.array_equal(v0, v_nom0) else 0.0
        self._v = v0
        self.last_step_seconds = time.perf_counter() - start
        return v0.copy()

    def step(self, t: float, s: np.ndarray, v_nom: np.ndarray) -> GovernorStep:
        """``v(k) = beta v(k-1) + kappa (v_nom(k) - beta v(k-1))`` with the largest safe kappa.

        Returns the :class:`~refgov.core.governors.GovernorStep` of the generic governor (``v``,
        ``kappa``, ``admissible``), the convention of every governor in refgov.

        Parameters
        ----------
        t : float
            Time of the sample, s (unused: the governor is time-invariant).
        s : numpy.ndarray, shape (8,)
            The plant state (SI units, angles in rad), float64.
        v_nom : numpy.ndarray, shape (2,)
            The nominal velocity reference, m/s, float64 (non-finite: missing, the fallback).
        """
        del t
        start = time.perf_counter()
        # the engine hands over float64 arrays of the right shapes: skip the input checks
        v, kappa, admissible = self._governor.step_trusted(s[self._index], self._v, v_nom)
        self.last_step_seconds = time.perf_counter() - start
        if not admissible:
            self.inadmissible_steps += 1
        self._v = v
        return GovernorStep(v, kappa, admissible)
