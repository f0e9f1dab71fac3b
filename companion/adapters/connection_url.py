"""Connection URLs for the autopilot link, in the spellings pymavlink, MAVProxy and MAVSDK use.

Without ``//``, pymavlink's ``mavutil.mavlink_connection`` (2.4.50) meanings: ``udp:`` and
``udpin:`` listen on HOST:PORT (``udp:`` is opened with ``input=True``, the default),
``udpout:`` sends to HOST:PORT, ``tcp:`` connects to a TCP server, ``tcpin:`` is one; a serial
device is MAVProxy's ``DEVICE,BAUD`` or a bare ``/dev/...`` path (pymavlink's default 115200 baud),
or ``serial:DEVICE:BAUD``.

With ``//``, MAVSDK's (``CliArg::parse``, MAVSDK 2 and later; MAVSDK-Python 4): ``udpin://`` and
``tcpin://`` listen, ``udpout://`` and ``tcpout://`` send / connect (never to 0.0.0.0), and the
deprecated ``udp://`` and ``tcp://`` listen when HOST is empty or 0.0.0.0 (``udp://:14540``) and
send / connect to any other HOST; ``serial://DEVICE:BAUD``. docs/architecture.md §6.1 lists them.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

from companion.errors import ConfigError

Scheme = Literal["udpin", "udpout", "tcp", "tcpin", "serial"]

#: What the error names when a URL is not one of these.
ACCEPTED_FORMS = (
    "udp:|udpin:|udpout:|tcp:|tcpin:HOST:PORT, serial:DEVICE:BAUD, DEVICE,BAUD,"
    " or MAVSDK's udp://|udpin://|udpout://|tcp://|tcpin://|tcpout://HOST:PORT,"
    " serial://DEVICE:BAUD"
)
#: pymavlink's default serial speed (``mavutil.mavlink_connection(baud=115200)``).
DEFAULT_BAUD = 115200
#: A host that means every interface: one can listen on it, never send to it.
ANY_HOST = "0.0.0.0"

_URL_RE = re.compile(r"^(?P<scheme>[a-z_]+):(?P<slashes>//)?(?P<rest>.*)$")
#: pymavlink / MAVProxy schemes (no ``//``); ``tcpout:`` is rust-mavlink's, kept as before.
_PLAIN: dict[str, Scheme] = {
    "udp": "udpin",
    "udpin": "udpin",
    "udpout": "udpout",
    "tcp": "tcp",
    "tcpout": "tcp",
    "tcpin": "tcpin",
    "serial": "serial",
}
#: MAVSDK schemes (``//``); ``udp`` and ``tcp`` depend on the host, see ``_by_host``.
_MAVSDK: dict[str, Scheme] = {
    "udpin": "udpin",
    "udpout": "udpout",
    "tcpin": "tcpin",
    "tcpout": "tcp",
    "serial": "serial",
}
_BY_HOST: dict[str, tuple[Scheme, Scheme]] = {"udp": ("udpin", "udpout"), "tcp": ("tcpin", "tcp")}


@dataclass(frozen=True, slots=True)
class Endpoint:
    """A parsed connection URL: ``udpin``/``tcpin`` listen, ``udpout``/``tcp`` send/connect."""

    scheme: Scheme
    host: str
    port: int
    device: str = ""
    baud: int = 0


def _refuse(url: str, why: str) -> ConfigError:
    return ConfigError("connect", "url", f"{url!r}: {why}; expected {ACCEPTED_FORMS}")


def _serial(url: str, rest: str) -> Endpoint:
    device, sep, baud = rest.rpartition(":")
    if not sep or not device or not baud.isdigit() or int(baud) <= 0:
        raise _refuse(url, "expected serial:DEVICE:BAUD")
    return Endpoint("serial", "", 0, device=device, baud=int(baud))


def parse_connection_url(url: str) -> Endpoint:
    """Parse a connection URL in a pymavlink, MAVProxy or MAVSDK spelling (module docstring).

    Raises:
        ConfigError: anything else (source ``connect``, key ``url``); the message names the
            accepted forms.
    """
    text = url.strip()
    device, comma, baud = text.rpartition(",")
    if comma and device.startswith("/") and baud.isdigit():  # MAVProxy's DEVICE,BAUD
        return _serial(url, f"{device}:{baud}")
    if text.startswith("/") and ":" not in text:  # pymavlink's bare device path
        return Endpoint("serial", "", 0, device=text, baud=DEFAULT_BAUD)
    match = _URL_RE.match(text)
    if match is None:
        raise _refuse(url, "not a connection URL")
    name, rest = match["scheme"], match["rest"]
    mavsdk = match["slashes"] is not None
    table = _MAVSDK if mavsdk else _PLAIN
    if name not in table and not (mavsdk and name in _BY_HOST):
        raise _refuse(url, f"unknown scheme {name}{'://' if mavsdk else ':'}")
    if table.get(name) == "serial":
        return _serial(url, rest)
    head, sep, tail = rest.rpartition(":")
    if not sep or not tail.isdigit():
        raise _refuse(url, "missing :PORT")
    port = int(tail)
    if not 0 <= port <= 65535:  # 0: listen on any free port
        raise _refuse(url, f"port {port} out of range")
    host = head or ANY_HOST
    if mavsdk and name in _BY_HOST:
        listen, send = _BY_HOST[name]
        scheme = listen if host == ANY_HOST else send
    else:
        scheme = table[name]
    if scheme in ("udpout", "tcp") and (host == ANY_HOST or port == 0):
        raise _refuse(url, f"{scheme} needs the address to send to, not {host}:{port}")
    return Endpoint(scheme, host, port)
