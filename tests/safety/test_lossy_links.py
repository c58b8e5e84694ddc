"""Preflight and fly over lossy links, in lockstep on the PX4 mock.

A request whose answer is a message is asked again until the message itself arrives
(:mod:`mavdq.link.requests`), so a lost question or a lost answer costs time, not the
flight. 20 % and 30 % loss each way, plus 5 % duplication and 5 % reordering, with the
fault model of ``mavdq relay`` on the mock's virtual clock. Eight seeds per level here;
``benchmarks/bench_lossy_links.py`` runs fifty and prints what each request needed.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from pymavlink.dialects.v20 import all as mavlink

from lockstep_harness import (
    LOSS_LEVELS,
    DropFirst,
    fly_lockstep,
    preflight_lockstep,
    request_log,
    write_short_hover,
)
from mavdq.preflight import all_go, no_go

SEEDS = range(8)
AUTOPILOT_VERSION = mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION
ESTIMATOR_STATUS = mavlink.MAVLINK_MSG_ID_ESTIMATOR_STATUS


@pytest.mark.parametrize("loss", LOSS_LEVELS)
def test_preflight_goes_on_every_seed_of_a_lossy_link(loss: float) -> None:
    with request_log() as log:
        for seed in SEEDS:
            results = preflight_lockstep(loss, seed)
            assert all_go(results), (seed, [(r.name, r.detail) for r in no_go(results)])
    asked = {kind for kind, _, _ in log.requests}
    assert {"AUTOPILOT_VERSION", "SYS_STATUS", "ESTIMATOR_STATUS"} <= asked
    assert not [r for r in log.requests if not r[2]]  # every request got its answer
    assert max(attempts for _, attempts, _ in log.requests) > 1  # and the link did lose some


@pytest.mark.slow
@pytest.mark.parametrize("loss", LOSS_LEVELS)
def test_a_short_hover_is_flown_and_passes_on_every_seed_of_a_lossy_link(
    loss: float, tmp_path: Path
) -> None:
    mission = write_short_hover(tmp_path)
    for seed in SEEDS:
        flown = fly_lockstep(mission, loss, seed, tmp_path / f"log-{seed}")
        assert flown.went, (seed, flown.refusal)
        report = flown.outcome.report if flown.outcome is not None else {}
        assert flown.passed, (seed, report["criteria_missed"], report["failsafes"])


def test_an_autopilot_version_lost_after_its_ack_is_asked_for_again() -> None:
    drop = {AUTOPILOT_VERSION: 2, ESTIMATOR_STATUS: 3}  # the ACKs get through, the replies not
    links: list[DropFirst] = []

    def wrap(inner: object) -> DropFirst:
        links.append(DropFirst(inner, drop))  # type: ignore[arg-type]
        return links[-1]

    with request_log() as log:
        results = preflight_lockstep(0.0, 0, wrap=wrap)
    assert all_go(results), [(r.name, r.detail) for r in no_go(results)]
    assert links[0].dropped == drop
    first = {kind: attempts for kind, attempts, _ in reversed(log.requests)}
    assert first["AUTOPILOT_VERSION"] == 3


def test_an_autopilot_version_that_never_comes_is_a_no_go_naming_the_requests() -> None:
    results = preflight_lockstep(
        0.0, 0, wrap=lambda inner: DropFirst(inner, {AUTOPILOT_VERSION: 10**6})
    )
    identity = next(r for r in results if r.name == "autopilot")
    assert not identity.ok
    assert "no AUTOPILOT_VERSION within 4 s (16 requests)" in identity.detail, identity.detail
    assert identity.values["requests"] == 16
