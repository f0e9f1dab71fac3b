"""MqttBus against real local brokers: the embedded amqtt child, and mosquitto when installed."""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import random
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import aiomqtt
import pytest
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from companion.adapters.broker import EmbeddedBroker
from companion.adapters.bus_api import InboundMessage
from companion.adapters.fleet_keys import generate_fleet_keys, load_private_key, load_roster
from companion.adapters.mqtt_bus import MqttBus
from companion.core.geometry import LocalNED
from companion.core.vtbt import VtAssignment
from companion.errors import BusError
from companion.protocol.peer_auth import Roster, sign
from companion.protocol.peer_wire import (
    EventMsg,
    ObstaclesMsg,
    TargetMsg,
    UavStateMsg,
    UavStatusMsg,
    VtAssignmentMsg,
    encode,
)
from companion.protocol.topics import TopicKind
from companion.protocol.vehicle_state import VelocityNED
from sitl_mock.hostile import malformed_payloads
from tests.adapters.conftest import LocalBroker, MosquittoBroker, shipped_fleet_config

pytestmark = pytest.mark.integration

MISSION = "bus_test"
KEYS = {sysid: Ed25519PrivateKey.generate() for sysid in range(2, 9)}
ROSTER = Roster.of_private(KEYS)


def signed_bus(url: str, sysid: int, **kwargs: Any) -> MqttBus:
    """A bus that signs with ``sysid``'s key and checks everything against the test fleet."""
    return MqttBus(url, MISSION, sysid, private_key=KEYS[sysid], roster=ROSTER, **kwargs)


async def _next_matching(
    bus: MqttBus, predicate: Callable[[InboundMessage], bool], timeout_s: float = 5.0
) -> InboundMessage:
    async with asyncio.timeout(timeout_s):
        async for inbound in bus.messages():
            if predicate(inbound):
                return inbound
    raise AssertionError("unreachable")


def _is(kind: TopicKind, sysid: int) -> Callable[[InboundMessage], bool]:
    return lambda m: m.kind is kind and m.message.sysid == sysid


@pytest.mark.asyncio
async def test_every_message_type_round_trips(broker: LocalBroker, tmp_path: Path) -> None:
    log_path = tmp_path / "mqtt3.jsonl"
    async with (
        signed_bus(broker.url, 2) as a,
        signed_bus(broker.url, 3, log_path=log_path) as b,
    ):
        await a.wait_connected()
        await b.wait_connected()
        status = await _next_matching(b, _is(TopicKind.STATUS, 2))
        assert isinstance(status.message, UavStatusMsg)
        assert status.message.status == "online"

        await a.publish_state(
            position_ned=LocalNED(10.0, 20.0, -20.0),
            position_cells=(4.0, 2.0),
            velocity_ned=VelocityNED(1.0, 0.5, 0.0),
            role="main",
            planner="iara",
            status="tracking",
        )
        got = (await _next_matching(b, _is(TopicKind.STATE, 2))).message
        assert isinstance(got, UavStateMsg)
        assert got.cell == (4, 2)
        assert got.position_ned.east_m == 20.0
        assert got.planner == "iara"

        await a.publish_target(
            cell=(9, 3),
            position_ned=LocalNED(17.5, 47.5, -20.0),
            velocity_ned=None,
            source_sysid=2,
            age_s=0.2,
        )
        got = (await _next_matching(b, _is(TopicKind.TARGET, 2))).message
        assert isinstance(got, TargetMsg)
        assert (got.cell, got.velocity_ned, got.age_s) == ((9, 3), None, 0.2)

        sent = VtAssignment(term=4, main=2, targets={2: (9, 3), 3: (10, 6), 4: (10, 0)})
        await a.publish_assignment(sent)
        inbound = await _next_matching(b, _is(TopicKind.VT_ASSIGNMENT, 2))
        assert isinstance(inbound.message, VtAssignmentMsg)
        assert inbound.assignment == sent

        await a.publish_obstacles([(5, 5), (5, 6), (5, 5)])
        got = (await _next_matching(b, _is(TopicKind.OBSTACLES, 2))).message
        assert isinstance(got, ObstaclesMsg)
        assert got.cells == [(5, 5), (5, 6)]

        await a.publish_event("caught", {"by": 2, "step": 41})
        got = (await _next_matching(b, _is(TopicKind.EVENT, 2))).message
        assert isinstance(got, EventMsg)
        assert (got.event, got.details) == ("caught", {"by": 2, "step": 41})
        assert b.drops["own"] >= 1  # b's own online status came back from the broker
    lines = [json.loads(line) for line in log_path.read_text().splitlines()]
    assert {line["dir"] for line in lines} == {"in", "out"}
    assert any(line["payload"].get("type") == "event" for line in lines if line["dir"] == "in")


