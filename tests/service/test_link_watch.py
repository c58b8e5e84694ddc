"""The link watchdog (:class:`~mavdq.service.link_watch.LinkWatch`) on the virtual clock: a
loss is declared ``link_loss_s`` after the last HEARTBEAT, to the tick of the clock, and a
HEARTBEAT is asked for ``ask_after_s`` after it, however many HEARTBEATs came before and
whatever the watch did with its timers meanwhile."""

from __future__ import annotations

import asyncio
from typing import Any

import pytest
from virtual_time import on_virtual_time

from mavdq.link.codec import MavlinkCodec, mavlink
from mavdq.service.link_watch import LinkWatch

LOSS_S = 1.5
ASK_S = 0.5


def heartbeat(system: int = 1, armed: bool = True) -> Any:
    framer = mavlink.MAVLink(None, srcSystem=system, srcComponent=1)
    msg = mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR,
        mavlink.MAV_AUTOPILOT_PX4,
        mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0,
        0,
        mavlink.MAV_STATE_ACTIVE,
        3,
    )
    (decoded,) = MavlinkCodec().decode(msg.pack(framer))
    return decoded


class Watched:
    """A LinkWatch with every loss and every request for a HEARTBEAT noted with its time."""

    def __init__(self, *, ask: bool) -> None:
        self.clock = asyncio.get_running_loop()
        self.lost: list[tuple[float, str]] = []
        self.asked: list[float] = []
        self.watch = LinkWatch(
            1,
            1,
            link_loss_s=LOSS_S,
            reboot_drop_s=1.0,
            on_lost=lambda text: self.lost.append((self.clock.time(), text)),
            commanding=lambda: True,
            ask_heartbeat=self._ask if ask else None,
            ask_after_s=ASK_S,
        )

    async def _ask(self, _timeout_s: float) -> None:
        self.asked.append(self.clock.time())

    async def beat_every(self, period_s: float, count: int, **kwargs: Any) -> float:
        """``count`` HEARTBEATs ``period_s`` apart; the time of the last."""
        for k in range(count):
            if k:
                await asyncio.sleep(period_s)
            self.watch.on_heartbeat(heartbeat(**kwargs), self.clock.time())
        return self.clock.time()


@pytest.mark.parametrize("period_s", [0.2, 1.0, 1.4])
def test_a_loss_is_declared_link_loss_s_after_the_last_heartbeat(period_s: float) -> None:
    async def test() -> None:
        watched = Watched(ask=True)
        watched.watch.start()
        first = watched.clock.time()
        last = await watched.beat_every(period_s, 8)
        # a HEARTBEAT later than ask_after_s is asked for each time, ask_after_s after the last
        late = [first + k * period_s + ASK_S for k in range(7)] if period_s > ASK_S else []
        assert watched.lost == [] and watched.asked == pytest.approx(late, abs=1e-9)
        await asyncio.sleep(LOSS_S + 0.5)
        ((when, text),) = watched.lost
        assert when == pytest.approx(last + LOSS_S, abs=1e-9)
        assert "link lost" in text and watched.watch.lost
        assert watched.asked == pytest.approx([*late, last + ASK_S], abs=1e-9)
        assert watched.watch.stats.losses == 1 and watched.watch.stats.heartbeats == 8

    on_virtual_time(test)


def test_heartbeats_in_time_are_never_asked_for_and_never_a_loss() -> None:
    async def test() -> None:
        watched = Watched(ask=True)
        watched.watch.start()
        await watched.beat_every(0.4, 40)  # 16 s, each one before ask_after_s
        assert watched.asked == [] and watched.lost == []
        watched.watch.stop()
        await asyncio.sleep(LOSS_S * 3)  # a stopped watch declares nothing
        assert watched.lost == [] and watched.asked == []

    on_virtual_time(test)


def test_silence_counts_from_the_start_until_the_first_heartbeat() -> None:
    async def test() -> None:
        watched = Watched(ask=False)
        await asyncio.sleep(5.0)  # not watching yet: nothing counts
        watched.watch.start()
        started = watched.clock.time()
        await asyncio.sleep(LOSS_S + 0.1)
        ((when, _),) = watched.lost
        assert when == pytest.approx(started + LOSS_S, abs=1e-9)

    on_virtual_time(test)


def test_a_link_that_returns_is_watched_again_from_its_heartbeat() -> None:
    async def test() -> None:
        watched = Watched(ask=False)
        watched.watch.start()
        first_last = await watched.beat_every(0.5, 4)
        await asyncio.sleep(LOSS_S + 1.0)
        back = await watched.beat_every(0.5, 6)  # back 2.5 s after the last
        assert not watched.watch.lost
        assert watched.watch.silence_s == pytest.approx(back - 2.5 - first_last, abs=1e-9)
        await asyncio.sleep(LOSS_S + 0.2)
        assert [when for when, _ in watched.lost] == pytest.approx(
            [first_last + LOSS_S, back + LOSS_S], abs=1e-9
        )
        assert watched.watch.stats.returns == 1 and watched.watch.stats.losses == 2

    on_virtual_time(test)


def test_a_heartbeat_from_another_system_keeps_nothing_alive() -> None:
    async def test() -> None:
        watched = Watched(ask=False)
        watched.watch.start()
        last = await watched.beat_every(0.5, 2)
        await watched.beat_every(0.3, 8, system=2)
        await asyncio.sleep(LOSS_S)
        ((when, _),) = watched.lost
        assert when == pytest.approx(last + LOSS_S, abs=1e-9)

    on_virtual_time(test)


def test_a_disarmed_heartbeat_while_commanding_trips_at_once() -> None:
    async def test() -> None:
        watched = Watched(ask=False)
        watched.watch.start()
        await watched.beat_every(0.5, 3)
        at = await watched.beat_every(0.5, 1, armed=False)
        ((when, text),) = watched.lost
        assert when == at and "disarmed" in text

    on_virtual_time(test)
