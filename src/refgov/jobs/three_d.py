"""Which flights fly the 3-D design (docs/three-dimensions.md): one selection for ``refgov
simulate`` (:func:`refgov.jobs.runs.run_scenario`) and the campaigns
(:attr:`refgov.jobs.campaign.cases.Flight.dimension`), what the 3-D design refuses, and the plant
it flies on.
"""

from __future__ import annotations

from typing import Any

from refgov.base.errors import ConfigError
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.robust import DisturbanceSpec

__all__ = ["check_design_3d", "flies_3d", "plant_3d", "rigid_body_3d", "rigid_spec_3d"]


def flies_3d(spatial: bool, plant: str, params: QuadrotorParameters, governor: str, wind: Any,
             disturbance: Any, design: Any = None) -> bool:
    """Whether a flight flies the 3-D design: a 3-D reference (``spatial``) on the design plant
    (:func:`check_design_3d` says what it refuses), or on a rigid body the design covers
    (:func:`rigid_body_3d`; ``wind`` None in still air, ``disturbance`` a spec or table). Both
    ``refgov simulate`` and the campaigns (``Flight.dimension``) ask here."""
    return spatial and (plant == "design" or rigid_body_3d(plant, params, governor, wind,
                                                          disturbance, design))


def check_design_3d(governor: str, wind: Any, disturbance: Any, design: Any) -> None:
    """What the 3-D design flies: the paper's governor or none, in any horizontal wind; nominal,
    or robust to a wind box (:func:`refgov.quadrotor.robust_3d.check_spec_3d` refuses the rest,
    here, before anything flies).

    Raises
    ------
    refgov.base.errors.ConfigError
        One line naming what the 3-D design does not take.
    """
    if governor not in ("rg", "none"):
        raise ConfigError(f"This reference climbs or descends, so the design plant flies the 3-D design, "
                          f"and governor {governor!r} is built on the planar design (use rg or none).")
    if disturbance is not None and governor != "none":
        from refgov.quadrotor.robust_3d import check_spec_3d

        check_spec_3d(_as_spec(disturbance))  # the nominal spec (no wind, no mismatch) passes too


def _as_spec(disturbance: Any) -> DisturbanceSpec:
    return disturbance if isinstance(disturbance, DisturbanceSpec) else DisturbanceSpec.from_mapping(disturbance)


def rigid_spec_3d(disturbance: Any, design: Any = None) -> DisturbanceSpec | None:
    """The spec of the rigid-body robust 3-D design (``model_mismatch = "nonlinear"``) a flight
    asks for, by its design or its ``[disturbance]`` table; None for any other."""
    robust = getattr(design, "robust", None)
    spec = robust.spec if robust is not None else (None if disturbance is None else _as_spec(disturbance))
    return spec if spec is not None and spec.model_mismatch == "nonlinear" else None


def rigid_body_3d(plant: str, params: QuadrotorParameters, governor: str, wind: Any,
                  disturbance: Any, design: Any) -> bool:
    """Whether a 3-D reference on a rigid-body ``plant`` flies the 3-D design with its inner loop
    (:class:`refgov.flight.plants.nonlinear_3d.NonlinearPlant3D`,
    :class:`refgov.flight.plants.rotorpy_3d.RotorPyPlant3D`): on the nonlinear and rotorpy
    plants, with the paper's governor or none, in still air, nominal, without the vehicle's
    motor lag (what the 3-D design covers); or on the nonlinear plant in any horizontal wind with
    the rigid-body robust 3-D design (``model_mismatch = "nonlinear"``,
    :mod:`refgov.quadrotor.robust_rigid_3d`). Otherwise the planar design governs the horizontal
    part and the altitude is followed ungoverned (docs/three-dimensions.md)."""
    if plant == "nonlinear" and governor in ("rg", "none") and params.tau_m is None \
            and rigid_spec_3d(disturbance, design) is not None:
        return True
    return (plant in ("nonlinear", "rotorpy") and governor in ("rg", "none") and wind is None
            and disturbance is None and getattr(design, "robust", None) is None and params.tau_m is None)


def plant_3d(params: QuadrotorParameters, wind: Any, plant: str = "design", disturbance: Any = None,
             design: Any = None) -> Any:
    """The 3-D design plant, or the rigid body of ``plant`` under the 3-D inner loop (with the
    yaw law of the rigid-body robust design when the flight's spec is ``model_mismatch =
    "nonlinear"``, :func:`rigid_spec_3d`)."""
    if plant == "nonlinear":
        from refgov.flight.plants.nonlinear_3d import NonlinearPlant3D

        rigid = rigid_spec_3d(disturbance, design) is not None
        return NonlinearPlant3D(params, wind=wind, yaw="rate" if rigid else "hold")
    if plant == "rotorpy":
        from refgov.flight.plants.rotorpy_3d import RotorPyPlant3D

        return RotorPyPlant3D(params, wind=wind)
    from refgov.flight.plants.design_3d import DesignPlant3D

    return DesignPlant3D(params, wind=wind)
