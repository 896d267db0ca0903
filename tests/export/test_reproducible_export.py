"""One design, one program: the same sets and the same C bytes under every BLAS environment.

``refgov export c`` runs in fresh subprocesses under the environments the suite can produce on
this machine: OpenBLAS's default kernel, the kernels ``OPENBLAS_CORETYPE`` selects among those
the CPU can run (Haswell needs AVX2, Sandybridge AVX, Prescott only SSE3), one and two BLAS
threads, and NumPy's own SIMD loops switched down (``NPY_DISABLE_CPU_FEATURES``). Each
subprocess designs from scratch (a private cache) and exports both liftings in both precisions.
The header, the source and the manifest's set digest must be the same bytes everywhere; and so
that the comparison means something, the environments must give *different* bits for a plain
BLAS product (else they all ran one kernel and proved nothing).
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from refgov.export.c import HEADER_NAME, MANIFEST_NAME, SOURCE_NAME

#: What each subprocess runs: the command line's export, in process (one design per lifting),
#: then a BLAS product's digest and the kernel OpenBLAS reports.
_DRIVER = r"""
import hashlib, json, sys
from pathlib import Path
import numpy as np
from refgov.cli import main

out = Path(sys.argv[1])
extra = sys.argv[2:]
for lifting in ("full", "minimal"):
    for precision in ("float32", "float64"):
        status = main(["export", "c", "--out", str(out / f"{lifting}-{precision}"),
                       "--lifting", lifting, "--precision", precision, *extra])
        if status != 0:
            sys.exit(f"export {lifting} {precision} exited {status}")
rng = np.random.default_rng(0)
a = rng.normal(size=(96, 96))
try:
    import threadpoolctl
    kernel = [(i.get("internal_api"), i.get("architecture"), i.get("num_threads"))
              for i in threadpoolctl.threadpool_info()]
except ImportError:
    kernel = None
print(json.dumps({"blas": hashlib.sha256((a @ a).tobytes()).hexdigest(), "kernel": kernel}))
"""

_VARIANTS = [f"{lifting}-{precision}" for lifting in ("full", "minimal")
             for precision in ("float32", "float64")]


def _cpu_flags() -> set[str]:
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return set()
    for line in text.splitlines():
        if line.startswith("flags"):
            return set(line.split(":", 1)[1].split())
    return set()


def blas_environments() -> dict[str, dict[str, str]]:
    """The BLAS settings this machine can run (name -> variables to set)."""
    envs: dict[str, dict[str, str]] = {
        "default": {},
        "1 thread": {"OPENBLAS_NUM_THREADS": "1"},
        "2 threads": {"OPENBLAS_NUM_THREADS": "2"},
    }
    if platform.machine() in ("x86_64", "AMD64"):
        flags = _cpu_flags()
        envs["Prescott"] = {"OPENBLAS_CORETYPE": "Prescott"}
        if "avx" in flags:
            envs["Sandybridge"] = {"OPENBLAS_CORETYPE": "Sandybridge"}
        if "avx2" in flags and "fma" in flags:
            envs["Haswell"] = {"OPENBLAS_CORETYPE": "Haswell"}
            envs["NumPy baseline SIMD"] = {"NPY_DISABLE_CPU_FEATURES": "AVX2 FMA3"}
        if "avx512f" in flags and "avx512dq" in flags:
            envs["SkylakeX"] = {"OPENBLAS_CORETYPE": "SkylakeX"}
            envs["NumPy without AVX-512"] = {"NPY_DISABLE_CPU_FEATURES": "AVX512F AVX512_SKX"}
    return envs


def _export_under(name: str, variables: dict[str, str], work: Path,
                  extra: list[str]) -> tuple[str, dict]:
    env = {key: value for key, value in os.environ.items()
           if key not in ("OPENBLAS_CORETYPE", "OPENBLAS_NUM_THREADS", "NPY_DISABLE_CPU_FEATURES")}
    env.update(variables)
    folder = work / name.replace(" ", "-")
    env["REFGOV_CACHE_DIR"] = str(folder / "cache")  # designed from scratch
    proc = subprocess.run([sys.executable, "-c", _DRIVER, str(folder / "out"), *extra],
                          capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, f"{name}: {proc.stderr[-2000:]}"
    return name, json.loads(proc.stdout.strip().splitlines()[-1])


def _outputs(folder: Path) -> dict[str, tuple[bytes, bytes, str]]:
    out = {}
    for variant in _VARIANTS:
        d = folder / "out" / variant
        manifest = json.loads((d / MANIFEST_NAME).read_text())
        out[variant] = ((d / HEADER_NAME).read_bytes(), (d / SOURCE_NAME).read_bytes(),
                        manifest["set_digest"])
    return out


def _run_all(envs: dict[str, dict[str, str]], work: Path, extra: list[str]) -> dict[str, dict]:
    with ThreadPoolExecutor(max_workers=2) as pool:  # two cores
        reports = dict(pool.map(lambda item: _export_under(*item, work, extra), envs.items()))
    return reports


def _assert_identical(envs: dict[str, dict[str, str]], work: Path, reports: dict[str, dict]) -> None:
    reference = _outputs(work / "default")
    for name in envs:
        got = _outputs(work / name.replace(" ", "-"))
        for variant in _VARIANTS:
            header, source, digest = got[variant]
            assert digest == reference[variant][2], f"{name}, {variant}: another set"
            assert header == reference[variant][0], f"{name}, {variant}: another header"
            assert source == reference[variant][1], f"{name}, {variant}: another source"
    if platform.machine() in ("x86_64", "AMD64"):
        # The environments really ran different kernels: a plain product's bits differ.
        assert len({r["blas"] for r in reports.values()}) >= 2, reports


@pytest.mark.slow
def test_the_export_is_the_same_bytes_under_every_blas_environment(tmp_path: Path) -> None:
    envs = blas_environments()
    reports = _run_all(envs, tmp_path, [])
    _assert_identical(envs, tmp_path, reports)


@pytest.mark.slow
def test_a_robust_export_is_the_same_bytes_under_two_kernels(tmp_path: Path) -> None:
    """The robust sets too (reach sums, tube, derivative bounds), between the two kernels that
    differ most: the default and the SSE3 baseline (x86) or one and two threads."""
    config = tmp_path / "wind.toml"
    config.write_text("[disturbance]\nwind_max = [2.0, 2.0]\n")
    everything = blas_environments()
    names = ["default", "Prescott" if "Prescott" in everything else "1 thread"]
    envs = {name: everything[name] for name in names}
    reports = _run_all(envs, tmp_path, ["--config", str(config)])
    _assert_identical(envs, tmp_path, reports)
