"""Connection URL parsing and the error tree (no sockets)."""

from __future__ import annotations

import pytest

from companion.adapters.broker_url import BrokerAddress, parse_broker_url
from companion.adapters.connection_url import Endpoint, parse_connection_url
from companion.core import mission, mission_loader
from companion.errors import (
    COMPANION_ERRORS,
    BusError,
    CommandRejected,
    CompanionError,
    ConfigError,
    LinkError,
    LinkLost,
    LinkTimeout,
    ProtocolError,
)


@pytest.mark.parametrize(
    ("url", "expected"),
    [
        # pymavlink's mavutil.mavlink_connection / MAVProxy --master spellings
        pytest.param("udpin:127.0.0.1:14541", Endpoint("udpin", "127.0.0.1", 14541), id="udpin"),
        pytest.param("udpin::14540", Endpoint("udpin", "0.0.0.0", 14540), id="udpin-no-host"),
        pytest.param("udp:127.0.0.1:14540", Endpoint("udpin", "127.0.0.1", 14540), id="udp-listens"),
        pytest.param("udp:0.0.0.0:14550", Endpoint("udpin", "0.0.0.0", 14550), id="udp-any"),
        pytest.param("udpout:10.0.0.2:14550", Endpoint("udpout", "10.0.0.2", 14550), id="udpout"),
        pytest.param("tcp:127.0.0.1:5760", Endpoint("tcp", "127.0.0.1", 5760), id="tcp-connects"),
        pytest.param("tcpin:0.0.0.0:5760", Endpoint("tcpin", "0.0.0.0", 5760), id="tcpin-listens"),
        pytest.param("serial:/dev/ttyACM0:57600", Endpoint("serial", "", 0, "/dev/ttyACM0", 57600), id="serial"),
        pytest.param("/dev/serial0,115200", Endpoint("serial", "", 0, "/dev/serial0", 115200), id="mavproxy-serial"),
        pytest.param("/dev/ttyUSB0", Endpoint("serial", "", 0, "/dev/ttyUSB0", 115200), id="bare-device"),
        # MAVSDK's CliArg spellings
        pytest.param("udp://:14540", Endpoint("udpin", "0.0.0.0", 14540), id="mavsdk-udp-listens"),
        pytest.param("udp://0.0.0.0:14540", Endpoint("udpin", "0.0.0.0", 14540), id="mavsdk-udp-any"),
        pytest.param("udp://10.0.0.2:14550", Endpoint("udpout", "10.0.0.2", 14550), id="mavsdk-udp-host-sends"),
        pytest.param("udpin://0.0.0.0:14540", Endpoint("udpin", "0.0.0.0", 14540), id="mavsdk-udpin"),
        pytest.param("udpout://127.0.0.1:14550", Endpoint("udpout", "127.0.0.1", 14550), id="mavsdk-udpout"),
        pytest.param("tcp://127.0.0.1:5760", Endpoint("tcp", "127.0.0.1", 5760), id="mavsdk-tcp-connects"),
        pytest.param("tcp://:5760", Endpoint("tcpin", "0.0.0.0", 5760), id="mavsdk-tcp-listens"),
        pytest.param("tcpin://0.0.0.0:5760", Endpoint("tcpin", "0.0.0.0", 5760), id="mavsdk-tcpin"),
        pytest.param("tcpout://127.0.0.1:5760", Endpoint("tcp", "127.0.0.1", 5760), id="mavsdk-tcpout"),
        pytest.param("serial:///dev/ttyUSB0:921600", Endpoint("serial", "", 0, "/dev/ttyUSB0", 921600), id="mavsdk-serial"),
    ],
)  # fmt: skip
def test_connection_urls(url: str, expected: Endpoint) -> None:
    assert parse_connection_url(url) == expected


@pytest.mark.parametrize(
    "url",
    [
        pytest.param("bogus://x:1", id="scheme"),
        pytest.param("http://127.0.0.1:14540", id="http"),
        pytest.param("udpbcast:255.255.255.255:14550", id="broadcast"),
        pytest.param("udpin:127.0.0.1", id="no-port"),
        pytest.param("udpin:127.0.0.1:99999", id="port-range"),
        pytest.param("udpout://0.0.0.0:14550", id="udpout-to-any"),
        pytest.param("tcpout://:5760", id="tcpout-no-host"),
        pytest.param("serial::57600", id="no-device"),
        pytest.param("serial:///dev/ttyUSB0", id="no-baud"),
        pytest.param("", id="empty"),
    ],
)
def test_bad_connection_urls_name_the_accepted_forms(url: str) -> None:
    with pytest.raises(ConfigError) as info:
        parse_connection_url(url)
    assert (info.value.source, info.value.key) == ("connect", "url")
    message = str(info.value)
    assert "\n" not in message
    for form in ("udp:", "tcpin:", "udp://", "serial://"):
        assert form in message


def test_broker_urls() -> None:
    assert parse_broker_url("mqtt://127.0.0.1:1884") == BrokerAddress("127.0.0.1", 1884)
    assert parse_broker_url("mqtt://u:p@broker") == BrokerAddress("broker", 1883, "u", "p")
    with pytest.raises(ConfigError, match="mqtt://"):
        parse_broker_url("http://127.0.0.1:1883")


def test_error_tree() -> None:
    assert ConfigError is mission.ConfigError  # one class: `except ConfigError` catches both
    for cls in (LinkError, CommandRejected, BusError, ProtocolError):
        assert issubclass(cls, CompanionError)
    assert issubclass(LinkTimeout, LinkError)
    assert issubclass(LinkLost, LinkError)
    err = CommandRejected(176, 2, "MAV_RESULT_DENIED")
    assert (err.command, err.result, err.reason) == (176, 2, "MAV_RESULT_DENIED")
    assert LinkTimeout("HEARTBEAT", 3.0).timeout_s == 3.0
    with pytest.raises(COMPANION_ERRORS):
        mission_loader.parse_mission("not toml [", source="x.toml")
