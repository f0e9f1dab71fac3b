"""Child processes: their start lines, and stopping them by the pid we started (SIGTERM, then
SIGKILL after a grace period).
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import selectors
import signal
import subprocess
import time
from collections.abc import Iterable
from typing import IO, Any

#: How long a child has after SIGTERM before it gets SIGKILL.
STOP_GRACE_S = 5.0


#: The first line ``sitl-mock serve`` prints, once its vehicle sockets are bound.
SERVE_READY_PREFIX = "sitl-mock serve"


class ChildFailed(RuntimeError):
    """A child process exited, or never printed its start line, before it was ready."""


def last_line(text: str | bytes) -> str:
    """The last non-empty line of a child's output (what explains why it died)."""
    if isinstance(text, bytes):
        text = text.decode("utf-8", "replace")
    lines = text.strip().splitlines()
    return lines[-1] if lines else "no output"


def read_ready_line(
    proc: subprocess.Popen[Any],
    prefix: str,
    timeout_s: float,
    *,
    name: str,
    stderr_file: IO[bytes] | None = None,
) -> str:
    """Wait for the child's first stdout line and check it starts with ``prefix``.

    The line is read byte by byte from the pipe, so nothing after it is consumed. On failure the
    child is stopped and the message (``name`` did not start: …) quotes the last line of its
    stderr (a pipe, or ``stderr_file``).

    Returns:
        The start line, without its newline.

    Raises:
        ChildFailed: the child exited, printed something else, or nothing within ``timeout_s``.
    """
    if proc.stdout is None:
        raise ValueError("the child's stdout must be a pipe")
    fd = proc.stdout.fileno()
    line = bytearray()
    deadline = time.monotonic() + timeout_s
    with selectors.DefaultSelector() as selector:
        selector.register(fd, selectors.EVENT_READ)
        while not line.endswith(b"\n"):
            remaining = deadline - time.monotonic()
            if remaining <= 0 or not selector.select(remaining):
                break
            byte = os.read(fd, 1)
            if not byte:
                break  # the child closed stdout: it exited
            line += byte
    text = line.decode("utf-8", "replace").rstrip("\r\n")
    if line.endswith(b"\n") and text.startswith(prefix):
        return text
    stop(proc)
    errors: str | bytes = ""
    if stderr_file is not None:
        stderr_file.seek(0)
        errors = stderr_file.read()
    elif proc.stderr is not None:
        errors = proc.stderr.read()
    raise ChildFailed(f"{name} did not start: {_why(errors, text)}")


async def read_ready_line_async(
    proc: asyncio.subprocess.Process, prefix: str, timeout_s: float, *, name: str
) -> str:
    """:func:`read_ready_line` for an asyncio child (``name`` names it in the error)."""
    if proc.stdout is None:
        raise ValueError("the child's stdout must be a pipe")
    try:
        async with asyncio.timeout(timeout_s):
            line = await proc.stdout.readline()
    except TimeoutError:
        line = b""
    text = line.decode("utf-8", "replace").rstrip("\r\n")
    if line.endswith(b"\n") and text.startswith(prefix):
        return text
    await stop_async(proc)
    errors = b""
    if proc.stderr is not None:
        with contextlib.suppress(TimeoutError):
            async with asyncio.timeout(2.0):
                errors = await proc.stderr.read()
    raise ChildFailed(f"{name} did not start: {_why(errors, text)}")


def _why(errors: str | bytes, first_line: str) -> str:
    """The last line of the child's stderr, else what it printed instead of its start line."""
    if errors.strip():
        return last_line(errors)
    return first_line or "no start line"


def stop(proc: subprocess.Popen[Any], grace_s: float = STOP_GRACE_S) -> int:
    """SIGTERM the child, SIGKILL it after ``grace_s``; idempotent. Returns its exit code."""
    if proc.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(grace_s)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                proc.kill()
            proc.wait()
    return proc.returncode


async def stop_async(proc: asyncio.subprocess.Process, grace_s: float = STOP_GRACE_S) -> int:
    """:func:`stop` for an asyncio child."""
    if proc.returncode is None:
        with contextlib.suppress(ProcessLookupError):
            proc.terminate()
        try:
            async with asyncio.timeout(grace_s):
                await proc.wait()
        except TimeoutError:
            with contextlib.suppress(ProcessLookupError):
                proc.kill()
            await proc.wait()
    assert proc.returncode is not None
    return proc.returncode


def kill_pids(pids: Iterable[int]) -> None:
    """SIGKILL every pid at once, skipping those already gone (the last resort at exit)."""
    for pid in pids:
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)
