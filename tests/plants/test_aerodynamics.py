"""The aerodynamic matrices A and B checked against physics, not against another typed copy.

With A = B = 0 (the paper's runs) the decoupling (11) and the aerodynamic terms of Eqs. (8)-(10)
never act, so only an independent model can check them: the full nonlinear rigid body, whose
torque is ``-A R^T v - B Omega`` with the exact rotation, flown by the same controller, must agree
with the design model near hover and at small angles. A sign error in a decoupling term, or in
the design model's aerodynamic torque, must make this test fail -- shown by flipping them.
"""

from __future__ import annotations

import numpy as np
import pytest

import refgov.quadrotor.closed_loop as closed_loop_module
import refgov.quadrotor.control as control_module
from refgov.base.errors import RefgovError
from refgov.core.lifting import Polynomial
from refgov.flight.plants import make_plant
from refgov.quadrotor.model import aerodynamic_torque_polynomial, term
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.flight.simulation import simulate
from refgov.quadrotor.trajectories import Circle

#: Rotor drag and blade flapping of a few per cent of the rotational inertia's scale (N m s/m,
#: N m s/rad); yaw damping and the yaw-rate column left at 0, as in the paper's model (Eq. 10).
AERO = QuadrotorParameters(
    A_aero=((0.010, 0.004, 0.020), (0.005, 0.012, -0.015), (0.003, -0.002, 0.001)),
    B_aero=((0.0050, 0.0010, 0.0), (0.0008, 0.0040, 0.0), (0.0, 0.0, 0.0)),
)
#: Agreement required over the flight. Measured: 0.25 mm and 0.0039 deg (the small-angle body
#: velocity of Eqs. 8-10 against the exact R^T v); with the paper's A = B = 0 it is 0.16 mm and
#: 0.0040 deg. Every single sign flip tested below moves pitch/roll by 0.0087 deg (b21) or more.
POS_TOL_M, ANGLE_TOL_DEG = 5e-4, 0.006


def _discrepancy(params: QuadrotorParameters) -> tuple[float, float]:
    """Largest position (m) and pitch/roll (deg) difference, rigid body vs design model, 10 s on
    the R = 5 m circle at 0.2 rad/s, started on the reference speed 5 cm off."""
    tr = Circle(5.0, 0.2)
    f = tr.flat(0.0)
    s0 = np.zeros(8)
    s0[:2] = np.asarray(f.pos) + 0.05
    s0[[2, 5]] = np.asarray(f.d1)
    lin = simulate(params, tr, s0, 10.0)
    nl = simulate(params, tr, s0, 10.0, plant=make_plant("nonlinear", params))
    assert np.degrees(np.abs(lin.s[:, [3, 6]]).max()) < 4.0  # small angles indeed
    pos = float(np.hypot(*(nl.s[:, :2] - lin.s[:, :2]).T).max())
    ang = float(np.degrees(np.abs(nl.s[:, [3, 6]] - lin.s[:, [3, 6]]).max()))
    return pos, ang


def test_rigid_body_with_aerodynamics_agrees_with_the_design_model() -> None:
    pos, ang = _discrepancy(AERO)
    assert pos < POS_TOL_M and ang < ANGLE_TOL_DEG, (pos, ang)


def _flipped(row: int, column: int):  # noqa: ANN202
    def polynomial(params: QuadrotorParameters) -> Polynomial:
        C = aerodynamic_torque_polynomial(params).coefficients.copy()
        C[row, column] = -C[row, column]
        return Polynomial(C, aerodynamic_torque_polynomial(params).exponents)

    return polynomial


@pytest.mark.parametrize("row, column", [(1, term(4)), (0, term(0)), (1, 9)], ids=["a22", "a11", "a23"])
def test_a_wrong_decoupling_sign_is_caught(monkeypatch: pytest.MonkeyPatch, row: int, column: int) -> None:
    # The controller's decoupling (11) with one sign flipped: its torques no longer cancel the
    # aerodynamic coupling, which the closed-loop construction refuses.
    monkeypatch.setattr(control_module, "aerodynamic_torque_polynomial", _flipped(row, column))
    with pytest.raises(RefgovError, match="do not cancel"):
        _discrepancy(AERO)


MODEL_TERMS = {  # (output, monomial) of each aerodynamic coefficient in the polynomial
    "a11": (0, term(0)), "a13": (0, 9), "b11": (0, term(6)), "b12": (0, term(2)),
    "a21": (1, term(0)), "a22": (1, term(4)), "b21": (1, term(6)), "b22": (1, term(2)),
}  # fmt: skip


@pytest.mark.parametrize("row, column", list(MODEL_TERMS.values()), ids=list(MODEL_TERMS))
def test_a_wrong_model_sign_is_caught_by_the_rigid_body(
    monkeypatch: pytest.MonkeyPatch, row: int, column: int
) -> None:
    # The design model's aerodynamic torque with one sign flipped, consistently in the
    # controller and the closed loop: only the physics of the rigid body can tell.
    flipped = _flipped(row, column)
    monkeypatch.setattr(control_module, "aerodynamic_torque_polynomial", flipped)
    monkeypatch.setattr(closed_loop_module, "aerodynamic_torque_polynomial", flipped)
    try:
        pos, ang = _discrepancy(AERO)
    except RefgovError:  # an own-axis flip breaks the gains' cancellation instead
        return
    assert pos > POS_TOL_M or ang > ANGLE_TOL_DEG, (pos, ang)
