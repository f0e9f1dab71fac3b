"""Stopping the adapters' background tasks reliably.

On Python 3.11, ``asyncio.wait_for`` can swallow a cancellation that arrives just as its inner
future completes (CPython gh-86296, fixed in 3.12); aiomqtt awaits every QoS 1 PUBACK through
it. A single ``task.cancel()`` can therefore be lost and a context manager would wait forever on
a task that carries on. ``cancel_and_wait`` repeats the cancel until the task is really done.
"""

from __future__ import annotations

import asyncio


async def cancel_and_wait(task: asyncio.Task[None], retry_s: float = 0.5) -> None:
    """Cancel ``task`` and wait for it to finish, re-cancelling if a cancel gets swallowed.

    Our own caller's cancellation is not absorbed: ``asyncio.wait`` propagates it.
    """
    while not task.done():
        task.cancel()
        await asyncio.wait({task}, timeout=retry_s)
