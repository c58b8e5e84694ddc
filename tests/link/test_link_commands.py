"""COMMAND_LONG against a pymavlink peer: ACK matching, IN_PROGRESS, retries, errors."""

from __future__ import annotations

import asyncio
from typing import Any

import pytest
from link_peer import ACCEPTED, Linked, Peer
from pymavlink.dialects.v20 import all as mavlink

from mavdq.link import CommandRejected, CommandSender, CommandTimeout, LinkSettings

SET_MODE = mavlink.MAV_CMD_DO_SET_MODE
ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM


def sender(linked: Linked, settings: LinkSettings) -> CommandSender:
    return CommandSender(linked.endpoint, settings.command)


async def test_accepted_command_carries_its_params(px4: Linked, settings: LinkSettings) -> None:
    ack = await sender(px4, settings).long(SET_MODE, (1, 6, 0))
    assert (ack.command, ack.result, ack.attempts) == (SET_MODE, ACCEPTED, 1)
    sent = px4.peer.of_type("COMMAND_LONG")[-1]
    assert (sent.target_system, sent.target_component) == (1, 1)
    assert (sent.param1, sent.param2, sent.param3, sent.param7) == (1.0, 6.0, 0.0, 0.0)
    assert sent.confirmation == 0


async def test_double_ack_is_harmless_and_the_next_command_matches_its_own(
    px4: Linked, settings: LinkSettings
) -> None:
    px4.peer.commands[SET_MODE] = lambda msg: [ACCEPTED, ACCEPTED]  # PX4 acks DO_SET_MODE twice
    commands = sender(px4, settings)
    assert (await commands.long(SET_MODE, (1, 6))).attempts == 1
    px4.peer.commands[ARM] = lambda msg: [mavlink.MAV_RESULT_DENIED]
    with pytest.raises(CommandRejected, match="MAV_CMD_COMPONENT_ARM_DISARM"):
        await commands.long(ARM, (1,))


async def test_in_progress_then_final_result_in_one_datagram(
    px4: Linked, settings: LinkSettings
) -> None:
    px4.peer.commands[ARM] = lambda msg: [mavlink.MAV_RESULT_IN_PROGRESS, ACCEPTED]
    ack = await sender(px4, settings).long(ARM, (1,))
    assert ack.result == ACCEPTED
    assert len(px4.peer.of_type("COMMAND_LONG")) == 1  # no resend while in progress


async def test_in_progress_without_an_outcome_times_out_without_resending(
    px4: Linked, settings: LinkSettings
) -> None:
    px4.peer.commands[ARM] = lambda msg: [mavlink.MAV_RESULT_IN_PROGRESS]
    with pytest.raises(CommandTimeout, match=r"IN_PROGRESS .* no final result within 0\.5 s"):
        await sender(px4, settings).long(ARM, (1,))
    assert len(px4.peer.of_type("COMMAND_LONG")) == 1


async def test_acks_for_other_commands_or_other_gcs_are_ignored(
    px4: Linked, settings: LinkSettings
) -> None:
    def confusing(msg: object) -> list[int]:
        other_gcs = mavlink.MAVLink_command_ack_message(
            SET_MODE, mavlink.MAV_RESULT_DENIED, 0, 0, 42, 190
        )
        wrong_command = mavlink.MAVLink_command_ack_message(
            ARM, mavlink.MAV_RESULT_DENIED, 0, 0, 255, 190
        )
        px4.peer.write(px4.peer.pack(other_gcs) + px4.peer.pack(wrong_command))
        return [ACCEPTED]

    px4.peer.commands[SET_MODE] = confusing
    assert (await sender(px4, settings).long(SET_MODE, (1, 4))).result == ACCEPTED


async def test_an_ack_from_another_component_of_the_vehicle_is_not_the_autopilots(
    px4: Linked, settings: LinkSettings
) -> None:
    """A camera (component 100) of the same system refusing the same command number for
    itself must not end the autopilot's command as refused."""

    def camera_first(msg: object) -> list[int]:
        camera = mavlink.MAVLink_command_ack_message(
            SET_MODE, mavlink.MAV_RESULT_DENIED, 0, 0, 255, 190
        )
        px4.peer.write(px4.peer.pack(camera, component=mavlink.MAV_COMP_ID_CAMERA))
        return [ACCEPTED]

    px4.peer.commands[SET_MODE] = camera_first
    assert (await sender(px4, settings).long(SET_MODE, (1, 4))).result == ACCEPTED


