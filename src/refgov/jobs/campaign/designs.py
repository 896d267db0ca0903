"""The one place a campaign gets a set design: identified by (vehicle, lifting, disturbance).

A nominal design is :func:`refgov.quadrotor.design.design_envelope` (through its disk cache). A
robust design -- a ``designs`` entry such as ``{wind_max = [2.0, 2.0], model_mismatch =
"nonlinear"}``, the keys of a config's ``[disturbance]`` table -- is ``design_envelope(params,
lifting, disturbance=DisturbanceSpec.from_mapping(table))`` (docs/robust-design.md); the table is
checked when the campaign file is read (:func:`check_disturbance`), so nothing runs on a bad one.
A flight that flies the 3-D design (:attr:`refgov.jobs.campaign.cases.Flight.dimension`) gets
:func:`refgov.quadrotor.design_3d_sets.design_envelope_3d`, nominal or robust to the same table.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from refgov.base.errors import ConfigError
from refgov.quadrotor.design import EnvelopeDesign, design_envelope
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.robust import DisturbanceSpec

__all__ = ["build_design", "check_disturbance"]


def check_disturbance(table: Mapping[str, Any], key: str = "designs") -> DisturbanceSpec:
    """The validated :class:`DisturbanceSpec` of a campaign's robust design entry.

    Raises
    ------
    ConfigError
        One sentence naming the campaign key and the table's offending entry.
    """
    try:
        return DisturbanceSpec.from_mapping(table)
    except ConfigError as exc:
        raise ConfigError(f"Campaign key '{key}': {exc}") from None


def build_design(
    params: QuadrotorParameters,
    lifting: str,
    disturbance: Mapping[str, Any] | None = None,
    cache: Any = True,
    dimension: int = 2,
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
    dimension : {2, 3}, default 2
        3: the 3-D design (:func:`refgov.quadrotor.design_3d_sets.design_envelope_3d`), nominal
        or robust to a wind table (the robust 3-D design,
        :mod:`refgov.quadrotor.robust_3d`), for the flights that fly it
        (:attr:`refgov.jobs.campaign.cases.Flight.dimension`).

    Raises
    ------
    ConfigError
        For a malformed disturbance table, or one the robust 3-D design does not take (a model
        mismatch) with ``dimension = 3``.
    refgov.base.errors.DisturbanceTooLargeError
        When no robust set exists for it.
    """
    if dimension == 3:
        from refgov.quadrotor.design_3d_sets import design_envelope_3d

        spec = None if disturbance is None else check_disturbance(disturbance)
        return design_envelope_3d(params, lifting, cache=cache,  # type: ignore[return-value]
                                  disturbance=spec)
    if disturbance is None:
        return design_envelope(params, lifting, cache=cache)
    return design_envelope(params, lifting, cache=cache, disturbance=check_disturbance(disturbance))
