"""TaskSupervisor: named crashes, one failure callback, and a close that ends endless loops."""

from __future__ import annotations

import asyncio

import pytest

from companion.adapters.supervisor import TaskSupervisor


class Crashed(Exception):
    def __init__(self, name: str, cause: BaseException) -> None:
        super().__init__(f"{name}: {cause}")
        self.name = name


async def _forever() -> None:
    await asyncio.Event().wait()


async def _crash() -> None:
    await asyncio.sleep(0)
    raise ValueError("boom")


@pytest.mark.asyncio
async def test_close_cancels_endless_tasks_and_reports_nothing() -> None:
    seen: list[Crashed] = []
    supervisor = TaskSupervisor("t", Crashed, seen.append)
    await supervisor.open()
    task = supervisor.start("loop", _forever())
    assert task.get_name() == "t loop"
    await supervisor.aclose()
    assert task.cancelled()
    assert (supervisor.failure, seen, supervisor.running) == (None, [], False)


@pytest.mark.asyncio
async def test_the_first_crash_is_named_reported_once_and_cancels_the_opener() -> None:
    seen: list[Crashed] = []
    supervisor = TaskSupervisor("t", Crashed, seen.append)

    async def opener() -> None:
        await supervisor.open()
        try:
            supervisor.start("loop", _forever())
            supervisor.start("first", _crash())
            supervisor.start("second", _crash())
            await asyncio.sleep(60)
        finally:
            await supervisor.aclose()

    with pytest.raises(Crashed):
        async with asyncio.timeout(5):
            await opener()  # cancelled by the crash; the cancellation becomes the failure
    assert supervisor.failure is not None
    assert supervisor.failure.name == "first"
    assert isinstance(supervisor.failure.__cause__, ValueError)
    assert seen == [supervisor.failure]


@pytest.mark.asyncio
async def test_start_before_open_closes_the_coroutine() -> None:
    supervisor = TaskSupervisor("t", Crashed, lambda _e: None)
    with pytest.raises(RuntimeError, match="not open"):
        supervisor.start("early", _forever())
    await supervisor.open()
    with pytest.raises(RuntimeError, match="already open"):
        await supervisor.open()
    await supervisor.aclose()
