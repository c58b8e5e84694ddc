"""The endpoint over real loopback sockets against a pymavlink peer: heartbeat, target,
subscriptions, waits, counters, over udpin, udpout and TCP."""

from __future__ import annotations

import asyncio

import pytest
from link_peer import Linked, Peer, linked_udp, tcp_peer, udp_peer
from pymavlink.dialects.v20 import all as mavlink

from loopback_names import resolve_localhost_to_ipv6_first
from mavdq.link import LinkError, LinkSettings, MavlinkEndpoint, connect
from mavdq.link.codec import GCS_COMPONENT_ID, GCS_SYSTEM_ID


def attitude(t_ms: int = 0, roll: float = 0.0) -> mavlink.MAVLink_attitude_message:
    return mavlink.MAVLink_attitude_message(t_ms, roll, 0.0, 0.0, 0.0, 0.0, 0.0)


async def settle() -> None:
    """Let loopback datagrams in flight be delivered (a few loop turns)."""
    for _ in range(20):
        await asyncio.sleep(0.005)


async def test_udpin_answers_with_a_gcs_heartbeat_to_the_last_sender(px4: Linked) -> None:
    beat = await px4.peer.wait_for("HEARTBEAT", timeout=1.0)
    assert beat.type == mavlink.MAV_TYPE_GCS
    assert beat.autopilot == mavlink.MAV_AUTOPILOT_INVALID
    assert (beat.get_srcSystem(), beat.get_srcComponent()) == (GCS_SYSTEM_ID, GCS_COMPONENT_ID)
    assert (
        beat.get_header().incompat_flags is not None and beat.get_msgbuf()[0] == 0xFD
    )  # MAVLink 2
    target = px4.endpoint.target
    assert target is not None
    assert (target.system, target.component, target.autopilot) == (1, 1, mavlink.MAV_AUTOPILOT_PX4)


async def test_heartbeat_keeps_its_period(px4: Linked) -> None:
    loop = asyncio.get_running_loop()
    await px4.peer.wait_for("HEARTBEAT")
    first = len(px4.peer.of_type("HEARTBEAT"))
    start = loop.time()
    await asyncio.sleep(0.5)
    more = len(px4.peer.of_type("HEARTBEAT")) - first
    # Period 0.2 s in link_test.yaml: never faster, however long the sleep really took (a
    # loaded machine oversleeps)...
    assert more <= (loop.time() - start) / 0.2 + 1, more
    # ...and it keeps beating.
    await px4.peer.wait_for(
        "HEARTBEAT", 2.0, lambda m: len(px4.peer.of_type("HEARTBEAT")) > first + more
    )


async def test_first_autopilot_wins_over_gcs_and_later_autopilots(settings: LinkSettings) -> None:
    endpoint = await connect("udpin:127.0.0.1:0", settings)
    peer = Peer()
    proto, _ = await udp_peer(peer, remote=("127.0.0.1", endpoint.transport.local_address[1]))
    try:
        # Another GCS and a companion computer first: neither is something to fly.
        peer.send(
            peer.heartbeat_msg(
                autopilot=mavlink.MAV_AUTOPILOT_INVALID, mav_type=mavlink.MAV_TYPE_GCS
            ),
            system=200,
        )
        peer.send(
            peer.heartbeat_msg(
                autopilot=mavlink.MAV_AUTOPILOT_INVALID,
                mav_type=mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
            ),
            system=1,
            component=191,
        )
        await settle()
        assert endpoint.target is None
        peer.send(peer.heartbeat_msg(), system=7, component=1)
        peer.send(peer.heartbeat_msg(), system=3, component=1)
        target = await endpoint.wait_target()
        assert (target.system, target.component) == (7, 1)
        await settle()
        assert endpoint.target == target  # the later autopilot did not steal it
    finally:
        await endpoint.close()
        proto.transport.close()


