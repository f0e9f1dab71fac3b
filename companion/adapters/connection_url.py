"""Connection URLs for the autopilot link, in the spellings MAVSDK, pymavlink and MAVProxy use."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

from companion.errors import ConfigError

_URL_RE = re.compile(r"^(?P<scheme>udpin|udpout|tcp|tcpout|serial):(?://)?(?P<rest>.+)$")


@dataclass(frozen=True, slots=True)
class Endpoint:
    """A parsed connection URL."""

    scheme: Literal["udpin", "udpout", "tcp", "serial"]
    host: str
    port: int
    device: str = ""
    baud: int = 0


def parse_connection_url(url: str) -> Endpoint:
    """Parse ``udpin:HOST:PORT``, ``udpout:HOST:PORT``, ``tcp:HOST:PORT`` or ``serial:DEV:BAUD``.

    The MAVSDK spellings with ``//`` (``udpin://127.0.0.1:14540``, ``serial:///dev/ttyACM0:57600``)
    and ``tcpout``, and MAVProxy's ``/dev/ttyUSB0,57600`` are accepted.

    Raises:
        ConfigError: anything else (source ``connect``, key ``url``).
    """
    device, comma, baud = url.strip().rpartition(",")
    if comma and device.startswith("/") and baud.isdigit():  # MAVProxy's DEVICE,BAUD
        return parse_connection_url(f"serial:{device}:{baud}")
    match = _URL_RE.match(url.strip())
    if match is None:
        raise ConfigError("connect", "url", f"{url!r}: expected udpin:|udpout:|tcp:|serial: URL")
    scheme, rest = match["scheme"], match["rest"]
    head, sep, tail = rest.rpartition(":")
    if not sep or not tail.isdigit():
        raise ConfigError("connect", "url", f"{url!r}: missing :PORT (or :BAUD)")
    number = int(tail)
    if scheme == "serial":
        if not head or number <= 0:
            raise ConfigError("connect", "url", f"{url!r}: expected serial:DEVICE:BAUD")
        return Endpoint("serial", "", 0, device=head, baud=number)
    if not 0 <= number <= 65535:
        raise ConfigError("connect", "url", f"{url!r}: port {number} out of range")
    host = head or "0.0.0.0"
    if scheme in ("tcp", "tcpout"):
        return Endpoint("tcp", host, number)
    return Endpoint("udpin" if scheme == "udpin" else "udpout", host, number)
