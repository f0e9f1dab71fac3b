"""``TaskSupervisor``: one TaskGroup for an adapter's background tasks, where a crash is loud.

Every adapter with background tasks uses it: the MAVLink link (heartbeat, watchdog, setpoint
stream), the MQTT bus (its session loop) and the append-only log files (their flush loop).

asyncio's TaskGroup already cancels the task that entered it when a child fails. The supervisor
adds what an adapter needs on top: the child's name in the error, a callback so the adapter can
wake everyone waiting on it at once, and a close that cancels the endless loops rather than
waiting for them to end by themselves.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable, Coroutine
from typing import Any, Generic, TypeVar

from companion.adapters.tasks import cancel_and_wait

log = logging.getLogger(__name__)

E = TypeVar("E", bound=Exception)


class TaskSupervisor(Generic[E]):
    """The background tasks of one adapter, opened and closed with it.

    Args:
        label: prefixes the task names, e.g. ``"mav2"``.
        make_error: builds the adapter's error from a task's name and what it died of.
        on_failure: called once, with that error, as soon as the first task crashes.

    Attributes:
        failure: the first crash's error, None while all is well (reset by ``open``).
    """

    def __init__(
        self,
        label: str,
        make_error: Callable[[str, Exception], E],
        on_failure: Callable[[E], None],
    ) -> None:
        self.label = label
        self._make_error = make_error
        self._on_failure = on_failure
        self._group: asyncio.TaskGroup | None = None
        self._tasks: set[asyncio.Task[None]] = set()
        self.failure: E | None = None

    @property
    def running(self) -> bool:
        """Whether ``open`` was called and ``aclose`` not yet."""
        return self._group is not None

    async def open(self) -> None:
        """Start supervising; a crash from now on cancels the task calling this.

        Raises:
            RuntimeError: already open.
        """
        if self._group is not None:
            raise RuntimeError("TaskSupervisor is already open")
        self.failure = None
        group = asyncio.TaskGroup()
        await group.__aenter__()
        self._group = group

    def start(self, name: str, coro: Coroutine[Any, Any, None]) -> asyncio.Task[None]:
        """Run ``coro`` until ``aclose`` (or until it is cancelled or ends).

        Raises:
            RuntimeError: not open (``coro`` is closed, never left un-awaited).
        """
        if self._group is None:
            coro.close()
            raise RuntimeError(f"{self.label}: not open")
        task = self._group.create_task(self._guard(name, coro), name=f"{self.label} {name}")
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)
        # a task cancelled before its first step never started ``coro``: close it quietly
        task.add_done_callback(lambda _task: coro.close())
        return task

    async def _guard(self, name: str, coro: Coroutine[Any, Any, None]) -> None:
        try:
            await coro
        except Exception as exc:
            error = self._make_error(name, exc)
            if self.failure is None:
                log.error("%s: %s", self.label, error)
                self.failure = error
                self._on_failure(error)
            # the TaskGroup now cancels the task that opened it, and the other tasks
            raise error from exc

    async def aclose(self) -> None:
        """Cancel every task and wait for them.

        Must run in the task that called ``open``: the TaskGroup's cancellation of that task is
        taken back here and replaced by the failure.

        Raises:
            E: the first crash's error, if a task crashed.
        """
        group, self._group = self._group, None
        if group is None:
            return
        me = asyncio.current_task()
        calm = self.failure is None and (me is None or me.cancelling() == 0)
        for task in list(self._tasks):
            if calm:
                # a cancel swallowed by 3.11's wait_for (aiomqtt's publish) is repeated
                await cancel_and_wait(task)
            else:
                # we are being cancelled (by a crash or by our caller): waiting here would
                # only re-raise that; the TaskGroup below waits for the children
                task.cancel()
        try:
            # the caller's own exception goes on by itself; only task errors come here
            await group.__aexit__(None, None, None)
        except BaseExceptionGroup:
            if self.failure is None:
                raise
        if self.failure is not None:
            raise self.failure
