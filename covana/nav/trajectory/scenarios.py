"""The built-in scenarios (:data:`SCENARIOS`, :func:`scenario`): the paper's section V and a car's ``drive``.

Described in :mod:`covana.nav.trajectory` ("Built-in scenarios").
"""

from __future__ import annotations

import math

from covana.errors import CovanaValueError, choice_error
from covana.nav.limits import check_height_m, check_latitude_deg
from covana.nav.trajectory.path import Path, build_path
from covana.nav.trajectory.segments import Accelerate, Boost, Climb, Hold, LevelOff, RoadTurn, Start, Stop, Turn
from covana.units import DEG, parse_quantity

__all__ = ["SCENARIOS", "SCENARIO_DEFAULTS", "scenario"]


#: Built-in scenario name -> one-line description.
SCENARIOS = {
    "stationary": "at rest, level, heading north at 36 deg N 126 deg E, 0 m, 41 h (paper Fig. 6)",
    "flight": "600 s from rest: 0.4 g for 48 s north, 12 deg climb 50 s, level 200 s, 45 deg-bank turn "
              "through 90 deg to the east, level to 600 s (paper Fig. 7)",
    "ballistic": "63 s missile boost to burn-out: 6 s vertical rise, pitch-over at 1.4 deg/s to 10.2 deg, "
                 "130 kN on 5900 kg, 2.2 g to 6 g (paper Fig. 9)",
    "drive": "20 min by car, 45 deg N 7 deg E: town at 13 m/s, right and left turns, a 20 s stop, a roundabout, "
             "road at 25 m/s, a 120 s straight tunnel, a final stop",
}

_PLACE = {"lat_deg": 36.0, "lon_deg": 126.0, "h_m": 0.0}

#: The documented defaults of each scenario (each a keyword of :func:`scenario`).
SCENARIO_DEFAULTS = {
    "stationary": {**_PLACE, "heading_deg": 0.0, "roll_deg": 0.0, "pitch_deg": 0.0, "duration_s": 41 * 3600.0},
    "flight": {**_PLACE, "heading_deg": 0.0, "accel_g": 0.4, "accel_s": 48.0, "accel_ramp_s": 1.0,
               "climb_deg": 12.0, "climb_s": 50.0, "pullup_s": 3.0, "leveloff_s": 3.0, "level_s": 200.0,
               "bank_deg": 45.0, "turn_deg": 90.0, "roll_s": 2.0, "duration_s": 600.0},
    "ballistic": {**_PLACE, "heading_deg": 0.0, "thrust_N": 130e3, "mass_kg": 5900.0, "propellant_kg": 3700.0,
                  "burn_time_s": 63.0, "duration_s": 63.0, "ignition_s": 1.0, "vertical_s": 6.0,
                  "pitch_rate_deg_s": -1.4, "pitch_onset_s": 1.0},
    "drive": {"lat_deg": 45.0, "lon_deg": 7.0, "h_m": 200.0, "heading_deg": 0.0, "rest_s": 10.0,
              "town_mps": 13.0, "turn_mps": 7.0, "road_mps": 25.0, "accel_mps2": 1.5, "brake_mps2": 2.0,
              "ramp_s": 2.0, "turn_radius_m": 20.0, "roundabout_radius_m": 20.0, "road_radius_m": 400.0,
              "stop_s": 20.0, "tunnel_s": 120.0, "final_s": 30.0, "duration_s": 1200.0},
}

#: The drive's road stretch after the tunnel is at least this long (s); it takes up the
#: duration the other segments leave.
DRIVE_MIN_ROAD_S = 10.0

_SUFFIX_UNITS = (("_mps2", "m/s^2"), ("_mps", "m/s"), ("_deg_s", "deg/s"), ("_deg", "deg"), ("_s", "s"), ("_g", "g"),
                 ("_m", "m"), ("_N", "N"), ("_kg", "kg"))


def _key_unit(key):
    for suffix, unit in _SUFFIX_UNITS:
        if key.endswith(suffix):
            return unit
    raise KeyError(key)  # pragma: no cover - every default key has a unit suffix


