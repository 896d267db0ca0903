"""Interruption (refgov.base.interrupts, docs/input-limits.md section 5): SIGINT and SIGTERM give one
line and status 130 or 143, and leave no partial file and no temporary file behind. The unit
tests signal this process; the slow tests signal a `refgov` child at random moments of its job,
or, for the journaled jobs that must then resume, at known moments of their journal."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from refgov.base import interrupts
from refgov.base.interrupts import Interrupted, deferred, handle_interrupts, resumable
from refgov.io.results import staged_outputs, write_json, write_text_atomic


# ------------------------------------------------------------------ in this process
def _signal_this_thread(signum: int) -> None:
    """Send ``signum`` to this (the main) thread, where the handlers run: ``os.kill`` to the
    process may be taken by another thread (pytest-xdist has one)."""
    import threading

    signal.pthread_kill(threading.get_ident(), signum)


@pytest.mark.parametrize(("signum", "status"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_becomes_interrupted_with_the_shell_s_status(signum: int, status: int) -> None:
    with pytest.raises(Interrupted) as info, handle_interrupts():
        _signal_this_thread(signum)
        time.sleep(1.0)  # the handler runs at the next bytecode
    assert info.value.exit_status == status and info.value.message() == "interrupted; nothing written"


def test_the_previous_handlers_come_back() -> None:
    before = {s: signal.getsignal(s) for s in interrupts.INTERRUPT_SIGNALS}
    with handle_interrupts():
        assert signal.getsignal(signal.SIGINT) is not before[signal.SIGINT]
    assert {s: signal.getsignal(s) for s in interrupts.INTERRUPT_SIGNALS} == before


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_that_lands_in_a_weakref_callback_is_not_lost(signum: int) -> None:
    """Python prints and drops an exception raised in a weakref callback (matplotlib's run at
    random moments); the interruption must still come, once the callback has returned."""
    import weakref

    class Thing:
        pass

    def callback(ref: object) -> None:
        del ref
        _signal_this_thread(signum)
        time.sleep(0.2)  # the handler raises Interrupted here, inside the callback

    caught = []
    before = sys.unraisablehook
    with pytest.raises(Interrupted) as info, handle_interrupts():
        thing = Thing()
        ref = weakref.ref(thing, callback)
        del thing  # the callback runs now; Python cannot raise from it
        caught.append(ref() is None)
        time.sleep(1.0)  # the re-delivered signal is raised at the next bytecode
        caught.append("never")
    assert caught == [True] and info.value.signum == signum
    assert sys.unraisablehook is before


def test_a_critical_section_holds_the_signal_to_its_end() -> None:
    done = []
    with pytest.raises(Interrupted), handle_interrupts():
        with deferred():
            _signal_this_thread(signal.SIGTERM)
            time.sleep(0.05)
            done.append("the section ran to its end")
        done.append("never")
    assert done == ["the section ran to its end"]


def test_outside_the_handled_block_the_held_signal_goes_to_the_caller_s_handler() -> None:
    # The caller's handler is Python's own, set here: a process started in the background by a
    # shell without job control inherits SIGINT ignored, and Python then leaves it so.
    original = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        done = []
        with pytest.raises(KeyboardInterrupt):  # Python's own SIGINT handler, after the section
            with deferred():
                _signal_this_thread(signal.SIGINT)
                time.sleep(0.05)
                done.append("whole")
        assert done == ["whole"]
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, original)


def test_after_publishing_an_interruption_says_the_outputs_are_complete(tmp_path: Path) -> None:
    with pytest.raises(Interrupted) as info, handle_interrupts():
        with staged_outputs(tmp_path / "out"):
            (tmp_path / "out").mkdir()
            write_text_atomic(tmp_path / "out" / "f", "1")
        raise Interrupted(signal.SIGINT)  # e.g. while the summary is printed
    assert info.value.message() == f"interrupted; the outputs in {tmp_path / 'out'} were already complete"


def test_a_resumable_job_says_how_many_points_it_keeps() -> None:
    with pytest.raises(Interrupted) as info, resumable(24, lambda: 19):
        raise Interrupted(signal.SIGINT)
    assert info.value.message() == "interrupted; 19 of 24 points kept, run again to resume"
    with pytest.raises(Interrupted) as info, resumable(24, lambda: 19, "flights"):
        raise Interrupted(signal.SIGINT)
    assert info.value.message() == "interrupted; 19 of 24 flights kept, run again to resume"
    with pytest.raises(ValueError), resumable(24, lambda: 19):  # other errors pass unchanged
        raise ValueError("x")


def _raised(exc: BaseException, cause: BaseException | None = None, *, context: BaseException | None = None,
            suppress: bool = False) -> BaseException:
    """``exc`` as Python leaves it after ``raise exc from cause`` inside ``except context``."""
    try:
        try:
            if context is not None:
                raise context
        except BaseException:
            if suppress:
                raise exc from None
            if cause is not None:
                raise exc from cause
            raise exc
        raise exc from cause
    except BaseException as caught:
        return caught


def test_an_error_raised_from_an_interruption_is_that_interruption() -> None:
    # What a pybind11 extension (scipy's HiGHS wrapper) raises when the signal arrives while it
    # initialises: ImportError("initialization failed") from the handler's Interrupted.
    signal_ = Interrupted(signal.SIGTERM)
    assert interrupts.interruption_behind(_raised(ImportError("initialization failed"), signal_)) is signal_
    assert interrupts.interruption_behind(_raised(ValueError("x"), context=signal_)) is signal_
    deeper = _raised(RuntimeError("outer"), _raised(ImportError("inner"), signal_))
    assert interrupts.interruption_behind(deeper) is signal_
    assert interrupts.interruption_behind(signal_) is signal_
    # not an interruption: no signal in the chain, or a context its raiser declared irrelevant
    assert interrupts.interruption_behind(_raised(ImportError("x"), ValueError("y"))) is None
    assert interrupts.interruption_behind(_raised(OSError("x"), context=signal_, suppress=True)) is None
    assert interrupts.interruption_behind(KeyboardInterrupt()) is None
    assert interrupts.interruption_behind(None) is None
    looped = ValueError("a")
    looped.__context__ = ValueError("b")
    looped.__context__.__context__ = looped  # a cycle ends the walk
    assert interrupts.interruption_behind(looped) is None


def test_a_resumable_job_counts_an_error_raised_from_an_interruption() -> None:
    signal_ = Interrupted(signal.SIGINT)
    with pytest.raises(ImportError) as info, resumable(24, lambda: 5):
        raise ImportError("initialization failed") from signal_
    assert info.value.__cause__ is signal_ and signal_.kept == (5, 24)


@pytest.mark.parametrize("entry", ["refgov.cli", "refgov.__main__"])
@pytest.mark.parametrize(("signum", "status"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_the_command_line_reports_an_interrupted_import_as_the_interruption(
        entry: str, signum: int, status: int, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    import importlib

    module = importlib.import_module(entry)

    def interrupted_import(*args: object) -> int:
        raise ImportError("initialization failed") from Interrupted(signum)

    monkeypatch.setattr(module, "_run", interrupted_import)
    monkeypatch.setattr(interrupts, "_published", [])  # (a job's handle_interrupts() clears it)
    assert module.main(["simulate", "paper-c"]) == status
    assert capsys.readouterr().err == "refgov: interrupted; nothing written\n"


def test_the_command_line_still_shows_a_bug_s_traceback(monkeypatch: pytest.MonkeyPatch) -> None:
    import refgov.cli

    def broken(*args: object) -> int:
        raise ImportError("a real one") from ValueError("no signal here")

    monkeypatch.setattr(refgov.cli, "_run", broken)
    with pytest.raises(ImportError, match="a real one"):
        refgov.cli.main(["simulate", "paper-c"])


# ------------------------------------------------------------------ staged outputs
def _files(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def test_staged_outputs_appear_together_at_the_end(tmp_path: Path) -> None:
    out = tmp_path / "out"
    with staged_outputs(out):
        (out / "figures").mkdir(parents=True)
        write_json(out / "summary.json", {"a": 1})
        write_text_atomic(out / "figures" / "x.txt", "x")
        assert _files(out) != [] and not (out / "summary.json").exists()  # temporaries only
    assert _files(out) == ["figures", "figures/x.txt", "summary.json"]


@pytest.mark.parametrize("failure", [ValueError("boom"), Interrupted(signal.SIGINT)])
def test_a_failed_or_interrupted_block_leaves_nothing(tmp_path: Path, failure: BaseException) -> None:
    kept = tmp_path / "kept"
    kept.mkdir()
    (kept / "summary.json").write_text("old", encoding="utf-8")
    new = tmp_path / "new" / "deeper"
    with pytest.raises(type(failure)), staged_outputs(kept, new):
        (kept / "figures").mkdir()
        new.mkdir(parents=True)
        write_text_atomic(kept / "summary.json", "new")
        write_text_atomic(new / "timeseries.csv", "t\n0\n")
        raise failure
    assert _files(kept) == ["summary.json"] and (kept / "summary.json").read_text() == "old"
    assert not (tmp_path / "new").exists()  # the folders it created went with it


def test_nested_stages_publish_with_the_outermost(tmp_path: Path) -> None:
    with staged_outputs(tmp_path):
        with staged_outputs(tmp_path / "a"):
            (tmp_path / "a").mkdir()
            write_text_atomic(tmp_path / "a" / "f", "1")
        assert not (tmp_path / "a" / "f").exists()
    assert (tmp_path / "a" / "f").read_text() == "1"


def test_files_outside_the_stage_are_published_at_once(tmp_path: Path) -> None:
    elsewhere = tmp_path / "cache.txt"
    with pytest.raises(RuntimeError), staged_outputs(tmp_path / "out"):
        write_text_atomic(elsewhere, "cached")
        assert elsewhere.read_text() == "cached"
        raise RuntimeError
    assert elsewhere.read_text() == "cached"


def test_a_process_pool_is_stopped_at_once() -> None:
    started = time.perf_counter()
    with pytest.raises(Interrupted), interrupts.process_pool(1) as pool:
        pool.submit(time.sleep, 30.0)
        time.sleep(0.5)
        processes = list(pool._processes.values())
        raise Interrupted(signal.SIGINT)
    # The pool's own management thread may reap a worker at the moment is_alive() polls it,
    # which then reads as alive once (multiprocessing's poll() takes ECHILD for "not yet"): ask
    # again until the shared returncode is set.
    while any(p.is_alive() for p in processes) and time.perf_counter() - started < 10.0:
        time.sleep(0.05)
    assert time.perf_counter() - started < 10.0  # not the 30 s of the running task
    assert processes and all(not p.is_alive() for p in processes)


# ------------------------------------------------------------------ a refgov child, signalled
def _started(proc: subprocess.Popen[str]) -> None:
    """Wait until the child runs refgov's code (NumPy mapped in: its handlers are installed)."""
    maps = Path(f"/proc/{proc.pid}/maps")
    deadline = time.monotonic() + 60.0
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            if "_multiarray_umath" in maps.read_text():
                return
        except OSError:
            break
        time.sleep(0.02)
    time.sleep(0.5)  # no /proc: the interpreter's start-up is over by then


