"""The autopilot state machine driven event by event (pure: time is an argument)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import pytest

from companion.mavlink_facts import (
    MAV_RESULT_ACCEPTED,
    MAV_RESULT_DENIED,
    MAV_RESULT_FAILED,
    MAV_RESULT_TEMPORARILY_REJECTED,
    MAV_RESULT_UNSUPPORTED,
    Flavour,
    LandedState,
)
from sitl_mock.autopilot import Autopilot
from sitl_mock.autopilot_commands import handle_command
from sitl_mock.effects import StatusText, VehicleDown
from sitl_mock.modes import Behaviour

NAN = math.nan
ARM = (400, 1.0)
DISARM = (400, 0.0)
FORCE_DISARM = (400, 0.0, 21196.0)
TAKEOFF = (22, NAN, NAN, NAN, NAN, NAN, NAN, NAN)
LAND = (21,)
RTL = (20,)
MOTORS_OFF = (
    420,
    101.0,
    1.0,
)  # MAV_CMD_INJECT_FAILURE: FAILURE_UNIT_SYSTEM_MOTOR, FAILURE_TYPE_OFF


def px4_mode(main: int, sub: int = 0) -> tuple[float, ...]:
    return (176, 129.0, float(main), float(sub))


def ap_mode(number: int) -> tuple[float, ...]:
    return (176, 129.0, float(number))


OFFBOARD, HOLD, POSCTL = px4_mode(6), px4_mode(4, 3), px4_mode(3)
GUIDED, LOITER, BRAKE, AP_LAND, AP_RTL = ap_mode(4), ap_mode(5), ap_mode(17), ap_mode(9), ap_mode(6)


@dataclass
class Cmd:
    """Send a command at the current time and expect a result."""

    command: tuple[float, ...]
    result: int


@dataclass
class Wait:
    """Let time pass in small updates (optionally streaming setpoints at rate_hz)."""

    seconds: float
    stream_alt_m: float | None = None
    rate_hz: float = 20.0
    stream_climb_mps: float | None = None


@dataclass
class Expect:
    mode: str | None = None
    armed: bool | None = None
    landed: LandedState | None = None
    altitude_m: float | None = None
    horizontal: Behaviour | str | None = "any"
    text: str | None = None  # a STATUSTEXT containing this was emitted since the last Expect


@dataclass
class Call:
    """Call a hook: ``crash`` or ``home_reached``."""

    name: str


@dataclass
class Scenario:
    flavour: Flavour
    steps: list[Any]
    params: dict[str, float] = field(default_factory=dict)


def run(scenario: Scenario) -> None:
    ap = Autopilot(scenario.flavour, params=scenario.params)
    now = 0.0
    texts: list[str] = []

    def collect(effects: Any) -> None:
        texts.extend(e.text for e in effects if isinstance(e, StatusText))

    for i, step in enumerate(scenario.steps):
        where = f"step {i}: {step}"
        if isinstance(step, Cmd):
            command, *params = step.command
            outcome = handle_command(ap, int(command), params, now)
            collect(outcome.effects)
            assert outcome.result == step.result, where
        elif isinstance(step, Wait):
            end = now + step.seconds
            dt = 1.0 / step.rate_hz
            while now < end - 1e-9:
                now = min(end, now + dt)
                if step.stream_alt_m is not None:
                    ap.note_setpoint(now, step.stream_alt_m)
                if step.stream_climb_mps is not None:
                    ap.note_setpoint(now, None, climb_mps=step.stream_climb_mps)
                collect(ap.update(now))
        elif isinstance(step, Call):
            if step.name == "crash":
                collect(ap.crash(now, "at cell (1, 1)"))
            else:
                collect(ap.home_reached(now))
        elif isinstance(step, Expect):
            if step.mode is not None:
                assert ap.mode.name == step.mode, where
            if step.armed is not None:
                assert ap.armed is step.armed, where
            if step.landed is not None:
                assert ap.landed_state is step.landed, where
            if step.altitude_m is not None:
                assert ap.altitude_m == pytest.approx(step.altitude_m, abs=0.02), where
            if step.horizontal != "any":
                assert ap.horizontal == step.horizontal, where
            if step.text is not None:
                assert any(step.text in t for t in texts), f"{where}: texts {texts}"
            texts.clear()
        else:  # pragma: no cover
            raise TypeError(step)


PX4, AP = Flavour.PX4, Flavour.ARDUPILOT
ON_GROUND, IN_AIR, TAKING_OFF, LANDING = (
    LandedState.ON_GROUND,
    LandedState.IN_AIR,
    LandedState.TAKEOFF,
    LandedState.LANDING,
)

SCENARIOS: dict[str, Scenario] = {
    "px4-boot-hold-disarmed": Scenario(
        PX4, [Expect(mode="AUTO.LOITER", armed=False, landed=ON_GROUND, horizontal=None)]
    ),
    "px4-takeoff-climbs-to-MIS_TAKEOFF_ALT-then-hold": Scenario(
        PX4,
        [
            Cmd(ARM, MAV_RESULT_ACCEPTED),
            Cmd(TAKEOFF, MAV_RESULT_ACCEPTED),
            Expect(mode="AUTO.TAKEOFF", landed=TAKING_OFF, horizontal=Behaviour.HOLD),
            Wait(0.5),
            Expect(altitude_m=1.25, landed=TAKING_OFF),
            Wait(0.6),
            Expect(mode="AUTO.LOITER", landed=IN_AIR, altitude_m=2.5, text="Takeoff complete"),
        ],
    ),
    "px4-takeoff-altitude-param": Scenario(
        PX4,
        [Cmd(ARM, 0), Cmd(TAKEOFF, 0), Wait(3.0), Expect(altitude_m=5.0, landed=IN_AIR)],
        params={"MIS_TAKEOFF_ALT": 5.0},
    ),
    "px4-takeoff-to-p7-amsl": Scenario(
        PX4,
        [
            Cmd(ARM, 0),
            Cmd((22, NAN, NAN, NAN, NAN, NAN, NAN, 6.0), 0),
            Wait(3.0),
            Expect(altitude_m=6.0, mode="AUTO.LOITER"),
            Cmd(TAKEOFF, MAV_RESULT_DENIED),
        ],
    ),
    "px4-takeoff-disarmed-rejected": Scenario(
        PX4, [Cmd(TAKEOFF, MAV_RESULT_TEMPORARILY_REJECTED), Expect(landed=ON_GROUND)]
    ),
    "px4-offboard-available-with-the-first-setpoint": Scenario(
        PX4,
        [
            Cmd(OFFBOARD, MAV_RESULT_DENIED),
            Expect(mode="AUTO.LOITER", text="Offboard denied"),
            Wait(0.05, stream_alt_m=10.0),  # one setpoint is enough, as in PX4's commander
            Cmd(OFFBOARD, MAV_RESULT_ACCEPTED),
            Expect(mode="OFFBOARD"),
        ],
    ),
    "px4-offboard-available-until-loss-time": Scenario(
        PX4,
        [
            Wait(1.5, stream_alt_m=10.0),
            Wait(0.9),
            Cmd(OFFBOARD, MAV_RESULT_ACCEPTED),
        ],
    ),
    "px4-offboard-refused-with-stale-stream": Scenario(
        PX4,
        [
            Wait(1.5, stream_alt_m=10.0),
            Wait(1.1),
            Cmd(OFFBOARD, MAV_RESULT_DENIED),
        ],
    ),
    "px4-offboard-loss-action-land": Scenario(
        PX4,
        [
            Cmd(ARM, 0),
            Cmd(TAKEOFF, 0),
            Wait(1.5, stream_alt_m=10.0),
            Cmd(OFFBOARD, MAV_RESULT_ACCEPTED),
            Wait(1.2),
            # PX4 holds COM_FAIL_ACT_T (5 s) before the failsafe action
            Expect(mode="AUTO.LOITER", text="offboard signal lost"),
            Wait(4.9),
            Expect(mode="AUTO.LAND", landed=LANDING, text="switching to AUTO.LAND"),
        ],
        params={"COM_OBL_RC_ACT": 4},
    ),
    "px4-offboard-loss-action-rtl": Scenario(
        PX4,
        [
            Cmd(ARM, 0),
            Cmd(TAKEOFF, 0),
            Wait(1.5, stream_alt_m=10.0),
            Cmd(OFFBOARD, MAV_RESULT_ACCEPTED),
            Wait(1.2),
            Expect(mode="AUTO.LOITER"),
            Wait(4.9),
            Expect(mode="AUTO.RTL", horizontal=Behaviour.RTL),
        ],
        params={"COM_OBL_RC_ACT": 3},
    ),
    "px4-offboard-back-within-com-fail-act-t-cancels-the-landing": Scenario(
        PX4,
        [
            Cmd(ARM, 0),
            Cmd(TAKEOFF, 0),
            Wait(1.5, stream_alt_m=10.0),
            Cmd(OFFBOARD, MAV_RESULT_ACCEPTED),
            Wait(1.2),
            Expect(mode="AUTO.LOITER"),
            Wait(1.5, stream_alt_m=10.0),
            Cmd(OFFBOARD, MAV_RESULT_ACCEPTED),
            Wait(6.0, stream_alt_m=10.0),
            Expect(mode="OFFBOARD", horizontal=Behaviour.SETPOINT),
        ],
    ),
    "px4-offboard-loss-position-action-holds-without-rc": Scenario(
        PX4,
        [
            Cmd(ARM, 0),
            Cmd(TAKEOFF, 0),
            Wait(1.5, stream_alt_m=10.0),
            Cmd(OFFBOARD, MAV_RESULT_ACCEPTED),
            Wait(30.0),
            Expect(mode="AUTO.LOITER", landed=IN_AIR),
        ],
        params={"COM_OBL_RC_ACT": 0},
    ),
    "px4-offboard-loss-terminate-brings-it-down": Scenario(
        PX4,
        [
            Cmd(ARM, 0),
            Cmd(TAKEOFF, 0),
            Wait(1.5, stream_alt_m=10.0),
            Cmd(OFFBOARD, MAV_RESULT_ACCEPTED),
            Wait(1.2),
            Expect(armed=False, landed=ON_GROUND, text="flight terminated"),
        ],
        params={"COM_OBL_RC_ACT": 6},
    ),
    "px4-velocity-setpoint-takes-off-and-climbs": Scenario(
        PX4,
        [
            Wait(0.05, stream_climb_mps=0.0),
            Cmd(OFFBOARD, MAV_RESULT_ACCEPTED),
            Cmd(ARM, MAV_RESULT_ACCEPTED),
            Wait(1.0, stream_climb_mps=0.0),
            Expect(landed=ON_GROUND, armed=True),  # zero velocity: it stays on the ground
            Wait(2.0, stream_climb_mps=1.0),
            Expect(landed=IN_AIR, horizontal=Behaviour.SETPOINT),
            Wait(2.0, stream_climb_mps=-0.5),
            Expect(altitude_m=1.0),  # 2 s up at 1 m/s, then 2 s down at 0.5 m/s
        ],
    ),
    "px4-data-link-loss-returns": Scenario(
        PX4,
        [
            Cmd(ARM, 0),
            Cmd(TAKEOFF, 0),
            Wait(9.0),
            Expect(mode="AUTO.LOITER"),
            Wait(1.2),
            Expect(mode="AUTO.RTL", text="data link lost"),
        ],
        params={"NAV_DLL_ACT": 2},
    ),
    "px4-data-link-loss-disabled-by-default": Scenario(
        PX4, [Cmd(ARM, 0), Cmd(TAKEOFF, 0), Wait(20.0), Expect(mode="AUTO.LOITER")]
    ),
    "px4-offboard-loss-failsafe-to-hold": Scenario(
        PX4,
        [
            Cmd(ARM, 0),
            Cmd(TAKEOFF, 0),
            Wait(1.5, stream_alt_m=10.0),
            Cmd(OFFBOARD, MAV_RESULT_ACCEPTED),
            Wait(2.0, stream_alt_m=10.0),
            Expect(mode="OFFBOARD", horizontal=Behaviour.SETPOINT),
            Wait(0.9),
            Expect(mode="OFFBOARD"),
            Wait(0.2),
            Expect(mode="AUTO.LOITER", horizontal=Behaviour.HOLD, text="offboard signal lost"),
        ],
    ),
    "px4-offboard-loss-timeout-param": Scenario(
        PX4,
        [
            Wait(1.5, stream_alt_m=10.0),
            Cmd(OFFBOARD, 0),
            Wait(2.5),
            Expect(mode="OFFBOARD"),
            Wait(0.6),
            Expect(mode="AUTO.LOITER"),
        ],
        params={"COM_OF_LOSS_T": 3.0},
    ),
    "px4-offboard-follows-setpoint-altitude": Scenario(
        PX4,
        [
            Cmd(ARM, 0),
            Cmd(TAKEOFF, 0),
            Wait(1.5, stream_alt_m=10.0),
            Expect(altitude_m=2.5),  # Hold after take-off ignores the stream
            Cmd(OFFBOARD, 0),
            Wait(3.1, stream_alt_m=10.0),
            Expect(altitude_m=10.0, landed=IN_AIR),
        ],
    ),
    "px4-offboard-takeoff-from-the-ground": Scenario(
        PX4,
        [
            Wait(1.5, stream_alt_m=6.0),
            Cmd(OFFBOARD, 0),
            Expect(landed=ON_GROUND),
            Cmd(ARM, MAV_RESULT_ACCEPTED),
            Wait(0.2, stream_alt_m=6.0),
            Expect(landed=TAKING_OFF, horizontal=Behaviour.HOLD),
            Wait(0.3, stream_alt_m=6.0),
            Expect(landed=IN_AIR, horizontal=Behaviour.SETPOINT),
            Wait(2.0, stream_alt_m=6.0),
            Expect(altitude_m=6.0),
        ],
    ),
    "px4-arm-in-offboard-needs-stream": Scenario(
        PX4,
        [
            Wait(1.5, stream_alt_m=6.0),
            Cmd(OFFBOARD, 0),
            Wait(0.6),  # no setpoint for 0.6 s: still available (< COM_OF_LOSS_T)
            Cmd(ARM, MAV_RESULT_ACCEPTED),
        ],
    ),
    "px4-preflight-auto-disarm": Scenario(
        PX4,
        [
            Cmd(ARM, 0),
            Wait(9.9),
            Expect(armed=True),
            Wait(0.2),
            Expect(armed=False, text="no takeoff"),
        ],
    ),
    "px4-no-auto-disarm-in-air": Scenario(
        PX4, [Cmd(ARM, 0), Cmd(TAKEOFF, 0), Wait(15.0), Expect(armed=True, landed=IN_AIR)]
    ),
    "px4-land-descends-lands-disarms": Scenario(
        PX4,
        [
            Cmd(ARM, 0),
            Cmd(TAKEOFF, 0),
            Wait(2.0),
            Cmd(LAND, MAV_RESULT_ACCEPTED),
            Expect(mode="AUTO.LAND", landed=LANDING, horizontal=Behaviour.HOLD),
            Wait(0.5),
            Expect(altitude_m=1.25, armed=True),
            Wait(0.6),
            Expect(landed=ON_GROUND, armed=False, altitude_m=0.0, text="Landing complete"),
        ],
    ),
    "px4-disarm-in-air-denied-unless-forced-then-it-falls": Scenario(
        PX4,
        [
            Cmd(ARM, 0),
            Cmd(TAKEOFF, 0),
            Wait(2.0),
            Cmd(DISARM, MAV_RESULT_DENIED),
            Expect(armed=True),
            # motors stopped in the air: the vehicle falls and is down for good
            Cmd(FORCE_DISARM, MAV_RESULT_ACCEPTED),
            Expect(armed=False, landed=ON_GROUND, text="Forced disarm: crashed"),
            Cmd(ARM, MAV_RESULT_DENIED),
        ],
    ),
    "px4-rtl-flies-home-then-lands": Scenario(
        PX4,
        [
            Cmd(RTL, MAV_RESULT_DENIED),  # on the ground
            Cmd(ARM, 0),
            Cmd(TAKEOFF, 0),
            Wait(2.0),
            Cmd(RTL, MAV_RESULT_ACCEPTED),
            Expect(mode="AUTO.RTL", horizontal=Behaviour.RTL),
            Call("home_reached"),
            Expect(landed=LANDING, horizontal=Behaviour.HOLD),
            Wait(1.2),
            Expect(landed=ON_GROUND, armed=False),
        ],
    ),
    "px4-mode-changes-and-unknowns": Scenario(
        PX4,
        [
            Cmd(POSCTL, MAV_RESULT_ACCEPTED),
            Expect(mode="POSCTL"),
            Cmd(px4_mode(4, 4), MAV_RESULT_DENIED),  # AUTO.MISSION: no mission here
            Cmd(px4_mode(9), MAV_RESULT_DENIED),
            Cmd((176, 0.0, 6.0, 0.0), MAV_RESULT_DENIED),  # no CUSTOM_MODE_ENABLED bit
            Cmd((176, 1.0, NAN, 0.0), MAV_RESULT_DENIED),
            Cmd((31000, 1.0), MAV_RESULT_UNSUPPORTED),
            Cmd(HOLD, MAV_RESULT_ACCEPTED),
            Expect(mode="AUTO.LOITER"),
        ],
    ),
    "px4-crash-disarms-and-blocks-arming": Scenario(
        PX4,
        [
            Cmd(ARM, 0),
            Cmd(TAKEOFF, 0),
            Wait(2.0),
            Call("crash"),
            Expect(armed=False, landed=ON_GROUND, altitude_m=0.0, horizontal=None, text="crash"),
            Cmd(ARM, MAV_RESULT_DENIED),
            Cmd(TAKEOFF, MAV_RESULT_TEMPORARILY_REJECTED),
        ],
    ),
    "px4-failure-injection-needs-sys-failure-en": Scenario(
        PX4,
        [
            Cmd(ARM, 0),
            Cmd(TAKEOFF, 0),
            Wait(2.0),
            Cmd(MOTORS_OFF, MAV_RESULT_DENIED),
            Expect(armed=True, landed=IN_AIR, text="Failure injection disabled"),
        ],
    ),
    "px4-motor-failure-brings-the-vehicle-down": Scenario(
        PX4,
        [
            Cmd(MOTORS_OFF, MAV_RESULT_TEMPORARILY_REJECTED),  # on the ground: nothing to fail
            Cmd(ARM, 0),
            Cmd(TAKEOFF, 0),
            Wait(2.0),
            Cmd((420, 101.0, 2.0), MAV_RESULT_UNSUPPORTED),  # "stuck" motors are not modelled
            Cmd((420, 0.0, 1.0), MAV_RESULT_UNSUPPORTED),  # nor gyro failures
            Expect(armed=True, landed=IN_AIR),
            Cmd(MOTORS_OFF, MAV_RESULT_ACCEPTED),
            Expect(
                armed=False, landed=ON_GROUND, altitude_m=0.0, horizontal=None, text="Motor failure"
            ),
            Cmd(MOTORS_OFF, MAV_RESULT_DENIED),
            Cmd(ARM, MAV_RESULT_DENIED),
        ],
        params={"SYS_FAILURE_EN": 1.0},
    ),
    "ardupilot-has-no-failure-injection": Scenario(
        AP,
        [Cmd(MOTORS_OFF, MAV_RESULT_UNSUPPORTED)],
    ),
    "ardupilot-boot-stabilize": Scenario(AP, [Expect(mode="STABILIZE", armed=False)]),
    "ardupilot-takeoff-only-in-guided": Scenario(
        AP,
        [
            Cmd(ARM, MAV_RESULT_ACCEPTED),
            Cmd((22, 0, 0, 0, 0, 0, 0, 5.0), MAV_RESULT_FAILED),
            Cmd(GUIDED, MAV_RESULT_ACCEPTED),
            Cmd((22, 0, 0, 0, 0, 0, 0, NAN), MAV_RESULT_DENIED),
            Cmd((22, 0, 0, 0, 0, 0, 0, 5.0), MAV_RESULT_ACCEPTED),
            Expect(mode="GUIDED", landed=TAKING_OFF),
            Wait(2.1),
            Expect(mode="GUIDED", landed=IN_AIR, altitude_m=5.0, horizontal=Behaviour.SETPOINT),
        ],
    ),
    "ardupilot-takeoff-disarmed-rejected": Scenario(
        AP,
        [Cmd(GUIDED, 0), Cmd((22, 0, 0, 0, 0, 0, 0, 5.0), MAV_RESULT_TEMPORARILY_REJECTED)],
    ),
    "ardupilot-guided-position-targets-persist": Scenario(
        AP,
        [
            Cmd(GUIDED, MAV_RESULT_ACCEPTED),  # no stream needed
            Cmd(ARM, 0),
            Cmd((22, 0, 0, 0, 0, 0, 0, 3.0), 0),
            Wait(1.3),
            Wait(0.1, stream_alt_m=8.0),
            Wait(30.0),
            Expect(mode="GUIDED", altitude_m=8.0, armed=True),
        ],
    ),
    "ardupilot-brake-holds-and-land-disarms": Scenario(
        AP,
        [
            Cmd(GUIDED, 0),
            Cmd(ARM, 0),
            Cmd((22, 0, 0, 0, 0, 0, 0, 2.5), 0),
            Wait(1.1),
            Cmd(BRAKE, MAV_RESULT_ACCEPTED),
            Expect(mode="BRAKE", horizontal=Behaviour.HOLD),
            Cmd(AP_LAND, MAV_RESULT_ACCEPTED),
            Expect(mode="LAND", landed=LANDING),
            Wait(1.1),
            Expect(landed=ON_GROUND, armed=False),
            Cmd(ARM, MAV_RESULT_DENIED),  # not in LAND
            Cmd(LOITER, 0),
            Cmd(ARM, MAV_RESULT_ACCEPTED),
        ],
    ),
    "ardupilot-rtl-mode": Scenario(
        AP,
        [
            Cmd(GUIDED, 0),
            Cmd(ARM, 0),
            Cmd((22, 0, 0, 0, 0, 0, 0, 2.5), 0),
            Wait(1.1),
            Cmd(AP_RTL, MAV_RESULT_ACCEPTED),
            Expect(mode="RTL", horizontal=Behaviour.RTL),
        ],
    ),
    "ardupilot-disarm-delay": Scenario(
        AP,
        [
            Cmd(GUIDED, 0),
            Cmd(ARM, 0),
            Wait(4.9),
            Expect(armed=True),
            Wait(0.2),
            Expect(armed=False),
        ],
        params={"DISARM_DELAY": 5.0},
    ),
}


@pytest.mark.parametrize("scenario", list(SCENARIOS.values()), ids=list(SCENARIOS))
def test_autopilot_scenario(scenario: Scenario) -> None:
    run(scenario)


def test_heartbeat_fields() -> None:
    ap = Autopilot(PX4)
    assert (ap.base_mode, ap.custom_mode, ap.system_status) == (1, 50593792, 3)
    handle_command(ap, 400, [1.0], 0.0)
    assert (ap.base_mode, ap.system_status) == (129, 4)
    assert Autopilot(AP).custom_mode == 0


@pytest.mark.parametrize(
    ("name", "custom_mode"),
    [
        ("OFFBOARD", 393216),
        ("AUTO.LOITER", 50593792),
        ("AUTO.TAKEOFF", 33816576),
        ("AUTO.LAND", 100925440),
        ("AUTO.RTL", 84148224),
        ("POSCTL", 196608),
    ],
)
def test_px4_mode_numbers(name: str, custom_mode: int) -> None:
    assert Autopilot(PX4).modes_by_name[name].custom_mode == custom_mode


def test_every_way_down_says_so_as_an_effect() -> None:
    ap = Autopilot(PX4, params={"SYS_FAILURE_EN": 1.0})
    handle_command(ap, 400, [1.0], 0.0)
    handle_command(ap, 22, [NAN] * 7, 0.0)
    ap.update(3.0)
    outcome = handle_command(ap, 420, [101.0, 1.0], 3.0)
    assert VehicleDown("motor failure") in outcome.effects
    collided = Autopilot(PX4)
    assert VehicleDown("collision") in collided.crash(0.0, "at cell (1, 1)")


def test_params() -> None:
    ap = Autopilot(PX4)
    assert ap.set_param("COM_OF_LOSS_T", 2.0)
    assert not ap.set_param("COM_OF_LOSS_T", math.nan)
    assert not ap.set_param("NOPE", 1.0)
    assert ap.params["COM_OF_LOSS_T"] == 2.0
    with pytest.raises(KeyError):
        Autopilot(PX4, params={"GUID_TIMEOUT": 1.0})
