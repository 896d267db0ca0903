"""The house rules: layered packages with no upward import, and no source file too long to read.

The layers are the import-linter contract in ``pyproject.toml`` (top to bottom: cli, jobs,
flight, export, quadrotor, core, io, base). grimp, under import-linter, reads every import
statement, the ones inside functions included, so a lazy import cannot hide a cycle.
"""

from __future__ import annotations

import ast
import textwrap
from pathlib import Path

import pytest

pytest.importorskip("importlinter")

from importlinter.cli import lint_imports  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "refgov"
#: A source file longer than this is split; one longer than SAYS_WHY says why it is not.
MAX_LINES, SAYS_WHY = 800, 600


def test_no_package_imports_a_layer_above_it(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)
    assert lint_imports(config_filename=str(ROOT / "pyproject.toml"), no_cache=True) == 0


def test_the_contract_catches_an_upward_import_inside_a_function(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The same kind of contract on a two-layer package whose bottom imports its top lazily."""
    pkg = tmp_path / "layered_demo"
    (pkg / "top").mkdir(parents=True)
    (pkg / "bottom").mkdir()
    for init in ("__init__.py", "top/__init__.py", "bottom/__init__.py"):
        (pkg / init).write_text("")
    (pkg / "top" / "a.py").write_text("from layered_demo.bottom import b\n")
    (pkg / "bottom" / "b.py").write_text("def f():\n    from layered_demo.top import a\n    return a\n")
    config = tmp_path / "contract.toml"
    config.write_text(textwrap.dedent("""\
        [tool.importlinter]
        root_package = "layered_demo"
        [[tool.importlinter.contracts]]
        name = "demo layers"
        type = "layers"
        layers = ["layered_demo.top", "layered_demo.bottom"]
        """))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.chdir(tmp_path)
    assert lint_imports(config_filename=str(config), no_cache=True) == 1


def _docstring(path: Path) -> str:
    return ast.get_docstring(ast.parse(path.read_text(encoding="utf-8"))) or ""


def test_every_package_says_what_it_may_import() -> None:
    for init in sorted(PACKAGE.glob("*/__init__.py")):
        text = _docstring(init)
        assert "import" in text, f"{init.parent.name}: its docstring does not say what it may import"


def test_no_source_file_is_over_800_lines_nor_over_600_without_saying_why() -> None:
    too_long, unexplained = [], []
    for path in sorted(PACKAGE.rglob("*.py")):
        lines = len(path.read_text(encoding="utf-8").splitlines())
        name = str(path.relative_to(PACKAGE))
        if lines > 800:
            too_long.append(f"{name} ({lines})")
        elif lines > 600 and "long because" not in _docstring(path):
            unexplained.append(f"{name} ({lines})")
    assert not too_long, f"over 800 lines: {too_long}"
    assert not unexplained, f"over 600 lines without 'long because' in the docstring: {unexplained}"
