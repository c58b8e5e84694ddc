"""Pre-flight go / no-go checks: what ``mavdq preflight`` prints and ``mavdq fly`` runs
before arming.

Each check answers one question a pilot asks before handing the vehicle to mavdq, and
every no-go carries its exact fix; a warning is a go whose caveat says what to do. The
checks only read: they ask for messages (``MAV_CMD_REQUEST_MESSAGE``, again until each
arrives) and set the two control streams to the loop rate
(``MAV_CMD_SET_MESSAGE_INTERVAL``, as ``fly`` does anyway); they never set a
parameter, change a mode or arm. One module per question:

identity   which autopilot, vehicle and firmware (AUTOPILOT_VERSION)
params     the parameters mavdq depends on (the profile's check, PX4 COM_RCL_EXCEPT vs RC)
readiness  estimator flags and SYS_STATUS pre-arm state, waiting for them
rates      ATTITUDE / LOCAL_POSITION_NED arrival rate and gaps at the loop rate
budget     serial link arithmetic (pure; ``link_budget`` works without a vehicle)
run        all of them in order: :func:`run_checks`

Typical use (``fly`` before arming)::

    results = await run_checks(endpoint, profile, config, measure_s=2.0, link=spec)
    if not all_go(results): ...
"""

from mavdq.preflight.budget import (
    LinkBudget,
    check_link_budget,
    frame_bytes,
    link_budget,
    lowest_baud_that_fits,
)
from mavdq.preflight.firmware import FirmwareVersion, decode_flight_sw_version
from mavdq.preflight.readiness import estimator_flags_ok
from mavdq.preflight.results import CheckResult, Verdict, all_go, no_go, warnings
from mavdq.preflight.run import run_checks
from mavdq.preflight.settings import PreflightSettings, load_preflight_settings

__all__ = [
    "CheckResult",
    "FirmwareVersion",
    "LinkBudget",
    "PreflightSettings",
    "Verdict",
    "all_go",
    "check_link_budget",
    "decode_flight_sw_version",
    "estimator_flags_ok",
    "frame_bytes",
    "link_budget",
    "load_preflight_settings",
    "lowest_baud_that_fits",
    "no_go",
    "run_checks",
    "warnings",
]
