"""Fixtures for the link tests: settings from YAML and an endpoint wired to a pymavlink peer.

Every ``async`` test here runs on a real event loop, against loopback sockets, a pty or
the link layer's own timers, so each one is marked ``realtime``; the plain functions test
codecs, parsers and settings and never wait.
"""

from __future__ import annotations

import inspect
from collections.abc import AsyncIterator
from pathlib import Path

import pytest
from link_peer import SETTINGS_FILE, Linked, Peer, linked_udp
from pymavlink.dialects.v20 import all as mavlink

from mavdq.link import LinkSettings, load_link_settings

HERE = Path(__file__).resolve().parent


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        function = getattr(item, "function", None)
        if item.path.is_relative_to(HERE) and inspect.iscoroutinefunction(function):
            item.add_marker(pytest.mark.realtime)


@pytest.fixture
def settings() -> LinkSettings:
    return load_link_settings(SETTINGS_FILE)


@pytest.fixture
async def px4(settings: LinkSettings) -> AsyncIterator[Linked]:
    linked = await linked_udp(settings, Peer(param_style="px4"))
    yield linked
    await linked.endpoint.close()
    linked.peer_socket.transport.close()


@pytest.fixture
async def ardupilot(settings: LinkSettings) -> AsyncIterator[Linked]:
    peer = Peer(autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, param_style="ardupilot")
    linked = await linked_udp(settings, peer)
    yield linked
    await linked.endpoint.close()
    linked.peer_socket.transport.close()
