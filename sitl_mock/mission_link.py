"""The mission microservice on the wire: MISSION_* messages in and out of one vehicle.

Decodes what a ground station sends into ``MissionProtocol`` inputs, encodes its replies, and
reports mission progress as PX4 does: MISSION_CURRENT (streamed, and at once on a change) and
MISSION_ITEM_REACHED.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from companion.mavlink_facts import (
    MAV_MISSION_TYPE_MISSION,
    MISSION_STATE_ACTIVE,
    MISSION_STATE_COMPLETE,
    MISSION_STATE_NO_MISSION,
    MISSION_STATE_NOT_STARTED,
)
from sitl_mock.framing import for_other_component
from sitl_mock.mission_protocol import (
    MissionItem,
    MissionProtocol,
    Reply,
    SendAck,
    SendCount,
    SendRequest,
)

if TYPE_CHECKING:
    from sitl_mock.mission_flight import MissionEvent
    from sitl_mock.navigator import Navigator


class MissionLink:
    """``handlers`` maps MISSION_* message types to their handlers."""

    def __init__(self, *, protocol: MissionProtocol, mav: Any, send: Callable[[Any], None]) -> None:
        self.protocol = protocol
        self._mav = mav
        self._send = send
        self.navigator: Navigator | None = None
        self._peer = (0, 0)
        self.handlers: dict[str, Callable[[Any], None]] = {
            "MISSION_COUNT": self.on_count,
            "MISSION_ITEM_INT": self.on_item_int,
            "MISSION_REQUEST_LIST": self.on_request_list,
            "MISSION_REQUEST_INT": self.on_request,
            "MISSION_REQUEST": self.on_request,
            "MISSION_CLEAR_ALL": self.on_clear_all,
            "MISSION_SET_CURRENT": self.on_set_current,
            "MISSION_ACK": self.on_ack,
        }

    def _from(self, msg: Any) -> bool:
        """Whether to answer ``msg`` (it names this autopilot); remembers who asked."""
        if for_other_component(msg):
            return False
        self._peer = (msg.get_srcSystem(), msg.get_srcComponent())
        return True

    def _reply(self, replies: list[Reply]) -> None:
        sysid, compid = self._peer
        for r in replies:
            if isinstance(r, SendRequest):
                msg = self._mav.mission_request_int_encode(sysid, compid, r.seq, r.mission_type)
            elif isinstance(r, SendCount):
                msg = self._mav.mission_count_encode(sysid, compid, r.count, r.mission_type)
            elif isinstance(r, SendAck):
                msg = self._mav.mission_ack_encode(sysid, compid, r.result, r.mission_type)
            else:
                i = r.item
                msg = self._mav.mission_item_int_encode(
                    sysid,
                    compid,
                    i.seq,
                    i.frame,
                    i.command,
                    i.current,
                    i.autocontinue,
                    i.param1,
                    i.param2,
                    i.param3,
                    i.param4,
                    i.x,
                    i.y,
                    i.z,
                    i.mission_type,
                )
            self._send(msg)

    def on_count(self, msg: Any) -> None:
        if self._from(msg):
            self._reply(self.protocol.on_count(int(msg.mission_type), int(msg.count)))

    def on_item_int(self, msg: Any) -> None:
        if not self._from(msg):
            return
        item = MissionItem(
            seq=int(msg.seq),
            frame=int(msg.frame),
            command=int(msg.command),
            current=int(msg.current),
            autocontinue=int(msg.autocontinue),
            param1=float(msg.param1),
            param2=float(msg.param2),
            param3=float(msg.param3),
            param4=float(msg.param4),
            x=int(msg.x),
            y=int(msg.y),
            z=float(msg.z),
            mission_type=int(msg.mission_type),
        )
        self._reply(self.protocol.on_item(item))

    def on_request_list(self, msg: Any) -> None:
        if self._from(msg):
            self._reply(self.protocol.on_request_list(int(msg.mission_type)))

    def on_request(self, msg: Any) -> None:
        if self._from(msg):
            self._reply(self.protocol.on_request(int(msg.mission_type), int(msg.seq)))

    def on_clear_all(self, msg: Any) -> None:
        if self._from(msg):
            self._reply(self.protocol.on_clear_all(int(msg.mission_type)))

    def on_set_current(self, msg: Any) -> None:
        if self._from(msg) and self.navigator is not None:
            self.navigator.set_current(int(msg.seq))

    def on_ack(self, msg: Any) -> None:
        """The client's ACK ends a download; nothing to do (the vehicle keeps no state)."""

    # -- progress ------------------------------------------------------------------------------

    def send_current(self) -> None:
        nav = self.navigator
        plan = self.protocol.plans[MAV_MISSION_TYPE_MISSION]
        total = len(plan)
        current = 0 if nav is None else min(nav.mission_current, max(0, total - 1))
        if total == 0:
            state = MISSION_STATE_NO_MISSION
        elif nav is not None and nav.mission_current >= total:
            state = MISSION_STATE_COMPLETE
        elif nav is not None and nav.mission_started:
            state = MISSION_STATE_ACTIVE
        else:
            state = MISSION_STATE_NOT_STARTED
        self._send(self._mav.mission_current_encode(current, total, state, 0))

    def on_mission_event(self, event: MissionEvent) -> None:
        if event.reached is not None:
            self._send(self._mav.mission_item_reached_encode(event.reached))
        if event.current is not None:
            self.send_current()
