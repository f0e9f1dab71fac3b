"""Who said it: Ed25519 signatures over the peer bus's payloads (sans I/O).

Every tracker has its own Ed25519 key pair; the fleet roster maps each sysid to its public key.
A per-tracker key (rather than one HMAC key for the whole fleet) means a tracker holding the
roster, or even compromised outright, can only speak for itself: it cannot sign as another.

What is signed is ``signed_bytes(topic, body)``: a domain tag, the topic (length-prefixed) and the
payload's exact bytes without its signature field. Binding the topic makes a message valid only
in its author's subtree (``uav/<sysid>/...``), so it cannot be re-published elsewhere. The
signature rides in the payload as its last field, ``"sig"`` (standard base64 of the 64 bytes):
``sign`` splices it in before the closing brace and ``verify`` cuts it out again, so the bytes
checked are the bytes the sender serialised, with no JSON canonicalisation to disagree on.
Readers that ignore unknown fields (``peer_wire``'s models do) read a signed payload unchanged.

Replay protection (per-sender epochs and sequence numbers, bounded stamps) is
``peer_wire.PeerFilter``'s, applied after a signature has proven who the sender is.
"""

from __future__ import annotations

import base64
import binascii
import re
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Literal

from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey, Ed25519PublicKey

SIG_FIELD = "sig"
_DOMAIN = b"uavtrack-peer-v1\x00"
#: The signature field as ``sign`` writes it: the payload's last member.
_SIG_TAIL = re.compile(rb',"sig":"([A-Za-z0-9+/]{86}==)"\}\Z')
#: ``uavtrack/<mission>/uav/<sysid>/<leaf>``: the author is the fourth level.
_AUTHOR_LEVEL = 3

AuthFailure = Literal["unknown_sender", "missing_signature", "bad_signature", "verify_rate_limited"]


class Roster(Mapping[int, Ed25519PublicKey]):
    """The fleet's public keys by sysid (read-only).

    Args:
        keys: sysid (1..254) -> public key.

    Raises:
        ValueError: a sysid out of range.
    """

    def __init__(self, keys: Mapping[int, Ed25519PublicKey]) -> None:
        bad = sorted(s for s in keys if not 1 <= s <= 254)
        if bad:
            raise ValueError(f"roster sysids must be 1..254, got {bad}")
        self._keys = dict(keys)

    @classmethod
    def of_private(cls, keys: Mapping[int, Ed25519PrivateKey]) -> Roster:
        """The roster of a fleet whose private keys are at hand (tests, generated demo keys)."""
        return cls({sysid: key.public_key() for sysid, key in keys.items()})

    def __getitem__(self, sysid: int) -> Ed25519PublicKey:
        return self._keys[sysid]

    def __iter__(self) -> Iterator[int]:
        return iter(self._keys)

    def __len__(self) -> int:
        return len(self._keys)

    def __repr__(self) -> str:
        return f"Roster(sysids={sorted(self._keys)})"


@dataclass(frozen=True, slots=True)
class Verdict:
    """What ``verify`` found.

    Attributes:
        sender: the author named by the topic (None if the topic names none).
        failure: why the payload is refused, None if the signature is the sender's.
        body: the payload without its signature field (what to decode), empty when refused.
    """

    sender: int | None
    failure: AuthFailure | None
    body: bytes = b""

    @property
    def ok(self) -> bool:
        """Whether the sender's key signed exactly this topic and body."""
        return self.failure is None


def signed_bytes(topic: str, body: bytes) -> bytes:
    """The bytes a signature covers: domain tag, length-prefixed topic, payload without sig."""
    encoded = topic.encode("utf-8")
    return _DOMAIN + len(encoded).to_bytes(4, "big") + encoded + body


def sign(private_key: Ed25519PrivateKey, topic: str, payload: bytes) -> bytes:
    """``payload`` (a JSON object, as ``peer_wire.encode`` makes it) with ``"sig"`` appended.

    Raises:
        ValueError: not a non-empty JSON object's bytes, or already signed.
    """
    if not (payload.startswith(b"{") and payload.endswith(b"}")) or payload == b"{}":
        raise ValueError("only a non-empty JSON object can be signed")
    if _SIG_TAIL.search(payload):
        raise ValueError("payload is already signed")
    signature = base64.b64encode(private_key.sign(signed_bytes(topic, payload)))
    return payload[:-1] + b',"' + SIG_FIELD.encode() + b'":"' + signature + b'"}'


def author_of(topic: str) -> int | None:
    """The sysid of the ``uav/<sysid>/`` subtree ``topic`` is in, None if it is in none."""
    levels = topic.split("/")
    if len(levels) != 5 or levels[_AUTHOR_LEVEL - 1] != "uav":
        return None
    level = levels[_AUTHOR_LEVEL]
    if not (level.isascii() and level.isdigit()) or level != str(int(level)):
        return None
    sysid = int(level)
    return sysid if 1 <= sysid <= 254 else None


def verify(
    roster: Mapping[int, Ed25519PublicKey],
    topic: str,
    payload: bytes,
    may_check: Callable[[int], bool] | None = None,
) -> Verdict:
    """Check that the author the topic names signed ``payload`` for this very topic.

    Args:
        roster: the fleet's public keys.
        topic: the topic the payload arrived on.
        payload: the payload as received.
        may_check: asked with the sender's sysid right before the (costly) signature check,
            once every cheap test passed; False refuses the payload unchecked.

    Returns:
        The verdict: ``unknown_sender`` (no such subtree, or its sysid has no key in the
        roster), ``missing_signature`` (no ``sig`` field where ``sign`` puts it),
        ``verify_rate_limited`` (``may_check`` said no), ``bad_signature`` (any other key,
        topic or byte), else ok with the body to decode.
    """
    sender = author_of(topic)
    key = roster.get(sender) if sender is not None else None
    if sender is None or key is None:
        return Verdict(sender, "unknown_sender")
    match = _SIG_TAIL.search(payload)
    if match is None:
        return Verdict(sender, "missing_signature")
    if may_check is not None and not may_check(sender):
        return Verdict(sender, "verify_rate_limited")
    body = payload[: match.start()] + b"}"
    try:
        signature = base64.b64decode(match.group(1), validate=True)
        key.verify(signature, signed_bytes(topic, body))
    except (InvalidSignature, binascii.Error):
        return Verdict(sender, "bad_signature")
    return Verdict(sender, None, body)
