"""The MQTT client's socket registrations and the reconnect back-off, in process (no broker).

The race: paho asks for a writer from its connecting thread, aiomqtt adds it on the loop a
moment later, and a broker dropping the connection meanwhile closes the socket first (a broker
restart, T5 in docs/architecture.md): asyncio then logged ``OSError: [Errno 9] Bad file
descriptor`` from its exception handler.
"""

from __future__ import annotations

import asyncio
import random
import socket
import threading
from typing import Any

import aiomqtt
import pytest

from companion.adapters.mqtt_bus import BACKOFF_MAX_S, Backoff
from companion.adapters.mqtt_client import GuardedClient
from companion.errors import ConfigError

Registration = str  # "_on_socket_open" or "_on_socket_register_write"


async def _register_from_a_thread_then_close(
    client: aiomqtt.Client, callback: Registration, *, close: bool
) -> tuple[list[dict[str, Any]], bool]:
    """Call ``callback`` from another thread as paho does, close the socket before the loop
    runs what it scheduled (if ``close``); the loop's exception-handler calls and whether the
    loop watches the descriptor afterwards."""
    loop = asyncio.get_running_loop()
    errors: list[dict[str, Any]] = []
    loop.set_exception_handler(lambda _loop, context: errors.append(context))
    ours, theirs = socket.socketpair()
    paho = client._client
    paho._sock = ours  # the session's live socket, as paho holds it after connecting
    fileno = ours.fileno()
    thread = threading.Thread(target=getattr(client, callback), args=(paho, None, ours))
    thread.start()
    thread.join()
    if close:
        paho._sock = None  # what paho's _sock_close does before closing
        ours.close()
    for _ in range(3):
        await asyncio.sleep(0)
    selector = loop._selector  # type: ignore[attr-defined]
    watched = fileno in selector.get_map() and not close
    for fd in list(selector.get_map()):
        if fd == fileno:
            loop.remove_reader(fd)
            loop.remove_writer(fd)
    misc = client._misc_task
    if misc is not None:
        misc.cancel()
    if not close:
        ours.close()
    theirs.close()
    return errors, watched


@pytest.mark.parametrize(
    "callback",
    [
        pytest.param("_on_socket_register_write", id="writer"),
        pytest.param("_on_socket_open", id="reader"),
    ],
)
@pytest.mark.asyncio
async def test_a_socket_closed_before_the_loop_registers_it_is_left_alone(
    callback: Registration,
) -> None:
    client = GuardedClient("127.0.0.1", 1)
    errors, _ = await _register_from_a_thread_then_close(client, callback, close=True)
    assert errors == []


@pytest.mark.asyncio
async def test_stock_aiomqtt_logs_the_bad_descriptor() -> None:
    """The race the guard is for, shown on the stock client (if aiomqtt fixes it, this fails
    and the guard can go)."""
    client = aiomqtt.Client("127.0.0.1", 1)
    errors, _ = await _register_from_a_thread_then_close(
        client, "_on_socket_register_write", close=True
    )
    assert [type(e.get("exception")) for e in errors] == [OSError]


@pytest.mark.parametrize(
    "callback",
    [
        pytest.param("_on_socket_register_write", id="writer"),
        pytest.param("_on_socket_open", id="reader"),
    ],
)
@pytest.mark.asyncio
async def test_a_live_socket_is_still_watched(callback: Registration) -> None:
    client = GuardedClient("127.0.0.1", 1)
    errors, watched = await _register_from_a_thread_then_close(client, callback, close=False)
    assert errors == []
    assert watched


@pytest.mark.parametrize("seed", [pytest.param(s, id=f"seed{s}") for s in range(5)])
def test_the_reconnect_delay_never_exceeds_the_cap_however_long_the_outage(seed: int) -> None:
    backoff = Backoff(0.1, BACKOFF_MAX_S, random.Random(seed))
    delays = [backoff.next_delay_s() for _ in range(40)]  # a 30 s outage is ~35 attempts
    assert max(delays) <= 1.0
    assert min(delays) >= 0.05
    assert delays[-1] >= 0.5  # doubled up to the cap, jittered in its upper half


def test_a_served_session_restarts_the_back_off_from_its_first_delay() -> None:
    backoff = Backoff(0.1, 1.0, random.Random(1))
    for _ in range(10):
        backoff.next_delay_s()
    backoff.reset()
    assert backoff.next_delay_s() <= 0.1


def test_two_fleets_losing_the_broker_together_do_not_retry_in_lockstep() -> None:
    a = Backoff(0.1, 1.0, random.Random(1))
    b = Backoff(0.1, 1.0, random.Random(2))
    assert [a.next_delay_s() for _ in range(5)] != [b.next_delay_s() for _ in range(5)]


def test_the_bus_default_cap_lets_everyone_hear_the_broker_within_two_seconds() -> None:
    assert BACKOFF_MAX_S <= 1.0


@pytest.mark.parametrize(
    ("initial_s", "max_s"),
    [pytest.param(0.0, 1.0, id="zero-first"), pytest.param(2.0, 1.0, id="first-over-cap")],
)
def test_a_back_off_that_cannot_work_is_refused(initial_s: float, max_s: float) -> None:
    with pytest.raises(ConfigError):
        Backoff(initial_s, max_s)
