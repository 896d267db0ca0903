"""Fixtures shared by the whole suite: one private set cache, the default design computed once."""

from __future__ import annotations

import contextlib
import fcntl
import os
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

from refgov.base.threads import single_blas_thread_by_default

# As the command line runs (before NumPy loads): one BLAS thread per process, so two test
# workers on two cores do not wait on four BLAS threads (refgov.base.threads).
single_blas_thread_by_default()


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
    __import__("numpy")  # loads the BLAS threadpoolctl inspects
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


#: The modules that take longest (pytest --durations, summed per file), longest first: they run
#: first, so that each xdist worker ends on short tests (an idle worker steals the other's last
#: ones, ``--dist worksteal`` in the Makefile, but never a test that has started). The two users
#: of shared_tilt_design are neighbours, so that one worker usually runs both.
SLOW_MODULES = (
    "test_interrupts.py", "test_fuzz.py", "test_environment_faults.py",
    "export/test_reproducible_export.py", "test_sweep.py", "test_examples.py", "test_comparison.py",
    "export/test_c_backend.py", "campaign/test_compiled_tilt.py", "quadrotor/test_tilt_design.py",
    "campaign/test_campaign_engine.py", "test_three_dimensions_design.py", "test_loopback.py",
    "test_end_to_end.py",
)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """The slow modules first, each whole and in its own order (its module fixtures are built
    once per worker); every other module after them, in collection order."""
    del config
    tests = Path(__file__).parent

    def rank(item: pytest.Item) -> int:
        try:
            name = item.path.relative_to(tests).as_posix()
        except ValueError:
            return len(SLOW_MODULES)
        return SLOW_MODULES.index(name) if name in SLOW_MODULES else len(SLOW_MODULES)

    items.sort(key=rank)  # stable: the order inside each rank is the collection's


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


@contextlib.contextmanager
def _one_worker_at_a_time(lock: Path) -> Iterator[None]:
    """Hold ``lock`` (a file beside the shared cache) against the other xdist workers: the first
    to come designs and caches, the others wait and then read the cache instead of designing
    the same sets at the same time."""
    with open(lock, "a", encoding="utf-8") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


@pytest.fixture(scope="session")
def default_design(cache_dir: Path):  # noqa: ANN201 - EnvelopeDesign
    """Both sets for the default parameters, full lifting (computed once per run, then from the
    cache)."""
    from refgov.quadrotor.design import design_envelope
    from refgov.quadrotor.parameters import QuadrotorParameters

    with _one_worker_at_a_time(cache_dir / "default-design.lock"):
        return design_envelope(QuadrotorParameters(), "full", cache=cache_dir)


#: The robust tilt-loop design of tests/quadrotor/test_tilt_design.py and
#: tests/campaign/test_compiled_tilt.py (each checks that it is its own SPEC).
TILT_SPEC = {"wind_max": (2.0, 2.0), "model_mismatch": "nonlinear", "inner_loop": "tilt",
             "rate_max_deg_s": 75.0, "speed_max_mps": 3.0}


@pytest.fixture(scope="session")
def shared_tilt_design(cache_dir: Path):  # noqa: ANN201 - EnvelopeDesign
    """The default vehicle's design for the tilt inner loop in 2 m/s of wind (TILT_SPEC), the
    rigid body's mismatch included: computed once per run (tens of seconds), then from the cache."""
    from refgov.quadrotor.design import design_envelope
    from refgov.quadrotor.disturbance import DisturbanceSpec
    from refgov.quadrotor.parameters import QuadrotorParameters

    with _one_worker_at_a_time(cache_dir / "tilt-design.lock"):
        return design_envelope(QuadrotorParameters(), disturbance=DisturbanceSpec(**TILT_SPEC),
                               cache=cache_dir)
