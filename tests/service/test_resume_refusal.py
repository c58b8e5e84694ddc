"""Why offboard is not re-entered after a link loss: each reason of ``resume_refusal``."""

from __future__ import annotations

from pathlib import Path

import pytest
from pymavlink.dialects.v20 import all as mavlink

from mavdq.config import load_controller_config
from mavdq.link.profiles import profile_for
from mavdq.link.settings import load_link_settings
from mavdq.service.link_watch import resume_refusal
from mavdq.service.state import StateAssembler

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "configs/x650.yaml"
ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
GUIDED, LAND = 4, 9
ORIGIN_DOWN = -0.1  # take-off point, NED down (m)


def _heartbeat(armed: bool, mode: int) -> mavlink.MAVLink_heartbeat_message:
    base = ARMED if armed else mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, base, mode, 4, 3
    )


def _state(height_m: float) -> StateAssembler:
    state = StateAssembler(target_system=1)
    down = ORIGIN_DOWN - height_m
    msg = mavlink.MAVLink_local_position_ned_message(1000, 0.0, 0.0, down, 0.0, 0.0, 0.0)
    msg._header = mavlink.MAVLink_header(msg.id, srcSystem=1, srcComponent=1)
    assert state.on_local_position(msg, arrival=1.0)
    return state


@pytest.mark.parametrize(
    ("armed", "mode", "height_m", "landed_state", "reason"),
    [
        (False, GUIDED, 2.0, None, "the vehicle is disarmed"),
        (True, LAND, 2.0, None, "the autopilot is in LAND, which a link loss does not explain"),
        (True, GUIDED, 2.0, mavlink.MAV_LANDED_STATE_ON_GROUND, "the vehicle is on the ground"),
        (True, GUIDED, 0.05, mavlink.MAV_LANDED_STATE_IN_AIR, "the vehicle is not airborne"),
        (True, GUIDED, 2.0, mavlink.MAV_LANDED_STATE_IN_AIR, ""),
        (True, GUIDED, 2.0, None, ""),  # no EXTENDED_SYS_STATE: the height decides
    ],
)
def test_each_reason_not_to_resume(
    armed: bool, mode: int, height_m: float, landed_state: int | None, reason: str
) -> None:
    config = load_controller_config(CONFIG)
    profile = profile_for(mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, load_link_settings(CONFIG))
    assert 0.05 < config.flight.liftoff_height_m < 2.0  # the heights above mean what they say
    got = resume_refusal(
        profile, _heartbeat(armed, mode), _state(height_m), ORIGIN_DOWN, config, landed_state
    )
    assert got.startswith(reason) if reason else got == ""
