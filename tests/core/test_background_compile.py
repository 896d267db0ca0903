"""A first run on a fresh numba cache steps in NumPy while a child compiles the exact step."""

from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys
import textwrap

import numpy as np
import pytest

pytest.importorskip("numba")

from core_governed_systems import synthetic_governor  # noqa: E402

from refgov.core.governors import _background_compile as background  # noqa: E402
from refgov.core.governors import _numba_kernels as kernels  # noqa: E402
from refgov.core.governors._grouped_numpy import GroupedStepNumpy  # noqa: E402

#: Run on an empty NUMBA_CACHE_DIR: two governors, steps before and after the child is done.
_FRESH = textwrap.dedent(r"""
    import json
    import numpy as np
    from refgov.core.governors import PolynomialReferenceGovernor
    from refgov.core.governors import _background_compile as background, _numba_kernels as kernels
    from refgov.core.monomials import monomial_basis

    rng = np.random.default_rng(0)
    basis = monomial_basis(8, 2)
    rows = rng.normal(size=(400, basis.size))
    z0 = 0.1 * rng.normal(size=8)
    bounds = rows @ basis.lift(z0) + rng.uniform(0.05, 1.0, size=400)
    governors = [PolynomialReferenceGovernor(rows, bounds, basis, [3, 7], 0.98, backend="numba")
                 for _ in range(2)]
    wrapped = [isinstance(g._kernel, background.StepWhileCompiling) for g in governors]
    cases = [(z0[[0, 1, 2, 4, 5, 6]] + 0.02 * rng.normal(size=6), z0[[3, 7]] / 0.98,
              rng.normal(0.0, 2.0, 2)) for _ in range(60)]

    def answers(governor):
        return [(v.tobytes().hex(), float(k), bool(a)) for v, k, a in
                (governor.step_trusted(*case) for case in cases)]

    before = answers(governors[0])
    returncode = background._CHILD.wait(timeout=600)
    after = answers(governors[0])
    print(json.dumps({"wrapped": wrapped, "returncode": returncode, "same": before == after,
                      "binding": sum(0.0 < k < 1.0 for _, k, _ in before),
                      "switched": governors[0]._kernel is kernels.grouped_step_exact,
                      "other_still_wrapped": isinstance(governors[1]._kernel,
                                                        background.StepWhileCompiling)}))
""")


