"""Whole flights in one process, in virtual time: the companion as the command wires it, the
mock's vehicles over in-memory MAVLink pairs, the peers over a MemoryBus.

Each failure branch of the flight (outage, link loss, mode taken away, disarm in flight, a
collision, escape, timeout, a crashed task) has a flight here that takes it; each runs in well
under a second of wall time whatever the machine's load.
"""

from __future__ import annotations

import asyncio
import json
import math
import time
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from companion.adapters.setpoint_streamer import SetpointStreamer
from companion.core.mission_loader import load_mission, shipped_missions_dir
from companion.core.outcome import Outcome
from companion.errors import LinkTaskFailed
from sitl_mock.check import check_run
from tests.companion.live import mode_changes, tlog_messages, truth_summary
from tests.flight.kit import InProcessFleet, in_virtual_time

MISSIONS = shipped_missions_dir()
PX4_HOLD = (4, 3)
#: A companion declares a capture a margin inside the radius, on telemetry a message old: it
#: may see it one step after the world did (docs/run-folders.md).
LIVE_CAPTURE_LAG_STEPS = 1  # AUTO.LOITER: DO_SET_MODE custom main/sub mode


def _result(folder: Path) -> dict[str, Any]:
    data: dict[str, Any] = json.loads((folder / "result.json").read_text())
    return data


def _assert_folder_valid(folder: Path, mission_path: Path | None = None) -> None:
    mission = load_mission(mission_path) if mission_path is not None else None
    report = check_run(folder, mission=mission)
    failed = [c for c in report.checks if c.status == "FAIL"]
    assert not failed, failed


def test_the_demo_mission_is_caught_at_the_truths_step(tmp_path: Path) -> None:
    fleet = InProcessFleet(MISSIONS / "open_field.toml", tmp_path)
    in_virtual_time(fleet.fly())
    assert not fleet.errors, fleet.errors
    flight = fleet.flights[2]
    assert flight.outcome is Outcome.CAUGHT, (flight.reason, fleet.lines[2][-5:])
    truth = truth_summary(tmp_path / "mock")
    assert truth["outcome"] == "caught"
    assert truth["steps"] <= flight.caught_step <= truth["steps"] + LIVE_CAPTURE_LAG_STEPS
    _assert_folder_valid(tmp_path / "uav2")
    assert mode_changes(tmp_path / "mock") == ["OFFBOARD", "AUTO.LAND"]
    options = _result(tmp_path / "uav2")["options"]
    # the loop's own lag (virtual time: none) and the setpoint guard's counters are reported
    assert options["loop_lag"]["samples"] > 0
    assert options["loop_lag"]["events"] == 0
    assert options["setpoint_guard"] == {"dropped_invalid": 0, "fenced": 0}


def test_three_trackers_round_up_the_target_and_agree_with_the_truth(tmp_path: Path) -> None:
    fleet = InProcessFleet(MISSIONS / "open_3uav.toml", tmp_path)
    in_virtual_time(fleet.fly())
    assert not fleet.errors, fleet.errors
    truth = truth_summary(tmp_path / "mock")
    catcher = next(e["sysid"] for e in truth["events"] if e["kind"] == "caught")
    for sysid, flight in fleet.flights.items():
        assert flight.outcome is Outcome.CAUGHT, (sysid, flight.reason)
        assert flight.caught_step is not None
        assert truth["steps"] <= flight.caught_step <= truth["steps"] + LIVE_CAPTURE_LAG_STEPS
        assert flight.caught_by == catcher, sysid
        _assert_folder_valid(tmp_path / f"uav{sysid}")
    roles = {r for f in fleet.flights.values() for r in f.recorder.roles[f.sysid]}
    assert {"main", "support"} <= roles


@pytest.mark.parametrize(
    "outage_s",
    [
        pytest.param(2.0, id="2s-shorter-than-the-link-timeout"),
        pytest.param(5.0, id="5s-link-declared-lost"),
    ],
)
def test_the_chase_goes_on_after_a_radio_outage(tmp_path: Path, outage_s: float) -> None:
    """Both directions of the radio go silent mid-chase; the vehicle fails safe into Hold
    (PX4's offboard loss). Once the link is back the companion proves the setpoint stream for
    more than a second and takes OFFBOARD back, and the chase is caught."""
    fleet = InProcessFleet(MISSIONS / "open_field.toml", tmp_path)

    async def radio_outage(f: InProcessFleet) -> None:
        await f.wait_line(2, "tracking with")
        f.radios[2].cut()
        await asyncio.sleep(outage_s)
        f.radios[2].cut(False)

    in_virtual_time(fleet.fly(radio_outage))
    flight = fleet.flights[2]
    assert flight.outcome is Outcome.CAUGHT, flight.reason
    assert (flight.link_outages, flight.reengagements) == (1, 1)
    modes = mode_changes(tmp_path / "mock")
    assert modes[:3] == ["OFFBOARD", "AUTO.LOITER", "OFFBOARD"], modes
    assert any("taking OFFBOARD back" in line for line in fleet.lines[2])
    _assert_folder_valid(tmp_path / "uav2")


