"""The paper's scenarios A-C (Sec. IV) and the circle with increasing speed, as data.

All fly the R = 1.8 m circle centred at the origin (paper Sec. IV). A scenario starts at rest
(every velocity, angle and rate 0) at the reference's position at t = 0 plus ``start_offset``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from refgov.errors import ConfigError
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.trajectories import Circle, RampedCircle, Trajectory

__all__ = ["Scenario", "SCENARIOS", "get_scenario", "PAPER_RADIUS"]

#: Radius of the paper's circle, m (Sec. IV).
PAPER_RADIUS: float = 1.8


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A named run: a trajectory, where the drone starts and how long it flies.

    Attributes
    ----------
    name : str
    description : str
    trajectory_factory : Callable[[], Trajectory]
        Builds the reference trajectory.
    start_offset : (float, float)
        Start position minus the reference position at t = 0, m.
    duration : float
        s.
    """

    name: str
    description: str
    trajectory_factory: Callable[[], Trajectory]
    start_offset: tuple[float, float]
    duration: float

    def trajectory(self) -> Trajectory:
        """Return a new instance of the scenario's trajectory."""
        return self.trajectory_factory()

    def initial_state(self, params: QuadrotorParameters) -> np.ndarray:
        """Initial plant state ``s0 = [x, y, 0, 0, 0, 0, 0, 0]``, at rest.

        ``params`` is accepted so that a scenario may depend on the vehicle; the present ones
        do not.

        Returns
        -------
        ndarray, shape (8,)
        """
        del params
        s0 = np.zeros(8)
        s0[:2] = np.asarray(self.trajectory().flat(0.0).pos) + np.asarray(self.start_offset, dtype=float)
        return s0


SCENARIOS: dict[str, Scenario] = {
    sc.name: sc
    for sc in (
        Scenario(
            "paper-a",
            "Paper Sec. IV-A: w = 1 rad/s, start 0.5 m off in x and y (the governor stays idle).",
            lambda: Circle(PAPER_RADIUS, 1.0),
            (0.5, 0.5),
            20.0,
        ),
        Scenario(
            "paper-b",
            "Paper Sec. IV-B: w = 1 rad/s, start 2 m off in x and y (thrust and pitch near limits).",
            lambda: Circle(PAPER_RADIUS, 1.0),
            (2.0, 2.0),
            20.0,
        ),
        Scenario(
            "paper-c",
            "Paper Sec. IV-C: w = 2 rad/s, start 0.5 m off (infeasible under 25 deg of tilt).",
            lambda: Circle(PAPER_RADIUS, 2.0),
            (0.5, 0.5),
            20.0,
        ),
        Scenario(
            "ramp",
            "Circle whose rate ramps from 0.5 to 2.5 rad/s over 30 s, then holds, 40 s; "
            "starts at rest on the reference point (the tilt limit binds near 1.5 rad/s).",
            lambda: RampedCircle(PAPER_RADIUS, 0.5, 2.5, 30.0),
            (0.0, 0.0),
            40.0,
        ),
    )
}


def get_scenario(name: str) -> Scenario:
    """Return the scenario called ``name``.

    Raises
    ------
    ConfigError
        If there is none; the message lists the valid names.
    """
    try:
        return SCENARIOS[name]
    except (KeyError, TypeError):
        raise ConfigError(f"Unknown scenario {name!r}; valid names: {', '.join(SCENARIOS)}.") from None
