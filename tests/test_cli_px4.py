"""The command line with [controller] kind = "px4": design, simulate, and bad input as one line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from refgov.cli import main

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def _config(tmp_path: Path, extra: str = "") -> Path:
    """tests/plants/test_px4_flight.py's vehicle and gains (the same cached design)."""
    (tmp_path / "vehicle.params").write_text((EXAMPLES / "px4-defaults.params").read_text())
    path = tmp_path / "px4.toml"
    path.write_text('Ts = 0.1\n[controller]\nkind = "px4"\nparams = "vehicle.params"\n'
                    'MPC_TILTMAX_AIR = 25.0\nMPC_XY_P = 1.5\nMPC_XY_VEL_P_ACC = 3.0\n' + extra)
    return path


def test_design_reports_the_cascade_beside_the_paper_controller(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    assert main(["design", "--config", str(_config(tmp_path)), "--lifting", "minimal", "--json",
                 "--out", str(tmp_path / "sets")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["controller"] == "px4" and out["Z1"]["dim"] == 14 and out["Z"]["dim"] > 14
    assert out["paper_controller"]["Z1"]["dim"] == 8
    import numpy as np

    saved = np.load(tmp_path / "sets" / "sets.npz")
    assert str(saved["controller"]) == "px4" and tuple(saved["reference_index"]) == (6, 13)
    assert saved["state_names"][6] == "Delta_x"


def test_simulate_flies_the_cascade_and_writes_its_files(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    out = tmp_path / "run"
    assert main(["simulate", "paper-c", "--config", str(_config(tmp_path)), "--no-governor",
                 "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["controller"] == "px4" and summary["governor"] == "none"
    assert summary["violating_samples"] > 0
    assert json.loads((out / "summary.json").read_text()) == summary
    assert (out / "timeseries.csv").read_text().splitlines()[0].startswith("t,x,v_x,xi_vx")


@pytest.mark.parametrize(
    ("extra", "args", "message"),
    [
        ("MC_PITCHRATE_K = nan\n", ["design"], "MC_PITCHRATE_K = nan"),
        ("MC_ROLL_P = 100.0\nMC_ROLLRATE_I = 10.0\n", ["design"], "roll attitude loop (MC_ROLL_P with MC_ROLLRATE_*) is unstable: spectral radius"),
        ("", ["sweep"], "this command flies the paper's controller only"),
        ("", ["simulate", "paper-b", "--governor", "erg"], "--governor rg or --no-governor"),
        ("", ["simulate", "paper-b", "--wind", "constant:1,0"], "take no --wind, --backend or --kappa"),
        ("", ["simulate", "paper-b", "--governor", "cbf"], "--governor rg or --no-governor"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_nothing_written(tmp_path: Path, capsys, extra: str,  # noqa: ANN001
                                                          args: list[str], message: str) -> None:
    out = tmp_path / "out"
    assert main([*args, "--config", str(_config(tmp_path, extra)), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and message in err, err
    assert not out.exists()


def test_an_unknown_kind_and_a_missing_file_are_one_line(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    for table, message in (('kind = "ardupilot"\n', "unknown controller kind 'ardupilot'"),
                           ('kind = "px4"\nparams = "nowhere.params"\n', "nowhere.params")):
        path = tmp_path / "c.toml"
        path.write_text("[controller]\n" + table)
        assert main(["design", "--config", str(path)]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and message in err, err
