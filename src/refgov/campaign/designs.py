"""The one place a campaign gets a set design: identified by (vehicle, lifting, disturbance).

A nominal design is :func:`refgov.quadrotor.design.design_envelope` (through its disk cache). A
robust design -- a ``designs`` entry such as ``{wind_max = [2.0, 2.0], model_mismatch =
"nonlinear"}`` -- is ``design_envelope(params, lifting, disturbance=...)``, which the robust-design
work adds; until ``design_envelope`` takes a ``disturbance`` argument, asking for one raises a
:class:`~refgov.errors.ConfigError` saying so (checked when the campaign file is read, so nothing
runs).
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from typing import Any

from refgov.errors import ConfigError
from refgov.quadrotor.design import EnvelopeDesign, design_envelope
from refgov.quadrotor.parameters import QuadrotorParameters

__all__ = ["build_design", "check_robust_design_support", "robust_designs_supported"]


def robust_designs_supported() -> bool:
    """Whether :func:`design_envelope` takes a ``disturbance`` argument."""
    return "disturbance" in inspect.signature(design_envelope).parameters


def check_robust_design_support(key: str = "designs") -> None:
    """Raise the ConfigError of :func:`build_design` for a robust design when there is no support."""
    if not robust_designs_supported():
        raise ConfigError(
            f"Campaign key '{key}' asks for a robust design (a disturbance table), which needs "
            "design_envelope(params, lifting, disturbance=...); this refgov has no robust design "
            "yet, so use \"nominal\" or \"none\"."
        )


def build_design(
    params: QuadrotorParameters,
    lifting: str,
    disturbance: Mapping[str, Any] | None = None,
    cache: Any = True,
) -> EnvelopeDesign:
    """The set design of one vehicle: nominal, or robust for ``disturbance``; a Dask task.

    Parameters
    ----------
    params : QuadrotorParameters
    lifting : str
        ``"full"`` or ``"minimal"``.
    disturbance : mapping, optional
        The robust design's table (``wind_max`` m/s per axis, ``model_mismatch``); None for the
        nominal design.
    cache : bool or path
        As :func:`design_envelope`'s ``cache`` (a campaign is a command-line job: on by default).

    Raises
    ------
    ConfigError
        For a disturbance while :func:`design_envelope` has no ``disturbance`` argument.
    """
    if disturbance is None:
        return design_envelope(params, lifting, cache=cache)
    check_robust_design_support()
    return design_envelope(params, lifting, cache=cache, disturbance=dict(disturbance))  # type: ignore[call-arg]
