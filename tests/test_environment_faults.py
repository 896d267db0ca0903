"""Environment faults (docs/input-limits.md section 6): a cache folder that cannot be written, a
full disk (RLIMIT_FSIZE), a read-only output folder, a plant integrator that fails mid-flight.
Each gives one line, and no output is left half-written."""

from __future__ import annotations

import ctypes
import json
import os
import resource
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from refgov.cli import main

ROOT = os.geteuid() == 0
_PR_CAPBSET_DROP = 24
_CAP_DAC_OVERRIDE, _CAP_DAC_READ_SEARCH, _CAP_FOWNER = 1, 2, 3


def _drop_file_capabilities() -> None:
    """In the child, before exec: as root, give up the capabilities that ignore file modes, so a
    read-only folder is read-only (the bounding set limits what the exec'd program gets)."""
    if ROOT:
        libc = ctypes.CDLL(None, use_errno=True)
        for cap in (_CAP_DAC_OVERRIDE, _CAP_DAC_READ_SEARCH, _CAP_FOWNER):
            if libc.prctl(_PR_CAPBSET_DROP, cap, 0, 0, 0) != 0:
                os._exit(97)


def _can_drop_capabilities() -> bool:
    if not ROOT:
        return True
    probe = subprocess.run([sys.executable, "-c", "pass"], preexec_fn=_drop_file_capabilities)
    return probe.returncode == 0


def _refgov(argv: list[str], cwd: Path, preexec: Any = None, env: dict[str, str] | None = None
            ) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "refgov", *argv], cwd=cwd, capture_output=True,
                          text=True, preexec_fn=preexec, timeout=300,
                          env={**os.environ, "MPLBACKEND": "Agg", **(env or {})})


def _one_line(text: str, start: str) -> str:
    lines = text.splitlines()
    assert len(lines) == 1 and lines[0].startswith(start) and "Traceback" not in text, text
    return lines[0]