def _journaled(path: Path, lines: int) -> Callable[[], bool]:
    """The moment a job's journal at ``path`` holds ``lines`` finished items (whole lines)."""
    def ready() -> bool:
        try:
            return path.read_bytes().count(b"\n") >= lines
        except OSError:
            return False
    return ready


def _signal_child(argv: list[str], cwd: Path, signum: int, delay: float | Callable[[], bool],
                  group: bool = False) -> subprocess.CompletedProcess[str]:
    """Run ``refgov argv`` and signal it after ``delay`` s, or as soon as ``delay()`` is true
    (polled every 10 ms: a known moment, e.g. :func:`_journaled`); with ``group``, as a terminal
    does: the child leads its own process group and the signal goes to the whole group (its Dask
    workers and pool processes included)."""
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.Popen([sys.executable, "-m", "refgov", *argv], cwd=cwd, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=group)
    _started(proc)
    if callable(delay):
        deadline = time.monotonic() + 120.0
        while not delay() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.01)
    else:
        time.sleep(delay)
    if proc.poll() is not None:  # finished first: nothing to signal (the status says so)
        pass
    elif group:
        os.killpg(proc.pid, signum)
    else:
        proc.send_signal(signum)
    out, err = proc.communicate(timeout=120)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def _no_temporaries(root: Path) -> None:
    assert [p for p in root.rglob("*") if p.name.endswith(".tmp") or p.name.startswith(".probe-")] == []


