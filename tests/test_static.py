"""A static check of the code, as CI runs it: pyflakes over the library, the benchmarks, the
examples and the tests finds no unused names, undefined names, redefinitions or unused imports.

The one exception is ``refgov/__init__.py``'s imports for type checkers (under ``TYPE_CHECKING``),
which name what the package exports lazily: each must be a name of ``refgov.__all__``.
"""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("pyflakes")

from pyflakes import api, messages  # noqa: E402
from pyflakes.reporter import Reporter  # noqa: E402

import refgov  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CHECKED = ("src", "benchmarks", "examples", "tests")


class _Collect(Reporter):
    """Keeps pyflakes' messages instead of printing them."""

    def __init__(self) -> None:
        self.found: list[messages.Message] = []
        self.errors: list[str] = []

    def flake(self, message: messages.Message) -> None:
        self.found.append(message)

    def syntaxError(self, filename, msg, lineno, offset, text) -> None:  # noqa: ANN001, N802
        self.errors.append(f"{filename}:{lineno}: {msg}")

    def unexpectedError(self, filename, msg) -> None:  # noqa: ANN001, N802
        self.errors.append(f"{filename}: {msg}")


def _lazy_export(message: messages.Message) -> bool:
    """An unused import in the package's ``__init__`` that is a lazily exported public name."""
    return (isinstance(message, messages.UnusedImport)
            and Path(message.filename) == ROOT / "src" / "refgov" / "__init__.py"
            and message.message_args[0].rsplit(".", 1)[-1] in refgov.__all__)


def _check(paths: list[Path]) -> list[str]:
    reporter = _Collect()
    api.checkRecursive([str(p) for p in paths], reporter)
    return reporter.errors + [str(m) for m in reporter.found if not _lazy_export(m)]


def test_the_code_has_no_pyflakes_findings():
    assert _check([ROOT / d for d in CHECKED]) == []


def test_the_check_finds_an_unused_import_and_an_undefined_name(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("import os\n\n\ndef f():\n    return undefined_name\n")
    found = _check([bad])
    assert len(found) == 2
    assert "'os' imported but unused" in found[0]
    assert "undefined name 'undefined_name'" in found[1]


def test_an_unused_import_in_the_package_init_counts_unless_exported():
    fake = messages.UnusedImport(str(ROOT / "src" / "refgov" / "__init__.py"),
                                 type("Loc", (), {"lineno": 1, "col_offset": 0})(), "os.path")
    assert not _lazy_export(fake)
    exported = messages.UnusedImport(str(ROOT / "src" / "refgov" / "__init__.py"),
                                     type("Loc", (), {"lineno": 1, "col_offset": 0})(),
                                     "refgov.quadrotor.design.design_envelope")
    assert _lazy_export(exported)
