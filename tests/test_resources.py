"""Resource limits (refgov.base.resources, refgov.base.progress, docs/input-limits.md section 4): the cap
refuses a runaway before anything is allocated, the estimate is a measured upper bound, long
timeseries are written in chunks, and the progress bar shows only on a terminal."""

from __future__ import annotations

import io
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from refgov.cli import main
from refgov.base.errors import ResourceLimitError
from refgov.io.results import TIMESERIES_COLUMNS, read_csv, write_csv
from refgov.base.resources import (
    DEFAULT_MAX_SAMPLES,
    RUN_COSTS,
    check_samples,
    estimate_run,
    flight_samples,
    format_bytes,
    format_seconds,
)


def test_estimates_are_linear_in_the_samples_with_the_measured_slopes() -> None:
    cost = RUN_COSTS[("nonlinear", True)]
    assert estimate_run(1000, "nonlinear", True) == (1000 * cost.bytes_per_sample, 1000 * cost.seconds_per_sample)
    # An unknown plant is costed as the dearest one in both respects.
    size, seconds = estimate_run(10, "elsewhere")
    assert size == 10 * max(c.bytes_per_sample for c in RUN_COSTS.values())
    assert seconds == 10 * max(c.seconds_per_sample for c in RUN_COSTS.values())


def test_sample_counts_and_formats() -> None:
    assert flight_samples(20.0, 0.01) == 2000
    assert flight_samples(1e308, 1e-300) == float("inf")  # the ratio overflows
    assert format_bytes(1.2e9) == "1.2 GB" and format_bytes(512) == "512 B"
    assert format_seconds(5400.0) == "1.5 h" and format_seconds(0.5) == "0.5 s"


def test_the_cap_refuses_past_it_and_names_the_option() -> None:
    check_samples(DEFAULT_MAX_SAMPLES)  # at the cap: flies
    check_samples(10**12, max_samples=None)  # no cap
    with pytest.raises(ResourceLimitError) as info:
        check_samples(DEFAULT_MAX_SAMPLES + 1, plant="nonlinear", governed=False)
    text = str(info.value)
    size, seconds = estimate_run(DEFAULT_MAX_SAMPLES + 1, "nonlinear", False)
    assert f"{DEFAULT_MAX_SAMPLES + 1:,} samples" in text and "--max-samples" in text
    assert format_bytes(size) in text and format_seconds(seconds) in text


