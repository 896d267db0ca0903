"""refgov.variables and refgov.reference_governor: the one-call entry to the generic core (issue 22).

The system is a double integrator under LQR with its reference as input; the constraints are
u^2 <= 1 on the control and x0 * x1 <= 1 on position times velocity. A reference step to 4 (then
to -2) breaks both ungoverned; the governed flight keeps both at every sample.
"""

from __future__ import annotations

import numpy as np
import pytest

control = pytest.importorskip("control")

import refgov  # noqa: E402
from refgov.base.errors import ConfigError, NotStableError  # noqa: E402
from refgov.core.factory import admissible_set  # noqa: E402
from refgov.core.sets.admissible import AdmissibleSet  # noqa: E402

DT, DECAY, BOUND = 0.1, 0.95, 10.0
A = np.array([[1.0, 0.1], [0.0, 1.0]])
B = np.array([[0.005], [0.1]])
K, _, _ = control.dlqr(A, B, np.eye(2), np.eye(1))
A_CL = A - B @ K
# N makes the DC gain from v to x0 one: x_ss = (I - A_cl)^-1 B N v, so N = 1 / [(I - A_cl)^-1 B]_0.
N = 1.0 / float(np.linalg.solve(np.eye(2) - A_CL, B)[0, 0])
STEPS = 300


def v_nominal(k: int) -> float:
    """A step to 4, then to -2: far beyond u^2 <= 1 at the jumps, and x0 * x1 <= 1 on the way."""
    return 4.0 if k < 150 else -2.0


@pytest.fixture(scope="module")
def example() -> dict:
    """The example of the issue, as written."""
    sys = control.ss(A - B @ K, B * N, np.eye(2), 0, dt=0.1)
    x, v = refgov.variables(sys)  # polynomial variables of the state and the reference input
    u = -(K @ x) + N * v[0]  # expressions with + - * ** and numpy object arrays
    gov = refgov.reference_governor(sys, [u ** 2 <= 1, x[0] * x[1] <= 1], decay=0.95, bounds=10.0)
    x_measured, v_prev, v_nom = np.zeros(2), np.zeros(1), np.array([4.0])
    step = gov.step(x_measured, v_prev, v_nom)  # GovernorStep: .v, .kappa, .admissible
    return {"sys": sys, "x": x, "v": v, "u": u, "gov": gov, "step": step}


def fly(governor: refgov.PolynomialReferenceGovernor | None) -> dict[str, np.ndarray]:
    """STEPS samples of the closed loop from rest; the reference governed when a governor is given."""
    x, v = np.zeros(2), np.zeros(1)
    u_sq, product, kappa = [], [], []
    for k in range(STEPS):
        v_nom = np.array([v_nominal(k)])
        if governor is None:
            v = v_nom
        else:
            step = governor.step(x, v, v_nom)
            assert step.admissible
            v = step.v
            kappa.append(step.kappa)
        u = float(-(K @ x)[0] + N * v[0])
        u_sq.append(u * u)
        product.append(x[0] * x[1])
        x = A_CL @ x + (B * N)[:, 0] * v[0]
    return {"u2": np.array(u_sq), "x0x1": np.array(product), "kappa": np.array(kappa), "x": x}


def test_the_example_runs_as_written(example: dict) -> None:
    step = example["step"]
    assert isinstance(step, refgov.GovernorStep)
    assert step.admissible and 0.0 <= step.kappa < 1.0  # v_nom = 4 from rest asks u = 3.7
    u0 = float(-(K @ np.zeros(2))[0] + N * step.v[0])
    assert u0 ** 2 <= 1.0 + 1e-9
    assert isinstance(example["gov"], refgov.PolynomialReferenceGovernor)
    assert example["gov"].admissible_set.reference_index == (2,)


