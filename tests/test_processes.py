"""companion.processes: free ports, start lines, stopping children, the embedded broker child."""

from __future__ import annotations

import asyncio
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from companion import processes
from companion.adapters.broker import EmbeddedBroker
from companion.processes import ChildFailed, ports

#: A child that prints its start line, then idles until signalled.
READY_THEN_IDLE = (
    "import sys, time; print('ready at 1234', flush=True); print('more'); time.sleep(60)"
)
#: A child that says so on stderr and exits before its start line.
DIES = "import sys; print('boom: port taken', file=sys.stderr); sys.exit(3)"
#: A child that prints the wrong first line.
WRONG_LINE = "import time; print('hello', flush=True); time.sleep(60)"
#: A child that prints nothing and idles.
SILENT = "import time; time.sleep(60)"
#: A child that ignores SIGTERM once it said so.
STUBBORN = (
    "import signal, time; signal.signal(signal.SIGTERM, signal.SIG_IGN);"
    " print('ready', flush=True); time.sleep(60)"
)


def _pid_gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    state = (
        Path(f"/proc/{pid}/stat").read_text().split()[2] if Path(f"/proc/{pid}").exists() else ""
    )
    return state in ("", "Z")


@pytest.fixture
def child(request: pytest.FixtureRequest) -> Iterator[subprocess.Popen[bytes]]:
    """``python -c <param>`` with piped stdout and stderr, always stopped afterwards."""
    proc = subprocess.Popen(
        [sys.executable, "-c", request.param], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    try:
        yield proc
    finally:
        processes.stop(proc, grace_s=0.5)
        for pipe in (proc.stdout, proc.stderr):
            if pipe is not None:
                pipe.close()


# -- ports ----------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("pick", "kind"),
    [
        pytest.param(processes.free_tcp_port, socket.SOCK_STREAM, id="tcp"),
        pytest.param(processes.free_udp_port, socket.SOCK_DGRAM, id="udp"),
    ],
)
def test_a_free_port_can_be_bound(pick: object, kind: socket.SocketKind) -> None:
    assert callable(pick)
    port = pick()
    with socket.socket(socket.AF_INET, kind) as sock:
        sock.bind((processes.LOCALHOST, port))


@pytest.mark.parametrize("count", [1, 5], ids=["one", "five"])
def test_a_udp_range_is_consecutive_and_free(count: int) -> None:
    held = processes.bind_udp_range(count)
    try:
        ports = [s.getsockname()[1] for s in held]
        assert ports == list(range(ports[0], ports[0] + count))
    finally:
        for sock in held:
            sock.close()
    first = processes.free_udp_range(count)
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(count)]
    try:
        for i, sock in enumerate(socks):
            sock.bind((processes.LOCALHOST, first + i))
    finally:
        for sock in socks:
            sock.close()


@pytest.mark.parametrize(
    "pick",
    [
        pytest.param(processes.free_tcp_port, id="tcp"),
        pytest.param(processes.free_udp_port, id="udp"),
        pytest.param(lambda: processes.free_udp_range(4), id="udp-range"),
    ],
)
def test_ports_are_drawn_below_the_kernels_ephemeral_range(pick: object) -> None:
    """An unbound socket that sends or connects gets an ephemeral port: one of ours, taken by
    another process between our pick and our child's bind, failed a child with EADDRINUSE."""
    assert callable(pick)
    low = ports.ephemeral_low()
    firsts = {pick() for _ in range(20)}
    assert all(ports.LOWEST_PORT <= port < low for port in firsts)
    assert len(firsts) > 1  # drawn at random: two fleets starting together do not race


