"""The embedded broker's users and ACL: what docs/mosquitto/ makes mosquitto enforce, on amqtt."""

from __future__ import annotations

import asyncio
import re
import subprocess
import sys
from collections.abc import AsyncIterator
from pathlib import Path

import aiomqtt
import pytest
import pytest_asyncio

from companion.adapters.broker import EmbeddedBroker
from companion.adapters.broker_auth import (
    BrokerAuth,
    client_id_allowed,
    fleet_acl,
    fleet_username,
    load_acl,
    make_broker_auth,
    tracker_client_id,
)
from companion.adapters.mqtt_bus import MqttBus
from companion.errors import BusError, ConfigError
from companion.protocol.topics import TopicKind
from tests.adapters.test_mqtt_bus import MISSION, _is, _next_matching, _state_payload, signed_bus

SHIPPED_ACL = Path(__file__).resolve().parents[2] / "docs" / "mosquitto" / "acl"
FLEET = (2, 3, 4)


@pytest.fixture
def auth(tmp_path: Path) -> BrokerAuth:
    return make_broker_auth(tmp_path, FLEET)


@pytest_asyncio.fixture
async def fleet_broker(auth: BrokerAuth) -> AsyncIterator[EmbeddedBroker]:
    async with EmbeddedBroker(auth=auth) as broker:
        yield broker


@pytest.fixture(scope="module")
def shared_auth(tmp_path_factory: pytest.TempPathFactory) -> BrokerAuth:
    return make_broker_auth(tmp_path_factory.mktemp("auth"), FLEET)


@pytest_asyncio.fixture(scope="module", loop_scope="module")
async def shared_broker(shared_auth: BrokerAuth) -> AsyncIterator[EmbeddedBroker]:
    """One broker for the login cases: a refused login leaves no session behind."""
    async with EmbeddedBroker(auth=shared_auth) as broker:
        yield broker


def test_the_files_are_private_and_hold_no_plain_password(auth: BrokerAuth) -> None:
    for path in (auth.password_file, auth.acl_file):
        assert path.stat().st_mode & 0o077 == 0
    text = auth.password_file.read_text()
    # the live map's read-only user comes last (tests/view/test_page_fuzz.py: it cannot publish)
    users = [line.split(":", 1)[0] for line in text.splitlines()]
    assert users == ["uav2", "uav3", "uav4", "viewer"]
    assert all(password not in text for password in auth.passwords.values())
    assert auth.viewer_password not in text
    assert "$argon2" in text
    assert auth.client_env(3) == {"UAVTRACK_MQTT_PASSWORD": auth.passwords[3]}


def test_the_acl_has_the_shipped_mosquitto_acls_rules() -> None:
    # one rule set, two spellings: the amqtt tables must say what docs/mosquitto/acl says
    shipped: dict[str, dict[str, list[str]]] = {"acl": {}, "publish_acl": {}}
    user = ""
    for line in SHIPPED_ACL.read_text().splitlines():
        if m := re.fullmatch(r"user (\S+)", line):
            user = m[1]
        elif m := re.fullmatch(r"topic (read|write) (\S+)", line):
            table = "acl" if m[1] == "read" else "publish_acl"
            shipped[table].setdefault(user, []).append(m[2])
    assert fleet_acl(FLEET) == shipped


@pytest.mark.parametrize(
    ("username", "client_id", "allowed"),
    [
        pytest.param("uav3", "uavtrack-three-areas-3-17", True, id="own-id"),
        pytest.param("uav2", "uavtrack-three-areas-3-17", False, id="another-trackers-id"),
        pytest.param(None, "uavtrack-m-3-17", False, id="anonymous-with-a-trackers-id"),
        pytest.param("uav2", "qgc-viewer", None, id="not-a-trackers-id"),
        pytest.param("uav2", None, None, id="no-id"),
    ],
)
def test_a_trackers_client_id_belongs_to_its_user(
    username: str | None, client_id: str | None, allowed: bool | None
) -> None:
    assert client_id_allowed(username, client_id) is allowed


