"""Impaired links in user space: delay, jitter and loss on the harness's UDP and TCP links.

This kernel has no ``sch_netem`` (``tc qdisc ... netem`` answers "Specified qdisc kind is
unknown"), so the harness relays each link through this module instead (docs/across-hosts.md).
A relay listens where a program expects its peer and forwards to the real peer, holding each
packet or chunk until its delivery time:

* **Datagrams** (the MAVLink radio, UDP): each is dropped with probability ``loss``, else
  delivered ``delay ± jitter`` (uniform) after it arrived. Deliveries keep their order (a radio
  does not reorder): a datagram due before its predecessor waits for it.
* **Streams** (MQTT, TCP): a byte stream cannot lose bytes, so a loss is what TCP makes of it:
  the chunk's segment is sent again after a retransmission timeout (the round trip plus
  Linux's 200 ms floor, doubling on each further loss), and everything behind it waits (head of
  line blocking). Each chunk read from the socket is one segment.

Times are flight time: the relay divides every delay by the simulation speed, so a 100 ms link
at ``--speed 5`` holds packets 20 ms of wall time, as a 100 ms link would in a flight at 1x.
Every direction of every link has its own RNG, seeded from the run's seed and the link's name,
so a run's impairment is reproducible up to the arrival times of the packets.

The models (:class:`DatagramDelays`, :class:`StreamDelays`) are pure, given a time and an RNG;
the relays (:class:`UdpRelay`, :class:`TcpRelay`) are asyncio servers, and ``python -m
sitl_mock.impairment SPEC.json`` runs a set of them as one child of the harness.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import signal
import sys
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Self

from sitl_mock.impairment_models import (
    DatagramDelays,
    LinkSpec,
    StreamDelays,
    link_rng,
)

#: The start line of ``python -m sitl_mock.impairment``.
RELAY_READY_PREFIX = "impairment relay ready"
#: The largest chunk a stream relay reads at once (one "segment" of the loss model).
CHUNK_BYTES = 65536

Address = tuple[str, int]


class _Pipe:
    """Packets held until their delivery time, then handed to ``deliver`` in order."""

    def __init__(self, deliver: Callable[[bytes], None], clock: Callable[[], float]) -> None:
        self._deliver = deliver
        self._clock = clock
        self._queue: deque[tuple[float, bytes]] = deque()
        self._wake = asyncio.Event()
        self.closed = False

    def put(self, due_s: float, data: bytes) -> None:
        self._queue.append((due_s, data))
        self._wake.set()

    def close(self) -> None:
        """Deliver what is queued, then stop."""
        self.closed = True
        self._wake.set()

    async def run(self) -> None:
        while True:
            while not self._queue:
                if self.closed:
                    return
                self._wake.clear()
                await self._wake.wait()
            due_s, data = self._queue[0]
            wait_s = due_s - self._clock()
            if wait_s > 0:
                await asyncio.sleep(wait_s)
            self._queue.popleft()
            self._deliver(data)


class _Socket(asyncio.DatagramProtocol):
    def __init__(self, on_datagram: Callable[[bytes, Address], None]) -> None:
        self._on_datagram = on_datagram

    def datagram_received(self, data: bytes, addr: tuple[str | Any, int]) -> None:
        self._on_datagram(data, (str(addr[0]), int(addr[1])))

    def error_received(self, exc: Exception) -> None:
        """A peer not listening yet (ICMP port unreachable) is a lost datagram, as on a radio."""


@dataclass(frozen=True)
class UdpLinkConfig:
    """One UDP relay: ``listen`` is where the near side sends; ``forward`` the far peer.

    ``source`` is the address the relay sends to ``forward`` from (port 0: any), so the far peer
    sees the relay's own host, not a loopback address.
    """

    name: str
    listen: Address
    forward: Address
    source: Address
    spec: LinkSpec


class UdpRelay:
    """A datagram relay between one near peer (the one that sent to ``listen`` last) and the
    far peer at ``forward``, impaired both ways."""

    def __init__(self, config: UdpLinkConfig, seed: int, time_scale: float) -> None:
        self.config = config
        self.out = DatagramDelays(config.spec, link_rng(seed, config.name, "out"), time_scale)
        self.back = DatagramDelays(config.spec, link_rng(seed, config.name, "back"), time_scale)
        self._near: Address | None = None
        self._near_transport: asyncio.DatagramTransport | None = None
        self._far_transport: asyncio.DatagramTransport | None = None
        loop_time = asyncio.get_running_loop().time
        self._clock = loop_time
        self._out_pipe = _Pipe(self._send_far, loop_time)
        self._back_pipe = _Pipe(self._send_near, loop_time)

    async def open(self) -> None:
        """Bind both sockets."""
        loop = asyncio.get_running_loop()
        near, _ = await loop.create_datagram_endpoint(
            lambda: _Socket(self._from_near), local_addr=self.config.listen
        )
        far, _ = await loop.create_datagram_endpoint(
            lambda: _Socket(self._from_far), local_addr=self.config.source
        )
        self._near_transport, self._far_transport = near, far

    def _from_near(self, data: bytes, addr: Address) -> None:
        self._near = addr
        due = self.out.due(self._clock(), len(data))
        if due is not None:
            self._out_pipe.put(due, data)

    def _from_far(self, data: bytes, addr: Address) -> None:
        if addr != self.config.forward:
            return  # only the far peer talks back through this link
        due = self.back.due(self._clock(), len(data))
        if due is not None:
            self._back_pipe.put(due, data)

    def _send_far(self, data: bytes) -> None:
        if self._far_transport is not None:
            self._far_transport.sendto(data, self.config.forward)

    def _send_near(self, data: bytes) -> None:
        if self._near_transport is not None and self._near is not None:
            self._near_transport.sendto(data, self._near)

    async def run(self) -> None:
        """Relay until cancelled."""
        try:
            async with asyncio.TaskGroup() as tasks:
                tasks.create_task(self._out_pipe.run())
                tasks.create_task(self._back_pipe.run())
        finally:
            for transport in (self._near_transport, self._far_transport):
                if transport is not None:
                    transport.close()

    def stats(self) -> dict[str, Any]:
        """Both directions' counts."""
        return {"out": self.out.stats.as_json(), "back": self.back.stats.as_json()}


