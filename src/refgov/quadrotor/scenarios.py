"""The paper's scenarios A-C (Sec. IV), the circle with increasing speed, and two other paths.

The paper's scenarios and ``ramp`` fly the R = 1.8 m circle centred at the origin (paper
Sec. IV); ``lemniscate`` flies a figure eight and ``square`` a minimum-snap path round a square;
``stop`` flies a fast circle whose reference stream fails mid-flight. ``helix``, ``climb`` and
``dive`` climb and descend (3-D references, :mod:`refgov.quadrotor.vertical`: on the design
plant the 3-D design governs them, on the rigid-body plants the altitude loop follows the
altitude ungoverned). ``custom`` has no path of
its own: it flies the config file's
``[trajectory]`` table (:mod:`refgov.quadrotor.trajectory_config`). A scenario starts at rest (every
velocity, angle and rate 0) at the reference's position at t = 0 plus ``start_offset``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from refgov.base.errors import ConfigError
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.flat_output import Trajectory
from refgov.quadrotor.paths import MinimumSnapPath
from refgov.quadrotor.trajectories import Circle, FailingReference, Lemniscate, RampedCircle
from refgov.quadrotor.legs import PEAK_SPEED_FACTOR, RestToRestPath
from refgov.quadrotor.vertical import ClimbSchedule, WithAltitude, vertical_acceleration_limits

__all__ = [
    "Scenario",
    "SCENARIOS",
    "SPATIAL_SCENARIOS",
    "CUSTOM",
    "all_scenarios",
    "get_scenario",
    "PAPER_RADIUS",
    "SQUARE_CORNERS",
    "SQUARE_WAYPOINTS",
    "STOP_RATE",
    "STOP_FAILURE_TIME",
    "HELIX_RATE",
    "HELIX_CLIMB_MPS",
    "CLIMB_ACCEL_FRACTION",
    "DIVE_ACCEL_FRACTION",
]

#: Radius of the paper's circle, m (Sec. IV).
PAPER_RADIUS: float = 1.8

#: Corners of the ``square`` scenario's 4 m square, in flight order and back to the start, m.
SQUARE_CORNERS: tuple[tuple[float, float], ...] = ((0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0), (0.0, 0.0))
#: Distance from each corner of a point added on both of its edges, m. Through the corners alone
#: the minimum-snap path rounds the square into a loop up to 0.87 m outside it (and breaks the
#: tilt limit all along the loop, not at the corners); with these points it keeps to the edges
#: (within 0.30 m) and turns at the corners.
SQUARE_EDGE_POINT_M: float = 1.0


def _square_waypoints() -> tuple[tuple[float, float], ...]:
    """The corners, with a point :data:`SQUARE_EDGE_POINT_M` from each end of every edge."""
    pts = [SQUARE_CORNERS[0]]
    for a, b in zip(SQUARE_CORNERS[:-1], SQUARE_CORNERS[1:]):
        d = np.subtract(b, a) / np.hypot(*np.subtract(b, a))
        near_a, near_b = np.add(a, SQUARE_EDGE_POINT_M * d), np.subtract(b, SQUARE_EDGE_POINT_M * d)
        pts += [tuple(map(float, near_a)), tuple(map(float, near_b)), b]
    return tuple(pts)


#: The ``square`` scenario's waypoints, m.
SQUARE_WAYPOINTS: tuple[tuple[float, float], ...] = _square_waypoints()

#: Angular rate of the ``stop`` scenario's circle (R = :data:`PAPER_RADIUS`), rad/s: past the
#: 1.49 rad/s that 25 deg of tilt allow on that circle, so that the governor is holding the drone
#: at the tilt limit (kappa < 1 at every sample) when the stream fails.
STOP_RATE: float = 1.7
#: When the ``stop`` scenario's reference stream fails, s.
STOP_FAILURE_TIME: float = 8.0

# ---------------------------------------------------------------------- 3-D scenarios
# Their numbers come from the default vehicle's vertical acceleration bounds
# (refgov.quadrotor.vertical.vertical_acceleration_limits): a_up = 4 T_max / m - g = 19.70 m/s^2
# (T_max = 4.5 N, m = 0.61 kg) and a_down = 4 T_floor / m - g = -9.81 m/s^2 (T_floor = 0 N).
_A_DOWN, _A_UP = vertical_acceleration_limits(QuadrotorParameters())

#: The ``helix`` scenario's angular rate on the paper's circle, rad/s, and its climb rate, m/s.
HELIX_RATE: float = 1.5
HELIX_CLIMB_MPS: float = 1.0
#: The ``helix`` scenario's climb-rate changes take this long, s: the largest, from +1 to -1 m/s,
#: peaks at 315/128 * 2 / 2 = 2.46 m/s^2, an eighth of a_up and a quarter of |a_down|.
HELIX_RAMP_S: float = 2.0
#: The ``climb`` scenario's steps, m, and their peak acceleration as a fraction of the tighter
#: of |a_down| and a_up: a rest-to-rest step accelerates and decelerates by the same peak, so
#: the floor (|a_down| = g < a_up) sets it; 0.8 g leaves the rotors 0.2 of the hover thrust at the
#: top of each step up and the bottom of each step down.
CLIMB_STEP_M: float = 3.0
CLIMB_ACCEL_FRACTION: float = 0.8
#: The ``climb`` scenario's speed limit on its steps, m/s (the acceleration limit is the one that
#: binds: each 3 m step takes 1.89 s and peaks at 3.9 m/s).
CLIMB_SPEED_MPS: float = 4.0
#: The ``dive`` scenario enters its descent at this fraction of a_down (the rotors then carry a
#: tenth of the weight, and the circle's torques push the lowest rotor to the floor), at
#: :data:`DIVE_DESCENT_MPS`, and stops it at the same acceleration, upward (inside a_up).
DIVE_ACCEL_FRACTION: float = 0.9
DIVE_DESCENT_MPS: float = 4.0


def _helix() -> Trajectory:
    """The paper's circle at 1.5 rad/s climbing at 1 m/s from t = 0, descending from t = 8 s."""
    profile = ClimbSchedule(0.0, (0.0, 8.0, 16.0), (HELIX_CLIMB_MPS, -HELIX_CLIMB_MPS, 0.0), HELIX_RAMP_S)
    return WithAltitude(Circle(PAPER_RADIUS, HELIX_RATE), profile)


