"""amqtt plugins of the embedded broker, loaded by amqtt in the broker child only, by name.

amqtt is an optional dependency (the ``sim`` extra): the classes are built on first access
(PEP 562's module ``__getattr__``), so the module itself imports on a lean install.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

from companion.adapters.broker_auth import client_id_allowed


@functools.cache
def _tracker_client_ids() -> type:
    from amqtt.plugins.base import BaseAuthPlugin

    class TrackerClientIds(BaseAuthPlugin):  # type: ignore[misc]  # amqtt ships no type hints
        """Refuses a session whose client id is a tracker's but whose user is not that one."""

        @dataclass
        class Config:
            """No options."""

        async def authenticate(self, *, session: Any) -> bool | None:
            """See ``broker_auth.client_id_allowed``."""
            return client_id_allowed(session.username, session.client_id)

    return TrackerClientIds


def __getattr__(name: str) -> Any:
    if name == "TrackerClientIds":
        return _tracker_client_ids()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
