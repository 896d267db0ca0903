"""The README's Python blocks run as written (a user copies them first)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)


def test_the_readme_has_its_quick_start() -> None:
    assert len(BLOCKS) >= 2 and "refgov.reference_governor" in BLOCKS[0]


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_a_readme_block_runs(index: int, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # nothing it writes lands in the checkout
    namespace: dict[str, object] = {"__name__": "__readme__"}
    exec(compile(BLOCKS[index], f"README.md block {index}", "exec"), namespace)  # noqa: S102


def test_the_quick_start_governor_cuts_the_step_it_shows() -> None:
    """From rest, v_nom = 4 asks for u = 4 N = 3.7 > 1: the governor must take less of it."""
    namespace: dict[str, object] = {"__name__": "__readme__"}
    exec(compile(BLOCKS[0], "README.md block 0", "exec"), namespace)  # noqa: S102
    step, N = namespace["step"], float(namespace["N"])
    assert step.admissible and 0.0 < step.kappa < 1.0
    assert (N * float(step.v[0])) ** 2 <= 1.0 + 1e-9  # the first input the closed loop applies


def test_the_readme_waypoint_example_flies_the_square_it_shows(default_design) -> None:  # noqa: ANN001
    """The config example's [trajectory], flown governed on the design plant: the reference and
    the drone pass through every corner and stay inside the square's bounding box."""
    import tomllib

    import numpy as np

    from refgov.flight.simulation import simulate
    from refgov.quadrotor.governor import EnvelopeGovernor
    from refgov.quadrotor.parameters import QuadrotorParameters
    from refgov.quadrotor.trajectory_config import trajectory_from_mapping

    blocks = re.findall(r"```toml\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)
    table = next(tomllib.loads(b)["trajectory"] for b in blocks if "[trajectory]" in b)
    assert table["kind"] == "waypoints" and table.get("stop_at_waypoints") is True
    corners = np.array(table["points"], dtype=float)
    trajectory = trajectory_from_mapping(table)
    s0 = np.zeros(8)
    s0[:2] = corners[0]
    p = QuadrotorParameters()
    run = simulate(p, trajectory, s0, trajectory.end_time + 2.0, EnvelopeGovernor(default_design))
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    for xy, tol in ((run.ref, 1e-9), (run.s[:, :2], 0.01)):  # m: the reference exact, the drone 1 cm
        assert np.all(xy >= lo - tol) and np.all(xy <= hi + tol)
        assert max(np.min(np.hypot(*(xy - c).T)) for c in corners) <= tol
