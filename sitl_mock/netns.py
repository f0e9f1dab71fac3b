"""A fleet across hosts on one machine: Linux network namespaces, veth pairs and impaired links.

``sitl-mock run --netns`` puts the broker and every companion on a "host" of its own: a network
namespace with one veth pair to the root namespace, its own address, and no route to any other
host. The root namespace is the router, in user space: the harness's relay child
(``sitl_mock.impairment``) listens on the root end of each veth pair and is the only way
between hosts, so every MQTT link (companion to broker) and every MAVLink radio (vehicle to
companion) passes through it and gets its delay, jitter and loss. ``sitl-mock serve``, the world
with every vehicle's autopilot, stays in the root namespace; vehicle S's radio is the relay
between its port on loopback and companion S's host. Addresses: host ``i`` is
``10.X.i.2/30``, its root end ``10.X.i.1``, with ``X`` picked per run among unused subnets.

Where the kernel has ``sch_netem`` (detected at run time in a namespace of the run) the links are
impaired by ``tc qdisc ... netem`` on the veth pairs instead and the relays only forward; this
machine's kernel has none (docs/across-hosts.md).

Everything is created by the run and deleted when it ends, even when it fails: namespaces are
named ``ut-<tag>-<role>`` with a random tag, so runs never share one.
"""

from __future__ import annotations

__all__ = ["Host", "NetnsFleet", "Network", "add_arguments", "fleet_from_args", "unavailable"]

import argparse
import signal
import subprocess
import sys
import threading
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import Self

from companion.core.mission import ConfigError
from companion.processes import (
    BROKER_READY_PREFIX,
    ChildFailed,
    broker_command,
    read_ready_line,
    stop,
)
from sitl_mock.impairment import RELAY_READY_PREFIX, RelaySpec, TcpLinkConfig, UdpLinkConfig
from sitl_mock.impairment_models import LinkSpec
from sitl_mock.namespaces import Host, Network, unavailable

#: The broker's port on its own host (nothing else listens there).
BROKER_PORT = 1883
#: How long a child in a namespace may take to print its start line.
START_TIMEOUT_S = 30.0
#: ``--impair``'s choices: which links get the delay, jitter and loss.
IMPAIRED_LINKS = ("all", "radio", "mqtt")
#: The relay child's nice value (root may raise a priority): ahead of the fleet's processes.
RELAY_NICE = -10


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``sitl-mock run``'s flags for a fleet across hosts."""
    group = parser.add_argument_group("across hosts (root only; docs/across-hosts.md)")
    group.add_argument(
        "--netns",
        action="store_true",
        help="the broker and each companion on a network namespace of its own, every link"
        " through the impairment relay",
    )
    group.add_argument(
        "--link-delay-ms", type=float, default=0.0, help="one-way delay of every link (flight ms)"
    )
    group.add_argument(
        "--link-jitter-ms", type=float, default=0.0, help="± this around the delay (uniform)"
    )
    group.add_argument(
        "--link-loss", type=float, default=0.0, help="loss probability per packet (0 to 1)"
    )
    group.add_argument("--link-seed", type=int, default=0, help="the impairment's RNG seed")
    group.add_argument(
        "--impair",
        choices=IMPAIRED_LINKS,
        default="all",
        help="which links get the impairment: all (default), only the MAVLink radios, or only"
        " the MQTT links (the others only forward)",
    )


def link_spec(args: argparse.Namespace) -> LinkSpec:
    """The flags' link (a ValueError names the bad one)."""
    return LinkSpec(
        delay_s=args.link_delay_ms / 1e3, jitter_s=args.link_jitter_ms / 1e3, loss=args.link_loss
    )


