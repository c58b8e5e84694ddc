"""Connection strings as MAVProxy and pymavlink users type them (DESIGN §6).

``udpin:0.0.0.0:14540``  listen on a UDP port; replies go to the last sender of MAVLink
``udpout:10.0.0.2:14550`` send to a UDP port; replies come back to our socket
``tcp:127.0.0.1:5760``   TCP client (ArduPilot SITL)
``/dev/ttyUSB0``         serial device; the baud rate from ``--baud``,
``/dev/ttyUSB0,921600`` or ``serial:/dev/ttyUSB0:921600`` carry it inline.

IPv6 hosts go in brackets: ``udpin:[::1]:14540``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from mavdq.errors import UserError

_MAX_PORT = 65535


@dataclass(frozen=True, slots=True)
class UdpSpec:
    url: str
    mode: Literal["udpin", "udpout"]
    host: str
    port: int


@dataclass(frozen=True, slots=True)
class TcpSpec:
    url: str
    host: str
    port: int


@dataclass(frozen=True, slots=True)
class SerialSpec:
    url: str
    device: str
    baud: int


ConnectionSpec = UdpSpec | TcpSpec | SerialSpec

_FORMS = "udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT or a serial device path"


def _bad(url: str, why: str) -> UserError:
    return UserError(f"connection {url!r}: {why}; expected {_FORMS}")


def _host_port(url: str, rest: str, *, listen: bool) -> tuple[str, int]:
    if rest.startswith("["):
        host, sep, tail = rest[1:].partition("]")
        if not sep or not tail.startswith(":"):
            raise _bad(url, "an IPv6 host needs the form [ADDR]:PORT")
        port_text = tail[1:]
    else:
        host, sep, port_text = rest.rpartition(":")
        if not sep:
            raise _bad(url, "missing :PORT")
        if ":" in host:
            raise _bad(url, "put an IPv6 host in brackets, e.g. [::1]:14540")
    if not host:
        raise _bad(url, "missing host")
    if not port_text.isdigit():
        raise _bad(url, f"port {port_text!r} is not a number")
    port = int(port_text)
    lowest = 0 if listen else 1  # udpin:HOST:0 listens on any free port
    if not lowest <= port <= _MAX_PORT:
        raise _bad(url, f"port {port} is outside {lowest}..{_MAX_PORT}")
    return host, port


def _baud(url: str, text: str | None, baud: int | None) -> int:
    if text is not None:
        if not text.isdigit() or int(text) <= 0:
            raise _bad(url, f"baud rate {text!r} is not a positive number")
        return int(text)
    if baud is None:
        raise UserError(
            f"connection {url!r}: a serial device needs a baud rate, e.g. --baud 921600"
        )
    if baud <= 0:
        raise UserError(f"connection {url!r}: baud rate {baud} is not a positive number")
    return baud


def _pymavlink_form(mavsdk_url: str) -> str:
    """``udpin://HOST:PORT`` (``udp://:PORT``, ``udpout://``, ``tcp://``,
    ``serial:///dev/X:BAUD``) as mavdq writes it, for the hint."""
    scheme, _, rest = mavsdk_url.partition("://")
    host, colon, port = rest.rpartition(":")
    if scheme in ("udp", "udpin"):
        return f"udpin:{host or '0.0.0.0'}:{port}"
    if scheme == "tcpin" or (scheme == "tcp" and not host):
        return "tcp:HOST:PORT (mavdq connects to a TCP server; it does not listen on TCP)"
    if scheme in ("udpout", "tcp", "tcpout"):
        return f"{'udpout' if scheme == 'udpout' else 'tcp'}:{host}:{port}"
    if scheme == "serial":
        return f"{host},{port}" if colon else f"{rest},BAUD"
    return f"{scheme}:{rest}"


def parse_connection(url: str, baud: int | None = None) -> ConnectionSpec:
    """Parse a connection string; ``baud`` (from ``--baud``) applies to serial devices."""
    text = url.strip()
    if not text:
        raise _bad(url, "empty")
    scheme, sep, rest = text.partition(":")
    if sep and rest.startswith("//"):
        raise _bad(url, f"that is MAVSDK's form; mavdq takes pymavlink's: {_pymavlink_form(text)}")
    if baud is not None and sep and scheme in ("udpin", "udp", "udpout", "tcp"):
        raise UserError(f"--baud {baud} is for a serial device; {url!r} is a {scheme} link")
    if sep and scheme in ("udpin", "udp"):  # pymavlink reads plain udp: as udpin
        host, port = _host_port(url, rest, listen=True)
        return UdpSpec(url=text, mode="udpin", host=host, port=port)
    if sep and scheme == "udpout":
        host, port = _host_port(url, rest, listen=False)
        return UdpSpec(url=text, mode="udpout", host=host, port=port)
    if sep and scheme == "tcp":
        host, port = _host_port(url, rest, listen=False)
        return TcpSpec(url=text, host=host, port=port)
    if sep and scheme == "serial":
        baud_text: str | None
        device, colon, baud_text = rest.rpartition(":")
        if not colon:
            device, baud_text = rest, None
        if not device:
            raise _bad(url, "missing device path")
        return SerialSpec(url=text, device=device, baud=_baud(url, baud_text, baud))
    if text.startswith("/"):
        device, comma, baud_text = text.partition(",")
        return SerialSpec(
            url=text, device=device, baud=_baud(url, baud_text if comma else None, baud)
        )
    raise _bad(url, f"unknown scheme {scheme!r}" if sep else "not a known form")
