"""The command line's rough edges (issue 24, item 8): flags shown as flags, choices in any case
and bad ones in refgov's words, "did you mean", notes for ignored options, refgov --list, short
wind specs, plain progress lines when stderr is not a terminal."""

from __future__ import annotations

import io
import json
from pathlib import Path

import pytest

from refgov.cli import main


def _err_lines(capsys: pytest.CaptureFixture[str]) -> list[str]:
    return capsys.readouterr().err.splitlines()


@pytest.mark.parametrize("command", [["simulate"], ["design"], ["export", "c"], ["sweep"], ["campaign"]])
def test_flags_are_shown_as_flags(command: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*command, "--help"]) == 0
    out = capsys.readouterr().out
    assert "<bool>" not in out
    assert "--json" in out or command == ["export", "c"] or "--help" in out


def test_a_flag_takes_no_value(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", "paper-a", "--json", "true"]) == 2
    (line,) = _err_lines(capsys)
    assert line.startswith("refgov: error: ") and "flags such as --json take no value" in line


def test_choices_are_case_insensitive(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", "paper-a", "--no-governor", "--plant", "Design", "--kappa",
                 "EXACT", "--out", str(tmp_path / "o"), "--json", "--no-figures"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["plant"] == "design"


@pytest.mark.parametrize(("args", "line"), [
    (["--plant", "nonlinea"], "refgov: error: --plant must be one of design, nonlinear, rotorpy, "
                              "crazyflow; got 'nonlinea'; did you mean 'nonlinear'?"),
    (["--kappa", "newton"], "refgov: error: --kappa must be one of exact, bisection; got 'newton'."),
    (["--seed", "-1"], "refgov: error: --seed must be >= 0; got '-1'."),
    (["--seed", "x"], "refgov: error: --seed must be an integer; got 'x'."),
])
def test_bad_values_in_our_own_words(args: list[str], line: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", "paper-a", *args]) == 2
    assert _err_lines(capsys) == [line]


@pytest.mark.parametrize(("text", "hint"), [
    ("m = 0.6\n[scenaro]\nduration = 3\n", "unknown table [scenaro]"),
    ("mass = 0.6\n", "Unknown quadrotor parameter(s): mass; did you mean 'm'?"),
    ("[scenario]\nduraton = 3\n", "Unknown [scenario] key(s): duraton; did you mean 'duration'?"),
    ('[trajectory]\nkind = "circle"\nradius = 1\nrate = 1\ncentre = [0, 0]\n', "did you mean 'center'?"),
])
def test_did_you_mean_for_keys_and_tables(text: str, hint: str, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    config = tmp_path / "c.toml"
    config.write_text(text, encoding="utf-8")
    out = tmp_path / "o"
    assert main(["simulate", "paper-a", "--config", str(config), "--out", str(out)]) == 2
    (line,) = _err_lines(capsys)
    assert hint in line, line
    if "scenaro" in text:
        assert line.endswith("did you mean [scenario]?") and "quadrotor parameter" not in line
    assert not out.exists()


def test_did_you_mean_in_a_campaign_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    spec = tmp_path / "c.toml"
    spec.write_text("count = 2\nsed = 3\n", encoding="utf-8")
    assert main(["campaign", str(spec), "--out", str(tmp_path / "o")]) == 2
    (line,) = _err_lines(capsys)
    assert "'sed'" in line and line.endswith("did you mean 'seed'?"), line


@pytest.mark.parametrize(("args", "note"), [
    (["--governor", "clamp", "--kappa", "bisection"],
     "refgov: note: --kappa bisection is ignored: --governor clamp has no kappa to find."),
    (["--no-governor", "--lifting", "minimal"],
     "refgov: note: --lifting minimal is ignored: --no-governor uses no lifted set."),
    (["--governor", "clamp", "--backend", "numpy"],
     "refgov: note: --backend numpy is ignored: --governor clamp does not run the governor's step."),
])
def test_a_note_when_an_option_is_ignored(args: list[str], note: str, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", "paper-a", *args, "--out", str(tmp_path / "o"), "--json",
                 "--no-figures"]) == 0
    assert _err_lines(capsys) == [note]


def test_a_used_option_gets_no_note(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", "paper-a", "--kappa", "bisection", "--lifting", "minimal",
                 "--out", str(tmp_path / "o"), "--json", "--no-figures"]) == 0
    assert capsys.readouterr().err == ""


def test_refgov_list_is_simulate_list(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--list"]) == 0
    root = capsys.readouterr().out
    assert main(["simulate", "--list"]) == 0
    assert root == capsys.readouterr().out and "paper-c" in root


def test_wind_specs_are_short_in_printed_output() -> None:
    from refgov.quadrotor.wind_spec import WindSpec, short_wind

    exact = WindSpec("constant", (1.2345678901234567, -0.5))
    assert exact.text == "constant:1.2345678901234567,-0.5"  # the file keeps it exactly
    assert exact.short == "constant:1.23,-0.5" == short_wind(exact.text)
    assert short_wind("dryden:0.5") == "dryden:0.5" and short_wind("none") == "none"
    assert short_wind("not a spec") == "not a spec"
    assert WindSpec.parse(exact.short).values == (1.23, -0.5)  # still a valid spec


def test_plain_progress_lines_every_ten_seconds() -> None:
    from refgov.base.progress import PLAIN_EVERY_S, FlightProgress, PlainProgress, job_progress

    now = [0.0]
    out = io.StringIO()
    plain = PlainProgress("sweep", "points", stream=out, clock=lambda: now[0])
    task = plain.add_task("", total=20)
    for _ in range(20):
        now[0] += 3.0
        plain.advance(task)
    lines = out.getvalue().splitlines()
    assert PLAIN_EVERY_S == 10.0
    assert len(lines) == 5  # at 12, 24, 36, 48 and 60 s: each the first update 10 s after the last
    assert lines[0] == "refgov: sweep: 4 of 20 points (20 %), 12 s"

    from rich.console import Console

    def pipe() -> Console:  # a console that is not a terminal
        return Console(file=io.StringIO(), force_terminal=False)

    assert isinstance(job_progress(True, "demo", "steps", console=pipe()), PlainProgress)
    assert not isinstance(job_progress(False, "demo", "steps", console=pipe()), PlainProgress)
    terminal = Console(file=io.StringIO(), force_terminal=True)
    assert not isinstance(job_progress(True, "demo", "steps", console=terminal), PlainProgress)
    flight = FlightProgress("paper-c, governed", console=pipe(), clock=lambda: now[0])
    stream = io.StringIO()
    flight._plain.stream = stream  # (where its lines go)
    now[0] += 11.0
    flight(500, 2000)
    assert stream.getvalue() == "refgov: flying paper-c, governed: 500 of 2000 samples (25 %), 11 s\n"


def test_the_campaign_docs_no_longer_say_robust_tables_are_refused() -> None:
    text = (Path(__file__).parents[1] / "docs/campaigns.md").read_text(encoding="utf-8")
    assert "Until `design_envelope` takes" not in text