def _scenario_segments(name, p):
    place = {"lat_deg": p["lat_deg"], "lon_deg": p["lon_deg"], "h_m": p["h_m"]}
    if name == "stationary":
        start = Start(**place, heading_deg=p["heading_deg"], roll_deg=p["roll_deg"], pitch_deg=p["pitch_deg"])
        return start, [Hold(duration_s=p["duration_s"])]
    if name == "flight":
        start = Start(**place, heading_deg=p["heading_deg"])
        return start, [
            Accelerate(accel_g=p["accel_g"], duration_s=p["accel_s"], ramp_s=p["accel_ramp_s"]),
            Climb(flight_path_deg=p["climb_deg"], duration_s=p["climb_s"], pullup_s=p["pullup_s"]),
            LevelOff(duration_s=p["leveloff_s"]),
            Hold(duration_s=p["level_s"]),
            Turn(bank_deg=p["bank_deg"], heading_change_deg=p["turn_deg"], roll_s=p["roll_s"]),
            Hold(until_s=p["duration_s"]),
        ]
    # ballistic
    start = Start(**place, heading_deg=p["heading_deg"], pitch_deg=90.0)
    boost = Boost(duration_s=min(p["duration_s"], p["burn_time_s"]), thrust_N=p["thrust_N"], mass_kg=p["mass_kg"],
                  propellant_kg=p["propellant_kg"], burn_time_s=p["burn_time_s"], ignition_s=p["ignition_s"],
                  pitch_over_at_s=p["vertical_s"], pitch_rate_deg_s=p["pitch_rate_deg_s"],
                  pitch_onset_s=p["pitch_onset_s"])
    segs = [boost]
    if p["duration_s"] > p["burn_time_s"]:
        segs.append(Hold(until_s=p["duration_s"]))
    return start, segs


def _speed_change(v0, v1, accel, ramp_s):
    """An accelerate from v0 to v1 at the magnitude accel (none if equal), its ramps at most its duration."""
    if v1 == v0:
        return []
    T = abs(v1 - v0) / accel
    return [Accelerate(accel_mps2=math.copysign(accel, v1 - v0), duration_s=T, ramp_s=min(ramp_s, T))]


#: The drive's keys that must be positive, and those that may be zero.
_DRIVE_POSITIVE = ("town_mps", "turn_mps", "road_mps", "accel_mps2", "brake_mps2", "ramp_s", "turn_radius_m",
                   "roundabout_radius_m", "road_radius_m", "tunnel_s")
_DRIVE_NONNEGATIVE = ("rest_s", "stop_s", "final_s")


def _drive_segments(p, road_s):
    """The drive's start, segments and the index of the tunnel (and of the road stretch after it)."""
    town, turn, road, acc, ramp = p["town_mps"], p["turn_mps"], p["road_mps"], p["accel_mps2"], p["ramp_s"]
    r_town, r_ring, r_road = p["turn_radius_m"], p["roundabout_radius_m"], p["road_radius_m"]

    def town_turn(deg):  # slow down, turn, speed up again
        return (_speed_change(town, turn, acc, ramp) + [RoadTurn(heading_change_deg=deg, radius_m=r_town, ramp_s=ramp)]
                + _speed_change(turn, town, acc, ramp))

    def bend(deg):
        return [RoadTurn(heading_change_deg=deg, radius_m=r_road, ramp_s=ramp)]

    start = Start(lat_deg=p["lat_deg"], lon_deg=p["lon_deg"], h_m=p["h_m"], heading_deg=p["heading_deg"])
    segs = [Hold(duration_s=p["rest_s"])] if p["rest_s"] > 0 else []
    segs += _speed_change(0.0, town, acc, ramp) + [Hold(duration_s=60.0)]
    segs += town_turn(90.0) + [Hold(duration_s=45.0)]
    segs += town_turn(-90.0) + [Hold(duration_s=40.0)]
    segs += [Stop(decel_mps2=p["brake_mps2"], ramp_s=ramp, hold_s=p["stop_s"])]  # a traffic light
    segs += _speed_change(0.0, town, acc, ramp) + [Hold(duration_s=30.0)]
    segs += _speed_change(town, turn, acc, ramp)  # the roundabout: in to the right, 270 deg round to the left, out
    segs += [RoadTurn(heading_change_deg=45.0, radius_m=r_ring, ramp_s=ramp),
             RoadTurn(heading_change_deg=-270.0, radius_m=r_ring, ramp_s=ramp),
             RoadTurn(heading_change_deg=45.0, radius_m=r_ring, ramp_s=ramp)]
    segs += _speed_change(turn, town, acc, ramp) + [Hold(duration_s=20.0)]
    segs += _speed_change(town, road, acc, ramp) + [Hold(duration_s=60.0)]
    segs += bend(30.0) + [Hold(duration_s=60.0)]
    tunnel = len(segs)
    segs += [Hold(duration_s=p["tunnel_s"]), Hold(duration_s=road_s)]
    segs += bend(-45.0) + [Hold(duration_s=60.0)] + bend(60.0) + [Hold(duration_s=60.0)]
    segs += _speed_change(road, town, acc, ramp) + [Hold(duration_s=40.0)]
    segs += town_turn(90.0) + [Hold(duration_s=30.0)]
    segs += [Stop(decel_mps2=p["brake_mps2"], ramp_s=ramp, hold_s=p["final_s"])]
    return start, segs, tunnel


