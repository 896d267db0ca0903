"""Campaigns fly 3-D cases with the 3-D design wherever ``refgov simulate`` would: the design plant
(nominal, and robust in wind), the rigid body in still air; what the 3-D design refuses is an
error row; the summary says which design flew."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

pytest.importorskip("distributed")

from refgov.cli import main  # noqa: E402
from refgov.jobs.campaign import CampaignSpec, build_design, flight_row, run_campaign  # noqa: E402
from refgov.quadrotor.parameters import QuadrotorParameters  # noqa: E402

#: The small instance of tests/quadrotor/test_robust_3d.py (its robust sets are the same cache entry).
P = dataclasses.replace(QuadrotorParameters(), beta=0.7, Ts=0.03, tilt_max=math.radians(30.0))
PARAMETERS = {"beta": 0.7, "Ts": 0.03, "tilt_max_deg": 30.0}
ROBUST = {"wind_max": [1.0, 1.0], "intersample_points": 1}
#: Gentle 3-D kinds (every draw within what the thrust can give).
TRAJECTORY = {
    "kinds": ["helix", "climb", "waypoints_3d"],
    "helix": {"radius": [1.5, 2.0], "rate": [1.8, 2.5], "climb_rate": [-3.0, 3.0],
              "ramp_duration": [0.5, 1.0]},
    "climb": {"height": [0.5, 2.0], "speed": [0.5, 2.0], "accel": [2.0, 5.0]},
    "waypoints_3d": {"points": 3, "extent": [1.0, 2.0], "height": [0.5, 1.5], "speed": [0.5, 1.5]},
}
#: Nominal and robust on the design plant, in still air and winds within the robust bound.
DESIGN_PLANT = {"count": 6, "seed": 25, "duration_s": 2.0, "lifting": "minimal",
                "parameters": PARAMETERS, "plants": ["design"], "designs": ["nominal", ROBUST, "none"],
                "trajectory": TRAJECTORY,
                "wind": {"kinds": ["none", "constant", "steps"], "constant": [0.3, 1.0],
                         "steps": [0.3, 1.0]}}
#: Timing columns: the only ones two runs of one campaign may differ in.
_CLOCKS = ("task_seconds", "wall_seconds", "rg_step_us_median", "rg_step_us_p99", "rg_step_us_max")


@pytest.fixture(scope="module")
def client():  # noqa: ANN201
    """An in-process cluster (threads): the flights here are short, a process start is not."""
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None,
                      scheduler_kwargs={"dashboard_address": ":0"}) as cluster, Client(cluster) as c:
        yield c


@pytest.fixture(scope="module")
def design_plant(client, cache_dir: Path, tmp_path_factory: pytest.TempPathFactory):  # noqa: ANN001, ANN201
    out = tmp_path_factory.mktemp("campaign-3d") / "design"
    return run_campaign(CampaignSpec.from_mapping(DESIGN_PLANT), out, client=client, progress=False,
                        cache_dir=cache_dir, figures=False)


def _same(a: dict, b: dict) -> bool:  # noqa: ANN001
    for k, v in a.items():
        if k in _CLOCKS:
            continue
        w = b[k]
        if not (v == w or (isinstance(v, float) and math.isnan(v) and math.isnan(w))):
            return False
    return True


def test_a_3d_campaign_on_the_design_plant_keeps_the_envelope(design_plant) -> None:  # noqa: ANN001
    outcome = design_plant
    rows = outcome.rows
    assert outcome.complete and not outcome.failures and len(rows) == 18
    assert {r["wind_kind"] for r in rows} >= {"none", "constant"}
    for r in rows:
        assert r["error"] == "" and r["refused"] == 0.0, r["error"]
        assert r["design_dimension"] == 3.0
        assert r["design_flown"] == {"nominal": "3-D nominal", "none": "none"}.get(r["design"], "3-D robust")
        if r["design_flown"] == "3-D robust" or (r["design"] == "nominal" and r["wind_kind"] == "none"):
            assert r["violations"] == 0 and r["inadmissible_steps"] == 0, r["flight_id"]
        if r["design_flown"] == "3-D robust":  # its rows carry the margins between samples
            assert r["max_intersample_excess"] <= 0.0, r["flight_id"]
    s = outcome.summary
    assert set(s["by_design_flown"]) == {"3-D nominal", "3-D robust", "none"}
    assert s["by_design_flown"]["3-D robust"]["with_violations"] == 0
    assert s["by_design_flown"]["3-D robust"]["flights"] == 6
    assert s["by_design_flown"]["none"]["with_violations"] >= 2  # the same cases break it ungoverned
    assert set(s["by_plant_and_design_flown"]) == {"design / 3-D nominal", "design / 3-D robust", "design / none"}
    assert all("design_flown" in w for w in s["worst_flights"])
    # the two designs are two set designs, each built once
    assert len(s["designs"]) == 2 and all("Z" in d for d in s["designs"])
    from rich.console import Console

    from refgov.jobs.campaign.engine import print_summary

    console = Console(record=True, width=200)
    print_summary(outcome, console)
    text = console.export_text()
    assert "design flown: design / 3-D nominal 6 (" in text
    assert "design / 3-D robust 6 (0 with violations, 0 errors)" in text


def test_a_3d_campaign_is_reproducible_and_resumes(design_plant, client, cache_dir: Path,  # noqa: ANN001
                                                   tmp_path: Path) -> None:
    spec = CampaignSpec.from_mapping(DESIGN_PLANT)
    assert [f.id for f in spec.flights()] == [r["flight_id"] for r in design_plant.rows]
    out = tmp_path / "c"
    first = run_campaign(spec, out, client=client, progress=False, stop_after=4, chunk_size=2,
                         cache_dir=cache_dir, figures=False)
    assert not first.complete
    second = run_campaign(spec, out, client=client, progress=False, cache_dir=cache_dir, figures=False)
    assert second.complete and second.summary["resumed_flights"] == len(first.new_ids)
    assert not set(second.new_ids) & set(first.new_ids)
    for a, b in zip(second.rows, design_plant.rows, strict=True):
        assert _same(a, b), a["flight_id"]


def test_on_the_rigid_body_the_3d_design_flies_as_simulate_flies_it(cache_dir: Path) -> None:
    from refgov.jobs.runs import run_scenario
    from refgov.quadrotor.config import ScenarioOverrides

    spec = CampaignSpec.from_mapping({
        "count": 1, "seed": 3, "duration_s": 1.5, "lifting": "minimal", "parameters": PARAMETERS,
        "plants": ["nonlinear"], "trajectory": {**TRAJECTORY, "kinds": ["helix"]}})
    (flight,) = spec.flights()
    assert flight.dimension == 3 and flight.design_flown == "3-D nominal"
    design = build_design(P, "minimal", None, cache=cache_dir, dimension=3)
    row = flight_row(flight, design)
    assert row["error"] == "" and row["design_dimension"] == 3.0 and row["design_flown"] == "3-D nominal"
    case = flight.case
    run = run_scenario("custom", P, design=design, plant="nonlinear", with_ungoverned=False,
                       overrides=ScenarioOverrides(start_offset=case.offset, start_velocity=case.velocity,
                                                   duration=flight.duration_s,
                                                   trajectory=case.build_trajectory()))
    assert run.summary["design_dimension"] == 3 and run.summary["inner_loop"] == "3d"
    for key in ("violations", "max_angle_violation_deg", "max_altitude_error_m", "min_rotor_thrust_N"):
        assert row[key] == pytest.approx(run.summary[key], rel=1e-9, abs=1e-12), key


def test_what_the_3d_design_does_not_cover_flies_planar_or_is_an_error_row() -> None:
    def flights(**changes: object) -> list:  # noqa: ANN001
        return CampaignSpec.from_mapping({
            "count": 2, "seed": 5, "duration_s": 1.0, "lifting": "minimal", "parameters": PARAMETERS,
            "plants": ["design", "nonlinear"], "trajectory": {**TRAJECTORY, "kinds": ["helix"]},
            **changes}).flights()

    # in wind the rigid body flies the planar design (the altitude ungoverned), the design plant the 3-D one
    windy = flights(wind={"kinds": ["constant"], "constant": [0.5, 1.0]})
    assert {(f.plant, f.design_flown) for f in windy} == {("design", "3-D nominal"), ("nonlinear", "planar")}
    # a robust table: the design plant's robust 3-D design; the rigid body's planar robust one
    robust = flights(designs=[ROBUST])
    assert {(f.plant, f.design_flown) for f in robust} == {("design", "3-D robust"), ("nonlinear", "planar")}
    # the rigid body's mismatch: the rigid-body robust 3-D design, one design for both plants
    mismatch = flights(designs=[{**ROBUST, "model_mismatch": "nonlinear"}])
    assert all(f.dimension == 3 and f.refusal is None for f in mismatch)
    assert len({f.design_key for f in mismatch}) == 1 and {f.design_flown for f in mismatch} == {"3-D robust"}
    # RotorPy's mismatch: the 3-D designs take none, so the design plant's flights are error
    # rows (no design built for them), the rigid body's fly the planar robust design
    rotorpy = flights(designs=[{**ROBUST, "model_mismatch": "rotorpy"}])
    for f in rotorpy:
        if f.plant == "design":
            assert f.dimension == 3 and f.design_key is None and "model_mismatch" in f.refusal
            row = flight_row(f, None)
            assert row["error"].startswith("ConfigError: The robust 3-D design covers horizontal wind")
            assert row["design_flown"] == "3-D robust" and math.isnan(row["violations"])
        else:
            assert f.dimension == 2 and f.refusal is None and f.design_key is not None
    # another policy than rg: planar on the rigid body, refused on the design plant (as simulate)
    cg = [f for f in flights(policies=["cg"])]
    assert {f.plant for f in cg if f.refusal is not None} == {"design"}
    assert all("governor 'cg'" in f.refusal for f in cg if f.plant == "design")
    assert {f.design_flown for f in cg if f.plant == "nonlinear"} == {"planar"}
    # ungoverned flights fly the 3-D plants and say so
    assert {(f.plant, f.dimension, f.design_flown) for f in flights(designs=["none"])} == {
        ("design", 3, "none"), ("nonlinear", 3, "none")}


def test_a_bad_3d_campaign_file_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for body, needle in (
        ('[trajectory]\nkinds = ["helix"]\nhelix = { climb_rate = [2.0, -2.0] }\n', "trajectory.helix.climb_rate"),
        ('[trajectory]\nkinds = ["waypoints_3d"]\nwaypoints_3d = { hieght = 1.0 }\n', "hieght"),
        ('designs = [{ wind_max = [1.0] }]\n[trajectory]\nkinds = ["climb"]\n', "wind_max"),
    ):
        bad = tmp_path / "bad.toml"
        bad.write_text(body, encoding="utf-8")
        out = tmp_path / "never"
        assert main(["campaign", str(bad), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and needle in err, err
        assert not out.exists()
