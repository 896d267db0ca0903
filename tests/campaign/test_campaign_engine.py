"""Campaigns on a Dask cluster: outputs, resume after an interruption, replay of one flight, CLI."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed")
pytest.importorskip("numba")

from refgov.jobs.campaign import (  # noqa: E402
    TABLE_COLUMNS, CampaignSpec, demo_campaign, read_flights, read_recorded_spec, replay_flight,
    run_campaign,
)
from refgov.base.errors import ConfigError  # noqa: E402
from refgov.flight.metrics import FLIGHT_SUMMARY_KEYS  # noqa: E402
from refgov.quadrotor.parameters import QuadrotorParameters  # noqa: E402

#: A small campaign: 4 cases x 2 plants x 2 designs, still air and Dryden gusts.
SMALL = {"count": 4, "seed": 11, "duration_s": 3.0, "plants": ["design", "nonlinear"],
         "designs": ["nominal", "none"], "wind": {"kinds": ["none", "dryden"], "dryden": [0.2, 0.6]}}


@pytest.fixture(scope="module")
def client(tmp_path_factory: pytest.TempPathFactory):  # noqa: ANN201
    """One LocalCluster of two worker processes for the module (the start-up costs seconds)."""
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None,
                      scheduler_kwargs={"dashboard_address": ":0"}) as cluster, Client(cluster) as c:
        yield c


@pytest.fixture(scope="module")
def small_campaign(client, cache_dir: Path, tmp_path_factory: pytest.TempPathFactory):  # noqa: ANN001, ANN201
    out = tmp_path_factory.mktemp("campaign") / "small"
    outcome = run_campaign(CampaignSpec.from_mapping(SMALL), out, client=client, progress=False,
                           cache_dir=cache_dir)
    return outcome


def _journal_ids(path: Path) -> list[str]:
    return [json.loads(line)["id"] for line in path.read_text().splitlines()
            if line.strip().endswith("}")]


def test_campaign_writes_its_table_summary_and_figures(small_campaign) -> None:  # noqa: ANN001
    outcome = small_campaign
    out = outcome.out_dir
    spec = outcome.spec
    assert outcome.complete and not outcome.failures
    rows = read_flights(out / "flights.csv")
    assert [r["flight_id"] for r in rows] == [f.id for f in spec.flights()]
    assert list(rows[0]) == list(TABLE_COLUMNS)
    for key in ("flight_id", "plant", "violations", "refused", "wall_seconds", "seed",
                "worst_thrust_margin_N", "worst_angle_margin_deg", "inadmissible_steps",
                *(k for k in FLIGHT_SUMMARY_KEYS if k != "limits")):
        assert key in rows[0], key
    # the table read back is the journaled row, bit for bit
    for r, journaled in zip(rows, outcome.rows):
        for k, v in r.items():
            w = journaled[k]
            assert (v == w) or (v is None and not w) or (isinstance(v, float) and math.isnan(v) and math.isnan(w)), k
    # the judgement, recomputed from the numbers in the row: the still-air governed flights on the
    # design plant keep the envelope (at the samples, and between them to a small fraction)
    p = QuadrotorParameters()
    for r in rows:
        if r["refused"] == 1.0:
            continue
        assert r["worst_thrust_margin_N"] == pytest.approx(
            min(r["min_rotor_thrust_N"], p.T_max - r["max_rotor_thrust_N"]), abs=1e-12)
        limit = math.degrees(p.theta_max)
        assert r["worst_angle_margin_deg"] == pytest.approx(
            min(limit - r["max_abs_pitch_deg"], limit - r["max_abs_roll_deg"]), abs=1e-9)
        if r["plant"] == "design" and r["design"] == "nominal" and r["wind_kind"] == "none":
            assert r["violations"] == 0 and r["inadmissible_steps"] == 0
            assert r["worst_angle_margin_deg"] > -1e-6 and r["worst_thrust_margin_N"] > -1e-9
    s = json.loads((out / "summary.json").read_text())
    assert s["completed_flights"] == s["flights"] == len(rows) == 16
    assert set(s["by_plant"]) == {"design", "nonlinear"}
    assert set(s["by_design"]) == {"nominal", "none"}
    assert set(s["by_wind"]) <= {"none", "dryden"}
    assert sum(g["flights"] for g in s["by_plant_and_design"].values()) == 16
    assert s["refused_starts"]["count"] == sum(r["refused"] == 1.0 for r in rows)
    worst = s["worst_flights"]
    assert worst and worst[0]["violations"] == max(r["violations"] for r in rows if r["refused"] != 1.0)
    assert {w["flight_id"] for w in worst} <= {r["flight_id"] for r in rows}
    for stem in ("worst_margin", "violations"):
        assert (out / "figures" / f"{stem}.png").stat().st_size > 0
    assert read_recorded_spec(out) == spec


def test_an_interrupted_campaign_resumes_and_flies_each_flight_once(client, cache_dir: Path,  # noqa: ANN001
                                                                    tmp_path: Path) -> None:
    """Stop after 5 flights, tear the journal, rerun: only the missing flights fly, each once."""
    spec = CampaignSpec.from_mapping({**SMALL, "seed": 12})
    expected = [f.id for f in spec.flights()]
    out = tmp_path / "c"
    first = run_campaign(spec, out, client=client, progress=False, stop_after=5, chunk_size=1,
                         cache_dir=cache_dir, figures=False)
    assert 5 <= len(first.new_ids) < len(expected) and not first.complete
    assert [r["flight_id"] for r in read_flights(out / "flights.csv")] == \
        [i for i in expected if i in first.new_ids]
    with open(out / "journal.jsonl", "a") as f:
        f.write('{"id": "' + expected[-1] + '", "row": {"plant')  # a crash mid-write
    second = run_campaign(spec, out, client=client, progress=False, cache_dir=cache_dir,
                          figures=False)
    assert second.summary["resumed_flights"] == len(first.new_ids)
    assert second.summary["torn_journal_lines"] == 1
    assert set(second.new_ids) == set(expected) - set(first.new_ids)
    assert not set(second.new_ids) & set(first.new_ids)
    assert [r["flight_id"] for r in read_flights(out / "flights.csv")] == expected
    journal = _journal_ids(out / "journal.jsonl")
    assert sorted(journal) == sorted(expected) and len(journal) == len(expected)
    third = run_campaign(spec, out, client=client, progress=False, cache_dir=cache_dir,
                         figures=False)
    assert third.new_ids == [] and third.complete and third.summary["scheduler"] is None


def _numbers(mapping: dict) -> dict[str, float]:  # noqa: ANN001
    return {k: float(v) for k, v in mapping.items()
            if isinstance(v, (int, float)) and not isinstance(v, bool)
            and k not in ("wall_seconds", "rg_step_us_median")}


@pytest.mark.parametrize("plant", ["design", "nonlinear"])
def test_a_replayed_flight_has_the_campaigns_row(small_campaign, cache_dir: Path, plant: str) -> None:  # noqa: ANN001
    """Re-flown from the recorded spec: the summary equals the row (1e-12 on the design plant;
    exactly with the campaign's compiled loop on the nonlinear plant, to the solver's tolerance
    with solve_ivp)."""
    rows = [r for r in small_campaign.rows if r["plant"] == plant and r["design"] == "nominal"
            and r["refused"] != 1.0]
    row = max(rows, key=lambda r: r["violations"] + r["governor_active_fraction"])
    for implementation, tol in (("compiled", 1e-12), ("reference", 1e-12 if plant == "design" else 1e-6)):
        run = replay_flight(small_campaign.out_dir, row["flight_id"], implementation=implementation,
                            cache=cache_dir, with_ungoverned=False)
        replayed = _numbers(run.summary)
        assert set(replayed) >= {"violations", "max_thrust_violation_N", "max_angle_violation_deg",
                              "min_rotor_thrust_N", "max_tilt_deg"}
        for key, value in replayed.items():
            assert value == pytest.approx(row[key], rel=tol, abs=tol), (implementation, key)
        for key in ("plant", "governor", "wind", "scenario", "lifting"):
            assert run.summary[key] == row[key], key
        assert run.result.samples == int(row["samples"])


def test_replay_of_a_missing_flight_or_campaign_is_one_clear_error(small_campaign, tmp_path: Path) -> None:  # noqa: ANN001
    with pytest.raises(ConfigError, match="no flight 'nope'"):
        replay_flight(small_campaign.out_dir, "nope")
    with pytest.raises(ConfigError, match=r"Cannot read campaign record .*campaign.json: No such file"):
        replay_flight(tmp_path, "abc")


def test_cli_campaign_then_simulate_the_worst_flight(tmp_path: Path, cache_dir: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    from refgov.cli import main

    file = tmp_path / "c.toml"
    file.write_text('count = 2\nseed = 7\nduration_s = 2.0\nplants = ["design", "nonlinear"]\n')
    out = tmp_path / "out"
    assert main(["campaign", str(file), "--out", str(out), "--workers", "1", "--json",
                 "--no-figures"]) == 0  # (the module's first test checks a campaign's figures)
    summary = json.loads(capsys.readouterr().out)
    assert summary["completed_flights"] == 4 and summary["workers"] == 1
    assert not (out / "figures").exists()
    flight = summary["worst_flights"][0]["flight_id"]
    replay = tmp_path / "replay"
    assert main(["simulate", "--campaign", str(out), "--flight", flight, "--out", str(replay),
                 "--json"]) == 0
    replayed = json.loads(capsys.readouterr().out)
    row = next(r for r in read_flights(out / "flights.csv") if r["flight_id"] == flight)
    for key, value in _numbers(replayed).items():
        assert value == pytest.approx(row[key], rel=1e-12, abs=1e-12), key
    assert (replay / "timeseries.csv").exists() and (replay / "figures" / "path.png").exists()
    # bad input: one line, exit 2, nothing written
    bad = tmp_path / "bad.toml"
    bad.write_text("count = 0\n")
    assert main(["campaign", str(bad), "--out", str(tmp_path / "never")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'count'" in err and not (tmp_path / "never").exists()
    assert main(["simulate", "--flight", flight]) == 2
    assert "--campaign" in capsys.readouterr().err


def test_demo_campaign_gives_a_section_and_its_figures(client, cache_dir: Path, tmp_path: Path) -> None:  # noqa: ANN001
    text, figures = demo_campaign(QuadrotorParameters(), tmp_path / "campaign", count=3,
                                  duration_s=2.0, client=client, cache_dir=cache_dir)
    assert text.startswith("## Verification campaign")
    assert "| design | none |" in text or "| design |" in text
    assert len(figures) == 2 and all(f.exists() for f in figures)
    for f in figures:
        assert f"]({Path('campaign') / 'figures' / f.name})" in text
    assert np.isfinite(json.loads((tmp_path / "campaign" / "summary.json").read_text())["flight_seconds"])
