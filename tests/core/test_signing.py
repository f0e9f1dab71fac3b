"""MAVLink 2 signing: keys, the signing clock and the receive check, against pymavlink's packing."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from companion.core.mission import ConfigError
from companion.core.signing import (
    NEW_STREAM_WINDOW_TICKS,
    SIGNING_EPOCH_UNIX_S,
    check_signature,
    install_signing,
    key_from_text,
    load_key_file,
    packet_timestamp,
    signing_timestamp,
    write_new_key_file,
)

KEY = bytes(range(32))
NOW_S = 1_797_000_000.0  # 2026


def signed_heartbeat(
    key: bytes = KEY, timestamp: int | None = None, link_id: int = 0, sysid: int = 2
) -> bytes:
    """A HEARTBEAT signed by pymavlink itself (the sender side is not ours to test)."""
    mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
    mav.signing.secret_key = key
    mav.signing.sign_outgoing = True
    mav.signing.link_id = link_id
    mav.signing.timestamp = signing_timestamp(NOW_S) if timestamp is None else timestamp
    return bytes(mav.heartbeat_encode(2, 12, 0, 0, 3).pack(mav))


def test_the_signing_clock_counts_10_microseconds_since_2015() -> None:
    assert signing_timestamp(SIGNING_EPOCH_UNIX_S) == 0
    assert signing_timestamp(SIGNING_EPOCH_UNIX_S + 1.5) == 150_000
    assert signing_timestamp(0.0) == 0


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        pytest.param("00" * 31 + "ff\n", bytes(31) + b"\xff", id="hex-key"),
        pytest.param("  my passphrase \n", hashlib.sha256(b"my passphrase").digest(), id="passphrase"),
        pytest.param("ab" * 31, hashlib.sha256(b"ab" * 31).digest(), id="short-hex-is-a-passphrase"),
    ],
)  # fmt: skip
def test_keys_from_text(text: str, expected: bytes) -> None:
    assert key_from_text(text) == expected


@pytest.mark.parametrize("content", [None, "", "   \n"], ids=["missing", "empty", "blank"])
def test_a_bad_key_file_is_a_config_error_that_never_shows_the_key(
    tmp_path: Path, content: str | None
) -> None:
    path = tmp_path / "key"
    if content is not None:
        path.write_text(content)
    with pytest.raises(ConfigError) as info:
        load_key_file(path)
    assert (info.value.source, info.value.key) == (str(path), "signing key")


def test_a_run_key_is_fresh_private_and_readable_back(tmp_path: Path) -> None:
    path = tmp_path / "run" / "mavlink.key"
    first = write_new_key_file(path)
    assert (len(first), path.stat().st_mode & 0o777) == (32, 0o600)
    assert load_key_file(path) == first
    path.chmod(0o644)
    second = write_new_key_file(path)  # a reused folder: a new key, private again
    assert second != first
    assert (load_key_file(path), path.stat().st_mode & 0o777) == (second, 0o600)


def test_a_genuine_packet_passes_once_and_its_replay_does_not() -> None:
    streams: dict[tuple[int, int, int], int] = {}
    local = signing_timestamp(NOW_S)
    packet = signed_heartbeat()
    ok, local = check_signature(KEY, streams, local, packet, 2, 1)
    assert ok
    assert streams == {(0, 2, 1): packet_timestamp(packet)[1]}
    assert check_signature(KEY, streams, local, packet, 2, 1) == (False, local)


def test_a_wrong_key_fails() -> None:
    streams: dict[tuple[int, int, int], int] = {}
    ok, _ = check_signature(KEY, streams, 0, signed_heartbeat(key=b"\x01" * 32), 2, 1)
    assert not ok
    assert streams == {}


def test_a_forged_packet_from_the_future_does_not_deafen_the_stream() -> None:
    # The E1 attack (docs/architecture.md §9.2) on pymavlink 2.4.50: its check stores the timestamp before the hash test.
    streams: dict[tuple[int, int, int], int] = {}
    local = signing_timestamp(NOW_S)
    ok, local = check_signature(KEY, streams, local, signed_heartbeat(), 2, 1)
    assert ok
    forged = signed_heartbeat(key=b"\x02" * 32, timestamp=2**48 - 10)
    assert check_signature(KEY, streams, local, forged, 2, 1) == (False, local)
    later = signed_heartbeat(timestamp=local + 100)
    assert check_signature(KEY, streams, local, later, 2, 1)[0]


def test_a_new_stream_may_lag_a_minute_but_no_more() -> None:
    local = signing_timestamp(NOW_S)
    recent = signed_heartbeat(timestamp=local - NEW_STREAM_WINDOW_TICKS + 1)
    assert check_signature(KEY, {}, local, recent, 2, 1)[0]
    recorded = signed_heartbeat(timestamp=local - NEW_STREAM_WINDOW_TICKS - 1)
    assert not check_signature(KEY, {}, local, recorded, 2, 1)[0]


def test_streams_are_told_apart_by_link_id_sysid_and_compid() -> None:
    streams: dict[tuple[int, int, int], int] = {}
    local = signing_timestamp(NOW_S)
    ts = local + 10
    for link_id, sysid in [(0, 2), (1, 2), (0, 3)]:
        packet = signed_heartbeat(timestamp=ts, link_id=link_id, sysid=sysid)
        assert check_signature(KEY, streams, local, packet, sysid, 1)[0]
    assert len(streams) == 3


def test_installed_signing_makes_pymavlink_drop_forgeries_and_keep_genuine_packets() -> None:
    rx = mavlink.MAVLink(None)
    rx.robust_parsing = True
    install_signing(rx, KEY, unix_s=NOW_S, sign_outgoing=False)
    local = signing_timestamp(NOW_S)
    unsigned = mavlink.MAVLink(None, srcSystem=2, srcComponent=1)
    stream = [
        signed_heartbeat(timestamp=local + 1),
        bytes(unsigned.heartbeat_encode(2, 12, 0, 0, 3).pack(unsigned)),
        signed_heartbeat(key=b"\x02" * 32, timestamp=2**48 - 10),
        signed_heartbeat(timestamp=local + 2),
    ]
    kinds = [m.get_type() for packet in stream for m in (rx.parse_buffer(packet) or [])]
    assert kinds == ["HEARTBEAT", "BAD_DATA", "BAD_DATA", "HEARTBEAT"]


def test_a_key_must_have_32_bytes() -> None:
    with pytest.raises(ValueError, match="32 bytes"):
        install_signing(mavlink.MAVLink(None), b"short", unix_s=NOW_S, sign_outgoing=True)
