"""A resolver that answers for ``localhost`` as Debian's and Fedora's /etc/hosts do."""

from __future__ import annotations

import asyncio
import socket

import pytest


def resolve_localhost_to_ipv6_first(monkeypatch: pytest.MonkeyPatch) -> None:
    """The running loop's resolver lists ``::1`` before ``127.0.0.1`` for ``localhost``
    (RFC 6724 order), whatever this machine's /etc/hosts says."""
    loop = asyncio.get_running_loop()
    real = loop.getaddrinfo

    async def ipv6_first(host, port, **kwargs):
        if host != "localhost":
            return await real(host, port, **kwargs)
        return [
            (socket.AF_INET6, socket.SOCK_DGRAM, 17, "", ("::1", port, 0, 0)),
            (socket.AF_INET, socket.SOCK_DGRAM, 17, "", ("127.0.0.1", port)),
        ]

    monkeypatch.setattr(loop, "getaddrinfo", ipv6_first)
