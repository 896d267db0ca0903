"""One design, one program: the same sets and the same C bytes under every BLAS environment.

``refgov export c`` runs in fresh subprocesses under the environments the suite can produce on
this machine: OpenBLAS's default kernel, the kernels ``OPENBLAS_CORETYPE`` selects among those
the CPU can run (Haswell needs AVX2, Sandybridge AVX, Prescott only SSE3), one and two BLAS
threads, and NumPy's own SIMD loops switched down (``NPY_DISABLE_CPU_FEATURES``). Each
subprocess designs from scratch (a private cache) and exports both liftings in both precisions.
Environments that load the same BLAS kernel with the same threads and leave NumPy the same SIMD
features as an earlier one run the same code and are run once (:func:`distinct_environments`).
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

#: What each environment probe prints: the BLAS pools (library, kernel, threads) and the SIMD
#: features NumPy's loops use -- all that decides which code the export's arithmetic runs.
_PROBE = r"""
import json
import numpy as np
try:
    from numpy._core._multiarray_umath import __cpu_features__ as features
except ImportError:
    from numpy.core._multiarray_umath import __cpu_features__ as features
import threadpoolctl
pools = sorted((i.get("internal_api"), i.get("architecture"), i.get("num_threads"))
               for i in threadpoolctl.threadpool_info() if i.get("user_api") == "blas")
print(json.dumps({"blas": pools, "simd": sorted(k for k, v in features.items() if v)}))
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
            envs["NumPy baseline SIMD"] = {"NPY_DISABLE_CPU_FEATURES": _numpy_targets(2)}
        if "avx512f" in flags and "avx512dq" in flags:
            envs["SkylakeX"] = {"OPENBLAS_CORETYPE": "SkylakeX"}
            envs["NumPy without AVX-512"] = {"NPY_DISABLE_CPU_FEATURES": _numpy_targets(3)}
    return envs


def _numpy_targets(level: int) -> str:
    """NumPy's dispatched x86 targets above the x86-64 ``level`` (2: AVX2 and up, 3: AVX-512),
    the names ``NPY_DISABLE_CPU_FEATURES`` takes: NumPy 2.4 groups them by level (X86_V3,
    X86_V4, AVX512_ICL, ...) and ignores, with a warning, the older names (AVX2, AVX512F)."""
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__ as dispatch
    except ImportError:  # NumPy 1.x
        from numpy.core._multiarray_umath import __cpu_dispatch__ as dispatch
    if "X86_V4" in dispatch:
        above = {2: ("X86_V3",), 3: ()}[level] + ("X86_V4", "AVX512_ICL", "AVX512_SPR")
    else:
        above = {2: ("AVX2", "FMA3"), 3: ()}[level] + ("AVX512F", "AVX512_SKX", "AVX512_ICL", "AVX512_SPR")
    return " ".join(name for name in above if name in dispatch)


def _clean_env(variables: dict[str, str]) -> dict[str, str]:
    env = {key: value for key, value in os.environ.items()
           if key not in ("OPENBLAS_CORETYPE", "OPENBLAS_NUM_THREADS", "NPY_DISABLE_CPU_FEATURES")}
    env.update(variables)
    return env


def distinct_environments(envs: dict[str, dict[str, str]]) -> tuple[dict[str, dict[str, str]],
                                                                    dict[str, str]]:
    """``envs`` less those that run the same code as an earlier one (the same BLAS kernel and
    threads, the same NumPy SIMD features, by :data:`_PROBE`), and which name each dropped one
    duplicates: on a 2-core AVX-512 machine "2 threads" and "SkylakeX" are the default."""
    pytest.importorskip("threadpoolctl")

    def probe(item: tuple[str, dict[str, str]]) -> tuple[str, str]:
        proc = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True,
                              env=_clean_env(item[1]), timeout=120)
        assert proc.returncode == 0, f"{item[0]}: {proc.stderr[-2000:]}"
        return item[0], proc.stdout.strip().splitlines()[-1]

    with ThreadPoolExecutor(max_workers=2) as pool:
        probes = dict(pool.map(probe, envs.items()))
    first: dict[str, str] = {}
    kept, same = {}, {}
    for name, variables in envs.items():
        if probes[name] in first:
            same[name] = first[probes[name]]
        else:
            first[probes[name]] = name
            kept[name] = variables
    return kept, same


@pytest.fixture(scope="module")
def distinct() -> tuple[dict[str, dict[str, str]], dict[str, str]]:
    """:func:`distinct_environments` of this machine's :func:`blas_environments` (probed once)."""
    return distinct_environments(blas_environments())


def test_only_environments_that_run_the_same_code_are_merged(distinct) -> None:  # noqa: ANN001
    """One and two BLAS threads are never merged with each other, nor is the SSE3 kernel with
    the default on a CPU with AVX, nor NumPy with fewer SIMD targets (its variable names targets
    it dispatches); every environment is either run or named as a twin of an earlier one that
    is run."""
    envs = blas_environments()
    kept, same = distinct
    assert set(kept) | set(same) == set(envs) and not set(kept) & set(same) and "default" in kept
    assert same.get("1 thread", "1 thread") != same.get("2 threads", "2 threads")
    if "Sandybridge" in envs:
        assert "Prescott" in kept
    for name in ("NumPy baseline SIMD", "NumPy without AVX-512"):  # NumPy really switched down
        assert name not in same, (name, envs[name])
    for dropped, twin in same.items():
        assert twin in kept and list(envs).index(twin) < list(envs).index(dropped)


def _export_under(name: str, variables: dict[str, str], work: Path,
                  extra: list[str]) -> tuple[str, dict]:
    env = _clean_env(variables)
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
def test_the_export_is_the_same_bytes_under_every_blas_environment(tmp_path: Path, distinct) -> None:  # noqa: ANN001
    envs, _ = distinct  # each environment that runs other code, once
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
