"""The offboard example's MAVLink arithmetic: the frames, and a setpoint packed and parsed."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

pytest.importorskip("pymavlink")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

SCRIPT = Path(__file__).resolve().parent.parent / "examples" / "offboard_stream.py"


@pytest.fixture(scope="module")
def example():  # noqa: ANN201 - the example's module
    spec = importlib.util.spec_from_file_location("offboard_stream", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # defines functions only: main() runs under __main__
    return module


def test_the_model_axes_are_north_west_up_and_ned_turns_y_and_z(example) -> None:
    assert example.model_to_ned(1.0, 2.0, 3.0) == (1.0, -2.0, -3.0)
    assert example.ned_to_model(*example.model_to_ned(0.25, -4.0, 1.5)) == (0.25, -4.0, 1.5)


def test_a_setpoint_is_packed_and_parsed_as_set_position_target_local_ned(example) -> None:
    link = mavlink.MAVLink(None, srcSystem=255, srcComponent=191)
    buf = example.setpoint_message(mavlink, 1234, 1.5, -0.75, 2.0, yaw=0.3).pack(link)
    (msg,) = mavlink.MAVLink(None).parse_buffer(bytes(buf))
    assert msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED"
    assert msg.get_srcSystem() == 255 and msg.time_boot_ms == 1234
    assert msg.coordinate_frame == mavlink.MAV_FRAME_LOCAL_NED
    assert (msg.x, msg.y, msg.z) == pytest.approx((1.5, 0.75, -2.0), rel=0.0, abs=1e-6)  # float32
    assert msg.yaw == pytest.approx(-0.3, rel=0.0, abs=1e-6)
    position = (mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
                | mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE)
    assert msg.type_mask & position == 0  # position and yaw are used
    for name in ("VX", "VY", "VZ", "AX", "AY", "AZ", "YAW_RATE"):
        assert msg.type_mask & getattr(mavlink, f"POSITION_TARGET_TYPEMASK_{name}_IGNORE")
