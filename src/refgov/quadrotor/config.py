"""The ``--config FILE`` of the command line: vehicle parameters and scenario overrides.

The file is TOML. Its top level holds :class:`~refgov.quadrotor.parameters.QuadrotorParameters`
fields (any not given keep their defaults); an optional ``[scenario]`` table changes how the
chosen scenario starts and how long it flies::

    T_max = 4.5
    theta_max_deg = 25.0          # pitch; roll keeps its own limit (phi_max_deg), and says so
    phi_max_deg = 25.0
    tilt_max_deg = 30.0           # optional: the tilt of the thrust axis, acos(cos theta cos phi)

    [scenario]
    start_offset = [2.0, 2.0]     # m, from the reference's position at t = 0
    start_velocity = [0.0, 0.0]   # m/s, (v_x, v_y) at t = 0
    duration = 20.0               # s

An optional ``[trajectory]`` table replaces the scenario's path (the scenario ``custom`` has
none of its own); its kinds and keys are those of :mod:`refgov.quadrotor.trajectory_config`.

An optional ``[controller]`` table chooses the closed loop the sets are designed for:
``kind = "paper"`` (the default) or ``kind = "px4"`` with ``params = "vehicle.params"``, a
QGroundControl parameter file (relative to the config file), and any PX4 parameter as an
override (:func:`refgov.quadrotor.px4_cascade.controller_from_mapping`, docs/px4-cascade.md).
Without its own ``tilt_max_deg`` the envelope's tilt limit is then ``MPC_TILTMAX_AIR``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

from refgov.base.errors import ConfigError
from refgov.base.validate import did_you_mean, number_pair, reject_unknown_keys
from refgov.io.inputs import read_toml
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.flat_output import Trajectory
from refgov.quadrotor.trajectory_config import trajectory_from_mapping

if TYPE_CHECKING:
    from refgov.quadrotor.px4_cascade import Px4Gains
    from refgov.quadrotor.robust import DisturbanceSpec



@dataclasses.dataclass(frozen=True)
class ScenarioOverrides:
    """Changes to a scenario's start and length; ``None`` keeps the scenario's own value.

    Attributes
    ----------
    start_offset : (float, float) or None
        Start position minus the reference position at t = 0, m.
    start_velocity : (float, float) or None
        ``(v_x, v_y)`` at t = 0, m/s (the scenarios start at rest).
    duration : float or None
        Flight time, s.
    trajectory : Trajectory or None
        Flown in place of the scenario's own path (the config's ``[trajectory]`` table).
    """

    start_offset: tuple[float, float] | None = None
    start_velocity: tuple[float, float] | None = None
    duration: float | None = None
    trajectory: Trajectory | None = None

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> ScenarioOverrides:
        """Validate a ``[scenario]`` table."""
        if not isinstance(data, Mapping):
            raise ConfigError("[scenario] must be a table")
        known = {f.name for f in dataclasses.fields(cls)} - {"trajectory"}  # its own table
        reject_unknown_keys(data, known, "[scenario] key(s)")
        kwargs: dict[str, Any] = {}
        for key in ("start_offset", "start_velocity"):
            if key in data:
                kwargs[key] = _pair(f"scenario.{key}", data[key])
        if "duration" in data:
            d = data["duration"]
            if isinstance(d, bool) or not isinstance(d, (int, float)) or not math.isfinite(d) or d <= 0:
                raise ConfigError(f"'scenario.duration' must be a positive number of seconds, got {d!r}.")
            kwargs["duration"] = float(d)
        return cls(**kwargs)


def _pair(name: str, value: Any) -> tuple[float, float]:
    return number_pair(f"'{name}'", value, what="two finite numbers")


class Config(NamedTuple):
    """Everything a config file says.

    Attributes
    ----------
    params : QuadrotorParameters
        The top-level keys.
    overrides : ScenarioOverrides
        The ``[scenario]`` and ``[trajectory]`` tables.
    disturbance : DisturbanceSpec or None
        The ``[disturbance]`` table (None: the nominal design), see
        :class:`refgov.quadrotor.disturbance.DisturbanceSpec`.
    controller : Px4Gains or None
        The ``[controller]`` table: None for the paper's controller, the PX4 cascade's
        parameters for ``kind = "px4"`` (:mod:`refgov.quadrotor.px4_cascade`).
    """

    params: QuadrotorParameters
    overrides: ScenarioOverrides
    disturbance: DisturbanceSpec | None
    controller: Px4Gains | None = None


#: The tables a config file may hold; everything else at its top level is a vehicle parameter.
CONFIG_TABLES: tuple[str, ...] = ("scenario", "trajectory", "disturbance", "controller")


def read_config(path: str | Path | None) -> Config:
    """Read a config file; ``None`` gives the defaults.

    Raises
    ------
    ConfigError
        If the file cannot be read, is not TOML, or holds unknown keys or invalid values.
    """
    if path is None:
        return Config(QuadrotorParameters(), ScenarioOverrides(), None)
    doc = read_toml(path, "config file")
    tables = [k for k, v in doc.items() if isinstance(v, dict) and k not in CONFIG_TABLES]
    if tables:  # a misspelt [scenario] is no unknown quadrotor parameter
        shown = ", ".join(f"[{t}]" for t in CONFIG_TABLES)
        hint = did_you_mean(tables[0], CONFIG_TABLES, "[{}]")
        raise ConfigError(f"{path}: unknown table [{tables[0]}] (the tables are {shown}; the "
                          f"vehicle's parameters go at the top level){hint or '.'}")
    overrides = ScenarioOverrides.from_mapping(doc.pop("scenario", {}))
    if "trajectory" in doc:  # relative file names are relative to the config file's folder
        trajectory = trajectory_from_mapping(doc.pop("trajectory"), Path(path).parent)
        overrides = dataclasses.replace(overrides, trajectory=trajectory)
    disturbance = None
    if "disturbance" in doc:
        from refgov.quadrotor.robust import DisturbanceSpec

        disturbance = DisturbanceSpec.from_mapping(doc.pop("disturbance"))
    controller = None
    if "controller" in doc:
        from refgov.quadrotor.px4_cascade import controller_from_mapping, px4_loop

        controller = controller_from_mapping(doc.pop("controller"), Path(path).parent)
        if controller is not None and not any(k in doc for k in ("tilt_max", "tilt_max_deg")):
            doc["tilt_max_deg"] = controller["MPC_TILTMAX_AIR"]  # the envelope's tilt: PX4's
    params = QuadrotorParameters.from_mapping(doc)
    if controller is not None:
        if disturbance is not None and not disturbance.is_none:
            raise ConfigError(f"{path}: the robust design ([disturbance]) is derived for the paper's "
                              "inner loops, not for [controller] kind = 'px4'.")
        px4_loop(params, controller)  # an unstable loop is refused here, naming the loop
    return Config(params, overrides, disturbance, controller)


def load_config(path: str | Path | None) -> tuple[QuadrotorParameters, ScenarioOverrides]:
    """The parameters and scenario overrides of a config file (:func:`read_config`)."""
    config = read_config(path)
    return config.params, config.overrides