def test_the_governed_flight_keeps_both_constraints_the_ungoverned_one_breaks_both(
        example: dict) -> None:
    free, governed = fly(None), fly(example["gov"])
    assert free["u2"].max() > 10.0 and free["x0x1"].max() > 2.0  # both broken ungoverned
    assert governed["u2"].max() <= 1.0 + 1e-9
    assert governed["x0x1"].max() <= 1.0 + 1e-9
    # both constraints are active on the governed flight, not only kept
    assert governed["u2"].max() > 0.99 and governed["x0x1"].max() > 0.99
    assert governed["kappa"].min() < 1.0
    assert np.allclose(governed["x"], [-2.0, 0.0], atol=1e-3)  # it still gets there


def test_the_constraint_objects_evaluate_the_flight(example: dict) -> None:
    u = example["u"]
    constraints = [u ** 2 <= 1, example["x"][0] * example["x"][1] <= 1]
    point_x, point_v = np.array([0.3, -0.2]), np.array([0.7])
    expected_u = float(-(K @ point_x)[0] + N * point_v[0])
    assert u[0](point_x, point_v) == pytest.approx(expected_u, abs=1e-12)
    assert constraints[0][0].residual(point_x, point_v) == pytest.approx(expected_u ** 2 - 1.0,
                                                                         abs=1e-12)
    assert constraints[1].residual(point_x, point_v) == pytest.approx(-0.06 - 1.0, abs=1e-12)


def _hand_built_set() -> AdmissibleSet:
    """The same set the long way, with the low-level API (as tests/core/core_governed_systems.py)."""
    augmented = np.zeros((3, 3))
    augmented[:2, :2], augmented[:2, 2:], augmented[2, 2] = A_CL, B * N, DECAY
    basis = refgov.monomial_basis(3, 2, min_degree=2)  # A_z is dense: the closure is all of z^[2]
    # u = a . z with a = (-K0, -K1, N): u^2 = sum_i a_i^2 z_i^2 + sum_{i<j} 2 a_i a_j z_i z_j
    a = np.array([-K[0, 0], -K[0, 1], N])
    exponents, coefficients = [], []
    for i in range(3):
        for j in range(i, 3):
            exponents.append(refgov.monomial(3, {i: 1, j: 1}) if i != j else
                             refgov.monomial(3, {i: 2}))
            coefficients.append(a[i] * a[j] * (1.0 if i == j else 2.0))
    H_u, h_u = refgov.polynomial_constraint_rows(coefficients, exponents, -np.inf, 1.0, basis)
    H_p, h_p = refgov.polynomial_constraint_rows(
        [1.0], [refgov.monomial(3, {0: 1, 1: 1})], -np.inf, 1.0, basis)
    H_b, h_b, _, _ = refgov.box_constraint_rows(basis, [-BOUND] * 3, [BOUND] * 3)
    phi = refgov.lifted_dynamics(augmented, basis)
    result = refgov.maximal_admissible_set(phi, np.vstack([H_u, H_p, H_b]),
                                           np.concatenate([h_u, h_p, h_b]))
    return AdmissibleSet(result.polyhedron.H, result.polyhedron.h, basis, phi,
                         reference_index=(2,), decay=DECAY, t_star=result.t_star)


def test_the_factory_set_is_the_hand_built_set(example: dict) -> None:
    factory, hand = example["gov"].admissible_set, _hand_built_set()
    assert factory.basis == hand.basis
    np.testing.assert_allclose(factory.dynamics, hand.dynamics, rtol=0, atol=1e-12)
    assert factory.H.shape == hand.H.shape
    np.testing.assert_allclose(factory.H, hand.H, rtol=0, atol=1e-12)
    np.testing.assert_allclose(factory.h, hand.h, rtol=0, atol=1e-12)
    assert factory.t_star == hand.t_star and factory.decay == hand.decay


def test_a_pair_and_every_form_of_bounds_give_the_same_set(example: dict) -> None:
    x, u = example["x"], example["u"]
    reference = example["gov"].admissible_set
    constraints = [u ** 2 <= 1, x[0] * x[1] <= 1]
    for bounds in ({"x0": BOUND, x[1]: (-BOUND, BOUND), 2: BOUND}, [BOUND, (-BOUND, BOUND), BOUND]):
        pair = refgov.reference_governor((A_CL, (B * N)[:, 0]), constraints, decay=[DECAY],
                                         bounds=bounds)
        np.testing.assert_allclose(pair.admissible_set.H, reference.H, rtol=0, atol=1e-12)
        np.testing.assert_allclose(pair.admissible_set.h, reference.h, rtol=0, atol=1e-12)