def test_a_fresh_cache_steps_in_numpy_then_in_the_compiled_step(tmp_path) -> None:  # noqa: ANN001
    """On an empty numba cache: both governors step in NumPy, one child compiles (the line is
    said once), the cache then holds the step, and the governor that steps next switches to the
    compiled step with the same answers, bit for bit."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    env.pop(background.FOREGROUND_VARIABLE, None)
    proc = subprocess.run([sys.executable, "-c", _FRESH], capture_output=True, text=True,
                          env=env, timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result == {"wrapped": [True, True], "returncode": 0, "same": True,
                      "binding": result["binding"], "switched": True,
                      "other_still_wrapped": True}
    assert result["binding"] > 5
    lines = [line for line in proc.stderr.splitlines() if line.startswith("refgov:")]
    assert lines == ["refgov: numba compiles the governor's step in the background (first run "
                     "only); until then it steps in NumPy: the same answers, slower steps"]
    assert list((tmp_path / "numba").glob("**/_numba_kernels.grouped_step_exact-*.nbi"))


def _wrapped(argv: list[str]):  # noqa: ANN202
    governor, z0 = synthetic_governor("exact", "numba")
    wrapper = background.StepWhileCompiling(
        governor, GroupedStepNumpy(*governor._grouped[:2]), subprocess.Popen(argv))
    governor._kernel = wrapper
    wrapper._child.wait(timeout=60)
    return governor, wrapper, z0


def test_a_successful_child_switches_the_governor_to_the_compiled_step() -> None:
    governor, wrapper, z0 = _wrapped([sys.executable, "-c", "pass"])
    assert wrapper.compiling  # not yet asked
    governor.step_trusted(z0[governor.state_index], z0[governor.reference_index], np.ones(2))
    assert governor._kernel is kernels.grouped_step_exact and not wrapper.compiling
    assert governor.steps_in_numpy == 0  # the call that switched stepped compiled


def test_a_failed_child_keeps_the_numpy_step() -> None:
    """The same answers, only slower: the wrapper stays and stops asking."""
    governor, wrapper, z0 = _wrapped([sys.executable, "-c", "raise SystemExit(3)"])
    case = (z0[governor.state_index], z0[governor.reference_index], np.ones(2))
    v, kappa, admissible = governor.step_trusted(*case)
    assert governor._kernel is wrapper and not wrapper.compiling
    governor.step_trusted(*case)
    assert governor.steps_in_numpy == 2
    v_compiled = np.empty(2)
    compiled = kernels.grouped_step_exact(*governor._grouped, *case, v_compiled,
                                          np.zeros(2, np.int64))
    assert (kappa, admissible) == compiled and v.tobytes() == v_compiled.tobytes()


def test_a_child_that_could_not_cache_the_step_keeps_the_numpy_step(monkeypatch) -> None:  # noqa: ANN001
    """A child that exits 0 without a cache entry (a cache folder it could not write): switching
    would compile in this process, in the middle of a flight; the NumPy step stays."""
    governor, wrapper, z0 = _wrapped([sys.executable, "-c", "pass"])
    monkeypatch.setattr(background, "numba_cache_is_cold", lambda *dispatchers: True)
    governor.step_trusted(z0[governor.state_index], z0[governor.reference_index], np.ones(2))
    assert governor._kernel is wrapper and not wrapper.compiling


def test_a_pickled_governor_takes_the_compiled_step() -> None:
    """Another process (a campaign's worker) loads or compiles the kernel itself."""
    governor, wrapper, _ = _wrapped([sys.executable, "-c", "pass"])
    assert pickle.loads(pickle.dumps(wrapper)) is kernels.grouped_step_exact


def test_the_child_starts_no_child_of_its_own(monkeypatch) -> None:  # noqa: ANN001
    monkeypatch.setattr(background, "_CHILD", None)
    monkeypatch.setenv(background.FOREGROUND_VARIABLE, "1")
    assert background.compile_in_background() is None and background._CHILD is None


class _StillCompiling:
    """A child that never finishes (for a flight stepped in NumPy throughout)."""

    returncode = None

    def poll(self) -> None:
        return None


def test_a_flight_stepped_in_numpy_says_so_and_flies_the_same(default_design, monkeypatch) -> None:  # noqa: ANN001
    """``run_scenario``'s summary counts the flight's NumPy steps (``rg_steps_in_numpy``, one per
    call of the NumPy step after the governor was built), and the flight is the compiled one's bit
    for bit; a warm run has no such key."""
    from refgov.base import extras
    from refgov.core.governors import _grouped_numpy
    from refgov.jobs.runs import run_scenario
    from refgov.quadrotor.parameters import QuadrotorParameters

    params = QuadrotorParameters()
    warm = run_scenario("paper-c", params, design=default_design, with_ungoverned=False)
    assert "rg_steps_in_numpy" not in warm.summary

    calls = []
    numpy_call = _grouped_numpy.GroupedStepNumpy.__call__
    monkeypatch.setattr(_grouped_numpy.GroupedStepNumpy, "__call__",
                        lambda self, *args: calls.append(1) or numpy_call(self, *args))
    monkeypatch.setattr(extras, "numba_cache_is_cold", lambda *dispatchers: True)
    monkeypatch.setattr(background, "compile_in_background", lambda: _StillCompiling())
    built = []
    real_init = background.StepWhileCompiling.__init__

    def init(self, *args) -> None:  # noqa: ANN001
        real_init(self, *args)
        built.append(self)

    monkeypatch.setattr(background.StepWhileCompiling, "__init__", init)
    cold = run_scenario("paper-c", params, design=default_design, with_ungoverned=False)
    assert len(built) == 1
    flight_calls = len(calls) - 1  # the governor's construction steps once, before the flight
    assert flight_calls >= cold.result.samples - 1
    assert cold.summary["rg_steps_in_numpy"] == flight_calls
    assert cold.result.v.tobytes() == warm.result.v.tobytes()
    assert cold.result.kappa.tobytes() == warm.result.kappa.tobytes()
