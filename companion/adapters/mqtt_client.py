"""aiomqtt's client with its socket callbacks made safe against a socket closed under them.

paho calls ``on_socket_open`` and ``on_socket_register_write`` from the executor thread that
connects, and aiomqtt hands them to the event loop with ``call_soon_threadsafe``: the loop adds
the reader or writer a moment later. When the broker drops the connection in that moment (a
broker restarting, a session refused), paho has already closed the socket, and the loop adds a
writer on a closed descriptor: ``OSError: [Errno 9] Bad file descriptor`` in asyncio's
exception handler, a traceback in the log, and a reconnect delayed by the failed session. Worse,
the descriptor's number may already belong to the next session's socket, which would then get
a writer that writes for a dead client.

``GuardedClient`` adds the reader or writer on the loop only if the socket is still the paho
client's live socket; otherwise the session that owned it is over and there is nothing to
watch.
"""

from __future__ import annotations

import asyncio
from typing import Any

import aiomqtt
import paho.mqtt.client as paho_mqtt

#: What paho hands to the socket callbacks (a plain socket here: no websockets, no TLS wrapper
#: without ``fileno``).
PahoSocket = Any


class GuardedClient(aiomqtt.Client):
    """``aiomqtt.Client`` whose loop-side socket registrations check the socket is still live."""

    def _on_socket_open(self, client: paho_mqtt.Client, userdata: Any, sock: PahoSocket) -> None:
        fileno = sock.fileno()

        def read() -> None:
            try:
                while True:
                    client.loop_read()
                    # an SSL socket may hold decoded bytes loop_read did not consume
                    pending = getattr(client.socket(), "pending", None)
                    if pending is not None and pending() > 0:
                        continue
                    break
            except Exception as exc:  # a broken connection: this session is over
                if not self._disconnected.done():
                    self._disconnected.set_exception(exc)

        def register() -> None:
            if _is_live(client, sock, fileno):
                self._loop.add_reader(fileno, read)
                self._misc_task = self._loop.create_task(self._misc_loop())

        self._loop.call_soon_threadsafe(register)

    def _on_socket_register_write(
        self,
        client: paho_mqtt.Client,
        userdata: Any,
        sock: PahoSocket,
    ) -> None:
        fileno = sock.fileno()

        def write() -> None:
            try:
                client.loop_write()
            except Exception as exc:  # a broken connection: this session is over
                if not self._disconnected.done():
                    self._disconnected.set_exception(exc)

        def register() -> None:
            if _is_live(client, sock, fileno):
                self._loop.add_writer(fileno, write)

        self._loop.call_soon_threadsafe(register)

    def _on_socket_unregister_write(
        self,
        client: paho_mqtt.Client,
        userdata: Any,
        sock: PahoSocket,
    ) -> None:
        fileno = sock.fileno()
        if fileno < 0:
            return
        if _on_loop_thread(self._loop):
            self._loop.remove_writer(fileno)
        else:
            self._loop.call_soon_threadsafe(self._loop.remove_writer, fileno)


def _is_live(client: paho_mqtt.Client, sock: PahoSocket, fileno: int) -> bool:
    """Whether ``sock`` is still the client's open socket, with the number it had."""
    live = client.socket()
    return fileno >= 0 and live is not None and live is sock and live.fileno() == fileno


def _on_loop_thread(loop: asyncio.AbstractEventLoop) -> bool:
    try:
        return asyncio.get_running_loop() is loop
    except RuntimeError:
        return False
