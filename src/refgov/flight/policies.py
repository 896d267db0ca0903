"""Every reference policy by name: the paper's governor and the alternatives a user would weigh.

:func:`make_policy` builds the :class:`refgov.flight.simulation.ReferencePolicy` a name
(:class:`refgov.base.options.GovernorName`) stands for:

- ``rg``: the paper's governor on ``O_inf,Z`` (:class:`~refgov.quadrotor.governor.EnvelopeGovernor`);
- ``cg``: the command governor on the same ``O_inf,Z``, the admissible reference closest to the
  nominal one (:class:`refgov.core.governors.command.CommandGovernor`);
- ``linear-rg``: the paper's governor on the classic linear set ``O_inf,L``, without lifting
  (:mod:`refgov.quadrotor.linear_design`);
- ``clamp``: no governor, the feedforward acceleration capped at ``g tan(theta_max)`` per axis
  (:mod:`refgov.quadrotor.clamp`);
- ``none``: the nominal reference unchanged (:class:`refgov.flight.simulation.NominalPolicy`);
- ``erg``: the explicit reference governor, no online optimisation (:mod:`refgov.quadrotor.erg`);
- ``cbf``: a CBF-QP safety filter on the reference, solved by OSQP (:mod:`refgov.quadrotor.cbf`).

Every policy has a ``label`` (the summary's ``governor`` field): ``rg-<kappa>``, ``cg``,
``linear-rg-<kappa>``, ``clamp``, ``none``, ``erg``, ``cbf``.
"""

from __future__ import annotations

from typing import Any

from refgov.base import constants
from refgov.io.cache import CacheSetting
from refgov.base.errors import ConfigError
from refgov.base.options import Backend, GovernorName, KappaMethod, choose, values
from refgov.quadrotor.design import EnvelopeDesign
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.flat_output import Trajectory

__all__ = ["GOVERNOR_NAMES", "SET_GOVERNORS", "envelope_governor", "make_policy"]

#: The policy names, in order.
GOVERNOR_NAMES: tuple[str, ...] = values(GovernorName)

#: The policies that run on an admissible set (and need a design).
SET_GOVERNORS: tuple[str, ...] = ("rg", "cg", "linear-rg")


def envelope_governor(
    design: Any,
    kappa_method: str | KappaMethod = "exact",
    initialisation: str = "minimise",
    backend: str | Backend = "auto",
) -> Any:
    """The paper's governor on ``design``, with its compiled C step built for a C backend.

    Parameters
    ----------
    design
        An :class:`~refgov.quadrotor.design.EnvelopeDesign` (or the linear design).
    kappa_method
        ``"exact"`` or ``"bisection"``.
    initialisation
        ``"minimise"`` or ``"update"`` (:class:`~refgov.quadrotor.governor.EnvelopeGovernor`).
    backend
        ``"auto"``, ``"numpy"``, ``"numba"``, or ``"c"`` / ``"c-float32"``: the export compiled
        with the host compiler (:func:`refgov.export.build.c_governor`, cached by hash), which
        then takes over the step.

    Returns
    -------
    EnvelopeGovernor
    """
    from refgov.quadrotor.governor import EnvelopeGovernor

    chosen = choose(Backend, backend, "backend")
    compiled = None
    if chosen in (Backend.c, Backend.c_float32):
        from refgov.export.build import c_governor

        method = choose(KappaMethod, kappa_method, "kappa_method").value
        compiled = c_governor(design, chosen.value, method)
    return EnvelopeGovernor(design, kappa_method=kappa_method, initialisation=initialisation,
                            backend=chosen, compiled=compiled)


