"""Ed25519 signatures over peer payloads: who signed, for which topic, exactly which bytes."""

from __future__ import annotations

import base64
import json

import pytest
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from companion.protocol.peer_auth import Roster, author_of, sign, signed_bytes, verify
from companion.protocol.peer_wire import EventMsg, decode, encode

KEYS = {sysid: Ed25519PrivateKey.generate() for sysid in (2, 3, 4)}
ROSTER = Roster.of_private(KEYS)
TOPIC = "uavtrack/m/uav/3/events"
BODY = encode(EventMsg(sysid=3, epoch=1, seq=1, t=1.0, event="caught", details={"by": 3}))


def test_a_signed_payload_verifies_and_reads_as_before() -> None:
    signed = sign(KEYS[3], TOPIC, BODY)
    assert json.loads(signed)["sig"]
    verdict = verify(ROSTER, TOPIC, signed)
    assert (verdict.ok, verdict.sender, verdict.body) == (True, 3, BODY)
    assert decode(signed) == decode(BODY)  # readers that ignore "sig" see the same message


def _flip(payload: bytes, index: int) -> bytes:
    return payload[:index] + bytes([payload[index] ^ 1]) + payload[index + 1 :]


def _other_sig(payload: bytes) -> bytes:
    at = payload.index(b'"sig":"') + len(b'"sig":"')
    return payload[:at] + (b"B" if payload[at : at + 1] == b"A" else b"A") + payload[at + 1 :]


SIGNED = sign(KEYS[3], TOPIC, BODY)


@pytest.mark.parametrize(
    ("topic", "payload", "failure"),
    [
        pytest.param(TOPIC, BODY, "missing_signature", id="unsigned"),
        pytest.param(TOPIC, sign(KEYS[2], TOPIC, BODY), "bad_signature", id="another-trackers-key"),
        pytest.param(TOPIC, sign(Ed25519PrivateKey.generate(), TOPIC, BODY), "bad_signature", id="outsider-key"),
        pytest.param("uavtrack/m/uav/3/state", SIGNED, "bad_signature", id="moved-to-another-leaf"),
        pytest.param("uavtrack/m/uav/4/events", SIGNED, "bad_signature", id="moved-to-another-subtree"),
        pytest.param("uavtrack/other/uav/3/events", SIGNED, "bad_signature", id="another-mission"),
        pytest.param(TOPIC, _flip(SIGNED, 30), "bad_signature", id="body-byte-flipped"),
        pytest.param(TOPIC, _other_sig(SIGNED), "bad_signature", id="sig-altered"),
        pytest.param("uavtrack/m/uav/9/events", sign(Ed25519PrivateKey.generate(), "uavtrack/m/uav/9/events", BODY), "unknown_sender", id="not-in-roster"),
        pytest.param("uavtrack/m/events", SIGNED, "unknown_sender", id="shared-topic"),
        pytest.param(TOPIC, SIGNED[:-1] + b',"x":1}', "missing_signature", id="sig-not-last"),
    ],
)  # fmt: skip
def test_forgeries_are_refused_with_their_reason(topic: str, payload: bytes, failure: str) -> None:
    verdict = verify(ROSTER, topic, payload)
    assert (verdict.ok, verdict.failure, verdict.body) == (False, failure, b"")


def test_the_signature_covers_the_topic_length_prefixed() -> None:
    # "a/b" + "c..." and "a/bc" + "..." must not sign the same bytes
    assert signed_bytes("a/b", b"c{}") != signed_bytes("a/bc", b"{}")


@pytest.mark.parametrize(
    "payload",
    [pytest.param(b"[1]", id="array"), pytest.param(b"{}", id="empty"), pytest.param(SIGNED, id="signed-twice")],
)  # fmt: skip
def test_only_an_unsigned_json_object_can_be_signed(payload: bytes) -> None:
    with pytest.raises(ValueError, match="signed"):
        sign(KEYS[3], TOPIC, payload)


@pytest.mark.parametrize(
    ("topic", "author"),
    [
        pytest.param("uavtrack/m/uav/3/state", 3, id="state"),
        pytest.param("uavtrack/m/uav/254/vt", 254, id="max"),
        pytest.param("uavtrack/m/uav/0/vt", None, id="zero"),
        pytest.param("uavtrack/m/uav/03/vt", None, id="leading-zero"),
        pytest.param("uavtrack/m/uav/\u00b3/vt", None, id="unicode-digit"),
        pytest.param("uavtrack/m/vt/assignment", None, id="shared"),
    ],
)
def test_the_author_is_the_topics_subtree(topic: str, author: int | None) -> None:
    assert author_of(topic) == author


def test_the_signature_is_64_bytes_of_base64() -> None:
    assert len(base64.b64decode(json.loads(SIGNED)["sig"])) == 64


def test_a_roster_refuses_sysids_out_of_range() -> None:
    with pytest.raises(ValueError, match=r"1\.\.254"):
        Roster({255: KEYS[2].public_key()})
    assert sorted(ROSTER) == [2, 3, 4]
    assert "2, 3, 4" in repr(ROSTER)