async def test_sysid_picks_that_autopilot(settings: LinkSettings) -> None:
    endpoint = await connect("udpin:127.0.0.1:0", settings, sysid=3)
    peer = Peer()
    proto, _ = await udp_peer(peer, remote=("127.0.0.1", endpoint.transport.local_address[1]))
    try:
        peer.send(peer.heartbeat_msg(), system=7)
        peer.send(peer.heartbeat_msg(), system=3)
        assert (await endpoint.wait_target()).system == 3
    finally:
        await endpoint.close()
        proto.transport.close()


async def test_no_autopilot_is_a_one_line_link_error(settings: LinkSettings) -> None:
    endpoint = await connect("udpin:127.0.0.1:0", settings, sysid=9)
    try:
        with pytest.raises(
            LinkError, match=r"no autopilot HEARTBEAT with system id 9 within 0\.2 s"
        ):
            await endpoint.wait_target(timeout=0.2)
        with pytest.raises(LinkError, match="no autopilot heard yet"):
            endpoint.require_target()
    finally:
        await endpoint.close()


async def test_subscribers_get_message_and_arrival_time_from_the_injected_clock(
    settings: LinkSettings,
) -> None:
    ticks = iter(range(1000, 100000))
    clock = lambda: float(next(ticks))  # noqa: E731 - a counter standing in for time
    from mavdq.link.connection import parse_connection
    from mavdq.link.transports.udp import UdpTransport

    transport = await UdpTransport.open(parse_connection("udpin:127.0.0.1:0"))
    endpoint = MavlinkEndpoint(transport, settings, name="test", clock=clock)
    peer = Peer()
    proto, _ = await udp_peer(peer, remote=("127.0.0.1", transport.local_address[1]))
    got: list[tuple[str, float, float]] = []
    everything: list[str] = []
    endpoint.subscribe("ATTITUDE", lambda m, t: got.append((m.get_type(), m.roll, t)))
    sub_all = endpoint.subscribe("*", lambda m, t: everything.append(m.get_type()))
    try:
        peer.write(peer.pack(attitude(1, 0.1)) + peer.pack(attitude(2, 0.2)))  # one datagram
        peer.send(attitude(3, 0.3))
        await settle()
        assert [(name, round(roll, 3)) for name, roll, _ in got] == [
            ("ATTITUDE", 0.1),
            ("ATTITUDE", 0.2),
            ("ATTITUDE", 0.3),
        ]
        times = [t for _, _, t in got]
        assert times[0] == times[1] < times[2]  # one clock read per datagram
        sub_all.cancel()
        peer.heartbeat()
        await settle()
        assert everything == ["ATTITUDE"] * 3
        assert endpoint.latest("HEARTBEAT") is not None
        assert endpoint.latest("ATTITUDE")[0].roll == pytest.approx(0.3)
    finally:
        await endpoint.close()
        proto.transport.close()


async def test_a_failing_subscriber_does_not_starve_the_others(px4: Linked) -> None:
    seen: list[int] = []

    def broken(msg: object, t: float) -> None:
        raise RuntimeError("subscriber bug")

    px4.endpoint.subscribe("ATTITUDE", broken)
    px4.endpoint.subscribe("ATTITUDE", lambda m, t: seen.append(m.time_boot_ms))
    px4.peer.send(attitude(42))
    await settle()
    assert seen == [42]
    assert px4.endpoint.stats.callback_errors == 1


async def test_wait_message_with_predicate_and_timeout(px4: Linked) -> None:
    waiting = asyncio.create_task(
        px4.endpoint.wait_message("ATTITUDE", 1.0, predicate=lambda m: m.time_boot_ms >= 20)
    )
    await asyncio.sleep(0)
    for t_ms in (5, 10, 20, 30):
        px4.peer.send(attitude(t_ms))
    assert (await waiting).time_boot_ms == 20
    with pytest.raises(TimeoutError):
        await px4.endpoint.wait_message("ATTITUDE", 0.1)


