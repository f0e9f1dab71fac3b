"""Playback: a run's tlogs, as the vehicles sent them, to a ground station's port.

Only what a vehicle sent is played (a GCS must not see our setpoints as if they came from the
air): in our own logs the direction our writer stored (``companion.adapters.tlog``), in any
tlog the sender (a GCS's sysid 255, a mission planner's or an onboard computer's component
ids are left out). Messages the common dialect does not know are skipped and counted. A
playback can hold at every mode change and STATUSTEXT (``pause_s``). Several
tlogs (a fleet) are merged by timestamp. A damaged tlog plays up to the damage; the error names
its byte offset.
"""

from __future__ import annotations

import heapq
import socket
import time
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from companion.adapters.run_manifest import MANIFEST_FILE
from companion.adapters.tlog import Direction, TlogCorrupt, TlogRecord, read_tlog
from companion.mavlink_facts import (
    MAV_COMP_ID_ONBOARD_COMPUTER,
    MAV_MODE_FLAG_SAFETY_ARMED,
    flavour_of,
    mode_name,
)

#: A ground station's usual sysid, and the component ids that are not a vehicle's.
GCS_SYSID = 255
MISSIONPLANNER_COMPID = 190
NOT_VEHICLE_COMPIDS = frozenset({MISSIONPLANNER_COMPID, MAV_COMP_ID_ONBOARD_COMPUTER})
DEFAULT_URL = "udpout:127.0.0.1:14550"


class PlaybackError(ValueError):
    """A bad endpoint URL or a source with nothing to play."""


@dataclass
class PlaybackStats:
    """What a playback did.

    Attributes:
        sent: packets sent, by message type.
        skipped: records not played, by reason.
        errors: damaged tlogs (each played up to its damage).
        events: the events played (``EventWatch``), in order.
        first_s, last_s: the tlog times of the first and last packet sent.
        wall_s: how long the sending took.
    """

    sent: Counter[str] = field(default_factory=Counter)
    skipped: Counter[str] = field(default_factory=Counter)
    errors: list[TlogCorrupt] = field(default_factory=list)
    events: list[str] = field(default_factory=list)
    first_s: float | None = None
    last_s: float | None = None
    wall_s: float = 0.0

    @property
    def packets(self) -> int:
        return sum(self.sent.values())

    def text(self) -> str:
        span = 0.0 if self.first_s is None or self.last_s is None else self.last_s - self.first_s
        rate = self.packets / self.wall_s if self.wall_s > 0 else 0.0
        lines = [
            f"played {self.packets} packets, {span:.1f} s of log in {self.wall_s:.1f} s "
            f"({rate:.0f} messages/s)"
        ]
        if self.skipped:
            lines.append(
                "skipped: " + ", ".join(f"{k} {v}" for k, v in sorted(self.skipped.items()))
            )
        lines += [f"error: {e}" for e in self.errors]
        return "\n".join(lines)


def _is_ours(path: Path) -> bool:
    return (path.parent / MANIFEST_FILE).is_file()


def vehicle_records(
    path: Path, stats: PlaybackStats, sysids: frozenset[int] | None = None
) -> Iterator[TlogRecord]:
    """The records of one tlog a vehicle sent; a damaged log ends at its damage (in ``stats``)."""
    ours = _is_ours(path)
    try:
        for record in read_tlog(path):
            m = record.message
            if m is None:
                stats.skipped["not understood"] += 1
            elif ours and record.direction is not Direction.FROM_VEHICLE:
                stats.skipped["sent to the vehicle"] += 1
            elif m.get_srcSystem() == GCS_SYSID or m.get_srcComponent() in NOT_VEHICLE_COMPIDS:
                stats.skipped["not from a vehicle"] += 1
            elif sysids is not None and m.get_srcSystem() not in sysids:
                stats.skipped["other vehicle"] += 1
            else:
                yield record
    except TlogCorrupt as exc:
        stats.errors.append(exc)


def merged(
    paths: Sequence[Path], stats: PlaybackStats, sysids: frozenset[int] | None = None
) -> Iterator[TlogRecord]:
    """Every vehicle-sent record of ``paths``, merged by timestamp."""
    return heapq.merge(*(vehicle_records(p, stats, sysids) for p in paths), key=lambda r: r.usec)