def test_a_link_lost_for_good_ends_the_flight_after_the_wait(tmp_path: Path) -> None:
    fleet = InProcessFleet(MISSIONS / "three_areas.toml", tmp_path, link_loss_timeout_s=2.0)
    times: dict[str, float] = {}

    async def radio_gone(f: InProcessFleet) -> None:
        await f.wait_line(2, "step 10:")
        times["cut"] = asyncio.get_running_loop().time()
        f.radios[2].cut()
        await f.wait_line(2, "aborted")
        times["ended"] = asyncio.get_running_loop().time()

    in_virtual_time(fleet.fly(radio_gone))
    flight = fleet.flights[2]
    assert (flight.outcome, flight.reason) == (Outcome.ABORTED, "autopilot link lost")
    # 1.2 s of silence make the link lost (mavlink_link_silence.LINK_TIMEOUT_S); then 2 s of
    # waiting for it (plus a tick)
    assert 3.2 <= times["ended"] - times["cut"] <= 5.0, times
    assert any("holding, waiting up to 2 s" in line for line in fleet.lines[2])


def test_the_companion_does_not_fight_the_pilot(tmp_path: Path) -> None:
    """A ground station switches the vehicle to Hold mid-chase: the companion stops commanding
    and reports it; nobody switches the vehicle back or lands it."""
    fleet = InProcessFleet(MISSIONS / "three_areas.toml", tmp_path)

    async def pilot(f: InProcessFleet) -> None:
        await f.wait_line(2, "step 10:")
        f.gcs_send(
            2, mavlink.MAVLink_command_long_message(2, 1, 176, 0, 129, *PX4_HOLD, 0, 0, 0, 0)
        )

    in_virtual_time(fleet.fly(pilot))
    flight = fleet.flights[2]
    assert flight.outcome is Outcome.ABORTED
    assert flight.reason == "mode taken away (AUTO.LOITER)"
    modes = mode_changes(tmp_path / "mock")
    assert modes == ["OFFBOARD", "AUTO.LOITER"], modes


def test_a_vehicle_brought_down_mid_chase_ends_the_flight_and_says_why(tmp_path: Path) -> None:
    """PX4-style failure injection (motors off): the vehicle falls and disarms; the companion
    reports the autopilot's reason and sends no land or mode command to it."""
    fleet = InProcessFleet(MISSIONS / "three_areas.toml", tmp_path)

    async def motors_off(f: InProcessFleet) -> None:
        await f.wait_line(2, "step 10:")
        f.gcs_send(2, mavlink.MAVLink_param_set_message(2, 1, b"SYS_FAILURE_EN", 1.0, 6))
        f.gcs_send(2, mavlink.MAVLink_command_long_message(2, 1, 420, 0, 101, 1, 0, 0, 0, 0, 0))

    in_virtual_time(fleet.fly(motors_off))
    flight = fleet.flights[2]
    assert (flight.outcome, flight.reason) == (
        Outcome.ABORTED,
        "vehicle disarmed in flight (Motor failure: crashed)",
    )
    assert _result(tmp_path / "uav2")["uavs"]["2"]["collisions"] == 0
    down_s, after = None, []
    for msg in tlog_messages(tmp_path / "uav2" / "uav2.tlog", ["STATUSTEXT", "COMMAND_LONG"]):
        if msg.get_type() == "STATUSTEXT" and "Motor failure" in msg.text:
            down_s = msg._timestamp
        elif msg.get_type() == "COMMAND_LONG" and down_s is not None:
            after.append(msg.command)
    assert down_s is not None
    assert not {21, 176} & set(after), after


BLIND_WALL_MISSION = """
[mission]
name = "blind_wall"
seed = 1
tick_s = 1.0
max_steps = 60
[map]
width = 24
height = 12
cell_m = 5.0
altitude_m = 15.0
[[map.areas]]
kind = "unknown"
x = [0, 24]
cells = [[10, 3], [10, 4], [10, 5], [10, 6], [10, 7], [10, 8]]
[target]
start = [16, 5]
speed_cells_per_step = 0.2
route = { kind = "waypoints", waypoints = [[23, 5]] }
[pursuers]
count = 1
sysids = [2]
starts = [[4, 5]]
speed_ratio = 6.0
method = "bt-opp"
vtbt = false
# A sensor that sees 0.2 cells ahead, on a tracker flying 1.2 cells per scan: flying cell by
# cell into cells it has not seen, it finds the hidden wall by flying into it (any-angle flight
# would wait for its sensor to see the next cell).
sensor_range_cells = 0.2
[planners]
path_following = "cell_centres"
"""