@pytest.mark.asyncio
async def test_will_on_abrupt_death_and_retained_status(
    broker: LocalBroker, tmp_path: Path
) -> None:
    files = generate_fleet_keys(tmp_path / "keys", [3, 4, 5])
    roster = load_roster(files.roster)

    def watching(sysid: int) -> MqttBus:
        key = load_private_key(files.keys[sysid])
        return MqttBus(broker.url, MISSION, sysid, private_key=key, roster=roster)

    async with watching(3) as watcher:
        await watcher.wait_connected()
        child = await asyncio.create_subprocess_exec(
            sys.executable,
            "-m",
            "tests.adapters.will_client",
            broker.url,
            MISSION,
            "5",
            str(files.keys[5]),
            str(files.roster),
            stdout=asyncio.subprocess.PIPE,
        )
        try:
            assert child.stdout is not None
            async with asyncio.timeout(15):
                assert (await child.stdout.readline()).strip() == b"ready"
            online = await _next_matching(watcher, _is(TopicKind.STATUS, 5))
            assert online.message.status == "online"  # type: ignore[union-attr]
        finally:
            child.kill()  # SIGKILL: no clean DISCONNECT, so the broker must send the will
            await child.wait()
        offline = await _next_matching(watcher, _is(TopicKind.STATUS, 5))
        assert isinstance(offline.message, UavStatusMsg)
        assert (offline.message.status, offline.message.reason) == ("offline", "lost")
        assert watcher.drops["bad_signature"] == watcher.drops["missing_signature"] == 0
    # a late joiner learns the retained status: UAV 5 is offline (the will is signed too)
    async with watching(4) as late:
        await late.wait_connected()
        retained = await _next_matching(late, _is(TopicKind.STATUS, 5))
        assert retained.message.status == "offline"  # type: ignore[union-attr]


@pytest.mark.asyncio
async def test_clean_exit_publishes_offline(broker: LocalBroker) -> None:
    async with signed_bus(broker.url, 3) as watcher:
        await watcher.wait_connected()
        async with signed_bus(broker.url, 6) as leaver:
            await leaver.wait_connected()
            await _next_matching(watcher, _is(TopicKind.STATUS, 6))
        offline = await _next_matching(watcher, _is(TopicKind.STATUS, 6))
        assert offline.message.status == "offline"  # type: ignore[union-attr]
        assert offline.message.reason == "shutdown"  # type: ignore[union-attr]


