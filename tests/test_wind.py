"""Wind models: spec strings, the analytic kinds against their definitions, seeded steps, Dryden
gusts (filters, exact discretisation, statistics of long samples), clipping and RotorPy."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
import scipy.optimize
import scipy.stats

from refgov.base.constants import FOOT_M, KNOT_MPS
from refgov.base.errors import ConfigError
from refgov.flight.wind import (
    DRYDEN_W20_MPS,
    VALID_WIND_FORMS,
    WIND_KINDS,
    DrydenWind,
    StepWind,
    WindSpec,
    dryden_intensity,
    dryden_scale_length,
    dryden_state_space,
    exact_discretisation,
    make_wind,
    rotorpy_wind_from_spec,
)

ALL_SPECS = ["none", "constant:1.5,-0.5", "sine:2,3", "steps:1.2", "dryden:0.8", "dryden:0.5,3,-4"]

# How many standard errors a statistical estimate may be off (two-sided normal tail 7e-6).
N_SE = 4.5


# --------------------------------------------------------------------------------------------
# Spec strings
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "kind", "values", "canonical"),
    [
        ("none", "none", (), "none"),
        ("  NONE ", "none", (), "none"),
        ("constant:1.5,-0.5", "constant", (1.5, -0.5), "constant:1.5,-0.5"),
        (" Constant : 1.50 ,  -.5 ", "constant", (1.5, -0.5), "constant:1.5,-0.5"),
        ("constant:-0,2e1", "constant", (0.0, 20.0), "constant:0,20"),
        ("sine:2,4", "sine", (2.0, 4.0), "sine:2,4"),
        ("SINE:0,0.25", "sine", (0.0, 0.25), "sine:0,0.25"),
        ("steps:1.2", "steps", (1.2,), "steps:1.2"),
        ("dryden:0.8", "dryden", (0.8, 0.0, 0.0), "dryden:0.8"),
        ("dryden:0.8,0,0", "dryden", (0.8, 0.0, 0.0), "dryden:0.8"),
        ("Dryden: 1 , 3 , -4", "dryden", (1.0, 3.0, -4.0), "dryden:1,3,-4"),
        ("constant:0.1,1e-05", "constant", (0.1, 1e-05), "constant:0.1,1e-05"),
    ],
)
def test_parse_gives_kind_values_and_canonical_text(text: str, kind: str, values: tuple, canonical: str) -> None:
    spec = WindSpec.parse(text)
    assert spec.kind == kind
    assert spec.values == values
    assert spec.text == canonical == str(spec)
    assert WindSpec.parse(spec.text) == spec
    assert WindSpec(kind, values) == spec


@pytest.mark.parametrize(
    "text",
    [
        "", "   ", "wind", "gust:1", "constant 1,2", "none:", "none:1", "constant", "constant:",
        "constant:1", "constant:1,2,3", "constant:a,b", "constant:1,,2", "constant:1,2,",
        "constant:nan,0", "constant:inf,0", "constant:1e999,0", "constant:1_0,2", "constant:0x1,2",
        "sine:1", "sine:-1,2", "sine:1,0", "sine:1,-2", "sine:1;2", "steps:", "steps:-0.5",
        "steps:1,2", "steps:--1", "dryden:", "dryden:-1", "dryden:1,2", "dryden:1,2,3,4",
        "dryden:1,nan,0", "constant:1,2\nsine:1,2",
    ],
)
def test_bad_spec_raises_one_sentence_quoting_it(text: str) -> None:
    with pytest.raises(ConfigError) as info:
        WindSpec.parse(text)
    message = str(info.value)
    assert "\n" not in message
    assert repr(text) in message
    assert VALID_WIND_FORMS in message
    assert message.endswith(".") and ". " not in message  # one sentence
    with pytest.raises(ConfigError):
        make_wind(text, duration=1.0)


@pytest.mark.parametrize("value", [None, 1.5, b"none", ("constant", 1, 2)])
def test_a_spec_that_is_not_a_string_is_a_config_error(value: object) -> None:
    with pytest.raises(ConfigError, match="valid forms"):
        WindSpec.parse(value)  # type: ignore[arg-type]


def test_direct_construction_validates_and_rejects_a_wrong_text() -> None:
    assert WindSpec("sine", (1, 2)).text == "sine:1,2"
    assert WindSpec("sine", (1.0, 2.0), "sine:1,2").values == (1.0, 2.0)
    assert WindSpec("dryden", (0.8,)) == WindSpec.parse("dryden:0.8")  # the mean defaults to 0
    for kind, values in [("gust", (1.0,)), ("sine", (1.0,)), ("sine", (-1.0, 2.0)), ("steps", (math.inf,))]:
        with pytest.raises(ConfigError):
            WindSpec(kind, values)
    with pytest.raises(ConfigError, match="canonical"):
        WindSpec("sine", (1.0, 2.0), "sine:1.0,2.0")


def test_bound_per_kind() -> None:
    assert WindSpec.parse("none").bound() == (0.0, 0.0)
    assert WindSpec.parse("constant:1.5,-0.5").bound() == (1.5, 0.5)
    assert WindSpec.parse("sine:2,3").bound() == (2.0, 2.0)
    assert WindSpec.parse("steps:1.2").bound() == (1.2, 1.2)
    assert WindSpec.parse("dryden:1,2,3").bound() is None
    assert set(WIND_KINDS) == {"none", "constant", "sine", "steps", "dryden"}


# --------------------------------------------------------------------------------------------
# Common behaviour of every kind
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("spec", ALL_SPECS)
def test_velocity_accepts_scalars_and_arrays_of_any_shape(spec: str) -> None:
    wind = make_wind(spec, seed=1, duration=10.0)
    assert wind.velocity(0.3).shape == (2,)
    assert wind.velocity(np.float64(0.3)).shape == (2,)
    assert wind.velocity(np.array(0.3)).shape == (2,)
    assert wind.velocity([0.1, 0.2, 0.3]).shape == (3, 2)
    assert wind.velocity(np.empty(0)).shape == (0, 2)
    t = np.linspace(0.0, 10.0, 24).reshape(2, 3, 4)
    w = wind.velocity(t)
    assert w.shape == (2, 3, 4, 2)
    np.testing.assert_array_equal(w[1, 2, 3], wind.velocity(t[1, 2, 3]))
    np.testing.assert_array_equal(w.reshape(-1, 2), wind.velocity(t.reshape(-1)))


@pytest.mark.parametrize("spec", ALL_SPECS)
def test_scalar_calls_give_the_same_bits_as_array_calls(spec: str) -> None:
    for clip in (None, (0.4, 0.2)):
        wind = make_wind(spec, seed=8, duration=10.0, clip=clip)
        random_t = np.random.default_rng(3).uniform(0.0, wind.horizon, 300)
        t = np.concatenate([random_t, np.arange(1001) * 0.01, [wind.horizon]])
        scalars = np.array([wind.velocity(float(x)) for x in t])
        np.testing.assert_array_equal(scalars, wind.velocity(t))
        np.testing.assert_array_equal(wind.velocity(3), wind.velocity(np.array([3.0]))[0])


@pytest.mark.parametrize("spec", ALL_SPECS)
def test_velocity_is_deterministic_and_returns_a_new_array(spec: str) -> None:
    wind = make_wind(spec, seed=4, duration=10.0)
    t = np.linspace(0.0, 10.0, 101)
    first = wind.velocity(t)
    first[:] = 99.0
    np.testing.assert_array_equal(wind.velocity(t), make_wind(spec, seed=4, duration=10.0).velocity(t))
    assert not np.any(wind.velocity(t) == 99.0)


@pytest.mark.parametrize("spec", ALL_SPECS)
def test_times_outside_the_horizon_are_config_errors(spec: str) -> None:
    wind = make_wind(spec, duration=2.0, sample_time=0.01)
    assert 2.01 - 1e-12 <= wind.horizon <= 2.02
    wind.velocity([0.0, 2.0, wind.horizon])
    for bad in (-1e-9, wind.horizon + 1e-6, math.nan, math.inf):
        with pytest.raises(ConfigError, match="outside"):
            wind.velocity(np.array([0.5, bad]))
    for t0, t1 in ((-1.0, 1.0), (1.0, 0.5), (0.0, 3.0)):
        with pytest.raises(ConfigError, match="max_abs"):
            wind.max_abs(t0, t1)


@pytest.mark.parametrize("spec", ALL_SPECS)
def test_max_abs_and_bound_agree_with_dense_evaluation(spec: str) -> None:
    wind = make_wind(spec, seed=2, duration=12.0, sample_time=0.02)
    rng = np.random.default_rng(0)
    intervals = [(0.0, 12.0), (0.0, 0.0), (3.01, 3.01)] + [tuple(sorted(rng.uniform(0.0, 12.0, 2))) for _ in range(15)]
    bound = wind.spec.bound()
    for t0, t1 in intervals:
        # The grid instants in [t0, t1], their midpoints, and the ends: every breakpoint of the
        # piecewise kinds is in it, so for them the dense maximum is the maximum.
        k = np.arange(math.ceil(t0 / 0.02), math.floor(t1 / 0.02) + 1)
        dense_t = np.unique(np.concatenate([[t0, t1], np.linspace(t0, t1, 4001), k * 0.02, (k + 0.5) * 0.02]))
        dense_t = dense_t[(dense_t >= t0) & (dense_t <= t1)]
        dense = np.abs(wind.velocity(dense_t)).max()
        exact = wind.max_abs(t0, t1)
        if wind.spec.kind == "sine":
            # A peak lies within half a dense step d of a dense point: |sin| >= 1 - (pi d / P)^2 / 2.
            step = (t1 - t0) / 4000
            assert dense - 1e-12 <= exact <= dense + 2.0 * (math.pi * step / 3.0) ** 2 / 2 + 1e-12
        else:
            np.testing.assert_allclose(exact, dense, rtol=0, atol=1e-14)
        if bound is not None:
            assert exact <= max(bound) + 1e-15
    if wind.spec.kind in ("none", "constant", "sine"):  # the bound is attained within 12 s
        np.testing.assert_allclose(wind.max_abs(0.0, 12.0), max(bound), rtol=0, atol=1e-12)


@pytest.mark.parametrize("spec", ALL_SPECS)
def test_clipped_clips_each_axis_and_keeps_the_path(spec: str) -> None:
    wind = make_wind(spec, seed=3, duration=10.0)
    t = np.linspace(0.0, 10.0, 2001)
    bound = (0.3, 0.7)
    clipped = wind.clipped(bound)
    np.testing.assert_array_equal(clipped.velocity(t), np.clip(wind.velocity(t), [-0.3, -0.7], [0.3, 0.7]))
    assert clipped.clip == bound and wind.clip is None  # the original is unchanged
    assert clipped.spec == wind.spec and clipped.seed == wind.seed
    np.testing.assert_array_equal(make_wind(spec, seed=3, duration=10.0, clip=bound).velocity(t), clipped.velocity(t))
    twice = clipped.clipped((0.5, 0.1))
    assert twice.clip == (0.3, 0.1)
    np.testing.assert_array_equal(twice.velocity(t), np.clip(wind.velocity(t), [-0.3, -0.1], [0.3, 0.1]))
    for t0, t1 in ((0.0, 10.0), (2.5, 2.6), (7.0, 9.5)):
        per_axis = np.abs(wind.velocity(np.linspace(t0, t1, 5001))).max(axis=0)
        dense = float(np.minimum(per_axis, [0.3, 0.1]).max())
        assert dense - 1e-12 <= twice.max_abs(t0, t1) <= dense + 1e-5
    for bad in ((-0.1, 1.0), (1.0,), (math.nan, 1.0), "ab", 1.0):
        with pytest.raises(ConfigError, match="clip"):
            wind.clipped(bad)  # type: ignore[arg-type]


@pytest.mark.parametrize("spec", ALL_SPECS)
def test_rotorpy_adapter_returns_the_wind_with_zero_vertical(spec: str) -> None:
    wind = make_wind(spec, seed=6, duration=5.0)
    adapter = wind.rotorpy()
    for t in (0.0, 0.013, 1.0, 4.99):
        out = adapter.update(t, np.array([1.0, 2.0, 3.0]))
        assert out.shape == (3,)
        np.testing.assert_array_equal(out, [*wind.velocity(t), 0.0])


def test_as_dict_is_json_and_records_the_options() -> None:
    wind = make_wind("steps:1", seed=7, duration=3.0, clip=(0.5, 0.5), vertices=True)
    record = json.loads(json.dumps(wind.as_dict()))
    assert record == {
        "wind": "steps:1",
        "wind_seed": 7,
        "wind_clip_mps": [0.5, 0.5],
        "wind_options": {"vertices": True, "hold_min": 0.5, "hold_max": 3.0},
    }


@pytest.mark.parametrize(
    ("spec", "kwargs", "match"),
    [
        ("sine:1,2", {"vertices": True}, "do not apply"),
        ("steps:1", {"altitude": 10.0}, "do not apply"),
        ("steps:1", {"vertices": 1}, "vertices"),
        ("steps:1", {"hold_min": 0.0}, "hold_min"),
        ("steps:1", {"hold_min": 2.0, "hold_max": 1.0}, "hold_max"),
        ("steps:1", {"hold_min": 0.2, "hold_max": 0.4, "sample_time": 1.0}, "no whole number"),
        ("dryden:1", {"airspeed": 0.0}, "airspeed"),
        ("dryden:1", {"altitude": 1.0}, "altitude"),
        ("dryden:1", {"altitude": 400.0}, "altitude"),
        ("dryden:1", {"altitude": "10"}, "altitude"),
        ("none", {"seed": -1}, "seed"),
        ("none", {"seed": 1.5}, "seed"),
        ("none", {"seed": True}, "seed"),
        ("none", {"duration": 0.0}, "duration"),
        ("none", {"duration": math.nan}, "duration"),
        ("none", {"sample_time": -0.01}, "sample_time"),
    ],
)
def test_bad_make_wind_arguments_are_config_errors(spec: str, kwargs: dict, match: str) -> None:
    kwargs = {"duration": 5.0, **kwargs}
    with pytest.raises(ConfigError, match=match):
        make_wind(spec, **kwargs)


def test_importing_wind_imports_no_rotorpy() -> None:
    code = "import sys, refgov.flight.wind; assert not any(m.startswith('rotorpy') for m in sys.modules)"
    subprocess.run([sys.executable, "-c", code], check=True)


# --------------------------------------------------------------------------------------------
# constant, sine, steps against their definitions
# --------------------------------------------------------------------------------------------


def test_constant_and_none() -> None:
    t = np.linspace(0.0, 3.0, 7)
    constant = make_wind("constant:1.5,-0.5", duration=3.0)
    np.testing.assert_array_equal(constant.velocity(t), np.tile([1.5, -0.5], (7, 1)))
    np.testing.assert_array_equal(make_wind("none", duration=3.0).velocity(t), np.zeros((7, 2)))


def test_sine_is_its_definition() -> None:
    amplitude, period = 2.0, 3.0
    wind = make_wind(f"sine:{amplitude},{period}", duration=20.0)
    t = np.random.default_rng(1).uniform(0.0, 20.0, 500)
    w = wind.velocity(t)
    np.testing.assert_allclose(w[:, 0], amplitude * np.sin(2 * np.pi * t / period), rtol=0, atol=1e-12)
    np.testing.assert_allclose(w[:, 1], amplitude * np.cos(2 * np.pi * t / period), rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.hypot(w[:, 0], w[:, 1]), amplitude, rtol=1e-12)  # constant speed
    np.testing.assert_allclose(wind.velocity([0.0, period / 4]), [[0.0, amplitude], [amplitude, 0.0]], atol=1e-12)
    # An interval with no peak of either axis: the maximum is at an end.
    np.testing.assert_allclose(
        wind.max_abs(0.05 * period, 0.2 * period),
        amplitude * max(math.cos(2 * math.pi * 0.05), math.sin(2 * math.pi * 0.2)),
        rtol=1e-12,
    )


def _pieces(column: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start indices and values of the constant pieces of a per-sample column."""
    starts = np.concatenate([[0], np.flatnonzero(np.diff(column) != 0.0) + 1])
    return starts, column[starts]


