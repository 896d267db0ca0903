"""refgov.core.reproducible: the fixed-order arithmetic of the set design computes what NumPy does."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from refgov.base.errors import ConfigError
from refgov.core.reproducible import bound_up, exp, expm, matmul, row_norms, solve, vector_norm


@pytest.mark.parametrize("shape", [((7, 5), (5, 3)), ((3, 5), (5, 9)), ((5,), (5, 4)),
                                   ((4, 5), (5,)), ((6,), (6,))])
def test_matmul_is_the_product(shape: tuple) -> None:
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=shape[0]), rng.normal(size=shape[1])
    got = matmul(a, b)
    assert got.shape == np.shape(a @ b)
    np.testing.assert_allclose(got, a @ b, rtol=1e-13, atol=1e-14)


def test_an_entry_does_not_depend_on_the_other_rows_or_on_the_vector_form() -> None:
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(40, 17)), rng.normal(size=(17, 9))
    full = matmul(a, b)
    np.testing.assert_array_equal(matmul(a[5:6], b), full[5:6])         # one row
    np.testing.assert_array_equal(matmul(a, b[:, 2]), full[:, 2])       # one column, as a vector
    np.testing.assert_array_equal(matmul(a[::-1], b)[::-1], full)       # rows reordered
    np.testing.assert_array_equal(matmul(a[3], b[:, 4]), full[3, 4])    # one entry


def test_matmul_refuses_shapes_that_do_not_align() -> None:
    with pytest.raises(ConfigError, match="do not align"):
        matmul(np.ones((2, 3)), np.ones((2, 3)))
    with pytest.raises(ConfigError, match="1-D or 2-D"):
        matmul(np.ones((2, 2, 2)), np.ones(2))


def test_row_norms() -> None:
    rng = np.random.default_rng(2)
    a = rng.normal(size=(11, 13))
    np.testing.assert_allclose(row_norms(a), np.linalg.norm(a, axis=1), rtol=1e-15, atol=0.0)
    assert vector_norm([3.0, 4.0]) == 5.0


@pytest.mark.parametrize("scale", [1e-3, 0.4, 3.0, 40.0])
def test_expm_matches_scipy(scale: float) -> None:
    rng = np.random.default_rng(3)
    for n in (1, 3, 8):
        a = rng.normal(size=(n, n)) * scale / math.sqrt(n)
        expected = scipy.linalg.expm(a)
        np.testing.assert_allclose(expm(a), expected, rtol=1e-11,
                                   atol=1e-13 * float(np.max(np.abs(expected))))


def test_expm_closed_forms() -> None:
    d = np.array([-3.0, 0.5, 2.0])
    np.testing.assert_allclose(expm(np.diag(d)), np.diag(np.exp(d)), rtol=1e-14, atol=0.0)
    # A nilpotent matrix: e^N = I + N + N^2 / 2 exactly.
    N = np.array([[0.0, 2.0, 1.0], [0.0, 0.0, 3.0], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(expm(N), np.eye(3) + N + N @ N / 2.0, rtol=1e-15, atol=1e-15)
    # A rotation generator: e^(t J) = [[cos t, -sin t], [sin t, cos t]].
    t = 2.5
    rotation = expm(np.array([[0.0, -t], [t, 0.0]]))
    np.testing.assert_allclose(rotation, [[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]],
                               rtol=0.0, atol=1e-14)
    assert exp(-0.0098) == pytest.approx(math.exp(-0.0098), rel=1e-15)


def test_expm_refuses_bad_matrices() -> None:
    with pytest.raises(ConfigError, match="square"):
        expm(np.ones((2, 3)))
    with pytest.raises(ConfigError, match="non-finite"):
        expm(np.array([[np.nan]]))


def test_solve() -> None:
    rng = np.random.default_rng(4)
    a = rng.normal(size=(6, 6))
    b = rng.normal(size=(6, 2))
    np.testing.assert_allclose(solve(a, b), np.linalg.solve(a, b), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(solve(a, b[:, 0]), np.linalg.solve(a, b[:, 0]), rtol=1e-12,
                               atol=1e-12)
    # A zero leading entry needs the pivot search.
    swap = np.array([[0.0, 1.0], [1.0, 0.0]])
    np.testing.assert_array_equal(solve(swap, [2.0, 3.0]), [3.0, 2.0])
    with pytest.raises(ConfigError, match="singular"):
        solve(np.ones((2, 2)), [1.0, 1.0])


def test_bound_up_is_a_bound_on_a_coarse_grid() -> None:
    rng = np.random.default_rng(5)
    values = np.concatenate([10.0 ** rng.uniform(-20, 6, 500), -(10.0 ** rng.uniform(-6, 3, 100))])
    up = bound_up(values)
    assert np.all(up >= values)
    assert np.all(up - values <= 1e-8 * np.abs(values))
    # A result is on the grid: rounding it again moves it by one grid step at most.
    again = bound_up(up)
    assert np.all((again - up) <= 8e-9 * np.abs(up))
    assert bound_up(0.0) == 0.0
    with pytest.raises(ConfigError, match="finite"):
        bound_up(np.inf)


def test_bound_up_gives_one_value_to_round_off_neighbours() -> None:
    """Two machines' values a few units of the last place apart round to one bound unless a grid
    point lies between them: over 10,000 random bounds, nearly always."""
    rng = np.random.default_rng(6)
    x = 10.0 ** rng.uniform(-6, 4, 10_000)
    neighbour = x * (1.0 + 4.0 * np.finfo(float).eps * rng.uniform(-1, 1, x.size))
    same = bound_up(x) == bound_up(neighbour)
    assert np.mean(same) >= 0.9999


def test_the_compiled_product_gives_numpys_bits_on_every_inner_length(monkeypatch) -> None:  # noqa: ANN001
    """The numba kernel against the NumPy loop it replaces, bit for bit: every inner length it
    takes (below 8, the eight running sums, the tail), and in a fresh process (from numba's
    cache, which once held a recursive version that crashed on loading)."""
    pytest.importorskip("numba")
    from refgov.core import reproducible
    from refgov.core._reproducible_kernels import pairwise_matmul

    rng = np.random.default_rng(7)
    for n in range(1, 129):
        a = rng.normal(size=(9, n)) * rng.choice([1e-6, 1.0, 1e6], size=(9, n))
        b = rng.normal(size=(n, 11))
        a[0, 0], b[0, 0] = -0.0, 0.0
        compiled = pairwise_matmul(np.ascontiguousarray(a), np.ascontiguousarray(b))
        monkeypatch.setattr(reproducible, "_KERNEL", [None])
        plain = matmul(a, b)
        monkeypatch.setattr(reproducible, "_KERNEL", [pairwise_matmul])
        np.testing.assert_array_equal(compiled, plain)
        np.testing.assert_array_equal(matmul(a, b), plain)
        assert np.max(np.abs(plain - a @ b)) <= 1e-9 * np.max(np.abs(a)) * np.max(np.abs(b)) * n
    import subprocess
    import sys

    code = ("import numpy as np; from refgov.core import reproducible; from refgov.core.reproducible import matmul; "
            "reproducible._FLOPS[0] = reproducible._COMPILED_AFTER_FLOPS; "  # the kernel, not NumPy's loop
            "a = np.arange(64.0).reshape(8, 8); print(repr(float(matmul(a, a)[3, 5])), "
            "bool(reproducible._KERNEL[0].signatures))")
    for _ in range(2):  # the first may compile and cache, the second loads
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    value, loaded = out.stdout.split()
    assert float(value) == float(np.arange(64.0).reshape(8, 8)[3] @ np.arange(64.0).reshape(8, 8)[:, 5])
    assert loaded == "True"  # the kernel ran (loaded from numba's cache)


def test_a_small_workload_does_not_load_the_compiled_product(monkeypatch) -> None:  # noqa: ANN001
    """A command on cached sets (a few hundred small products) stays on NumPy's loop, the same
    bits, and never pays the kernel's load (or compile); past the threshold the kernel runs."""
    pytest.importorskip("numba")
    from refgov.core import reproducible

    class Kernel:  # a dispatcher not yet compiled in this process
        signatures: list = []
        calls = 0

        def __call__(self, a, b):  # noqa: ANN001, ANN204
            Kernel.calls += 1
            return np.asarray(a) @ np.asarray(b)

    monkeypatch.setattr(reproducible, "_KERNEL", [Kernel()])
    monkeypatch.setattr(reproducible, "_FLOPS", [0.0])
    a = np.arange(100.0).reshape(10, 10)
    for _ in range(300):  # 300 products of 10 x 10: 3e5 multiply-adds
        matmul(a, a)
    assert Kernel.calls == 0 and reproducible._FLOPS[0] == 300 * 1000
    reproducible._FLOPS[0] = reproducible._COMPILED_AFTER_FLOPS
    matmul(a, a)
    assert Kernel.calls == 1