def _everything(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


# ------------------------------------------------------------------ the cache
def test_a_cache_folder_that_cannot_be_written_is_said_once_and_skipped(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder", encoding="utf-8")
    monkeypatch.setenv("REFGOV_CACHE_DIR", str(blocker / "cache"))  # mkdir fails, even for root
    out = tmp_path / "out"
    assert main(["simulate", "paper-a", "--lifting", "minimal", "--config", str(_short(tmp_path)),
                 "--out", str(out), "--json"]) == 0
    captured = capsys.readouterr()
    line = _one_line(captured.err, "refgov: warning: the set cache folder ")
    assert str(blocker / "cache") in line and line.endswith("; computing the sets without it")
    assert json.loads(captured.out)["governor"] != "none" and (out / "figures" / "kappa.png").is_file()
    assert main(["design", "--json", "--lifting", "minimal"]) == 0  # and once per command
    captured = capsys.readouterr()
    _one_line(captured.err, "refgov: warning: the set cache folder ")
    assert json.loads(captured.out)["Z"]["rows"] > 0 and not (blocker / "cache").exists()
    # A flight without the governor needs no sets: nothing to say.
    assert main(["simulate", "paper-a", "--no-governor", "--config", str(_short(tmp_path)),
                 "--out", str(tmp_path / "free"), "--no-figures"]) == 0
    assert capsys.readouterr().err == ""


def test_the_c_backend_builds_elsewhere_when_the_cache_cannot_be_written(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The C governor is compiled into the cache; without one it is compiled in a private
    temporary folder (the one warning line is the cache's), not an error."""
    from refgov.export import build

    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder", encoding="utf-8")
    monkeypatch.setenv("REFGOV_CACHE_DIR", str(blocker / "cache"))
    monkeypatch.setattr(build, "_SCRATCH", [])
    assert main(["simulate", "paper-a", "--lifting", "minimal", "--backend", "c", "--config",
                 str(_short(tmp_path)), "--out", str(tmp_path / "out"), "--json", "--no-figures"]) == 0
    captured = capsys.readouterr()
    _one_line(captured.err, "refgov: warning: the set cache folder ")
    assert json.loads(captured.out)["governor"].endswith("-c")
    assert build._SCRATCH and any(build._SCRATCH[0].rglob("librefgov_governor.so"))


def _short(folder: Path, duration: float = 1.0) -> Path:
    config = folder / "short.toml"
    config.write_text(f"[scenario]\nduration = {duration}\n", encoding="utf-8")
    return config


# ------------------------------------------------------------------ a full disk
def _file_size_limit(limit: int) -> Any:
    def preexec() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return preexec


@pytest.mark.parametrize(
    ("argv", "limit"),
    [
        # the timeseries (about 300 kB for 20 s) is over the limit: the first file fails
        (["simulate", "paper-a", "--no-governor", "--out", "out"], 100_000),
        # a 1 s flight: timeseries.csv and summary.json fit, the first figure does not
        (["simulate", "paper-a", "--no-governor", "--config", "short.toml", "--out", "out"], 30_000),
        (["design", "--out", "out"], 100_000),
        (["export", "c", "--out", "out"], 100_000),
    ],
    ids=["timeseries", "figures", "design", "export"],
)
def test_a_full_disk_leaves_nothing_half_written(argv: list[str], limit: int, tmp_path: Path,
                                                 default_design: Any) -> None:
    _short(tmp_path)
    before = _everything(tmp_path)
    done = _refgov(argv, tmp_path, preexec=_file_size_limit(limit))
    assert done.returncode == 2, done.stderr
    line = _one_line(done.stderr, "refgov: error: Cannot write the outputs to out: File too large")
    assert line.endswith("; nothing was written.")
    assert _everything(tmp_path) == before  # no out/, no temporary file


def test_the_figure_case_really_writes_the_timeseries_first(tmp_path: Path) -> None:
    """Without the limit the same run's timeseries and summary are under it and a figure over it,
    so the case above is a failure after two files were (staged and) written."""
    done = _refgov(["simulate", "paper-a", "--no-governor", "--config", str(_short(tmp_path)),
                    "--out", "out"], tmp_path)
    assert done.returncode == 0, done.stderr
    sizes = {p.name: p.stat().st_size for p in (tmp_path / "out").rglob("*") if p.is_file()}
    assert sizes["timeseries.csv"] < 30_000 and sizes["summary.json"] < 30_000
    assert sizes["path.png"] > 30_000


# ------------------------------------------------------------------ a read-only folder
@pytest.mark.skipif(not _can_drop_capabilities(), reason="root without CAP_SETPCAP: modes are not enforced")
def test_a_read_only_output_folder_is_one_line(tmp_path: Path) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    os.chmod(locked, 0o555)
    try:
        for out in ("locked", "locked/inside"):
            done = _refgov(["simulate", "paper-a", "--no-governor", "--config", str(_short(tmp_path)),
                            "--out", out], tmp_path, preexec=_drop_file_capabilities)
            assert done.returncode == 2, done.stderr
            line = _one_line(done.stderr, f"refgov: error: Cannot write the outputs to {out}: ")
            assert "Permission denied" in line and line.endswith("nothing was written.")
            assert list(locked.iterdir()) == []
        # a read-only cache folder: said once, the sets computed without it
        cache = tmp_path / "locked"
        done = _refgov(["design", "--json", "--lifting", "minimal"], tmp_path,
                       preexec=_drop_file_capabilities, env={"REFGOV_CACHE_DIR": str(cache)})
        assert done.returncode == 0, done.stderr
        line = _one_line(done.stderr, "refgov: warning: the set cache folder ")
        assert "Permission denied" in line and list(locked.iterdir()) == []
    finally:
        os.chmod(locked, 0o755)


# ------------------------------------------------------------------ a failing integrator
class _FailingOde:
    """``solve_ivp`` that works for ``calls`` intervals, then fails (or returns NaN)."""

    def __init__(self, calls: int, nan: bool = False) -> None:
        from scipy.integrate import solve_ivp

        self.solve_ivp, self.calls, self.nan = solve_ivp, calls, nan

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        sol = self.solve_ivp(*args, **kwargs)
        self.calls -= 1
        if self.calls < 0:
            if self.nan:
                sol.y[:, -1] = float("nan")
            else:
                sol.success = False
                sol.message = "Required step size is less than spacing between numbers."
        return sol


@pytest.mark.parametrize("nan", [False, True], ids=["step size", "not finite"])
@pytest.mark.parametrize("governed", [False, True])
def test_a_plant_integrator_that_fails_mid_flight(
    nan: bool, governed: bool, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str], default_design: Any,
) -> None:
    import refgov.flight.plants.nonlinear as nonlinear

    monkeypatch.setattr(nonlinear, "solve_ivp", _FailingOde(calls=37, nan=nan))
    out = tmp_path / "out"
    argv = ["simulate", "paper-a", "--plant", "nonlinear", "--config", str(_short(tmp_path)),
            "--out", str(out)] + ([] if governed else ["--no-governor"])
    assert main(argv) == 2
    line = _one_line(capsys.readouterr().err, "refgov: error: The nonlinear plant's integration "
                                              "failed at t = 0.37 s (")
    assert ("not finite" in line) is nan and ("step size" in line) is not nan
    assert not out.exists()


def test_an_output_path_through_a_file_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("x", encoding="utf-8")
    for out in (blocker, blocker / "inside"):
        assert main(["simulate", "paper-a", "--no-governor", "--config", str(_short(tmp_path)),
                     "--out", str(out)]) == 2
        line = _one_line(capsys.readouterr().err, f"refgov: error: Cannot write the outputs to {out}: ")
        assert "Not a directory" in line or "File exists" in line
    assert blocker.read_text(encoding="utf-8") == "x"
