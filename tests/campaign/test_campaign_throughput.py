"""What makes a campaign's flights cheap keeps their answers: one journal fsync per task, the
compiled thrusts at the samples, the workers' warm-up (issue 26, item 3)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from refgov.jobs.journaled import Journal, read_journal

pytest.importorskip("numba")

from refgov.flight import _compiled_judging as _judging  # noqa: E402
from refgov.flight import _compiled_kernels as _kernels  # noqa: E402
from refgov.flight import compiled as fast  # noqa: E402
from refgov.flight.plants.design import DesignPlant  # noqa: E402
from refgov.jobs.campaign import flight as campaign_flight  # noqa: E402
from refgov.jobs.runs import scenario_wind  # noqa: E402
from refgov.quadrotor.governor import EnvelopeGovernor  # noqa: E402
from refgov.quadrotor.parameters import QuadrotorParameters  # noqa: E402
from refgov.quadrotor.scenarios import get_scenario  # noqa: E402
from refgov.quadrotor.thrust import rotor_thrusts  # noqa: E402

P = QuadrotorParameters()
#: The compiled thrusts apply M_eff^-1 as a product where NumPy solves: round-off apart
#: (measured 1.6e-15 N on paper-c).
THRUST_ATOL = 1e-12


def test_a_tasks_rows_are_journaled_with_one_fsync(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``append_many``: every new row written, one fsync for all, ids already there (or repeated
    in the batch) skipped; read back as the per-row ``append`` writes them."""
    syncs = []
    real = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (syncs.append(fd), real(fd))[1])
    with Journal(tmp_path) as j:
        assert j.append("a", {"x": 1.0})
        syncs.clear()
        added = j.append_many([("b", {"x": 2.0}), ("a", {"x": 9.0}), ("c", {"x": float("nan")}),
                               ("b", {"x": 7.0})])
        assert added == ["b", "c"] and len(syncs) == 1
        assert j.append_many([("a", {"x": 3.0})]) == [] and len(syncs) == 1  # nothing new: no fsync
    rows, bad = read_journal(tmp_path / "journal.jsonl")
    assert bad == 0 and rows == {"a": {"x": 1.0}, "b": {"x": 2.0}, "c": {"x": None}}
    lines = (tmp_path / "journal.jsonl").read_text().splitlines()
    assert [json.loads(line)["id"] for line in lines] == ["a", "b", "c"]


@pytest.mark.parametrize("wind", [None, "dryden:0.8"])
def test_the_compiled_sample_thrusts_are_eq34(default_design, wind: str | None) -> None:  # noqa: ANN001
    """The record of a compiled design flight: Eq. (34) thrusts at the samples as
    ``rotor_thrusts`` gives them (the wind's collective term included), the plant's wind
    fields, and its exact states between samples."""
    sc = get_scenario("paper-c")
    governor = EnvelopeGovernor(default_design)
    w = scenario_wind(wind, 3, 3.0, P)
    flown = fast.fly_design(P, sc.trajectory(), sc.initial_state(P), 3.0, governor, wind=w)
    plant = DesignPlant(P, wind=w)
    reference = plant.record(flown.s, flown.v)
    np.testing.assert_allclose(flown.thrusts, rotor_thrusts(P, flown.s, flown.v, reference.wind),
                               rtol=0.0, atol=THRUST_ATOL)
    assert np.ptp(flown.thrusts) > 0.1  # the thrusts do move
    assert flown.record.wind_spec == reference.wind_spec
    assert flown.record.max_wind_mps == reference.max_wind_mps
    np.testing.assert_array_equal(flown.record.wind, reference.wind)
    frac = np.array([0.25, 0.5])
    for a, b in zip(flown.record.intersample(frac), reference.intersample(frac)):
        np.testing.assert_array_equal(a, b)


def test_the_row_samples_the_trajectory_once_and_keeps_its_numbers(default_design) -> None:  # noqa: ANN001
    """A compiled flight's start check, loop and row share one sampling of the trajectory: the
    row's reference acceleration is the number the trajectory gives."""
    from refgov.jobs.campaign import CampaignSpec

    spec = CampaignSpec.from_mapping({"count": 1, "seed": 5, "duration_s": 2.0, "plants": ["design"],
                                      "implementation": "compiled"})
    flight = spec.flights()[0]
    calls = []
    trajectory_type = type(flight.case.build_trajectory())
    real = trajectory_type.flat
    try:
        trajectory_type.flat = lambda self, t: (calls.append(np.size(t)), real(self, t))[1]
        row = campaign_flight.flight_row(flight, default_design)
    finally:
        trajectory_type.flat = real
    assert row["error"] == "" and row["refused"] == 0.0
    trajectory = flight.case.build_trajectory()
    t = np.arange(200) * P.Ts
    expected = float(np.max(np.hypot(*np.asarray(trajectory.flat(t).d2, dtype=float).T)))
    assert row["max_reference_acceleration_mps2"] == expected
    assert calls.count(200) == 1  # once for the start check, the loop and the row