def test_a_collision_is_reported_and_counted(tmp_path: Path) -> None:
    mission = tmp_path / "blind_wall.toml"
    mission.write_text(BLIND_WALL_MISSION)
    fleet = InProcessFleet(mission, tmp_path / "run")
    in_virtual_time(fleet.fly())
    flight = fleet.flights[2]
    assert flight.outcome is Outcome.ABORTED
    assert flight.reason.startswith("vehicle disarmed in flight (Collision: crashed")
    assert _result(tmp_path / "run" / "uav2")["uavs"]["2"]["collisions"] == 1
    truth = truth_summary(tmp_path / "run" / "mock")
    assert [e["kind"] for e in truth["events"] if e["sysid"] == 2] == ["collision"]


def _slow_tracker(tmp_path: Path, max_steps: int) -> Path:
    text = (MISSIONS / "open_field.toml").read_text()
    text = text.replace("speed_ratio = 2.0", "speed_ratio = 0.5")
    text = text.replace("max_steps = 120", f"max_steps = {max_steps}")
    assert "speed_ratio = 0.5" in text
    assert f"max_steps = {max_steps}" in text
    path = tmp_path / "slow.toml"
    path.write_text(text)
    return path


def test_a_target_that_outruns_the_tracker_escapes(tmp_path: Path) -> None:
    slow = _slow_tracker(tmp_path, 120)
    fleet = InProcessFleet(slow, tmp_path / "run")
    in_virtual_time(fleet.fly())
    flight = fleet.flights[2]
    assert flight.outcome is Outcome.ESCAPED, flight.reason
    truth = truth_summary(tmp_path / "run" / "mock")
    assert truth["outcome"] == "escaped"
    # the last sighting stays fresh for three ticks, then three unseen ticks make an escape
    assert truth["steps"] <= flight.steps <= truth["steps"] + 7
    _assert_folder_valid(tmp_path / "run" / "uav2", slow)


def test_max_steps_ends_the_flight_as_a_timeout(tmp_path: Path) -> None:
    slow = _slow_tracker(tmp_path, 8)
    fleet = InProcessFleet(slow, tmp_path / "run")
    in_virtual_time(fleet.fly())
    flight = fleet.flights[2]
    assert (flight.outcome, flight.reason) == (Outcome.TIMEOUT, "max_steps reached")
    assert flight.steps == 8
    _assert_folder_valid(tmp_path / "run" / "uav2", slow)