@dataclass(frozen=True)
class TcpLinkConfig:
    """One TCP relay: connections accepted on ``listen`` are joined to ``forward``."""

    name: str
    listen: Address
    forward: Address
    spec: LinkSpec


@dataclass
class _Connection:
    out: StreamDelays
    back: StreamDelays


class TcpRelay:
    """A stream relay: every connection to ``listen`` gets its own connection to ``forward``,
    each direction delayed chunk by chunk (:class:`StreamDelays`)."""

    def __init__(self, config: TcpLinkConfig, seed: int, time_scale: float) -> None:
        self.config = config
        self.seed = seed
        self.time_scale = time_scale
        self.connections: list[_Connection] = []
        self._server: asyncio.Server | None = None
        self._tasks: asyncio.TaskGroup | None = None
        self._clock = asyncio.get_running_loop().time

    async def open(self) -> None:
        """Start listening (connections are served once :meth:`run` runs)."""
        self._server = await asyncio.start_server(self._accept, *self.config.listen)

    async def run(self) -> None:
        """Relay until cancelled."""
        assert self._server is not None
        try:
            async with asyncio.TaskGroup() as tasks:
                self._tasks = tasks
                await asyncio.Event().wait()  # the connections run in ``tasks`` until cancelled
        finally:
            self._tasks = None
            self._server.close()

    def _accept(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        if self._tasks is None:
            writer.close()
            return
        self._tasks.create_task(self._serve(reader, writer))

    async def _serve(self, near_r: asyncio.StreamReader, near_w: asyncio.StreamWriter) -> None:
        n = len(self.connections)
        conn = _Connection(
            out=StreamDelays(
                self.config.spec, link_rng(self.seed, f"{self.config.name}#{n}", "out"),
                self.time_scale,
            ),
            back=StreamDelays(
                self.config.spec, link_rng(self.seed, f"{self.config.name}#{n}", "back"),
                self.time_scale,
            ),
        )  # fmt: skip
        self.connections.append(conn)
        try:
            far_r, far_w = await asyncio.open_connection(*self.config.forward)
        except OSError:
            near_w.close()
            return
        try:
            async with asyncio.TaskGroup() as tasks:
                tasks.create_task(self._pump(near_r, far_w, conn.out))
                tasks.create_task(self._pump(far_r, near_w, conn.back))
        except* OSError:
            pass  # one side went away: the other is closed below, as a broken TCP path would
        finally:
            for w in (near_w, far_w):
                w.close()

    async def _pump(
        self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter, delays: StreamDelays
    ) -> None:
        pipe = _Pipe(writer.write, self._clock)

        async def read() -> None:
            try:
                while data := await reader.read(CHUNK_BYTES):
                    pipe.put(delays.due(self._clock(), len(data)), data)
            finally:
                pipe.close()

        async with asyncio.TaskGroup() as tasks:
            tasks.create_task(read())
            tasks.create_task(pipe.run())
        with contextlib.suppress(OSError):
            writer.write_eof()  # the near side closed: close the far side too, after the data

    def stats(self) -> dict[str, Any]:
        """Every connection's counts, both directions."""
        return {
            "connections": [
                {"out": c.out.stats.as_json(), "back": c.back.stats.as_json()}
                for c in self.connections
            ]
        }


@dataclass(frozen=True)
class RelaySpec:
    """What one relay child runs: its links, seed and time scale (JSON on disk)."""

    seed: int
    time_scale: float
    udp: Sequence[UdpLinkConfig] = field(default_factory=tuple)
    tcp: Sequence[TcpLinkConfig] = field(default_factory=tuple)

    def to_json(self) -> str:
        """The spec as the child reads it."""
        return json.dumps(asdict(self), indent=1)

    @classmethod
    def from_json(cls, text: str) -> Self:
        """Parse :meth:`to_json`'s output."""
        data = json.loads(text)

        def addr(value: Sequence[Any]) -> Address:
            return (str(value[0]), int(value[1]))

        return cls(
            seed=int(data["seed"]),
            time_scale=float(data["time_scale"]),
            udp=tuple(
                UdpLinkConfig(
                    u["name"], addr(u["listen"]), addr(u["forward"]), addr(u["source"]),
                    LinkSpec(**u["spec"]),
                )
                for u in data["udp"]
            ),
            tcp=tuple(
                TcpLinkConfig(t["name"], addr(t["listen"]), addr(t["forward"]), LinkSpec(**t["spec"]))
                for t in data["tcp"]
            ),
        )  # fmt: skip


async def run_relays(
    spec: RelaySpec, on_ready: Callable[[], None], stop: asyncio.Event
) -> dict[str, Any]:
    """Open every relay of ``spec``, call ``on_ready``, relay until ``stop`` is set; returns
    every link's counts by name."""
    udp = [UdpRelay(c, spec.seed, spec.time_scale) for c in spec.udp]
    tcp = [TcpRelay(c, spec.seed, spec.time_scale) for c in spec.tcp]
    relays: list[UdpRelay | TcpRelay] = [*udp, *tcp]
    for relay in relays:
        await relay.open()
    on_ready()

    async def until_stopped() -> None:
        await stop.wait()
        raise _Stopped

    try:
        async with asyncio.TaskGroup() as tasks:
            for relay in relays:
                tasks.create_task(relay.run())
            tasks.create_task(until_stopped())
    except* _Stopped:
        pass  # the relays were cancelled: a normal end
    return {r.config.name: r.stats() for r in relays}


class _Stopped(Exception):
    """Ends the relays' task group."""


def main(argv: list[str] | None = None) -> int:
    """``python -m sitl_mock.impairment SPEC.json [--stats OUT.json]``: run the relays until
    SIGTERM, then write their counts."""
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument("spec", type=Path)
    parser.add_argument("--stats", type=Path, help="write every link's counts here on exit")
    args = parser.parse_args(argv)
    spec = RelaySpec.from_json(args.spec.read_text(encoding="utf-8"))

    async def go() -> dict[str, Any]:
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGTERM, signal.SIGINT):
            loop.add_signal_handler(sig, stop.set)
        links = len(spec.udp) + len(spec.tcp)
        return await run_relays(
            spec, lambda: print(f"{RELAY_READY_PREFIX}: {links} links", flush=True), stop
        )

    stats = asyncio.run(go())
    if args.stats is not None:
        args.stats.write_text(json.dumps(stats, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
