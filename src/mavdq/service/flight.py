"""One flight over mavdq's own MAVLink link: connect, wait for the estimate, preflight,
offboard, arm, fly the mission, land, disarm (the shared stages: :mod:`.stages`).

Against a real autopilot or SITL it runs on the wall clock; against the built-in
mock the same code runs on the mock's virtual clock (:mod:`.lockstep`). Only the
endpoint and the setpoint sink differ.
"""

from __future__ import annotations

from collections.abc import Callable

from mavdq.control.registry import make_controller
from mavdq.control.types import RateSetpoint, Setpoint
from mavdq.errors import UserError
from mavdq.link import AutopilotProfile, MavlinkEndpoint, profile_for, request_streams
from mavdq.link.codec import mavlink
from mavdq.link.profiles.base import is_armed
from mavdq.preflight import all_go, load_preflight_settings, no_go, run_checks
from mavdq.service import link_watch
from mavdq.service.link_watch import LinkWatch
from mavdq.service.loop import ControlLoop
from mavdq.service.recorder import FlightRecorder
from mavdq.service.stages import (
    FlightOutcome,
    FlightPlan,
    FlightUi,
    MissionFlight,
    SilentUi,
)
from mavdq.service.state import StateAssembler

__all__ = ["Flight", "FlightOutcome", "FlightPlan", "FlightUi", "SilentUi"]

PREARM_BIT = mavlink.MAV_SYS_STATUS_PREARM_CHECK
ESTIMATOR_READY_FLAGS = (
    mavlink.ESTIMATOR_ATTITUDE
    | mavlink.ESTIMATOR_VELOCITY_HORIZ
    | mavlink.ESTIMATOR_POS_HORIZ_REL
    | mavlink.ESTIMATOR_POS_VERT_ABS
)


