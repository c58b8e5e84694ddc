"""Ask until the answer arrives: the one way mavdq waits for a reply over a lossy link.

A request whose result is a message (COMMAND_LONG -> COMMAND_ACK, PARAM_REQUEST_READ /
PARAM_SET -> PARAM_VALUE, MAV_CMD_REQUEST_MESSAGE -> the message itself) can lose its
question or its answer on the way. An ACK is not the answer either: PX4 answers
MAV_CMD_REQUEST_MESSAGE with the message and then an ACK (mavlink_receiver.cpp
handle_request_message_command), two packets each of which can be lost on its own. So
every such request is sent again every ``resend_s`` until the answer itself arrives or
the request's own timeout passes, and the number of attempts goes into the error.

Each outcome is logged on ``mavdq.link.requests`` (DEBUG) with ``request_kind``,
``attempts`` and ``answered`` as record attributes, which is how the lossy-link
benchmark counts what each kind of request needed.
"""

from __future__ import annotations

import asyncio
import logging
import weakref
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from mavdq.link.codec import mavlink
from mavdq.link.endpoint import MavlinkEndpoint, Message, MessageQueue, Subscription, Target
from mavdq.link.errors import CommandRejected

log = logging.getLogger(__name__)

_DUE = 1e-6
"""A time this close counts as reached: an event loop fires timers within its clock
resolution, and a lockstep clock moves in physics steps, so exact comparisons could
wait for an instant that never comes."""
HEARTBEAT_LATE = 1.25
"""A HEARTBEAT this many periods late is asked for (autopilots send it at 1 Hz, as the GCS:
MAVLink heartbeat protocol), ``HEARTBEAT_ASKS`` times a period until it comes: at 30 % loss
each way an ask fails half the time, so the ~18 asks before a 3 s link-loss watchdog
leave a false loss about 1e-5 likely per late HEARTBEAT (asking every 0.25 s, 1e-2). PX4
(mavlink_receiver.cpp handle_request_message_command: any stream by its id) and ArduPilot
(GCS_Common.cpp mavlink_id_to_ap_message_id: MSG_HEARTBEAT) send one on request."""
HEARTBEAT_ASKS = 10
_FINAL_OR_PENDING = (mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_IN_PROGRESS)
_PARAM_COUNT = 7


@dataclass(frozen=True, slots=True)
class Asked:
    """How a request ended: its answer (None when the timeout passed first) and how many
    times it was sent."""

    answer: Message | None
    attempts: int
    waited_s: float


async def ask_until_answered(
    send: Callable[[int], None],
    replies: MessageQueue,
    is_answer: Callable[[Message], bool],
    *,
    resend_s: float,
    timeout_s: float,
    kind: str,
    max_attempts: int | None = None,
) -> Asked:
    """Call ``send(attempt)`` (0, 1, ...) every ``resend_s`` until a message from
    ``replies`` passes ``is_answer`` or ``timeout_s`` has passed since the first send.

    ``replies`` must be open before the call, so an answer to the first attempt cannot
    slip past. ``is_answer`` may raise to end the request early (a refusal).
    ``max_attempts`` caps the sends (the wait still runs to ``timeout_s``).
    """
    if not resend_s > 0 or not timeout_s >= 0:
        raise ValueError(f"resend_s must be > 0 and timeout_s >= 0, got {resend_s}, {timeout_s}")
    if max_attempts is not None and max_attempts < 1:
        raise ValueError(f"max_attempts must be at least 1, got {max_attempts}")
    loop = asyncio.get_running_loop()
    start = loop.time()
    deadline = start + timeout_s
    attempts = 0
    next_send = start
    answer: Message | None = None
    while True:
        now = loop.time()
        if attempts and now >= deadline - _DUE:
            break
        may_send = max_attempts is None or attempts < max_attempts
        if may_send and now >= next_send - _DUE:
            send(attempts)
            attempts += 1
            next_send = now + resend_s
            may_send = max_attempts is None or attempts < max_attempts
        remaining = (min(next_send, deadline) if may_send else deadline) - loop.time()
        if remaining <= _DUE:
            continue  # due now: the next pass sends again or gives up
        try:
            reply = await replies.get(remaining)
        except TimeoutError:
            continue
        if is_answer(reply):
            answer = reply
            break
    waited = loop.time() - start
    log.debug(
        "%s: %s after %d attempt(s) in %.2f s",
        kind,
        "answered" if answer is not None else "unanswered",
        attempts,
        waited,
        extra={"request_kind": kind, "attempts": attempts, "answered": answer is not None},
    )
    return Asked(answer, attempts, waited)


