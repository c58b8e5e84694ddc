"""Every check in the order a pilot reads them: what ``preflight`` prints, ``fly`` runs."""

from __future__ import annotations

import math
from collections.abc import Awaitable

from mavdq.config.schema import ControllerConfig
from mavdq.link.connection import ConnectionSpec, SerialSpec
from mavdq.link.endpoint import MavlinkEndpoint
from mavdq.link.errors import LinkError
from mavdq.link.profiles import AutopilotProfile
from mavdq.preflight.budget import check_link_budget
from mavdq.preflight.identity import check_identity, check_source_identity
from mavdq.preflight.params import check_params, check_px4_rc_loss_exception
from mavdq.preflight.rates import check_rates
from mavdq.preflight.readiness import Progress, check_readiness
from mavdq.preflight.results import CheckResult
from mavdq.preflight.settings import PreflightSettings, load_preflight_settings
from mavdq.preflight.signing import check_signing

_LINK_FIX = (
    "check the link works both ways: mavdq hears the HEARTBEAT, but does the autopilot get "
    "our messages (udpin: it must send to our port; serial: TX/RX and baud)?"
)


async def _guarded(
    name: str, check: Awaitable[CheckResult | list[CheckResult]]
) -> list[CheckResult]:
    """Run one check; a link failure inside it becomes its no-go row, not a crash."""
    try:
        result = await check
    except LinkError as exc:
        return [CheckResult(name, False, str(exc), _LINK_FIX)]
    return result if isinstance(result, list) else [result]


async def run_checks(
    endpoint: MavlinkEndpoint,
    profile: AutopilotProfile,
    config: ControllerConfig,
    *,
    measure_s: float,
    settings: PreflightSettings | None = None,
    link: ConnectionSpec | None = None,
    estimator_wait_s: float | None = None,
    progress: Progress | None = None,
    signing: bool = False,
) -> list[CheckResult]:
    """Every check, in the order a pilot reads them; the endpoint must have its target.

    ``settings`` default: configs/preflight.yaml. ``link`` (the parsed ``--connect``)
    adds the serial link budget for a serial device. ``estimator_wait_s`` overrides
    the settings' wait (``fly`` passes 0 once it has waited for the estimate itself).
    ``signing``: the link is signed (13 more bytes per frame in the serial budget).
    """
    settings = settings if settings is not None else load_preflight_settings()
    wait_s = settings.estimator_wait_s if estimator_wait_s is None else estimator_wait_s
    if not measure_s > 0 or not math.isfinite(measure_s):
        raise ValueError(f"measure_s must be a positive number of seconds, got {measure_s}")

    def say(text: str) -> None:
        if progress is not None:
            progress(text)

    results: list[CheckResult] = []
    say("identifying the autopilot")
    results += await _guarded("autopilot", check_identity(endpoint, profile, settings))
    say("reading parameters")
    results += await _guarded("parameters", check_params(endpoint, profile))
    if profile.name == "px4":
        results += await _guarded(
            "param COM_RCL_EXCEPT", check_px4_rc_loss_exception(endpoint, profile, settings)
        )
    if isinstance(link, SerialSpec):
        results.append(check_link_budget(link, config, settings, signing=signing))
    say("waiting for the estimator and pre-arm checks")
    results += await _guarded(
        "estimator", check_readiness(endpoint, profile, settings, wait_s, progress)
    )
    say(f"measuring telemetry rates for {measure_s:g} s")
    results += await _guarded(
        "telemetry rates", check_rates(endpoint, profile, config, settings, measure_s, link)
    )
    identity = await check_source_identity(endpoint, profile)  # after the longest listen
    # An identity the autopilot drops explains every other no-go: it goes first.
    results.insert(0 if not identity.ok else len(results), identity)
    signed = check_signing(endpoint, signing)
    if signed is not None and signed.ok:
        results.append(signed)
    elif signed is not None:  # a signing mismatch explains the other no-gos: it goes first
        results.insert(0, signed)
    return results
