"""What mavdq needs from an autopilot, whatever its flavour: modes, arming, setpoints, params."""

from __future__ import annotations

import asyncio
import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import ClassVar, Protocol

from mavdq.link.codec import mavlink
from mavdq.link.commands import CommandSender
from mavdq.link.endpoint import MavlinkEndpoint, Message
from mavdq.link.errors import LinkError
from mavdq.link.params import ParamClient, ParamEncoding
from mavdq.link.requests import (
    HEARTBEAT_ASKS,
    HEARTBEAT_LATE,
    ask_until_answered,
    heartbeat_request,
)
from mavdq.link.settings import LinkSettings

# SET_ATTITUDE_TARGET as a body-rate setpoint: bit 7 (ATTITUDE_IGNORE) set, the three
# rate bits 0-2 and the throttle bit 6 clear. Both autopilots read it so:
# PX4 src/modules/mavlink/mavlink_receiver.cpp handle_message_set_attitude_target
#   (body rates need roll and pitch present; yaw NaN if bit 2 set);
# ArduPilot ArduCopter/GCS_MAVLink_Copter.cpp handle_message_set_attitude_target
#   (all three rates or none; throttle must not be ignored).
RATE_SETPOINT_TYPE_MASK = mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE  # 128
_IDENTITY_QUATERNION = (1.0, 0.0, 0.0, 0.0)  # ignored by both, but a valid unit quaternion


class ModeFields(Protocol):
    """HEARTBEAT's two mode fields on their own (CURRENT_MODE carries them as well)."""

    base_mode: int
    custom_mode: int


ModeSource = Message | ModeFields
"""What the mode decoders read: a HEARTBEAT, or its mode fields from another message."""

MODE_MESSAGES = ("HEARTBEAT", "CURRENT_MODE")
"""the messages that show the autopilot's flight mode (subscribe :func:`mode_shown` to both)"""


@dataclass(slots=True)
class _CurrentModeFields:
    custom_mode: int
    base_mode: int = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


def mode_shown(endpoint: MavlinkEndpoint, msg: Message) -> ModeSource | None:
    """The flight mode ``msg`` shows of the target autopilot: its own HEARTBEAT, or its
    CURRENT_MODE (development.xml: HEARTBEAT's custom_mode word, custom by definition;
    PX4 sends it on every change, before the next 1 Hz HEARTBEAT). None for anything
    else: a ground station's or a companion's HEARTBEAT (MAV_TYPE_GCS,
    MAV_AUTOPILOT_INVALID) carries no mode, even under the vehicle's system id."""
    if msg.get_type() == "CURRENT_MODE":
        return _CurrentModeFields(msg.custom_mode) if endpoint.from_target(msg) else None
    return msg if endpoint.is_target_heartbeat(msg) else None


@dataclass(frozen=True, slots=True)
class ParamProblem:
    """A parameter that stops mavdq from flying, and the value that fixes it."""

    name: str
    actual: float | int
    fix_value: float | int
    message: str