def command_name(command: int) -> str:
    """``MAV_CMD_DO_SET_MODE (176)``: how errors name a command."""
    entry = mavlink.enums["MAV_CMD"].get(command)
    return f"{entry.name} ({command})" if entry is not None else f"MAV_CMD {command}"


def result_name(result: int) -> str:
    entry = mavlink.enums["MAV_RESULT"].get(result)
    return entry.name if entry is not None else f"MAV_RESULT {result}"


def from_target(target: Target) -> Callable[[Message], bool]:
    def accept(msg: Message) -> bool:
        return (msg.get_srcSystem(), msg.get_srcComponent()) == (target.system, target.component)

    return accept


def command_long(
    endpoint: MavlinkEndpoint, command: int, params: Sequence[float], confirmation: int
) -> Message:
    """COMMAND_LONG to the endpoint's target; ``confirmation`` counts the resends
    (MAVLink command protocol)."""
    if len(params) > _PARAM_COUNT:
        raise ValueError(f"COMMAND_LONG takes at most 7 params, got {len(params)}")
    values = [float(p) for p in params] + [0.0] * (_PARAM_COUNT - len(params))
    target = endpoint.require_target()
    msg: Message = mavlink.MAVLink_command_long_message(
        target.system, target.component, command, confirmation & 0xFF, *values
    )
    return msg


@dataclass
class _Owed:
    """ACKs of one command still expected on a link, until when (loop time), and the
    subscription that counts those that come between two exchanges."""

    count: int
    until: float
    subscription: Subscription | None = None


_LATE_ACKS: weakref.WeakKeyDictionary[MavlinkEndpoint, dict[int, _Owed]] = (
    weakref.WeakKeyDictionary()
)
"""per link, per command: the late ACKs the last exchange left owed"""


def late_acks(endpoint: MavlinkEndpoint, command: int) -> Callable[[], bool]:
    """For an exchange of ``command`` about to start: ``skip()`` says True for each of the
    ACKs the last exchange of that command on this link left owed (:func:`owe_late_acks`)
    and that did not come before this one began, while they may still come. An ACK names
    its command, not the send it answers (:mod:`mavdq.link.commands`)."""
    loop = asyncio.get_running_loop()
    owed = _LATE_ACKS.setdefault(endpoint, {}).pop(command, None)
    expected, until = (0, 0.0)
    if owed is not None:
        if owed.subscription is not None:
            owed.subscription.cancel()
        expected, until = owed.count, owed.until

    def skip() -> bool:
        nonlocal expected
        if expected > 0 and loop.time() < until:
            expected -= 1  # an answer to a send of the exchange before
            return True
        return False

    return skip


def owe_late_acks(
    endpoint: MavlinkEndpoint,
    command: int,
    count: int,
    started: float,
    answered: float | None = None,
) -> None:
    """An exchange of ``command`` that began at ``started`` and was answered at
    ``answered`` (loop times; default now) ends with ``count`` of its sends' ACKs not
    seen: those that still come before the next exchange of it are counted off, and the
    next one passes over the rest, for as long again after the answer as the answer took
    (PX4 sends a requested message before its ACK: that ACK comes at once)."""
    owing = _LATE_ACKS.setdefault(endpoint, {})
    previous = owing.pop(command, None)
    if previous is not None and previous.subscription is not None:
        previous.subscription.cancel()
    if count <= 0:
        return
    loop = asyncio.get_running_loop()
    end = loop.time() if answered is None else answered
    owed = _Owed(count, end + (end - started))
    addressed = ack_for_us(endpoint, command)

    def paid(msg: Message, _t: float) -> None:
        if not addressed(msg):
            return
        owed.count -= 1
        if (owed.count <= 0 or loop.time() >= owed.until) and owed.subscription is not None:
            owed.subscription.cancel()
            owed.subscription = None

    owed.subscription = endpoint.subscribe("COMMAND_ACK", paid)
    owing[command] = owed


