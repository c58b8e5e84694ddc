"""One estimator-readiness rule for ``fly`` and ``preflight``, PX4's ESTIMATOR_STATUS and
ArduPilot's EKF_STATUS_REPORT alike (preflight/readiness.py)."""

from __future__ import annotations

from typing import Any

import pytest

from mavdq.link.codec import MavlinkCodec, mavlink
from mavdq.preflight.readiness import _Readiness, estimate_not_ready, prearm_verdict

GOOD = (
    mavlink.ESTIMATOR_ATTITUDE
    | mavlink.ESTIMATOR_VELOCITY_HORIZ
    | mavlink.ESTIMATOR_VELOCITY_VERT
    | mavlink.ESTIMATOR_POS_HORIZ_REL
    | mavlink.ESTIMATOR_POS_VERT_ABS
)
PREARM = mavlink.MAV_SYS_STATUS_PREARM_CHECK


def _decoded(msg: Any) -> Any:
    (decoded,) = MavlinkCodec().decode(msg.pack(mavlink.MAVLink(None, srcSystem=1)))
    return decoded


def estimator_status(flags: int) -> Any:
    return _decoded(mavlink.MAVLink_estimator_status_message(0, flags, *(0.0,) * 8))


def ekf_status_report(flags: int) -> Any:
    return _decoded(mavlink.MAVLink_ekf_status_report_message(flags, *(0.0,) * 5))


def sys_status(prearm_healthy: bool) -> Any:
    health = PREARM if prearm_healthy else 0
    return _decoded(mavlink.MAVLink_sys_status_message(PREARM, PREARM, health, *(0,) * 10))


@pytest.mark.parametrize("flags_of", [estimator_status, ekf_status_report])
def test_the_flags_fly_waits_on_are_the_flags_preflight_judges(flags_of) -> None:
    cases = {
        GOOD: True,
        GOOD & ~mavlink.ESTIMATOR_VELOCITY_VERT: False,  # fly once ignored this one
        (GOOD & ~mavlink.ESTIMATOR_POS_VERT_ABS) | mavlink.ESTIMATOR_POS_VERT_AGL: True,
        mavlink.ESTIMATOR_ATTITUDE: False,
    }
    for flags, ready in cases.items():
        msg = flags_of(flags)
        readiness = _Readiness(flags=msg)
        flavour = "px4" if msg.get_type() == "ESTIMATOR_STATUS" else "ardupilot"
        assert readiness.estimator(flavour)[0] is ready, hex(flags)
        assert (estimate_not_ready(msg, None) == "") is ready, hex(flags)


def test_each_message_is_read_by_its_own_flag_set() -> None:
    """Bit 10 is GPS_GLITCH in ESTIMATOR_STATUS but UNINITIALIZED in EKF_STATUS_REPORT;
    bit 15 is EKF_GPS_GLITCHING only in the latter."""
    assert "GPS_GLITCH" in estimate_not_ready(estimator_status(GOOD | 1024), None)
    assert "UNINITIALIZED" in estimate_not_ready(ekf_status_report(GOOD | 1024), None)
    assert "GPS_GLITCHING" in estimate_not_ready(ekf_status_report(GOOD | 32768), None)
    assert estimate_not_ready(estimator_status(GOOD | 32768), None) == ""


def test_failing_prearm_checks_hold_the_flight_and_what_has_not_arrived_does_not() -> None:
    assert estimate_not_ready(None, None) == ""
    assert estimate_not_ready(estimator_status(GOOD), sys_status(True)) == ""
    assert "pre-arm" in estimate_not_ready(estimator_status(GOOD), sys_status(False))
    assert "pre-arm" in estimate_not_ready(None, sys_status(False))


def _sys_status_bits(present: int, enabled: int, health: int) -> Any:
    return _decoded(mavlink.MAVLink_sys_status_message(present, enabled, health, *(0,) * 10))


def test_each_autopilots_pre_arm_bits_are_read_as_it_sets_them() -> None:
    """PX4 (streams/SYS_STATUS.hpp) sets MAV_SYS_STATUS_PREARM_CHECK in health alone: its
    verdict is read there, pass and fail. ArduPilot sets it present always and enabled
    while any arming check is: with ARMING_CHECK 0 there is no verdict, and nothing
    waits on one."""
    px4_pass, px4_fail = _sys_status_bits(0, 0, PREARM), _sys_status_bits(0, 0, 0)
    assert prearm_verdict(px4_pass)[0] is True
    assert prearm_verdict(px4_fail)[0] is False
    assert "pre-arm" in estimate_not_ready(estimator_status(GOOD), px4_fail)
    no_checks = _sys_status_bits(PREARM, 0, 0)  # ArduPilot, ARMING_CHECK 0
    verdict, detail = prearm_verdict(no_checks)
    assert verdict is None and "ARMING_CHECK" in detail
    assert estimate_not_ready(ekf_status_report(GOOD), no_checks) == ""


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_the_mock_sets_the_pre_arm_bits_as_its_autopilot_does(flavour: str) -> None:
    from mavdq.sim.autopilot import telemetry

    for can_arm in (True, False):
        msg = telemetry.sys_status(True, can_arm, flavour=flavour)
        present = msg.onboard_control_sensors_present & PREARM
        enabled = msg.onboard_control_sensors_enabled & PREARM
        assert bool(present) == bool(enabled) == (flavour == "ardupilot")
        assert bool(msg.onboard_control_sensors_health & PREARM) is can_arm
        assert prearm_verdict(_decoded(msg))[0] is can_arm
