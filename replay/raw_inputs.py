"""The inputs of a companion's decisions, rebuilt from its raw logs with the live code.

Telemetry: every packet its tlog says came from the vehicle goes through a ``MavlinkSession``
(the companion's own sans-I/O session: decoder, source lock, ``fold``, ``obstacle_scan``), in
file order, so the positions and obstacle scans are what the live link made of the same bytes.
Peer traffic: the traffic log's lines, in order, with what this tracker published per tick.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

from companion.adapters.tlog import Direction, TlogCorrupt, read_tlog
from companion.adapters.traffic_log import TrafficEntry, read_traffic
from companion.core.geometry import GridFrame, Point
from companion.core.grid import Cell
from companion.protocol.mavlink_session import MavlinkSession
from companion.protocol.sensing import ObstacleScan, TargetSighting
from replay.run_folder import CompanionFolder


@dataclass
class Telemetry:
    """What the vehicle said, as the companion's session understood it.

    Attributes:
        positions: own position (cells) by LOCAL_POSITION_NED ``time_boot_ms``.
        position_order: the index, among ``scans`` boundaries, of each position sample: the
            number of scans received before it.
        scans: the obstacle scans, in receive order.
        sightings: the ADS-B target sightings, in receive order.
        records: tlog records read (both directions).
        corrupt: the error that stopped the reading, if the tlog is damaged.
    """

    positions: dict[int, Point] = field(default_factory=dict)
    position_order: dict[int, int] = field(default_factory=dict)
    scans: list[ObstacleScan] = field(default_factory=list)
    sightings: list[TargetSighting] = field(default_factory=list)
    records: int = 0
    corrupt: TlogCorrupt | None = None

    def sensed_before(self, time_ms: int | None) -> set[Cell]:
        """Every obstacle cell scanned before the position sample of ``time_ms`` arrived (all
        of them for None or a sample not in the log)."""
        count = len(self.scans) if time_ms is None else self.position_order.get(time_ms)
        if count is None:
            count = len(self.scans)
        cells: set[Cell] = set()
        for scan in self.scans[:count]:
            cells |= scan.cells
        return cells


def telemetry(folder: CompanionFolder, frame: GridFrame) -> Telemetry:
    """Positions and scans from ``folder``'s tlog (up to a damaged record, if any)."""
    session = MavlinkSession(folder.sysid, frame=frame, learn_frame=True)
    found = Telemetry()
    try:
        for record in read_tlog(folder.tlog):
            found.records += 1
            if record.direction is not Direction.FROM_VEHICLE:
                continue
            for out in session.receive(record.packet, record.time_s, datagram=True):
                if isinstance(out, ObstacleScan):
                    found.scans.append(out)
                elif isinstance(out, TargetSighting):
                    found.sightings.append(out)
            state = session.state
            t = state.position_time_ms
            if t is not None and state.position_ned is not None and t not in found.positions:
                found.positions[t] = frame.ned_to_point(state.position_ned)
                found.position_order[t] = len(found.scans)
    except TlogCorrupt as exc:
        found.corrupt = exc
    return found


@dataclass(frozen=True, slots=True)
class Published:
    """What this tracker published with one decision: its state message's role and planner."""

    line: int
    role: str
    planner: str
    step: int | None


@dataclass
class Traffic:
    """The peer traffic of one companion.

    Attributes:
        published: its own state messages, one per decision, in order.
        heard_from: the peers whose state messages it kept, with the first line of each.
        inbound: every kept inbound payload by ``(topic, sysid, epoch, seq)``.
        lines: lines read.
    """

    published: list[Published] = field(default_factory=list)
    heard_from: dict[int, int] = field(default_factory=dict)
    inbound: dict[tuple[str, int, int, int], dict[str, object]] = field(default_factory=dict)
    lines: int = 0


def traffic(folder: CompanionFolder) -> Traffic:
    """The traffic log's state messages (an empty record without a log)."""
    found = Traffic()
    if not folder.traffic.is_file():
        return found

    def counted() -> Iterator[TrafficEntry]:
        for entry in read_traffic(folder.traffic):
            found.lines += 1
            yield entry

    for entry in counted():
        payload = entry.payload
        if not isinstance(payload, dict):
            continue
        key = (entry.topic, payload.get("sysid"), payload.get("epoch"), payload.get("seq"))
        if (
            entry.direction == "in"
            and entry.drop is None
            and all(isinstance(k, int) for k in key[1:])
        ):
            found.inbound.setdefault(key, payload)  # type: ignore[arg-type]
        if not entry.topic.endswith("/state"):
            continue
        sysid = payload.get("sysid")
        if entry.direction == "out":
            step = payload.get("step")
            found.published.append(
                Published(
                    entry.line,
                    str(payload.get("role")),
                    str(payload.get("planner")),
                    step if isinstance(step, int) else None,
                )
            )
        elif entry.drop is None and isinstance(sysid, int):
            found.heard_from.setdefault(sysid, entry.line)
    return found