def test_a_warm_worker_has_the_flights_signatures(default_design) -> None:  # noqa: ANN001
    """``warm_worker`` loads the signatures the governed flights use: after it, a governed
    design flight in wind and a nonlinear flight add none."""
    assert campaign_flight.warm_worker(["design", "nonlinear"]) >= 0.0
    kernels = (_kernels.design_loop, _kernels.nonlinear_loop, _judging.design_intersample_excess,
               _judging.design_sample_thrusts, _judging.max_envelope_excess)
    loaded = [len(k.signatures) for k in kernels]
    assert all(n >= 1 for n in loaded)
    sc = get_scenario("paper-c")
    governor = EnvelopeGovernor(default_design)
    for fly, wind in ((fast.fly_design, "dryden:0.5"), (fast.fly_nonlinear, None)):
        governor.governor.reset_cache()
        fly(P, sc.trajectory(), sc.initial_state(P), 0.5, governor,
            wind=scenario_wind(wind, 3, 0.5, P)).max_intersample_violation()
    assert [len(k.signatures) for k in kernels] == loaded


class _FakeClient:
    """What ``_warmed`` asks of a Dask client: its workers, and ``run`` (recorded, not run)."""

    def __init__(self, cold: bool) -> None:
        self.cold, self.calls = cold, []

    def scheduler_info(self) -> dict:
        return {"workers": {"tcp://b": {}, "tcp://a": {}}}

    def run(self, function, *args, workers=None):  # noqa: ANN001, ANN201
        self.calls.append(("run", function.__name__, workers))
        return {address: self.cold for address in (workers or ["tcp://a", "tcp://b"])}


@pytest.mark.parametrize("cold", [True, False])
def test_on_a_fresh_cache_one_worker_compiles_the_loops_before_the_others_load_them(cold: bool) -> None:
    """Cold (as the first worker finds it): that worker warms up first (it compiles, and says so
    in one line), then the rest (they load); warm: all at once."""
    import contextlib

    from refgov.jobs.campaign import engine

    client = _FakeClient(cold)
    with engine._warmed(contextlib.nullcontext((client, "local")), ["design"]) as (got, _):
        assert got is client
    if cold:
        assert client.calls == [("run", "loops_are_cold", ["tcp://a"]),
                                ("run", "warm_worker", ["tcp://a"]), ("run", "warm_worker", ["tcp://b"])]
    else:
        assert client.calls == [("run", "loops_are_cold", ["tcp://a"]), ("run", "warm_worker", None)]


def test_the_loops_are_cold_exactly_when_numba_has_no_cache_entry(monkeypatch) -> None:  # noqa: ANN001
    from refgov.base import extras

    asked = []
    monkeypatch.setattr(extras, "numba_cache_is_cold", lambda *d: asked.append(d) or True)
    assert fast.loops_are_cold()
    assert asked == [(_kernels.design_loop, _kernels.nonlinear_loop)]
    monkeypatch.setattr(extras, "available", lambda module: False)
    assert not fast.loops_are_cold()


def test_a_vehicles_fingerprint_is_computed_once_per_object() -> None:
    """``vehicle_fingerprint`` is ``params.fingerprint()``, remembered per object (not per equal
    value: 0.0 and -0.0 compare equal but print differently, so they keep their own digests)."""
    from refgov.jobs.campaign.cases import vehicle_fingerprint

    a = QuadrotorParameters()
    b = a.replace(m=a.m * 1.1)
    assert vehicle_fingerprint(a) == a.fingerprint() != vehicle_fingerprint(b) == b.fingerprint()
    zero, negative = a.replace(d_x=0.0), a.replace(d_x=-0.0)
    assert zero == negative and zero.fingerprint() != negative.fingerprint()
    assert vehicle_fingerprint(zero) == zero.fingerprint()
    assert vehicle_fingerprint(negative) == negative.fingerprint()
