"""amqtt plugins of the embedded broker (loaded by amqtt in the broker child only, by name)."""

from __future__ import annotations

from dataclasses import dataclass

from amqtt.plugins.base import BaseAuthPlugin
from amqtt.session import Session

from companion.adapters.broker_auth import client_id_allowed


class TrackerClientIds(BaseAuthPlugin):  # type: ignore[misc]  # amqtt ships no type hints
    """Refuses a session whose client id is a tracker's but whose user is not that tracker."""

    @dataclass
    class Config:
        """No options."""

    async def authenticate(self, *, session: Session) -> bool | None:
        """See ``broker_auth.client_id_allowed``."""
        return client_id_allowed(session.username, session.client_id)
