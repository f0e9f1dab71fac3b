"""The request/response side of a vehicle link: commands, message intervals, params, time sync.

COMMAND_LONG and COMMAND_INT are answered with a COMMAND_ACK: the stream commands
(SET_MESSAGE_INTERVAL, REQUEST_MESSAGE, REQUEST_AUTOPILOT_CAPABILITIES) are handled here, the
commands that need the map (``nav_rules``: reposition, orbit, mission start) go to the
navigator, every other command goes to the autopilot. PARAM_* read and write the autopilot's
parameter table with the types and encoding of the flavour (``sitl_mock.params``); TIMESYNC
answers with simulated time, PING echoes.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import common as mavlink

from companion.mavlink_facts import (
    MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
    MAV_CMD_REQUEST_MESSAGE,
    MAV_CMD_SET_MESSAGE_INTERVAL,
    MAV_RESULT_ACCEPTED,
    MAV_RESULT_DENIED,
    MAV_RESULT_UNSUPPORTED,
    MAV_SEVERITY_INFO,
    Flavour,
)
from sitl_mock.autopilot_commands import handle_command
from sitl_mock.effects import CommandOutcome, Effect
from sitl_mock.framing import EndpointStats, for_other_component
from sitl_mock.params import SPECS, decode_set, encode_value
from sitl_mock.streams import StreamSchedule

if TYPE_CHECKING:
    from sitl_mock.autopilot import Autopilot
    from sitl_mock.clock import Clock

_AUTOPILOT_VERSION_ID: int = mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION
_NS_PER_S = 1e9

#: A command needing the map: (p1..p7, COMMAND_INT's frame or None for COMMAND_LONG) → outcome.
NavRule = Callable[[tuple[float, ...], int | None], CommandOutcome]


class CommandService:
    """Answers one vehicle's commands and requests; ``handlers`` maps message type to handler.

    Args:
        send: sends one encoded message to the link's peers (and counts it).
        senders: the telemetry encoders by message id (for REQUEST_MESSAGE).
        on_effects: applies what an autopilot command did (STATUSTEXT, heartbeat, world).
    """

    def __init__(
        self,
        *,
        autopilot: Autopilot,
        clock: Clock,
        mav: Any,
        send: Callable[[Any], None],
        streams: StreamSchedule,
        senders: Mapping[int, Callable[[], None]],
        stats: EndpointStats,
        on_effects: Callable[[Iterable[Effect]], None],
        nav_rules: Mapping[int, NavRule] | None = None,
    ) -> None:
        self._autopilot = autopilot
        self._clock = clock
        self._mav = mav
        self._send = send
        self._streams = streams
        self._senders = senders
        self._stats = stats
        self._on_effects = on_effects
        self._nav_rules = dict(nav_rules or {})
        self._untransmitted: list[str] = []
        self.handlers: dict[str, Callable[[Any], None]] = {
            "COMMAND_LONG": self.on_command_long,
            "COMMAND_INT": self.on_command_int,
            "PARAM_REQUEST_READ": self.on_param_request_read,
            "PARAM_REQUEST_LIST": self.on_param_request_list,
            "PARAM_SET": self.on_param_set,
            "TIMESYNC": self.on_timesync,
            "PING": self.on_ping,
        }

    # -- commands -----------------------------------------------------------------------------

    def on_command_long(self, msg: Any) -> None:
        params = (
            msg.param1,
            msg.param2,
            msg.param3,
            msg.param4,
            msg.param5,
            msg.param6,
            msg.param7,
        )
        self._command(msg, msg.command, params, None)

    def on_command_int(self, msg: Any) -> None:
        params = (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z)
        self._command(msg, msg.command, params, int(msg.frame))

    def _ack(self, msg: Any, command: int, result: int) -> None:
        self._send(
            self._mav.command_ack_encode(
                command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
            )
        )

    def _command(
        self, msg: Any, command: int, params: tuple[float, ...], frame: int | None
    ) -> None:
        if for_other_component(msg):
            self._stats.ignored_other_sysid += 1
            return
        self._stats.commands += 1
        follow_up: Callable[[], None] | None = None
        if command == MAV_CMD_SET_MESSAGE_INTERVAL:
            result = self._streams.set_interval(params[0], params[1], self._clock.wall_s())
        elif command == MAV_CMD_REQUEST_MESSAGE:
            result, follow_up = self._request_message(params[0])
        elif command == MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            result, follow_up = MAV_RESULT_ACCEPTED, self._senders[_AUTOPILOT_VERSION_ID]
        else:
            nav = self._nav_rules.get(command)
            if nav is not None:
                self._autopilot.update(self._clock.sim_s)
                outcome = nav(params, frame)
            else:
                outcome = handle_command(self._autopilot, command, params, self._clock.sim_s)
            self._ack(msg, command, outcome.result)
            self._on_effects(outcome.effects)
            return
        self._ack(msg, command, result)
        if follow_up is not None:
            follow_up()

    def _request_message(self, msg_id: float) -> tuple[int, Callable[[], None] | None]:
        if not math.isfinite(msg_id) or int(msg_id) != msg_id:
            return MAV_RESULT_DENIED, None
        sender = self._senders.get(int(msg_id))
        if sender is None:
            return MAV_RESULT_UNSUPPORTED, None
        return MAV_RESULT_ACCEPTED, sender

    # -- params -------------------------------------------------------------------------------

    def _param_value(self, name: str) -> None:
        params = self._autopilot.params
        names = list(params)
        flavour = self._autopilot.flavour
        spec = SPECS[flavour][name]
        self._send(
            self._mav.param_value_encode(
                name.encode("ascii"),
                encode_value(flavour, spec, params[name]),
                spec.param_type,
                len(names),
                names.index(name),
            )
        )

    def _px4_param_error(self, text: str) -> None:
        if self._autopilot.flavour is Flavour.PX4:
            self._send(self._mav.statustext_encode(MAV_SEVERITY_INFO, text.encode("ascii")[:50]))

    def on_param_request_read(self, msg: Any) -> None:
        names = list(self._autopilot.params)
        if msg.param_index >= 0:
            if msg.param_index < len(names):
                self._param_value(names[msg.param_index])
        elif msg.param_id in self._autopilot.params:
            self._param_value(msg.param_id)

    def on_param_request_list(self, msg: Any) -> None:
        for name in self._autopilot.params:
            self._param_value(name)

    def on_param_set(self, msg: Any) -> None:
        name = msg.param_id
        flavour = self._autopilot.flavour
        spec = SPECS[flavour].get(name)
        if spec is None:
            self._px4_param_error(f"[pm] unknown param: {name}")
            return
        value = decode_set(flavour, spec, float(msg.param_value), int(msg.param_type))
        if value is None and flavour is Flavour.PX4 and msg.param_type != spec.param_type:
            # PX4 refuses a PARAM_SET of the wrong type and sends no PARAM_VALUE.
            self._px4_param_error(f"[pm] param types mismatch param: {name}")
            return
        changed = value is not None and self._autopilot.set_param(name, value)
        if changed and flavour is Flavour.PX4 and name not in self._untransmitted:
            self._untransmitted.append(name)
        self._param_value(name)  # echo the value now in force (the old one if refused)

    def send_untransmitted(self) -> None:
        """PX4 broadcasts a changed parameter once more after the PARAM_SET echo; MAVSDK's
        parameter subscriptions (the failure plugin's SYS_FAILURE_EN) only see that one."""
        for name in self._untransmitted:
            self._param_value(name)
        self._untransmitted.clear()

    # -- time sync, ping ----------------------------------------------------------------------

    def on_timesync(self, msg: Any) -> None:
        if msg.tc1 == 0:
            sim_ns = int(self._clock.sim_s * _NS_PER_S)
            self._send(self._mav.timesync_encode(max(1, sim_ns), msg.ts1))

    def on_ping(self, msg: Any) -> None:
        if msg.target_system == 0 and msg.target_component == 0:
            self._send(
                self._mav.ping_encode(
                    msg.time_usec, msg.seq, msg.get_srcSystem(), msg.get_srcComponent()
                )
            )
