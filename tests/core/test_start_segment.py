"""The start-up's fast method ("segment"): the update law's exact kappa from an admissible anchor."""

from __future__ import annotations

import numpy as np
import pytest

from refgov.base import constants
from refgov.base.errors import ConfigError, InfeasibleStartError


@pytest.fixture(scope="module", params=["numba", "numpy"])
def governor(default_design, request):  # noqa: ANN001, ANN201
    """Both kappa steps: the compiled one (decay 1) and the NumPy one."""
    if request.param == "numba":
        pytest.importorskip("numba")
    governor = default_design.reference_governor("exact", request.param)
    governor.start_method = "segment"
    return governor


def _excess(governor, x: np.ndarray, v: np.ndarray) -> float:  # noqa: ANN001
    """``max_i (H_i lift(z) - h_i)`` over every row, by one plain product."""
    return float(np.max(governor.H @ governor.basis.lift(governor.compose(x, v)) - governor.h))


def test_segment_start_is_admissible_on_every_row(governor) -> None:  # noqa: ANN001
    """Random states and nominal references: the answer meets every row within MEMBERSHIP_TOL,
    lies on the segment from an anchor (v_guess or 0) towards v_nom, and is v_nom when v_nom is
    admissible; most cases bind (v_nom outside), so the segment is really searched."""
    rng = np.random.default_rng(11)
    bound = 0
    for _ in range(60):
        x = rng.normal(0.0, 0.05, 6)
        v_nom = rng.normal(0.0, 3.0, 2)
        guess = x[[0, 3]]
        v = governor.initialise(x, v_nom, guess)
        assert _excess(governor, x, v) <= constants.MEMBERSHIP_TOL
        if governor.is_admissible(governor.compose(x, v_nom)):
            np.testing.assert_array_equal(v, v_nom)
            continue
        bound += 1
        on_segment = []
        for anchor in (guess, np.zeros(2)):
            d, e = v_nom - anchor, v - anchor
            on_segment.append(abs(d[0] * e[1] - d[1] * e[0]) <= 1e-12 * (1.0 + np.abs(d).max()) ** 2)
        assert any(on_segment)
        # one step further along the segment from 0 leaves the set (kappa is the largest)
        if on_segment[1] and not on_segment[0]:
            assert _excess(governor, x, v + 1e-6 * v_nom) > 0.0
    assert bound >= 20


def test_segment_start_refuses_a_state_with_no_admissible_anchor(governor) -> None:  # noqa: ANN001
    x = np.array([30.0, 1.2, 5.0, -30.0, 1.2, 5.0])  # far outside the envelope
    with pytest.raises(InfeasibleStartError, match="neither the anchor"):
        governor.initialise(x, np.array([1.0, 1.0]), np.array([0.5, 0.5]))


def test_envelope_governor_starts_on_the_segment(default_design) -> None:  # noqa: ANN001
    """initialisation="segment" in the quadrotor's policy, at rest with paper-b's inadmissible
    v_nom(0): v(0) = kappa v_nom(0) (the anchors, the velocity and 0, coincide), kappa in (0, 1),
    admissible; an unknown name is refused."""
    from refgov.quadrotor.governor import EnvelopeGovernor

    policy = EnvelopeGovernor(default_design, initialisation="segment")
    s0 = np.zeros(8)
    v_nom0 = np.array([-4.9, -0.8])
    v0 = policy.reset(0.0, s0, v_nom0)
    assert policy.governor.is_admissible(policy.governor.compose(s0[2:8], v0))
    kappa = v0[0] / v_nom0[0]
    assert 0.0 < kappa < 1.0
    np.testing.assert_allclose(v0, kappa * v_nom0, rtol=1e-12, atol=0.0)
    with pytest.raises(ConfigError, match="initialisation"):
        EnvelopeGovernor(default_design, initialisation="segments")