def test_a_bound_on_some_variables_only_bounds_their_monomials(example: dict) -> None:
    x, u = example["x"], example["u"]
    only_v = admissible_set(
        example["sys"], [u ** 2 <= 1, x[0] * x[1] <= 1], decay=DECAY, bounds={"v0": 5.0})
    # steady states x = (v, 0): u = 0 and x0 * x1 = 0, so only the box on v0 limits them
    assert only_v.contains([4.99, 0.0, 4.99]) and not only_v.contains([5.01, 0.0, 5.01])
    assert only_v.rows != example["gov"].admissible_set.rows


def test_reprs_are_readable(example: dict) -> None:
    x, v = example["x"], example["v"]
    assert repr(x) == "ExpressionArray([x0, x1], dtype=object)"
    assert repr(2 * x[0] - v[0] ** 2 + 1) == "-v0^2 + 2*x0 + 1"
    assert repr(x[0] * x[1] <= 1) == "Constraint(x0*x1 <= 1)"
    assert repr(x[0] >= -0.5) == "Constraint(x0 >= -0.5)"
    assert repr((x[0] - x[1]) ** 2) == "x0^2 - 2*x0*x1 + x1^2"
    assert repr(x[0] - x[0]) == "0"


def test_expressions_from_numpy_scalars_arrays_and_division(example: dict) -> None:
    x = example["x"]
    assert repr(np.float64(2.0) * x[0] / 4) == "0.5*x0"
    assert repr(np.array([[1.0, 2.0]]) @ x) == "ExpressionArray([x0 + 2*x1], dtype=object)"
    constraint = np.float64(1.0) >= x[1]
    assert repr(constraint) == "Constraint(x1 <= 1)"
    assert repr(x ** 2 <= 4) == "array([Constraint(x0^2 <= 4), Constraint(x1^2 <= 4)], dtype=object)"


@pytest.fixture(scope="module")
def bad() -> dict:
    x, v = refgov.variables(control.ss(A_CL, B * N, np.eye(2), 0, dt=DT))
    other_x, _ = refgov.variables((np.array([[0.5]]), np.array([[1.0]])))
    return {"x": x, "v": v, "other": other_x}


SYS = (A_CL, B * N)


