"""Stream governed position setpoints to a PX4 vehicle in offboard mode, as MAVLink messages.

The governor is designed for the vehicle's own cascade (examples/px4-tuned.toml: PX4's defaults
with a faster position loop, read from examples/px4-defaults.params). Every Ts = 50 ms it takes
the trajectory's position (the paper's 2 rad/s circle, paper-c), finds the largest safe step
towards it, and packs the governed setpoint into a SET_POSITION_TARGET_LOCAL_NED message with
pymavlink (``pip install 'refgov[mavlink]'``).

No autopilot is needed to run it: the vehicle is refgov's model of the cascade (its design
plant), and the packed messages are written to OUT_DIR/setpoints.mavlink (and parsed back) instead
of a link. On a vehicle, replace ``vehicle.advance`` by the link:
``mavutil.mavlink_connection("udpout:127.0.0.1:14540")``, read LOCAL_POSITION_NED and ATTITUDE
for the state, and send each packed message (PX4 leaves offboard mode when setpoints stop for
more than COM_OF_LOSS_T). The design state also holds PX4's velocity and rate integrators; off
the vehicle they are not published, so run the model beside the link as an observer of them
(as here). A SITL test (PX4's gz or jMAVSim) would add what this cannot show: PX4's estimator
and its delays, the real loop rates and filters, the offboard arming and mode switches, and the
setpoints PX4 actually receives.

Frames: the model's world axes are x north, y west, z up (a right-handed z-up frame; body x
forward, y left, z up); PX4's local frame is NED (x north, y east, z down). So
``NED = (x, -y, -altitude)``, and a yaw of 0 points north in both.

Run: python examples/offboard_stream.py [OUT_DIR]
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from refgov.base.extras import require
from refgov.flight.plants.px4_cascade import Px4DesignPlant, px4_design_state
from refgov.quadrotor.config import read_config
from refgov.quadrotor.design import design_envelope
from refgov.quadrotor.px4_cascade import px4_loop
from refgov.quadrotor.scenarios import get_scenario

HERE = Path(__file__).resolve().parent
ALTITUDE = 2.0  # m above the origin: the flight is planar, at a held altitude


def model_to_ned(x: float, y: float, altitude: float) -> tuple[float, float, float]:
    """The model's ``(x north, y west, z up)`` position as PX4's local NED ``(north, east, down)``."""
    return float(x), -float(y), -float(altitude)


def ned_to_model(north: float, east: float, down: float) -> tuple[float, float, float]:
    """PX4's local NED position as the model's ``(x, y, altitude)``."""
    return float(north), -float(east), -float(down)


def setpoint_message(mavlink, time_boot_ms: int, x: float, y: float, altitude: float, yaw: float = 0.0):
    """A SET_POSITION_TARGET_LOCAL_NED holding a position (and yaw) only: the velocity,
    acceleration and yaw-rate fields are flagged ignored in ``type_mask``."""
    ignore = (mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE
              | mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
              | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
              | mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE)
    north, east, down = model_to_ned(x, y, altitude)
    return mavlink.MAVLink_set_position_target_local_ned_message(
        time_boot_ms, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, ignore,
        north, east, down, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -float(yaw), 0.0)  # NED yaw turns the other way


def main(out: Path) -> None:
    require("pymavlink", "mavlink", "the offboard example")
    from pymavlink.dialects.v20 import common as mavlink

    config = read_config(HERE / "px4-tuned.toml")
    params, gains = config.params, config.controller
    design = design_envelope(params, "minimal", loop=px4_loop(params, gains))
    governor = design.reference_governor(backend="numpy")  # no compile step for a 10 s stream
    link = mavlink.MAVLink(None, srcSystem=255, srcComponent=mavlink.MAV_COMP_ID_ONBOARD_COMPUTER)
    scenario = get_scenario("paper-c")
    trajectory = scenario.trajectory()
    vehicle = Px4DesignPlant(params, gains)  # stands in for the vehicle (and the observer)
    s0 = np.zeros(12)
    s0[[0, 6]] = trajectory.flat(0.0).pos + np.asarray(scenario.start_offset)
    s = vehicle.reset(s0)
    r_prev = s0[[0, 6]].copy()  # hovering where it is
    sent, kappas, packed = [], [], bytearray()
    steps = int(round(10.0 / params.Ts))
    for k in range(steps):
        t = k * params.Ts
        r_nom = np.asarray(trajectory.flat(t).pos, dtype=float)
        z = px4_design_state(s, r_prev, r_prev)
        step = governor.step(np.delete(z, [6, 13]), np.zeros(2), r_nom - r_prev)
        r = r_prev + step.v
        message = setpoint_message(mavlink, int(round(1e3 * t)), r[0], r[1], ALTITUDE)
        packed += message.pack(link)
        sent.append(r)
        kappas.append(step.kappa)
        s = vehicle.advance(r)
        r_prev = r
    out.mkdir(parents=True, exist_ok=True)
    (out / "setpoints.mavlink").write_bytes(bytes(packed))

    # What the autopilot would receive: parse the stream back and check it is what was sent.
    reader = mavlink.MAVLink(None)
    received = reader.parse_buffer(bytes(packed)) or []
    assert len(received) == steps, len(received)
    for msg, r in zip(received, sent):
        assert msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED"
        x, y, altitude = ned_to_model(msg.x, msg.y, msg.z)
        assert abs(x - r[0]) < 1e-5 and abs(y - r[1]) < 1e-5 and abs(altitude - ALTITUDE) < 1e-6  # float32
    first = received[1]
    print(f"{len(received)} SET_POSITION_TARGET_LOCAL_NED messages ({len(packed)} bytes, MAVLink 2) "
          f"in {out / 'setpoints.mavlink'}; kappa min {min(kappas):.3f}, "
          f"{sum(k < 1.0 for k in kappas)} of {steps} setpoints held back by the governor")
    print(f"second message: NED ({first.x:.3f}, {first.y:.3f}, {first.z:.3f}) m, "
          f"type_mask {first.type_mask}, frame {first.coordinate_frame} (MAV_FRAME_LOCAL_NED)")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp()))