def test_the_issue_s_duration_is_refused_at_once(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """[scenario] duration = 1e8 gave a MemoryError traceback ("Unable to allocate 74.5 GiB")."""
    config = tmp_path / "c.toml"
    config.write_text("[scenario]\nduration = 1e8\n", encoding="utf-8")
    out = tmp_path / "out"
    started = time.perf_counter()
    for extra in ([], ["--no-governor"], ["--plant", "nonlinear"]):
        assert main(["simulate", "paper-a", "--config", str(config), "--out", str(out), *extra]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "10,000,000,000 samples" in err and "--max-samples" in err
    assert time.perf_counter() - started < 5.0  # nothing was allocated or designed
    assert not out.exists()


def test_max_samples_raises_the_cap(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = tmp_path / "c.toml"
    config.write_text("[scenario]\nduration = 0.5\n", encoding="utf-8")
    out = tmp_path / "out"
    argv = ["simulate", "paper-a", "--no-governor", "--config", str(config), "--out", str(out), "--json"]
    assert main([*argv, "--max-samples", "49"]) == 2
    assert "50 samples" in capsys.readouterr().err and not out.exists()
    assert main([*argv, "--max-samples", "50"]) == 0
    assert read_csv(out / "timeseries.csv")["t"].shape == (50,)


def test_a_sweep_checks_its_flights_and_its_size_before_starting(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    grid = tmp_path / "g.toml"
    out = tmp_path / "out"
    grid.write_text("duration_s = 1e6\nwindow_s = 1.0\n", encoding="utf-8")
    assert main(["sweep", "--grid", str(grid), "--out", str(out)]) == 2
    assert "Each sweep flight needs 100,000,000 samples" in capsys.readouterr().err
    grid.write_text("[grid]\nradius = [1.0]\nrate = { start = 0.5, stop = 2.5, num = 1000000000 }\n",
                    encoding="utf-8")
    assert main(["sweep", "--grid", str(grid), "--out", str(out)]) == 2
    assert "num in [1, 100,000]" in capsys.readouterr().err
    grid.write_text("[grid]\nradius = { start = 1, stop = 2, num = 1000 }\n"
                    "rate = { start = 0.5, stop = 2.5, num = 1000 }\n", encoding="utf-8")
    assert main(["sweep", "--grid", str(grid), "--out", str(out)]) == 2
    assert "The sweep has 1,000,000 points" in capsys.readouterr().err
    assert not out.exists()


def _peak_bytes(samples: int, design) -> int:  # noqa: ANN001
    from refgov.jobs import runs
    from refgov.quadrotor.config import ScenarioOverrides
    from refgov.quadrotor.parameters import QuadrotorParameters

    params = QuadrotorParameters()
    overrides = ScenarioOverrides(duration=samples * params.Ts)
    tracemalloc.start()
    try:
        run = runs.run_scenario("paper-c", params, design=design, overrides=overrides)
        runs.timeseries_table(run.result, slice(0, 10_000))  # what writing holds at a time
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_the_memory_estimate_bounds_a_measured_flight(default_design) -> None:  # noqa: ANN001
    """The design plant's slope from tracemalloc, between a 3 s and a 12 s governed paper-c run
    (the ungoverned twin included), lies under RUN_COSTS and within a factor 2 of it."""
    small, large = 300, 1200
    _peak_bytes(10, default_design)  # one-time allocations (the compiled kernel) out of the way
    slope = (_peak_bytes(large, default_design) - _peak_bytes(small, default_design)) / (large - small)
    bound = RUN_COSTS[("design", True)].bytes_per_sample
    assert 0.5 * bound <= slope <= bound, slope


# ------------------------------------------------------------------ chunked CSV
def test_chunked_csv_is_the_same_file_as_one_block(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import refgov.io.results as results

    monkeypatch.setattr(results, "CSV_CHUNK_ROWS", 7)
    rng = np.random.default_rng(0)
    data = rng.normal(size=(50, 3))
    whole = write_csv(tmp_path / "a.csv", ["a", "b", "c"], data)
    parts = write_csv(tmp_path / "b.csv", ["a", "b", "c"], iter([data[:13], data[13:13], data[13:]]))
    assert whole.read_bytes() == parts.read_bytes()
    back = read_csv(parts)
    np.testing.assert_allclose(np.column_stack([back[c] for c in "abc"]), data, rtol=1e-9, atol=0)


def test_a_long_timeseries_is_written_in_blocks_of_the_flight(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from refgov.jobs import runs
    from refgov.quadrotor.config import ScenarioOverrides
    from refgov.quadrotor.parameters import QuadrotorParameters

    run = runs.run_scenario("paper-a", QuadrotorParameters(), governed=False,
                            overrides=ScenarioOverrides(duration=2.5))
    blocks = list(runs.timeseries_blocks(run.result, rows=100))
    assert [b.shape for b in blocks] == [(100, len(TIMESERIES_COLUMNS))] * 2 + [(50, len(TIMESERIES_COLUMNS))]
    np.testing.assert_array_equal(np.vstack(blocks), runs.timeseries_table(run.result))
    seen = []
    original = np.savetxt
    monkeypatch.setattr(np, "savetxt", lambda f, block, **kw: (seen.append(len(block)), original(f, block, **kw)))
    monkeypatch.setattr(runs, "CSV_CHUNK_ROWS", 64)  # the blocks of the flight...
    monkeypatch.setattr("refgov.io.results.CSV_CHUNK_ROWS", 30)  # ...and the rows formatted at once
    runs.write_run(run, tmp_path, figures=False)
    assert seen == [30, 30, 4] * 3 + [30, 28]  # 64 + 64 + 64 + 58 rows = 250
    assert read_csv(tmp_path / "timeseries.csv")["t"].shape == (250,)


# ------------------------------------------------------------------ progress
class _Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def _console(terminal: bool):  # noqa: ANN202
    from rich.console import Console

    return Console(file=io.StringIO(), force_terminal=terminal, width=100)


def test_the_bar_waits_for_a_slow_flight_and_draws_only_on_a_terminal() -> None:
    from refgov.base.progress import PROGRESS_AFTER_S, FlightProgress

    for terminal in (True, False):
        console, clock = _console(terminal), _Clock()
        bar = FlightProgress("paper-c, governed", console=console, clock=clock)
        bar(0, 1000)
        clock.now = PROGRESS_AFTER_S * 0.99
        bar(250, 1000)
        assert not bar.shown  # a short flight never shows a bar
        clock.now = PROGRESS_AFTER_S * 1.01
        bar(500, 1000)
        bar.close()
        assert bar.shown is terminal
        assert ("paper-c, governed" in console.file.getvalue()) is terminal
    disabled = FlightProgress("x", enabled=False, clock=_Clock())
    assert not disabled.enabled


def test_simulate_reports_its_progress_to_the_end() -> None:
    from refgov.base.progress import PROGRESS_EVERY_SAMPLES
    from refgov.quadrotor.parameters import QuadrotorParameters
    from refgov.quadrotor.scenarios import get_scenario
    from refgov.flight.simulation import simulate

    p, sc = QuadrotorParameters(), get_scenario("paper-a")
    calls: list[tuple[int, int]] = []
    simulate(p, sc.trajectory(), sc.initial_state(p), 6.0, progress=lambda k, n: calls.append((k, n)))
    assert calls == [(k, 600) for k in range(0, 600, PROGRESS_EVERY_SAMPLES)] + [(600, 600)]


def test_no_bar_in_json_mode_or_when_piped(tmp_path: Path, capfd: pytest.CaptureFixture[str],
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    """A run slower than the threshold (a threshold of 0 here) draws nothing on a pipe."""
    import refgov.base.progress as progress

    monkeypatch.setattr(progress, "PROGRESS_AFTER_S", 0.0)
    config = tmp_path / "c.toml"
    config.write_text("[scenario]\nduration = 1.0\n", encoding="utf-8")
    for extra in ([], ["--json"]):
        out = tmp_path / f"out{len(extra)}"
        assert main(["simulate", "paper-a", "--no-governor", "--config", str(config),
                     "--out", str(out), *extra]) == 0
        captured = capfd.readouterr()
        assert captured.err == "" and "flying" not in captured.out