def is_armed(heartbeat: Message) -> bool:
    return bool(heartbeat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


class AutopilotProfile(ABC):
    """One autopilot flavour. Subclasses cite the autopilot source for every number."""

    name: ClassVar[str]
    autopilot: ClassVar[int]  # MAV_AUTOPILOT_* in HEARTBEAT
    param_encoding: ClassVar[ParamEncoding]
    tilt_compensation_by_controller: ClassVar[bool]
    """True: mavdq divides thrust by cos φ cos θ; False: the autopilot boosts it (DESIGN §7)."""
    takeoff_by_autopilot: ClassVar[bool]
    """True: :meth:`takeoff` climbs under the autopilot; False: mavdq's controller flies it."""

    def __init__(self, settings: LinkSettings) -> None:
        self.settings = settings

    # --- helpers other parts use -------------------------------------------------

    def commands(self, endpoint: MavlinkEndpoint) -> CommandSender:
        return CommandSender(endpoint, self.settings.command)

    def params(self, endpoint: MavlinkEndpoint) -> ParamClient:
        return ParamClient(endpoint, self.settings.params, self.param_encoding)

    # --- modes ---------------------------------------------------------------------

    @abstractmethod
    def decode_mode(self, heartbeat: ModeSource) -> str:
        """The flight mode's name as the autopilot's own GCS shows it."""

    @abstractmethod
    def is_offboard_mode(self, heartbeat: ModeSource) -> bool:
        """True when the autopilot follows SET_ATTITUDE_TARGET from us."""

    @property
    @abstractmethod
    def offboard_mode_name(self) -> str:
        """The mode :meth:`enter_offboard` enters, as the autopilot's own GCS names it."""

    @abstractmethod
    async def enter_offboard(
        self, endpoint: MavlinkEndpoint, setpoint_stream_ready: asyncio.Event
    ) -> None:
        """Switch to the mode that takes our setpoints; returns once HEARTBEAT shows it.

        ``setpoint_stream_ready`` is set by the caller once setpoints are streaming;
        PX4 waits for it (it arms in OFFBOARD, or switches to it armed, only with a stream),
        ArduPilot does not.
        """

    # --- arming, take-off, landing -------------------------------------------------

    async def arm(self, endpoint: MavlinkEndpoint) -> None:
        """MAV_CMD_COMPONENT_ARM_DISARM p1 = 1, confirmed by HEARTBEAT's armed flag."""
        await self._command_until(
            endpoint,
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
            (1.0,),
            is_armed,
            "arming",
        )

    async def disarm(self, endpoint: MavlinkEndpoint) -> None:
        await self._command_until(
            endpoint,
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
            (0.0,),
            lambda hb: not is_armed(hb),
            "disarming",
        )

    async def takeoff(self, endpoint: MavlinkEndpoint, height_m: float) -> None:
        """Climb to ``height_m`` under the autopilot (only if :attr:`takeoff_by_autopilot`)."""
        raise LinkError(f"{self.name}: take-off is flown by mavdq's controller, not the autopilot")

    @abstractmethod
    async def land(self, endpoint: MavlinkEndpoint) -> None:
        """Hand the vehicle to the autopilot's own landing."""

    # --- setpoints -----------------------------------------------------------------

    def encode_rate_setpoint(
        self,
        body_rates_frd: Sequence[float],
        thrust: float,
        *,
        target_system: int,
        target_component: int,
        time_boot_ms: int = 0,
    ) -> mavlink.MAVLink_set_attitude_target_message:
        """SET_ATTITUDE_TARGET carrying FRD body rates (rad/s) and normalised thrust.

        Thrust is clamped to [0, 1] (both autopilots clamp too); NaN or infinite input
        is a caller bug and raises ``ValueError`` rather than reaching the vehicle.
        """
        # Plain unpacking and one chained test: this runs on every tick, between the
        # telemetry and the setpoint, where generator expressions cost several µs.
        p, q, r = body_rates_frd
        p, q, r, thrust = float(p), float(q), float(r), float(thrust)
        isfinite = math.isfinite
        if not (isfinite(p) and isfinite(q) and isfinite(r) and isfinite(thrust)):
            raise ValueError(f"rate setpoint must be finite, got rates {(p, q, r)} thrust {thrust}")
        return mavlink.MAVLink_set_attitude_target_message(
            time_boot_ms,
            target_system,
            target_component,
            RATE_SETPOINT_TYPE_MASK,
            _IDENTITY_QUATERNION,
            p,
            q,
            r,
            min(max(thrust, 0.0), 1.0),
        )

    # --- parameters ------------------------------------------------------------------

    @abstractmethod
    async def check_params(self, endpoint: MavlinkEndpoint) -> list[ParamProblem]:
        """Every parameter that would make mavdq fly wrongly, with its fix."""

    async def resume_problems(self, endpoint: MavlinkEndpoint) -> list[ParamProblem]:
        """The parameters that would keep ``--resume`` from ever resuming, with their fix
        (none by default: the autopilot's link-loss mode is one mavdq resumes from)."""
        return []

    async def fix_params(self, endpoint: MavlinkEndpoint, problems: Sequence[ParamProblem]) -> None:
        """Set each problem's ``fix_value`` (what ``--set-params`` does)."""
        client = self.params(endpoint)
        for problem in problems:
            await client.set(problem.name, problem.fix_value)

    # --- shared mechanics ------------------------------------------------------------

    async def _command_until(
        self,
        endpoint: MavlinkEndpoint,
        command: int,
        params: Sequence[float],
        reached: Callable[[Message], bool],
        what: str,
        watch: tuple[str, ...] = ("HEARTBEAT",),
    ) -> None:
        """Send a command, then wait until a message from the target shows its effect."""
        target = endpoint.require_target()

        def from_target(msg: Message) -> bool:
            return (msg.get_srcSystem(), msg.get_srcComponent()) == (
                target.system,
                target.component,
            )

        limit = self.settings.mode_change_timeout_s
        beat = self.settings.heartbeat_period_s
        with endpoint.queue(*watch, predicate=from_target) as updates:
            await self.commands(endpoint).long(command, params)
            loop = asyncio.get_running_loop()
            deadline = loop.time() + limit
            late = loop.time() + min(HEARTBEAT_LATE * beat, limit)
            while (remaining := late - loop.time()) > 0:
                try:
                    update = await updates.get(remaining)
                except TimeoutError:
                    break
                if reached(update):
                    return
            # The streamed HEARTBEAT that would show it is late (lost?): ask for one.
            if deadline - loop.time() > 0:
                asked = await ask_until_answered(
                    heartbeat_request(endpoint),
                    updates,
                    reached,
                    resend_s=beat / HEARTBEAT_ASKS,
                    timeout_s=deadline - loop.time(),
                    kind=f"HEARTBEAT showing {what}",
                )
                if asked.answer is not None:
                    return
        last = endpoint.target_heartbeat
        now = self.decode_mode(last[0]) if last is not None else "unknown"
        state = "armed" if last is not None and is_armed(last[0]) else "disarmed"
        raise LinkError(
            f"{self.name}: {what} accepted but not shown by HEARTBEAT within {limit:g} s "
            f"(mode {now}, {state})"
        )
