"""Linux network namespaces for a run: one "host" per role, each with a veth pair to the root.

``Network`` makes them on entry and deletes them on exit, even when the run fails: host ``i`` is
``10.X.i.2/30`` with its root end ``10.X.i.1``, ``X`` picked among the subnets unused on this
machine, and the namespaces are named ``ut-<tag>-<role>`` with a random tag so runs never share
one. What runs on the hosts and how they are linked is ``sitl_mock.netns``.
"""

from __future__ import annotations

import ipaddress
import os
import secrets
import shutil
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from types import TracebackType
from typing import Self

from sitl_mock.impairment_models import LinkSpec

#: Second octets tried for the run's 10.X.0.0/16 (a random one of those no interface uses).
SUBNET_OCTETS = range(200, 250)


def unavailable() -> str | None:
    """Why namespaces cannot be made here (not root, no ``ip``), or None when they can."""
    if os.geteuid() != 0:
        return "network namespaces need root"
    if shutil.which("ip") is None:
        return "the ip command (iproute2) is not installed"
    return None


def _ip(*args: str, namespace: str | None = None) -> None:
    cmd = ["ip", *args] if namespace is None else ["ip", "netns", "exec", namespace, "ip", *args]
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: {done.stderr.strip() or done.returncode}")


def _namespaces() -> set[str]:
    done = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True, check=False)
    return {line.split()[0] for line in done.stdout.splitlines() if line.strip()}


def _link_exists(name: str) -> bool:
    done = subprocess.run(["ip", "link", "show", "dev", name], capture_output=True, check=False)
    return done.returncode == 0


def _used_octets() -> set[int]:
    done = subprocess.run(
        ["ip", "-4", "-o", "addr", "show"], capture_output=True, text=True, check=False
    )
    used: set[int] = set()
    for word in done.stdout.split():
        if word.startswith("10.") and "/" in word:
            used.add(int(word.split(".")[1]))
    return used


@dataclass(frozen=True)
class Host:
    """One namespace: its role (``broker``, ``uav2``), name, address and the root end's."""

    role: str
    namespace: str
    address: str
    gateway: str
    veth_root: str
    veth_host: str

    def command(self, cmd: Sequence[str]) -> list[str]:
        """``cmd`` run on this host (``ip netns exec`` execs it: the pid is the program's)."""
        return ["ip", "netns", "exec", self.namespace, *cmd]


class Network:
    """The namespaces of one run, as a context manager: made on entry, deleted on exit.

    Args:
        roles: one host per role, in order (host i gets 10.X.i.2).
        tag: the names' tag (default random); at most 4 characters so interface names fit.
    """

    def __init__(self, roles: Sequence[str], *, tag: str | None = None) -> None:
        if len(set(roles)) != len(roles) or not 0 < len(roles) < 255:
            raise ValueError(f"need 1 to 254 distinct roles, got {list(roles)}")
        self.tag = tag or secrets.token_hex(2)
        if len(self.tag) > 4:
            raise ValueError(f"tag must be at most 4 characters, got {self.tag!r}")
        self.roles = list(roles)
        self.hosts: dict[str, Host] = {}
        self.netem = False
        # Named before they are made: a signal between an ``ip`` call and the bookkeeping
        # after it must not leave a host or a root-side veth that close() does not know of.
        self._made: list[str] = []
        self._root_veths: list[str] = []

    def _subnet(self) -> int:
        free = [x for x in SUBNET_OCTETS if x not in _used_octets()]
        if not free:
            raise RuntimeError(f"no free 10.X.0.0/16 with X in {SUBNET_OCTETS}")
        return free[int(self.tag, 16) % len(free)] if self.tag.isalnum() else free[0]

    def __enter__(self) -> Self:
        try:
            octet = self._subnet()
            for i, role in enumerate(self.roles):
                self._add(i, role, octet)
            self.netem = self._netem_works(self.hosts[self.roles[0]].namespace)
        except BaseException:
            self.close()
            raise
        return self

    def _add(self, i: int, role: str, octet: int) -> None:
        namespace = f"ut-{self.tag}-{role}"
        net = ipaddress.IPv4Network(f"10.{octet}.{i}.0/30")
        gateway, address = (str(a) for a in net.hosts())
        host = Host(role, namespace, address, gateway, f"ut{self.tag}r{i}", f"ut{self.tag}h{i}")
        self._made.append(namespace)
        try:
            _ip("netns", "add", namespace)
        except RuntimeError:
            self._made.pop()  # refused (a name taken): not ours to delete
            raise
        self._root_veths.append(host.veth_root)
        try:
            _ip("link", "add", host.veth_root, "type", "veth", "peer", "name", host.veth_host)
        except RuntimeError:
            self._root_veths.pop()
            raise
        _ip("link", "set", host.veth_host, "netns", namespace)
        _ip("addr", "add", f"{gateway}/30", "dev", host.veth_root)
        _ip("link", "set", host.veth_root, "up")
        _ip("addr", "add", f"{address}/30", "dev", host.veth_host, namespace=namespace)
        _ip("link", "set", host.veth_host, "up", namespace=namespace)
        _ip("link", "set", "lo", "up", namespace=namespace)
        self.hosts[role] = host

    @staticmethod
    def _netem_works(namespace: str) -> bool:
        """Whether ``tc`` can add a netem qdisc here (tried on the namespace's loopback)."""
        if shutil.which("tc") is None:
            return False
        tc = ["ip", "netns", "exec", namespace, "tc", "qdisc"]
        done = subprocess.run(
            [*tc, "add", "dev", "lo", "root", "netem", "delay", "1ms"],
            capture_output=True,
            check=False,
        )
        if done.returncode != 0:
            return False
        subprocess.run([*tc, "del", "dev", "lo", "root"], capture_output=True, check=False)
        return True

    def apply_netem(self, role: str, spec: LinkSpec, time_scale: float) -> None:
        """Impair both directions of ``role``'s veth pair with netem (each end's egress)."""
        host = self.hosts[role]
        args = [
            "netem", "delay", f"{spec.delay_s * time_scale * 1e3:.3f}ms",
            f"{spec.jitter_s * time_scale * 1e3:.3f}ms", "loss", f"{spec.loss * 100:g}%",
        ]  # fmt: skip
        for dev, namespace in ((host.veth_root, None), (host.veth_host, host.namespace)):
            prefix = [] if namespace is None else ["ip", "netns", "exec", namespace]
            cmd = [*prefix, "tc", "qdisc", "add", "dev", dev, "root", *args]
            subprocess.run(cmd, capture_output=True, check=True)

    def close(self) -> None:
        """Delete every namespace made (a veth pair goes with its host end's namespace) and any
        root-side veth whose pair never moved; idempotent. Only what exists is deleted: a name
        is recorded before its ``ip`` call, which a signal may have cut short."""
        errors: list[str] = []
        existing = _namespaces() if self._made else set()
        while self._made:
            namespace = self._made.pop()
            if namespace not in existing:
                continue
            try:
                _ip("netns", "del", namespace)
            except RuntimeError as exc:
                errors.append(str(exc))
        while self._root_veths:
            veth = self._root_veths.pop()
            if _link_exists(veth):
                try:
                    _ip("link", "del", veth)
                except RuntimeError as exc:
                    errors.append(str(exc))
        self.hosts.clear()
        if errors:
            print(f"netns cleanup: {'; '.join(errors)}", file=sys.stderr)

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


# -- the harness's side ---------------------------------------------------------------------------
