"""Append-only log files: a flush loop that fails ends its user at once, with the file named."""

from __future__ import annotations

import asyncio
import threading
import time
from pathlib import Path
from typing import BinaryIO

import pytest

from companion.adapters import log_file
from companion.adapters.log_file import AppendOnlyFile


@pytest.mark.asyncio
async def test_a_log_file_that_cannot_be_written_fails_its_user_at_once(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def disk_full(file: object, data: bytes) -> None:
        raise OSError(28, "No space left on device")

    async def log_and_wait() -> None:
        async with AppendOnlyFile(tmp_path / "x.log", flush_period_s=0.01) as log:
            log.write(b"line\n")
            await asyncio.sleep(30)

    monkeypatch.setattr(log_file, "_write_all", disk_full)
    started = time.monotonic()
    with pytest.raises(OSError, match=r"flush x\.log crashed: OSError: .*No space left"):
        await log_and_wait()
    assert time.monotonic() - started < 5.0


@pytest.mark.asyncio
async def test_the_users_own_error_is_not_wrapped_and_the_file_is_closed(tmp_path: Path) -> None:
    path = tmp_path / "y.log"

    async def write_and_fail() -> None:
        async with AppendOnlyFile(path, flush_period_s=0.01) as log:
            log.write(b"kept\n")
            raise KeyError("the user's")

    with pytest.raises(KeyError, match="the user's"):
        await write_and_fail()
    assert path.read_bytes() == b"kept\n"


@pytest.mark.asyncio
async def test_leaving_during_a_flush_waits_for_the_write_and_loses_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # a loaded machine: the flush task is cancelled while its thread is still writing
    in_write = threading.Event()
    release = threading.Event()
    real_write = log_file._write_all

    def slow_write(file: BinaryIO, data: bytes) -> None:
        if not in_write.is_set():  # only the first write is slow
            in_write.set()
            release.wait(timeout=10)
        real_write(file, data)

    monkeypatch.setattr(log_file, "_write_all", slow_write)
    path = tmp_path / "z.log"
    async with AppendOnlyFile(path, flush_period_s=0.01) as log:
        log.write(b"first\n")
        await asyncio.to_thread(in_write.wait, 10)
        log.write(b"second\n")
        # the thread finishes only after the exit began cancelling the flush task
        asyncio.get_running_loop().call_later(0.05, release.set)
    assert path.read_bytes() == b"first\nsecond\n"