def test_steps_change_only_at_samples_hold_their_range_and_stay_within_max() -> None:
    w_max, dt = 1.2, 0.01
    wind = make_wind(f"steps:{w_max}", seed=11, duration=1500.0, sample_time=dt)
    assert isinstance(wind, StepWind)
    grid = wind.grid_values
    k = np.arange(grid.shape[0])
    assert np.abs(grid).max() <= w_max
    # Constant on [k dt, (k + 1) dt): the value read anywhere in a sample is the sample's.
    for frac in (0.0, 0.25, 0.5, 0.999):
        np.testing.assert_array_equal(wind.velocity(np.minimum((k + frac) * dt, wind.horizon)), grid)
    # Sample instants computed by accumulating dt (as RotorPy does) still read sample k.
    t_sum = np.cumsum(np.full(grid.shape[0] - 1, dt))
    np.testing.assert_array_equal(wind.velocity(t_sum), grid[1:])
    k_min, k_max = wind.hold_samples
    assert (k_min, k_max) == (50, 300)  # 0.5 s and 3 s at 10 ms
    starts_x = None
    for axis in range(2):
        starts, values = _pieces(grid[:, axis])
        holds = np.diff(starts)  # complete pieces (the last one is cut by the horizon)
        assert holds.min() >= k_min and holds.max() <= k_max
        # Hold lengths: discrete uniform on k_min..k_max; its mean within N_SE standard errors.
        sd = math.sqrt(((k_max - k_min + 1) ** 2 - 1) / 12)
        assert abs(holds.mean() - (k_min + k_max) / 2) <= N_SE * sd / math.sqrt(holds.size)
        # Values uniform on [-MAX, MAX]: Kolmogorov-Smirnov (p is uniform under the model).
        assert scipy.stats.kstest(values, scipy.stats.uniform(-w_max, 2 * w_max).cdf).pvalue > 1e-4
        if starts_x is None:
            starts_x = starts
    assert not np.array_equal(starts_x, _pieces(grid[:, 1])[0])  # the axes switch independently