def test_a_crashed_setpoint_stream_ends_the_flight_at_once(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    fleet = InProcessFleet(MISSIONS / "three_areas.toml", tmp_path)
    real_step = SetpointStreamer.step
    calls = {"n": 0}

    def failing_step(self: SetpointStreamer) -> Any:
        calls["n"] += 1
        if calls["n"] == 400:
            raise RuntimeError("injected streamer bug")
        return real_step(self)

    monkeypatch.setattr(SetpointStreamer, "step", failing_step)
    in_virtual_time(fleet.fly())
    error = fleet.errors[2]
    assert isinstance(error, LinkTaskFailed), repr(error)
    assert "injected streamer bug" in str(error)
    result = _result(tmp_path / "uav2")
    assert result["outcome"] == "aborted"
    assert "injected streamer bug" in result["options"]["reason"]


def _assignments(folder: Path, sysid: int, after: float, before: float) -> list[dict[str, Any]]:
    found = []
    for line in (folder / f"mqtt-uav{sysid}.jsonl").read_text().splitlines():
        m = json.loads(line)
        fresh = m["dir"] == "out" or m["drop"] is None
        if fresh and m["topic"].endswith("/vt") and after < m["wall_t"] < before:
            found.append(m["payload"])
    return found


def _roles_by_step(folder: Path) -> dict[int, str]:
    """The role of each step's last decision (a redecision replaces the step's first)."""
    roles: dict[int, str] = {}
    for line in (folder / "decisions.jsonl").read_text().splitlines()[1:]:
        record = json.loads(line)
        roles[record["step"]] = record["decision"]["role"]
    return roles


#: T14's partition (docs/architecture.md): the main hunter cut from the broker this long.
PARTITION_S = 10.0
#: A step of slack on each side of a lease or heal bound: peer ages are counted in whole steps,
#: and a cut or heal falls somewhere inside a step.
STEP_SLACK = 1


def test_a_main_hunter_cut_off_from_the_broker_steps_down_and_one_main_is_left(
    tmp_path: Path,
) -> None:
    """docs/architecture.md §9 (T14): the main hunter's broker path stalls for 10 s (a partition:
    its session stays up). It steps down within its lease (it chases alone), the others elect a
    main among themselves, one main is left within a second (a step) of the heal, and the target
    is still caught."""
    fleet = InProcessFleet(MISSIONS / "open_3uav.toml", tmp_path)
    marks: dict[str, float] = {}

    async def partition(f: InProcessFleet) -> None:
        assert f.server is not None
        for s in f.mission.pursuers.sysid_list():
            await f.wait_line(s, "step 10:")
        mains = [s for s, lines in f.lines.items() if any("step 10: main" in x for x in lines)]
        assert len(mains) == 1, f.lines
        cut = mains[0]
        marks["cut"] = cut
        f.hub.cut.add(cut)
        marks["cut_at"] = time.time()
        marks["cut_step"] = f.server.world.step_index
        await asyncio.sleep(PARTITION_S)
        f.hub.cut.clear()
        marks["healed_at"] = time.time()
        marks["healed_step"] = f.server.world.step_index

    in_virtual_time(fleet.fly(partition))
    assert not fleet.errors, fleet.errors
    assert truth_summary(tmp_path / "mock")["outcome"] == "caught"
    cut = int(marks["cut"])
    cut_step, healed_step = int(marks["cut_step"]), int(marks["healed_step"])
    lease_steps = fleet.mission.pursuers.leader_lease_s / fleet.mission.mission.tick_s
    others = [s for s in fleet.flights if s != cut]
    # the cut-off main gives the role up within its lease and stays down until the heal
    roles = {s: _roles_by_step(tmp_path / f"uav{s}") for s in fleet.flights}
    # (the lease counts a report's age in whole steps rounded up: no slack needed)
    stepped_down_by = cut_step + math.ceil(lease_steps)
    cut_roles = [roles[cut][k] for k in range(stepped_down_by, healed_step) if k in roles[cut]]
    assert cut_roles, roles[cut]
    assert "main" not in cut_roles, roles[cut]
    assert _result(tmp_path / f"uav{cut}")["options"]["election"]["lease_stepdowns"] >= 1
    # during the cut, the others coordinate under a main of their own
    during = [
        a
        for s in others
        for a in _assignments(tmp_path / f"uav{s}", s, marks["cut_at"], marks["healed_at"])
    ]
    assert during, "the others kept coordinating"
    assert {a["main_sysid"] for a in during} <= set(others)
    # a step after the heal, never two mains at once
    last = min(max(r) for r in roles.values())
    for k in range(healed_step + STEP_SLACK, last + 1):
        mains_now = [s for s in fleet.flights if roles[s].get(k) == "main"]
        assert len(mains_now) <= 1, (k, mains_now)


@pytest.mark.parametrize(
    ("speed", "outage_sim_s"),
    [
        pytest.param(4.0, 2.0, id="4x-2s"),
        pytest.param(1.0, 2.0, id="1x-2s"),
        pytest.param(4.0, 5.0, id="4x-5s"),
    ],
)
def test_a_cut_radio_is_flagged_within_the_matrix_bound_and_the_hold_taken_back(
    tmp_path: Path, speed: float, outage_sim_s: float
) -> None:
    """The radio cut both ways (T3, docs/architecture.md): the link is flagged lost within
    1.5 s of the vehicle's time, whatever the speed factor (the autopilot's 1 Hz wall heartbeat
    alone would take 3 s of wall time), and after the cut the autopilot's offboard-loss Hold,
    whose text was lost in the gap, is taken back: the flight does not end with "mode taken
    away"."""
    fleet = InProcessFleet(MISSIONS / "open_field.toml", tmp_path, speed=speed)
    times: dict[str, float] = {}

    async def flagged(f: InProcessFleet) -> None:
        await f.wait_line(2, "autopilot link lost")
        times["lost"] = asyncio.get_running_loop().time()

    async def radio_cut(f: InProcessFleet) -> None:
        await f.wait_line(2, "tracking with")
        times["cut"] = asyncio.get_running_loop().time()
        f.radios[2].cut()
        async with asyncio.TaskGroup() as tg:
            tg.create_task(flagged(f))
            await asyncio.sleep(outage_sim_s / speed)
            f.radios[2].cut(False)

    in_virtual_time(fleet.fly(radio_cut))
    flight = fleet.flights[2]
    assert flight.outcome is Outcome.CAUGHT, flight.reason
    detect_sim_s = (times["lost"] - times["cut"]) * speed
    assert detect_sim_s <= 1.5, times
    assert flight.reengagements >= 1
    assert not any("mode taken away" in line for line in fleet.lines[2])