@pytest.mark.asyncio
async def test_reconnect_after_broker_restart_resubscribes(broker: LocalBroker) -> None:
    async with (
        signed_bus(broker.url, 2, backoff_max_s=0.5) as a,
        signed_bus(broker.url, 3, backoff_max_s=0.5) as b,
    ):
        await a.wait_connected()
        await b.wait_connected()
        await broker.stop()
        async with asyncio.timeout(5):
            # the bus offers wait_connected() but not its inverse; a test may poll
            while a.connected or b.connected:  # noqa: ASYNC110
                await asyncio.sleep(0.02)
        # QoS 1 while the broker is down is kept and sent (PUBACKed) after the reconnect.
        # Whether b sees it depends on which of a and b reconnects first (clean sessions), so
        # only the sender side is checked here.
        await a.publish_event("failsafe", {"why": "broker down"})
        await a.publish_state(
            position_ned=LocalNED(0, 0, -20),
            position_cells=(0.0, 0.0),
            velocity_ned=VelocityNED(0, 0, 0),
            role="main",
            planner="straight",
            status="tracking",
        )
        assert a.queued == 1
        assert a.send_drops["not_connected"] == 1  # QoS 0 is live data: dropped, not queued
        await broker.start()
        await a.wait_connected(10)
        await b.wait_connected(10)
        # >= because a loaded machine may see one more reset while the broker settles
        assert a.connects >= 2
        assert b.connects >= 2
        async with asyncio.timeout(5):
            while a.queued:  # noqa: ASYNC110
                await asyncio.sleep(0.02)

        # new traffic flows on the re-made subscriptions (subscribe precedes "connected");
        # resent until seen, in case either client is reset once more while the broker settles
        stop = asyncio.Event()

        async def keep_publishing() -> None:
            # stopped by an event, not cancel(): aiomqtt's QoS 1 publish can swallow a cancel
            # on Python 3.11 (see companion/adapters/tasks.py)
            while not stop.is_set():
                await a.publish_event("escaped")
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(stop.wait(), 0.5)

        async with asyncio.TaskGroup() as tg:
            tg.create_task(keep_publishing())
            try:
                got = await _next_matching(
                    b,
                    lambda m: m.kind is TopicKind.EVENT and m.message.event == "escaped",
                    10,  # type: ignore[union-attr]
                )
            finally:
                stop.set()
        assert got.message.sysid == 2


@pytest.mark.asyncio
async def test_duplicate_invalid_and_foreign_are_dropped_and_late_ones_aged(
    broker: LocalBroker,
) -> None:
    host, port = broker.url.removeprefix("mqtt://").split(":")
    async with aiomqtt.Client(host, int(port), protocol=aiomqtt.ProtocolVersion.V311) as raw:
        # retained junk on a topic only `raw` subscribes to: amqtt hands it to every new client
        await raw.subscribe("elsewhere/#", qos=1)
        await raw.publish("elsewhere/retained", b"junk", qos=1, retain=True)
        async with signed_bus(broker.url, 3) as b:
            await b.wait_connected()
            prefix = f"uavtrack/{MISSION}/"
            now = time.time()

            def event(seq: int, t: float, kind: str = "caught") -> bytes:
                return encode(EventMsg(sysid=7, epoch=100, seq=seq, t=t, event=kind))  # type: ignore[arg-type]

            def state(seq: int, t: float) -> bytes:
                return encode(
                    UavStateMsg(
                        sysid=7,
                        epoch=100,
                        seq=seq,
                        t=t,
                        position_ned={"north_m": 0, "east_m": 0, "down_m": -20},  # type: ignore[arg-type]
                        position_cells=(0.5, 0.5),
                        cell=(0, 0),
                        velocity_ned={"north_m_s": 0, "east_m_s": 0, "down_m_s": 0},  # type: ignore[arg-type]
                        role="helper",
                        planner="straight",
                        status="tracking",
                    )
                )

            def signed(sysid: int, leaf: str, payload: bytes) -> tuple[str, bytes]:
                topic = f"{prefix}uav/{sysid}/{leaf}"
                return topic, sign(KEYS[sysid], topic, payload)

            await raw.publish(*signed(7, "events", event(5, now)), qos=1)
            await raw.publish(*signed(7, "events", event(5, now)), qos=1)  # duplicate
            await raw.publish(*signed(7, "events", event(4, now)), qos=1)  # older
            await raw.publish(*signed(7, "state", state(6, now - 60.0)), qos=1)  # late
            await raw.publish(*signed(7, "state", state(7, now)), qos=1)
            await raw.publish(*signed(7, "events", b"{not json}"), qos=1)
            await raw.publish(*signed(8, "state", state(8, now)), qos=1)  # sysid mismatch
            await raw.publish(f"{prefix}uav/7/events", event(8, now), qos=1)  # unsigned
            await raw.publish(*signed(7, "events", event(9, now, "escaped")), qos=1)
            kept: list[InboundMessage] = []
            async with asyncio.timeout(5):
                async for inbound in b.messages():
                    if inbound.message.sysid == 7:
                        kept.append(inbound)
                    if inbound.kind is TopicKind.EVENT and inbound.message.seq == 9:
                        break
        await raw.publish("elsewhere/retained", b"", qos=1, retain=True)
    assert [(m.kind, m.message.seq) for m in kept] == [
        (TopicKind.EVENT, 5),
        (TopicKind.STATE, 6),
        (TopicKind.STATE, 7),
        (TopicKind.EVENT, 9),
    ]
    # the bus only measures how late a message is; the peer table judges it
    assert kept[1].age_s > 59.0
    assert kept[2].age_s < 5.0
    assert b.drops["duplicate"] == 2
    assert "stale" not in b.drops
    assert b.drops["invalid"] == 1
    assert b.drops["topic_sysid_mismatch"] == 1
    assert b.drops["missing_signature"] == 1
    assert all(m.topic.startswith(prefix) for m in kept)
    if isinstance(broker, EmbeddedBroker):
        assert b.drops["foreign_topic"] >= 1  # the amqtt retained-message bug, filtered out


