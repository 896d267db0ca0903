"""The exported C on the host: same answers as Python, sound float32, flights, bad input, cost."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from refgov.export.build import CompileError, compile_host, c_governor
from refgov.export.c import SOURCE_NAME
from refgov.export.verify import (
    build_host_replay,
    callgrind_instructions,
    exactly_admissible,
    model_step,
)
from refgov.flight.policies import envelope_governor
from refgov.quadrotor.scenarios import get_scenario
from refgov.flight.simulation import simulate

#: float32 references may differ from the float64 model of the same tables by this (m/s): the
#: rows' float32 rounding (~1e-6 of their terms) moved through a crossing's slope.
FLOAT32_MODEL_ATOL = 1e-3

#: ... and a float32-governed flight's references from the float64 flight's (m/s): the float32
#: rows are tightened by their rounding bound (up to ~1e-4 on unit rows), which the binding
#: rows' slopes turn into references this close.
FLOAT32_FLIGHT_ATOL = 2e-3


def test_replay_has_at_least_ten_thousand_states(replay) -> None:  # noqa: ANN001
    assert len(replay.inputs) >= 10_000
    assert (replay.source == "flight").sum() >= 7_000


@pytest.mark.parametrize("lifting, every", [("full", 1), ("minimal", 2)])
def test_float64_c_equals_the_python_governor(lifting: str, every: int, designs, compiled,
                                              replay) -> None:  # noqa: ANN001
    """The states (all of them for the full lifting) against the compiled (numba) governor,
    every 8th against the NumPy one."""
    c = compiled(lifting, "float64")
    governors = {b: designs[lifting].reference_governor(backend=b) for b in ("numba", "numpy")}
    admissible = 0
    for k, (x, v_prev, v_nom) in enumerate(zip(replay.x[::every], replay.v_prev[::every],
                                               replay.v_nom[::every])):
        v, kappa, ok = c.step_trusted(x, v_prev, v_nom)
        for name, governor in governors.items():
            if name == "numpy" and k % 8:
                continue
            v_py, kappa_py, ok_py = governor.step_trusted(x, v_prev, v_nom)
            assert ok == ok_py
            np.testing.assert_allclose(v, v_py, rtol=0.0, atol=1e-9)
            assert kappa == pytest.approx(kappa_py, rel=0.0, abs=1e-9)
        admissible += ok
    assert 0.2 * len(replay.inputs) / every < admissible < len(replay.inputs) / every  # both occur


@pytest.mark.parametrize("lifting, every", [("minimal", 1), ("full", 3)])
def test_float32_c_follows_the_float64_model_of_its_tables(lifting: str, every: int, exports,
                                                          compiled, replay) -> None:  # noqa: ANN001
    """The states (all of them for the minimal lifting) against the exported algorithm run in
    float64 on the same tables."""
    export, c = exports(lifting, "float32"), compiled(lifting, "float32")
    flips = []
    agreed = 0
    for x, v_prev, v_nom in zip(replay.x[::every], replay.v_prev[::every], replay.v_nom[::every]):
        # the model reads the inputs the C code reads: rounded to float32
        x32, vp32, vn32 = (np.asarray(a, np.float32).astype(float) for a in (x, v_prev, v_nom))
        model = model_step(export, x32, vp32, vn32)
        v, kappa, ok = c.step_trusted(x, v_prev, v_nom)
        if ok != model.admissible:
            flips.append(model.margin)
            continue
        agreed += ok
        np.testing.assert_allclose(v, model.v, rtol=0.0, atol=FLOAT32_MODEL_ATOL)
    # a decision may only differ where float32 rounding can flip it: rows within 1e-5 of bounds
    assert all(abs(m) < 1e-5 for m in flips), flips[:5]
    assert agreed > 0.2 * len(replay.inputs) / every


@pytest.mark.parametrize("lifting", ["full", "minimal"])
def test_float32_admissible_answers_are_admissible_in_exact_arithmetic(
    lifting: str, designs, compiled, replay  # noqa: ANN001
) -> None:
    design, c = designs[lifting], compiled(lifting, "float32")
    points = []
    for x, v_prev, v_nom in zip(replay.x, replay.v_prev, replay.v_nom):
        v, _, ok = c.step_trusted(x, v_prev, v_nom)
        if ok:  # the pair the C code vouches for: its own float32 inputs and answer
            points.append(np.insert(np.float32(x).astype(float), [3, 6], v))
    points = np.array(points)
    assert len(points) > 3_000
    assert np.all(exactly_admissible(design.Z.H, design.Z.h, design.Z.exponents, points))


@pytest.mark.parametrize("lifting", ["full", "minimal"])
def test_float32_admissibility_is_sound_near_the_boundary(lifting: str, designs, compiled,
                                                           replay) -> None:  # noqa: ANN001
    """Points straddling the exact boundary (bisected in float64 along rays from admissible
    flight points): every one the float32 test accepts is exactly admissible."""
    design, c = designs[lifting], compiled(lifting, "float32")
    governor = design.reference_governor()
    rng = np.random.default_rng(21)
    flights = np.flatnonzero(replay.source == "flight")
    near = []
    for k in rng.choice(flights, 600, replace=False):
        x, v = replay.x[k], replay.v_prev[k]
        z = governor.compose(x, v)
        if not governor.is_admissible(z):
            continue
        direction = rng.normal(size=8) * np.array([1, 0.05, 1, 1, 1, 0.05, 1, 1])
        low, high = 0.0, 4.0
        if governor.is_admissible(z + high * direction):
            continue
        for _ in range(50):
            middle = 0.5 * (low + high)
            low, high = (middle, high) if governor.is_admissible(z + middle * direction) else (low, middle)
        for step in low * (1.0 + np.linspace(-2e-4, 2e-4, 9)):
            near.append(np.float32(z + step * direction).astype(float))
    near = np.array(near)
    accepted = np.array([c.is_admissible(np.delete(p, [3, 7]), p[[3, 7]]) for p in near])
    assert accepted.sum() > 1_000 and (~accepted).sum() > 1_000  # both sides are exercised
    exact = exactly_admissible(design.Z.H, design.Z.h, design.Z.exponents, near)
    assert np.all(exact[accepted])
    assert not np.all(exact[~accepted])  # some points were admissible yet refused: the margin


def _fly(design, scenario: str, backend: str, python_backend: str | None = None):  # noqa: ANN001, ANN202
    spec = get_scenario(scenario)
    policy = envelope_governor(design, backend=backend)
    if python_backend is not None:
        policy._governor = design.reference_governor(backend=python_backend)
    flight = simulate(design.params, spec.trajectory(), spec.initial_state(design.params),
                      spec.duration, policy, scenario=scenario)
    return flight, policy


def test_float64_c_flight_equals_the_numpy_backend(designs) -> None:  # noqa: ANN001
    design = designs["full"]
    flight_c, _ = _fly(design, "paper-c", "c")
    flight_np, _ = _fly(design, "paper-c", "numpy")
    np.testing.assert_allclose(flight_c.v, flight_np.v, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(flight_c.s, flight_np.s, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(flight_c.kappa, flight_np.kappa, rtol=0.0, atol=1e-9)


@pytest.mark.parametrize("lifting, scenario", [("minimal", "paper-c"), ("full", "paper-b")])
def test_float32_c_flight_stays_in_the_envelope_near_the_float64_flight(
    lifting: str, scenario: str, designs  # noqa: ANN001
) -> None:
    design = designs[lifting]
    flight32, policy = _fly(design, scenario, "c-float32")
    flight64, _ = _fly(design, scenario, "c")
    summary = flight32.summary_metrics()
    assert summary["violations"] == 0
    assert summary["max_abs_pitch_deg"] <= np.degrees(design.params.theta_max)
    assert summary["min_rotor_thrust_N"] >= 0.0
    assert summary["max_rotor_thrust_N"] <= design.params.T_max
    np.testing.assert_allclose(flight32.v, flight64.v, rtol=0.0, atol=FLOAT32_FLIGHT_ATOL)
    assert np.abs(flight32.v - flight64.v).max() > 0.0  # the float32 rounding is there
    assert policy.inadmissible_steps <= 10  # only right after a start on the boundary


def test_c_backend_refuses_bisection(designs) -> None:  # noqa: ANN001
    from refgov.base.errors import ConfigError

    with pytest.raises(ConfigError, match="exact"):
        c_governor(designs["minimal"], "c", kappa_method="bisection")
    with pytest.raises(ConfigError, match="backend"):
        c_governor(designs["minimal"], "c-float16")


def test_compile_errors_carry_the_diagnostics(tmp_path: Path, host_cc) -> None:  # noqa: ANN001
    bad = tmp_path / "bad.c"
    bad.write_text("int f(void) { return undefined_name; }\n")
    with pytest.raises(CompileError, match="undefined_name"):
        compile_host([bad], tmp_path / "bad.o", ("-c",))


NONFINITE_DRIVER = Path(__file__).with_name("nonfinite_driver.c")


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_nonfinite_inputs_give_the_fallback_under_sanitizers(
    precision: str, exports, tmp_path: Path, host_cc  # noqa: ANN001
) -> None:
    """NaN and infinity in every input (and huge finite values), built with ASan and UBSan:
    kappa = 0, not admissible, v = beta v_prev (0 where v_prev is not finite), no bad access."""
    import subprocess

    export = exports("minimal", precision)
    (tmp_path / "refgov_governor.h").write_text(export.header)
    (tmp_path / SOURCE_NAME).write_text(export.source)
    program = tmp_path / "nonfinite"
    flags = ("-std=c99", "-O0", "-g", "-Wall", "-Wextra", "-Werror", "-pedantic",
             "-ffp-contract=off", "-fno-math-errno", "-fsanitize=address,undefined",
             "-fno-sanitize-recover=all", "-fno-omit-frame-pointer")
    try:
        compile_host([tmp_path / SOURCE_NAME, NONFINITE_DRIVER], program, flags,
                     include=[tmp_path], link=("-lm",))
    except CompileError as exc:
        if "sanitizer" in str(exc) or "asan" in str(exc):
            pytest.skip(f"the compiler has no sanitizer runtime: {exc}")
        raise
    decay = export.fields.decay[0]
    result = subprocess.run([str(program), repr(float(decay))], capture_output=True, text=True,
                            timeout=300, check=False)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-4000:]
    assert "checked" in result.stdout and "runtime error" not in result.stderr


def test_callgrind_counts_the_step_deterministically(exports, replay, tmp_path: Path,
                                                     valgrind, host_cc) -> None:  # noqa: ANN001
    export = exports("minimal", "float32")
    program = build_host_replay(export, tmp_path)
    inputs = replay.inputs[:400]
    first = callgrind_instructions(program, export, inputs, tmp_path)
    second = callgrind_instructions(program, export, inputs, tmp_path)
    assert first == second > 400 * 1000  # at least the lift and one pass over some rows


def test_float32_never_calls_a_point_outside_the_box_admissible(exports, compiled) -> None:  # noqa: ANN001
    """Just beyond the box on one coordinate (the others at 0) is refused; just inside, at the
    origin's other coordinates, the same test accepts (the box itself is what refuses)."""
    export, c = exports("minimal", "float32"), compiled("minimal", "float32")
    assert export.box_lower is not None and export.box_upper is not None
    for i in range(8):
        for bound, outward in ((export.box_upper[i], np.inf), (export.box_lower[i], -np.inf)):
            z = np.zeros(8, dtype=np.float32)
            z[i] = np.nextafter(bound, np.float32(outward), dtype=np.float32)
            assert not c.is_admissible(np.delete(z, [3, 7]), z[[3, 7]])
            if i not in (3, 7):  # a state outside the box: the step falls back
                _, kappa, ok = c.step_trusted(np.delete(z, [3, 7]), np.zeros(2), np.zeros(2))
                assert not ok and kappa == 0.0
    assert c.is_admissible(np.zeros(6), np.zeros(2))
