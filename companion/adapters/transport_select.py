"""Which transport a connection URL names (``--connect``, ``companion/adapters/connection_url.py``).

Apart from the transports themselves so that each of them, the TCP server included, depends
only on the ``Receiver`` and ``Transport`` shapes of ``companion/adapters/transports.py``.
"""

from __future__ import annotations

from companion.adapters.connection_url import Endpoint
from companion.adapters.tcp_server import TcpServerTransport
from companion.adapters.transports import SerialTransport, TcpTransport, Transport, UdpTransport

__all__ = ["transport_for"]


def transport_for(endpoint: Endpoint) -> Transport:
    """The transport a parsed connection URL names.

    Raises:
        ConfigError: a serial baud rate this platform does not have.
    """
    if endpoint.scheme == "serial":
        return SerialTransport(endpoint.device, endpoint.baud)
    if endpoint.scheme == "tcp":
        return TcpTransport(endpoint.host, endpoint.port)
    if endpoint.scheme == "tcpin":
        return TcpServerTransport(endpoint.host, endpoint.port)
    return UdpTransport(endpoint.host, endpoint.port, listen=endpoint.scheme == "udpin")
