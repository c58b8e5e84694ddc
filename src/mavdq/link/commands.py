"""``COMMAND_LONG`` with ``COMMAND_ACK`` matching, retries and one-line errors.

Matching follows the MAVLink command protocol (https://mavlink.io/en/services/command.html):
an ACK belongs to a command by its ``command`` field and by coming from the target
system; an ACK addressed to another GCS is ignored. ``MAV_RESULT_IN_PROGRESS``
is not final: the wait goes on for the final result, without resending. A resend
increments ``confirmation``. PX4 may acknowledge ``DO_SET_MODE`` twice; the first
final ACK ends the exchange and the extra one finds no waiter.

An ACK does not say which send it answers. When an exchange needed resends, the ACKs of
the other sends may still be on their way (a slow radio: the first ACK came after the
resend) and would answer the next request of the same command, whose own request may
have been lost (the second of two SET_MESSAGE_INTERVAL, never asked again). So an
exchange that sent N times leaves N - 1 late ACKs to be expected, for as long again as
its answer took; those that come before the next exchange of that command are counted
off, and the next exchange passes over the rest: at worst, when they never come, it
waits one resend for its answer (:func:`~mavdq.link.requests.owe_late_acks`, which
``request_message`` shares: its answer is the message, so it owes each send's ACK it
has not seen).
"""

from __future__ import annotations

import asyncio
from collections.abc import Sequence
from dataclasses import dataclass

from mavdq.link.codec import mavlink
from mavdq.link.endpoint import MavlinkEndpoint, Message, MessageQueue
from mavdq.link.errors import CommandRejected, CommandTimeout
from mavdq.link.requests import (
    ack_for_us,
    ask_until_answered,
    command_long,
    command_name,
    late_acks,
    owe_late_acks,
    result_name,
)
from mavdq.link.settings import CommandSettings

__all__ = ["CommandAck", "CommandSender", "command_name", "result_name"]


@dataclass(frozen=True, slots=True)
class CommandAck:
    command: int
    result: int
    result_param2: int
    attempts: int


class CommandSender:
    """Sends commands to the endpoint's target and waits for their final ACK."""

    def __init__(self, endpoint: MavlinkEndpoint, settings: CommandSettings) -> None:
        self.endpoint = endpoint
        self.settings = settings

    async def long(
        self,
        command: int,
        params: Sequence[float] = (),
        *,
        timeout: float | None = None,
        retries: int | None = None,
    ) -> CommandAck:
        """Send ``command`` (up to 7 params); raises unless the final result is ACCEPTED.

        Sent again every ``timeout`` s (default ``command.timeout_s``) until an ACK comes,
        ``retries`` times at most (default ``command.retries``):
        :func:`~mavdq.link.requests.ask_until_answered`.
        """
        target = self.endpoint.require_target()
        wait = self.settings.timeout_s if timeout is None else timeout
        resends = self.settings.retries if retries is None else retries
        command_long(self.endpoint, command, params, 0)  # a bad argument fails before sending

        def send(attempt: int) -> None:
            self.endpoint.send(command_long(self.endpoint, command, params, attempt))

        loop = asyncio.get_running_loop()
        late = late_acks(self.endpoint, command)
        addressed = ack_for_us(self.endpoint, command)

        def ours(ack: Message) -> bool:
            return addressed(ack) and not late()

        started = loop.time()
        with self.endpoint.queue("COMMAND_ACK", predicate=ours) as acks:
            asked = await ask_until_answered(
                send,
                acks,
                lambda ack: True,
                resend_s=wait,
                timeout_s=wait * (resends + 1),
                max_attempts=resends + 1,
                kind=command_name(command),
            )
            if asked.answer is None:
                why = self.endpoint.unanswered_hint() or "is the link up both ways?"
                raise CommandTimeout(
                    f"{command_name(command)}: no COMMAND_ACK from system {target.system} after "
                    f"{asked.attempts} attempt(s) of {wait:g} s — {why}",
                    command,
                    None,
                )
            answered = loop.time()
            ack = await self._final(acks, asked.answer, command, target.system)
        # owed once the exchange is over: its own final ACK must not count as a late one
        owe_late_acks(self.endpoint, command, asked.attempts - 1, started, answered)
        if ack.result != mavlink.MAV_RESULT_ACCEPTED:
            raise CommandRejected(
                f"{command_name(command)} refused by system {target.system}: "
                f"{result_name(ack.result)}",
                command,
                ack.result,
            )
        return CommandAck(command, ack.result, ack.result_param2, asked.attempts)

    async def _final(self, acks: MessageQueue, ack: Message, command: int, system: int) -> Message:
        """The final ACK, waiting through IN_PROGRESS without resending (a resend would
        restart a long-running command)."""
        while ack.result == mavlink.MAV_RESULT_IN_PROGRESS:
            try:
                ack = await acks.get(self.settings.in_progress_timeout_s)
            except TimeoutError:
                raise CommandTimeout(
                    f"{command_name(command)}: system {system} reported IN_PROGRESS "
                    f"(progress {ack.progress}) but no final result within "
                    f"{self.settings.in_progress_timeout_s:g} s",
                    command,
                    mavlink.MAV_RESULT_IN_PROGRESS,
                ) from None
        return ack
