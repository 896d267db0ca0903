"""The PX4 cascade's sets flown: governed flights on its design plant stay inside the envelope."""

from __future__ import annotations

import math

import numpy as np
import pytest

from refgov.base.errors import ConfigError
from refgov.flight.plants.px4_cascade import Px4DesignPlant, px4_design_state
from refgov.flight.px4_flight import fly_px4
from refgov.quadrotor.design import design_envelope
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.px4_cascade import Px4Gains, px4_loop
from refgov.quadrotor.scenarios import get_scenario

# A faster position and velocity loop than PX4's defaults (within PX4's ranges): ungoverned, it
# breaks the envelope on paper-c; Ts = 0.1 s keeps the design small for the suite.
PARAMS = QuadrotorParameters(Ts=0.1, tilt_max=math.radians(25.0))
GAINS = Px4Gains({"MPC_TILTMAX_AIR": 25.0, "MPC_XY_P": 1.5, "MPC_XY_VEL_P_ACC": 3.0})


@pytest.fixture(scope="module")
def design(cache_dir):  # noqa: ANN001, ANN201 - EnvelopeDesign
    # the suite's cache: tests/test_cli_px4.py designs the same sets
    return design_envelope(PARAMS, "minimal", cache=cache_dir, loop=px4_loop(PARAMS, GAINS))


def test_the_design_plant_is_the_design_model() -> None:
    """The plant in world coordinates against A_z over the design state, along a flight."""
    loop = px4_loop(PARAMS, GAINS)
    plant = Px4DesignPlant(PARAMS, GAINS)
    rng = np.random.default_rng(3)
    s = plant.reset(np.array([5.0, 0.2, 0.1, 0.02, 0.1, 0.01, -3.0, -0.1, 0.0, 0.01, 0.0, 0.0]))
    r_prev = np.array([5.3, -3.2])
    for _ in range(5):
        r = r_prev + rng.normal(scale=0.3, size=2)
        z = px4_design_state(s, r_prev, r)
        s = plant.advance(r)
        np.testing.assert_allclose(px4_design_state(s, r, r), loop.dynamics @ z, rtol=1e-10, atol=1e-12)
        r_prev = r


@pytest.mark.parametrize("name", ["paper-b", "paper-c"])
def test_governed_flights_on_the_design_plant_never_leave_the_envelope(design, name: str) -> None:
    sc = get_scenario(name)
    governed = fly_px4(PARAMS, GAINS, sc.trajectory(), 8.0, design=design, start_offset=sc.start_offset)
    assert governed.violating_samples == 0 and governed.inadmissible == 0
    assert governed.summary()["max_envelope_excess"] <= 0.0
    assert governed.summary()["min_kappa"] < 1.0  # the governor did act
    if name == "paper-c":
        free = fly_px4(PARAMS, GAINS, sc.trajectory(), 8.0, start_offset=sc.start_offset)
        assert free.violating_samples > 0


def test_a_design_of_the_other_controller_is_refused(default_design) -> None:
    sc = get_scenario("paper-b")
    with pytest.raises(ConfigError, match="'paper' controller"):
        fly_px4(PARAMS, GAINS, sc.trajectory(), 1.0, design=default_design)


def test_the_rigid_body_with_px4s_cascade_hovers_and_answers_a_small_step_as_the_model() -> None:
    """Two implementations of the cascade (the nonlinear one with quaternions, saturations and a
    filtered D term; the linear design model) agree on a 5 cm step, where neither saturates."""
    from refgov.flight.plants.px4_rigid import Px4NonlinearPlant

    rigid = Px4NonlinearPlant(PARAMS, GAINS)
    linear = Px4DesignPlant(PARAMS, GAINS)
    s0 = np.zeros(12)
    s0[0], s0[6] = 1.0, -2.0
    a, b = rigid.reset(s0), linear.reset(s0)
    for _ in range(3):  # hovering at its setpoint: nothing moves
        a = rigid.advance(np.array([1.0, -2.0]))
    np.testing.assert_allclose(a, s0, rtol=0.0, atol=1e-9)
    rigid.reset(s0)
    step = np.array([1.05, -2.03])
    xs = []
    for _ in range(30):  # 3 s
        a, b = rigid.advance(step), linear.advance(step)
        xs.append((a[[0, 6]] - s0[[0, 6]], b[[0, 6]] - s0[[0, 6]]))
    got, model = np.array([x[0] for x in xs]), np.array([x[1] for x in xs])
    np.testing.assert_allclose(got, model, rtol=0.0, atol=0.05 * 0.05)  # 5 % of the step
    assert rigid.saturated_samples == 0


def test_governed_on_the_rigid_body_the_nominal_design_holds(design) -> None:
    from refgov.flight.plants.px4_rigid import Px4NonlinearPlant

    sc = get_scenario("paper-c")
    flight = fly_px4(PARAMS, GAINS, sc.trajectory(), 3.0, design=design,
                     start_offset=sc.start_offset, plant=Px4NonlinearPlant(PARAMS, GAINS))
    assert flight.plant == "nonlinear" and flight.violating_samples == 0
    assert flight.summary()["saturated_samples"] == 0


def test_the_c_export_refuses_the_cascades_sets(design) -> None:
    from refgov.export import generate_c

    with pytest.raises(ConfigError, match="paper controller's sets, not the px4"):
        generate_c(design)


def test_rotorpy_flown_by_the_cascade_answers_a_small_step_as_the_model() -> None:
    pytest.importorskip("rotorpy")
    from refgov.flight.plants.px4_rigid import Px4RotorPyPlant

    rotorpy, linear = Px4RotorPyPlant(PARAMS, GAINS), Px4DesignPlant(PARAMS, GAINS)
    rotorpy.reset(np.zeros(12))
    linear.reset(np.zeros(12))
    step = np.array([0.05, -0.03])
    for _ in range(8):  # 0.8 s
        a, b = rotorpy.advance(step), linear.advance(step)
        np.testing.assert_allclose(a[[0, 6]], b[[0, 6]], rtol=0.0, atol=0.05 * 0.05)
    assert a[0] > 0.01  # it moved towards the setpoint


def test_between_samples_the_design_plant_is_judged_on_its_exact_motion() -> None:
    from refgov.quadrotor.thrust import envelope_excess

    plant = Px4DesignPlant(PARAMS, GAINS)
    S = np.zeros((3, 12))
    R = np.zeros((3, 2))
    hover = envelope_excess(PARAMS, np.full(4, PARAMS.m * PARAMS.g / 4), 0.0, 0.0)
    between = plant.intersample_excess(S, R)
    np.testing.assert_allclose(between[:-1], hover, rtol=1e-12, atol=0.0)  # at rest it stays so
    assert between[-1] == -np.inf
    S[0, 0] = -0.5  # half a metre behind the setpoint: it pitches up between the samples
    assert plant.intersample_excess(S, R)[0] > hover
