"""The peer broker's address: ``mqtt://[user:pass@]host[:port]``."""

from __future__ import annotations

import urllib.parse
from dataclasses import dataclass

from companion.errors import ConfigError

#: The MQTT port when a URL names none.
DEFAULT_MQTT_PORT = 1883


@dataclass(frozen=True, slots=True)
class BrokerAddress:
    """A parsed ``mqtt://[user:pass@]host:port`` URL."""

    host: str
    port: int
    username: str | None = None
    password: str | None = None


def parse_broker_url(url: str) -> BrokerAddress:
    """Parse an ``mqtt://`` broker URL (port defaults to 1883).

    Raises:
        ConfigError: not an ``mqtt://`` URL (source ``broker``, key ``url``).
    """
    parts = urllib.parse.urlsplit(url)
    if parts.scheme != "mqtt" or not parts.hostname:
        raise ConfigError("broker", "url", f"{url!r}: expected mqtt://HOST[:PORT]")
    try:
        port = parts.port or DEFAULT_MQTT_PORT
    except ValueError as exc:
        raise ConfigError("broker", "url", f"{url!r}: {exc}") from exc
    return BrokerAddress(parts.hostname, port, parts.username, parts.password)
