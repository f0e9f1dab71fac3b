"""MAVLink 2 message signing: keys, timestamps and the receive check (pure; hashlib only).

Both ends of a link share a 32-byte secret key. A signed packet carries link id, a 48-bit
timestamp (10 µs units since 2015-01-01) and the first 6 bytes of
SHA-256(key ‖ header ‖ payload ‖ CRC ‖ link id ‖ timestamp). Timestamps must grow per stream
(link id, sysid, compid); a stream not seen before may be at most one minute behind the
receiver's own clock.

Why this is not left to pymavlink: its ``check_signature`` (2.4.50) stores a stream's timestamp
*before* it compares the hash, so one forged packet with a timestamp near 2**48 makes every
later genuine packet on that stream "old" and the link goes deaf (a remote denial of service).
``check_signature`` below compares the hash first and stores the timestamp only for a packet
that is genuine. The MAVLink adapters of the companion and of the mock plug it into pymavlink.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
import string
from pathlib import Path
from typing import Any

from companion.core.mission import ConfigError

#: 2015-01-01T00:00:00Z, the signing clock's epoch, as UNIX seconds.
SIGNING_EPOCH_UNIX_S = 1_420_070_400
#: Ticks of the signing clock per second (10 µs units).
TICKS_PER_S = 100_000
#: A new stream may be this far (one minute) behind the receiver's timestamp.
NEW_STREAM_WINDOW_TICKS = 60 * TICKS_PER_S
SIGNATURE_BLOCK_BYTES = 13
KEY_BYTES = 32

StreamKey = tuple[int, int, int]  # (link id, sysid, compid)


def signing_timestamp(unix_s: float) -> int:
    """The signing clock at a UNIX time (never below 0)."""
    return max(0, int((unix_s - SIGNING_EPOCH_UNIX_S) * TICKS_PER_S))


def key_from_text(text: str) -> bytes:
    """A secret key from a key file's text: 64 hex digits are the key itself; anything else is a
    passphrase whose SHA-256 is the key (as MAVProxy's ``signing setup <passphrase>`` does).

    Raises:
        ValueError: the text is empty.
    """
    text = text.strip()
    if not text:
        raise ValueError("the key is empty")
    if len(text) == 2 * KEY_BYTES and all(c in string.hexdigits for c in text):
        return bytes.fromhex(text)
    return hashlib.sha256(text.encode("utf-8")).digest()


def load_key_file(path: str | Path) -> bytes:
    """Read a signing key file (see ``key_from_text``).

    Raises:
        ConfigError: the file cannot be read or is empty (names the file; never the key).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise ConfigError(str(path), "signing key", f"cannot read key file ({reason})") from exc
    try:
        return key_from_text(text)
    except ValueError as exc:
        raise ConfigError(str(path), "signing key", str(exc)) from None


def write_new_key_file(path: str | Path) -> bytes:
    """A fresh random key for one run, written to ``path`` as 64 hex digits (mode 0600).

    An existing file is replaced, never reused: a run folder used twice gets a new key.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.unlink(missing_ok=True)
    key = secrets.token_bytes(KEY_BYTES)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w", encoding="ascii") as file:
        file.write(key.hex() + "\n")
    return key


def signature_matches(key: bytes, packet: bytes | bytearray) -> bool:
    """Whether a signed MAVLink 2 packet's 6-byte signature is the one ``key`` makes."""
    if len(packet) < SIGNATURE_BLOCK_BYTES + 12:
        return False
    digest = hashlib.sha256(key + bytes(packet[:-6])).digest()[:6]
    return hmac.compare_digest(digest, bytes(packet[-6:]))


def packet_timestamp(packet: bytes | bytearray) -> tuple[int, int]:
    """``(link_id, timestamp)`` of a signed packet."""
    return packet[-13], int.from_bytes(bytes(packet[-12:-6]), "little")


def check_signature(
    key: bytes,
    stream_timestamps: dict[StreamKey, int],
    local_timestamp: int,
    packet: bytes | bytearray,
    src_system: int,
    src_component: int,
) -> tuple[bool, int]:
    """Accept a signed packet or not; returns ``(accepted, new local timestamp)``.

    The hash is checked first, so a forged packet changes no state. A genuine one must be newer
    than its stream's last one (replay protection), or, for a new stream, no more than a minute
    behind ``local_timestamp``; it then becomes its stream's last timestamp.
    """
    if not signature_matches(key, packet):
        return False, local_timestamp
    link_id, timestamp = packet_timestamp(packet)
    stream = (link_id, src_system, src_component)
    last = stream_timestamps.get(stream)
    if last is not None:
        if timestamp <= last:
            return False, local_timestamp  # a replay, or out of order
    elif timestamp + NEW_STREAM_WINDOW_TICKS < local_timestamp:
        return False, local_timestamp  # a new stream from too long ago: a recorded one
    stream_timestamps[stream] = timestamp
    return True, max(local_timestamp, timestamp)


def install_signing(
    mav: Any,
    key: bytes,
    *,
    unix_s: float,
    sign_outgoing: bool,
    link_id: int = 0,
    allow_unsigned_ids: frozenset[int] = frozenset(),
) -> None:
    """Turn on signing for one pymavlink ``MAVLink`` object (duck-typed: no pymavlink here).

    Outgoing packets are signed when ``sign_outgoing``; every incoming packet must carry a good
    signature, checked by ``check_signature`` instead of pymavlink's own, except messages whose
    id is in ``allow_unsigned_ids`` (RADIO_STATUS from a radio that cannot sign).
    """
    if len(key) != KEY_BYTES:
        raise ValueError(f"a signing key has {KEY_BYTES} bytes, got {len(key)}")
    signing = mav.signing
    signing.secret_key = key
    signing.sign_outgoing = sign_outgoing
    signing.link_id = link_id
    signing.timestamp = signing_timestamp(unix_s)
    signing.allow_unsigned_callback = (
        (lambda _mav, msg_id: msg_id in allow_unsigned_ids) if allow_unsigned_ids else None
    )

    def check(packet: bytearray, src_system: int, src_component: int) -> bool:
        ok, signing.timestamp = check_signature(
            key, signing.stream_timestamps, signing.timestamp, packet, src_system, src_component
        )
        return ok

    mav.check_signature = check