def _climb() -> Trajectory:
    """Steps of 3 m up, down, up and down from t = 1 s, at 0.8 of the floor's acceleration."""
    levels = (0.0, CLIMB_STEP_M, 0.0, CLIMB_STEP_M, 0.0)
    accel = CLIMB_ACCEL_FRACTION * min(_A_UP, -_A_DOWN)
    return RestToRestPath.from_limits([(0.0, 0.0, z) for z in levels], CLIMB_SPEED_MPS, accel, start_time=1.0)


def _dive() -> Trajectory:
    """The paper's circle at 1.5 rad/s, diving at 4 m/s from t = 2 s (entered at 0.9 a_down) until t = 8 s."""
    ramp = PEAK_SPEED_FACTOR * DIVE_DESCENT_MPS / (DIVE_ACCEL_FRACTION * -_A_DOWN)
    profile = ClimbSchedule(0.0, (2.0, 8.0), (-DIVE_DESCENT_MPS, 0.0), ramp)
    return WithAltitude(Circle(PAPER_RADIUS, HELIX_RATE), profile)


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
        Scenario(
            "lemniscate",
            "Figure eight 5 m x 2.5 m (Gerono, a = 2.5 m) at 1 rad/s from rest on its start, 20 s; "
            "ungoverned, the lobes need 29.6 deg of tilt.",
            lambda: Lemniscate(2.5, 1.0),
            (0.0, 0.0),
            20.0,
        ),
        Scenario(
            "square",
            "Minimum-snap path round a 4 m square (corners, and points 1 m from them) at 2 m/s "
            "cruise, from rest to rest, 12 s; ungoverned, the corners need 33.6 deg of tilt.",
            lambda: MinimumSnapPath.from_speed(SQUARE_WAYPOINTS, 2.0),
            (0.0, 0.0),
            12.0,
        ),
        Scenario(
            "stop",
            "The 1.8 m circle at 1.7 rad/s, past the 1.49 rad/s that 25 deg allow, so the governor "
            "holds the tilt limit when the reference stream fails (NaN, a lost link) at t = 8 s; "
            "the drone must come to rest inside the envelope, 16 s.",
            lambda: FailingReference(Circle(PAPER_RADIUS, STOP_RATE), STOP_FAILURE_TIME),
            (0.0, 0.0),
            16.0,
        ),
    )
}


#: The 3-D scenarios (they climb and descend): the design plant flies them with the 3-D design,
#: the rigid-body plants with their altitude loop following the altitude. Apart from
#: :data:`SCENARIOS` (the planar flights every plant and the demo fly), in :func:`all_scenarios`.
SPATIAL_SCENARIOS: dict[str, Scenario] = {
    sc.name: sc
    for sc in (
        Scenario(
            "helix",
            "3-D: the 1.8 m circle at 1.5 rad/s climbing at 1 m/s, descending at 1 m/s from t = 8 s "
            "(2 s changes), back to the start altitude at t = 18 s, 20 s.",
            _helix,
            (0.0, 0.0),
            20.0,
        ),
        Scenario(
            "climb",
            "3-D: vertical steps of 3 m up, down, up, down from t = 1 s, momentarily at rest at each level, "
            "accelerating at 0.8 g (the thrust floor's g sets it), 10 s.",
            _climb,
            (0.0, 0.0),
            10.0,
        ),
        Scenario(
            "dive",
            "3-D: the 1.8 m circle at 1.5 rad/s diving at 4 m/s from t = 2 s to 8 s, entered at "
            "0.9 g down (the thrust floor binds), 12 s.",
            _dive,
            (0.0, 0.0),
            12.0,
        ),
    )
}


def _no_path() -> Trajectory:
    raise ConfigError("Scenario 'custom' flies the [trajectory] table of a --config file, "
                      "and none was given.")


#: The scenario that flies the config's ``[trajectory]`` table alone (an error without one).
CUSTOM: Scenario = Scenario(
    "custom",
    "The path of the --config file's [trajectory] table, from rest on its point at t = 0, 20 s.",
    _no_path,
    (0.0, 0.0),
    20.0,
)


def all_scenarios() -> dict[str, Scenario]:
    """Every scenario name: the planar :data:`SCENARIOS`, the 3-D :data:`SPATIAL_SCENARIOS`, then :data:`CUSTOM`."""
    return {**SCENARIOS, **SPATIAL_SCENARIOS, CUSTOM.name: CUSTOM}


def get_scenario(name: str) -> Scenario:
    """Return the scenario called ``name``.

    Parameters
    ----------
    name : str
        A scenario name, e.g. ``"paper-c"`` (``refgov simulate --list``).

    Raises
    ------
    ConfigError
        If there is none; the message lists the valid names.
    """
    scenarios = all_scenarios()
    try:
        return scenarios[name]
    except (KeyError, TypeError):
        raise ConfigError(f"Unknown scenario {name!r}; valid names: {', '.join(scenarios)}.") from None
