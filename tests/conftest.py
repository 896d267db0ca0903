"""Fixtures shared by the whole suite: one private set cache, the default design computed once."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest


def _first_line(command: list[str]) -> str:
    """The first line of a tool's ``--version``, or why there is none."""
    if shutil.which(command[0]) is None:
        return "absent"
    try:
        out = subprocess.run(command, capture_output=True, text=True, timeout=20, check=False)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"unusable ({exc})"
    lines = (out.stdout or out.stderr).strip().splitlines()
    return lines[0] if lines else f"no version (status {out.returncode})"


def _blas_kernels() -> str:
    """The BLAS libraries numpy loaded, with their kernel (OpenBLAS's core type) and threads."""
    import numpy  # noqa: F401 - loads the BLAS threadpoolctl inspects
    from threadpoolctl import threadpool_info

    pools = [f"{p.get('internal_api')} {p.get('version')} {p.get('architecture', '?')} kernel, "
             f"{p.get('num_threads')} threads" for p in threadpool_info() if p.get("user_api") == "blas"]
    return "; ".join(pools) or "none found"


def pytest_report_header(config: pytest.Config) -> list[str]:
    """What a failure report needs to say it ran on: the toolchains, the BLAS and its kernel."""
    return [
        f"refgov toolchain: arm-none-eabi-gcc: {_first_line(['arm-none-eabi-gcc', '--version'])}",
        f"refgov toolchain: qemu-system-arm: {_first_line(['qemu-system-arm', '--version'])}",
        f"refgov toolchain: cc: {_first_line([os.environ.get('CC') or 'cc', '--version'])}",
        f"refgov BLAS: {_blas_kernels()} (OPENBLAS_CORETYPE={os.environ.get('OPENBLAS_CORETYPE', 'unset')}, "
        f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')})",
    ]


@pytest.fixture(scope="session")
def cache_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A set cache shared by the xdist workers of this run (writes are atomic), never ~/.cache."""
    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = base.parent
    path = base / "refgov-cache"
    path.mkdir(parents=True, exist_ok=True)
    return path


@pytest.fixture(autouse=True)
def _cache_env(cache_dir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("REFGOV_CACHE_DIR", str(cache_dir))


@pytest.fixture(scope="session")
def default_design(cache_dir: Path):  # noqa: ANN201 - EnvelopeDesign
    """Both sets for the default parameters, full lifting (computed once, then from the cache)."""
    from refgov.quadrotor.design import design_envelope
    from refgov.quadrotor.parameters import QuadrotorParameters

    return design_envelope(QuadrotorParameters(), "full", cache=cache_dir)