class NetnsFleet:
    """The hosts of one ``sitl-mock run --netns``, its broker on a host of its own and the relay
    child; a context manager that stops both and deletes the hosts.

    Args:
        sysids: the trackers, one host each (``uav<S>``), after the broker's host.
        spec: every link's impairment.
        speed: the simulation speed (delays are flight time, see ``sitl_mock.impairment``).
        seed: the impairment's RNG seed.
        workdir: where the relay's spec, stats and log go (the run folder).
        impair: which links get ``spec`` (``IMPAIRED_LINKS``); the others only forward.
    """

    def __init__(
        self,
        sysids: Sequence[int],
        spec: LinkSpec,
        *,
        speed: float,
        seed: int,
        workdir: Path,
        impair: str = "all",
    ) -> None:
        if impair not in IMPAIRED_LINKS:
            raise ValueError(f"impair must be one of {IMPAIRED_LINKS}, got {impair!r}")
        self.sysids = list(sysids)
        self.spec = spec
        self.impair = impair
        self.time_scale = 1.0 / speed
        self.seed = seed
        self.workdir = workdir
        self.network = Network(["broker", *(f"uav{s}" for s in self.sysids)])
        self._broker: subprocess.Popen[bytes] | None = None
        self._relay: subprocess.Popen[bytes] | None = None
        self._broker_target: tuple[str, int] | None = None
        self._sigterm: signal._HANDLER | None = None

    def host(self, sysid: int) -> Host:
        """Tracker ``sysid``'s host."""
        return self.network.hosts[f"uav{sysid}"]

    def __enter__(self) -> Self:
        # A SIGTERM (a timeout, a supervisor) must unwind the run like Ctrl-C does, or the
        # namespaces would outlive it: they are not processes, nothing else removes them.
        if threading.current_thread() is threading.main_thread():
            self._sigterm = signal.signal(signal.SIGTERM, _exit_on_sigterm)
        try:
            self.network.__enter__()
        except BaseException:
            self.close()
            raise
        return self

    def start_broker(
        self, external: str | None, password_file: Path | None, acl_file: Path | None
    ) -> str:
        """The embedded broker on the broker's host, or ``external`` (``mqtt://H:P``, reached
        from the root namespace); returns a description for the harness's log line."""
        if external is not None:
            rest = external.split("://", 1)[-1]
            host, _, port = rest.rpartition(":")
            self._broker_target = (host or rest, int(port or BROKER_PORT))
            return f"{external} through the relay"
        host_ = self.network.hosts["broker"]
        cmd = host_.command(broker_command(BROKER_PORT, host_.address, password_file, acl_file))
        log = (self.workdir / "broker.log").open("wb")
        with log:
            self._broker = subprocess.Popen(
                cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=log
            )
        read_ready_line(self._broker, BROKER_READY_PREFIX, START_TIMEOUT_S, name="broker")
        self._broker_target = (host_.address, BROKER_PORT)
        return f"embedded amqtt on {host_.namespace} {host_.address}:{BROKER_PORT}"

    def broker_url(self, sysid: int) -> str:
        """Where companion ``sysid`` connects: its relay, on the root end of its veth."""
        return f"mqtt://{self.host(sysid).gateway}:{BROKER_PORT}"

    def connect_url(self, sysid: int, port: int) -> str:
        """Companion ``sysid``'s MAVLink: listening on its own host."""
        return f"udpin:{self.host(sysid).address}:{port}"

    def relay_spec(self, base_port: int) -> RelaySpec:
        """Every link of the run: vehicle S's radio from 127.0.0.1:(base+S-1) to companion S's
        host, and each companion's MQTT connection to the broker."""
        if self._broker_target is None:
            raise RuntimeError("start the broker before the links")
        relayed = LinkSpec() if self.network.netem else self.spec
        radio_link = relayed if self.impair in ("all", "radio") else LinkSpec()
        mqtt_link = relayed if self.impair in ("all", "mqtt") else LinkSpec()
        udp = []
        tcp = []
        for s in self.sysids:
            host, port = self.host(s), base_port + s - 1
            udp.append(
                UdpLinkConfig(
                    f"radio-uav{s}", ("127.0.0.1", port), (host.address, port), (host.gateway, 0),
                    radio_link,
                )
            )  # fmt: skip
            tcp.append(
                TcpLinkConfig(
                    f"mqtt-uav{s}", (host.gateway, BROKER_PORT), self._broker_target, mqtt_link
                )
            )
        return RelaySpec(seed=self.seed, time_scale=self.time_scale, udp=udp, tcp=tcp)

    def start_links(self, base_port: int) -> str:
        """Start the relay child (and netem, where it works); returns the harness's log line."""
        spec = self.relay_spec(base_port)
        path = self.workdir / "links.json"
        path.write_text(spec.to_json(), encoding="utf-8")
        if self.network.netem and self.impair != "all":
            raise RuntimeError("--impair radio/mqtt needs the relay: netem impairs whole hosts")
        if self.network.netem:
            for s in self.sysids:
                self.network.apply_netem(f"uav{s}", self.spec, self.time_scale)
        # The relay stands for the network, which does not share the companions' CPU: on a
        # loaded machine it must not add scheduling delays of its own to the ones it models.
        cmd = ["nice", "-n", str(RELAY_NICE), sys.executable, "-m", "sitl_mock.impairment"]
        cmd += [str(path)]
        cmd += ["--stats", str(self.workdir / "links-stats.json")]
        log = (self.workdir / "links.log").open("wb")
        with log:
            self._relay = subprocess.Popen(
                cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=log
            )
        try:
            read_ready_line(self._relay, RELAY_READY_PREFIX, START_TIMEOUT_S, name="relay")
        except ChildFailed as exc:
            raise RuntimeError(f"{exc} (see {self.workdir / 'links.log'})") from None
        how = "tc netem" if self.network.netem else "the user-space relay (no sch_netem here)"
        hosts = ", ".join(f"{h.role} {h.address}" for h in self.network.hosts.values())
        which = "every link" if self.impair == "all" else f"{self.impair} links"
        return f"netns: {hosts}; {which} {self.spec.label()} by {how}"

    def command(self, sysid: int, cmd: Sequence[str]) -> list[str]:
        """``cmd`` run on tracker ``sysid``'s host."""
        return self.host(sysid).command(cmd)

    def close(self) -> None:
        """Stop the relay and the broker, delete the hosts; idempotent."""
        for proc in (self._relay, self._broker):
            if proc is not None:
                stop(proc)
                if proc.stdout is not None:
                    proc.stdout.close()
        self._relay = self._broker = None
        self.network.close()
        if self._sigterm is not None:
            signal.signal(signal.SIGTERM, self._sigterm)
            self._sigterm = None

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def _exit_on_sigterm(signum: int, frame: object) -> None:
    raise SystemExit(128 + signum)


def fleet_from_args(
    args: argparse.Namespace, sysids: Sequence[int], workdir: Path
) -> NetnsFleet | None:
    """The run's :class:`NetnsFleet` when ``--netns`` was given, else None.

    Raises:
        ConfigError: a bad link flag, a link flag without ``--netns``, or no namespaces here.
    """
    try:
        spec = link_spec(args)
    except ValueError as exc:
        raise ConfigError("sitl-mock run", "--link-*", str(exc)) from None
    if not args.netns:
        if not spec.perfect:
            raise ConfigError("sitl-mock run", "--link-*", "needs --netns")
        return None
    why = unavailable()
    if why is not None:
        raise ConfigError("sitl-mock run", "--netns", why)
    return NetnsFleet(
        sysids, spec, speed=args.speed, seed=args.link_seed, workdir=workdir, impair=args.impair
    )
