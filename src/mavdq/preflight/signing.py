"""MAVLink 2 signing as the link saw it during the checks: a row only when it matters."""

from __future__ import annotations

from mavdq.link.endpoint import MavlinkEndpoint
from mavdq.preflight.results import CheckResult


def check_signing(endpoint: MavlinkEndpoint, signing: bool) -> CheckResult | None:
    """GO when signing both ways rejected nothing; NO-GO when keys or signing disagree.

    None when neither side signs: nothing to show. Read after the other checks, whose
    traffic the endpoint's counters have seen.
    """
    stats = endpoint.stats
    values = {
        "signed": signing,
        "unsigned_rejected": stats.unsigned_rejected,
        "mavlink1_rejected": stats.mavlink1_rejected,
        "bad_signatures": stats.bad_signatures,
        "signed_heartbeats": stats.signed_heartbeats,
    }
    hint = endpoint.signing_hint()
    if not hint:
        if not signing:
            return None
        detail = "signed both ways, nothing rejected"
        return CheckResult("MAVLink signing", True, detail, "", values)
    if stats.bad_signatures:
        fix = "--signing-key FILE with the autopilot's own key"
    elif stats.mavlink1_rejected:
        fix = "set the autopilot's link to MAVLink 2, or drop --signing-key"
    elif stats.unsigned_rejected:
        fix = "set the same key on the autopilot (MAVProxy: signing setup), or drop --signing-key"
    else:
        fix = "--signing-key FILE with the autopilot's key"
    return CheckResult("MAVLink signing", False, hint, fix, values)
