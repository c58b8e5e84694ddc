"""The flight's backend over mavdq's own MAVLink link (:class:`MavlinkEndpoint`): SITL, a
vehicle on a serial link, or the built-in mock on its virtual clock. Only the endpoint
and the setpoint sink differ between those.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from typing import Any

from mavdq.config.schema import ControllerConfig
from mavdq.control.types import RateSetpoint, Setpoint
from mavdq.errors import UserError
from mavdq.link import AutopilotProfile, MavlinkEndpoint, profile_for, request_streams
from mavdq.link.connection import ConnectionSpec
from mavdq.link.endpoint import ALL_MESSAGES, Message
from mavdq.link.profiles.base import MODE_MESSAGES, ParamProblem, is_armed, mode_shown
from mavdq.link.requests import HEARTBEAT_ASKS, HEARTBEAT_LATE, request_message
from mavdq.preflight import all_go, load_preflight_settings, no_go, run_checks, warnings
from mavdq.preflight.readiness import estimate_not_ready
from mavdq.service import link_watch
from mavdq.service.backend import FlightEvents, Target, Unsubscribe
from mavdq.service.link_watch import LinkWatch
from mavdq.service.loop import ControlLoop, LoopStats, SetpointSink
from mavdq.service.rate_watch import RateWatch
from mavdq.service.state import StateAssembler


def torque_over_mavlink(config_path: str) -> str:
    """Why a torque-level config cannot fly over MAVLink (one line)."""
    return (
        f"{config_path}: input: torque flies only on the built-in mock's in-process torque "
        "input; use a rate-level config over MAVLink"
    )


class MavlinkBackend:
    """A flight over one :class:`MavlinkEndpoint`.

    ``torque_sink`` is the built-in mock's in-process torque input: only there can an
    ``input: torque`` config fly.
    """

    def __init__(
        self,
        endpoint: MavlinkEndpoint,
        config: ControllerConfig,
        *,
        config_path: str,
        builtin_mock: bool = False,
        forced_autopilot: str | None = None,
        connection: ConnectionSpec | None = None,
        torque_sink: Callable[[Setpoint], None] | None = None,
    ) -> None:
        self.endpoint = endpoint
        self.config = config
        self.config_path = config_path
        self.builtin_mock = builtin_mock
        self.forced_autopilot = forced_autopilot
        self.connection = connection
        self.torque_sink = torque_sink
        self.name = endpoint.name
        self.tilt_compensation_by_controller = True
        self.positions_timed_by_autopilot = True
        self._profile: AutopilotProfile | None = None
        self._watch: LinkWatch | None = None
        self._rates: RateWatch | None = None
        self._silence_mark: tuple[float, int] | None = None

    @property
    def profile(self) -> AutopilotProfile:
        assert self._profile is not None, "connect() first"
        return self._profile

    # --- before flying ------------------------------------------------------------------

    async def connect(self) -> Target:
        settings = self.config.link
        target = await self.endpoint.wait_target(settings.target_timeout_s)
        profile = profile_for(target.autopilot, settings, self.forced_autopilot)
        self._profile = profile
        self.tilt_compensation_by_controller = profile.tilt_compensation_by_controller
        return Target(target.system, target.component, profile.name, profile.offboard_mode_name)

    async def param_problems(self, resume: bool = False) -> list[ParamProblem]:
        problems = await self.profile.check_params(self.endpoint)
        if resume:
            problems += await self.profile.resume_problems(self.endpoint)
        return problems

    async def fix_params(self, problems: list[ParamProblem]) -> None:
        await self.profile.fix_params(self.endpoint, problems)

    async def request_streams(self, rate_hz: float) -> None:
        await request_streams(self.profile.commands(self.endpoint), rate_hz=rate_hz)

    def setpoint_sink(self) -> SetpointSink:
        if self.config.input == "torque":
            if self.torque_sink is None:
                raise UserError(torque_over_mavlink(self.config_path))
            return self.torque_sink
        endpoint = self.endpoint
        encode = self.profile.encode_rate_setpoint
        target = endpoint.require_target()
        system, component = target.system, target.component

        def send(setpoint: Setpoint) -> None:
            assert isinstance(setpoint, RateSetpoint)
            endpoint.send(
                encode(
                    setpoint.body_rates,
                    setpoint.thrust,
                    target_system=system,
                    target_component=component,
                    time_boot_ms=endpoint.time_boot_ms(),
                )
            )

        return send

    def attach(self, loop: ControlLoop, events: FlightEvents) -> list[Unsubscribe]:
        endpoint = self.endpoint
        target = endpoint.require_target()
        beat = self.config.link.heartbeat_period_s
        watch = self._watch = LinkWatch(
            target.system,
            target.component,
            link_loss_s=self.config.failsafe.link_loss_s,
            reboot_drop_s=self.config.samples.reboot_time_drop_s,
            on_lost=events.link_lost,
            commanding=lambda: loop.commanding,
            ask_heartbeat=lambda within: request_message(
                endpoint, "HEARTBEAT", resend_s=beat / HEARTBEAT_ASKS, timeout_s=within
            ),
            ask_after_s=HEARTBEAT_LATE * beat,
        )

        rates = self._rates = RateWatch(
            self.profile.commands(endpoint),
            (target.system, target.component),
            rate_hz=self.config.loop_rate_hz,
            settings=self.config.link.streams,
            telemetry_timeout_s=self.config.failsafe.telemetry_timeout_s,
            commanding=lambda: loop.commanding,
            warn=events.status,
        )

        def watch_mode(msg: Message, _t: float) -> None:
            shown = mode_shown(endpoint, msg)
            if shown is not None and not self.profile.is_offboard_mode(shown):
                events.taken_over(self.profile.decode_mode(shown))

        subscriptions = [
            *watch.subscribe(endpoint),  # first: a reboot stops the loop before it sees one
            endpoint.subscribe("ATTITUDE", loop.on_attitude),
            endpoint.subscribe("LOCAL_POSITION_NED", loop.on_local_position),
            # PX4 counts its estimator's resets there, where it streams ODOMETRY
            endpoint.subscribe(
                "ODOMETRY",
                lambda msg, _t: loop.state.on_odometry_reset_counter(msg, msg.reset_counter),
            ),
            *(endpoint.subscribe(name, watch_mode) for name in MODE_MESSAGES),
            endpoint.subscribe(ALL_MESSAGES, rates.on_message),
        ]
        return [subscription.cancel for subscription in subscriptions]

    def estimate_missing(self, state: StateAssembler) -> str:
        """PX4 streams LOCAL_POSITION_NED before its estimate is valid, so its arrival is
        not enough: the estimator's flags (ESTIMATOR_STATUS on PX4, EKF_STATUS_REPORT on
        ArduPilot) and SYS_STATUS's pre-arm bit have the last word, by the rule preflight
        judges with (:func:`~mavdq.preflight.readiness.estimate_not_ready`)."""
        if state.position is None:
            return "no LOCAL_POSITION_NED yet"
        if state.attitude is None:
            return "no ATTITUDE yet"
        latest = self.endpoint.latest
        flags = latest("ESTIMATOR_STATUS") or latest("EKF_STATUS_REPORT")
        sys_status = latest("SYS_STATUS")
        return estimate_not_ready(
            flags[0] if flags is not None else None,
            sys_status[0] if sys_status is not None else None,
        )

    async def preflight(self, events: FlightEvents) -> None:
        """``mavdq preflight``'s checks, before arming: any no-go stops the flight."""
        settings = load_preflight_settings()
        results = await run_checks(
            self.endpoint,
            self.profile,
            self.config,
            measure_s=settings.measure_s,
            settings=settings,
            link=self.connection,
            estimator_wait_s=0.0,
            progress=events.status,
            signing=self.endpoint.codec.signing,
        )
        if not all_go(results):
            raise UserError(
                "preflight no-go: " + "; ".join(f"{r.name}: {r.fix}" for r in no_go(results))
            )
        for r in warnings(results):  # a go with a caveat: said, never a refusal
            events.status(f"preflight warning: {r.name}: {r.detail}; {r.fix}")
        events.status(f"preflight: all {len(results)} checks go")

    # --- flying -------------------------------------------------------------------------

    async def enter_offboard(self, loop: ControlLoop) -> None:
        await self.profile.enter_offboard(self.endpoint, loop.streaming)

    async def arm(self) -> None:
        await self.profile.arm(self.endpoint)

    async def disarm(self) -> None:
        await self.profile.disarm(self.endpoint)

    def watch_link(self, watching: bool) -> None:
        """The link watch and the stream-rate watch, from arming to the end."""
        for watch in (self._watch, self._rates):
            if watch is None:
                continue
            if watching:
                watch.start()
            else:
                watch.stop()

    async def land(self) -> None:
        if self._rates is not None:
            await self._rates.close()  # no stream request may follow the land command
        await self.profile.land(self.endpoint)

    async def disarmed_within(self, seconds: float) -> bool:
        endpoint = self.endpoint
        endpoint.require_target()
        hb = endpoint.target_heartbeat
        if hb is not None and not is_armed(hb[0]):
            return True
        try:
            await endpoint.wait_message(
                "HEARTBEAT",
                seconds,
                lambda m: endpoint.is_target_heartbeat(m) and not is_armed(m),
            )
        except TimeoutError:
            return False
        return True

    async def resume_after_link_loss(
        self, loop: ControlLoop, origin_down: float, cancel: asyncio.Event, events: FlightEvents
    ) -> bool:
        if self._watch is None:
            return False
        return await link_watch.resume(
            watch=self._watch,
            endpoint=self.endpoint,
            profile=self.profile,
            loop=loop,
            config=self.config,
            origin_down=origin_down,
            cancel=cancel,
            failsafe=events.failsafe,
            status=events.status,
        )

    def link_silent(self, stale_for: float) -> bool:
        # The autopilot's own packets: another member of a shared link (QGroundControl
        # behind the same router) goes on being heard when the vehicle's radio is gone.
        target = self.endpoint.require_target()
        count = self.endpoint.packets_from(target.system, target.component)
        mark = self._silence_mark
        if mark is None or stale_for < mark[0]:  # a new stale episode starts counting
            self._silence_mark = (stale_for, count)
            return True
        self._silence_mark = (stale_for, mark[1])
        return count == mark[1]

    # --- the outcome --------------------------------------------------------------------

    def autopilot_label(self) -> str:
        return self.profile.name + (" (built-in mock)" if self.builtin_mock else "")

    def loop_stats(self, loop: ControlLoop) -> LoopStats:
        return loop.stats

    def report_extra(self, loop: ControlLoop) -> dict[str, Any]:
        stats = self.endpoint.stats
        link = {
            "packets_in": stats.packets_in,
            "packets_out": stats.packets_out,
            "parse_errors": stats.parse_errors,
            "seq_drops": stats.seq_drops,
            "seq_duplicates": stats.seq_duplicates,
            "unsigned_rejected": stats.unsigned_rejected,
            "mavlink1_rejected": stats.mavlink1_rejected,
            "bad_signatures": stats.bad_signatures,
            **(self._rates.summary() if self._rates is not None else {}),
        }
        watch = self._watch.summary() if self._watch is not None else {}
        return {"link": link, "link_watch": watch}