JOBS = {
    # name: (argv, what a finished run leaves, the longest useful delay in s)
    "simulate": (["simulate", "paper-c", "--plant", "nonlinear", "--out", "out"], "out/summary.json", 6.0),
    "design": (["design", "--no-cache", "--out", "out"], "out/sets.npz", 2.0),
    "export": (["export", "c", "--out", "out", "--lifting", "minimal"], "out/manifest.json", 3.0),
    "demo": (["demo", "--out", "out", "--plants", "nonlinear"], "out/report.md", 8.0),
    "robust": (["robust", "--quick", "--plants", "design", "--flights", "2", "--no-price",
                "--out", "out"], "out/robust.md", 6.0),
    "compare": (["compare", "--no-sweep", "--no-robust", "--out", "out"], "out/compare.md", 8.0),
}


@pytest.mark.slow
@pytest.mark.parametrize("job", sorted(JOBS))
def test_a_job_signalled_at_a_random_moment_leaves_nothing(job: str, tmp_path: Path) -> None:
    argv, finished, longest = JOBS[job]
    rng = np.random.default_rng(sorted(JOBS).index(job))  # seeded: the same moments in CI
    for signum in (signal.SIGINT, signal.SIGTERM):
        work = tmp_path / signal.Signals(signum).name
        work.mkdir()
        done = _signal_child(argv, work, signum, float(rng.uniform(0.0, longest)))
        if done.returncode == 0:  # finished before the signal: then everything is there
            assert (work / finished).is_file(), done.stderr
        elif done.stderr == "refgov: interrupted; the outputs in out were already complete\n":
            assert done.returncode == 128 + signum and (work / finished).is_file()  # while printing
        else:
            assert done.returncode == 128 + signum, done.stderr
            assert done.stderr == "refgov: interrupted; nothing written\n"
            assert not (work / "out").exists() and not (work / "results").exists()
        _no_temporaries(work)


