"""``refgov --version`` and ``refgov simulate --list``."""

from __future__ import annotations

import importlib.metadata

import sys
from pathlib import Path

import pytest

import refgov
from refgov.cli import main
from refgov.quadrotor.scenarios import all_scenarios

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10 only
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]


def test_version_is_the_projects(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--version"]) == 0
    captured = capsys.readouterr()
    assert captured.out == f"refgov {refgov.__version__}\n" and captured.err == ""
    # The package's version is the distribution's: pyproject reads it from the base layer's
    # refgov.base.version, which refgov.__version__ is.
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    assert "version" in pyproject["project"]["dynamic"]
    assert pyproject["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "refgov.base.version.__version__"}
    from refgov.base import version

    assert refgov.__version__ is version.__version__
    assert importlib.metadata.version("refgov") == refgov.__version__


def test_simulate_list_prints_every_scenario_and_nothing_else(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "--list"]) == 0
    captured = capsys.readouterr()
    lines = captured.out.splitlines()
    scenarios = all_scenarios()
    assert [line.split()[0] for line in lines] == list(scenarios)
    for line, spec in zip(lines, scenarios.values()):
        assert line.split(None, 1)[1] == spec.description
        assert "\n" not in spec.description
    assert {"paper-a", "paper-b", "paper-c", "ramp", "lemniscate", "square", "stop", "helix", "climb",
            "dive", "custom"} == set(scenarios)
    assert captured.err == ""
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_simulate_without_a_scenario_is_a_one_line_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "--list" in lines[0]
