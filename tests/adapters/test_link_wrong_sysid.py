"""A companion started with the wrong ``--sysid`` is told so, not "HEARTBEAT: no answer"."""

from __future__ import annotations

import asyncio

import looptime
import pytest
from pymavlink.dialects.v20 import common as mavlink

from companion.adapters.mavlink_link import MavlinkLink
from companion.adapters.transports import Receiver, memory_pair
from companion.cli import explain
from companion.errors import LinkTimeout, WrongSysid
from companion.exit_codes import ExitCode


def _in_virtual_time(seconds_s: float, heard: tuple[int, ...], autopilot: int) -> BaseException:
    """Listen as sysid 2 for ``seconds_s`` while autopilots ``heard`` beat at 1 Hz."""

    async def scenario() -> BaseException:
        ours, theirs = memory_pair(("udpin:127.0.0.1:14541", "vehicles"))
        await theirs.open(Receiver(lambda _d, _s: True, lambda _r: None, lambda _r: None))
        senders = [mavlink.MAVLink(None, srcSystem=s, srcComponent=1) for s in heard]

        async def beat() -> None:
            while True:
                for mav in senders:
                    msg = mav.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, autopilot, 0, 0, 3)
                    theirs.send(msg.pack(mav))
                await asyncio.sleep(1.0)

        async with MavlinkLink(ours, 2) as link, asyncio.TaskGroup() as tg:
            task = tg.create_task(beat())
            try:
                await link.wait_heartbeat(seconds_s)
            except LinkTimeout as exc:
                return exc
            finally:
                task.cancel()
        raise AssertionError("a heartbeat from sysid 2 was heard")

    loop = looptime.new_event_loop(start=0.0, noop_cycles=1)
    try:
        return loop.run_until_complete(scenario())
    finally:
        loop.close()


@pytest.mark.parametrize(
    ("heard", "names"),
    [pytest.param((1,), "sysid 1", id="one"), pytest.param((1, 3), "sysid 1, 3", id="two")],
)
def test_heartbeats_from_other_sysids_name_the_mismatch(heard: tuple[int, ...], names: str) -> None:
    error = _in_virtual_time(3.0, heard, mavlink.MAV_AUTOPILOT_PX4)
    assert isinstance(error, WrongSysid)
    assert error.heard == list(heard)
    code, message = explain(error)
    assert code is ExitCode.NO_AUTOPILOT
    assert message == (
        f"error: no autopilot with sysid 2 on udpin:127.0.0.1:14541; heard {names} — wrong --sysid?"
    )


@pytest.mark.parametrize(
    ("heard", "autopilot"),
    [
        pytest.param((), mavlink.MAV_AUTOPILOT_PX4, id="silence"),
        pytest.param((255,), mavlink.MAV_AUTOPILOT_INVALID, id="only-a-ground-station"),
    ],
)
def test_silence_is_still_no_answer(heard: tuple[int, ...], autopilot: int) -> None:
    error = _in_virtual_time(3.0, heard, autopilot)
    assert type(error) is LinkTimeout
    assert explain(error) == (
        ExitCode.NO_AUTOPILOT,
        "error: autopilot unreachable: HEARTBEAT: no answer within 3 s",
    )