def ack_for_us(endpoint: MavlinkEndpoint, command: int) -> Callable[[Message], bool]:
    """A COMMAND_ACK answering ``command`` from the target to this GCS (MAVLink command
    protocol: matched by ``command`` and source, system and component: another component
    of the vehicle, a camera or a companion, may answer the same command number for
    itself; an ACK addressed elsewhere is not ours)."""
    target = endpoint.require_target()
    our_system = endpoint.codec.mav.srcSystem
    our_component = endpoint.codec.mav.srcComponent

    def ours(ack: Message) -> bool:
        if (
            ack.command != command
            or ack.get_srcSystem() != target.system
            or ack.get_srcComponent() != target.component
        ):
            return False
        # target_system is a MAVLink 2 extension; 0 means "not filled in".
        if ack.target_system not in (0, our_system):
            return False
        return bool(ack.target_component in (0, our_component))

    return ours


async def request_message(
    endpoint: MavlinkEndpoint,
    name: str,
    *,
    resend_s: float,
    timeout_s: float,
    command: int = mavlink.MAV_CMD_REQUEST_MESSAGE,
    params: Sequence[float] | None = None,
    accept: Callable[[Message], bool] | None = None,
) -> Asked:
    """Ask the target for one ``name`` message with MAV_CMD_REQUEST_MESSAGE (common.xml;
    param1 the message id) until one arrives, whether or not an ACK came.

    Any ``name`` from the target counts, streamed or sent on request. UNSUPPORTED ends
    the request at once with :class:`CommandRejected`; another refusal may be passing
    (PX4 answers DENIED when the stream could not send the message just then,
    mavlink_receiver.cpp handle_request_message_command), so the asking goes on, and
    only if no message came by ``timeout_s`` is the last refusal raised.
    ``command``/``params`` ask another way (MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES).
    """
    msg_id = getattr(mavlink, f"MAVLINK_MSG_ID_{name}", None)
    if msg_id is None:
        raise ValueError(f"no MAVLink message named {name!r}")
    target = endpoint.require_target()
    args = (float(msg_id),) if params is None else tuple(params)
    source = from_target(target)
    acked = ack_for_us(endpoint, command)
    late = late_acks(endpoint, command)  # a refusal of the request before is not this one's
    acks = 0
    refusals: list[int] = []

    def refused(result: int) -> CommandRejected:
        return CommandRejected(
            f"{command_name(command)} for {name} refused by system {target.system}: "
            f"{result_name(result)}",
            command,
            result,
        )

    def is_answer(msg: Message) -> bool:
        nonlocal acks
        if msg.get_type() == "COMMAND_ACK":
            if not acked(msg) or late():
                return False
            acks += 1
            if msg.result not in _FINAL_OR_PENDING:
                if msg.result == mavlink.MAV_RESULT_UNSUPPORTED:
                    raise refused(msg.result)
                refusals.append(msg.result)
            return False
        return accept is None or accept(msg)

    def send(attempt: int) -> None:
        endpoint.send(command_long(endpoint, command, args, attempt))

    started = asyncio.get_running_loop().time()
    with endpoint.queue(name, "COMMAND_ACK", predicate=source) as replies:
        asked = await ask_until_answered(
            send, replies, is_answer, resend_s=resend_s, timeout_s=timeout_s, kind=name
        )
        # PX4 sends the message, then its ACK: often in the same read, behind the answer
        acks += sum(
            1
            for msg in replies.drain()
            if msg.get_type() == "COMMAND_ACK" and acked(msg) and not late()
        )
    # the message answers, not an ACK: each send's ACK not seen yet may still come, and
    # would read as the next request's (an UNSUPPORTED for another message ended it)
    owe_late_acks(endpoint, command, asked.attempts - acks, started)
    if asked.answer is None and refusals:
        raise refused(refusals[-1])
    return asked


def heartbeat_request(endpoint: MavlinkEndpoint) -> Callable[[int], None]:
    """``send(attempt)`` of MAV_CMD_REQUEST_MESSAGE(HEARTBEAT), for :func:`ask_until_answered`
    over a queue the caller watches (HEARTBEAT and whatever else shows the state)."""

    request, heartbeat = mavlink.MAV_CMD_REQUEST_MESSAGE, (mavlink.MAVLINK_MSG_ID_HEARTBEAT,)

    def send(attempt: int) -> None:
        endpoint.send(command_long(endpoint, request, heartbeat, attempt))

    return send
