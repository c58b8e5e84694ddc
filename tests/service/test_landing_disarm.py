"""The end of a flight: an autopilot that stays armed after landing is a failsafe.

The built-in mock in lockstep, its PX4 auto-disarm after landing (``COM_DISARM_LAND``)
switched off by a second ground station on the link with a real PARAM_SET, as a user
would on the PX4 shell or in QGroundControl.
"""

from __future__ import annotations

from pathlib import Path

from mavdq.config import load_controller_config
from mavdq.link.codec import mavlink
from mavdq.link.transport import Receiver, Transport
from mavdq.mission import load_mission
from mavdq.mission.loader import mission_config_path
from mavdq.service.flight import FlightPlan
from mavdq.service.runner import LinkChoice, fly

REPO = Path(__file__).resolve().parents[2]
HOVER = REPO / "missions" / "hover.yaml"
GCS_SYSTEM = 250


class _GroundStationSetsParam:
    """The mock's link, with one PARAM_SET from another ground station before mavdq's
    first packet."""

    def __init__(self, inner: Transport, name: str, value: float) -> None:
        self.inner = inner
        framer = mavlink.MAVLink(None, srcSystem=GCS_SYSTEM, srcComponent=190)
        self._param_set: bytes | None = mavlink.MAVLink_param_set_message(
            1, 1, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32
        ).pack(framer)

    def send(self, data: bytes) -> None:
        if self._param_set is not None:
            self.inner.send(self._param_set)
            self._param_set = None
        self.inner.send(data)

    def set_receiver(self, callback: Receiver) -> None:
        self.inner.set_receiver(callback)

    def close(self) -> None:
        self.inner.close()


class _Quiet:
    def status(self, text: str) -> None:
        pass

    def progress(self, *_args: object) -> None:
        pass


def _fly(tmp_path: Path, disarm_land_s: float) -> dict:
    mission = load_mission(HOVER)
    config_path = mission_config_path(HOVER, mission)
    plan = FlightPlan(
        mission=mission,
        mission_path=str(HOVER),
        config=load_controller_config(config_path),
        config_path=str(config_path),
        log_dir=tmp_path / f"disarm-{disarm_land_s:g}",
        arm_allowed=True,
        builtin_mock=True,
    )
    link = LinkChoice(
        url=None,
        mock_link=lambda inner: _GroundStationSetsParam(inner, "COM_DISARM_LAND", disarm_land_s),
    )
    return fly(plan, link, _Quiet()).report


def test_an_autopilot_that_stays_armed_after_landing_is_a_failsafe(tmp_path: Path) -> None:
    report = _fly(tmp_path, 0.0)
    limit = load_controller_config(REPO / "configs/x650.yaml").flight.land_timeout_s
    assert report["failsafes"] == [f"not disarmed within {limit:g} s of landing"]
    assert not report["passed"]


def test_the_same_flight_with_auto_disarm_lands_disarmed_and_passes(tmp_path: Path) -> None:
    report = _fly(tmp_path, 2.0)  # the mock's default, set the same way
    assert report["failsafes"] == []
    assert report["passed"], report
