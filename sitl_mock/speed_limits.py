"""How fast and how hard a mock vehicle may fly horizontally, from its flavour's parameters.

PX4 (multicopter position control; defaults as PX4's parameter reference gives them)
    * ``MPC_XY_VEL_MAX`` (12 m/s): the limit in every mode; OFFBOARD position setpoints fly at it.
    * ``MPC_XY_CRUISE`` (5 m/s): the speed of the auto modes (Hold's reposition, Return, Mission),
      or the speed of a ``MAV_CMD_DO_CHANGE_SPEED``, which PX4 applies there.
    * ``MPC_ACC_HOR`` (3 m/s²): the acceleration limit of the auto modes' trajectories. The mock
      uses it in OFFBOARD too, where PX4 itself is limited only by its tilt limit.
ArduPilot (copter; centimetre units as ArduPilot spells them)
    * ``WPNAV_SPEED`` (1000 cm/s) in GUIDED, AUTO and RTL, unless a ``DO_CHANGE_SPEED`` set another
      speed (ArduCopter honours it in GUIDED and AUTO).
    * ``WPNAV_ACCEL`` (250 cm/s/s).
Both
    * A position setpoint with a velocity feed-forward is flown as the firmwares' position
      controllers fly it: the feed-forward plus a proportional pull toward the position (PX4
      ``MPC_XY_P`` 0.95/s, ArduCopter ``PSC_POSXY_P`` 1.0/s), within the speed limit
      (``sitl_mock.navigator``). The companion's carrot is just ahead of the vehicle, so its
      feed-forward sets the speed.
    * A mission's ``pursuers.acceleration_mps2 = "unlimited"`` makes the mock's vehicles change
      speed at once, like the lockstep's idealised grid move.

PURE: parameters in, limits out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from companion.mavlink_facts import Flavour
from sitl_mock.modes import Behaviour
from sitl_mock.params import SPECS

if TYPE_CHECKING:
    from companion.core.geometry import Point
    from companion.core.mission import Mission
    from sitl_mock.autopilot import Autopilot

#: PARAM name of each flavour's acceleration limit and its scale to m/s².
ACCELERATION_PARAM = {Flavour.PX4: ("MPC_ACC_HOR", 1.0), Flavour.ARDUPILOT: ("WPNAV_ACCEL", 0.01)}
#: The slowest horizontal acceleration the parameters can set (m/s²).
MIN_ACCELERATION_MPS2 = 0.1


@dataclass(frozen=True, slots=True)
class Limits:
    """A vehicle's horizontal limits right now.

    Attributes:
        speed_mps: the speed it flies at (and never above).
        acceleration_mps2: its acceleration limit; None = unlimited (the idealised model).
        end_speed_mps: the speed it keeps through its setpoint (a feed-forward), 0 = stop there.
    """

    speed_mps: float
    acceleration_mps2: float | None
    end_speed_mps: float = 0.0


def max_speed_mps(flavour: Flavour, params: dict[str, float]) -> float:
    """The flavour's horizontal speed limit."""
    if flavour is Flavour.PX4:
        return max(0.0, params["MPC_XY_VEL_MAX"])
    return max(0.0, params["WPNAV_SPEED"] / 100.0)


def position_gain(flavour: Flavour, params: dict[str, float]) -> float:
    """The position controller's proportional gain (1/s): metres of error to m/s."""
    return max(0.0, params["MPC_XY_P" if flavour is Flavour.PX4 else "PSC_POSXY_P"])


def acceleration_mps2(flavour: Flavour, params: dict[str, float]) -> float:
    """The flavour's horizontal acceleration limit."""
    name, scale = ACCELERATION_PARAM[flavour]
    return max(MIN_ACCELERATION_MPS2, params[name] * scale)


def cruise_speed_mps(
    flavour: Flavour, params: dict[str, float], behaviour: Behaviour, commanded_mps: float | None
) -> float:
    """The speed a flavour flies in ``behaviour`` without a feed-forward (module docstring)."""
    limit = max_speed_mps(flavour, params)
    if flavour is Flavour.PX4:
        if behaviour in (Behaviour.SETPOINT, Behaviour.FOLLOW, Behaviour.ORBIT):
            return limit
        speed = commanded_mps if commanded_mps is not None else params["MPC_XY_CRUISE"]
        return min(limit, max(0.0, speed))
    if commanded_mps is not None and behaviour in (Behaviour.SETPOINT, Behaviour.MISSION):
        return min(limit, commanded_mps) if commanded_mps > 0 else limit
    return limit


def limits(
    flavour: Flavour,
    params: dict[str, float],
    behaviour: Behaviour,
    *,
    commanded_mps: float | None,
    feed_forward_mps: float | None,
    unlimited: bool,
    pass_mps: float | None = None,
) -> Limits:
    """The limits of a vehicle in ``behaviour`` (module docstring); ``pass_mps``: the speed at
    which a moving point (an orbit's, a followed target's) is passed, without capping the
    approach."""
    speed = cruise_speed_mps(flavour, params, behaviour, commanded_mps)
    end = 0.0
    if feed_forward_mps is not None and math.isfinite(feed_forward_mps):
        speed = end = min(speed, max(0.0, feed_forward_mps))
    elif pass_mps is not None and math.isfinite(pass_mps):
        end = min(speed, max(0.0, pass_mps))
    accel = None if unlimited else acceleration_mps2(flavour, params)
    return Limits(speed, accel, end)


def seed_acceleration(autopilot: Autopilot, mission: Mission) -> None:
    """A mission's ``pursuers.acceleration_mps2`` becomes the autopilot's acceleration parameter,
    unless that was set otherwise (``--param``): live and lockstep then fly the same limit."""
    value = mission.pursuers.acceleration_mps2
    if value is None or value == "unlimited":
        return
    name, scale = ACCELERATION_PARAM[autopilot.flavour]
    default = SPECS[autopilot.flavour][name].default
    if autopilot.params[name] == default:
        autopilot.set_param(name, float(value) / scale)


def commanded_velocity(
    ap: Autopilot,
    now_s: float,
    here: Point,
    *,
    velocity_ned: tuple[float, float, float] | None,
    feed_forward_ned: tuple[float, float, float] | None,
    setpoint_cells: Point | None,
    cell_m: float,
) -> tuple[float, float] | None:
    """The (north, east) velocity a velocity setpoint, or a position setpoint with a
    feed-forward, asks for; None for a position-only setpoint.

    With a feed-forward both firmwares' position controllers fly the feed-forward plus a
    proportional pull toward the position (``position_gain``), within the speed limit.
    ArduCopter drops velocity targets, and a position target's feed-forward, after
    ``GUID_TIMEOUT`` without one.
    """
    last = ap.last_setpoint_s
    stale = (
        ap.flavour is Flavour.ARDUPILOT
        and last is not None
        and now_s - last > ap.params["GUID_TIMEOUT"]
    )
    if velocity_ned is not None:
        vn, ve = (0.0, 0.0) if stale else velocity_ned[:2]
    elif feed_forward_ned is not None and setpoint_cells is not None:
        vn, ve = (0.0, 0.0) if stale else feed_forward_ned[:2]
        gain = position_gain(ap.flavour, ap.params)
        vn += gain * (setpoint_cells[1] - here[1]) * cell_m
        ve += gain * (setpoint_cells[0] - here[0]) * cell_m
    else:
        return None
    speed = math.hypot(vn, ve)
    cap = max_speed_mps(ap.flavour, ap.params)
    if speed > cap > 0:
        vn, ve = vn * cap / speed, ve * cap / speed
    return (vn, ve)
