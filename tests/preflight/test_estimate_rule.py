"""One estimator-readiness rule for ``fly`` and ``preflight``, PX4's ESTIMATOR_STATUS and
ArduPilot's EKF_STATUS_REPORT alike (preflight/readiness.py)."""

from __future__ import annotations

from typing import Any

import pytest

from mavdq.link.codec import MavlinkCodec, mavlink
from mavdq.preflight.readiness import _Readiness, estimate_not_ready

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
