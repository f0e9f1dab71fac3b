"""The background tasks an adapter owns while it is open, in one TaskGroup.

An adapter (the peer bus, a log file) enters a ``BackgroundTasks`` in its ``__aenter__`` and
leaves it in its ``__aexit__``, in its user's task. A task that crashes cancels that user at once
(TaskGroup semantics), and leaving raises the adapter's own error naming the task and the cause,
instead of an ``ExceptionGroup`` or a silent "exception was never retrieved" at shutdown.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable, Coroutine
from types import TracebackType
from typing import Any, Self

from companion.adapters.tasks import cancel_and_wait


class BackgroundTasks:
    """An async context manager holding a TaskGroup for one adapter's tasks.

    Args:
        owner: who owns the tasks, for the error message (``"bus 2"``).
        error: builds the exception raised when a task crashed, from a one-line description.
    """

    def __init__(self, owner: str, error: Callable[[str], Exception]) -> None:
        self.owner = owner
        self._error = error
        self._group: asyncio.TaskGroup | None = None
        self._tasks: list[asyncio.Task[None]] = []

    def start(self, coro: Coroutine[Any, Any, None], name: str) -> asyncio.Task[None]:
        """Run ``coro`` as one of the owner's tasks until it ends or the owner closes.

        Raises:
            RuntimeError: the owner is not open.
        """
        if self._group is None:
            coro.close()
            raise RuntimeError(f"{self.owner} is not open")
        task = self._group.create_task(coro, name=name)
        self._tasks.append(task)
        return task

    async def __aenter__(self) -> Self:
        if self._group is not None:
            raise RuntimeError(f"{self.owner}: background tasks already running")
        group = asyncio.TaskGroup()
        await group.__aenter__()
        self._group = group
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        """Stop every task, then raise the owner's error if one of them had crashed.

        The owner's own exception (the body of its ``async with``) is not wrapped: the group is
        always left as if its body had ended normally, once every task is done.
        """
        group, self._group = self._group, None
        tasks, self._tasks = self._tasks, []
        if group is None:
            return
        try:
            for task in tasks:
                await cancel_and_wait(task)
        finally:
            crashed = [t for t in tasks if t.done() and not t.cancelled() and t.exception()]
            try:
                await group.__aexit__(None, None, None)
            except BaseExceptionGroup:
                if not crashed:
                    raise
                task = crashed[0]
                cause = task.exception()
                raise self._error(
                    f"{self.owner}: {task.get_name()} crashed: {type(cause).__name__}: {cause}"
                ) from cause