def _interrupted_then_resumed(argv: list[str], cwd: Path, signum: int,
                              delay: float | Callable[[], bool], total: int, unit: str,
                              group: bool = False, rerun: tuple[str, ...] = ()) -> None:
    """Signal a journaled job after ``delay`` s (or at the moment ``delay()``); it says how many
    of ``total`` it kept and leaves only its journal; run again, it completes and resumes exactly
    those (``unit``: the summary's ``completed_<unit>``, ``remaining_<unit>``, ``resumed_<unit>``
    keys). Signalled at a moment of its journal, the job must have been stopped in the middle:
    some items kept, not all. The rerun (with the extra options ``rerun``) is not signalled: it
    runs in this process (the same ``main`` as the child's, without an interpreter's start)."""
    import contextlib
    import io
    import json

    from refgov.cli import main

    done = _signal_child(argv, cwd, signum, delay, group)
    out = cwd / "out"
    _no_temporaries(cwd)
    if callable(delay):
        assert done.returncode == 128 + signum, (done.returncode, done.stderr)
    if done.returncode != 0:
        assert done.returncode == 128 + signum, done.stderr
        lines = done.stderr.splitlines()
        assert len(lines) == 1 and lines[0].startswith("refgov: interrupted; "), done.stderr
        if lines[0] == "refgov: interrupted; nothing written":  # before the job started
            kept = 0
        else:
            assert lines[0].endswith(f" of {total} {unit} kept, run again to resume"), lines[0]
            kept = int(lines[0].split("; ")[1].split(" of ")[0])
        files = sorted(p.name for p in out.iterdir()) if out.exists() else []
        assert files == (["journal.jsonl"] if kept else [])  # no table, summary or figures
        if callable(delay):
            assert 0 < kept < total, lines[0]
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.chdir(cwd), contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        status = main([*argv, "--json", *rerun])
    assert status == 0, stderr.getvalue()
    summary = json.loads(stdout.getvalue())
    assert summary[f"completed_{unit}"] == total and summary[f"remaining_{unit}"] == 0
    if done.returncode != 0:
        assert summary[f"resumed_{unit}"] == kept