def test_steps_respect_another_sample_time_and_hold_range() -> None:
    dt = 0.02
    wind = make_wind("steps:1", seed=2, duration=200.0, sample_time=dt, hold_min=0.1, hold_max=0.3)
    assert wind.hold_samples == (5, 15)
    for axis in range(2):
        holds = np.diff(_pieces(wind.grid_values[:, axis])[0])
        assert holds.min() >= 5 and holds.max() <= 15
    t = np.linspace(0.0, 200.0, 100001)
    changes = t[1:][np.any(np.diff(wind.velocity(t), axis=0) != 0.0, axis=1)]
    # A change between t[i] and t[i+1] means a sample instant lies in (t[i], t[i+1]].
    step = t[1] - t[0]
    assert np.all(np.floor(changes / dt + 1e-9) * dt > changes - step - 1e-9)


def test_steps_vertices_draw_only_plus_and_minus_max() -> None:
    wind = make_wind("steps:0.8", seed=5, duration=100.0, vertices=True)
    grid = wind.grid_values
    assert set(np.unique(grid)) == {-0.8, 0.8}
    assert wind.max_abs(0.0, 100.0) == 0.8 == max(wind.spec.bound())


@pytest.mark.parametrize("spec", ["steps:1", "dryden:1,2,-1"])
def test_same_seed_same_path_other_seed_other_path_longer_duration_extends_it(spec: str) -> None:
    a = make_wind(spec, seed=5, duration=30.0).grid_values
    np.testing.assert_array_equal(a, make_wind(spec, seed=5, duration=30.0).grid_values)
    assert not np.array_equal(a, make_wind(spec, seed=6, duration=30.0).grid_values)
    longer = make_wind(spec, seed=5, duration=90.0).grid_values
    np.testing.assert_array_equal(longer[: a.shape[0]], a)