def _nominal_s(segs):
    """The length of the drive's segments from their commanded numbers (the compilers' timing laws, see
    :mod:`covana.nav.trajectory`), the speed followed from rest: hold T; accelerate T + ramp; road turn
    |dchi| / w + ramp, w = min(V / R, |dchi| / ramp); stop V / a + min(ramp, V / a) + hold."""
    v, total = 0.0, 0.0
    for seg in segs:
        if isinstance(seg, Hold):
            total += seg.duration_s
        elif isinstance(seg, Accelerate):
            total += seg.duration_s + seg.ramp_s
            v += seg.accel_mps2 * seg.duration_s
        elif isinstance(seg, RoadTurn):
            dchi = abs(seg.heading_change_deg) * DEG
            total += dchi / min(v / seg.radius_m, dchi / seg.ramp_s) + seg.ramp_s
        else:  # Stop
            brake = v / seg.decel_mps2
            total += brake + min(seg.ramp_s, brake) + seg.hold_s
            v = 0.0
    return total


def _drive(p):
    """The drive, its road stretch after the tunnel sized so that the path lasts duration_s."""
    for key in _DRIVE_POSITIVE:
        if not p[key] > 0:
            raise CovanaValueError(f"{key}: expected a positive value for the drive, found {p[key]:g}")
    for key in _DRIVE_NONNEGATIVE:
        if not p[key] >= 0:
            raise CovanaValueError(f"{key}: expected a duration >= 0 for the drive, found {p[key]:g}")
    start, segs, tunnel = _drive_segments(p, 0.0)
    others_s = _nominal_s(segs)  # the road stretch after the tunnel (0 s here) takes up the rest
    road_s = p["duration_s"] - others_s
    if road_s < DRIVE_MIN_ROAD_S:
        raise CovanaValueError(
            f"duration_s: expected at least {others_s + DRIVE_MIN_ROAD_S:.6g} s for the drive with these settings "
            f"(its manoeuvres and {DRIVE_MIN_ROAD_S:g} s of road after the tunnel), found {p['duration_s']:g}")
    start, segs, tunnel = _drive_segments(p, road_s)
    path = build_path(start, segs, name="drive")
    _, a, b = path.segment_times[tunnel]
    path.info["tunnel_s"] = (a, b)
    return path


def scenario(name: str, **overrides) -> Path:
    """A built-in scenario: the paper's section V, or a car's ``drive``.

    Parameters
    ----------
    name : str
        One of :data:`SCENARIOS`: "stationary", "flight", "ballistic", "drive".
    **overrides
        Any default of :data:`SCENARIO_DEFAULTS` [name], a number in the unit
        of its name or a unit string: ``scenario("stationary", duration_s=3600)``,
        ``scenario("flight", accel_g=0.3)``, ``scenario("ballistic", thrust_N="150 kN")``.
        For ``ballistic`` a ``duration_s`` beyond ``burn_time_s`` coasts at the
        burn-out velocity.  For ``drive`` the road after the tunnel takes up
        ``duration_s`` (``scenario("drive", duration_s="1 h")``); the tunnel's
        start and end stay, in ``path.info["tunnel_s"]``.

    Returns
    -------
    Path
    """
    if name not in SCENARIOS:
        raise choice_error("name", name, SCENARIOS)
    params = dict(SCENARIO_DEFAULTS[name])
    for key, value in overrides.items():
        if key not in params:
            raise choice_error(f"scenario {name!r}: override", key, params)
        x = parse_quantity(value, _key_unit(key), name=key)
        if not math.isfinite(x):
            raise CovanaValueError(f"{key}: expected a finite number, found {value!r}")
        if key == "lat_deg":
            check_latitude_deg(x, key)
        elif key == "h_m":
            check_height_m(x, key)
        params[key] = x
    if not params["duration_s"] > 0:
        raise CovanaValueError(f"duration_s: expected a positive duration, found {params['duration_s']:g}")
    if name == "drive":
        return _drive(params)
    start, segs = _scenario_segments(name, params)
    return build_path(start, segs, name=name)