async def test_counters_packets_bytes_parse_errors_and_sequence_gaps(px4: Linked) -> None:
    stats = px4.endpoint.stats
    before_in, before_bytes = stats.packets_in, stats.bytes_in
    framer = px4.peer.framer()
    datagrams = [px4.peer.pack(attitude(1))]
    framer.seq = (framer.seq + 4) % 256  # the next 4 packets are "lost"
    datagrams.append(px4.peer.pack(attitude(2)))
    datagrams.append(b"\x01\x02not mavlink at all")
    framer.seq = (framer.seq - 1) % 256  # the same sequence number again
    datagrams.append(px4.peer.pack(attitude(3)))
    for datagram in datagrams:
        px4.peer.write(datagram)
    await settle()
    assert stats.packets_in - before_in == 3
    assert stats.bytes_in - before_bytes == sum(len(d) for d in datagrams)
    assert stats.parse_errors == 1
    assert stats.seq_drops == 4
    assert stats.seq_duplicates == 1
    sent_before = stats.packets_out
    px4.endpoint.send_heartbeat()
    assert stats.packets_out == sent_before + 1


async def test_inbound_filters_drop_before_subscribers(px4: Linked) -> None:
    seen: list[int] = []
    px4.endpoint.subscribe("ATTITUDE", lambda m, t: seen.append(m.get_srcSystem()))
    only_target = px4.endpoint.add_filter(lambda m: m.get_srcSystem() == 1)
    px4.peer.send(attitude(), system=1)
    px4.peer.send(attitude(), system=66)
    await settle()
    only_target.cancel()
    px4.peer.send(attitude(), system=66)
    await settle()
    assert seen == [1, 66]
    assert px4.endpoint.stats.filtered == 1


async def test_udpout_sends_first_and_hears_replies(settings: LinkSettings) -> None:
    peer = Peer()
    proto, port = await udp_peer(peer)  # the peer learns our address from our heartbeat
    endpoint = await connect(f"udpout:127.0.0.1:{port}", settings)
    try:
        beat = await peer.wait_for("HEARTBEAT", timeout=1.0)
        assert beat.type == mavlink.MAV_TYPE_GCS
        peer.heartbeat()
        assert (await endpoint.wait_target()).system == 1
    finally:
        await endpoint.close()
        proto.transport.close()


async def test_tcp_client_exchanges_heartbeats_and_reassembles_split_packets(
    settings: LinkSettings,
) -> None:
    peer = Peer(autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)
    server, port, connected = await tcp_peer(peer)
    endpoint = await connect(f"tcp:127.0.0.1:{port}", settings)
    try:
        await asyncio.wait_for(connected.wait(), 1.0)
        beat = await peer.wait_for("HEARTBEAT", timeout=1.0)
        assert beat.autopilot == mavlink.MAV_AUTOPILOT_INVALID
        peer.heartbeat()
        target = await endpoint.wait_target()
        assert target.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        data = peer.pack(attitude(77))
        waiting = asyncio.create_task(endpoint.wait_message("ATTITUDE", 1.0))
        peer.write(data[:7])  # a stream may cut a packet anywhere
        await settle()
        peer.write(data[7:])
        assert (await waiting).time_boot_ms == 77
    finally:
        await endpoint.close()
        server.close()
        await server.wait_closed()


async def test_ipv6_loopback_udpin(settings: LinkSettings) -> None:
    endpoint = await connect("udpin:[::1]:0", settings)
    peer = Peer()
    proto, _ = await udp_peer(peer, remote=("::1", endpoint.transport.local_address[1]), host="::1")
    try:
        peer.heartbeat()
        assert (await endpoint.wait_target()).system == 1
        assert (await peer.wait_for("HEARTBEAT")).type == mavlink.MAV_TYPE_GCS
    finally:
        await endpoint.close()
        proto.transport.close()


async def test_udpin_localhost_listens_on_ipv4_where_sitl_sends_even_if_ipv6_resolves_first(
    settings: LinkSettings, monkeypatch: pytest.MonkeyPatch
) -> None:
    resolve_localhost_to_ipv6_first(monkeypatch)
    endpoint = await connect("udpin:localhost:0", settings)
    port = endpoint.transport.local_address[1]
    peer = Peer()
    proto, _ = await udp_peer(peer, remote=("127.0.0.1", port))  # an IPv4 autopilot
    try:
        assert endpoint.transport.local_address[0] == "127.0.0.1"
        peer.heartbeat()
        assert (await endpoint.wait_target()).system == 1
    finally:
        await endpoint.close()
        proto.transport.close()


