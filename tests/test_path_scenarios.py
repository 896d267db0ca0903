"""The ``lemniscate`` and ``square`` scenarios: the ungoverned drone breaks the tilt limit where
the description says, the governed one holds the envelope (design plant)."""

from __future__ import annotations

import numpy as np
import pytest

from refgov.base.constants import VIOLATION_TOL
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import envelope_violation, rotor_thrusts
from refgov.jobs.runs import run_scenario
from refgov.quadrotor.scenarios import SQUARE_CORNERS, get_scenario
from refgov.quadrotor.trajectories import Lemniscate, MinimumSnapPath

PARAMS = QuadrotorParameters()
#: The lemniscate's start-up transient is over by then (k_p = 2 1/s), s.
SETTLED_S = 8.0


@pytest.fixture(scope="module")
def runs(default_design):  # noqa: ANN001, ANN201
    return {name: run_scenario(name, PARAMS, design=default_design) for name in ("lemniscate", "square")}


def _tilt_deg(result) -> np.ndarray:  # noqa: ANN001
    return np.degrees(np.maximum(np.abs(result.s[:, 3]), np.abs(result.s[:, 6])))


def _excess(result) -> np.ndarray:  # noqa: ANN001
    """Envelope violation per sample, recomputed from (s_k, v_k) with the thrust equations."""
    return envelope_violation(PARAMS, rotor_thrusts(PARAMS, result.s, result.v), result.s[:, 3], result.s[:, 6])


@pytest.mark.parametrize("name", ["lemniscate", "square"])
def test_governed_flight_holds_the_envelope(runs, name: str) -> None:  # noqa: ANN001
    run = runs[name]
    assert run.summary["violations"] == 0 and run.summary["inadmissible_steps"] == 0
    assert np.all(_excess(run.result) <= VIOLATION_TOL)
    assert np.max(_tilt_deg(run.result)) <= 25.0 + 1e-6
    assert run.summary["governor_active_fraction"] > 0.0  # it had to act


def test_lemniscate_lobes_bind_the_tilt_limit(runs) -> None:  # noqa: ANN001
    spec = get_scenario("lemniscate")
    traj = spec.trajectory()
    assert isinstance(traj, Lemniscate)
    u = runs["lemniscate"].ungoverned
    settled = u.t >= SETTLED_S
    tilt = _tilt_deg(u)
    breaks = settled & (_excess(u) > VIOLATION_TOL)
    assert breaks.any()
    # on the lobes, not at the crossing: |x_c| > a / 4 wherever the settled flight breaks the limit
    assert np.all(np.abs(u.ref[breaks, 0] - traj.center[0]) > traj.scale / 4)
    assert f"{np.max(tilt[settled]):.1f} deg" in spec.description
    # the governed drone flies the lobes at the limit
    g = runs["lemniscate"].result
    assert np.max(_tilt_deg(g)[g.t >= SETTLED_S]) == pytest.approx(25.0, abs=1e-6)


def test_square_corners_cannot_be_taken_at_25_deg(runs) -> None:  # noqa: ANN001
    spec = get_scenario("square")
    traj = spec.trajectory()
    assert isinstance(traj, MinimumSnapPath)
    corners = np.array(SQUARE_CORNERS[:-1])
    assert all(any(np.array_equal(c, p) for p in traj.points) for c in corners)
    u = runs["square"].ungoverned
    tilt = _tilt_deg(u)
    assert f"{np.max(tilt):.1f} deg" in spec.description
    # distance of the reference from each corner; "at a corner" = within 1 m of it
    dist = np.linalg.norm(u.ref[:, None, :] - corners[None, :, :], axis=2)
    for c in range(corners.shape[0]):
        assert np.max(tilt[dist[:, c] < 1.0]) > 25.0, f"corner {corners[c]}"
    breaks = _excess(u) > VIOLATION_TOL
    assert breaks.any() and np.all(dist[breaks].min(axis=1) < 1.0)  # only at the corners
    assert np.max(tilt[dist.min(axis=1) >= 1.0]) < 25.0  # the edges are flown within the limit


def _distance_to_square_boundary(p: np.ndarray, side: float = 4.0) -> np.ndarray:
    x, y = p[:, 0], p[:, 1]
    inside = (x >= 0) & (x <= side) & (y >= 0) & (y <= side)
    d_in = np.minimum.reduce([x, side - x, y, side - y])
    d_out = np.hypot(np.maximum.reduce([-x, x - side, 0 * x]), np.maximum.reduce([-y, y - side, 0 * y]))
    return np.where(inside, d_in, d_out)


def test_square_edge_points_keep_the_path_on_the_square() -> None:
    # the numbers of SQUARE_EDGE_POINT_M's comment (the shape does not depend on the speed)
    traj = get_scenario("square").trajectory()
    t = np.linspace(0.0, traj.end_time, 20001)
    assert np.max(_distance_to_square_boundary(traj.flat(t).pos)) == pytest.approx(0.30, abs=0.005)
    loop = MinimumSnapPath.from_speed(SQUARE_CORNERS, 2.0)
    t = np.linspace(0.0, loop.end_time, 20001)
    assert np.max(_distance_to_square_boundary(loop.flat(t).pos)) == pytest.approx(0.87, abs=0.005)
