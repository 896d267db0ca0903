"""The quadrotor's two sets: invariance by LP, the constraint rows, the box, and the cache."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import refgov.quadrotor.design as design_module
from refgov.core.lifting import monomial_basis
from refgov.quadrotor.design import (
    design_envelope,
    linear_constraint_rows,
)
from refgov.quadrotor.closed_loop import design_system
from refgov.quadrotor.model import plant_state
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import rotor_thrusts
from refgov.core.sets.lp import maximise, maximise_each

PARAMS = QuadrotorParameters()
#: Invariance slack on unit-norm rows: the MOAS drops rows implied to within REDUNDANCY_TOL.
INVARIANCE_ATOL = 1e-7


def _invariance_excess(H: np.ndarray, h: np.ndarray, A: np.ndarray) -> float:
    """max_i (max over the set of H_i A x) - h_i, by one LP per row.

    The rows are solved in sequence on one warm-started model; a row whose excess there passes
    the tolerance is solved again from a cold start, so that the answer is the set's, not the
    warm start's round-off (seen at 1.6e-7 on one row, 9e-16 when solved afresh).
    """
    C = H @ A
    excess = np.array([r.value for r in maximise_each(C, H, h)]) - h
    for i in np.flatnonzero(excess > INVARIANCE_ATOL):
        excess[i] = maximise(C[i], H, h).value - h[i]
    return float(excess.max())


@pytest.mark.slow
@pytest.mark.parametrize("which", ["Z1", "Z"])
def test_sets_are_invariant_by_lp(default_design, which: str) -> None:  # noqa: ANN001
    s = getattr(default_design, which)
    assert _invariance_excess(s.H, s.h, s.dynamics) <= INVARIANCE_ATOL
    assert np.all(s.h > 0)  # the origin (hover, v = 0) is in the interior


def test_Z1_points_meet_the_linear_constraints(default_design) -> None:  # noqa: ANN001
    """Random points of O_inf,Z1 (by rejection in its box) stay inside the rows for 300 steps."""
    Z1 = default_design.Z1
    H_c, h_c = linear_constraint_rows(PARAMS)
    lo, hi = default_design.box_lower[:8], default_design.box_upper[:8]
    rng = np.random.default_rng(1)
    pts = rng.uniform(lo, hi, size=(200_000, 8))
    inside = pts[np.all(pts @ Z1.H.T <= Z1.h, axis=1)][:200]
    assert len(inside) >= 20
    A = design_system(PARAMS)
    z = inside
    for _ in range(300):
        assert np.all(z @ H_c.T <= h_c + 1e-9)
        z = z @ A.T


def test_Z_rows_are_the_rotor_thrust_limits(default_design) -> None:  # noqa: ANN001
    """On lifted real states, the thrust rows hold exactly when 0 <= T_i <= T_max (Eq. 34)."""
    from refgov.core.lifting import polynomial_constraint_rows
    from refgov.quadrotor.thrust import rotor_thrust_polynomials

    basis = monomial_basis(8, 2)
    C, E = rotor_thrust_polynomials(PARAMS)
    H_T, h_T = polynomial_constraint_rows(C, E, 0.0, PARAMS.T_max, basis)
    rng = np.random.default_rng(2)
    z = rng.normal(scale=[3, 0.4, 5, 3, 3, 0.4, 5, 3], size=(5000, 8))
    s, v = plant_state(z)
    T = rotor_thrusts(PARAMS, s, v)
    slack = basis.lift(z) @ H_T.T - h_T  # rows: T_i <= T_max, then -T_i <= 0, per rotor
    np.testing.assert_allclose(slack[:, 0::2], T - PARAMS.T_max, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(slack[:, 1::2], -T, rtol=1e-10, atol=1e-10)


def test_box_contains_Z1_and_lifted_points(default_design) -> None:  # noqa: ANN001
    """Every lifted point of O_inf,Z1 lies in the box rows added to O_inf,Z."""
    from refgov.core.sets.polyhedron import Polyhedron

    lo, hi = Polyhedron(default_design.Z1.H, default_design.Z1.h).coordinate_bounds()
    np.testing.assert_allclose(default_design.box_lower[:8], lo, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(default_design.box_upper[:8], hi, rtol=1e-9, atol=1e-12)


def test_minimal_lifting_has_28_coordinates(cache_dir: Path) -> None:
    d = design_envelope(PARAMS, "minimal", cache=cache_dir)
    assert d.Z.dim == 28
    assert _invariance_excess(d.Z.H, d.Z.h, d.Z.dynamics) <= INVARIANCE_ATOL


# ----------------------------------------------------------------------------------- cache


@pytest.fixture()
def counted_compute(default_design, monkeypatch: pytest.MonkeyPatch) -> list[int]:  # noqa: ANN001
    """Replace the computation by the known design, counting the calls."""
    calls: list[int] = []

    def fake(params, lifting="full", progress=None, disturbance=None):  # noqa: ANN001, ANN202
        calls.append(1)
        # The session's design may itself have come from the shared cache: a computation isn't.
        return dataclasses.replace(default_design, from_cache=False)

    monkeypatch.setattr(design_module, "compute_envelope_design", fake)
    return calls


def _only_file(folder: Path) -> Path:
    (path,) = list(folder.glob("envelope-*.npz"))
    return path


def test_cache_round_trip(tmp_path: Path, counted_compute: list[int], default_design) -> None:  # noqa: ANN001
    first = design_envelope(PARAMS, cache=tmp_path)
    second = design_envelope(PARAMS, cache=tmp_path)
    assert len(counted_compute) == 1 and second.from_cache and not first.from_cache
    np.testing.assert_array_equal(second.Z.H, default_design.Z.H)
    assert second.Z.t_star == default_design.Z.t_star
    assert not list(tmp_path.glob("*.tmp"))


def test_corrupt_cache_is_recomputed(tmp_path: Path, counted_compute: list[int]) -> None:
    design_envelope(PARAMS, cache=tmp_path)
    path = _only_file(tmp_path)
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])  # truncated file
    again = design_envelope(PARAMS, cache=tmp_path)
    assert len(counted_compute) == 2 and not again.from_cache
    assert design_envelope(PARAMS, cache=tmp_path).from_cache  # rewritten whole


def test_tampered_or_stale_cache_is_recomputed(tmp_path: Path, counted_compute: list[int]) -> None:
    design_envelope(PARAMS, cache=tmp_path)
    path = _only_file(tmp_path)
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    tampered = dict(arrays)
    tampered["Z_h"] = tampered["Z_h"] * 1.01  # checksum no longer matches
    np.savez(path, **tampered)
    assert not design_envelope(PARAMS, cache=tmp_path).from_cache
    stale = dict(arrays)
    stale["key"] = np.array("0" * 32)  # computed for other inputs
    np.savez(path, **stale)
    assert not design_envelope(PARAMS, cache=tmp_path).from_cache
    assert len(counted_compute) == 3


def test_cache_key_follows_every_input(tmp_path: Path, counted_compute: list[int]) -> None:
    design_envelope(PARAMS, cache=tmp_path)
    design_envelope(PARAMS.replace(T_max=4.0), cache=tmp_path)
    design_envelope(PARAMS, "minimal", cache=tmp_path)
    design_envelope(PARAMS.replace(reference_decay="continuous"), cache=tmp_path)
    assert len(counted_compute) == 4
    assert len(list(tmp_path.glob("envelope-*.npz"))) == 4


def test_unwritable_cache_still_gives_the_sets(tmp_path: Path, counted_compute: list[int]) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    d = design_envelope(PARAMS, cache=blocker / "cache")
    assert d.Z.rows > 0 and len(counted_compute) == 1


def test_full_set_is_the_minimal_set_times_the_cross_block(default_design, cache_dir: Path) -> None:  # noqa: ANN001
    """The lifted system and its constraints separate into the 28 monomials of the minimal
    lifting and the 16 lon x lat cross monomials, so O_inf,Z (full) is the product of the two
    blocks' sets: its rows that touch no cross monomial are exactly the minimal set's rows."""
    from refgov.core.sets.polyhedron import Polyhedron

    full = default_design.Z
    minimal = design_envelope(PARAMS, "minimal", cache=cache_dir).Z
    E = full.exponents
    cross = (E[:, :4].sum(axis=1) == 1) & (E[:, 4:].sum(axis=1) == 1)
    assert cross.sum() == 16
    touches_cross = np.any(np.abs(full.H[:, cross]) > 0.0, axis=1)
    assert np.all(np.abs(full.H[touches_cross][:, ~cross]) == 0.0)  # no row mixes the blocks
    # Reorder the minimal set's columns to the full basis order of the non-cross coordinates.
    index = [full.basis.index(tuple(e)) for e in minimal.exponents]
    keep = np.flatnonzero(~cross)
    columns = [int(np.flatnonzero(keep == i)[0]) for i in index]
    H_min = np.zeros((minimal.rows, keep.size))
    H_min[:, columns] = minimal.H
    ours = Polyhedron(full.H[~touches_cross][:, keep], full.h[~touches_cross])
    assert ours.same_representation(Polyhedron(H_min, minimal.h))
    # The cross rows are implied on real lifted states: sample states of the minimal set.
    rng = np.random.default_rng(3)
    z = rng.uniform(default_design.box_lower[:8], default_design.box_upper[:8], size=(100_000, 8))
    inside = minimal.contains_lifted(minimal.basis.lift(z))
    assert inside.sum() > 100
    assert np.all(full.contains_lifted(full.basis.lift(z[inside])))