class Sink:
    """Where packets go: ``udpout:HOST:PORT`` (or ``udp:``) or ``tcp:HOST:PORT`` (we connect)."""

    def __init__(self, url: str, connect_timeout_s: float = 5.0) -> None:
        scheme, _, rest = url.partition(":")
        host, _, port_text = rest.rpartition(":")
        if scheme not in ("udp", "udpout", "tcp") or not host or not port_text.isdigit():
            raise PlaybackError(f"{url}: want udpout:HOST:PORT or tcp:HOST:PORT")
        self.address = (host, int(port_text))
        self.stream = scheme == "tcp"
        if self.stream:
            self.socket = socket.create_connection(self.address, timeout=connect_timeout_s)
        else:
            self.socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def send(self, packet: bytes) -> None:
        if self.stream:
            self.socket.sendall(packet)
        else:
            self.socket.sendto(packet, self.address)

    def close(self) -> None:
        self.socket.close()


class EventWatch:
    """Spots the events a playback pauses at: a vehicle's mode or arming changes (HEARTBEAT
    ``base_mode``/``custom_mode``, the first heartbeat excepted) and every STATUSTEXT."""

    def __init__(self) -> None:
        self._modes: dict[int, tuple[int, int]] = {}

    def event(self, record: TlogRecord) -> str | None:
        m = record.message
        if m is None:
            return None
        kind = m.get_type()
        if kind == "STATUSTEXT":
            return f"uav {m.get_srcSystem()}: {m.text}"
        if kind != "HEARTBEAT" or m.get_srcComponent() != 1:
            return None
        mode = (m.base_mode, m.custom_mode)
        before = self._modes.get(m.get_srcSystem())
        self._modes[m.get_srcSystem()] = mode
        if before is None or before == mode:
            return None
        flavour = flavour_of(m.autopilot)

        def shown(base_mode: int, custom_mode: int) -> str:
            armed = " armed" if base_mode & MAV_MODE_FLAG_SAFETY_ARMED else ""
            return f"{mode_name(flavour, custom_mode)}{armed}"

        return f"uav {m.get_srcSystem()}: {shown(*before)} -> {shown(*mode)}"


def play(
    paths: Sequence[Path],
    send: Callable[[bytes], None],
    *,
    speed: float = 1.0,
    from_s: float = 0.0,
    to_s: float | None = None,
    sysids: frozenset[int] | None = None,
    pause_s: float = 0.0,
    on_event: Callable[[str], None] | None = None,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> PlaybackStats:
    """Send the vehicles' packets of ``paths`` at ``speed`` times the pace they were logged.

    Args:
        from_s, to_s: the window to play, seconds after the first record of the merged logs.
        sysids: only these vehicles (all when None).
        pause_s: wall seconds to hold after each event (``EventWatch``), so a watcher sees it.
        on_event: told each event played (a line of text).

    Raises:
        PlaybackError: a speed that is not positive.
    """
    if not speed > 0:
        raise PlaybackError(f"--speed must be > 0, got {speed}")
    if not pause_s >= 0:
        raise PlaybackError(f"--pause-at-events must be >= 0, got {pause_s}")
    events = EventWatch()
    stats = PlaybackStats()
    start_usec: int | None = None
    wall0 = 0.0
    first_played_usec: int | None = None
    began = clock()
    for record in merged(paths, stats, sysids):
        if start_usec is None:
            start_usec = record.usec
        at_s = (record.usec - start_usec) / 1e6
        if at_s < from_s:
            continue
        if to_s is not None and at_s > to_s:
            break
        if first_played_usec is None:
            first_played_usec, wall0 = record.usec, clock()
        due = wall0 + (record.usec - first_played_usec) / 1e6 / speed
        wait = due - clock()
        if wait > 0:
            sleep(wait)
        send(record.packet)
        event = events.event(record)
        if event is not None:
            stats.events.append(event)
            if on_event is not None:
                on_event(event)
            if pause_s > 0:
                sleep(pause_s)
                wall0 += pause_s  # the rest of the log keeps its pace after the pause
        assert record.message is not None
        stats.sent[record.message.get_type()] += 1
        stats.first_s = stats.first_s if stats.first_s is not None else record.time_s
        stats.last_s = record.time_s
    stats.wall_s = clock() - began
    return stats
