"""A live fleet for the reliability tool: broker, ``sitl-mock serve`` and one companion per
tracker as child processes on loopback, and the faults it injects on them by signal.

The same processes as ``sitl-mock run`` and the live tests (``companion.processes``): the broker
is ``BrokerChild`` (restartable on its port, for T5), the mock and the companions are commands.
Companions run ``--insecure`` (unsigned, anonymous): the faults here are crashes, stalls,
outages and a rogue client replaying what it hears, not forgeries (T7-T9 are tested elsewhere).
A companion's MAVLink may go through a ``Relay`` that can cut both directions (T3); the broker
may be mosquitto with persistence (T6); a companion may run with its wall clock skewed (T13);
those injectors are ``tools/reliability_injectors.py``. Every child is stopped by the pid this
module started.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import IO, Any, Protocol, Self

from reliability_injectors import Relay

from companion.processes import (
    LOCALHOST,
    SERVE_READY_PREFIX,
    BrokerChild,
    free_udp_port,
    free_udp_range,
    read_ready_line,
    stop,
)

#: The mock's grace after the chase, so every companion sees the outcome.
GRACE_S = 30.0

#: A companion whose wall clock is skewed by ``argv[1]`` seconds (T13): ``time.time`` is
#: replaced before the companion is imported, so every stamp it sends carries the skew.
SKEWED_COMPANION = (
    "import runpy, sys, time\n"
    "skew = float(sys.argv.pop(1)); wall, wall_ns = time.time, time.time_ns\n"
    "time.time = lambda: wall() + skew\n"
    "time.time_ns = lambda: wall_ns() + int(skew * 1e9)\n"
    "sys.argv[0] = 'companion'\n"
    "runpy.run_module('companion', run_name='__main__', alter_sys=True)\n"
)


class Broker(Protocol):
    """What the fleet needs of its broker child."""

    @property
    def url(self) -> str: ...
    def start(self) -> None: ...
    def stop(self) -> None: ...
    def kill(self) -> None: ...


@dataclass
class Child:
    """A companion process and its progress lines, each with its wall time."""

    sysid: int
    proc: subprocess.Popen[str]
    out: Path
    lines: list[tuple[float, str]] = field(default_factory=list)
    rss_mb: list[tuple[float, float]] = field(default_factory=list)
    _reader: threading.Thread | None = None

    def start_reading(self) -> None:
        def read() -> None:
            assert self.proc.stderr is not None
            for line in self.proc.stderr:
                self.lines.append((time.time(), line.rstrip("\n")))

        self._reader = threading.Thread(target=read, name=f"uav{self.sysid} stderr", daemon=True)
        self._reader.start()

    def first_line(self, text: str, after_s: float = 0.0) -> float | None:
        """Wall time of the first progress line containing ``text`` after ``after_s``."""
        return next((t for t, line in self.lines if t >= after_s and text in line), None)

    def sample_rss(self) -> None:
        try:
            status = Path(f"/proc/{self.proc.pid}/status").read_text()
        except OSError:
            return
        for line in status.splitlines():
            if line.startswith("VmRSS:"):
                self.rss_mb.append((time.time(), int(line.split()[1]) / 1024))

    def result(self) -> dict[str, Any]:
        path = self.out / "result.json"
        if not path.exists():
            return {}
        data: dict[str, Any] = json.loads(path.read_text())
        return data

    def join(self, timeout_s: float) -> int:
        try:
            code = self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            code = stop(self.proc)
        if self._reader is not None:
            self._reader.join(timeout=2.0)
        # the progress lines (and any traceback) beside the run folder, for the post-mortem
        self.out.mkdir(parents=True, exist_ok=True)
        (self.out / "stderr.txt").write_text("".join(f"{t:.3f} {line}\n" for t, line in self.lines))
        return code


@dataclass
class Fleet:
    """One live flight of ``mission`` at ``speed``; a context manager that stops everything.

    Args:
        offboard_loss_wall_s: PX4's ``COM_OF_LOSS_T`` scaled to this many wall seconds (the
            live tests' setting: a chase test, not PX4's timer); None keeps PX4's 1 s simulated.
        relayed: sysids whose MAVLink goes through a ``Relay``.
        skew_s: sysids whose companion runs with its wall clock this far off.
        broker: the broker child (the embedded one; ``MosquittoChild`` for persistence).
    """

    mission: Path
    out: Path
    speed: float = 8.0
    offboard_loss_wall_s: float | None = 1.0
    relayed: tuple[int, ...] = ()
    sysids: tuple[int, ...] = ()
    skew_s: dict[int, float] = field(default_factory=dict)
    broker: Broker = field(default_factory=BrokerChild)
    children: dict[int, Child] = field(default_factory=dict)
    relays: dict[int, Relay] = field(default_factory=dict)
    mock: subprocess.Popen[str] | None = None
    _mock_err: IO[str] | None = None

    def __enter__(self) -> Self:
        try:
            self._start()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def _start(self) -> None:
        self.out.mkdir(parents=True, exist_ok=True)
        self.broker.start()
        base = free_udp_range(len(self.sysids)) - 1
        params: list[str] = []
        if self.offboard_loss_wall_s is not None:
            params = [
                f"--param=COM_OF_LOSS_T={self.offboard_loss_wall_s * self.speed:g}",
                f"--param=COM_FAIL_ACT_T={5.0 * self.speed:g}",
            ]
        self._mock_err = (self.out / "mock-stderr.txt").open("w")
        self.mock = subprocess.Popen(
            [
                *(sys.executable, "-m", "sitl_mock", "serve", str(self.mission)),
                *("--speed", f"{self.speed:g}", "--base-port", str(base)),
                *("--out", str(self.out / "mock"), "--grace-s", f"{GRACE_S:g}", *params),
            ],
            stdout=subprocess.PIPE,
            stderr=self._mock_err,
            text=True,
        )
        read_ready_line(self.mock, SERVE_READY_PREFIX, 30.0, name="sitl-mock serve")
        for sysid in self.sysids:
            port = base + sysid - 1
            if sysid in self.relayed:
                inner = free_udp_port()
                self.relays[sysid] = Relay(port, inner)
                port = inner
            folder = self.out / f"uav{sysid}"
            launcher: tuple[str, ...] = (sys.executable, "-m", "companion")
            if sysid in self.skew_s:
                launcher = (sys.executable, "-c", SKEWED_COMPANION, f"{self.skew_s[sysid]:g}")
            proc = subprocess.Popen(
                [
                    *(*launcher, "--sysid", str(sysid)),
                    *("--mission", str(self.mission), "--speed", f"{self.speed:g}"),
                    *("--connect", f"udpin:{LOCALHOST}:{port}", "--broker", self.broker.url),
                    *("--out", str(folder), "--insecure"),
                ],
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
                text=True,
            )
            child = Child(sysid, proc, folder)
            child.start_reading()
            self.children[sysid] = child

    def wait_line(self, sysid: int, text: str, timeout_s: float = 120.0) -> float:
        """Wall time at which companion ``sysid`` printed a line containing ``text``."""
        deadline = time.time() + timeout_s
        child = self.children[sysid]
        while time.time() < deadline:
            found = child.first_line(text)
            if found is not None:
                return found
            if child.proc.poll() is not None:
                break
            time.sleep(0.02)
        raise TimeoutError(f"uav{sysid} never said {text!r}")

    def main_hunter(self, step_line: str = "step 10:") -> int | None:
        """The tracker whose ``step_line`` progress line said it is the main hunter."""
        for sysid, child in self.children.items():
            if any(step_line in line and ": main " in line for _, line in child.lines):
                return sysid
        return None

    def kill(self, sysid: int) -> float:
        """SIGKILL companion ``sysid``; the wall time it happened."""
        self.children[sysid].proc.send_signal(signal.SIGKILL)
        return time.time()

    def freeze(self, sysid: int, seconds: float) -> float:
        """SIGSTOP companion ``sysid`` for ``seconds``, then SIGCONT; when it was stopped."""
        proc = self.children[sysid].proc
        proc.send_signal(signal.SIGSTOP)
        at = time.time()
        time.sleep(seconds)
        proc.send_signal(signal.SIGCONT)
        return at

    def cut_link(self, sysid: int, seconds: float) -> float:
        """Cut companion ``sysid``'s MAVLink both ways for ``seconds``; when the cut began."""
        relay = self.relays[sysid]
        relay.cut.set()
        at = time.time()
        time.sleep(seconds)
        relay.cut.clear()
        return at

    def broker_outage(self, seconds: float) -> tuple[float, float]:
        """SIGTERM the broker, restart it on its port ``seconds`` later; when it went down and
        when it accepted connections again (a restart takes a moment of its own)."""
        self.broker.stop()
        at = time.time()
        time.sleep(seconds)
        self.broker.start()
        return at, time.time()

    def broker_crash(self, seconds: float) -> tuple[float, float]:
        """SIGKILL the broker, start it again ``seconds`` later; as ``broker_outage``."""
        self.broker.kill()
        at = time.time()
        time.sleep(seconds)
        self.broker.start()
        return at, time.time()

    def finish(self, timeout_s: float = 300.0, *, sample_every_s: float = 1.0) -> dict[int, int]:
        """Wait for every companion (sampling their RSS meanwhile); their exit codes."""
        deadline = time.time() + timeout_s
        while time.time() < deadline and any(c.proc.poll() is None for c in self.children.values()):
            for child in self.children.values():
                child.sample_rss()
            time.sleep(sample_every_s)
        codes = {s: c.join(max(1.0, deadline - time.time())) for s, c in self.children.items()}
        if self.mock is not None:
            stop(self.mock)  # the companions are done: the mock writes its truth summary now
        return codes

    def truth(self) -> dict[str, Any]:
        """The mock's truth summary (outcome, steps, events); empty before the mock wrote it
        (``finish`` stops it)."""
        path = self.out / "mock" / "truth.jsonl"
        if not path.exists():
            return {}
        lines = path.read_text().splitlines()
        last: dict[str, Any] = json.loads(lines[-1]) if lines else {}
        return last if last.get("type") == "summary" else {}

    def assignments(self, sysid: int) -> list[tuple[float, dict[str, Any]]]:
        """The VTB-T assignments companion ``sysid`` received and accepted, with wall times."""
        path = self.out / f"uav{sysid}" / f"mqtt-uav{sysid}.jsonl"
        found = []
        if path.exists():
            for line in path.read_text().splitlines():
                m = json.loads(line)
                if m["topic"].endswith("/vt") and m["dir"] == "in" and m["drop"] is None:
                    found.append((float(m["wall_t"]), m["payload"]))
        return found

    def close(self) -> None:
        for child in self.children.values():
            if child.proc.poll() is None:
                stop(child.proc)
            child.join(2.0)  # its stderr.txt too when the trial failed: the post-mortem
            for pipe in (child.proc.stderr,):
                if pipe is not None:
                    pipe.close()
        if self.mock is not None:
            # after the companions: the mock's grace would otherwise outlive them
            stop(self.mock)
            if self.mock.stdout is not None:
                self.mock.stdout.close()
        if self._mock_err is not None:
            self._mock_err.close()
        for relay in self.relays.values():
            relay.close()
        self.broker.stop()
