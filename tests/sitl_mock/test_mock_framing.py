"""Datagram framing: a datagram decodes whole or is rejected whole, with the reason."""

from __future__ import annotations

from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from sitl_mock.framing import (
    BadDatagram,
    EndpointStats,
    decode_datagram,
    for_other_component,
    install_link_signing,
    is_signature_rejection,
)

KEY = bytes(range(32))


@pytest.fixture
def client() -> Any:
    return mavlink.MAVLink(None, srcSystem=255, srcComponent=190)


@pytest.fixture
def rx() -> Any:
    return mavlink.MAVLink(None, srcSystem=2, srcComponent=1)


def _heartbeat(mav: Any) -> bytes:
    return bytes(mav.heartbeat_encode(6, 8, 0, 0, 0, 3).pack(mav))


def _ping(mav: Any) -> bytes:
    return bytes(mav.ping_encode(1, 2, 0, 0).pack(mav))


def test_several_packets_in_one_datagram_all_decode(client: Any, rx: Any) -> None:
    messages = decode_datagram(rx, _heartbeat(client) + _ping(client))
    assert [m.get_type() for m in messages] == ["HEARTBEAT", "PING"]


def test_a_mavlink1_packet_decodes(rx: Any) -> None:
    v1 = mavlink.MAVLink(None, srcSystem=255, srcComponent=190, use_native=False)
    v1.WIRE_PROTOCOL_VERSION = "1.0"
    packet = bytes(v1.heartbeat_encode(6, 8, 0, 0, 0, 3).pack(v1, force_mavlink1=True))
    assert packet[0] == mavlink.PROTOCOL_MARKER_V1
    assert [m.get_type() for m in decode_datagram(rx, packet)] == ["HEARTBEAT"]


@pytest.mark.parametrize(
    ("mangle", "reason"),
    [
        pytest.param(lambda p: b"", "empty", id="empty"),
        pytest.param(lambda p: b"\x00" + p, "bad magic", id="bad-magic"),
        pytest.param(lambda p: p[:2], "truncated header", id="truncated-header"),
        pytest.param(lambda p: p[:-1], "truncated packet", id="truncated-packet"),
        pytest.param(lambda p: p + p[:5], "truncated packet", id="trailing-garbage"),
        pytest.param(lambda p: p[:2] + b"\x02" + p[3:], "unknown incompat flags", id="flags"),
        pytest.param(lambda p: p[:-1] + bytes([p[-1] ^ 0xFF]), "CRC", id="bad-crc"),
    ],
)
def test_a_defect_anywhere_rejects_the_whole_datagram(
    client: Any, rx: Any, mangle: Any, reason: str
) -> None:
    datagram = b"" if reason == "empty" else _heartbeat(client) + mangle(_ping(client))
    with pytest.raises(BadDatagram, match=reason):
        decode_datagram(rx, datagram)


def test_unknown_message_id_is_rejected(client: Any, rx: Any) -> None:
    packet = bytearray(_heartbeat(client))
    packet[7:10] = (60000).to_bytes(3, "little")  # a message id no dialect has
    with pytest.raises(BadDatagram):
        decode_datagram(rx, bytes(packet))


def test_signed_link_refuses_unsigned_and_accepts_signed(client: Any, rx: Any) -> None:
    tx = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    install_link_signing(tx, rx, KEY)
    assert tx.signing.sign_outgoing
    assert not rx.signing.sign_outgoing
    with pytest.raises(BadDatagram) as refused:
        decode_datagram(rx, _heartbeat(client))
    assert is_signature_rejection(refused.value)
    assert [m.get_type() for m in decode_datagram(rx, _heartbeat(tx))] == ["HEARTBEAT"]


def test_radio_status_may_come_unsigned_on_a_signed_link(client: Any, rx: Any) -> None:
    install_link_signing(mavlink.MAVLink(None), rx, KEY)
    radio = bytes(client.radio_status_encode(200, 190, 100, 0, 0, 0, 0).pack(client))
    assert [m.get_type() for m in decode_datagram(rx, radio)] == ["RADIO_STATUS"]


@pytest.mark.parametrize(
    ("target_component", "other"),
    [
        pytest.param(0, False, id="any"),
        pytest.param(1, False, id="autopilot"),
        pytest.param(191, True, id="other"),
    ],
)
def test_for_other_component(client: Any, target_component: int, other: bool) -> None:
    msg = client.command_long_encode(2, target_component, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    assert for_other_component(msg) is other


def test_message_without_target_component_is_for_everyone(client: Any) -> None:
    assert not for_other_component(client.heartbeat_encode(6, 8, 0, 0, 0, 3))


def test_stats_report_rejections_summed_by_reason() -> None:
    stats = EndpointStats()
    stats.rejected_setpoints_by_reason.update({"non_finite": 2, "out_of_map": 1})
    record = stats.as_dict()
    assert record["rejected_setpoints"] == 3
    assert record["rejected_setpoints_by_reason"] == {"non_finite": 2, "out_of_map": 1}
    assert list(record)[:3] == ["datagrams", "bytes", "parsed"]
