"""Asking until the answer arrives, against a pymavlink peer over loopback UDP: an ACK is
not the answer, a passing refusal is asked again, UNSUPPORTED ends it, the timeout counts
its attempts."""

from __future__ import annotations

import asyncio
from typing import Any

import pytest
from link_peer import ACCEPTED, Linked
from pymavlink.dialects.v20 import all as mavlink

from mavdq.link import CommandRejected
from mavdq.link.requests import ask_until_answered, request_message

REQUEST = mavlink.MAV_CMD_REQUEST_MESSAGE
SYS_STATUS_ID = mavlink.MAVLINK_MSG_ID_SYS_STATUS
TIMEOUT_S = 3.0  # a hang guard: each answered case ends at its answer


def _sys_status() -> Any:
    return mavlink.MAVLink_sys_status_message(0, 0, 0, 0, 0, -1, -1, 0, 0, 0, 0, 0, 0)


def answer_on(linked: Linked, call: int, results: dict[int, int] | None = None) -> list[int]:
    """The peer ACKs each REQUEST_MESSAGE (``results``: call -> MAV_RESULT) but sends the
    SYS_STATUS only on call ``call``; returns the calls' ``confirmation`` values."""
    confirmations: list[int] = []

    def script(msg: Any) -> list[int]:
        confirmations.append(msg.confirmation)
        n = len(confirmations)
        result = (results or {}).get(n, ACCEPTED)
        if n == call and result == ACCEPTED:
            linked.peer.send(_sys_status())
        return [result]

    linked.peer.commands[REQUEST] = script
    return confirmations


async def test_a_request_is_sent_again_after_its_ack_until_the_message_comes(
    px4: Linked,
) -> None:
    confirmations = answer_on(px4, call=3)
    asked = await request_message(px4.endpoint, "SYS_STATUS", resend_s=0.05, timeout_s=TIMEOUT_S)
    assert asked.answer is not None and asked.answer.get_type() == "SYS_STATUS"
    assert asked.attempts == 3 and confirmations == [0, 1, 2]
    sent = px4.peer.of_type("COMMAND_LONG")
    assert {(m.command, m.param1) for m in sent} == {(REQUEST, SYS_STATUS_ID)}


async def test_an_unanswered_request_stops_at_its_timeout_counting_its_attempts(
    px4: Linked,
) -> None:
    answer_on(px4, call=0)  # ACKs only
    asked = await request_message(px4.endpoint, "SYS_STATUS", resend_s=0.1, timeout_s=0.35)
    assert asked.answer is None
    assert asked.waited_s >= 0.35
    assert 2 <= asked.attempts <= 4  # every 0.1 s from 0 until 0.35 s, however late the loop


async def test_a_passing_denial_is_asked_again_and_unsupported_ends_at_once(
    px4: Linked,
) -> None:
    answer_on(px4, call=2, results={1: mavlink.MAV_RESULT_DENIED})
    asked = await request_message(px4.endpoint, "SYS_STATUS", resend_s=0.05, timeout_s=TIMEOUT_S)
    assert asked.answer is not None and asked.attempts == 2

    px4.peer.commands[REQUEST] = lambda msg: [mavlink.MAV_RESULT_UNSUPPORTED]
    with pytest.raises(
        CommandRejected, match="SYS_STATUS refused by system 1: MAV_RESULT_UNSUPPORTED"
    ):
        await request_message(px4.endpoint, "SYS_STATUS", resend_s=0.05, timeout_s=TIMEOUT_S)
    assert len(px4.peer.of_type("COMMAND_LONG")) == 3  # the UNSUPPORTED one was not resent


async def test_a_denial_that_lasts_is_raised_once_the_time_is_up(px4: Linked) -> None:
    px4.peer.commands[REQUEST] = lambda msg: [mavlink.MAV_RESULT_DENIED]
    with pytest.raises(CommandRejected, match="MAV_RESULT_DENIED"):
        await request_message(px4.endpoint, "SYS_STATUS", resend_s=0.05, timeout_s=0.2)
    assert len(px4.peer.of_type("COMMAND_LONG")) >= 2


async def test_at_most_max_attempts_are_sent_and_the_wait_runs_to_the_timeout(
    px4: Linked,
) -> None:
    sent: list[int] = []
    with px4.endpoint.queue("SYS_STATUS") as replies:
        asked = await ask_until_answered(
            sent.append,
            replies,
            lambda msg: True,
            resend_s=0.05,
            timeout_s=0.3,
            max_attempts=2,
            kind="test",
        )
    assert (asked.answer, asked.attempts, sent) == (None, 2, [0, 1])
    assert asked.waited_s >= 0.3