@pytest.mark.slow
def test_an_interrupted_sweep_keeps_its_points_and_resumes(tmp_path: Path) -> None:
    (tmp_path / "grid.toml").write_text(GRID, encoding="utf-8")
    argv = ["sweep", "--grid", "grid.toml", "--out", "out", "--workers", "1"]
    # SIGTERM once 4 of the 18 points are journaled: the other 14 (about 1 s of flying) are
    # still to come, so the signal lands in the middle of the sweep, whatever the machine's load
    journal = tmp_path / "out" / "journal.jsonl"
    _interrupted_then_resumed(argv, tmp_path, signal.SIGTERM, _journaled(journal, 4), 18, "points")


@pytest.mark.slow
def test_an_interrupted_campaign_keeps_its_flights_and_resumes(tmp_path: Path) -> None:
    (tmp_path / "campaign.toml").write_text(SMALL_CAMPAIGN, encoding="utf-8")
    argv = ["campaign", "campaign.toml", "--out", "out", "--workers", "1"]
    # SIGINT once 50 of the 200 flights are journaled: 150 (about 1.5 s) still to fly
    journal = tmp_path / "out" / "journal.jsonl"
    _interrupted_then_resumed(argv, tmp_path, signal.SIGINT, _journaled(journal, 50), 200, "flights")


#: 1,000 flights (about 13 s on one worker): a signal at a random moment of the first 6 s lands
#: while they fly.
CAMPAIGN = "count = 500\nseed = 5\nduration_s = 6.0\nplants = [\"design\", \"nonlinear\"]\n"
#: 200 flights of 3 s, for the tests that signal at a moment of the journal and then resume.
SMALL_CAMPAIGN = "count = 100\nseed = 5\nduration_s = 3.0\nplants = [\"design\", \"nonlinear\"]\n"
GRID = ("duration_s = 6.0\nwindow_s = 2.0\n[grid]\nradius = [1.0, 1.8, 2.5]\n"
        "rate = [0.5, 0.9, 1.3, 1.7, 2.1, 2.5]\n")


