"""The NumPy grouped step (what a first run steps with) gives the compiled step's bits.

No tolerance anywhere: kappa, the admissible flag and every reference component must be the
same floats, on recorded steps of governed flights (the start-up's included), on random cases
that bind, pass and fail, on a synthetic set, and on the edge inputs.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba")

from core_governed_systems import synthetic_governor  # noqa: E402

from refgov.core.governors import _grouped_numpy  # noqa: E402
from refgov.core.governors import polynomial  # noqa: E402
from refgov.core.governors._grouped_numpy import GroupedStepNumpy, first_crossing_rows  # noqa: E402
from refgov.core.governors._numba_kernels import first_crossing_row  # noqa: E402


def _both(governor, case, reals=None):  # noqa: ANN001, ANN202
    """The compiled and the NumPy step of one case: ``(kappa, admissible, v bytes)`` each."""
    ints, own_reals, work = governor._grouped
    reals = own_reals if reals is None else reals
    stats = np.zeros(2, dtype=np.int64)
    v_compiled, v_numpy = np.empty(case[1].size), np.empty(case[1].size)
    kappa, admissible = governor._kernel(ints, reals, work, *case, v_compiled, stats)
    numpy_kappa, numpy_admissible = GroupedStepNumpy(ints, own_reals)(
        ints, reals, work, *case, v_numpy, stats)
    return ((float(kappa), bool(admissible), v_compiled.tobytes()),
            (float(numpy_kappa), bool(numpy_admissible), v_numpy.tobytes()))


def _random_cases(governor, count: int, seed: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:  # noqa: ANN001
    """States near the origin, references pushed hard, every fifth state far out."""
    rng = np.random.default_rng(seed)
    nx, r = governor.state_index.size, governor.reference_index.size
    return [(rng.normal(0.0, 0.05 if k % 5 else 0.6, nx), rng.normal(0.0, 0.5, r),
             rng.normal(0.0, 3.0, r)) for k in range(count)]


def test_recorded_flight_steps_are_the_same_bits(default_design, monkeypatch) -> None:  # noqa: ANN001
    """Every step of governed paper-c and paper-b flights (the start-up's decay-1 calls too),
    recorded from the compiled step and replayed through the NumPy one."""
    from refgov.jobs.runs import run_scenario
    from refgov.quadrotor.config import ScenarioOverrides
    from refgov.quadrotor.parameters import QuadrotorParameters

    recorded = []
    setup = polynomial.PolynomialReferenceGovernor._setup_kernel

    def recording_setup(self) -> None:  # noqa: ANN001
        setup(self)
        compiled = self._kernel

        def step(ints, reals, work, x, v_prev, v_nom, v_out, stats):  # noqa: ANN001, ANN202
            answer = compiled(ints, reals, work, x, v_prev, v_nom, v_out, stats)
            recorded.append((self, reals.copy(), (x.copy(), v_prev.copy(), v_nom.copy()),
                             (float(answer[0]), bool(answer[1]), v_out.tobytes())))
            return answer

        self._kernel = step

    monkeypatch.setattr(polynomial.PolynomialReferenceGovernor, "_setup_kernel", recording_setup)
    params = QuadrotorParameters()
    for name in ("paper-c", "paper-b"):
        run_scenario(name, params, design=default_design, with_ungoverned=False,
                     overrides=ScenarioOverrides(duration=8.0))
    numpy_steps: dict[int, GroupedStepNumpy] = {}
    outcomes = set()
    mismatches = 0
    for governor, reals, case, compiled in recorded:
        step = numpy_steps.setdefault(id(governor), GroupedStepNumpy(*governor._grouped[:2]))
        v = np.empty(case[1].size)
        kappa, admissible = step(governor._grouped[0], reals, None, *case, v, np.zeros(2, np.int64))
        mismatches += (float(kappa), bool(admissible), v.tobytes()) != compiled
        outcomes.add((compiled[1], 0.0 < compiled[0] < 1.0))
    assert len(recorded) > 1500 and mismatches == 0
    assert {(True, True), (True, False)} <= outcomes  # governing steps and free ones


def test_random_cases_are_the_same_bits(default_design) -> None:  # noqa: ANN001
    """400 random cases on the quadrotor's rows (binding, free and inadmissible ones), also with
    the start-up's unit decay."""
    governor = default_design.reference_governor("exact", "numba")
    unit = governor._grouped[1].copy()
    unit[5:5 + governor.reference_index.size] = 1.0
    outcomes = set()
    for k, case in enumerate(_random_cases(governor, 400, seed=11)):
        compiled, numpy_answer = _both(governor, case, unit if k % 7 == 0 else None)
        assert compiled == numpy_answer
        outcomes.add((compiled[1], 0.0 < compiled[0] < 1.0))
    assert {(True, True), (False, False)} <= outcomes


def test_a_synthetic_set_is_the_same_bits() -> None:
    """400 random rows over the 44 monomials of n = 8, two references: other groups and widths."""
    governor, z0 = synthetic_governor("exact", "numba")
    rng = np.random.default_rng(2)
    binding = 0
    for _ in range(200):
        x = z0[governor.state_index] + 0.02 * rng.normal(size=governor.state_index.size)
        case = (x, z0[governor.reference_index] / 0.98, rng.normal(0.0, 2.0, 2))
        compiled, numpy_answer = _both(governor, case)
        assert compiled == numpy_answer
        binding += 0.0 < compiled[0] < 1.0
    assert binding > 20


def test_edge_inputs_are_the_same_bits(default_design) -> None:  # noqa: ANN001
    """Non-finite states and references (the fallback), a missing reference (NaN), a reference
    that does not move, and states so large that the lifted point overflows."""
    governor = default_design.reference_governor("exact", "numba")
    zeros, v = np.zeros(6), np.array([0.4, -0.2])
    cases = [(np.full(6, np.nan), v, v), (zeros, np.array([np.inf, 0.0]), v),
             (zeros, v, np.array([np.nan, 1.0])), (zeros, v, governor.decay * v),
             (zeros, np.zeros(2), np.zeros(2)), (np.full(6, 1e200), v, v + 1.0),
             (zeros, np.full(2, 1e300), np.full(2, -1e300))]
    for case in cases:
        compiled, numpy_answer = _both(governor, case)
        assert compiled == numpy_answer, case


def test_the_dense_path_is_the_same_bits(default_design, monkeypatch) -> None:  # noqa: ANN001
    """Where SciPy's product would fuse multiply-adds, the blocked cumulative sums are used: the
    same bits too."""
    governor = default_design.reference_governor("exact", "numba")
    ints, reals, work = governor._grouped
    sparse, dense = GroupedStepNumpy(ints, reals), GroupedStepNumpy(ints, reals)
    dense._sparse_sums_in_order = False
    rng = np.random.default_rng(0)
    for case in _random_cases(governor, 80, seed=4):
        lifted = rng.normal(size=governor.basis.size)
        assert dense._row_values(lifted).tobytes() == sparse._row_values(lifted).tobytes()
        compiled, _ = _both(governor, case)
        v = np.empty(2)
        kappa, admissible = dense(ints, reals, work, *case, v, np.zeros(2, np.int64))
        assert (float(kappa), bool(admissible), v.tobytes()) == compiled


def test_the_fused_multiply_add_probe_tells_the_two_sums_apart() -> None:
    """The probe's two sums differ by exactly 2^-60: rounded (what the kernel computes) and fused."""
    a = 1.0 + 2.0 ** -30
    assert -(1.0 + 2.0 ** -29) + a * a == 0.0  # each product rounded
    fused = float(np.longdouble(-(1.0 + 2.0 ** -29)) + np.longdouble(a) * np.longdouble(a))
    if np.finfo(np.longdouble).nmant >= 60:  # x87 extended: the exact value, as a fused add
        assert fused == 2.0 ** -60
    assert _grouped_numpy._matvec_is_sequential()  # SciPy's wheel here sums as the kernel does


def test_the_root_formula_is_the_kernels() -> None:
    """Every branch of the root formula against the compiled scalar one, bit for bit."""
    rng = np.random.default_rng(6)
    a = -np.abs(rng.normal(size=2000)) * rng.choice([0.0, 1e-12, 1.0], size=2000)
    b = rng.normal(size=2000) * rng.choice([0.0, 1.0], size=2000)
    c = rng.normal(size=2000) * rng.choice([0.0, 1.0, 1e-9], size=2000)
    expected = np.array([first_crossing_row(*abc) for abc in zip(a, b, c)])
    assert first_crossing_rows(a, b, c).tobytes() == expected.tobytes()
    assert np.isfinite(expected).sum() > 200 and np.isinf(expected).sum() > 200


def test_bisection_tables_are_refused(default_design) -> None:  # noqa: ANN001
    governor = default_design.reference_governor("bisection", "numba")
    with pytest.raises(ValueError, match="bisection"):
        GroupedStepNumpy(*governor._grouped[:2])
