"""The command line's contract (docs/design.md section 9): outputs, JSON, and bad input."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from refgov.cli import main
from refgov.io.results import SUMMARY_KEYS, TIMESERIES_COLUMNS, read_csv


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


BAD_CONFIGS = {
    "malformed": "T_max = = 4.5\n",
    "mistyped": 'T_max = "lots"\n',
    "unknown key": "thrust_max = 4.5\n",
    "below hover": "T_max = 1.0\n",
    "not hurwitz": "k1 = 467\nk2 = 1\nk3 = 1\n",
    "angle out of range": "theta_max_deg = 95\n",
    "tilt out of range": "tilt_max_deg = 90\n",
    "tilt not a number": "tilt_max_deg = \"steep\"\n",
    "tilt in rad and deg": "tilt_max = 0.4\ntilt_max_deg = 25\n",
    "beta out of range": "beta = 1.5\n",
    "bad scenario table": "[scenario]\nstart_offset = [1.0]\n",
    # a pitch limit alone warns, but the failing command says its error alone
    "pitch alone, then a bad table": "theta_max_deg = 20\n[scenario]\nduration = -1.0\n",
}


@pytest.mark.parametrize("name", sorted(BAD_CONFIGS))
def test_bad_config_gives_one_line_exit_2_and_no_files(
    name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = _write(tmp_path / "bad.toml", BAD_CONFIGS[name])
    out = tmp_path / "out"
    rc = main(["simulate", "paper-a", "--no-governor", "--config", str(config), "--out", str(out)])
    captured = capsys.readouterr()
    assert rc == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("refgov: error:")
    assert "Traceback" not in captured.err
    assert captured.out == ""
    assert not out.exists()


def test_a_pitch_limit_alone_warns_after_the_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = _write(tmp_path / "c.toml", "theta_max_deg = 20\n[scenario]\nduration = 0.2\n")
    out = tmp_path / "out"
    assert main(["simulate", "paper-a", "--no-governor", "--config", str(config), "--out", str(out)]) == 0
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines == ["refgov: warning: 'theta_max_deg' limits pitch only: roll keeps its own limit "
                     "phi_max = 25 deg, so the tilt may reach 31.61 deg; give 'phi_max_deg' too, or "
                     "'tilt_max_deg' for a limit on the tilt of the thrust axis. (UserWarning)"]
    assert json.loads((out / "summary.json").read_text(encoding="utf-8"))["limits"] == {
        "pitch_deg": 20.0, "roll_deg": 25.0, "tilt_deg": None, "thrust_N": [0.0, 4.5]}


def test_unknown_scenario_and_option(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    assert main(["simulate", "paper-z", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "paper-a" in err[0]  # the message lists the valid names
    assert main(["simulate", "paper-a", "--kappa", "newton"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert not out.exists()


def test_missing_config_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", "paper-a", "--config", str(tmp_path / "nope.toml")]) == 2
    assert "nope.toml" in capsys.readouterr().err


def test_simulate_no_governor_writes_the_contract(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "a"
    rc = main(["simulate", "paper-a", "--no-governor", "--out", str(out), "--json"])
    captured = capsys.readouterr()
    assert rc == 0
    summary = json.loads(captured.out)  # stdout holds the summary and nothing else
    assert set(SUMMARY_KEYS) <= set(summary)
    assert summary["scenario"] == "paper-a" and summary["governor"] == "none"
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk == summary
    table = read_csv(out / "timeseries.csv")
    assert tuple(table) == TIMESERIES_COLUMNS
    assert table["t"].shape == (summary["samples"],)
    np.testing.assert_array_equal(table["kappa"], 1.0)
    np.testing.assert_allclose(table["v_lon"], table["v_lon_nom"], rtol=0, atol=0)
    for fig in ("path", "constraints", "references"):
        assert (out / "figures" / f"{fig}.png").stat().st_size > 10_000
    assert not list(out.rglob("*.tmp"))


def test_console_script_exit_status(tmp_path: Path) -> None:
    """The installed script itself: status 2 and one line, no traceback."""
    script = Path(sys.executable).with_name("refgov")
    env = dict(os.environ)
    proc = subprocess.run([str(script), "simulate", "nowhere"], capture_output=True, text=True,
                          env=env, cwd=tmp_path, check=False)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    proc = subprocess.run([str(script), "--help"], capture_output=True, text=True, env=env,
                          cwd=tmp_path, check=False)
    assert proc.returncode == 0 and "simulate" in proc.stdout


@pytest.mark.parametrize("unit", ["point", "flight"])
def test_a_journaled_run_with_failed_tasks_says_so_in_one_line_and_exits_1(
        unit: str, capsys: pytest.CaptureFixture[str]) -> None:
    import types

    import typer

    from refgov.cli import _report_journaled_run

    shown = []
    ok = types.SimpleNamespace(summary={f"failed_{unit}s": 0, "errors": []})
    _report_journaled_run(ok, False, shown.append, unit)  # nothing failed: the table, status 0
    assert shown == [ok] and capsys.readouterr().err == ""
    bad = types.SimpleNamespace(summary={f"failed_{unit}s": 2, "errors": ["c7: tipped over"]})
    with pytest.raises(typer.Exit) as info:
        _report_journaled_run(bad, True, shown.append, unit)
    captured = capsys.readouterr()
    assert info.value.exit_code == 1 and shown == [ok]  # --json: the summary, not the table
    assert json.loads(captured.out) == bad.summary
    assert captured.err == f"refgov: error: 2 {unit}(s) failed (rerun to retry): c7: tipped over\n"
