"""The parameters mavdq depends on: the profile's own check, plus PX4's RC-loss exception."""

from __future__ import annotations

from mavdq.link.endpoint import MavlinkEndpoint
from mavdq.link.profiles import AutopilotProfile
from mavdq.preflight.results import CheckResult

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
# 1 Auto modes, 2 Offboard, 3 External mode, 4 Altitude cruise (default 0). Without bit 2
# a lost (or never present) RC link fails the vehicle out of OFFBOARD.
COM_RCL_EXCEPT_OFFBOARD = 1 << 2


async def check_px4_rc_loss_exception(
    endpoint: MavlinkEndpoint, profile: AutopilotProfile
) -> CheckResult:
    value = int((await profile.params(endpoint).get("COM_RCL_EXCEPT")).value)
    name = "param COM_RCL_EXCEPT"
    if value & COM_RCL_EXCEPT_OFFBOARD:
        return CheckResult(
            name,
            True,
            f"COM_RCL_EXCEPT = {value} (bit 2: RC loss ignored in offboard)",
            values={"value": value},
        )
    fix = value | COM_RCL_EXCEPT_OFFBOARD
    return CheckResult(
        name,
        False,
        f"COM_RCL_EXCEPT = {value}: bit 2 clear, so RC loss (or no RC at all, as on SITL) "
        "ends OFFBOARD",
        f"param set COM_RCL_EXCEPT {fix}  (with a pilot on RC you may keep it clear on "
        "purpose: then the RC-loss failsafe takes over)",
        {"value": value, "fix_value": fix},
    )
