"""The other members of a shared link: their HEARTBEATs never stand for the autopilot's.

QGroundControl and MAVProxy beat as MAV_TYPE_GCS, companion computers, cameras and
gimbals as MAV_AUTOPILOT_INVALID, often under the vehicle's own system id. Fed straight
into the endpoint's receive path (no socket, no event loop).
"""

from __future__ import annotations

from typing import Any

from link_peer import SETTINGS_FILE
from pymavlink.dialects.v20 import all as mavlink

from mavdq.link import load_link_settings
from mavdq.link.endpoint import MavlinkEndpoint, is_vehicle_heartbeat
from mavdq.link.transport import Receiver

QGC = (255, mavlink.MAV_COMP_ID_MISSIONPLANNER, mavlink.MAV_TYPE_GCS)
COMPANION = (1, mavlink.MAV_COMP_ID_ONBOARD_COMPUTER, mavlink.MAV_TYPE_ONBOARD_CONTROLLER)


class _Pipe:
    def __init__(self) -> None:
        self.receiver: Receiver = lambda data: None

    def send(self, data: bytes) -> None:
        pass

    def set_receiver(self, callback: Receiver) -> None:
        self.receiver = callback

    def close(self) -> None:
        pass


def _beat(system: int, component: int, mav_type: int, autopilot: int, base_mode: int) -> bytes:
    mav = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    return mavlink.MAVLink_heartbeat_message(
        mav_type, autopilot, base_mode, 0, mavlink.MAV_STATE_ACTIVE, 3
    ).pack(mav)


def _member_beat(member: tuple[int, int, int]) -> bytes:
    """As QGroundControl packs it: MAV_MODE_MANUAL_ARMED, no custom mode."""
    return _beat(*member, mavlink.MAV_AUTOPILOT_INVALID, mavlink.MAV_MODE_MANUAL_ARMED)


def _autopilot_beat() -> bytes:
    return _beat(1, 1, mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 0)


def _decoded(data: bytes) -> Any:
    parser = mavlink.MAVLink(None)
    (msg,) = parser.parse_buffer(data)
    return msg


def test_members_beat_first_and_throughout_but_the_autopilot_is_the_target() -> None:
    pipe = _Pipe()
    endpoint = MavlinkEndpoint(pipe, load_link_settings(SETTINGS_FILE), name="shared")
    for member in (QGC, COMPANION):
        pipe.receiver(_member_beat(member))
    assert endpoint.target is None and endpoint.target_heartbeat is None
    pipe.receiver(_autopilot_beat())
    target = endpoint.require_target()
    assert (target.system, target.component) == (1, 1)
    ours = endpoint.target_heartbeat
    assert ours is not None
    for member in (QGC, COMPANION):
        pipe.receiver(_member_beat(member))
        assert endpoint.target_heartbeat is ours  # still the autopilot's, disarmed
        assert not endpoint.is_target_heartbeat(_decoded(_member_beat(member)))
    assert endpoint.is_target_heartbeat(_decoded(_autopilot_beat()))


def test_a_heartbeat_with_no_autopilot_or_of_a_gcs_is_not_a_vehicle_s() -> None:
    assert is_vehicle_heartbeat(_decoded(_autopilot_beat()))
    assert not is_vehicle_heartbeat(_decoded(_member_beat(QGC)))
    assert not is_vehicle_heartbeat(_decoded(_member_beat(COMPANION)))
    # a GCS that names an autopilot flavour is still a GCS
    gcs = _beat(*QGC, mavlink.MAV_AUTOPILOT_PX4, 0)
    assert not is_vehicle_heartbeat(_decoded(gcs))
