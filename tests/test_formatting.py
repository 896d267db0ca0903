"""Printed tables show no signed zero (issue 24): refgov.base.formatting.format_cell."""

from __future__ import annotations

import pytest

from refgov.base.formatting import format_cell


@pytest.mark.parametrize(("value", "spec", "text"), [
    (-0.0, "{:.3g}", "0"),
    (-1e-15, "{:.3f}", "0.000"),
    (-0.0, "{:.2e}", "0.00e+00"),
    (-0.4, "{:.0f}", "0"),
    (-0.0, "{}", "0.0"),
    # a negative number that shows as one keeps its sign
    (-1e-15, "{:.3g}", "-1e-15"),
    (-0.0004, "{:.4g}", "-0.0004"),
    (-10.0, "{:.0f}", "-10"),
    (-0.06, "{:.1f}", "-0.1"),
    (None, "{:.3g}", "-"),
])
def test_no_signed_zero(value: object, spec: str, text: str) -> None:
    assert format_cell(value, spec) == text


def test_missing_text() -> None:
    assert format_cell(None, missing="n/a") == "n/a"


def test_the_simulate_table_shows_no_signed_zero() -> None:
    from rich.console import Console

    from refgov.jobs import runs

    class Run:
        scenario = type("S", (), {"name": "x"})()
        summary = {"governor": "rg", "min": -0.0, "tiny": -1e-17, "real": -2.5}

    console = Console(record=True, width=80)
    runs.print_run(Run(), console=console)  # type: ignore[arg-type]
    text = console.export_text()
    assert "-0" not in text and "-2.5" in text


def test_round_off_at_the_boundary_prints_as_zero() -> None:
    """A worst margin of -4.4e-13 deg (round-off where the governor rides the limit) is no
    violation: within the tolerance it prints as 0, beyond it as itself."""
    assert format_cell(-4.42e-13, zero_within=1e-9) == "0"
    assert format_cell(-2e-9, zero_within=1e-9) == "-2e-09"
    assert format_cell(-4.42e-13) == "-4.42e-13"  # without a tolerance, the number