# --------------------------------------------------------------------------------------------
# Dryden: model formulas, filters, discretisation
# --------------------------------------------------------------------------------------------


def test_dryden_scale_length_and_intensity() -> None:
    for h_m in (3.048, 10.0, 50.0, 304.8):
        h_ft = h_m / FOOT_M
        expected_ft = h_ft / (0.177 + 0.000823 * h_ft) ** 1.2
        np.testing.assert_allclose(dryden_scale_length(h_m), expected_ft * 0.3048, rtol=1e-12)
        # sigma_u / sigma_w = (L_u / L_w)^(1/3) with L_w = h: the exponents 0.4 and 1.2 of the
        # model give the same dissipation rate sigma^3 / L on all axes.
        sigma_w = 0.1 * 12.0
        np.testing.assert_allclose(
            (dryden_intensity(12.0, h_m) / sigma_w) ** 3, dryden_scale_length(h_m) / h_m, rtol=1e-12
        )
    # At 1000 ft the low-altitude model meets the isotropic one: L_u = h, sigma_u = sigma_w.
    np.testing.assert_allclose(dryden_scale_length(1000 * FOOT_M), 1000 * FOOT_M, rtol=1e-12)
    np.testing.assert_allclose(dryden_intensity(10.0, 1000 * FOOT_M), 1.0, rtol=1e-12)
    levels = [DRYDEN_W20_MPS[k] for k in ("light", "moderate", "severe")]
    np.testing.assert_allclose(np.array(levels) / levels[0], [1.0, 2.0, 3.0], rtol=1e-15)
    np.testing.assert_allclose(KNOT_MPS * 3600.0, 1852.0, rtol=1e-15)  # one nautical mile per hour
    for bad in (3.0, 305.0, math.nan):
        with pytest.raises(ConfigError, match="altitude"):
            dryden_scale_length(bad)
    with pytest.raises(ConfigError, match="w20"):
        dryden_intensity(-1.0, 10.0)