class Flight(MissionFlight):
    """The stages of a flight over one :class:`MavlinkEndpoint`."""

    def __init__(
        self,
        plan: FlightPlan,
        endpoint: MavlinkEndpoint,
        *,
        ui: FlightUi | None = None,
        torque_sink: Callable[[Setpoint], None] | None = None,
    ) -> None:
        super().__init__(plan, ui)
        self.endpoint = endpoint
        self.torque_sink = torque_sink
        self.profile: AutopilotProfile | None = None
        self.link_watch: LinkWatch | None = None
        self._silence_mark: tuple[float, int] | None = None

    async def run(self) -> FlightOutcome:
        plan, endpoint = self.plan, self.endpoint
        settings = plan.config.link
        self.ui.status(f"waiting for an autopilot on {endpoint.name}")
        target = await endpoint.wait_target(settings.target_timeout_s)
        profile = profile_for(target.autopilot, settings, plan.forced_autopilot)
        self.profile = profile
        self.ui.status(f"connected: {profile.name} system {target.system}")
        await self._check_params(profile)
        await request_streams(profile.commands(endpoint), rate_hz=plan.config.loop_rate_hz)

        controller = make_controller(
            plan.controller,
            plan.config,
            tilt_compensation=profile.tilt_compensation_by_controller,
        )
        state = StateAssembler(
            target.system, plan.config.samples, target_component=target.component
        )
        recorder = FlightRecorder(
            plan.log_dir / "flight.csv", controller, plan.config.flight.log_flush_period_s
        )
        await recorder.start()
        loop = self._make_loop(controller, state, self._setpoint_sink(profile, target), recorder)
        watch = self.link_watch = LinkWatch(
            target.system,
            target.component,
            link_loss_s=plan.config.failsafe.link_loss_s,
            reboot_drop_s=plan.config.samples.reboot_time_drop_s,
            on_lost=self._link_lost,
            commanding=lambda: loop.mode in ("flying", link_watch.RESUMING),
        )
        subscriptions = [
            *watch.subscribe(endpoint),  # first: a reboot stops the loop before it sees one
            endpoint.subscribe("ATTITUDE", loop.on_attitude),
            endpoint.subscribe("LOCAL_POSITION_NED", loop.on_local_position),
            endpoint.subscribe("HEARTBEAT", self._watch_mode),
            # PX4 sends CURRENT_MODE on every change: a takeover seen at once, not at the
            # next 1 Hz HEARTBEAT
            endpoint.subscribe("CURRENT_MODE", self._watch_current_mode),
        ]
        flown = False
        try:
            await self._wait_for_estimate(state)
            await self._preflight(profile)
            self._compile_from(state)
            loop.start()
            self.ui.status(f"streaming setpoints; entering {profile.name} offboard mode")
            await profile.enter_offboard(endpoint, loop.streaming)
            self.ui.status("arming")
            await profile.arm(endpoint)
            flown = True
            watch.start()
            await self._fly_mission(loop, state)
        finally:
            await self._finish(loop, flown)
            watch.stop()
            for subscription in subscriptions:
                subscription.cancel()
            await recorder.close()
        return self._outcome(
            controller,
            profile.name + (" (built-in mock)" if plan.builtin_mock else ""),
            loop.stats,
            {"link": _link_stats(endpoint), "link_watch": watch.summary()},
        )

    async def _check_params(self, profile: AutopilotProfile) -> None:
        problems = await profile.check_params(self.endpoint)
        if not problems:
            return
        if not self.plan.set_params:
            text = "; ".join(problem.message for problem in problems)
            if "--set-params" not in text:
                text += " (or pass --set-params to let mavdq set it)"
            raise UserError(text)
        self.ui.status("setting " + ", ".join(f"{p.name}={p.fix_value:g}" for p in problems))
        await profile.fix_params(self.endpoint, problems)

    async def _preflight(self, profile: AutopilotProfile) -> None:
        """``mavdq preflight``'s checks, before arming: any no-go stops the flight."""
        settings = load_preflight_settings()
        results = await run_checks(
            self.endpoint,
            profile,
            self.plan.config,
            measure_s=settings.measure_s,
            settings=settings,
            link=self.plan.connection,
            estimator_wait_s=0.0,
            progress=self.ui.status,
            signing=self.endpoint.codec.signing,
        )
        if not all_go(results):
            raise UserError(
                "preflight no-go: " + "; ".join(f"{r.name}: {r.fix}" for r in no_go(results))
            )
        self.ui.status(f"preflight: all {len(results)} checks go")

    def _estimate_missing(self, state: StateAssembler) -> str:
        """PX4 streams LOCAL_POSITION_NED before its estimate is valid, so its arrival is
        not enough: ESTIMATOR_STATUS flags (PX4) and SYS_STATUS's pre-arm bit (both)
        have the last word when the autopilot sends them."""
        if state.position is None:
            return "no LOCAL_POSITION_NED yet"
        if state.attitude is None:
            return "no ATTITUDE yet"
        status = self.endpoint.latest("ESTIMATOR_STATUS")
        if (
            status is not None
            and (status[0].flags & ESTIMATOR_READY_FLAGS) != ESTIMATOR_READY_FLAGS
        ):
            return "ESTIMATOR_STATUS not valid"
        sys_status = self.endpoint.latest("SYS_STATUS")
        if sys_status is not None:
            msg = sys_status[0]
            if msg.onboard_control_sensors_present & PREARM_BIT and not (
                msg.onboard_control_sensors_health & PREARM_BIT
            ):
                return "pre-arm checks failing"
        return ""

    async def _land(self) -> None:
        assert self.profile is not None
        await self.profile.land(self.endpoint)

    async def _resume_after_link_loss(self, loop: ControlLoop) -> bool:
        watch, profile, compiled = self.link_watch, self.profile, self.compiled
        if not self.plan.resume or watch is None or profile is None or compiled is None:
            return False
        resumed = await link_watch.resume(
            watch=watch,
            endpoint=self.endpoint,
            profile=profile,
            loop=loop,
            config=self.plan.config,
            origin_down=compiled.timeline.sample(0.0)[1].position[2],
            cancel=self._abort,
            failsafe=self.failsafe,
            status=self.ui.status,
        )
        if resumed:
            self._link_down.clear()
        return resumed

    def _link_silent(self, stale_for: float) -> bool:
        count = self.endpoint.stats.packets_in
        mark = self._silence_mark
        if mark is None or stale_for < mark[0]:  # a new stale episode starts counting
            self._silence_mark = (stale_for, count)
            return True
        self._silence_mark = (stale_for, mark[1])
        return count == mark[1]

    async def _disarmed_within(self, seconds: float) -> bool:
        target = self.endpoint.require_target()
        hb = self.endpoint.target_heartbeat
        if hb is not None and not is_armed(hb[0]):
            return True
        try:
            await self.endpoint.wait_message(
                "HEARTBEAT",
                seconds,
                lambda m: m.get_srcSystem() == target.system and not is_armed(m),
            )
        except TimeoutError:
            return False
        return True

    # --- callbacks from the link ----------------------------------------------------------

    def _setpoint_sink(self, profile: AutopilotProfile, target) -> Callable[[Setpoint], None]:
        endpoint = self.endpoint
        if self.plan.config.input == "torque":
            if self.torque_sink is None:
                raise UserError(
                    f"{self.plan.config_path}: input: torque flies only on the built-in mock's "
                    "in-process torque input; use a rate-level config over MAVLink"
                )
            return self.torque_sink

        encode = profile.encode_rate_setpoint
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

    def _watch_mode(self, msg, _t: float) -> None:
        target = self.endpoint.target
        if self.profile is None or target is None or msg.get_srcSystem() != target.system:
            return
        if not self.profile.is_offboard_mode(msg):
            self._taken_over(self.profile.decode_mode(msg))

    def _watch_current_mode(self, msg, t: float) -> None:
        """CURRENT_MODE (development.xml) carries HEARTBEAT's custom_mode word."""
        self._watch_mode(_ModeOf(msg), t)


class _ModeOf:
    """A CURRENT_MODE read as the mode fields of a HEARTBEAT (custom mode by definition)."""

    base_mode = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED

    def __init__(self, msg) -> None:
        self.custom_mode: int = msg.custom_mode
        self.get_srcSystem = msg.get_srcSystem


def _link_stats(endpoint: MavlinkEndpoint) -> dict[str, int]:
    stats = endpoint.stats
    return {
        "packets_in": stats.packets_in,
        "packets_out": stats.packets_out,
        "parse_errors": stats.parse_errors,
        "seq_drops": stats.seq_drops,
        "seq_duplicates": stats.seq_duplicates,
        "unsigned_rejected": stats.unsigned_rejected,
        "bad_signatures": stats.bad_signatures,
    }
