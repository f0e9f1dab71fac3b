"""The fault injectors a reliability fleet is built with: a broker that keeps its retained
messages across a crash, a MAVLink relay that can cut a companion off its vehicle, and a rogue
client that replays what it hears on the broker.

Each owns its sockets or its child process and is closed by whoever made it: ``MosquittoChild``
is the fleet's broker (T6), a ``Relay`` sits between the mock and one companion (T3, and it
notes the vehicle's positions for T4), a ``Rogue`` is a client of the fleet's broker (T12).
"""

from __future__ import annotations

import contextlib
import selectors
import socket
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

import paho.mqtt.client as paho_mqtt
from paho.mqtt.enums import CallbackAPIVersion
from pymavlink.dialects.v20 import common as mavlink

from companion.processes import LOCALHOST, free_tcp_port, stop, wait_accepting


class MosquittoChild:
    """mosquitto on a fixed loopback port, anonymous, with persistence saved every second, so
    a ``kill`` (SIGKILL) and ``start`` bring back the retained messages of a second ago (T6)."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.port = free_tcp_port()
        self._proc: subprocess.Popen[bytes] | None = None

    @property
    def url(self) -> str:
        return f"mqtt://{LOCALHOST}:{self.port}"

    def start(self) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        config = self.folder / "mosquitto.conf"
        config.write_text(
            f"listener {self.port} {LOCALHOST}\nallow_anonymous true\nuser root\n"
            f"persistence true\npersistence_location {self.folder}/\nautosave_interval 1\n"
        )
        # the child keeps its own descriptor: ours is closed once it has started
        with (self.folder / "mosquitto.log").open("ab") as log:
            self._proc = subprocess.Popen(
                ["mosquitto", "-c", str(config)], stdout=subprocess.DEVNULL, stderr=log
            )
        wait_accepting(self.port, 10.0)

    def stop(self) -> None:
        proc, self._proc = self._proc, None
        if proc is not None:
            stop(proc)

    def kill(self) -> None:
        proc, self._proc = self._proc, None
        if proc is not None:
            with contextlib.suppress(ProcessLookupError):
                proc.kill()
            proc.wait()


class Relay:
    """A UDP relay between a mock vehicle and its companion that can drop both directions.

    The mock sends to ``listen_port`` (where the companion would listen); the relay forwards to
    ``companion_port`` and sends the companion's replies back to where the mock sent from.
    """

    def __init__(self, listen_port: int, companion_port: int) -> None:
        self.companion_port = companion_port
        self.cut = threading.Event()
        #: the vehicle's LOCAL_POSITION_NED as it passed: (wall time, time_boot_ms, north, east)
        self.positions: list[tuple[float, int, float, float]] = []
        self._parser = mavlink.MAVLink(None)
        self._parser.robust_parsing = True
        self._mock_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._mock_side.bind((LOCALHOST, listen_port))
        self._companion_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._companion_side.bind((LOCALHOST, 0))
        self._mock_addr: tuple[str, int] | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._pump, name="relay", daemon=True)
        self._thread.start()

    def _pump(self) -> None:
        sel = selectors.DefaultSelector()
        sel.register(self._mock_side, selectors.EVENT_READ)
        sel.register(self._companion_side, selectors.EVENT_READ)
        while not self._stop.is_set():
            for key, _ in sel.select(timeout=0.1):
                sock = key.fileobj
                assert isinstance(sock, socket.socket)
                try:
                    data, addr = sock.recvfrom(65535)
                except OSError:
                    continue
                if sock is self._mock_side:
                    self._mock_addr = addr
                    self._note(data)
                    if not self.cut.is_set():
                        self._companion_side.sendto(data, (LOCALHOST, self.companion_port))
                elif self._mock_addr is not None and not self.cut.is_set():
                    self._mock_side.sendto(data, self._mock_addr)
        sel.close()

    def _note(self, data: bytes) -> None:
        try:
            messages = self._parser.parse_buffer(data) or []
        except mavlink.MAVError:
            return
        for m in messages:
            if m.get_type() == "LOCAL_POSITION_NED":
                self.positions.append((time.time(), m.time_boot_ms, m.x, m.y))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._mock_side.close()
        self._companion_side.close()


class Rogue:
    """A client on the fleet's broker that sends every tracker message it hears again: once at
    once (a QoS 1 duplicate) and once ``delay_s`` later (a stale replay, an old seq, out of
    order with what came since) (T12). Each message is replayed once, never its own copies."""

    def __init__(self, url: str, topic_filter: str, delay_s: float) -> None:
        host, port = url.removeprefix("mqtt://").rsplit(":", 1)
        self.delay_s = delay_s
        self.injected = 0
        self._seen: set[bytes] = set()
        self._due: list[tuple[float, str, bytes]] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._active = threading.Event()
        self._client = paho_mqtt.Client(CallbackAPIVersion.VERSION2)
        self._client.on_message = self._on_message
        self._client.on_connect = lambda c, *_: c.subscribe(topic_filter, qos=1)
        self._client.connect(host, int(port))
        self._client.loop_start()
        self._thread = threading.Thread(target=self._replay, name="rogue", daemon=True)
        self._thread.start()

    def start_injecting(self) -> None:
        self._active.set()

    def _on_message(self, client: Any, _userdata: Any, message: Any) -> None:
        payload = bytes(message.payload)
        if not self._active.is_set() or message.retain or payload in self._seen:
            return
        self._seen.add(payload)
        client.publish(message.topic, payload, qos=1)
        with self._lock:
            self.injected += 2
            self._due.append((time.time() + self.delay_s, message.topic, payload))

    def _replay(self) -> None:
        while not self._stop.is_set():
            now = time.time()
            with self._lock:
                ready = [d for d in self._due if d[0] <= now]
                self._due = [d for d in self._due if d[0] > now]
            for _, topic, payload in ready:
                self._client.publish(topic, payload, qos=1)
            time.sleep(0.02)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._client.loop_stop()
        self._client.disconnect()