@pytest.mark.asyncio
async def test_wait_connected_fails_without_broker() -> None:
    from companion.adapters.broker import free_port
    from companion.errors import BusError

    async with signed_bus(f"mqtt://127.0.0.1:{free_port()}", 2, backoff_max_s=0.2) as bus:
        with pytest.raises(BusError, match="no MQTT session"):
            await bus.wait_connected(0.5)
        # QoS 0 while disconnected is dropped and counted, never raises
        await bus.publish_event("aborted")
        assert bus.send_drops == {}
        assert bus.queued == 1


@pytest.mark.asyncio
async def test_a_crashed_session_loop_cancels_the_user_at_once_and_raises_bus_error(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from companion.adapters.broker import free_port

    bus = signed_bus(f"mqtt://127.0.0.1:{free_port()}", 2)

    def broken_client() -> aiomqtt.Client:
        raise RuntimeError("no client today")

    monkeypatch.setattr(bus, "_make_client", broken_client)
    started = time.monotonic()
    with pytest.raises(BusError, match=r"bus 2: session loop crashed: RuntimeError: no client"):
        async with bus:
            await asyncio.sleep(30)  # the user's own wait: cancelled by the crash
    assert time.monotonic() - started < 5.0
    assert [m async for m in bus.messages()] == []  # and the inbound stream has ended


@pytest.mark.asyncio
async def test_embedded_broker_lifecycle() -> None:
    broker = EmbeddedBroker()
    async with broker:
        pid = broker.pid
        assert pid is not None
        assert broker.url.startswith("mqtt://127.0.0.1:")
        port = broker.port
        await broker.restart()
        assert broker.port == port
        assert broker.pid != pid
    assert broker.pid is None


@pytest.mark.asyncio
async def test_embedded_broker_reports_a_taken_port() -> None:
    import socket

    from companion.errors import BusError

    with socket.socket() as squatter:
        squatter.bind(("127.0.0.1", 0))
        squatter.listen()
        port = squatter.getsockname()[1]
        broker = EmbeddedBroker(port)
        with pytest.raises(BusError, match="address already in use"):
            await broker.start()
        assert broker.pid is None


@pytest.fixture
def mosquitto_passwords(tmp_path: Path) -> Path:
    """A mosquitto password file with one user, uav2 / secret-2."""
    tool = shutil.which("mosquitto_passwd")
    if tool is None or shutil.which("mosquitto") is None:
        pytest.skip("mosquitto / mosquitto_passwd are not installed")
    passwords = tmp_path / "passwd"
    subprocess.run([tool, "-b", "-c", str(passwords), "uav2", "secret-2"], check=True)
    return passwords


@pytest.mark.asyncio
@pytest.mark.parametrize(
    ("username", "password", "admitted"),
    [
        pytest.param("uav2", "secret-2", True, id="right-credentials"),
        pytest.param("uav2", "guess", False, id="wrong-password"),
        pytest.param(None, None, False, id="anonymous"),
        pytest.param("intruder", "secret-2", False, id="unknown-user"),
    ],
)
async def test_a_password_protected_broker_admits_only_the_right_credentials(
    tmp_path: Path,
    mosquitto_passwords: Path,
    username: str | None,
    password: str | None,
    admitted: bool,
) -> None:
    """Reliability matrix T9 (first half, docs/architecture.md) on mosquitto: a refused CONNACK
    is a clear, immediate error (no retrying with credentials that cannot work), and the right
    ones get a session."""
    async with MosquittoBroker(tmp_path, password_file=mosquitto_passwords) as broker:
        bus = signed_bus(broker.url, 2, username=username, password=password)
        async with bus:
            if admitted:
                await bus.wait_connected(5.0)
                assert bus.connects == 1
            else:
                with pytest.raises(BusError, match=r"refused the session: .*Not authorized"):
                    await bus.wait_connected(30.0)
                assert bus.refused is not None
                assert bus.connects == 0


def _state_payload(sysid: int, seq: int, epoch: int = 100) -> bytes:
    return encode(
        UavStateMsg(
            sysid=sysid,
            epoch=epoch,
            seq=seq,
            t=time.time(),
            position_ned={"north_m": 0, "east_m": 0, "down_m": -20},  # type: ignore[arg-type]
            position_cells=(0.5, 0.5),
            cell=(0, 0),
            velocity_ned={"north_m_s": 0, "east_m_s": 0, "down_m_s": 0},  # type: ignore[arg-type]
            role="helper",
            planner="straight",
            status="tracking",
        )
    )


@pytest.fixture
def fleet_broker(tmp_path: Path) -> tuple[int, str]:
    """docs/mosquitto/'s config and ACL on a free port, users uav2..uav4 (password pw-<user>)."""
    port, config, _ = shipped_fleet_config(tmp_path, (2, 3, 4))
    return port, config


@pytest.mark.asyncio
async def test_the_shipped_fleet_broker_config_stops_spoofing_and_session_takeover(
    tmp_path: Path, fleet_broker: tuple[int, str]
) -> None:
    """Reliability matrix T9 (second half, docs/architecture.md) with docs/mosquitto/: uav2's
    credentials cannot publish as uav4, and cannot knock uav3 off the broker with uav3's
    client id."""
    port, config = fleet_broker
    async with MosquittoBroker(tmp_path, port=port, config_text=config) as broker:
        # unsigned on purpose: this shows what the ACL alone stops
        uav3 = MqttBus(broker.url, MISSION, 3, username="uav3", password="pw-uav3", insecure=True)
        async with uav3:
            await uav3.wait_connected(5.0)

            def client(user: str, identifier: str | None = None) -> aiomqtt.Client:
                return aiomqtt.Client(
                    "127.0.0.1", port, username=user, password=f"pw-{user}", identifier=identifier
                )

            prefix = f"uavtrack/{MISSION}/uav"
            async with client("uav2") as uav2, client("uav4") as uav4:
                # uav2 forges uav4's state (payload and topic agree, so only the ACL stops it)
                await uav2.publish(f"{prefix}/4/state", _state_payload(4, 1), qos=1)
                await uav2.publish(f"{prefix}/2/state", _state_payload(2, 1), qos=1)
                await uav4.publish(f"{prefix}/4/state", _state_payload(4, 2, epoch=200), qos=1)
                seen: list[tuple[int, int]] = []
                async with asyncio.timeout(5):
                    async for inbound in uav3.messages():
                        if inbound.kind is TopicKind.STATE:
                            seen.append((inbound.message.sysid, inbound.message.epoch))
                        if len(seen) == 2:
                            break
            assert sorted(seen) == [(2, 100), (4, 200)]  # the forgery (4, 100) never arrived
            # uav2 logs in with uav3's client id: the broker makes it "uav2" (its user name)
            identifier = uav3.client_id
            async with client("uav2", identifier=identifier):
                await asyncio.sleep(1.0)
                assert uav3.connected
            assert uav3.connects == 1


@pytest.mark.asyncio
async def test_malformed_payloads_are_counted_and_dropped_and_the_bus_lives_on(
    broker: LocalBroker, tmp_path: Path
) -> None:
    # 20 of each kind (1 MB ones included) through a real broker; the volume is the fuzz
    # benchmark's (tools/bench_fuzz.py), the decoder's cases are tests/protocol's
    payloads = malformed_payloads(random.Random(7), 240)
    host, port = broker.url.removeprefix("mqtt://").split(":")
    log = tmp_path / "mqtt.jsonl"
    async with (
        # unsigned: this exercises the decoder (a verifying bus drops them all unread)
        MqttBus(broker.url, MISSION, 3, log_path=log, insecure=True) as bus,
        aiomqtt.Client(host, int(port), protocol=aiomqtt.ProtocolVersion.V311) as raw,
    ):
        await bus.wait_connected()
        topic = f"uavtrack/{MISSION}/uav/7/state"
        for i, payload in enumerate(payloads):
            await raw.publish(topic, payload, qos=1)
            if i % 100 == 99:
                await asyncio.sleep(0)
        await raw.publish(topic, _state_payload(7, 2), qos=1)  # the marker: a good one
        got = await _next_matching(bus, _is(TopicKind.STATE, 7), timeout_s=60)
        assert got.message.seq == 2
        assert bus.drops["invalid"] == len(payloads)
    # and every one of them is in the traffic log, which stays one JSON object per line
    lines = [json.loads(line) for line in log.read_text().splitlines()]
    assert sum(1 for line in lines if line["drop"] == "invalid") == len(payloads)
    assert log.stat().st_size < 30 * (1 << 20)  # the 1 MB payloads are logged cut short


@pytest.mark.asyncio
async def test_the_shipped_acl_lets_a_tracker_write_only_its_own_subtree(
    tmp_path: Path, fleet_broker: tuple[int, str]
) -> None:
    """issue 8: the shared topics were writable by every tracker, so any fleet user could end
    every mission with one "caught" event. With docs/mosquitto/acl, uav2 cannot publish under
    uav4/ nor on any shared topic; a subscriber reading everything sees only uav2's own."""
    port, config = fleet_broker
    async with MosquittoBroker(tmp_path, port=port, config_text=config):

        def client(user: str) -> aiomqtt.Client:
            return aiomqtt.Client("127.0.0.1", port, username=user, password=f"pw-{user}")

        prefix = f"uavtrack/{MISSION}"
        forged = [
            f"{prefix}/uav/4/events",
            f"{prefix}/uav/4/vt",
            f"{prefix}/uav/4/obstacles",
            f"{prefix}/events",
            f"{prefix}/target",
            f"{prefix}/vt/assignment",
            f"{prefix}/map/obstacles",
            f"{prefix}/uav/2/events/extra",
            "elsewhere/events",
        ]
        marker = f"{prefix}/uav/2/events"
        async with client("uav3") as reader, client("uav2") as uav2:
            await reader.subscribe("#", qos=1)
            for topic in forged:
                await uav2.publish(topic, _state_payload(4, 1), qos=1)
            await uav2.publish(marker, _state_payload(2, 1), qos=1)
            seen: list[str] = []
            async with asyncio.timeout(5):
                async for message in reader.messages:
                    seen.append(str(message.topic))
                    if str(message.topic) == marker:
                        break
        assert seen == [marker]


def test_deliveries_aiomqtt_discards_are_counted_not_logged(
    caplog: pytest.LogCaptureFixture,
) -> None:
    bus = signed_bus("mqtt://127.0.0.1:1", 2)
    with caplog.at_level(logging.WARNING):
        for _ in range(1000):  # what aiomqtt says for each delivery its full queue discards
            bus._client_log.warning("Message queue is full. Discarding message.")
        bus._client_log.warning("There are %d pending publish calls.", 3)
    assert bus.drops["transport_queue_full"] == 1000
    assert [r.getMessage() for r in caplog.records] == ["There are 3 pending publish calls."]


@pytest.mark.asyncio
async def test_forged_events_on_a_real_broker_are_all_counted_and_end_nothing(
    broker: LocalBroker,
) -> None:
    """issue 8: one forged "caught by 99" ended every mission. Over a real broker, 2 000
    forgeries in a fleet member's subtree (no signature, another tracker's key, an outsider's)
    are each counted, and the genuine member is still heard."""
    host, port = broker.url.removeprefix("mqtt://").split(":")
    topic = f"uavtrack/{MISSION}/uav/4/events"
    outsider = Ed25519PrivateKey.generate()
    async with (
        signed_bus(broker.url, 3) as us,
        signed_bus(broker.url, 4) as genuine,
        aiomqtt.Client(host, int(port), protocol=aiomqtt.ProtocolVersion.V311) as raw,
    ):
        await us.wait_connected()
        await genuine.wait_connected()
        await _next_matching(us, _is(TopicKind.STATUS, 4))
        forgeries = 2_000
        for k in range(forgeries):
            body = encode(
                EventMsg(sysid=4, epoch=genuine.epoch, seq=100 + k, t=time.time(), event="caught", details={"by": 99})
            )  # fmt: skip
            payload = [body, sign(KEYS[2], topic, body), sign(outsider, topic, body)][k % 3]
            await raw.publish(topic, payload, qos=1)
        refused = ("missing_signature", "bad_signature", "verify_rate_limited")
        async with asyncio.timeout(60):
            while sum(us.drops[reason] for reason in refused) < forgeries:  # noqa: ASYNC110
                await asyncio.sleep(0.05)
        assert sum(us.drops[reason] for reason in refused) == forgeries
        assert us.drops["missing_signature"] == (forgeries + 2) // 3
        assert len(us._inbound) == 0  # none of them got through
        # past the flood, the member's check budget refills and its own voice is heard again
        await asyncio.sleep(1.1)
        await genuine.publish_event("escaped")
        got = await _next_matching(us, _is(TopicKind.EVENT, 4), timeout_s=10)
        assert got.message.event == "escaped"  # type: ignore[union-attr]


@pytest.mark.asyncio
async def test_a_backlog_of_deliveries_is_judged_with_pauses_for_the_setpoint_stream() -> None:
    """aiomqtt hands over a backlog without suspending; the bus yields every YIELD_EVERY
    deliveries, so a flood's backlog cannot hold the event loop for its whole length."""
    from companion.adapters import mqtt_bus

    class Delivery:
        topic = f"uavtrack/{MISSION}/uav/7/state"
        payload = b"{}"
        retain = False

    class Backlog:
        def __init__(self, n: int) -> None:
            self.left = n

        def __aiter__(self) -> Backlog:
            return self

        async def __anext__(self) -> Delivery:
            if self.left == 0:
                raise StopAsyncIteration
            self.left -= 1
            return Delivery()  # ready at once, as from aiomqtt's non-empty queue

    class Client:
        messages = Backlog(10 * mqtt_bus.YIELD_EVERY)

    turns = 0

    async def other_task() -> None:
        nonlocal turns
        while True:
            await asyncio.sleep(0)
            turns += 1

    bus = MqttBus("mqtt://127.0.0.1:1", MISSION, 3, insecure=True)
    async with asyncio.TaskGroup() as tg:
        other = tg.create_task(other_task())
        await asyncio.sleep(0)
        before = turns
        await bus._read(Client())  # type: ignore[arg-type]
        during = turns - before
        other.cancel()
    assert during >= 9
    assert bus.drops["invalid"] == 10 * mqtt_bus.YIELD_EVERY
