"""One rate per message per link: the mock autopilot, like PX4 and ArduPilot, applies a
MAV_CMD_SET_MESSAGE_INTERVAL from any ground station to the stream everyone on the link
receives, and answers the one that asked.

PX4: mavlink_receiver.cpp ``set_message_interval`` configures the stream of the
instance the command came in on; ArduPilot: GCS_Common.cpp ``set_ap_message_interval``
the channel's. Two clients of different system ids share one LockstepMock's link.
"""

from __future__ import annotations

from typing import Any

import pytest
from pymavlink.dialects.v20 import all as mavlink

from mavdq.sim.autopilot import build_autopilot, load_autopilot_config
from mavdq.sim.autopilot.config import Flavour
from mavdq.sim.lockstep import LockstepMock

MAVDQ = (255, mavlink.MAV_COMP_ID_MISSIONPLANNER)
OTHER_GCS = (254, mavlink.MAV_COMP_ID_MISSIONPLANNER)
ATTITUDE = mavlink.MAVLINK_MSG_ID_ATTITUDE
LOCAL_POSITION_NED = mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED


class _Link:
    """The one pipe both ground stations share: each frames its own packets."""

    def __init__(self, flavour: Flavour) -> None:
        self.mock = LockstepMock(build_autopilot(flavour))
        self.framers = {
            ids: mavlink.MAVLink(None, srcSystem=ids[0], srcComponent=ids[1])
            for ids in (MAVDQ, OTHER_GCS)
        }
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True

    def command(self, sender: tuple[int, int], msg_id: int, hz: float, *, as_int: bool) -> None:
        mav = self.framers[sender]
        interval = 1e6 / hz
        if as_int:
            msg = mavlink.MAVLink_command_int_message(
                1, 1, 0, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 0, msg_id, interval, 0, 0, 0, 0, 0
            )
        else:
            msg = mavlink.MAVLink_command_long_message(
                1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, interval, 0, 0, 0, 0, 0
            )
        self.mock.send(msg.pack(mav))

    def run(self, seconds: float) -> list[Any]:
        end = self.mock.now + seconds
        got: list[Any] = []
        while (item := self.mock.next_packet(end)) is not None:
            got.extend(self.parser.parse_buffer(item[1]) or ())
        return got


def _count(msgs: list[Any], kind: str) -> int:
    return sum(m.get_type() == kind for m in msgs)


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_another_ground_station_sets_the_rate_everyone_on_the_link_gets(flavour: Flavour) -> None:
    link = _Link(flavour)
    # ArduPilot streams no position before its EKF has an origin
    link.run(load_autopilot_config().flavour(flavour).estimator_ready_s + 0.1)
    for msg_id in (ATTITUDE, LOCAL_POSITION_NED):
        link.command(MAVDQ, msg_id, 100.0, as_int=False)
    link.run(0.1)
    assert 99 <= _count(link.run(1.0), "ATTITUDE") <= 101
    # QGroundControl's few Hz, one as COMMAND_LONG, one as COMMAND_INT
    link.command(OTHER_GCS, ATTITUDE, 4.0, as_int=False)
    link.command(OTHER_GCS, LOCAL_POSITION_NED, 4.0, as_int=True)
    answers = link.run(0.3)
    acks = [m for m in answers if m.get_type() == "COMMAND_ACK"]
    assert [(a.result, a.target_system) for a in acks] == [
        (mavlink.MAV_RESULT_ACCEPTED, OTHER_GCS[0])
    ] * 2  # to the one that asked
    later = link.run(2.0)
    assert 7 <= _count(later, "ATTITUDE") <= 9
    assert 7 <= _count(later, "LOCAL_POSITION_NED") <= 9
    rates = link.mock.autopilot.describe_stream_rates()
    assert rates["ATTITUDE"] == rates["LOCAL_POSITION_NED"] == 4.0
    # The last request wins, whoever sent it: mavdq's again, and at once.
    for msg_id in (ATTITUDE, LOCAL_POSITION_NED):
        link.command(MAVDQ, msg_id, 100.0, as_int=False)
    first = [m for m in link.run(0.05) if m.get_type() == "ATTITUDE"]
    assert len(first) >= 4
    assert 99 <= _count(link.run(1.0), "ATTITUDE") <= 101