@pytest.mark.parametrize(
    ("text", "key"),
    [
        pytest.param("{", "", id="not-json"),
        pytest.param('{"acl": {}}', "", id="missing-table"),
        pytest.param('{"acl": {"uav2": "uavtrack/#"}, "publish_acl": {}}', "acl", id="not-a-list"),
    ],
)
def test_a_bad_acl_file_is_a_config_error_naming_it(tmp_path: Path, text: str, key: str) -> None:
    path = tmp_path / "acl.json"
    path.write_text(text)
    with pytest.raises(ConfigError) as error:
        load_acl(path)
    assert error.value.source == str(path)
    assert error.value.key == key


def test_the_broker_child_refuses_a_bad_acl_file_with_exit_2(tmp_path: Path) -> None:
    auth = make_broker_auth(tmp_path, [2])
    auth.acl_file.write_text("[]")
    done = subprocess.run(
        [
            *(sys.executable, "-m", "companion.adapters.broker", "--port", "1"),
            *("--password-file", str(auth.password_file), "--acl-file", str(auth.acl_file)),
        ],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert done.returncode == 2
    assert str(auth.acl_file) in done.stderr
    assert "Traceback" not in done.stderr


@pytest.mark.integration
@pytest.mark.asyncio(loop_scope="module")
@pytest.mark.parametrize(
    ("username", "password", "admitted"),
    [
        pytest.param("uav2", "right", True, id="right-credentials"),
        pytest.param("uav2", "guess", False, id="wrong-password"),
        pytest.param("uav2", "uav3's", False, id="another-users-password"),
        pytest.param(None, None, False, id="anonymous"),
        pytest.param("intruder", "right", False, id="unknown-user"),
    ],
)
async def test_the_embedded_broker_admits_only_the_right_credentials(
    shared_broker: EmbeddedBroker,
    shared_auth: BrokerAuth,
    username: str | None,
    password: str | None,
    admitted: bool,
) -> None:
    password = {"right": shared_auth.passwords[2], "uav3's": shared_auth.passwords[3]}.get(
        password or "", password
    )
    bus = signed_bus(shared_broker.url, 2, username=username, password=password)
    async with bus:
        if admitted:
            await bus.wait_connected(10.0)
            assert bus.connects == 1
        else:
            with pytest.raises(BusError, match=r"refused the session: .*Not authorized"):
                await bus.wait_connected(30.0)
            assert bus.connects == 0


@pytest.mark.integration
@pytest.mark.asyncio
async def test_a_fleet_user_writes_only_its_own_subtree_and_cannot_take_over_a_session(
    fleet_broker: EmbeddedBroker, auth: BrokerAuth
) -> None:
    uav3 = MqttBus(
        fleet_broker.url, MISSION, 3, username="uav3", password=auth.passwords[3], insecure=True
    )
    async with uav3:
        await uav3.wait_connected(10.0)

        def client(sysid: int, identifier: str | None = None) -> aiomqtt.Client:
            return aiomqtt.Client(
                fleet_broker.host,
                fleet_broker.port,
                username=fleet_username(sysid),
                password=auth.passwords[sysid],
                identifier=identifier,
            )

        prefix = f"uavtrack/{MISSION}/uav"
        async with client(2) as uav2, client(4) as uav4:
            # uav2 forges uav4's state: payload and topic agree, so only the ACL can stop it
            await uav2.publish(f"{prefix}/4/state", _state_payload(4, 1), qos=1)
            await uav2.publish(f"{prefix}/2/state", _state_payload(2, 1), qos=1)
            await uav4.publish(f"{prefix}/4/state", _state_payload(4, 2, epoch=200), qos=1)
            seen: list[tuple[int, int]] = []
            async with asyncio.timeout(10):
                async for inbound in uav3.messages():
                    if inbound.kind is TopicKind.STATE:
                        seen.append((inbound.message.sysid, inbound.message.epoch))
                    if len(seen) == 2:
                        break
        assert sorted(seen) == [(2, 100), (4, 200)]  # the forgery (4, 100) never arrived


async def _still_hears(bus: MqttBus, publisher: aiomqtt.Client, epoch: int) -> bool:
    """Whether ``bus`` still gets what is published: amqtt may have dropped its subscriptions."""
    await publisher.publish(f"uavtrack/{MISSION}/uav/4/state", _state_payload(4, 1, epoch), qos=1)
    try:
        await _next_matching(bus, lambda m: getattr(m.message, "epoch", None) == epoch, 3.0)
    except TimeoutError:
        return False
    return True


@pytest.mark.integration
@pytest.mark.asyncio
async def test_nobody_can_take_over_or_deafen_a_trackers_session(
    fleet_broker: EmbeddedBroker, auth: BrokerAuth
) -> None:
    uav3 = MqttBus(
        fleet_broker.url, MISSION, 3, username="uav3", password=auth.passwords[3], insecure=True
    )

    def client(sysid: int | None, identifier: str | None = None) -> aiomqtt.Client:
        return aiomqtt.Client(
            fleet_broker.host,
            fleet_broker.port,
            username=None if sysid is None else fleet_username(sysid),
            password=None if sysid is None else auth.passwords[sysid],
            identifier=identifier,
        )

    async with uav3, client(4) as uav4:
        await uav3.wait_connected(10.0)
        assert await _still_hears(uav3, uav4, epoch=200)
        # what an attacker can work out (mission, sysid, epoch from its status) is not the id
        guessed = f"uavtrack-{MISSION}-3-{uav3.epoch}"
        for who in (2, None):  # a fleet user, then an anonymous client
            with pytest.raises(aiomqtt.MqttError, match="Not authorized"):
                async with client(who, identifier=guessed):
                    raise AssertionError(f"the broker admitted {who} with a tracker's id")
        # uav2 with uav3's real id, had it learnt it: refused (no session takeover)
        with pytest.raises(aiomqtt.MqttError, match="Not authorized"):
            async with client(2, identifier=uav3.client_id):
                raise AssertionError("the broker let uav2 take over uav3's session")
        assert uav3.connected
        assert uav3.connects == 1
        # why the id must stay secret on amqtt 0.12: even that refused CONNECT deleted uav3's
        # subscriptions (the guessed ids above did not); if amqtt fixes this, revisit the token
        assert not await _still_hears(uav3, uav4, epoch=300)


@pytest.mark.parametrize(
    "secret",
    [
        pytest.param("0123456789abcdef", id="hex"),
        pytest.param("1234567890123456", id="all-digits"),  # once read as epoch 17 = sysid
    ],
)
def test_a_trackers_own_id_is_read_from_the_right(secret: str) -> None:
    client_id = f"uavtrack-three-areas-3-17-{secret}"
    assert client_id_allowed("uav3", client_id) is True
    assert client_id_allowed("uav17", client_id) is False


def test_a_trackers_client_id_is_its_own_and_unguessable() -> None:
    ids = {tracker_client_id("three-areas", 3, 17) for _ in range(100)}
    assert len(ids) == 100
    assert all(client_id_allowed("uav3", i) for i in ids)
    assert not any(client_id_allowed("uav2", i) for i in ids)


@pytest.mark.integration
@pytest.mark.asyncio
async def test_trackers_with_their_passwords_hear_each_other(
    fleet_broker: EmbeddedBroker, auth: BrokerAuth
) -> None:
    def tracker(sysid: int) -> MqttBus:
        return signed_bus(
            fleet_broker.url, sysid, username=fleet_username(sysid), password=auth.passwords[sysid]
        )

    async with tracker(2) as uav2, tracker(3) as uav3:
        await uav2.wait_connected(10.0)
        await uav3.wait_connected(10.0)
        # uav3's signed "online" status reached uav2 through the broker's ACL and was verified
        got = await _next_matching(uav2, _is(TopicKind.STATUS, 3), timeout_s=10)
        assert got.message.status == "online"  # type: ignore[union-attr]
        assert uav2.drops["missing_signature"] == uav2.drops["bad_signature"] == 0