@pytest.mark.parametrize("call, words", [
    (lambda d: refgov.variables((A_CL, np.ones((3, 1)))), "B must have shape (2, m)"),
    (lambda d: refgov.variables((np.ones((2, 3)), B)), "square"),
    (lambda d: refgov.variables(control.ss(A_CL, B, np.eye(2), 0)), "discrete-time StateSpace"),
    (lambda d: refgov.variables(np.eye(2)), "StateSpace or a pair (A, B)"),
    (lambda d: refgov.reference_governor(control.ss(-np.eye(2), B, np.eye(2), 0), [d["x"][0] <= 1],
                                         decay=DECAY), "discrete-time StateSpace"),
    (lambda d: refgov.reference_governor(SYS, [d["x"][0]], decay=DECAY), "(of type Expression) is not a constraint"),
    (lambda d: refgov.reference_governor(SYS, [True], decay=DECAY), "not of refgov.variables"),
    (lambda d: refgov.reference_governor(SYS, 5, decay=DECAY), "must be a list of constraints"),
    (lambda d: refgov.reference_governor(SYS, [], decay=DECAY), "no constraints"),
    (lambda d: np.sin(d["x"][0]) <= 1, "np.sin of polynomial variables is not a polynomial"),
    (lambda d: np.sqrt(d["x"]) <= 1, "np.sqrt of polynomial variables is not a polynomial"),
    (lambda d: d["x"][0] ** 0.5 <= 1, "powers must be non-negative integers"),
    (lambda d: d["x"][0] ** -1 <= 1, "powers must be non-negative integers"),
    (lambda d: 1 / d["x"][0] <= 1, "divide by numbers only"),
    (lambda d: d["x"][0] / d["x"][1] <= 1, "divide by numbers only"),
    (lambda d: abs(d["x"][0]) <= 1, "abs(x0) is not a polynomial"),
    (lambda d: d["x"][0] < 1, "strict inequalities"),
    (lambda d: d["x"] > 1, "strict inequalities"),
    (lambda d: float(d["x"][0]), "not a number"),
    (lambda d: d["x"][0] - d["x"][0] <= 1, "has no variables"),
    (lambda d: d["x"][0] + d["other"][0], "two different systems"),
    (lambda d: bool(np.array([d["x"][0]], dtype=object) <= 1), "no truth value"),
    (lambda d: refgov.reference_governor(SYS, [d["other"][0] <= 1], decay=DECAY), "another system"),
    (lambda d: refgov.reference_governor(SYS, [d["x"][0] >= 1], decay=DECAY), "z = 0"),
    *[(lambda d, bad_decay=bad_decay: refgov.reference_governor(
        SYS, [d["x"][0] <= 1], decay=bad_decay, bounds=BOUND), "decay")
      for bad_decay in (1.0, 0.0, -0.5, 1.5, [0.9, 0.9], "fast")],
    (lambda d: refgov.reference_governor(SYS, [d["x"][0] <= 1], decay=DECAY, bounds=-1.0), "bounds"),
    (lambda d: refgov.reference_governor(SYS, [d["x"][0] <= 1], decay=DECAY, bounds=[1, 2]),
     "bounds has 2 entries"),
    (lambda d: refgov.reference_governor(SYS, [d["x"][0] <= 1], decay=DECAY, bounds={"y0": 1}),
     "unknown variable 'y0'"),
    (lambda d: refgov.reference_governor(SYS, [d["x"][0] <= 1], decay=DECAY, bounds={"x0": (1, 2)}),
     "lo < 0 < hi"),
    (lambda d: refgov.reference_governor(SYS, [d["x"][0] <= 1], decay=DECAY, bounds="wide"),
     "bounds must be"),
    (lambda d: refgov.lifted_dynamics(control.ss(A_CL, B, np.eye(2), 0),
                                      refgov.monomial_basis(2, 2)), "discrete-time StateSpace"),
])
def test_input_errors_are_config_errors_in_one_sentence(call, words: str, bad: dict) -> None:  # noqa: ANN001
    with pytest.raises(ConfigError) as caught:
        call(bad)
    message = str(caught.value)
    assert words in message
    assert "\n" not in message


@pytest.mark.parametrize("constraints", ["product", "u squared"])
def test_an_unbounded_set_without_bounds_names_bounds(constraints: str, example: dict) -> None:
    x, u = example["x"], example["u"]
    chosen = [x[0] * x[1] <= 1] if constraints == "product" else [u ** 2 <= 1]
    with pytest.raises(ConfigError, match="pass bounds="):
        refgov.reference_governor(example["sys"], chosen, decay=DECAY)
    # and with bounds it is a governor
    refgov.reference_governor(example["sys"], chosen, decay=DECAY, bounds=BOUND, backend="numpy")


def test_an_unstable_system_is_refused_by_name() -> None:
    x, v = refgov.variables((A, B))  # the open loop: a double integrator, eigenvalues 1
    with pytest.raises(NotStableError, match="stable closed loop"):
        refgov.reference_governor((A, B), [x[0] <= 1], decay=DECAY, bounds=BOUND)


def test_lifted_dynamics_takes_a_statespace(example: dict) -> None:
    basis = refgov.monomial_basis(2, 2)
    np.testing.assert_array_equal(refgov.lifted_dynamics(example["sys"], basis),
                                  refgov.lifted_dynamics(A_CL, basis))


def test_dir_lists_the_public_api_only() -> None:
    names = dir(refgov)
    assert set(names) == set(refgov.__all__)
    assert {"variables", "reference_governor"} <= set(names)
    assert not {"Any", "TYPE_CHECKING", "annotations", "importlib"} & set(names)
    assert all(not name.startswith("_") or name == "__version__" for name in names)
