"""BackgroundTasks: an adapter's tasks in one TaskGroup; a crash is the owner's error at once."""

from __future__ import annotations

import asyncio
import time
from pathlib import Path

import pytest

from companion.adapters import log_file
from companion.adapters.background import BackgroundTasks
from companion.adapters.log_file import AppendOnlyFile
from companion.errors import BusError


async def _crash_after(delay_s: float) -> None:
    await asyncio.sleep(delay_s)
    raise RuntimeError("boom")


async def _own_a_crashing_task() -> None:
    async with BackgroundTasks("bus 2", BusError) as tasks:
        tasks.start(_crash_after(0.01), name="pump")
        await asyncio.sleep(30)  # the owner's own wait: cancelled by the crash


@pytest.mark.asyncio
async def test_a_crash_cancels_the_owner_at_once_and_raises_its_error() -> None:
    started = time.monotonic()
    with pytest.raises(BusError, match=r"^bus 2: pump crashed: RuntimeError: boom$") as caught:
        await _own_a_crashing_task()
    assert time.monotonic() - started < 5.0
    assert isinstance(caught.value.__cause__, RuntimeError)


@pytest.mark.asyncio
async def test_the_owners_own_error_is_not_wrapped_and_tasks_are_stopped() -> None:
    started: list[asyncio.Task[None]] = []

    async def fail_while_owning() -> None:
        async with BackgroundTasks("bus 2", BusError) as tasks:
            started.append(tasks.start(asyncio.sleep(30), name="sleeper"))
            raise KeyError("the owner's")

    with pytest.raises(KeyError, match="the owner's"):
        await fail_while_owning()
    assert started[0].cancelled()


@pytest.mark.asyncio
async def test_leaving_stops_running_tasks_and_a_closed_owner_starts_none() -> None:
    tasks = BackgroundTasks("log x", OSError)
    async with tasks:
        sleeper = tasks.start(asyncio.sleep(30), name="sleeper")
    assert sleeper.cancelled()
    late = asyncio.sleep(0)
    with pytest.raises(RuntimeError, match="not open"):
        tasks.start(late, name="late")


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