@pytest.mark.parametrize(
    ("result", "name"),
    [
        (mavlink.MAV_RESULT_DENIED, "MAV_RESULT_DENIED"),
        (mavlink.MAV_RESULT_UNSUPPORTED, "MAV_RESULT_UNSUPPORTED"),
        (mavlink.MAV_RESULT_TEMPORARILY_REJECTED, "MAV_RESULT_TEMPORARILY_REJECTED"),
        (mavlink.MAV_RESULT_FAILED, "MAV_RESULT_FAILED"),
    ],
)
async def test_refusals_name_command_and_result(
    px4: Linked, settings: LinkSettings, result: int, name: str
) -> None:
    px4.peer.commands[SET_MODE] = lambda msg: [result]
    with pytest.raises(CommandRejected) as caught:
        await sender(px4, settings).long(SET_MODE, (1, 6))
    assert str(caught.value) == f"MAV_CMD_DO_SET_MODE (176) refused by system 1: {name}"
    assert (caught.value.command, caught.value.result) == (SET_MODE, result)


async def test_silence_is_retried_then_a_timeout_naming_the_command(
    px4: Linked, settings: LinkSettings
) -> None:
    px4.peer.commands[SET_MODE] = lambda msg: []  # never answers
    with pytest.raises(CommandTimeout) as caught:
        await sender(px4, settings).long(SET_MODE, (1, 6))
    assert str(caught.value).startswith(
        "MAV_CMD_DO_SET_MODE (176): no COMMAND_ACK from system 1 after 3 attempt(s) of 0.15 s"
    )
    attempts = px4.peer.of_type("COMMAND_LONG")
    assert [m.confirmation for m in attempts] == [0, 1, 2]


async def test_a_lost_first_attempt_is_recovered_by_the_resend(
    px4: Linked, settings: LinkSettings
) -> None:
    px4.peer.commands[ARM] = lambda msg: [] if msg.confirmation == 0 else [ACCEPTED]
    ack = await sender(px4, settings).long(ARM, (1,))
    assert ack.attempts == 2


async def test_commands_go_to_the_selected_target(settings: LinkSettings) -> None:
    from link_peer import linked_udp

    linked = await linked_udp(settings, Peer(system=5, component=1))
    try:
        await sender(linked, settings).long(ARM, (1,))
        assert linked.peer.of_type("COMMAND_LONG")[-1].target_system == 5
    finally:
        await linked.endpoint.close()
        linked.peer_socket.transport.close()


async def test_too_many_params_is_a_caller_error(px4: Linked, settings: LinkSettings) -> None:
    with pytest.raises(ValueError, match="at most 7"):
        await sender(px4, settings).long(ARM, (1,) * 8)


async def test_a_late_ack_to_a_resend_does_not_answer_the_next_request_of_its_command(
    px4: Linked, settings: LinkSettings
) -> None:
    """A slow radio: the first SET_MESSAGE_INTERVAL's ACK comes after its resend, and the
    resend's ACK arrives while the next request of the same command (whose own first
    send was lost) waits; taken for its answer, that stream would never be asked again."""
    interval = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
    attitude, position = 30, 32  # message ids
    loop = asyncio.get_running_loop()
    asked: list[tuple[int, int]] = []

    def ack_later(msg: Any, delay: float) -> None:
        ack = mavlink.MAVLink_command_ack_message(
            interval, ACCEPTED, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
        )
        loop.call_later(delay, px4.peer.write, px4.peer.pack(ack))

    def slow_link(msg: Any) -> list[int]:
        asked.append((int(msg.param1), msg.confirmation))
        if msg.param1 == attitude:  # sent at 0 and 0.4 s; answered at 0.6 and 0.7 s
            ack_later(msg, 0.6 if msg.confirmation == 0 else 0.3)
            return []
        return [] if msg.confirmation == 0 else [ACCEPTED]  # its first send lost

    px4.peer.commands[interval] = slow_link
    commands = CommandSender(px4.endpoint, settings.command.model_copy(update={"timeout_s": 0.4}))
    assert (await commands.long(interval, (attitude, 10_000))).attempts == 2
    second = await commands.long(interval, (position, 10_000))
    assert second.attempts >= 2, asked  # asked again, not answered by the late ACK
    assert [a for a in asked if a[0] == position][:2] == [(position, 0), (position, 1)], asked