def test_a_request_needs_a_positive_resend_period() -> None:
    import asyncio

    async def ask() -> None:
        class Never:
            async def get(self, timeout: float) -> Any:
                raise TimeoutError

        await ask_until_answered(
            lambda n: None, Never(), lambda m: True, resend_s=0.0, timeout_s=1.0, kind="x"
        )  # type: ignore[arg-type]

    with pytest.raises(ValueError, match="resend_s must be > 0"):
        asyncio.run(ask())


class _Scripted:
    """An in-memory transport: each COMMAND_LONG mavdq sends is handed to ``on_command``,
    whose packets come back on the next turn of the loop."""

    def __init__(self) -> None:
        self.receiver: Any = None
        self.mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self._parser = mavlink.MAVLink(None)
        self.on_command: Any = lambda msg: []

    def set_receiver(self, callback: Any) -> None:
        self.receiver = callback

    def close(self) -> None:
        pass

    def send(self, data: bytes) -> None:
        for msg in self._parser.parse_buffer(data) or []:
            if msg.get_type() == "COMMAND_LONG":
                packets = b"".join(p.pack(self.mav) for p in self.on_command(msg))
                if packets:
                    asyncio.get_running_loop().call_soon(self.receiver, packets)


async def test_a_late_refusal_of_the_request_before_does_not_end_the_next(
    settings: Any,
) -> None:
    """An ACK names its command, not the message asked for: the ACKs of a request that its
    message answered on the third send may come after it, and an UNSUPPORTED among them
    must not end the next request (for another message) as its refusal."""
    from mavdq.link import MavlinkEndpoint

    link = _Scripted()
    endpoint = MavlinkEndpoint(link, settings, name="scripted")
    link.receiver(link.mav.heartbeat_encode(2, 12, 0, 0, 4, 3).pack(link.mav))
    first: list[Any] = []

    def answer_the_third(msg: Any) -> list[Any]:  # SYS_STATUS; its ACKs still on their way
        first.append(msg)
        return [_sys_status()] if len(first) == 3 else []

    link.on_command = answer_the_third
    asked = await request_message(endpoint, "SYS_STATUS", resend_s=0.1, timeout_s=TIMEOUT_S)
    assert asked.answer is not None and asked.attempts == 3  # owed for 0.2 s after it
    second: list[Any] = []

    def late_refusal_then_answer(msg: Any) -> list[Any]:
        second.append(msg)
        if len(second) == 1:  # one of the first request's ACKs arrives now
            return [mavlink.MAVLink_command_ack_message(REQUEST, mavlink.MAV_RESULT_UNSUPPORTED)]
        return [mavlink.MAVLink_attitude_message(1, 0, 0, 0, 0, 0, 0)]

    link.on_command = late_refusal_then_answer
    asked = await request_message(endpoint, "ATTITUDE", resend_s=0.05, timeout_s=TIMEOUT_S)
    assert asked.answer is not None and asked.answer.get_type() == "ATTITUDE"
    assert asked.attempts == 2


async def test_the_final_ack_after_in_progress_is_not_taken_for_a_resends_late_one(
    settings: Any,
) -> None:
    """An exchange that needed a resend owes the next one the ACK of its first send; its
    own final ACK (after IN_PROGRESS) must not pay that off, or the late one, when it
    comes, answers the next exchange."""
    from mavdq.link import CommandSender, MavlinkEndpoint

    link = _Scripted()
    endpoint = MavlinkEndpoint(link, settings, name="scripted")
    link.receiver(link.mav.heartbeat_encode(2, 12, 0, 0, 4, 3).pack(link.mav))
    set_mode = mavlink.MAV_CMD_DO_SET_MODE
    sends: list[Any] = []

    def ack(result: int) -> Any:
        return mavlink.MAVLink_command_ack_message(set_mode, result)

    def script(msg: Any) -> list[Any]:
        sends.append(msg)
        if len(sends) == 1:
            return []  # its ACK comes late, with the next exchange's
        if len(sends) == 2:  # IN_PROGRESS now, the final ACCEPTED in a later read
            final = ack(ACCEPTED).pack(link.mav)
            asyncio.get_running_loop().call_later(0.01, link.receiver, final)
            return [ack(mavlink.MAV_RESULT_IN_PROGRESS)]
        return [ack(mavlink.MAV_RESULT_DENIED), ack(ACCEPTED)]  # the late one, then its own

    link.on_command = script
    sender = CommandSender(endpoint, settings.command)
    # a resend every 0.5 s: the late ACK is owed for 0.5 s after the answer, a margin of
    # a loaded machine's whole turns of the loop over the 10 ms the final takes
    first = await sender.long(set_mode, (1, 4), timeout=0.5)
    assert (first.result, first.attempts) == (ACCEPTED, 2)
    second = await sender.long(set_mode, (1, 4), timeout=0.5)
    assert (second.result, second.attempts) == (ACCEPTED, 1)
