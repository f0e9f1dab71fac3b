"""A serial MAVLink link (telemetry radio, USB to the flight controller) on asyncio.

pyserial is not needed on POSIX: the device is opened non-blocking, switched to raw 8N1 at the
requested baud with ``termios``, and driven by asyncio's pipe transports (which accept character
devices), so reads never block the loop and writes are buffered by the transport. Flow control
is off and the modem lines are ignored (CLOCAL), as flight controllers and SiK radios expect.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import sys
from collections.abc import Callable
from typing import IO, Any

from companion.errors import LinkError

#: Bytes the write transport may buffer before writes are refused (at 57 600 baud ~ 9 s).
WRITE_BUFFER_LIMIT_BYTES = 64 * 1024


def termios_speed(baud: int) -> int:
    """The termios speed constant for a baud rate.

    Raises:
        ValueError: the platform has no such standard rate.
    """
    import termios  # POSIX only; imported here so the module loads everywhere

    speed = getattr(termios, f"B{baud}", None)
    if not isinstance(speed, int):
        raise ValueError(f"{baud} is not a standard baud rate on this platform")
    return speed


def configure_raw(fd: int, baud: int) -> None:
    """Raw 8N1, no flow control, local line, ``baud`` both ways, reads return what is there.

    Raises:
        OSError: ``fd`` is not a terminal (termios' own error carries errno and text).
        ValueError: an unknown baud rate.
    """
    import termios

    speed = termios_speed(baud)
    try:
        _configure(termios, fd, speed)
    except termios.error as exc:
        raise OSError(*exc.args) from exc


def _configure(termios: Any, fd: int, speed: int) -> None:
    iflag, oflag, cflag, lflag, _ispeed, _ospeed, cc = termios.tcgetattr(fd)
    # the same bits as cfmakeraw (tty.cfmakeraw exists only from Python 3.12)
    iflag &= ~(
        termios.IGNBRK
        | termios.BRKINT
        | termios.PARMRK
        | termios.ISTRIP
        | termios.INLCR
        | termios.IGNCR
        | termios.ICRNL
        | termios.IXON
        | termios.IXOFF
    )
    oflag &= ~termios.OPOST
    lflag &= ~(termios.ECHO | termios.ECHONL | termios.ICANON | termios.ISIG | termios.IEXTEN)
    cflag &= ~(termios.CSIZE | termios.PARENB | termios.CSTOPB | getattr(termios, "CRTSCTS", 0))
    cflag |= termios.CS8 | termios.CREAD | termios.CLOCAL
    cc = list(cc)
    cc[termios.VMIN] = 0
    cc[termios.VTIME] = 0
    termios.tcsetattr(fd, termios.TCSANOW, [iflag, oflag, cflag, lflag, speed, speed, cc])


class _Reader(asyncio.Protocol):
    def __init__(self, port: SerialPort) -> None:
        self._port = port

    def data_received(self, data: bytes) -> None:
        self._port.on_bytes(data)

    def eof_received(self) -> bool | None:
        self._port.lost("serial device closed")
        return None

    def connection_lost(self, exc: Exception | None) -> None:
        # EIO when a USB adapter is unplugged or the other end of a pty goes away
        self._port.lost(f"serial device lost: {exc}" if exc else "serial device closed")


class _Writer(asyncio.BaseProtocol):
    def connection_lost(self, exc: Exception | None) -> None:
        pass  # the reader reports the loss; a write error alone must not report it twice


class SerialPort:
    """One open serial device.

    Args:
        device: the device path, e.g. ``/dev/ttyACM0`` or ``/dev/serial/by-id/...``.
        baud: a standard baud rate.
        on_bytes: called with every chunk read.
        on_lost: called once with a reason when the device goes away (not on ``close``).
    """

    def __init__(
        self,
        device: str,
        baud: int,
        on_bytes: Callable[[bytes], object],
        on_lost: Callable[[str], None],
    ) -> None:
        self.device = device
        self.baud = baud
        self.on_bytes = on_bytes
        self._on_lost = on_lost
        self._read: asyncio.ReadTransport | None = None
        self._write: asyncio.WriteTransport | None = None
        self._files: list[IO[bytes]] = []
        self._closing = False
        self._lost_reported = False

    async def open(self) -> None:
        """Open and configure the device and start reading.

        Raises:
            LinkError: no such device, no permission, not a terminal, or an unknown baud rate.
        """
        if sys.platform == "win32":
            raise LinkError(f"serial:{self.device}: serial links need a POSIX system")
        loop = asyncio.get_running_loop()
        try:
            fd = os.open(self.device, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        except OSError as exc:
            raise LinkError(f"cannot open serial device {self.device}: {exc.strerror}") from exc
        try:
            configure_raw(fd, self.baud)
        except (OSError, ValueError) as exc:
            os.close(fd)
            reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
            raise LinkError(f"cannot use serial device {self.device}: {reason}") from exc
        reader = os.fdopen(fd, "rb", buffering=0)
        self._files.append(reader)
        try:
            writer = os.fdopen(os.dup(fd), "wb", buffering=0)
            self._files.append(writer)
            self._read, _ = await loop.connect_read_pipe(lambda: _Reader(self), reader)
            self._write, _ = await loop.connect_write_pipe(_Writer, writer)
        except (OSError, ValueError) as exc:
            self.close()
            raise LinkError(f"cannot use serial device {self.device}: {exc}") from exc

    def write(self, data: bytes) -> bool:
        """Queue bytes for the device; False if it is closed or the buffer is full."""
        transport = self._write
        if transport is None or transport.is_closing():
            return False
        if transport.get_write_buffer_size() > WRITE_BUFFER_LIMIT_BYTES:
            return False  # a radio slower than our stream: drop rather than grow without bound
        transport.write(data)
        return True

    def lost(self, reason: str) -> None:
        if self._closing or self._lost_reported:
            return
        self._lost_reported = True
        self._on_lost(reason)

    def close(self) -> None:
        """Stop reading and writing and release the device (idempotent)."""
        self._closing = True
        # abort, not close: both leave the selector now, so closing the files below is safe
        if self._read is not None:
            self._read.close()
        if self._write is not None:
            self._write.abort()
        self._read = self._write = None
        # transports close their file objects; these catch the ones never handed over
        for f in self._files:
            with contextlib.suppress(OSError):
                f.close()
        self._files.clear()
