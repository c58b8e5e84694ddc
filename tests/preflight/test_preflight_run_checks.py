"""``run_checks`` in-process, as ``mavdq fly`` calls it before arming, over loopback UDP."""

from __future__ import annotations

import pytest
from preflight_helpers import Sim

from mavdq.config import ControllerConfig
from mavdq.link import connect, parse_connection, profile_for
from mavdq.preflight import all_go, no_go, run_checks

pytestmark = pytest.mark.realtime  # against `mavdq sim` in real time


async def test_run_checks_against_the_px4_mock(px4_sim: Sim, x650: ControllerConfig) -> None:
    endpoint = await connect(px4_sim.url, x650.link)
    said: list[str] = []
    try:
        target = await endpoint.wait_target(timeout=10.0)
        profile = profile_for(target.autopilot, x650.link)
        results = await run_checks(
            endpoint,
            profile,
            x650,
            measure_s=0.5,
            link=parse_connection(px4_sim.url),
            estimator_wait_s=5.0,
            progress=said.append,
        )
    finally:
        await endpoint.close()
    assert all_go(results), [(r.name, r.detail) for r in no_go(results)]
    assert results[0].name == "autopilot"
    assert "serial link budget" not in [r.name for r in results]  # a UDP link has no baud
    assert said[0] == "identifying the autopilot"
    assert any(text.startswith("measuring telemetry rates") for text in said)
    rates = {r.name: r.values["rate_hz"] for r in results if r.name.endswith(" rate")}
    assert set(rates) == {"ATTITUDE rate", "LOCAL_POSITION_NED rate"}
    assert all(rate >= 0.8 * x650.loop_rate_hz for rate in rates.values())
