"""The design cache cannot go stale: its key follows the code, and library calls ask first."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

import refgov
from refgov.io import cache
from refgov.quadrotor.design import design_cache_key, design_envelope
from refgov.quadrotor.parameters import QuadrotorParameters

PACKAGE = Path(refgov.__file__).resolve().parent


def _copy_package(tmp_path: Path) -> Path:
    root = tmp_path / "refgov"
    shutil.copytree(PACKAGE, root, ignore=shutil.ignore_patterns("__pycache__"))
    return root


@pytest.mark.parametrize("module", ["quadrotor/thrust.py", "quadrotor/control.py", "core/sets/moas.py",
                                    "core/lifting.py", "base/constants.py", "core/reproducible.py", "quadrotor/robust.py"])
def test_editing_a_design_module_changes_the_key(tmp_path: Path, module: str) -> None:
    root = _copy_package(tmp_path)
    before = cache.cache_key(["same inputs"], root=root)
    assert before == cache.cache_key(["same inputs"], root=root)  # deterministic
    with open(root / module, "a", encoding="utf-8") as handle:
        handle.write("\n# a one-line fix\n")
    assert cache.cache_key(["same inputs"], root=root) != before


def test_a_module_outside_the_design_does_not_change_the_key(tmp_path: Path) -> None:
    root = _copy_package(tmp_path)
    before = cache.cache_key(["x"], root=root)
    with open(root / "jobs" / "plotting.py", "a", encoding="utf-8") as handle:
        handle.write("\n# figures do not shape the sets\n")
    assert cache.cache_key(["x"], root=root) == before


def test_the_installed_sources_and_the_version_enter_the_key(monkeypatch: pytest.MonkeyPatch) -> None:
    assert cache.design_source_digest() == cache.design_source_digest(PACKAGE)
    key = design_cache_key(QuadrotorParameters(), "full")
    from refgov.base import version

    monkeypatch.setattr(version, "__version__", refgov.__version__ + ".post1")
    assert design_cache_key(QuadrotorParameters(), "full") != key


def test_every_design_source_exists() -> None:
    for entry in cache.DESIGN_SOURCES:
        assert (PACKAGE / entry).exists(), entry


def test_every_core_and_quadrotor_module_a_design_imports_is_a_design_source() -> None:
    """A module the design code imports but the key leaves out would let a cached set outlive
    an edit of it. Checked on the import closure of the design entry points, in a fresh
    interpreter; the online governors and the packages' ``__init__`` files take no part."""
    import subprocess
    import sys

    code = ("import sys, refgov.quadrotor.design, refgov.quadrotor.robust_tilt, "
            "refgov.quadrotor.design_3d_sets, refgov.quadrotor.linear_design; "
            "print('\\n'.join(m for m in sys.modules if m.startswith('refgov.')))")
    names = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout.split()
    listed = set(cache.DESIGN_SOURCES)
    missing = []
    for name in names:
        rel = name.split(".", 1)[1].replace(".", "/") if "." in name else ""
        if not rel.startswith(("core/", "quadrotor/")) or rel.startswith("core/governors"):
            continue
        path = rel + ".py"
        if not (PACKAGE / path).exists():  # a package: its __init__ holds no computation
            continue
        if path not in listed and not any(path.startswith(entry + "/") for entry in listed):
            missing.append(path)
    assert not missing, missing


def test_library_calls_write_no_cache_unless_asked(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    home = tmp_path / "home"
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.setenv("XDG_CACHE_HOME", str(home / ".cache"))
    monkeypatch.delenv("REFGOV_CACHE_DIR", raising=False)
    assert cache.resolve_cache_dir(None) is None and cache.resolve_cache_dir(False) is None
    design = design_envelope(QuadrotorParameters(), "minimal")
    assert not design.from_cache and not home.exists()
    # Asked (what the command line does): the per-user folder.
    assert cache.resolve_cache_dir(True) == home / ".cache" / "refgov"
    design_envelope(QuadrotorParameters(), "minimal", cache=True)
    assert len(list((home / ".cache" / "refgov").glob("envelope-*.npz"))) == 1
    assert design_envelope(QuadrotorParameters(), "minimal", cache=True).from_cache
    # $REFGOV_CACHE_DIR is an explicit choice, honoured by library calls too.
    monkeypatch.setenv("REFGOV_CACHE_DIR", str(tmp_path / "chosen"))
    design_envelope(QuadrotorParameters(), "minimal")
    assert len(list((tmp_path / "chosen").glob("envelope-*.npz"))) == 1
    assert not design_envelope(QuadrotorParameters(), "minimal", cache=False).from_cache
