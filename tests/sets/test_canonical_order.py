"""The canonical row order of a set: by (step, constraint row), and no tie decided by round-off."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from refgov.quadrotor.closed_loop import design_system
from refgov.quadrotor.design import design_envelope, linear_constraint_rows
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.core.reproducible import matmul
from refgov.core.sets.admissible import content_digest
from refgov.core.sets.moas import maximal_admissible_set
from refgov.core.sets.redundancy import merged_bounds, unique_rows


def test_duplicated_directions_keep_the_first_row_at_the_smallest_bound() -> None:
    row = np.array([0.6, 0.8])
    other = np.array([1.0, 0.0])
    for lower_first in (True, False):
        bounds = [1.0, 1.0 + 1e-13] if lower_first else [1.0 + 1e-13, 1.0]
        H = np.vstack([other, row, row])
        h = np.array([2.0, *bounds])
        keep, merged = merged_bounds(H, h)
        # Bounds that agree to the tolerance: the first row stands for both, whichever is lower.
        np.testing.assert_array_equal(keep, [0, 1])
        np.testing.assert_array_equal(merged, [2.0, 1.0])
        np.testing.assert_array_equal(unique_rows(H, h), [0, 1])
    # Bounds that differ by more than the tolerance: the tighter row wins, wherever it is.
    H = np.vstack([row, other, row])
    keep, merged = merged_bounds(H, np.array([1.5, 2.0, 1.0]))
    np.testing.assert_array_equal(keep, [1, 2])
    np.testing.assert_array_equal(merged, [2.0, 1.0])


@pytest.fixture(scope="module")
def z1():
    params = QuadrotorParameters()
    A = design_system(params)
    H, h = linear_constraint_rows(params)
    return A, H, h, maximal_admissible_set(A, H, h)


def test_rows_are_sorted_by_their_provenance_and_are_what_it_says(z1) -> None:  # noqa: ANN001
    A, H, h, result = z1
    provenance = result.provenance
    assert provenance.shape == (result.rows, 2)
    keys = [tuple(p) for p in provenance]
    assert keys == sorted(keys) and len(set(keys)) == len(keys)
    assert provenance[:, 0].max() <= result.t_star + 1
    # Row r is row i of the constraints moved k steps ahead: H_i A^k, normalised, bound h_i.
    powers = [np.eye(A.shape[0])]
    for _ in range(int(provenance[:, 0].max())):
        powers.append(matmul(powers[-1], A))
    for (k, i), row, bound in zip(provenance, result.polyhedron.H, result.polyhedron.h):
        expected = matmul(H[i], powers[k])
        norm = np.linalg.norm(expected)
        np.testing.assert_allclose(row, expected / norm, rtol=0.0, atol=1e-12)
        assert bound == pytest.approx(h[i] / norm, rel=1e-12)


@pytest.mark.parametrize("seed", [0, 1])
def test_perturbations_of_1e_9_change_no_row_and_no_position(seed: int, z1) -> None:  # noqa: ANN001
    """Which rows the set keeps and where they stand are decided by combinatorics and by
    decisions with margins, not by last bits: inputs perturbed by up to 1e-9 (relative, each
    entry on its own) give the same rows in the same order, with values within 1e-7."""
    A, H, h, base = z1
    rng = np.random.default_rng(seed)
    A_p = A * (1.0 + 1e-9 * rng.uniform(-1.0, 1.0, A.shape))
    h_p = h * (1.0 + 1e-9 * rng.uniform(-1.0, 1.0, h.shape))
    perturbed = maximal_admissible_set(A_p, H, h_p)
    np.testing.assert_array_equal(perturbed.provenance, base.provenance)
    np.testing.assert_allclose(perturbed.polyhedron.H, base.polyhedron.H, rtol=0.0, atol=1e-7)


@pytest.mark.parametrize("field", ["m", "k_p"])
def test_perturbations_of_1e_9_keep_the_lifted_sets_rows_and_order(field: str, default_design) -> None:  # noqa: ANN001,E501
    """The same for the 44-dimensional O_inf,Z (the C export's rows) from a perturbed vehicle:
    every input moves by ~1e-9 through the lift, the discretisation and the thrust polynomials,
    and the set keeps the same rows in the same places (a different row or order would differ by
    far more than 1e-6 somewhere)."""
    base = default_design.Z
    params = QuadrotorParameters()
    params = replace(params, **{field: getattr(params, field) * (1.0 + 1e-9)})
    again = design_envelope(params, "full", cache=False).Z
    assert again.rows == base.rows
    np.testing.assert_allclose(again.H, base.H, rtol=0.0, atol=1e-6)
    np.testing.assert_allclose(again.h, base.h, rtol=1e-6, atol=1e-9)


def test_the_content_digest_sees_the_rows_to_1e_12_and_nothing_coarser() -> None:
    rng = np.random.default_rng(8)
    H = rng.normal(size=(6, 4))
    H /= np.linalg.norm(H, axis=1, keepdims=True)
    h = rng.uniform(0.5, 2.0, 6)
    exponents, refs, decay = np.eye(4, dtype=int), (3,), 0.98
    base = content_digest(H, h, exponents, refs, decay)
    assert content_digest(2.0 * H, 2.0 * h, exponents, refs, decay) == base  # scaling is no change
    changed = h.copy()
    changed[2] += 1e-9
    assert content_digest(H, changed, exponents, refs, decay) != base
    assert content_digest(H[::-1], h[::-1], exponents, refs, decay) != base  # the order counts
    assert content_digest(H, h, exponents, refs, 0.97) != base


#: The default design's content digests, as this code computed them on an AMD EPYC with
#: AVX-512 (OpenBLAS SkylakeX kernel) and identically under the Haswell and Sandybridge kernels,
#: one BLAS thread and NumPy's AVX-512 paths disabled. Not a number from elsewhere: a record,
#: so that another machine computing other rows (or another order) fails here, by name.
PINNED_DIGESTS = {
    "Z1": "559d6b02b4179a27598fc1437083fdf8788b2c14942782c99c6a3200d4ce4f14",
    ("Z", "full"): "beef8bf6ddf5720ddf9262ad42997817b032199bde61421d2e5213056d41af2c",
    ("Z", "minimal"): "294cdbdb20b86d7bb57551512887f8e45ff363c7ca41bb69b953f03d472ebdbd",
}


@pytest.mark.parametrize("lifting", ["full", "minimal"])
def test_the_default_design_has_the_same_content_on_every_machine(lifting: str, cache_dir) -> None:  # noqa: ANN001
    design = design_envelope(QuadrotorParameters(), lifting, cache=cache_dir)
    assert design.Z1.digest() == PINNED_DIGESTS["Z1"]
    assert design.Z.digest() == PINNED_DIGESTS[("Z", lifting)]
