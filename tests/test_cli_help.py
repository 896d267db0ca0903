"""Every ``--help`` ends with a runnable example line (``Example: refgov ...``)."""

from __future__ import annotations

import shlex

import pytest
import typer

from refgov.cli import app, main
from refgov.quadrotor.scenarios import all_scenarios

GROUP = typer.main.get_command(app)
COMMANDS = sorted(GROUP.commands)  # type: ignore[attr-defined]


def _example(capsys: pytest.CaptureFixture[str], argv: list[str]) -> list[str]:
    assert main([*argv, "--help"]) == 0
    lines = [line.strip() for line in capsys.readouterr().out.splitlines() if line.strip()]
    assert lines, argv
    last = lines[-1]
    assert last.startswith("Example: refgov "), f"{argv}: help ends with {last!r}"
    return shlex.split(last.removeprefix("Example: "))


def test_every_command_is_covered() -> None:
    assert {"simulate", "design", "demo", "sweep"} <= set(COMMANDS)


@pytest.mark.parametrize("name", COMMANDS)
def test_command_help_ends_with_an_example_of_that_command(
    name: str, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("COLUMNS", "80")  # the example fits a standard terminal on one line
    words = _example(capsys, [name])
    assert words[:2] == ["refgov", name]
    command = GROUP.commands[name]  # type: ignore[attr-defined]
    # runnable: the command's own parser accepts the example's arguments (nothing is run)
    with command.make_context(name, words[2:], resilient_parsing=False) as ctx:
        assert ctx.command is command
        if name == "simulate":
            assert ctx.params["scenario"] in all_scenarios()


def test_root_help_ends_with_an_example(capsys: pytest.CaptureFixture[str],
                                        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("COLUMNS", "80")
    words = _example(capsys, [])
    assert words[0] == "refgov" and words[1] in COMMANDS
    command = GROUP.commands[words[1]]  # type: ignore[attr-defined]
    with command.make_context(words[1], words[2:]) as ctx:
        assert ctx.command is command


def test_config_help_shows_its_scenario_table(capsys: pytest.CaptureFixture[str],
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    # rich markup would swallow a bare [scenario]: the help escapes it
    monkeypatch.setenv("COLUMNS", "200")
    assert main(["design", "--help"]) == 0
    assert "[scenario] overrides" in capsys.readouterr().out
