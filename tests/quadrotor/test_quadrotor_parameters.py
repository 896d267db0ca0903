"""QuadrotorParameters: validation, TOML/mapping round trips, derived quantities."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from refgov.base.constants import GRAVITY
from refgov.base.errors import ConfigError
from refgov.quadrotor.parameters import QuadrotorParameters


def test_defaults_are_valid_and_derived_quantities(paper: QuadrotorParameters) -> None:
    assert paper.g == GRAVITY
    assert paper.hover_thrust == pytest.approx(paper.m * paper.g / 4.0, rel=1e-15)
    assert paper.decay_factor == paper.beta
    cont = paper.replace(reference_decay="continuous")
    assert cont.decay_factor == pytest.approx(math.exp(-paper.beta * paper.Ts), rel=1e-15)
    assert np.array_equal(paper.A, np.zeros((3, 3))) and np.array_equal(paper.B, np.zeros((3, 3)))


def test_matrices_are_stored_as_tuples_and_exposed_read_only() -> None:
    A = np.arange(9.0).reshape(3, 3) * 1e-3
    p = QuadrotorParameters(A_aero=A)
    assert isinstance(p.A_aero, tuple) and all(isinstance(r, tuple) for r in p.A_aero)
    assert np.array_equal(p.A, A)
    with pytest.raises(ValueError):
        p.A[0, 0] = 1.0
    assert hash(p) == hash(QuadrotorParameters(A_aero=A.tolist()))
    assert p == QuadrotorParameters(A_aero=A.tolist())


def _hover_factor(p: QuadrotorParameters) -> float:
    return p.m * p.g / 4.0


BAD_VALUES = [
    ("m", 0.0),
    ("m", -0.5),
    ("J_xx", 0.0),
    ("J_yy", -1e-3),
    ("J_zz", 0.0),
    ("l", 0.0),
    ("l", -0.1),
    ("rho", 0.0),
    ("g", 0.0),
    ("Ts", 0.0),
    ("Ts", -0.01),
    ("beta", 0.0),
    ("beta", 1.0),
    ("beta", 1.5),
    ("theta_max", 0.0),
    ("theta_max", math.pi / 2),
    ("phi_max", -0.1),
    ("phi_max", 2.0),
    ("d_x", -0.1),
    ("k_p", 0.0),
    ("k_p", -1.0),
    ("k3", -1.0),
    ("k1", 0.0),
    ("k1", 196.0 * 24.0 + 1.0),  # k1 > k2 k3: Routh-Hurwitz fails
    ("m", float("nan")),
    ("d_y", float("inf")),
    ("T_max", float("-inf")),
    ("m", "heavy"),
    ("k1", True),
    ("Ts", None),
    ("layout", "hexa"),
    ("layout", 1),
    ("reference_decay", "linear"),
]


@pytest.mark.parametrize(("field", "value"), BAD_VALUES)
def test_each_bad_value_raises_config_error_naming_the_field(field: str, value: object) -> None:
    with pytest.raises(ConfigError) as info:
        QuadrotorParameters(**{field: value})
    assert field in str(info.value)
    assert "\n" not in str(info.value)


def test_thrust_at_or_below_hover_is_rejected(paper: QuadrotorParameters) -> None:
    hover = _hover_factor(paper)
    for T in (hover, 0.99 * hover):
        with pytest.raises(ConfigError, match="T_max"):
            paper.replace(T_max=T)
    assert paper.replace(T_max=1.01 * hover).T_max == pytest.approx(1.01 * hover, rel=1e-15)


@pytest.mark.parametrize(
    "matrix",
    [np.zeros((2, 3)), [[0.0] * 3] * 2 + [[0.0, 0.0]], "abc", 3.0, [[0.0, 0.0, float("nan")]] * 3, [[0, 0, "x"]] * 3],
)
def test_bad_aero_matrices_are_rejected(matrix: object) -> None:
    with pytest.raises(ConfigError, match="A_aero"):
        QuadrotorParameters(A_aero=matrix)


def test_continuous_decay_accepts_a_rate_above_one() -> None:
    p = QuadrotorParameters(reference_decay="continuous", beta=2.0)
    assert p.decay_factor == pytest.approx(math.exp(-2.0 * p.Ts), rel=1e-15)
    with pytest.raises(ConfigError, match="beta"):
        QuadrotorParameters(reference_decay="continuous", beta=0.0)


def _hurwitz_by_roots(coeffs: list[float]) -> bool | None:
    """True/False from the roots, None when too close to the boundary to be decided reliably."""
    m = np.max(np.real(np.roots(coeffs)))
    if abs(m) < 1e-6 * max(1.0, max(abs(c) for c in coeffs)):
        return None
    return bool(m < 0)


@settings(max_examples=200, deadline=None)
@given(
    st.floats(-5, 10),
    st.floats(-50, 300),
    st.floats(-50, 300),
    st.floats(-500, 2000),
)
def test_gain_validation_agrees_with_the_roots(kp: float, k3: float, k2: float, k1: float) -> None:
    cubic = [1.0, k3, k2, k1]
    quartic = [1.0, k3 + kp, k2 + k3 * kp, k1 + k2 * kp, k1 * kp]
    c, q = _hurwitz_by_roots(cubic), _hurwitz_by_roots(quartic)
    if c is None or q is None:
        return
    expected_ok = c and q
    try:
        QuadrotorParameters(k_p=kp, k1=k1, k2=k2, k3=k3)
    except ConfigError as exc:
        assert not expected_ok, f"rejected Hurwitz gains: {exc}"
        assert "k" in str(exc)
    else:
        assert expected_ok, "accepted gains that are not Hurwitz"


def test_from_mapping_accepts_degrees_and_rejects_unknown_keys() -> None:
    p = QuadrotorParameters.from_mapping({"theta_max_deg": 20, "phi_max_deg": 30.0, "k_p": 3})
    assert p.theta_max == pytest.approx(math.radians(20.0), rel=1e-15)
    assert p.phi_max == pytest.approx(math.radians(30.0), rel=1e-15)
    assert isinstance(p.k_p, float)
    with pytest.raises(ConfigError, match="theta_max"):
        QuadrotorParameters.from_mapping({"theta_max": 0.3, "theta_max_deg": 20.0})
    with pytest.raises(ConfigError, match="mass.*wingspan|wingspan.*mass"):
        QuadrotorParameters.from_mapping({"mass": 1.0, "wingspan": 2.0, "m": 1.0})
    with pytest.raises(ConfigError, match="theta_max_deg"):
        QuadrotorParameters.from_mapping({"theta_max_deg": "twenty"})
    with pytest.raises(ConfigError):
        QuadrotorParameters.from_mapping([("m", 1.0)])  # type: ignore[arg-type]


def test_toml_round_trip(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    p = QuadrotorParameters(
        A_aero=rng.normal(0, 1e-2, (3, 3)),
        B_aero=rng.normal(0, 1e-3, (3, 3)),
        d_x=0.1 + rng.random(),
        theta_max=0.3 + 0.1 * rng.random(),
        layout="x",
        reference_decay="continuous",
        beta=1.7,
    )
    path = tmp_path / "quad.toml"
    path.write_text(p.to_toml(), encoding="utf-8")
    q = QuadrotorParameters.from_toml(path)
    assert q == p
    assert q.fingerprint() == p.fingerprint()
    assert QuadrotorParameters.from_mapping(p.to_dict()) == p


def test_toml_sub_table_and_errors(tmp_path: Path) -> None:
    path = tmp_path / "cfg.toml"
    path.write_text("[quadrotor]\nm = 0.8\ntheta_max_deg = 22\n[governor]\nkappa = 'exact'\n", encoding="utf-8")
    with pytest.warns(UserWarning, match="roll keeps its own limit"):
        p = QuadrotorParameters.from_toml(path, table="quadrotor")
    assert p.m == 0.8 and p.theta_max == pytest.approx(math.radians(22.0), rel=1e-15)
    with pytest.raises(ConfigError, match="governor|quadrotor"):
        QuadrotorParameters.from_toml(path)  # top level has the tables as unknown keys
    bad = tmp_path / "bad.toml"
    bad.write_text("m = = 3\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="Malformed TOML"):
        QuadrotorParameters.from_toml(bad)
    wrong = tmp_path / "wrong.toml"
    wrong.write_text('m = "heavy"\n', encoding="utf-8")
    with pytest.raises(ConfigError, match="'m'"):
        QuadrotorParameters.from_toml(wrong)
    with pytest.raises(ConfigError, match="Cannot read"):
        QuadrotorParameters.from_toml(tmp_path / "missing.toml")


def test_replace_validates_and_rejects_unknown_fields(paper: QuadrotorParameters) -> None:
    assert paper.replace(m=0.7).m == 0.7
    with pytest.raises(ConfigError, match="'m'"):
        paper.replace(m=-1.0)
    with pytest.raises(ConfigError, match="mass"):
        paper.replace(mass=1.0)


def test_replace_takes_the_toml_s_degree_names(paper: QuadrotorParameters) -> None:
    """The same field names in the TOML and in replace (issue 24): theta_max_deg, phi_max_deg."""
    q = paper.replace(theta_max_deg=20, phi_max_deg=30.0)
    assert q.theta_max == pytest.approx(math.radians(20.0), rel=1e-15)
    assert q.phi_max == pytest.approx(math.radians(30.0), rel=1e-15)
    assert q == QuadrotorParameters.from_mapping(
        {k: v for k, v in paper.to_dict().items() if k not in ("theta_max", "phi_max")}
        | {"theta_max_deg": 20, "phi_max_deg": 30.0})
    with pytest.raises(ConfigError, match="either 'theta_max'"):
        paper.replace(theta_max=0.3, theta_max_deg=20.0)
    with pytest.raises(ConfigError, match="theta_max_deg"):
        paper.replace(theta_max_deg="twenty")


def test_fingerprint_is_stable_and_sensitive(paper: QuadrotorParameters) -> None:
    assert paper.fingerprint() == QuadrotorParameters().fingerprint()
    assert len(paper.fingerprint()) == 64
    assert paper.replace(d_x=paper.d_x + 1e-12).fingerprint() != paper.fingerprint()
    assert paper.replace(layout="x").fingerprint() != paper.fingerprint()
