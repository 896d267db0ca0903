"""The design margin: it tightens the sets, enters the fingerprint, and never the reported envelope."""

from __future__ import annotations

import math

import numpy as np
import pytest
from plants_helpers import PARAMS

from refgov.base.errors import ConfigError
from refgov.jobs.validation import tightened
from refgov.quadrotor.design import design_cache_key, design_envelope, linear_constraint_rows
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import (
    angle_constraint_rows,
    design_angle_bounds,
    design_thrust_bounds,
    envelope_violation,
    torque_bounds,
)

MARGIN_N, MARGIN_DEG = 0.2, 1.0


@pytest.fixture(scope="module")
def tight_design(cache_dir):  # noqa: ANN001, ANN201
    return design_envelope(tightened(PARAMS, MARGIN_N, MARGIN_DEG), "full", cache=cache_dir)


def test_fields_validation_and_fingerprint() -> None:
    p = tightened(PARAMS, MARGIN_N, MARGIN_DEG)
    assert (p.thrust_margin, p.angle_margin_deg) == (MARGIN_N, MARGIN_DEG)
    assert tightened(PARAMS).fingerprint() == PARAMS.fingerprint()  # zero margins: unchanged key
    assert p.fingerprint() != PARAMS.fingerprint()
    assert tightened(PARAMS, MARGIN_N).fingerprint() != tightened(PARAMS, 0.0, MARGIN_DEG).fingerprint()
    assert design_cache_key(p, "full") != design_cache_key(PARAMS, "full")
    assert QuadrotorParameters.from_mapping(p.to_dict()) == p
    for bad in ({"thrust_margin": -0.1}, {"thrust_margin": PARAMS.hover_thrust}, {"angle_margin_deg": 25.0},
                {"angle_margin_deg": -1.0}, {"thrust_margin": "0.1"}):  # fmt: skip
        with pytest.raises(ConfigError, match="margin"):
            PARAMS.replace(**bad)


def test_constraint_inputs_are_tightened() -> None:
    p = tightened(PARAMS, MARGIN_N, MARGIN_DEG)
    assert design_thrust_bounds(p) == (MARGIN_N, PARAMS.T_max - MARGIN_N)
    lim = PARAMS.theta_max - math.radians(MARGIN_DEG)
    assert design_angle_bounds(p) == pytest.approx((lim, lim), abs=1e-15)
    np.testing.assert_allclose(angle_constraint_rows(p)[1], lim, rtol=0, atol=1e-15)
    # '+' layout: |tau| <= l (T_hi - T_lo).
    np.testing.assert_allclose(torque_bounds(p), PARAMS.l * (PARAMS.T_max - 2 * MARGIN_N), rtol=1e-12)
    assert linear_constraint_rows(p)[1].max() < linear_constraint_rows(PARAMS)[1].max()
    # The reported envelope is the true one, whatever the margin.
    T = np.array([0.0, PARAMS.T_max, 0.5 * MARGIN_N, PARAMS.T_max - 0.5 * MARGIN_N])
    assert envelope_violation(p, T, PARAMS.theta_max, -PARAMS.phi_max) == 0.0


def _largest_scale(design, direction: np.ndarray) -> float:  # noqa: ANN001
    """Largest a with lift(a * direction) in O_inf,Z (bisection; the set is star-shaped about 0 here)."""
    lo, hi = 0.0, 1.0
    while design.Z.contains_lifted(design.Z.basis.lift(hi * direction)):
        hi *= 2.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if design.Z.contains_lifted(design.Z.basis.lift(mid * direction)) else (lo, mid)
    return lo


def test_the_margin_removes_admissible_states(default_design, tight_design) -> None:  # noqa: ANN001
    # Pitch alone, everything else at rest: admissible up to ~25 deg without margin, ~24 with 1 deg.
    e_theta = np.eye(8)[1]
    a0, a1 = _largest_scale(default_design, e_theta), _largest_scale(tight_design, e_theta)
    assert a1 < a0 - math.radians(0.5)
    z = 0.5 * (a0 + a1) * e_theta  # admissible without margin, not with
    assert default_design.Z.contains_lifted(default_design.Z.basis.lift(z))
    assert not tight_design.Z.contains_lifted(tight_design.Z.basis.lift(z))
    # A reference step at rest (v_lon): the torque it commands is limited by the thrust band.
    e_vlon = np.eye(8)[3]
    assert _largest_scale(tight_design, e_vlon) < _largest_scale(default_design, e_vlon)
    # Tightened-admissible implies admissible, on random directions at the tightened boundary.
    rng = np.random.default_rng(5)
    for d in rng.normal(size=(40, 8)):
        d /= np.linalg.norm(d)
        zt = 0.999 * _largest_scale(tight_design, d) * d
        assert default_design.Z.contains_lifted(default_design.Z.basis.lift(zt))