def _h_u(s: complex, sigma: float, L: float, V: float) -> complex:
    return sigma * math.sqrt(2 * L / (math.pi * V)) / (1 + (L / V) * s)


def _h_v(s: complex, sigma: float, L: float, V: float) -> complex:
    return sigma * math.sqrt(L / (math.pi * V)) * (1 + math.sqrt(3) * (L / V) * s) / (1 + (L / V) * s) ** 2


def _rho_u(lag: np.ndarray, tau: float) -> np.ndarray:
    return np.exp(-np.abs(lag) / tau)


def _rho_v(lag: np.ndarray, tau: float) -> np.ndarray:
    x = np.abs(lag) / tau  # x = V lag / L
    return (1 - x / 2) * np.exp(-x)


SIGMA, L_TEST, V_TEST = 0.7, 40.0, 8.0


def test_dryden_filters_are_sqrt_pi_times_the_handbook_transfer_functions() -> None:
    lon, lat = dryden_state_space(SIGMA, L_TEST, V_TEST)
    for (A, B, C), h in ((lon, _h_u), (lat, _h_v)):
        for omega in (0.0, 0.03, 0.2, 1.0, 7.0):
            s = 1j * omega
            realised = C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B[:, 0])
            np.testing.assert_allclose(realised, math.sqrt(math.pi) * h(s, SIGMA, L_TEST, V_TEST), rtol=1e-12)
        # The handbook's normalisation: int_0^inf |H(j w)|^2 dw = sigma^2 ...
        spectrum, _ = scipy.integrate.quad(lambda w: abs(h(1j * w, SIGMA, L_TEST, V_TEST)) ** 2, 0, np.inf)
        np.testing.assert_allclose(spectrum, SIGMA**2, rtol=1e-8)
        # ... so unit-intensity noise through sqrt(pi) H has variance sigma^2.
        P = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
        np.testing.assert_allclose(C @ P @ C, SIGMA**2, rtol=1e-12)