@pytest.mark.slow
@pytest.mark.parametrize("job", ["campaign", "sweep"])
def test_ctrl_c_to_the_process_group_of_a_journaled_job_prints_one_line(job: str, tmp_path: Path) -> None:
    """A terminal's Ctrl-C reaches the Dask workers too: still one line (\"flights\" for a
    campaign), status 130, the journal only, and a rerun resumes exactly what it kept. Several
    moments: a seeded one in the cluster's start, then known ones of the journal: a quarter of
    the campaign's flights; the sweep's first point (its first tasks) and half of its points."""
    if job == "campaign":
        spec = SMALL_CAMPAIGN
        argv, total, unit = ["campaign", "spec.toml", "--out", "out", "--workers", "2"], 200, "flights"
    else:
        spec = GRID
        argv, total, unit = ["sweep", "--grid", "spec.toml", "--out", "out", "--workers", "2"], 18, "points"
    rng = np.random.default_rng(24)
    # (test_a_signal_to_the_process_group_prints_one_line adds random moments of a longer campaign)
    marks = [50] if job == "campaign" else [1, 9]
    for attempt, moment in enumerate([float(rng.uniform(0.5, 2.0)), *marks]):
        work = tmp_path / f"try{attempt}"
        work.mkdir()
        (work / "spec.toml").write_text(spec, encoding="utf-8")
        when = moment if isinstance(moment, float) else _journaled(work / "out" / "journal.jsonl", moment)
        # (the reruns draw no figures: the single-signal tests above resume with them)
        _interrupted_then_resumed(argv, work, signal.SIGINT, when, total, unit, group=True,
                                  rerun=("--no-figures",))
        assert not (work / "out" / "figures").exists()


@pytest.mark.slow
@pytest.mark.parametrize(("job", "signum", "status"), [
    # Each job once, the two signals in turn (every job meets both in the random-moment test).
    ("simulate", signal.SIGINT, 130), ("demo", signal.SIGTERM, 143), ("robust", signal.SIGINT, 130),
    ("compare", signal.SIGTERM, 143), ("campaign", signal.SIGINT, 130), ("sweep", signal.SIGTERM, 143),
    ("campaign", signal.SIGTERM, 143),
])
def test_a_signal_to_the_process_group_prints_one_line(job: str, signum: int, status: int,
                                                       tmp_path: Path) -> None:
    """Ctrl-C (SIGINT) or SIGTERM (a session's end, a supervisor's stop) to the whole group,
    pool processes and Dask workers included: one line and 130 or 143, whatever was running."""
    if job in JOBS:
        argv, _, longest = JOBS[job]
    elif job == "campaign":
        (tmp_path / "spec.toml").write_text(CAMPAIGN, encoding="utf-8")
        argv, longest = ["campaign", "spec.toml", "--out", "out", "--workers", "2"], 6.0
    else:
        (tmp_path / "spec.toml").write_text(GRID, encoding="utf-8")
        argv, longest = ["sweep", "--grid", "spec.toml", "--out", "out", "--workers", "2"], 6.0
    rng = np.random.default_rng(len(job) + signum)
    done = _signal_child(argv, tmp_path, signum, float(rng.uniform(0.5, longest)), group=True)
    if done.returncode != 0:
        assert done.returncode == status, done.stderr
        assert len(done.stderr.splitlines()) == 1, done.stderr
        assert done.stderr.startswith("refgov: interrupted; "), done.stderr
    _no_temporaries(tmp_path)


def test_a_pool_broken_by_the_signal_is_the_interruption() -> None:
    """A signal to the group ends a process pool's workers too; the parent may see the broken
    pool before its own handler raises. Once a signal has arrived, that error is the
    interruption; without one, or for other errors, it is not."""
    from concurrent.futures.process import BrokenProcessPool

    with handle_interrupts():
        assert interrupts.interruption_behind(BrokenProcessPool("a worker died")) is None
    seen = []
    with pytest.raises(Interrupted), handle_interrupts():
        with deferred():  # the handler has run (the signal is held), nothing raised yet
            _signal_this_thread(signal.SIGTERM)
            time.sleep(0.05)
            seen.append(interrupts.interruption_behind(BrokenProcessPool("a worker died")))
            seen.append(interrupts.interruption_behind(ValueError("a bug")))
    # (asserted here: the held signal's Interrupted replaces what the section raises)
    assert seen[0] is not None and seen[0].signum == signal.SIGTERM and seen[0].exit_status == 143
    assert seen[1] is None
    assert interrupts.interruption_behind(BrokenProcessPool("later")) is None  # outside the block
