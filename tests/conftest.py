"""Fixtures shared by the whole suite: one private set cache, the default design computed once."""

from __future__ import annotations

import os
from pathlib import Path

import pytest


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