def test_van_loan_discretisation_is_exact() -> None:
    dt = 0.37
    tau = L_TEST / V_TEST
    lon, lat = dryden_state_space(SIGMA, L_TEST, V_TEST)
    Ad, Qd = exact_discretisation(lon[0], lon[1], dt)  # the AR(1) of the first-order longitudinal filter
    a = math.exp(-dt / tau)
    np.testing.assert_allclose(Ad, [[a]], rtol=1e-13)
    np.testing.assert_allclose(Qd, [[SIGMA**2 * (1 - a**2)]], rtol=1e-12)
    for A, B, C, rho in ((*lon, _rho_u), (*lat, _rho_v)):
        Ad, Qd = exact_discretisation(A, B, dt)
        np.testing.assert_allclose(Ad, scipy.linalg.expm(A * dt), rtol=1e-13, atol=1e-15)
        integral, _ = scipy.integrate.quad_vec(
            lambda s: scipy.linalg.expm(A * s) @ B @ B.T @ scipy.linalg.expm(A.T * s), 0.0, dt,
            epsabs=1e-15, epsrel=1e-12,
        )
        np.testing.assert_allclose(Qd, integral, rtol=1e-10, atol=1e-15)
        P_cont = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
        P_disc = scipy.linalg.solve_discrete_lyapunov(Ad, Qd)
        np.testing.assert_allclose(P_disc, P_cont, rtol=1e-10, atol=1e-14)
        # The sampled autocovariance C Ad^k P C^T is the continuous one at every lag k dt.
        lags = np.arange(60)
        sampled = [C @ np.linalg.matrix_power(Ad, int(k)) @ P_disc @ C for k in lags]
        np.testing.assert_allclose(sampled, SIGMA**2 * rho(lags * dt, tau), rtol=1e-9, atol=1e-13)


@pytest.mark.parametrize("steps_per_tau", [1e-4, 0.3, 1.0, 50.0, 300.0])
def test_discretisation_keeps_the_stationary_law_for_any_step(steps_per_tau: float) -> None:
    # dt = tau * steps_per_tau: short steps (near-singular Qd) and long ones (where a single
    # Van Loan exponential would overflow its e^{-A dt} block).
    tau = L_TEST / V_TEST
    dt = steps_per_tau * tau
    a = math.exp(-dt / tau)
    for A, B, C in dryden_state_space(SIGMA, L_TEST, V_TEST):
        Ad, Qd = exact_discretisation(A, B, dt)
        np.testing.assert_allclose(Ad, scipy.linalg.expm(A * dt), rtol=1e-12, atol=1e-300)
        P = scipy.linalg.solve_discrete_lyapunov(Ad, Qd)
        np.testing.assert_allclose(P, scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T), rtol=1e-9, atol=1e-13)
        np.testing.assert_allclose(C @ P @ C, SIGMA**2, rtol=1e-9)
        assert np.linalg.eigvalsh(Qd).min() >= 0.0
    # The lateral cascade has the closed form Ad = e^{-dt/tau} [[1, 0], [dt/tau, 1]].
    Ad, _ = exact_discretisation(*dryden_state_space(SIGMA, L_TEST, V_TEST)[1][:2], dt)
    np.testing.assert_allclose(Ad, a * np.array([[1.0, 0.0], [dt / tau, 1.0]]), rtol=1e-12, atol=1e-300)


