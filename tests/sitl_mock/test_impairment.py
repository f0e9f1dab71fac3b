"""The user-space impairment: the delay and loss models, and the UDP and TCP relays on loopback."""

from __future__ import annotations

import asyncio
import itertools
import random
import statistics
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from companion.processes import free_tcp_port, free_udp_port, read_ready_line, stop
from sitl_mock.impairment import (
    RELAY_READY_PREFIX,
    RelaySpec,
    TcpLinkConfig,
    TcpRelay,
    UdpLinkConfig,
    UdpRelay,
)
from sitl_mock.impairment_models import (
    TCP_RTO_MIN_S,
    DatagramDelays,
    LinkSpec,
    StreamDelays,
    link_rng,
)

LOOPBACK = "127.0.0.1"


@pytest.mark.parametrize(
    ("delay_s", "jitter_s", "loss"),
    [
        pytest.param(-0.1, 0.0, 0.0, id="negative-delay"),
        pytest.param(0.05, 0.06, 0.0, id="jitter-above-delay"),
        pytest.param(0.1, 0.0, 1.0, id="loss-of-one"),
        pytest.param(0.1, 0.0, -0.01, id="negative-loss"),
        pytest.param(float("nan"), 0.0, 0.0, id="nan-delay"),
    ],
)
def test_a_link_spec_refuses_what_no_link_does(
    delay_s: float, jitter_s: float, loss: float
) -> None:
    with pytest.raises(ValueError, match="must be"):
        LinkSpec(delay_s, jitter_s, loss)


def test_each_direction_of_each_link_draws_its_own_numbers() -> None:
    draws = {
        (link, direction): link_rng(7, link, direction).random()
        for link in ("radio-uav2", "mqtt-uav2")
        for direction in ("out", "back")
    }
    assert len(set(draws.values())) == 4
    assert link_rng(7, "radio-uav2", "out").random() == draws[("radio-uav2", "out")]


@pytest.mark.parametrize(
    ("interval_s", "mean_hold_s"),
    [
        # far apart, each datagram is held delay ± jitter
        pytest.param(0.1, 0.1, id="spaced"),
        # closer than the jitter, one due early waits for the one before: held longer on average
        pytest.param(0.01, 0.107, id="queued"),
    ],
)
def test_datagrams_lose_their_share_and_keep_their_order(
    interval_s: float, mean_hold_s: float
) -> None:
    spec = LinkSpec(delay_s=0.1, jitter_s=0.03, loss=0.05)
    model = DatagramDelays(spec, random.Random(1))
    dues = [model.due(i * interval_s, 100) for i in range(20_000)]
    kept = [(i * interval_s, d) for i, d in enumerate(dues) if d is not None]
    assert model.stats.dropped == 20_000 - len(kept)
    assert 0.045 < model.stats.dropped / 20_000 < 0.055
    assert all(b[1] >= a[1] for a, b in itertools.pairwise(kept))  # never reordered
    holds = [due - sent for sent, due in kept]
    assert min(holds) >= 0.07 - 1e-9
    assert max(holds) <= 0.13 + 1e-9
    assert statistics.mean(holds) == pytest.approx(mean_hold_s, abs=0.003)


def test_delays_are_flight_time_divided_by_the_speed() -> None:
    spec = LinkSpec(delay_s=0.1)
    at_5x = DatagramDelays(spec, random.Random(1), time_scale=1 / 5)
    assert at_5x.due(10.0, 1) == pytest.approx(10.02)
    assert at_5x.stats.as_json()["mean_hold_ms"] == pytest.approx(100.0)


def test_a_stream_never_loses_a_chunk_but_waits_a_timeout_for_each_loss() -> None:
    spec = LinkSpec(delay_s=0.05, loss=0.5)
    model = StreamDelays(spec, random.Random(3))
    dues = [model.due(i * 1.0, 10) for i in range(2_000)]  # far apart: no head-of-line blocking
    holds = [due - i * 1.0 for i, due in enumerate(dues)]
    rto = 2 * 0.05 + TCP_RTO_MIN_S
    assert model.rto_s == pytest.approx(rto)
    assert min(holds) == pytest.approx(0.05)
    # one loss costs one timeout, two cost three (the second waits twice as long)
    assert any(h == pytest.approx(0.05 + rto) for h in holds)
    assert any(h == pytest.approx(0.05 + 3 * rto) for h in holds)
    assert 0.45 < model.stats.retransmitted / 2_000 < 0.55


def test_a_late_chunk_holds_up_those_behind_it() -> None:
    model = StreamDelays(LinkSpec(delay_s=0.05, loss=0.5), random.Random(3))
    dues = [model.due(i * 0.001, 10) for i in range(500)]
    assert dues == sorted(dues)


def test_a_relay_spec_survives_its_json() -> None:
    spec = RelaySpec(
        seed=3,
        time_scale=0.2,
        udp=(UdpLinkConfig("r", ("127.0.0.1", 1), ("10.0.0.2", 2), ("10.0.0.1", 0), LinkSpec()),),
        tcp=(TcpLinkConfig("m", ("10.0.0.1", 3), ("10.0.1.2", 4), LinkSpec(0.1, 0.03, 0.05)),),
    )
    assert RelaySpec.from_json(spec.to_json()) == spec


