"""The flight-envelope sweep (issue 7): spec, physical boundary, journal, Dask runs, resume."""

from __future__ import annotations

import json
import math
import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from refgov.base.errors import ConfigError
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import rotor_thrusts
from refgov.flight.simulation import simulate
from refgov.jobs.sweep import (
    TABLE_COLUMNS,
    Journal,
    RandomSample,
    SweepSpec,
    feasible_rate,
    fly_point,
    read_journal,
    read_table,
    required_tilt,
    run_sweep,
)
from refgov.jobs.sweep.flight import initial_state
from refgov.quadrotor.trajectories import Circle

P = QuadrotorParameters()


# ------------------------------------------------------------------ the physical boundary
def test_feasible_rate_solves_the_tilt_equation() -> None:
    w = feasible_rate(1.8, P)
    d = max(P.d_x, P.d_y)
    assert 1.8 * w * math.sqrt(w**2 + d**2) == pytest.approx(P.g * P.theta_max, rel=1e-12)
    assert w == pytest.approx(1.49, abs=0.01)  # docs/design.md section 2
    # Larger circles allow smaller rates; the boundary is where the pitch amplitude hits 25 deg.
    assert feasible_rate(2.5, P) < w < feasible_rate(1.0, P)
    pitch, roll = required_tilt(1.8, w, P)
    assert max(pitch, roll) == pytest.approx(P.theta_max, rel=1e-12)
    # Unequal limits: the tighter axis decides.
    q = P.replace(phi_max=math.radians(15.0))
    assert feasible_rate(1.8, q) < w


@pytest.mark.parametrize("rate", [0.8, 1.2, 2.0])
def test_boundary_formula_matches_a_simulated_ungoverned_flight(rate: float) -> None:
    """On the settled circle the simulated pitch/roll amplitudes equal the formula within 1 %.

    The formula is the continuous-time ideal (exact tracking); the sampled-data loop (zero-order
    hold, Ts = 10 ms) lags slightly and leaves a small periodic tracking error: measured 0.5 %
    on the roll amplitude at 2 rad/s, less at lower rates.
    """
    R = 1.8
    traj = Circle(R, rate)
    s0 = np.zeros(8)
    s0[:2] = traj.flat(0.0).pos
    res = simulate(P, traj, s0, 25.0)
    last = res.s[-int(round(2 * math.pi / rate / P.Ts)) - 1:]  # one full period, settled
    pitch, roll = required_tilt(R, rate, P)
    assert np.max(np.abs(last[:, 3])) == pytest.approx(float(pitch), rel=1e-2)
    assert np.max(np.abs(last[:, 6])) == pytest.approx(float(roll), rel=1e-2)
    # And the boundary itself: above it the ungoverned drone exceeds 25 deg, below it does not.
    settled_tilt = max(np.max(np.abs(last[:, 3])), np.max(np.abs(last[:, 6])))
    assert (settled_tilt > P.theta_max) == (rate > feasible_rate(R, P))


# ------------------------------------------------------------------ the spec
def test_default_spec_and_stable_ids() -> None:
    spec = SweepSpec()
    pts = spec.points(P)
    assert len(pts) == 3 * 21
    assert {p.radius for p in pts} == {1.0, 1.8, 2.5}
    assert min(p.rate for p in pts) == 0.5 and max(p.rate for p in pts) == 2.5
    ids = [p.id for p in pts]
    assert len(set(ids)) == len(ids)
    assert ids == [p.id for p in SweepSpec().points(QuadrotorParameters())]  # stable
    # A changed vehicle or duration means other flights: other ids.
    assert SweepSpec(duration_s=10.0).points(P)[0].id != ids[0]
    assert spec.points(P.replace(d_x=0.5))[0].id != ids[0]


def test_grid_file_with_vehicle_axes_and_random_sample(tmp_path: Path) -> None:
    grid = tmp_path / "grid.toml"
    grid.write_text(
        "duration_s = 8.0\n[grid]\nradius = [1.8]\nrate = { start = 1.0, stop = 2.0, num = 3 }\n"
        "mass = [0.61, 0.7]\noffset = [[0.0, 0.0], [0.5, 0.5]]\n"
    )
    spec = SweepSpec.from_toml(grid)
    assert spec.rate == (1.0, 1.5, 2.0)
    pts = spec.points(P)
    assert len(pts) == 2 * 2 * 3
    assert len({p.vehicle_key for p in pts}) == 2
    rnd = tmp_path / "random.toml"
    rnd.write_text("[random]\ncount = 7\nseed = 3\nrate_range = [1.0, 2.0]\noffset_range = [-0.5, 0.5]\n")
    a, b = SweepSpec.from_toml(rnd).points(P), SweepSpec.from_toml(rnd).points(P)
    assert [p.id for p in a] == [p.id for p in b] and len(a) == 7
    assert all(1.0 <= p.rate <= 2.0 and abs(p.offset[0]) <= 0.5 for p in a)