def test_dryden_wind_geometry_airspeed_and_interpolation() -> None:
    wind = make_wind("dryden:0.5,6,-8", seed=3, duration=60.0, sample_time=0.05)
    assert isinstance(wind, DrydenWind)
    assert wind.airspeed == 10.0  # |mean| = 10 m/s > the default 5 m/s
    np.testing.assert_allclose(wind.longitudinal, (0.6, -0.8), rtol=1e-15)
    np.testing.assert_allclose(wind.scale_length, dryden_scale_length(10.0), rtol=0)
    np.testing.assert_allclose(wind.time_constant, wind.scale_length / 10.0, rtol=1e-15)
    gusts = wind.gust_components
    e_lon, e_lat = np.array([0.6, -0.8]), np.array([0.8, 0.6])
    np.testing.assert_allclose(
        wind.grid_values, [6.0, -8.0] + gusts[:, :1] * e_lon + gusts[:, 1:] * e_lat, rtol=0, atol=1e-13
    )
    grid_t, grid_w = wind.grid_times, wind.grid_values
    np.testing.assert_array_equal(wind.velocity(grid_t), grid_w)
    theta = 0.3
    np.testing.assert_allclose(
        wind.velocity(grid_t[:-1] + theta * 0.05), (1 - theta) * grid_w[:-1] + theta * grid_w[1:], rtol=0, atol=1e-12
    )
    calm = make_wind("dryden:0.5", duration=10.0, airspeed=7.0, altitude=20.0)
    assert calm.airspeed == 7.0 and calm.longitudinal == (1.0, 0.0)
    np.testing.assert_allclose(calm.time_constant, dryden_scale_length(20.0) / 7.0, rtol=1e-15)
    np.testing.assert_array_equal(calm.grid_values, calm.gust_components)  # no mean: u = w_x, v = w_y


# --------------------------------------------------------------------------------------------
# Dryden: statistics of a long seeded sample
# --------------------------------------------------------------------------------------------

STEPS_PER_TAU = 20
N_TAU = 5000


@pytest.fixture(scope="module")
def long_dryden() -> DrydenWind:
    """A 5000-correlation-time sample, 20 samples per tau = L/V (about 67 s at the defaults)."""
    tau = dryden_scale_length(10.0) / 5.0
    wind = make_wind("dryden:0.9", seed=2024, duration=N_TAU * tau, sample_time=tau / STEPS_PER_TAU)
    assert isinstance(wind, DrydenWind)
    return wind


def _autocorrelation(series: np.ndarray, lags: np.ndarray) -> np.ndarray:
    """Normalised sample autocorrelation about the known mean 0."""
    energy = series @ series
    return np.array([series[: series.size - k] @ series[k:] / energy for k in lags])


def _bartlett_variance(rho: np.ndarray, k: int, n: int) -> float:
    """Bartlett's large-sample variance of r_k; ``rho`` holds rho_0 .. rho_M (negligible after)."""
    full = np.concatenate([rho[:0:-1], rho])  # rho_{-M} .. rho_M
    m0 = rho.size - 1

    def at(j: np.ndarray) -> np.ndarray:
        out = np.zeros(j.shape)
        ok = np.abs(j) <= m0
        out[ok] = full[j[ok] + m0]
        return out

    m = np.arange(-m0, m0 + 1)
    terms = at(m) ** 2 + at(m + k) * at(m - k) - 4 * rho[k] * at(m) * at(m - k) + 2 * at(m) ** 2 * rho[k] ** 2
    return float(terms.sum() / n)


