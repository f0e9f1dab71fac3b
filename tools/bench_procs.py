"""The child processes of a benchmark and what /proc says of them (``tools/bench_companion.py``).

Every child is started in its own session with ``PR_SET_PDEATHSIG`` and stopped by the pid we
started, in tiers (companions, then the mock, then the broker): nothing is left behind, even
when the benchmark itself is killed.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
STOP_TIMEOUT_S = 5.0
RESIGNAL_AFTER_S = 2.5
CLK_TCK = os.sysconf("SC_CLK_TCK")
PR_SET_PDEATHSIG = 1


def cpu_seconds(pid: int) -> float | None:
    """utime + stime of a process in seconds (None once it is gone)."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    # The command name may hold spaces and parentheses: split after the last ")".
    fields = text.rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def rss_mib(pid: int) -> float | None:
    """VmRSS of a process in MiB (None once it is gone or a zombie)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def host_busy_seconds() -> float:
    """Busy CPU seconds of the whole machine, all cores summed (from /proc/stat)."""
    first = Path("/proc/stat").read_text().splitlines()[0].split()
    values = [int(v) for v in first[1:9]]  # user nice system idle iowait irq softirq steal
    idle = values[3] + values[4]
    return (sum(values) - idle) / CLK_TCK


def _die_with_parent() -> None:
    """In the child before exec: get SIGTERM if the benchmark dies, even by SIGKILL.

    The ``finally`` cleanup covers Ctrl-C, SIGTERM and errors; this covers the one case it cannot
    (the benchmark itself killed), so no companion or broker is ever left behind.
    """
    with contextlib.suppress(Exception):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


class Fleet:
    """The child processes of one configuration, each stopped by the pid we started.

    Stop order: companions first (on SIGTERM they hold and tell the mock, which must still be
    there), then the mock, then the broker; each tier gets SIGTERM, then SIGKILL after a timeout.
    """

    def __init__(self, workdir: Path) -> None:
        self.workdir = workdir
        self.procs: list[tuple[int, str, subprocess.Popen[bytes]]] = []
        self.stop_s: dict[str, float] = {}
        self.resignalled: set[str] = set()

    def start(self, tier: int, name: str, cmd: list[str]) -> subprocess.Popen[bytes]:
        out = (self.workdir / f"{name}.out").open("wb")
        err = (self.workdir / f"{name}.err").open("wb")
        try:
            proc = subprocess.Popen(
                cmd,
                cwd=REPO,
                stdin=subprocess.DEVNULL,
                stdout=out,
                stderr=err,
                # Our own session: a Ctrl-C at the terminal reaches only us, and we stop the
                # children in order instead of all at once.
                start_new_session=True,
                # the benchmark starts children from its one thread (preexec_fn is not thread-safe)
                preexec_fn=_die_with_parent,
            )
        finally:
            out.close()
            err.close()
        self.procs.append((tier, name, proc))
        return proc

    def stderr_tail(self, name: str, chars: int = 600) -> str:
        with contextlib.suppress(OSError):
            return (self.workdir / f"{name}.err").read_text(errors="replace")[-chars:].strip()
        return ""

    def stop(self, timeout_s: float = STOP_TIMEOUT_S) -> dict[str, int | None]:
        """Stop everything still running; returns each process's exit code.

        ``stop_s`` gets how long each one took to exit after its signal (SIGKILL after
        ``timeout_s``; at once on a second Ctrl-C).
        """
        kill_now = False
        for tier in sorted({t for t, _, _ in self.procs}):
            waiting = {n: p for t, n, p in self.procs if t == tier and p.poll() is None}
            signalled_s = time.monotonic()
            for proc in waiting.values():
                with contextlib.suppress(ProcessLookupError):
                    proc.send_signal(signal.SIGKILL if kill_now else signal.SIGTERM)
            # Poll rather than wait() one by one, so every exit time is measured.
            while waiting and not kill_now and time.monotonic() - signalled_s < timeout_s:
                try:
                    for name, proc in list(waiting.items()):
                        if proc.poll() is not None:
                            self.stop_s[name] = time.monotonic() - signalled_s
                            del waiting[name]
                        elif (
                            name not in self.resignalled
                            and time.monotonic() - signalled_s > RESIGNAL_AFTER_S
                        ):
                            # The companions promise to exit within 2 s of SIGTERM. One that
                            # has not gets a second SIGTERM: if that works, the first one was
                            # lost (not a hang in its shutdown), which the table footer reports.
                            self.resignalled.add(name)
                            with contextlib.suppress(ProcessLookupError):
                                proc.send_signal(signal.SIGTERM)
                    time.sleep(0.02)
                except KeyboardInterrupt:
                    kill_now = True  # a second Ctrl-C: no more patience
            for name, proc in waiting.items():
                if proc.poll() is None:
                    with contextlib.suppress(ProcessLookupError):
                        proc.kill()
                proc.wait()
                self.stop_s[name] = time.monotonic() - signalled_s
        return {name: proc.returncode for _, name, proc in self.procs}


def wait_until(
    check: Callable[[], bool], timeout_s: float, what: str, alive: Callable[[], str | None]
) -> None:
    """Poll ``check`` until true; ``alive`` returns a reason when a process died meanwhile."""
    deadline = time.monotonic() + timeout_s
    while not check():
        dead = alive()
        if dead is not None:
            raise BenchError(f"{what}: {dead}")
        if time.monotonic() > deadline:
            raise BenchError(f"{what}: not within {timeout_s:g} s")
        time.sleep(0.1)


class BenchError(RuntimeError):
    """A configuration could not be measured (named in the table instead of a row of numbers)."""