def test_the_ephemeral_range_is_the_kernels_or_linuxs_default(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    missing = tmp_path / "none"
    real = ports.Path
    monkeypatch.setattr(ports, "Path", lambda _p: real(missing))
    assert ports.ephemeral_low() == ports.EPHEMERAL_LOW_DEFAULT


def test_no_room_below_the_ephemeral_range_is_an_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(ports, "ephemeral_low", lambda: ports.LOWEST_PORT + 2)
    with pytest.raises(RuntimeError, match="no room"):
        processes.free_udp_range(4)


def test_an_empty_udp_range_is_refused() -> None:
    with pytest.raises(ValueError, match="count"):
        processes.bind_udp_range(0)


def test_accepting_is_seen_and_its_absence_times_out() -> None:
    with socket.socket() as listener:
        listener.bind((processes.LOCALHOST, 0))
        listener.listen()
        port = listener.getsockname()[1]
        assert processes.tcp_accepts(port)
        processes.wait_accepting(port, 1.0)
    assert not processes.tcp_accepts(port)
    t0 = time.monotonic()
    with pytest.raises(TimeoutError, match=f"127.0.0.1:{port}"):
        processes.wait_accepting(port, 0.3)
    assert time.monotonic() - t0 < 2.0


@pytest.mark.asyncio
async def test_accepting_async_is_seen_and_its_absence_times_out() -> None:
    server = await asyncio.start_server(lambda r, w: w.close(), processes.LOCALHOST, 0)
    port = server.sockets[0].getsockname()[1]
    async with server:
        await processes.wait_accepting_async(port, 1.0)
    with pytest.raises(TimeoutError, match=f"127.0.0.1:{port}"):
        await processes.wait_accepting_async(port, 0.3)


# -- start lines ----------------------------------------------------------------------------------


@pytest.mark.parametrize("child", [READY_THEN_IDLE], indirect=True, ids=["ready"])
def test_the_start_line_is_returned_and_nothing_after_it_is_consumed(
    child: subprocess.Popen[bytes],
) -> None:
    assert processes.read_ready_line(child, "ready at", 10.0, name="kid") == "ready at 1234"
    assert child.stdout is not None
    assert child.stdout.readline() == b"more\n"


@pytest.mark.parametrize(
    ("child", "timeout_s", "detail"),
    [
        pytest.param(DIES, 10.0, "boom: port taken", id="exits"),
        pytest.param(WRONG_LINE, 10.0, "hello", id="wrong-line"),
        pytest.param(SILENT, 0.5, "no start line", id="silent"),
    ],
    indirect=["child"],
)
def test_a_child_that_does_not_start_is_stopped_and_explained(
    child: subprocess.Popen[bytes], timeout_s: float, detail: str
) -> None:
    with pytest.raises(ChildFailed, match=f"kid did not start: {detail}"):
        processes.read_ready_line(child, "ready", timeout_s, name="kid")
    assert child.poll() is not None, "the failed child is stopped"


@pytest.mark.asyncio
@pytest.mark.parametrize(
    ("script", "timeout_s", "detail"),
    [
        pytest.param(READY_THEN_IDLE, 10.0, None, id="ready"),
        pytest.param(DIES, 10.0, "boom: port taken", id="exits"),
        pytest.param(SILENT, 0.5, "no start line", id="silent"),
    ],
)
async def test_the_async_start_line(script: str, timeout_s: float, detail: str | None) -> None:
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-c", script, stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE
    )
    try:
        if detail is None:
            line = await processes.read_ready_line_async(proc, "ready", timeout_s, name="kid")
            assert line == "ready at 1234"
        else:
            with pytest.raises(ChildFailed, match=f"kid did not start: {detail}"):
                await processes.read_ready_line_async(proc, "ready", timeout_s, name="kid")
            assert proc.returncode is not None
    finally:
        await processes.stop_async(proc, grace_s=0.5)


# -- stopping -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("child", "code"),
    [
        pytest.param(READY_THEN_IDLE, -signal.SIGTERM, id="obeys-sigterm"),
        pytest.param(STUBBORN, -signal.SIGKILL, id="killed-after-grace"),
    ],
    indirect=["child"],
)
def test_stop_terminates_then_kills(child: subprocess.Popen[bytes], code: int) -> None:
    processes.read_ready_line(child, "ready", 10.0, name="kid")
    t0 = time.monotonic()
    assert processes.stop(child, grace_s=0.5) == code
    assert time.monotonic() - t0 < 3.0
    assert processes.stop(child, grace_s=0.5) == code, "idempotent"


@pytest.mark.asyncio
@pytest.mark.parametrize(
    ("script", "code"),
    [
        pytest.param(READY_THEN_IDLE, -signal.SIGTERM, id="obeys-sigterm"),
        pytest.param(STUBBORN, -signal.SIGKILL, id="killed-after-grace"),
    ],
)
async def test_stop_async_terminates_then_kills(script: str, code: int) -> None:
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-c", script, stdout=asyncio.subprocess.PIPE
    )
    await processes.read_ready_line_async(proc, "ready", 10.0, name="kid")
    assert await processes.stop_async(proc, grace_s=0.5) == code
    assert await processes.stop_async(proc, grace_s=0.5) == code


@pytest.mark.parametrize("child", [STUBBORN], indirect=True, ids=["stubborn"])
def test_kill_pids_kills_and_skips_the_gone(child: subprocess.Popen[bytes]) -> None:
    processes.read_ready_line(child, "ready", 10.0, name="kid")
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    processes.kill_pids([gone.pid, child.pid])
    assert child.wait(5.0) == -signal.SIGKILL


# -- the embedded broker --------------------------------------------------------------------------


@pytest.mark.integration
def test_the_broker_child_starts_restarts_on_its_port_and_stops() -> None:
    with processes.BrokerChild() as broker:
        pid, port = broker.pid, broker.port
        assert pid is not None
        assert broker.url == f"mqtt://127.0.0.1:{port}"
        assert processes.tcp_accepts(port)
        broker.restart()
        assert (broker.port, broker.pid != pid) == (port, True)
    assert broker.pid is None
    assert _pid_gone(pid)
    assert not processes.tcp_accepts(port)


@pytest.mark.integration
def test_the_broker_child_names_a_taken_port() -> None:
    with socket.socket() as squatter:
        squatter.bind((processes.LOCALHOST, 0))
        squatter.listen()
        port = squatter.getsockname()[1]
        broker = processes.BrokerChild(port)
        with pytest.raises(ChildFailed, match=f"port {port}.*address already in use"):
            broker.start()
        assert broker.pid is None


@pytest.mark.integration
@pytest.mark.asyncio
async def test_a_cancelled_broker_start_leaves_no_child_behind() -> None:
    broker = EmbeddedBroker()
    starting = asyncio.create_task(broker.start())
    # the pid appears in the launcher's worker thread (no event to wait on); the child then
    # exists and its start line has not come yet
    while broker.pid is None:  # noqa: ASYNC110
        await asyncio.sleep(0.001)
    pid = broker.pid
    starting.cancel()
    with pytest.raises(asyncio.CancelledError):
        await starting
    assert broker.pid is None
    assert _pid_gone(pid)