@pytest.mark.parametrize(("axis", "rho"), [(0, _rho_u), (1, _rho_v)])
def test_dryden_sample_has_the_rms_and_autocorrelation_of_the_model(
    long_dryden: DrydenWind, axis: int, rho
) -> None:  # noqa: ANN001 - rho is one of the two functions above
    series = long_dryden.grid_values[:, axis]
    n, dt, tau = series.size, long_dryden.sample_time, long_dryden.time_constant
    theory = rho(np.arange(40 * STEPS_PER_TAU) * dt, tau)  # rho_k, negligible after 40 tau

    # RMS: for a Gaussian process, Var(mean square) = (2/N) sum_k gamma_k^2 (large N), so the RMS
    # has standard error sigma/2 sqrt((2/N) sum_k rho_k^2), about 0.7 % here.
    rms = math.sqrt(series @ series / n)
    se_rms = 0.9 / 2 * math.sqrt(2 / n * (2 * (theory**2).sum() - 1))
    assert abs(rms - 0.9) <= N_SE * se_rms

    # Normalised autocorrelation at 1/4, 1/2, 1 and 2 tau, each within N_SE of Bartlett's standard error.
    lags = np.array([5, 10, 20, 40])
    sample = _autocorrelation(series, lags)
    for k, r in zip(lags, sample):
        assert abs(r - theory[k]) <= N_SE * math.sqrt(_bartlett_variance(theory, int(k), n)), (k, r, theory[k])

    # Correlation length: the lag where the sample autocorrelation falls to 1/e (linear between
    # lags), against the model's. Delta method: SE(lag) = SE(r) / |rho'(lag)|; the linear
    # interpolation adds at most dt^2 max|rho''| / (8 |rho'|).
    true_lag = scipy.optimize.brentq(lambda s: float(rho(np.array(s), tau)) - math.exp(-1), 0.0, 2 * tau)
    k_true = int(true_lag / dt)
    r = _autocorrelation(series, np.arange(2 * k_true + 2))
    i = int(np.flatnonzero(r <= math.exp(-1))[0])
    sample_lag = dt * (i - 1 + (r[i - 1] - math.exp(-1)) / (r[i - 1] - r[i]))
    h = 1e-4 * tau
    slope = abs(float(rho(np.array(true_lag + h), tau) - rho(np.array(true_lag - h), tau)) / (2 * h))
    curvature = 2.0 / tau**2  # |rho_u''| = e^-x / tau^2, |rho_v''| = |2 - x/2| e^-x / tau^2 <= 2 / tau^2
    tolerance = N_SE * math.sqrt(_bartlett_variance(theory, k_true, n)) / slope + dt**2 * curvature / (8 * slope)
    assert abs(sample_lag - true_lag) <= tolerance, (sample_lag, true_lag, tolerance)


def test_dryden_world_axes_have_rms_sigma_and_the_given_mean() -> None:
    tau = dryden_scale_length(10.0) / 10.0  # V = |mean| = 10 m/s
    wind = make_wind("dryden:0.6,-6,8", seed=99, duration=3000 * tau, sample_time=tau / 10)
    grid = wind.grid_values - [-6.0, 8.0]
    n = grid.shape[0]
    lag_t = np.arange(400) * wind.sample_time
    for axis in range(2):
        # Each world axis mixes u and v: rho = cos^2 rho_u + sin^2 rho_v (0.36 and 0.64 here).
        e = wind.longitudinal[axis]
        rho = e**2 * _rho_u(lag_t, tau) + (1 - e**2) * _rho_v(lag_t, tau)
        sum_rho, sum_rho2 = 2 * rho.sum() - 1, 2 * (rho**2).sum() - 1
        # Sample mean: Var = (sigma^2 / N) sum_k rho_k; RMS about the mean as above.
        assert abs(grid[:, axis].mean()) <= N_SE * 0.6 * math.sqrt(sum_rho / n)
        rms = math.sqrt(grid[:, axis] @ grid[:, axis] / n)
        assert abs(rms - 0.6) <= N_SE * 0.6 / 2 * math.sqrt(2 * sum_rho2 / n)


# --------------------------------------------------------------------------------------------
# RotorPy's own classes
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("spec", ["none", "constant:1.5,-0.5", "sine:2,3", "sine:0.4,0.7"])
def test_rotorpy_classes_equal_our_wind(spec: str) -> None:
    default_winds = pytest.importorskip("rotorpy.wind.default_winds")
    theirs = rotorpy_wind_from_spec(spec)
    expected_class = {"none": "NoWind", "constant": "ConstantWind", "sine": "SinusoidWind"}[spec.split(":")[0]]
    assert isinstance(theirs, getattr(default_winds, expected_class))
    ours = make_wind(spec, duration=30.0)
    position = np.array([0.3, -1.0, 2.0])
    for t in np.linspace(0.0, 30.0, 301):
        out = np.asarray(theirs.update(t, position), dtype=float)
        np.testing.assert_allclose(out[:2], ours.velocity(t), rtol=0, atol=1e-12)
        assert out[2] == 0.0
    assert "rotorpy.wind.dryden_winds" not in sys.modules and "torch" not in sys.modules


@pytest.mark.parametrize("spec", ["steps:1", "dryden:1"])
def test_rotorpy_has_no_class_for_the_random_kinds(spec: str) -> None:
    with pytest.raises(ConfigError, match=r"rotorpy\(\)"):
        rotorpy_wind_from_spec(spec)


def test_dryden_starts_in_its_stationary_distribution() -> None:
    # w(0) over independent seeds: RMS sigma per axis (a start from rest would give 0). For n
    # Gaussian draws the sample RMS has standard error sigma / sqrt(2 n).
    n = 400
    first = np.array([make_wind("dryden:0.9", seed=s, duration=0.05).grid_values[0] for s in range(n)])
    rms = np.sqrt((first**2).mean(axis=0))
    np.testing.assert_allclose(rms, 0.9, rtol=0, atol=N_SE * 0.9 / math.sqrt(2 * n))