class _Echo(asyncio.DatagramProtocol):
    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport: Any = transport

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        self.transport.sendto(b"echo " + data, addr)


class _Inbox(asyncio.DatagramProtocol):
    def __init__(self) -> None:
        self.got: asyncio.Queue[bytes] = asyncio.Queue()

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        self.got.put_nowait(data)


@pytest.mark.parametrize("loss", [pytest.param(0.0, id="lossless"), pytest.param(0.2, id="lossy")])
@pytest.mark.asyncio
async def test_the_udp_relay_carries_both_ways_held_and_lossy(loss: float) -> None:
    loop = asyncio.get_running_loop()
    far_port, near_port = free_udp_port(), free_udp_port()
    echo, _ = await loop.create_datagram_endpoint(_Echo, local_addr=(LOOPBACK, far_port))
    spec = LinkSpec(delay_s=0.02, jitter_s=0.005, loss=loss)
    config = UdpLinkConfig(
        "radio", (LOOPBACK, near_port), (LOOPBACK, far_port), (LOOPBACK, 0), spec
    )
    relay = UdpRelay(config, seed=5, time_scale=1.0)
    await relay.open()
    inbox = _Inbox()
    sender, _ = await loop.create_datagram_endpoint(lambda: inbox, local_addr=(LOOPBACK, 0))
    try:
        async with asyncio.TaskGroup() as tasks:
            runner = tasks.create_task(relay.run())
            start = loop.time()
            for i in range(200):
                sender.sendto(b"%d" % i, (LOOPBACK, near_port))
                await asyncio.sleep(0.001)
            first = await asyncio.wait_for(inbox.got.get(), 5)
            first_s = loop.time() - start
            await asyncio.sleep(0.3)
            runner.cancel()
    finally:
        echo.close()
        sender.close()
    echoed = [first] + [inbox.got.get_nowait() for _ in range(inbox.got.qsize())]
    numbers = [int(e.split()[1]) for e in echoed]
    assert numbers == sorted(numbers)  # in order, both ways
    assert first_s >= 2 * 0.015  # held both ways
    stats = relay.stats()
    assert stats["out"]["packets"] == 200
    assert stats["back"]["packets"] == 200 - stats["out"]["dropped"]
    assert len(echoed) == stats["back"]["packets"] - stats["back"]["dropped"]
    if loss == 0:
        assert numbers == list(range(200))
    # lost either way: about (1 - loss)^2 of the datagrams come back
    assert (1 - loss) ** 2 - 0.12 < len(echoed) / 200 <= (1 - loss) ** 2 + 0.12


@pytest.mark.asyncio
async def test_the_tcp_relay_delivers_every_byte_in_order_over_a_lossy_link() -> None:
    async def echo(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        while data := await reader.read(4096):
            writer.write(data)
            await writer.drain()
        writer.close()

    server = await asyncio.start_server(echo, LOOPBACK, 0)
    far_port = server.sockets[0].getsockname()[1]
    near_port = free_tcp_port()
    spec = LinkSpec(delay_s=0.01, jitter_s=0.005, loss=0.1)
    relay = TcpRelay(
        TcpLinkConfig("mqtt", (LOOPBACK, near_port), (LOOPBACK, far_port), spec), 1, 0.1
    )
    await relay.open()
    payload = b"".join(b"message %05d;" % i for i in range(2_000))
    async with asyncio.TaskGroup() as tasks:
        runner = tasks.create_task(relay.run())
        reader, writer = await asyncio.open_connection(LOOPBACK, near_port)
        for i in range(0, len(payload), 700):
            writer.write(payload[i : i + 700])
            await writer.drain()
            await asyncio.sleep(0.001)
        got = await asyncio.wait_for(reader.readexactly(len(payload)), 10)
        writer.close()
        runner.cancel()
    server.close()
    assert got == payload
    (connection,) = relay.stats()["connections"]
    assert connection["out"]["bytes"] == len(payload)
    assert connection["back"]["bytes"] == len(payload)


@pytest.fixture
def relay_child(tmp_path: Path) -> Iterator[tuple[subprocess.Popen[bytes], Path]]:
    spec = RelaySpec(
        seed=1,
        time_scale=1.0,
        udp=(
            UdpLinkConfig(
                "radio", (LOOPBACK, free_udp_port()), (LOOPBACK, 9), (LOOPBACK, 0), LinkSpec()
            ),
        ),
    )
    path = tmp_path / "links.json"
    path.write_text(spec.to_json())
    stats = tmp_path / "stats.json"
    proc = subprocess.Popen(
        [sys.executable, "-m", "sitl_mock.impairment", str(path), "--stats", str(stats)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    try:
        yield proc, stats
    finally:
        stop(proc)
        for pipe in (proc.stdout, proc.stderr):
            if pipe is not None:
                pipe.close()


@pytest.mark.integration
def test_the_relay_child_says_when_it_is_ready_and_reports_on_sigterm(
    relay_child: tuple[subprocess.Popen[bytes], Path],
) -> None:
    proc, stats = relay_child
    line = read_ready_line(proc, RELAY_READY_PREFIX, 20.0, name="relay")
    assert line == f"{RELAY_READY_PREFIX}: 1 links"
    assert stop(proc) == 0
    assert '"radio"' in stats.read_text()
