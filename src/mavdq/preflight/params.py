"""The parameters mavdq depends on: the profile's own check, plus PX4's RC-loss exception
against whether RC is there at all."""

from __future__ import annotations

from mavdq.link.codec import mavlink
from mavdq.link.endpoint import MavlinkEndpoint
from mavdq.link.errors import CommandRejected
from mavdq.link.profiles import AutopilotProfile
from mavdq.preflight.common import ask_for, from_target
from mavdq.preflight.results import CheckResult
from mavdq.preflight.settings import PreflightSettings

# Parameters each profile's check_params reads, shown with their values when all is well.
_CHECKED_PARAMS = {"px4": ("COM_OF_LOSS_T",), "ardupilot": ("GUID_OPTIONS", "GUID_TIMEOUT")}


async def check_params(endpoint: MavlinkEndpoint, profile: AutopilotProfile) -> list[CheckResult]:
    """The profile's own parameter check (the same one ``fly`` refuses on), one row each."""
    problems = await profile.check_params(endpoint)
    rows = [
        CheckResult(
            f"param {p.name}",
            False,
            p.message,
            f"param set {p.name} {p.fix_value:g}  (or mavdq fly --set-params)",
            {"value": p.actual, "fix_value": p.fix_value},
        )
        for p in problems
    ]
    failed = {row.name for row in rows}
    client = profile.params(endpoint)
    for param in _CHECKED_PARAMS.get(profile.name, ()):
        if f"param {param}" in failed:
            continue
        value = (await client.get(param)).value
        detail = f"{param} = {value:g}"
        if param == "GUID_OPTIONS":
            detail += " (bit 3: thrust is thrust)"
        elif param == "COM_OF_LOSS_T":
            low = profile.settings.px4.offboard_loss_timeout_min_s
            high = profile.settings.px4.offboard_loss_timeout_max_s
            detail += f" s, within {low:g}..{high:g} s"
        elif param == "GUID_TIMEOUT":
            low = profile.settings.ardupilot.guided_timeout_min_s
            high = profile.settings.ardupilot.guided_timeout_max_s
            detail += f" s, within {low:g}..{high:g} s"
        rows.append(CheckResult(f"param {param}", True, detail, values={"value": value}))
    return rows


# PX4 src/modules/commander/commander_params.yaml COM_RCL_EXCEPT bitmask: 0 Mission,
# 1 Auto modes, 2 Offboard, 3 External mode, 4 Altitude cruise (default 0): with bit 2 an
# RC loss in OFFBOARD triggers no failsafe.
COM_RCL_EXCEPT_OFFBOARD = 1 << 2
RC_RECEIVER = mavlink.MAV_SYS_STATUS_SENSOR_RC_RECEIVER


async def manual_control_present(
    endpoint: MavlinkEndpoint, profile: AutopilotProfile, settings: PreflightSettings
) -> bool | None:
    """Whether PX4 has valid manual control (RC or a MAVLink joystick) now; None when no
    SYS_STATUS came. PX4 sets the RC receiver's "present" bit in SYS_STATUS only while
    manual control is valid (streams/SYS_STATUS.hpp fillOutComponent, from
    commander's HealthAndArmingChecks/checks/rcAndDataLinkCheck.cpp setIsPresent)."""
    latest = endpoint.latest("SYS_STATUS")
    sys_status = latest[0] if latest is not None else None
    if sys_status is None or not from_target(endpoint.require_target())(sys_status):
        try:
            sys_status = (await ask_for(endpoint, profile, settings, "SYS_STATUS")).answer
        except CommandRejected:
            sys_status = None
    if sys_status is None:
        return None
    return bool(sys_status.onboard_control_sensors_present & RC_RECEIVER)


async def check_px4_rc_loss_exception(
    endpoint: MavlinkEndpoint, profile: AutopilotProfile, settings: PreflightSettings
) -> CheckResult:
    """What an RC loss would do in OFFBOARD. Without bit 2 of COM_RCL_EXCEPT it ends
    OFFBOARD, but only for manual control that was there: PX4 treats manual control
    already lost at arming as optional until it is regained (commander/failsafe/
    failsafe.cpp, ``_manual_control_lost_at_arming``). So no RC is a go, and RC present
    is a warning: its loss taking the vehicle back is a safety a pilot may want."""
    value = int((await profile.params(endpoint).get("COM_RCL_EXCEPT")).value)
    name = "param COM_RCL_EXCEPT"
    if value & COM_RCL_EXCEPT_OFFBOARD:
        return CheckResult(
            name,
            True,
            f"COM_RCL_EXCEPT = {value} (bit 2: RC loss ignored in offboard)",
            values={"value": value},
        )
    present = await manual_control_present(endpoint, profile, settings)
    values: dict[str, float | int | str | bool] = {"value": value}
    if present is False:
        return CheckResult(
            name,
            True,
            f"COM_RCL_EXCEPT = {value}, no manual control present (SYS_STATUS: no RC "
            "receiver): PX4 ignores RC that was already absent at arming until it appears",
            values={**values, "manual_control": False},
        )
    fix = value | COM_RCL_EXCEPT_OFFBOARD
    seen = "RC present" if present else "RC presence unknown (no SYS_STATUS)"
    return CheckResult(
        name,
        True,
        f"COM_RCL_EXCEPT = {value}, {seen}: losing RC ends OFFBOARD (NAV_RCL_ACT takes over)",
        "keep it so if RC loss should take the vehicle back; to fly on through an RC loss: "
        f"param set COM_RCL_EXCEPT {fix}  (or mavdq fly --set-param COM_RCL_EXCEPT={fix})",
        {**values, "fix_value": fix, "manual_control": bool(present)},
        warning=True,
    )