@pytest.mark.parametrize(
    "text",
    [
        "[grid]\nradius = [-1.0]\n",
        "[grid]\nrate = []\n",
        "[grid]\nrate = [1.0, 1.0]\n",
        "[grid]\nrate = ['fast']\n",
        "[grid]\nspeed = [1.0]\n",
        "colour = 'red'\n",
        "duration_s = 5.0\nwindow_s = 6.0\n",
        "kappa_method = 'newton'\n",
        "[grid]\nrate = { start = 0.5, stop = 2.5 }\n",
        "[grid]\noffset = [[0.0]]\n",
        "[grid]\nradius = [1.0]\n[random]\ncount = 3\n",
        "[random]\nseed = 3\n",
        "[random]\ncount = 0\n",
        "[random]\ncount = 3\nrate_range = [2.0, 1.0]\n",
        "[grid\nradius = [1.0]\n",
    ],
)
def test_bad_grid_raises_config_error(tmp_path: Path, text: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        SweepSpec.from_toml(path)
    message = str(info.value)
    assert "\n" not in message and message.endswith(".")


def test_bad_vehicle_and_missing_file_raise_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="mass"):
        SweepSpec(mass=(5.0,)).points(P)  # hover above T_max
    with pytest.raises(ConfigError, match="Cannot read"):
        SweepSpec.from_toml(tmp_path / "missing.toml")
    with pytest.raises(ConfigError):
        RandomSample(count=True)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="workers"):
        run_sweep(SweepSpec(radius=(1.0,), rate=(1.0,)), out_dir=tmp_path / "o", workers=0)


# ------------------------------------------------------------------ the journal
def test_journal_survives_a_torn_line_and_never_duplicates(tmp_path: Path) -> None:
    with Journal(tmp_path) as j:
        assert j.append("a", {"x": 1.0, "y": float("nan")})
        assert not j.append("a", {"x": 2.0})
    with open(tmp_path / "journal.jsonl", "a") as f:
        f.write('{"id": "b", "row": {"x": 3')  # killed mid-write
    with Journal(tmp_path) as j:
        assert j.bad_lines == 1 and "a" in j and "b" not in j
        assert j.append("b", {"x": 3.0})
        with pytest.raises(ConfigError, match="Another sweep"):
            Journal(tmp_path).open()  # locked while a sweep writes
    with open(tmp_path / "journal.jsonl", "a") as f:  # a duplicate record of "a"
        f.write(json.dumps({"id": "a", "row": {"x": 9.0}}) + "\n")
    rows, bad = read_journal(tmp_path / "journal.jsonl")
    assert bad == 1 and sorted(rows) == ["a", "b"]
    assert rows["a"]["x"] == 1.0 and rows["a"]["y"] is None and rows["b"]["x"] == 3.0


# ------------------------------------------------------------------ sweeps on a LocalCluster
SMALL = SweepSpec(radius=(1.0, 1.8), rate=(1.0, 1.5, 2.0), offset=((0.0, 0.0), (0.5, 0.5)),
                  duration_s=12.0)


def _ids(path: Path) -> list[str]:
    return [json.loads(line)["id"] for line in path.read_text().splitlines()
            if line.strip().endswith("}")]


@pytest.mark.slow
def test_local_cluster_two_workers_interrupted_then_resumed(tmp_path: Path) -> None:
    """Stop after 4 points, tear the journal, rerun: only the missing points fly, each row once."""
    out = tmp_path / "sweep"
    expected = [p.id for p in SMALL.points(P)]
    first = run_sweep(SMALL, out_dir=out, workers=2, progress=False, stop_after=4,
                      governed=False, figures=False)
    assert first.summary["workers"] == 2 and first.summary["scheduler"] == "local"
    assert len(first.new_ids) == 4 and not first.complete
    assert [r["id"] for r in read_table(out / "sweep.csv")] == [i for i in expected if i in first.new_ids]
    with open(out / "journal.jsonl", "a") as f:
        f.write('{"id": "' + expected[-1] + '", "row": {"radius')  # a crash mid-write
    second = run_sweep(SMALL, out_dir=out, workers=2, progress=False, governed=False,
                       figures=False)
    assert second.summary["resumed_points"] == 4 and second.summary["torn_journal_lines"] == 1
    assert set(second.new_ids) == set(expected) - set(first.new_ids)
    table = read_table(out / "sweep.csv")
    assert [r["id"] for r in table] == expected  # each point exactly once, in the spec's order
    assert sorted(set(_ids(out / "journal.jsonl"))) == sorted(expected)
    assert len(_ids(out / "journal.jsonl")) == len(expected)
    assert list(table[0]) == list(TABLE_COLUMNS)
    # Nothing left: a third run starts no cluster and flies nothing.
    third = run_sweep(SMALL, out_dir=out, workers=2, progress=False, governed=False,
                      figures=False)
    assert third.new_ids == [] and third.summary["scheduler"] is None and third.complete


