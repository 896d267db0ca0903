"""The README's Python blocks run as written (a user copies them first)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)


def test_the_readme_has_its_quick_start() -> None:
    assert len(BLOCKS) >= 2 and "refgov.reference_governor" in BLOCKS[0]


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_a_readme_block_runs(index: int, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # nothing it writes lands in the checkout
    namespace: dict[str, object] = {"__name__": "__readme__"}
    exec(compile(BLOCKS[index], f"README.md block {index}", "exec"), namespace)  # noqa: S102


def test_the_quick_start_governor_cuts_the_step_it_shows() -> None:
    """From rest, v_nom = 4 asks for u = 4 N = 3.7 > 1: the governor must take less of it."""
    namespace: dict[str, object] = {"__name__": "__readme__"}
    exec(compile(BLOCKS[0], "README.md block 0", "exec"), namespace)  # noqa: S102
    step, N = namespace["step"], float(namespace["N"])
    assert step.admissible and 0.0 < step.kappa < 1.0
    assert (N * float(step.v[0])) ** 2 <= 1.0 + 1e-9  # the first input the closed loop applies
