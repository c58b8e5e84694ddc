"""Link-loss watchdog and reboot detector: when the autopilot goes silent or restarts
mid-flight, mavdq stops commanding and lets the autopilot's own failsafe act.

* **Link loss**: no HEARTBEAT from the target for ``failsafe.link_loss_s`` (3 s by
  default, the silence after which MAVSDK drops a system). A timer that each HEARTBEAT
  re-arms fires it; nothing polls. A HEARTBEAT a period late is asked for
  (MAV_CMD_REQUEST_MESSAGE, :func:`~mavdq.link.requests.request_message`) until one comes:
  on a lossy link three 1 Hz HEARTBEATs in a row are lost often enough (at 30 % loss
  once in about 40 windows) to end a flight whose telemetry still flows. After a loss
  mavdq's setpoints stop reaching the vehicle as well, so PX4 leaves OFFBOARD once the
  newest setpoint is older than COM_OF_LOSS_T (the profile keeps it at most 2 s, below
  link_loss_s) and takes its COM_OBL_RC_ACT fallback
  (PX4 src/modules/commander/failsafe/failsafe.cpp ``fromOffboardLossActParam``);
  ArduPilot levels and holds altitude after GUID_TIMEOUT (ArduCopter/mode_guided.cpp
  ``angle_control_run``).
* **Reboot**: ``time_boot_ms`` of ATTITUDE or LOCAL_POSITION_NED falling by more than
  ``samples.reboot_time_drop_s``, or a HEARTBEAT showing the vehicle disarmed while mavdq
  flies it. The watch subscribes before the control loop does, so the loop is stopped
  before the sample from the new time base reaches it.
* **Return**: the next HEARTBEAT after a loss. Without ``--resume`` the flight ended at
  the loss. With it, :func:`resume` re-enters offboard only if the vehicle is armed,
  airborne and in a mode the link loss explains: still the offboard mode, PX4's Hold
  (COM_OBL_RC_ACT = 5: ``--resume`` refuses to fly with another, and ``--set-params``
  sets it) or ArduPilot's GUIDED after
  GUID_TIMEOUT. Any other mode means someone else has the vehicle (a pilot's POSCTL
  looks exactly like PX4's Position fallback, so that one is never resumed), and mavdq
  never switches it back.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections.abc import Awaitable, Callable
from dataclasses import asdict, dataclass
from typing import Any

from mavdq.config.schema import ControllerConfig
from mavdq.link.codec import mavlink
from mavdq.link.endpoint import MavlinkEndpoint, Message, Subscription, is_vehicle_heartbeat
from mavdq.link.errors import LinkError
from mavdq.link.profiles import AutopilotProfile
from mavdq.link.profiles.base import MODE_MESSAGES, is_armed, mode_shown
from mavdq.service.loop import ControlLoop
from mavdq.service.state import StateAssembler

RESUMABLE_MODES = {
    "px4": frozenset({"OFFBOARD", "AUTO.LOITER"}),
    "ardupilot": frozenset({"GUIDED", "GUIDED_NOGPS"}),
}
"""Modes a link loss alone explains (module docstring); anything else is a takeover."""


@dataclass(slots=True)
class LinkWatchStats:
    heartbeats: int = 0
    longest_silence_s: float = 0.0
    losses: int = 0
    returns: int = 0
    resumes: int = 0
    reboots: int = 0


class LinkWatch:
    """Watches the target's HEARTBEATs and boot clock; ``on_lost(text)`` on loss or reboot.

    Subscribe with :meth:`subscribe` before the control loop subscribes; :meth:`start`
    arms the watchdog once mavdq commands the vehicle, :meth:`stop` disarms it.
    ``commanding()`` tells whether mavdq flies the vehicle right now (a disarm is
    then a failsafe, not the end of a landing).
    """

    def __init__(
        self,
        system: int,
        component: int,
        *,
        link_loss_s: float,
        reboot_drop_s: float,
        on_lost: Callable[[str], None],
        commanding: Callable[[], bool],
        ask_heartbeat: Callable[[float], Awaitable[object]] | None = None,
        ask_after_s: float = math.inf,
    ) -> None:
        self.system = system
        self.component = component
        self.link_loss_s = link_loss_s
        self._reboot_drop_ms = reboot_drop_s * 1000.0
        self._on_lost = on_lost
        self._commanding = commanding
        self.stats = LinkWatchStats()
        self.lost = False
        self.silence_s = 0.0
        """length of the last loss, from the last HEARTBEAT before it to the first after"""
        self._loop = asyncio.get_running_loop()
        self._watching = False
        self._timer: asyncio.TimerHandle | None = None
        self._timer_due = 0.0
        self._counting_from = 0.0
        """the silence counts from here: the start, or the last HEARTBEAT since"""
        self._ask_heartbeat = ask_heartbeat
        """``ask_heartbeat(timeout_s)`` asks for a HEARTBEAT until one comes or timeout_s"""
        self._ask_after_s = ask_after_s
        self._ask_timer: asyncio.TimerHandle | None = None
        self._ask_due = 0.0
        self._asking: asyncio.Task[None] | None = None
        self._last_heartbeat: float | None = None
        self._newest_boot_ms: int | None = None
        self._returned = asyncio.Event()

    def subscribe(self, endpoint: MavlinkEndpoint) -> list[Subscription]:
        return [
            endpoint.subscribe("HEARTBEAT", self.on_heartbeat),
            endpoint.subscribe("ATTITUDE", self.on_sample),
            endpoint.subscribe("LOCAL_POSITION_NED", self.on_sample),
        ]

    def start(self) -> None:
        """Watch from now: the silence before the first HEARTBEAT counts from here."""
        self._watching = True
        self._rearm(self._loop.time())

    def stop(self) -> None:
        self._watching = False
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None
        self._stop_asking()

    def summary(self) -> dict[str, Any]:
        out = asdict(self.stats)
        out["longest_silence_s"] = round(out["longest_silence_s"], 3)
        return out

    # --- callbacks from the link -----------------------------------------------------

    def _from_target(self, msg: Message) -> bool:
        return msg.get_srcSystem() == self.system and msg.get_srcComponent() == self.component

    def on_heartbeat(self, msg: Message, t: float) -> None:
        if not self._from_target(msg) or not is_vehicle_heartbeat(msg):
            return  # another member of the link: it says nothing of the vehicle's link
        stats = self.stats
        stats.heartbeats += 1
        if self._last_heartbeat is not None:
            stats.longest_silence_s = max(stats.longest_silence_s, t - self._last_heartbeat)
        if self.lost:
            self.lost = False
            self.silence_s = t - (self._last_heartbeat or t)
            stats.returns += 1
            self._returned.set()
        self._last_heartbeat = t
        if not self._watching:
            return
        self._rearm(t)
        if self._commanding() and not is_armed(msg):
            self._trip(
                "autopilot reports disarmed mid-flight (reboot, kill switch or its own "
                "failsafe): mavdq stopped commanding"
            )

    def on_sample(self, msg: Message, _t: float) -> None:
        if not self._from_target(msg):
            return
        boot = msg.time_boot_ms
        newest = self._newest_boot_ms
        if newest is not None and newest - boot > self._reboot_drop_ms:
            self.stats.reboots += 1
            self._newest_boot_ms = boot
            if self._watching:
                self._trip(
                    f"autopilot rebooted (time_boot_ms fell from {newest / 1000:.1f} s to "
                    f"{boot / 1000:.1f} s): mavdq stopped commanding"
                )
            return
        if newest is None or boot > newest:
            self._newest_boot_ms = boot

    # --- the watchdog --------------------------------------------------------------------

    def _rearm(self, t: float) -> None:
        """Count the silence from ``t``. A timer already set stays: when it fires it sets
        itself again for the silence counted from the newest ``t`` (:meth:`_later`), so a
        HEARTBEAT costs no timer of its own, and each timer fires when it did before."""
        self._counting_from = t
        if self._timer is None:
            self._timer_due = t + self.link_loss_s
            self._timer = self._loop.call_at(self._timer_due, self._expired)
        if (
            self._ask_timer is None
            and self._ask_heartbeat is not None
            and self._ask_after_s < self.link_loss_s
        ):
            self._ask_due = t + self._ask_after_s
            self._ask_timer = self._loop.call_at(self._ask_due, self._start_asking)

    def _later(self, due: float, after_s: float) -> float | None:
        """When a timer set for ``due`` (``after_s`` into a silence) fires: the later time
        it must fire at, as the silence counts from a newer HEARTBEAT (None: it is due)."""
        later = self._counting_from + after_s
        return later if later > due else None

    def _start_asking(self) -> None:
        """The HEARTBEAT is late: ask for it until it comes or the loss would be declared."""
        self._ask_timer = None
        later = self._later(self._ask_due, self._ask_after_s)
        if later is not None:  # (a HEARTBEAT came since it was set: not late yet)
            self._ask_due = later
            self._ask_timer = self._loop.call_at(later, self._start_asking)
            return
        if not self._watching or self.lost or self._ask_heartbeat is None:
            return
        ask, within = self._ask_heartbeat, self.link_loss_s - self._ask_after_s

        async def asking() -> None:
            with contextlib.suppress(LinkError):  # refused: the watchdog decides as before
                await ask(within)

        self._asking = self._loop.create_task(asking(), name="asking for a HEARTBEAT")

    def _stop_asking(self) -> None:
        if self._ask_timer is not None:
            self._ask_timer.cancel()
            self._ask_timer = None
        if self._asking is not None:
            self._asking.cancel()
            self._asking = None

    def _expired(self) -> None:
        self._timer = None
        later = self._later(self._timer_due, self.link_loss_s)
        if later is not None:
            self._timer_due = later
            self._timer = self._loop.call_at(later, self._expired)
            return
        if not self._watching or self.lost:
            return
        self.lost = True
        self._stop_asking()
        self._returned.clear()
        self.stats.losses += 1
        self._trip(
            f"link lost: no HEARTBEAT from the autopilot for {self.link_loss_s:g} s "
            "(failsafe.link_loss_s); mavdq stopped commanding and the autopilot's own "
            "failsafe acts (PX4: COM_OBL_RC_ACT after COM_OF_LOSS_T, ArduPilot: GUID_TIMEOUT)"
        )

    def _trip(self, text: str) -> None:
        self._on_lost(text)

    async def wait_return(self, timeout: float, cancel: asyncio.Event) -> bool:
        """True once a HEARTBEAT comes back; False after ``timeout`` or once ``cancel`` is set."""
        if not self.lost:
            return True
        back = asyncio.ensure_future(self._returned.wait())
        stop = asyncio.ensure_future(cancel.wait())
        try:
            await asyncio.wait({back, stop}, timeout=timeout, return_when=asyncio.FIRST_COMPLETED)
        finally:
            for task in (back, stop):
                task.cancel()
        # (a HEARTBEAT may have cleared ``lost`` meanwhile; mypy keeps it narrowed to True)
        return not self.lost and not cancel.is_set()  # type: ignore[unreachable]


# --- --resume --------------------------------------------------------------------------


def resume_refusal(
    profile: AutopilotProfile,
    heartbeat: Message | None,
    state: StateAssembler,
    origin_down: float,
    config: ControllerConfig,
    landed_state: int | None,
) -> str:
    """Why offboard must not be re-entered after the link came back ("" when it may)."""
    if heartbeat is None or not is_armed(heartbeat):
        return "the vehicle is disarmed"
    mode = profile.decode_mode(heartbeat)
    if mode not in RESUMABLE_MODES.get(profile.name, frozenset()):
        return f"the autopilot is in {mode}, which a link loss does not explain: a takeover"
    if landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND:
        return "the vehicle is on the ground"
    height = origin_down - state.position.values[2] if state.position is not None else -math.inf
    if height <= config.flight.liftoff_height_m:
        return f"the vehicle is not airborne ({height:.2f} m above take-off)"
    return ""


async def _fresh_state(loop: ControlLoop, limit_s: float) -> bool:
    clock = asyncio.get_running_loop()
    deadline = clock.time() + limit_s
    while loop.state.age(clock.time()) > loop.telemetry_timeout_s:
        if clock.time() >= deadline:
            return False
        await asyncio.sleep(loop.period)
    return True


async def _setpoints_flowing(loop: ControlLoop, seconds: float, ready: asyncio.Event) -> None:
    """Set ``ready`` once ``seconds`` worth of new setpoints have gone out (PX4's rule)."""
    start = loop.stats.ticks
    needed = max(1, round(seconds / loop.period))
    while loop.stats.ticks - start < needed:
        await asyncio.sleep(loop.period)
    ready.set()


async def _enter_offboard(
    profile: AutopilotProfile, endpoint: MavlinkEndpoint, loop: ControlLoop
) -> None:
    """The profile's offboard entry, with half a second of setpoints first (PX4's rule)."""
    ready = asyncio.Event()
    flowing = asyncio.ensure_future(_setpoints_flowing(loop, 0.5, ready))
    try:
        await profile.enter_offboard(endpoint, ready)
    finally:
        flowing.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await flowing


async def resume(
    *,
    watch: LinkWatch,
    endpoint: MavlinkEndpoint,
    profile: AutopilotProfile,
    loop: ControlLoop,
    config: ControllerConfig,
    origin_down: float,
    cancel: asyncio.Event,
    failsafe: Callable[[str], None],
    status: Callable[[str], None],
) -> bool:
    """``--resume``: wait for the link, then re-enter offboard if nobody else took over.

    True once offboard is re-entered and the loop flies again; False ends the flight
    (the reason is listed as a failsafe). While waiting, mavdq sends nothing.
    """
    wait_s = config.failsafe.link_resume_wait_s
    status(f"link lost: waiting up to {wait_s:g} s for it to return (--resume)")
    if not await watch.wait_return(wait_s, cancel):
        if not cancel.is_set():
            failsafe(f"link did not return within {wait_s:g} s (failsafe.link_resume_wait_s)")
        return False
    silence = watch.silence_s
    if not await _fresh_state(loop, config.failsafe.stale_land_after_s):
        failsafe(f"link returned after {silence:.1f} s without fresh telemetry: not resuming")
        return False
    hb = endpoint.target_heartbeat
    ext = endpoint.latest("EXTENDED_SYS_STATE")
    reason = resume_refusal(
        profile,
        hb[0] if hb is not None else None,
        loop.state,
        origin_down,
        config,
        ext[0].landed_state if ext is not None else None,
    )
    if reason:
        failsafe(f"link returned after {silence:.1f} s; not resuming: {reason}")
        return False
    assert hb is not None  # (resume_refusal refuses without one)
    left_in = profile.decode_mode(hb[0])
    # Setpoints flow while the autopilot is still in the mode the loss left it in, which is
    # no takeover; any other mode but offboard is someone else's, and ends the resume.
    entering = asyncio.ensure_future(_enter_offboard(profile, endpoint, loop))
    taken_by: list[str] = []

    def watch_mode(msg: Message, _t: float) -> None:
        shown = mode_shown(endpoint, msg)
        if shown is None or profile.is_offboard_mode(shown) or taken_by:
            return
        mode = profile.decode_mode(shown)
        if mode != left_in:
            taken_by.append(mode)
            loop.stop()
            entering.cancel()

    subscriptions = [endpoint.subscribe(name, watch_mode) for name in MODE_MESSAGES]
    loop.resume()
    try:
        await entering
    except asyncio.CancelledError:
        current = asyncio.current_task()
        if not taken_by or (current is not None and current.cancelling()):
            raise  # the flight itself is being cancelled
    except LinkError as exc:
        loop.stop()
        failsafe(f"link returned after {silence:.1f} s; re-entering offboard failed: {exc}")
        return False
    finally:
        for subscription in subscriptions:
            subscription.cancel()
    if taken_by:
        failsafe(
            f"link returned after {silence:.1f} s; not resuming: the autopilot switched "
            f"from {left_in} to {taken_by[0]} while offboard was re-entered: a takeover; "
            "mavdq stopped sending setpoints"
        )
        return False
    if watch.lost or not loop.resumed():
        loop.stop()
        return False  # lost again, or a takeover or reboot while re-entering
    watch.stats.resumes += 1
    failsafe(f"link returned after {silence:.1f} s: re-entered {profile.name} offboard (--resume)")
    return True