async def test_udpout_localhost_sends_to_ipv4_even_if_ipv6_resolves_first(
    settings: LinkSettings, monkeypatch: pytest.MonkeyPatch
) -> None:
    resolve_localhost_to_ipv6_first(monkeypatch)
    peer = Peer()
    proto, port = await udp_peer(peer)  # an IPv4 autopilot listening on 127.0.0.1
    endpoint = await connect(f"udpout:localhost:{port}", settings)
    try:
        assert (await peer.wait_for("HEARTBEAT")).type == mavlink.MAV_TYPE_GCS
    finally:
        await endpoint.close()
        proto.transport.close()


async def test_linked_fixture_helper_is_reusable(settings: LinkSettings) -> None:
    linked = await linked_udp(settings, Peer(system=12))
    try:
        assert linked.endpoint.require_target().system == 12
    finally:
        await linked.endpoint.close()
        linked.peer_socket.transport.close()


class _Pipe:
    """An in-memory Transport: what the endpoint sends is dropped, bytes come in by hand."""

    def __init__(self) -> None:
        self.receiver = None

    def send(self, data: bytes) -> None:
        pass

    def set_receiver(self, callback) -> None:
        self.receiver = callback

    def close(self) -> None:
        pass


async def test_late_packets_count_as_reordered_not_as_drops(settings: LinkSettings) -> None:
    pipe = _Pipe()
    endpoint = MavlinkEndpoint(pipe, settings, name="pipe")
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    packets = {}
    for seq in range(5, 10):
        mav.seq = seq
        packets[seq] = attitude(seq).pack(mav)
    for seq in (5, 7, 6, 8, 8):  # 6 lost then late, 8 duplicated
        pipe.receiver(packets[seq])
    assert endpoint.stats.seq_drops == 1
    assert endpoint.stats.seq_reordered == 1
    assert endpoint.stats.seq_duplicates == 1


def test_a_sample_reaches_its_subscribers_before_the_tlog_and_the_file_keeps_the_wire_order(
    settings: LinkSettings,
) -> None:
    """Recording a telemetry packet must not delay the setpoint it triggers: the subscriber
    runs first. A setpoint sent meanwhile writes the waiting packets first, all of its
    read's, so the tlog reads in the order of the wire and its times never go back."""
    pipe = _Pipe()
    records: list[bytes] = []
    stamps: list[int] = []
    clock = iter(range(1_000, 10_000, 10))

    def tlog(us: int, packet: bytes) -> None:
        stamps.append(us)
        records.append(packet)

    endpoint = MavlinkEndpoint(
        pipe, settings, name="pipe", tlog=tlog, wall_clock=lambda: next(clock) / 1e6
    )
    recorded_at_call: list[int] = []

    def answer(msg: mavlink.MAVLink_attitude_message, _t: float) -> None:
        recorded_at_call.append(len(records))
        endpoint.send(
            mavlink.MAVLink_set_attitude_target_message(
                msg.time_boot_ms, 1, 1, 128, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.5
            )
        )

    endpoint.subscribe("ATTITUDE", answer)
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    pipe.receiver(attitude(1).pack(mav) + attitude(2).pack(mav))  # one datagram, two samples
    pipe.receiver(attitude(3).pack(mav))
    assert recorded_at_call == [0, 3, 4]
    parser = mavlink.MAVLink(None)
    order = [(m.get_type(), m.time_boot_ms) for m in map(parser.decode, map(bytearray, records))]
    assert order == [
        ("ATTITUDE", 1),
        ("ATTITUDE", 2),
        ("SET_ATTITUDE_TARGET", 1),
        ("SET_ATTITUDE_TARGET", 2),
        ("ATTITUDE", 3),
        ("SET_ATTITUDE_TARGET", 3),
    ]
    assert stamps == sorted(stamps)
