"""The sans-IO core of the mock autopilot: bytes in, (time, bytes) out, simulated time only.

``MockAutopilot`` owns the plant, the MAVLink codec and the parameter table, and is put
together from three parts, one module each:

* :mod:`.scheduler` (``EventScheduler``): the clock, inbox and outbox, physics stepping,
  the control tick's timing and the telemetry streams, i.e. ``receive`` and ``advance``;
* :mod:`.handlers` (``MavlinkHandlers``): what arrives (setpoints, commands, parameters,
  legacy messages) and the builders of what goes out;
* :mod:`.state_machine` (``FlightStateMachine``): arming, reboots, and the control tick
  that flies the plant with the active ``Control``.

``Px4Autopilot`` and ``ArduPilotAutopilot`` add each autopilot's modes and rules through
the hooks below. Nothing here touches sockets or the wall clock: time is ``plant.t``
(the autopilot's boot clock, ``time_boot_ms``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import all as mavlink

from mavdq.sim.autopilot.codec import AutopilotCodec, SigningSetup
from mavdq.sim.autopilot.commands import UNSUPPORTED, Command
from mavdq.sim.autopilot.config import AutopilotConfig, Flavour, FlavourConfig
from mavdq.sim.autopilot.controls import AttitudeTarget
from mavdq.sim.autopilot.handlers import MavlinkHandlers
from mavdq.sim.autopilot.params import Encoding, ParamTable
from mavdq.sim.autopilot.scheduler import EventScheduler
from mavdq.sim.autopilot.state_machine import FlightStateMachine, ModeT
from mavdq.sim.autopilot.streams import STREAMABLE

if TYPE_CHECKING:
    from mavdq.link.endpoint import Message
    from mavdq.sim.physics.params import Telemetry
    from mavdq.sim.physics.plant import Plant


class MockAutopilot(EventScheduler, MavlinkHandlers[ModeT], FlightStateMachine[ModeT]):
    """Common behaviour of the PX4 and ArduPilot faces. Build one with ``create_autopilot``."""

    flavour: Flavour
    autopilot_type: int = mavlink.MAV_AUTOPILOT_GENERIC
    param_encoding: Encoding = "c_cast"
    capabilities: int = 0
    unsent_messages: frozenset[int] = frozenset()
    """messages the flavour never sends: not streamed, refused when asked for (FAILED)"""
    land_mode: ModeT
    """the mode NAV_LAND switches to"""
    rtl_mode: ModeT
    """the mode NAV_RETURN_TO_LAUNCH switches to"""
    mode: ModeT
    """the flavour's mode (set by its __init__)"""

    def __init__(
        self,
        plant: Plant,
        config: AutopilotConfig,
        telemetry_cfg: Telemetry | None = None,
        signing: SigningSetup | None = None,
    ) -> None:
        """``telemetry_cfg`` defaults to the plant's scenario (``plant.config.telemetry``)."""
        if telemetry_cfg is None:
            telemetry_cfg = plant.config.telemetry
        self.plant = plant
        self.config = config
        self.common = config.common
        self.fcfg: FlavourConfig = config.flavour(self.flavour)
        self.codec = AutopilotCodec(signing=signing)
        self.params = ParamTable(
            self.fcfg.params, self.param_encoding, float(plant.reported_hover_thrust)
        )
        self.accepted_systems: frozenset[int] | None = None
        """the systems whose packets are handled (None: every one); the flavour's rule"""
        self.ground_station_heard_at: float | None = None
        """the last HEARTBEAT that counts as the ground station's (:meth:`from_ground_station`;
        None: never one)"""
        self.control_dt = 1.0 / self.common.control_rate_hz
        self._init_scheduler(telemetry_cfg, self.fcfg.streams_hz)
        self._init_state_machine()
        self._init_handlers()
        foreign = [n for n in self.fcfg.streams_hz if STREAMABLE[n] not in self._builders]
        if foreign:
            raise ValueError(
                f"{self.flavour}.streams_hz: {', '.join(foreign)}: not a message "
                f"{self.flavour} sends"
            )
        plant.set_armed(False)
        self._apply_idle()

    # --- flavour hooks --------------------------------------------------------

    def heartbeat_fields(self) -> tuple[int, int, int]:
        """(base_mode, custom_mode, system_status) of HEARTBEAT."""
        raise NotImplementedError

    def mode_name(self) -> str:
        """The current mode as the autopilot's tools name it (logs and tests)."""
        raise NotImplementedError

    def set_mode(self, mode: ModeT) -> int:
        """Switch to ``mode`` if the flavour allows it now; the MAV_RESULT."""
        return UNSUPPORTED

    def cmd_set_mode(self, cmd: Command) -> int:
        """DO_SET_MODE, its params decoded as the flavour packs its modes."""
        return UNSUPPORTED

    def set_mode_from_message(self, cmd: Command) -> None:
        self.cmd_set_mode(cmd)

    def cmd_takeoff(self, cmd: Command) -> int:
        return UNSUPPORTED

    def cmd_flight_termination(self, cmd: Command) -> int:
        return UNSUPPORTED

    def in_takeoff(self) -> bool:
        """Climbing to a take-off height (EXTENDED_SYS_STATE says TAKEOFF)."""
        return False

    def stream_allowed(self, msg_id: int) -> bool:
        return True

    def arming_refusal(self) -> str | None:
        """Why arming would be refused now (a STATUSTEXT), or None when it would pass."""
        if not self.estimator_ready:
            return "Arming denied: estimator not ready"
        return None

    def from_ground_station(self, msg: Message) -> bool:
        """A HEARTBEAT that counts as the ground station's: MAV_TYPE_GCS from any system, as
        PX4's mavlink_receiver.cpp handle_message_heartbeat counts it."""
        return bool(msg.type == mavlink.MAV_TYPE_GCS)

    def on_attitude_target(self, target: AttitudeTarget) -> None:
        pass

    def on_param_changed(self, name: str) -> None:
        pass

    def on_armed(self) -> None:
        pass

    def on_disarmed(self) -> None:
        pass

    def on_reboot(self) -> None:
        """Back to the flavour's boot state (modes, take-off, landing)."""

    def on_estimator_ready(self) -> None:
        pass

    def tick(self, dt: float, landed: bool) -> None:
        """The flavour's timers and failsafes, each control tick before the control runs."""

    def hover_thrust_param(self) -> float:
        return 0.5

    def max_climb_rate(self) -> float:
        return 2.5

    def max_descent_rate(self) -> float:
        return 1.5

    def land_speed(self) -> float:
        """Descent rate of the land mode and of RTL's last leg, m/s."""
        raise NotImplementedError
