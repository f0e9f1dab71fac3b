"""An in-process peer bus: a ``MemoryHub`` stands in for the broker, ``MemoryBus`` for a client.

Same schemas, signatures, filters, per-kind queues and traffic log as ``MqttBus``, no network and
no background task: a publish is delivered to every attached bus before it returns. Used by the
unit tests of the layers above and by the in-process flight tests. ``MemoryHub.deliver`` is also
how a test injects forged or flooding traffic, as any client of a broker could.
"""

from __future__ import annotations

from types import TracebackType
from typing import Any, Self

from companion.adapters.peer_bus import PeerBusBase
from companion.protocol.peer_wire import UavStatusMsg


class MemoryHub:
    """An in-process stand-in for a broker: delivery to every bus, retained messages, wills.

    Attributes:
        retained: the last retained payload per topic.
    """

    def __init__(self) -> None:
        self._buses: list[MemoryBus] = []
        self.retained: dict[str, bytes] = {}

    def attach(self, bus: MemoryBus) -> None:
        """Connect a bus; like amqtt, it is handed every retained message (it filters by topic)."""
        self._buses.append(bus)
        for topic, payload in sorted(self.retained.items()):
            bus.receive(topic, payload, retain=True)

    def detach(self, bus: MemoryBus) -> None:
        """Disconnect a bus (no will: see ``MemoryBus.kill`` for that)."""
        if bus in self._buses:
            self._buses.remove(bus)

    def deliver(self, topic: str, payload: bytes, retain: bool) -> None:
        """Publish to every attached bus (the sender too, as a broker echoes subscriptions)."""
        if retain:
            self.retained[topic] = payload
        for bus in list(self._buses):
            bus.receive(topic, payload)


class MemoryBus(PeerBusBase):
    """A ``PeerBus`` over a ``MemoryHub``.

    Args:
        hub: the shared hub.
        mission: mission name.
        sysid: our sysid.
        **kwargs: see ``PeerBusBase`` (``private_key``/``roster`` or ``insecure=True``).
    """

    def __init__(self, hub: MemoryHub, mission: str, sysid: int, **kwargs: Any) -> None:
        super().__init__(mission, sysid, **kwargs)
        self.hub = hub
        self._will: bytes | None = None
        self._open = False

    async def __aenter__(self) -> Self:
        if self._open:
            raise RuntimeError("MemoryBus is not re-entrant")
        await self._begin()
        self._open = True
        self.hub.attach(self)
        await self.publish_status("online")
        will = UavStatusMsg(**self._stamp(), status="offline", reason="lost")
        self._will = self._wire(self.topics.status(self.sysid), will)
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self._open:
            await self.publish_status("offline", "shutdown")
        self._close()
        await self._end()

    def kill(self) -> None:
        """Vanish abruptly: the hub publishes our will, as a broker would."""
        if self._open and self._will is not None:
            self._close()
            self.hub.deliver(self.topics.status(self.sysid), self._will, retain=True)

    def _close(self) -> None:
        self._open = False
        self.hub.detach(self)

    async def _transmit(self, topic: str, payload: bytes, qos: int, retain: bool) -> bool:
        if not self._open:
            self.send_drops["not_connected"] += 1
            return False
        self.hub.deliver(topic, payload, retain)
        return True