def make_policy(
    name: str | GovernorName,
    design: EnvelopeDesign | None,
    params: QuadrotorParameters,
    *,
    trajectory: Trajectory | None = None,
    kappa_method: str | KappaMethod = "exact",
    backend: str | Backend = "auto",
    linear_design: Any = None,
    cache: CacheSetting = None,
    cg_tol: float = constants.COMMAND_GOVERNOR_TOL,
    eta: float | None = None,
    alpha: float | None = None,
) -> Any:
    """The reference policy called ``name``.

    Parameters
    ----------
    name
        ``rg``, ``cg``, ``linear-rg``, ``clamp``, ``none``, ``erg`` or ``cbf``.
    design
        The sets (:func:`refgov.quadrotor.design.design_envelope`); needed by ``rg`` and ``cg``,
        used by ``linear-rg`` for ``O_inf,Z1``'s box; ignored otherwise.
    params
        The vehicle (must be the design's).
    trajectory
        The path that will be flown; needed by ``clamp``.
    kappa_method, backend
        Of the paper's governor (``rg``, ``linear-rg``, and the start of every ``cg`` step).
    linear_design
        A ready :class:`~refgov.quadrotor.linear_design.LinearEnvelopeDesign` for ``linear-rg``
        (else computed, or read from the cache).
    cache
        Disk cache of the linear design, as for :func:`refgov.quadrotor.design.design_envelope`.
    cg_tol
        Distance tolerance of ``cg``, m/s.
    eta
        The ERG's attraction smoothing radius, m/s (> 0; default
        :data:`refgov.quadrotor.erg.DEFAULT_ERG_ETA`); only with ``erg``.
    alpha
        The CBF filter's class-K gain, 1/s (> 0; default
        :data:`refgov.quadrotor.cbf.DEFAULT_CBF_ALPHA`); only with ``cbf``.

    Returns
    -------
    ReferencePolicy

    Raises
    ------
    ConfigError
        For an unknown name, a missing design or trajectory, a design of other parameters, or
        ``cg`` on a set it cannot use (a basis of degree > 2), a non-positive ``eta`` or
        ``alpha``, or either given to another policy.
    """
    chosen = choose(GovernorName, name, "governor").value
    if eta is not None and chosen != "erg":
        raise ConfigError(f"'eta' is for governor 'erg'; governor {chosen!r} takes none.")
    if alpha is not None and chosen != "cbf":
        raise ConfigError(f"'alpha' is for governor 'cbf'; governor {chosen!r} takes none.")
    if chosen == "erg":
        from refgov.quadrotor.erg import DEFAULT_ERG_ETA, ErgPolicy

        return ErgPolicy(params, eta=DEFAULT_ERG_ETA if eta is None else eta)
    if chosen == "cbf":
        from refgov.quadrotor.cbf import DEFAULT_CBF_ALPHA, CbfPolicy

        return CbfPolicy(params, alpha=DEFAULT_CBF_ALPHA if alpha is None else alpha)
    if chosen == "none":
        from refgov.flight.simulation import NominalPolicy

        return NominalPolicy()
    if chosen == "clamp":
        if trajectory is None:
            raise ConfigError("governor 'clamp' needs the trajectory it will fly")
        from refgov.quadrotor.clamp import ClampPolicy

        return ClampPolicy(params, trajectory)
    from refgov.quadrotor.governor import EnvelopeGovernor

    if chosen == "linear-rg":
        if linear_design is None:
            from refgov.quadrotor.linear_design import linear_envelope_design

            if design is not None and design.params.fingerprint() != params.fingerprint():
                raise ConfigError("governor 'linear-rg' got the set design of another vehicle")
            linear_design = linear_envelope_design(params, design=design, cache=cache)
        elif linear_design.params.fingerprint() != params.fingerprint():
            raise ConfigError("governor 'linear-rg' got the linear design of another vehicle")
        policy = envelope_governor(linear_design, kappa_method=kappa_method, backend=backend)
        policy.label = f"linear-rg-{policy.kappa_method}"
        return policy
    if design is None:
        raise ConfigError(f"governor {chosen!r} needs the set design")
    if design.params.fingerprint() != params.fingerprint():
        raise ConfigError(f"governor {chosen!r} got the set design of another vehicle")
    if chosen == "rg":
        return envelope_governor(design, kappa_method=kappa_method, backend=backend)
    from refgov.core.governors.command import CommandGovernor

    command = CommandGovernor.from_set(design.Z, tol=cg_tol, kappa_method=kappa_method,
                                       backend=backend)
    return EnvelopeGovernor(design, governor=command, label="cg")
