"""Plants the governed quadrotor can fly on (issue 6: independent validation).

- ``"design"``: the paper's linear closed loop, advanced exactly (:class:`DesignPlant`);
- ``"nonlinear"``: the full nonlinear rigid body with rotor saturation (:class:`NonlinearPlant`);
- ``"rotorpy"``: RotorPy's multirotor (optional extra ``refgov[rotorpy]``), imported lazily;
- ``"crazyflow"``: crazyflow's Crazyflie (optional extra ``refgov[crazyflow]``), run in a child
  process (:mod:`refgov.flight.plants.crazyflow_plant`).

The PX4 cascade (docs/px4-cascade.md) flies its own plants, whose state is the cascade's:
:mod:`refgov.flight.plants.px4_cascade` (its design plant) and
:mod:`refgov.flight.plants.px4_rigid` (the rigid body and RotorPy flown by PX4's cascade),
through :func:`refgov.flight.px4_flight.fly_px4`.

:func:`make_plant` builds one by name; pass it to :func:`refgov.flight.simulation.simulate` as
``plant=``. :mod:`refgov.jobs.validation` compares the plants and searches the design margin.
"""

from __future__ import annotations

from typing import Any

from refgov.base.errors import ConfigError
from refgov.base.options import PlantName, choose, values
from refgov.flight.plants.base import FlightRecord, Plant, PlantInterval
from refgov.flight.plants.design import DesignPlant
from refgov.flight.plants.nonlinear import InnerLoop, NonlinearPlant
from refgov.quadrotor.parameters import QuadrotorParameters

__all__ = [
    "PLANTS", "FlightRecord", "Plant", "PlantInterval", "DesignPlant", "NonlinearPlant",
    "InnerLoop", "make_plant", "plant_options",
]  # fmt: skip

#: Names understood by :func:`make_plant`.
PLANTS: tuple[str, ...] = values(PlantName)


def plant_options(name: str | PlantName, robust_spec: Any = None) -> dict[str, Any]:
    """The plant options a design needs: ``inner_loop`` of a robust design's
    :class:`~refgov.quadrotor.disturbance.DisturbanceSpec` on the rigid-body plants.

    A robust design for ``inner_loop = "tilt"`` holds only when the plant flies that loop, so the
    flights that use the design build their plant with these options.

    Parameters
    ----------
    name : {"design", "nonlinear", "rotorpy", "crazyflow"}
    robust_spec : DisturbanceSpec or None
        The design's spec (None: a nominal design).

    Returns
    -------
    dict
        ``{}`` or ``{"inner_loop": ...}``, with the spec's ``inner_rate_hz`` (the nonlinear
        plant's) or ``inner_dt`` (RotorPy's) when the design is for a sampled loop, and RotorPy's
        ``speed_lead`` for ``model_mismatch = "rotorpy"``.
    """
    name = choose(PlantName, name, "plant").value
    loop = getattr(robust_spec, "inner_loop", "paper")
    if name == "design" or loop == "paper":
        return {}
    rate = getattr(robust_spec, "inner_rate_hz", None)
    if rate is None:
        return {"inner_loop": loop}
    # A design for the loop sampled at inner_rate_hz: the plant samples it so; a design for
    # RotorPy's motors (lagged speeds) has RotorPy's controller lead their speeds.
    if name == "nonlinear":
        return {"inner_loop": loop, "inner_rate_hz": rate}
    speeds = name == "rotorpy" and getattr(robust_spec, "model_mismatch", "none") == "rotorpy"
    return {"inner_loop": loop, "inner_dt": 1.0 / rate, **({"speed_lead": True} if speeds else {})}


def make_plant(
    name: str | PlantName, params: QuadrotorParameters, *, wind: Any = None, **options: Any
) -> Plant:
    """Build the plant called ``name`` for ``params``.

    Parameters
    ----------
    name : {"design", "nonlinear", "rotorpy", "crazyflow"}
    params : QuadrotorParameters
    wind : refgov.flight.wind.Wind, optional
        The horizontal wind the plant flies in (RotorPy also takes its own wind profiles).
    **options
        Passed to the plant's constructor: :class:`NonlinearPlant` (``thrust_law``,
        ``inner_rate_hz``, ``z_ref``, gains, tolerances) or
        :class:`refgov.flight.plants.rotorpy_plant.RotorPyPlant` (``inner_dt``, ``k_eta``, ``tau_m``, ...)
        or :class:`refgov.flight.plants.crazyflow_plant.CrazyflowPlant` (``freq``, ``integrator``,
        ``allow_mismatch``, ...).
        The design plant takes none.

    Raises
    ------
    ConfigError
        On an unknown name or option, when RotorPy or crazyflow is not installed (the message
        names the extra), or when the vehicle is not crazyflow's (``"crazyflow"``).
    """
    name = choose(PlantName, name, "plant").value
    try:
        if name == "design":
            if options:
                raise ConfigError(f"The design plant takes no options, got {', '.join(sorted(options))}.")
            return DesignPlant(params, wind=wind)
        if name == "nonlinear":
            return NonlinearPlant(params, wind=wind, **options)
        if name == "rotorpy":
            from refgov.flight.plants.rotorpy_plant import RotorPyPlant

            return RotorPyPlant(params, wind=wind, **options)
        if name == "crazyflow":
            from refgov.flight.plants.crazyflow_plant import CrazyflowPlant

            return CrazyflowPlant(params, wind=wind, **options)
    except TypeError as exc:
        raise ConfigError(f"Bad option for the {name!r} plant: {exc}.") from None
    raise AssertionError(f"unhandled plant {name!r}")  # choose() admits only PLANTS
