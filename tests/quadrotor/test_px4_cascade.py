"""The PX4 cascade as the design's closed loop: its params file, its checks, its linear model."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from refgov.base.errors import ConfigError
from refgov.io.params_file import read_params_file
from refgov.quadrotor.config import read_config
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.px4_cascade import (
    PX4_DEFAULTS,
    PX4_REFERENCE_INDEX,
    Px4Gains,
    axis_loops,
    controller_from_mapping,
    px4_loop,
    torque_authority,
)

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
PARAMS = QuadrotorParameters(Ts=0.05, tilt_max=math.radians(25.0))


def _params_file(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "vehicle.params"
    path.write_text(body)
    return path


def _config(tmp_path: Path, controller: str, top: str = "Ts = 0.05\n") -> Path:
    path = tmp_path / "px4.toml"
    path.write_text(top + "[controller]\n" + controller)
    return path


def test_the_defaults_file_holds_every_name_read_with_px4s_values() -> None:
    read = read_params_file(EXAMPLES / "px4-defaults.params")
    for name, value in PX4_DEFAULTS.items():
        assert read.values[name] == pytest.approx(value, rel=1e-9, abs=0.0)
    gains = controller_from_mapping({"kind": "px4", "params": "px4-defaults.params"}, EXAMPLES)
    assert gains.defaulted == ()
    assert "MPC_JERK_MAX" in gains.ignored and "MPC_XY_P" not in gains.ignored
    assert "4 ignored" in gains.report()


def test_the_example_config_sets_the_tilt_from_mpc_tiltmax_air() -> None:
    config = read_config(EXAMPLES / "px4.toml")
    assert config.controller is not None
    assert config.controller["MPC_TILTMAX_AIR"] == 25.0  # the table's override of the file's 45
    assert config.params.tilt_max == pytest.approx(math.radians(25.0), rel=1e-15, abs=0.0)


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("1\t1\tMPC_XY_P\t0.95\n", "expected 5"),
        ("1\t1\tMPC_XY_P\tfast\t9\n", "not a number"),
        ("1\t1\tMPC_XY_P\t0.9\t9\n1\t1\tMPC_XY_P\t0.8\t9\n", "given twice"),
        ("# only a comment\n", "no parameter"),
    ],
)
def test_a_malformed_params_file_is_one_error_naming_the_file(tmp_path: Path, body: str, message: str) -> None:
    path = _params_file(tmp_path, body)
    with pytest.raises(ConfigError, match=message) as info:
        read_params_file(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize(
    ("controller", "message"),
    [
        ('kind = "ardupilot"\n', "unknown controller kind 'ardupilot'"),
        ('kind = "px4"\nparams = "missing.params"\n', "Cannot read params file"),
        ('kind = "px4"\nparams = "v.params"\nMPC_XY_VEL_P_ACC = nan\n', "MPC_XY_VEL_P_ACC = nan .* not finite"),
        ('kind = "px4"\nparams = "v.params"\nMPC_TILTMAX_AIR = 90.0\n', r"MPC_TILTMAX_AIR = 90 deg .*\(0, 90\)"),
        ('kind = "px4"\nparams = "v.params"\nMPC_TILTMAX_AIR = 0.0\n', r"MPC_TILTMAX_AIR = 0 deg"),
        ('kind = "px4"\nparams = "v.params"\nMC_ROLL_P = 100.0\nMC_ROLLRATE_I = 10.0\n', "roll attitude loop .* spectral radius"),
        ('kind = "px4"\nparams = "v.params"\nMPC_XY_P = 30.0\n', r"x \(pitch\) position loop \(MPC_XY_P\) .* spectral radius"),
        ('kind = "px4"\nparams = "v.params"\nMPC_XY_VEL_P_ACC = 60.0\n', "velocity loop .* spectral radius"),
        ('kind = "px4"\nparams = "v.params"\nMPC_XY_PP = 1.0\n', "unknown key 'MPC_XY_PP'"),
    ],
)
def test_bad_controller_input_is_one_line_naming_the_parameter(tmp_path: Path, controller: str, message: str) -> None:
    (tmp_path / "v.params").write_text("1\t1\tMPC_XY_P\t0.95\t9\n")
    with pytest.raises(ConfigError, match=message) as info:
        read_config(_config(tmp_path, controller))
    assert "\n" not in str(info.value)


def test_a_non_finite_value_in_the_file_names_the_parameter(tmp_path: Path) -> None:
    _params_file(tmp_path, "1\t1\tMC_PITCHRATE_D\tinf\t9\n")
    with pytest.raises(ConfigError, match="MC_PITCHRATE_D = inf"):
        read_config(_config(tmp_path, 'kind = "px4"\nparams = "vehicle.params"\n'))


def test_the_radius_printed_is_that_of_the_loop_named() -> None:
    gains = Px4Gains({"MPC_XY_P": 30.0})
    with pytest.raises(ConfigError, match=r"spectral radius ([0-9.]+)") as info:
        px4_loop(PARAMS, gains)
    radius = float(str(info.value).split("spectral radius ")[1].split(" ")[0])
    lon, _ = axis_loops(PARAMS, gains)
    from refgov.quadrotor.px4_cascade import _axis_design

    A = _axis_design(lon, gains, PARAMS.Ts)[:6, :6]
    assert radius == pytest.approx(np.max(np.abs(np.linalg.eigvals(A))), rel=1e-5, abs=0.0)


@pytest.mark.parametrize("layout", ["plus", "x"])
def test_the_torque_authority_is_what_a_unit_normalised_torque_gives(layout: str) -> None:
    """PX4's normalised roll torque of 1 drives the allocation's normalised column: the torque
    it makes is the authority (the mixer's rotor thrusts, T_max per unit output)."""
    from refgov.quadrotor.thrust import mixing_matrix

    p = QuadrotorParameters(layout=layout)
    M = mixing_matrix(p)
    mix = np.linalg.pinv(p.T_max * M)
    col = mix[:, 1] / math.sqrt(mix[:, 1] @ mix[:, 1] / 2.0)  # PX4's scale for 4 rotors
    torque = (M @ (p.T_max * col))[1]
    auth = torque_authority(p)
    assert auth[0] == pytest.approx(torque, rel=1e-12, abs=0.0)
    assert auth[0] == pytest.approx(2.0 * p.l * p.T_max, rel=1e-12, abs=0.0)


def _hand_ode(params: QuadrotorParameters, gains: Px4Gains, sign: float, axis: str, J: float, d: float):
    """The axis's attitude and rate loops written out from PX4's equations (not from the module)."""
    K = gains[f"MC_{axis}RATE_K"]
    P, I, D = (K * gains[f"MC_{axis}RATE_{x}"] for x in "PID")
    ka = gains[f"MC_{axis}_P"]
    auth = 2.0 * params.l * params.T_max

    def rhs(_t: float, w: np.ndarray, angle_sp: float) -> np.ndarray:
        x, v, a, r, xi = w
        e_w = ka * (angle_sp - a) - r
        # J r' = auth (P e_w + xi - D r'): solved for r'
        r_dot = auth * (P * e_w + xi) / (J + auth * D)
        return np.array([v, sign * params.g * a - d * v, r, r_dot, I * e_w])

    return rhs


def test_the_design_model_is_the_sampled_cascade() -> None:
    """A_z against PX4's position and velocity update at the sample and the inner loops
    integrated by an ODE solver over Ts, from random design states."""
    gains = Px4Gains()
    loop = px4_loop(PARAMS, gains)
    g, Ts = PARAMS.g, PARAMS.Ts
    rng = np.random.default_rng(5)
    for (o, sign, axis, J, d) in ((0, 1.0, "PITCH", PARAMS.J_yy, PARAMS.d_x), (7, -1.0, "ROLL", PARAMS.J_xx, PARAMS.d_y)):
        rhs = _hand_ode(PARAMS, gains, sign, axis, J, d)
        for _ in range(3):
            z = np.zeros(14)
            z[o:o + 7] = rng.normal(scale=[1.0, 1.0, 0.5, 0.1, 0.5, 0.05, 0.5])
            e, v, xi_v, a, r, xi_w, delta = z[o:o + 7]
            e_c = e - delta
            v_sp = -gains["MPC_XY_P"] * e_c
            acc = (gains["MPC_XY_VEL_P_ACC"] * (v_sp - v) + xi_v
                   - gains["MPC_XY_VEL_D_ACC"] * (sign * g * a - d * v))
            sol = solve_ivp(rhs, (0.0, Ts), [e_c, v, a, r, xi_w], args=(sign * acc / g,),
                            rtol=1e-11, atol=1e-13)
            x, v1, a1, r1, xi1 = sol.y[:, -1]
            expected = [x, v1, xi_v + gains["MPC_XY_VEL_I_ACC"] * Ts * (v_sp - v), a1, r1, xi1, 0.0]
            got = (loop.dynamics @ z)[o:o + 7]
            np.testing.assert_allclose(got, expected, rtol=1e-7, atol=1e-9)
            other = 7 - o
            np.testing.assert_array_equal((loop.dynamics @ z)[other:other + 7], 0.0)


def test_the_loop_is_translation_invariant_and_holds_the_setpoint() -> None:
    loop = px4_loop(PARAMS, Px4Gains())
    A = loop.dynamics
    for o in (0, 7):  # moving e and Delta together moves nothing the controller sees
        np.testing.assert_allclose(A[:, o] + A[:, o + 6], 0.0, rtol=0.0, atol=1e-13)
    for r in PX4_REFERENCE_INDEX:
        np.testing.assert_array_equal(A[r], 0.0)  # decay 0: the setpoint step is not repeated
    assert loop.decay == (0.0, 0.0)
    z = np.zeros(14)
    z[6], z[13] = 1.0, -0.5  # a 1 m and -0.5 m setpoint step, then held: the vehicle arrives
    for _ in range(2000):  # 100 s: the velocity integrator settles slowest
        z = A @ z
    np.testing.assert_allclose(z, 0.0, rtol=0.0, atol=1e-6)


def test_the_rotor_thrusts_are_the_collective_and_torques_through_the_mixer() -> None:
    from refgov.core.polynomials import Polynomial
    from refgov.quadrotor.thrust import mixing_matrix

    loop = px4_loop(PARAMS, Px4Gains())
    T = Polynomial(loop.thrust_coefficients, loop.thrust_exponents)
    np.testing.assert_allclose(T(np.zeros(14)), PARAMS.m * PARAMS.g / 4, rtol=1e-14, atol=0.0)
    z = np.zeros(14)
    z[3], z[10] = 0.04, -0.03  # pitch and roll only, rates and integrators 0
    W = mixing_matrix(PARAMS) @ T(z)
    exact = PARAMS.m * PARAMS.g / (math.cos(0.04) * math.cos(0.03))
    assert W[0] == pytest.approx(exact, rel=2e-6, abs=0.0)  # second order: the 4th-order rest
    lon, lat = axis_loops(PARAMS, Px4Gains())
    assert W[2] == pytest.approx(lon.torque[3] * 0.04, rel=1e-12, abs=1e-15)
    assert W[1] == pytest.approx(lat.torque[3] * -0.03, rel=1e-12, abs=1e-15)