@pytest.fixture(scope="module")
def design():  # noqa: ANN201 - EnvelopeDesign
    from refgov.quadrotor.design import design_envelope

    return design_envelope(P, "full")  # through the disk cache


@pytest.mark.slow
def test_governed_sweep_has_zero_violations_at_the_samples(tmp_path: Path, design) -> None:  # noqa: ANN001
    """Every governed point stays in the envelope; checked from thrusts and angles, not counters."""
    out = tmp_path / "gov"
    outcome = run_sweep(SMALL, out_dir=out, workers=2, progress=False)
    assert outcome.complete and not outcome.failures
    table = read_table(out / "sweep.csv")
    assert len(table) == len(SMALL.points(P))
    for r in table:
        assert r["gov_min_rotor_thrust_N"] >= -1e-9
        assert r["gov_max_rotor_thrust_N"] <= P.T_max + 1e-9
        assert r["gov_max_abs_pitch_rad"] <= P.theta_max + 1e-9
        assert r["gov_max_abs_roll_rad"] <= P.phi_max + 1e-9
        assert r["gov_violations"] == 0
    # The ungoverned twins of the fast circles do break the limits (the governor had work to do).
    assert any(r["ungov_violations"] > 0 for r in table)
    s = json.loads((out / "summary.json").read_text())
    assert s["governed"]["violations_max"] == 0 and s["completed_points"] == len(table)
    assert s["flights"] == 2 * len(table) and s["flights_per_second"] > 0
    assert {e["radius_m"] for e in s["envelope"]} == {1.0, 1.8}
    assert (out / "figures" / "envelope_map.png").stat().st_size > 0
    # Recompute at every sample of two points, from the states and references of the flights.
    for point in (SMALL.points(P)[2], SMALL.points(P)[-1]):  # 2 rad/s on both circles
        row, gov, ungov = fly_point(point, design, return_results=True)
        T = rotor_thrusts(P, gov.s, gov.v)
        assert np.all(T >= -1e-9) and np.all(T <= P.T_max + 1e-9)
        assert np.all(np.abs(gov.s[:, 3]) <= P.theta_max + 1e-9)
        assert np.all(np.abs(gov.s[:, 6]) <= P.phi_max + 1e-9)
        assert np.any(np.abs(ungov.s[:, 3]) > P.theta_max)  # 2 rad/s is beyond the boundary
        assert np.array_equal(gov.s[0], initial_state(point))
        assert row["gov_violations"] == 0


@pytest.mark.slow
def test_a_worker_killed_mid_sweep_loses_no_point(tmp_path: Path) -> None:
    """SIGKILL one worker while flights run: Dask reruns its tasks, every point is recorded once."""
    from dask.distributed import Client, LocalCluster

    # 36 points of 20 s flights: SIGKILL once 3 are journaled, while both workers fly the rest
    spec = SweepSpec(radius=(1.0, 1.8, 2.5), rate=tuple(0.5 + 0.1 * i for i in range(12)),
                     duration_s=20.0)
    out = tmp_path / "lost"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None,
                      scheduler_kwargs={"dashboard_address": ":0"}) as cluster, Client(cluster) as client:
        victim = next(iter(client.run(os.getpid).values()))
        killed = threading.Event()

        def killer() -> None:
            journal = out / "journal.jsonl"
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline:
                if journal.exists() and journal.read_text().count("\n") >= 3:
                    os.kill(victim, signal.SIGKILL)
                    killed.set()
                    return
                time.sleep(0.01)

        thread = threading.Thread(target=killer, daemon=True)
        thread.start()
        outcome = run_sweep(spec, out_dir=out, client=client, progress=False, governed=False,
                            figures=False, retries=3)
        thread.join()
    assert killed.is_set()
    assert outcome.complete and not outcome.failures
    ids = _ids(out / "journal.jsonl")
    assert sorted(ids) == sorted(p.id for p in spec.points(P))


def test_cli_bad_grid_is_one_line_and_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from refgov.cli import main

    bad = tmp_path / "bad.toml"
    bad.write_text("[grid]\nrate = [0.0]\n")
    assert main(["sweep", "--grid", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "rate" in err
    assert not (tmp_path / "o").exists()  # nothing written


def test_unreachable_scheduler_leaves_nothing_behind(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import refgov.jobs.sweep.engine as engine

    monkeypatch.setattr(engine, "SCHEDULER_TIMEOUT_S", 1.0)
    out = tmp_path / "sweep"
    spec = SweepSpec(radius=(1.8,), rate=(1.0,), duration_s=1.0, window_s=0.5)
    with pytest.raises(ConfigError, match="Cannot reach"):
        run_sweep(spec, QuadrotorParameters(), out, scheduler="tcp://127.0.0.1:9", progress=False)
    assert not out.exists()
