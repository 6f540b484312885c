"""The start and the manoeuvre segments a user gives (dataclasses, TOML tables), parsed to SI.

Each quantity field carries its unit and the TOML key without the unit suffix;
:func:`_from_table` reads a TOML table, :func:`_normalize` parses every
quantity to a finite float in its unit.  The segments and their keys are
described in :mod:`covana.nav.trajectory` ("Segments").
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from covana.errors import CovanaTypeError, CovanaValueError, choice_error
from covana.units import parse_quantity

__all__ = ["Start", "Hold", "Accelerate", "Climb", "LevelOff", "Turn", "Roll", "PitchOver", "Boost", "RoadTurn",
           "Stop", "SEGMENT_KINDS"]


def _q(unit, base=None, *, default=None, required=False):
    """A quantity field: its unit and the TOML key without the unit suffix."""
    meta = {"unit": unit, "base": base, "required": required}
    if required:
        return field(default=None, metadata=meta)
    return field(default=default, metadata=meta)


@dataclass(frozen=True, kw_only=True)
class Start:
    """The start of a path.

    Each quantity may be a number in the unit of its name or a unit string
    (``lat_deg="36 deg"``).  The velocity points along (pitch, heading); the
    roll is the bank.  At rest, roll/pitch/heading are the attitude.
    """

    lat_deg: float = _q("deg", "lat", required=True)
    lon_deg: float = _q("deg", "lon", required=True)
    h_m: float = _q("m", "h", default=0.0)
    speed_mps: float = _q("m/s", "speed", default=0.0)
    heading_deg: float = _q("deg", "heading", default=0.0)
    roll_deg: float = _q("deg", "roll", default=0.0)
    pitch_deg: float = _q("deg", "pitch", default=0.0)


@dataclass(frozen=True, kw_only=True)
class Hold:
    """Steady state for ``duration_s`` or until the path time ``until_s``."""

    duration_s: float | None = _q("s", "duration")
    until_s: float | None = _q("s", "until")


@dataclass(frozen=True, kw_only=True)
class Accelerate:
    """Along-track acceleration ``accel_g`` (or ``accel_mps2``) for ``duration_s``.

    The acceleration ramps up and down by smootherstep over ``ramp_s``; the
    speed gained is exactly accel * duration_s, the segment lasts
    duration_s + ramp_s.
    """

    duration_s: float = _q("s", "duration", required=True)
    accel_g: float | None = _q("g", "accel")
    accel_mps2: float | None = _q("m/s^2")
    ramp_s: float = _q("s", "ramp", default=1.0)


@dataclass(frozen=True, kw_only=True)
class Climb:
    """Pull up to ``flight_path_deg`` over ``pullup_s``, then hold it ``duration_s``."""

    flight_path_deg: float = _q("deg", "flight_path", required=True)
    duration_s: float = _q("s", "duration", required=True)
    pullup_s: float = _q("s", "pullup", default=3.0)


@dataclass(frozen=True, kw_only=True)
class LevelOff:
    """Return to zero flight-path angle over ``duration_s``."""

    duration_s: float = _q("s", "duration", default=3.0)


@dataclass(frozen=True, kw_only=True)
class Turn:
    """Coordinated turn through ``heading_change_deg`` at ``bank_deg``.

    Roll-in and roll-out take ``roll_s`` each; the bank hold is solved so the
    heading change is exact.  ``duration_s`` (optional) fixes the segment
    length, the remainder flown wings-level.
    """

    bank_deg: float = _q("deg", "bank", required=True)
    heading_change_deg: float = _q("deg", "heading_change", required=True)
    roll_s: float = _q("s", "roll", default=2.0)
    duration_s: float | None = _q("s", "duration")


@dataclass(frozen=True, kw_only=True)
class Roll:
    """Roll to ``bank_deg`` over ``duration_s`` (smootherstep)."""

    bank_deg: float = _q("deg", "bank", required=True)
    duration_s: float = _q("s", "duration", default=2.0)


@dataclass(frozen=True, kw_only=True)
class PitchOver:
    """Flight-path-angle rate ``rate_deg_s`` (negative: nose down) for ``duration_s``.

    The rate ramps in and out over ``onset_s``; the angle changes by exactly
    rate * duration_s and the segment lasts duration_s + onset_s.
    """

    rate_deg_s: float = _q("deg/s", "rate", required=True)
    duration_s: float = _q("s", "duration", required=True)
    onset_s: float = _q("s", "onset", default=1.0)


@dataclass(frozen=True, kw_only=True)
class Boost:
    """Thrust along body x with gravity acting (eq. 9), pitch by a program.

    Defaults are a Scud-class single stage: 130 kN, 5900 kg at ignition,
    3700 kg of propellant burnt at a constant rate in 63 s; drag is
    neglected.  ``duration_s`` defaults to the burn time.
    """

    duration_s: float | None = _q("s", "duration")
    thrust_N: float = _q("N", "thrust", default=130e3)
    mass_kg: float = _q("kg", "mass", default=5900.0)
    propellant_kg: float = _q("kg", "propellant", default=3700.0)
    burn_time_s: float = _q("s", "burn_time", default=63.0)
    ignition_s: float = _q("s", "ignition", default=1.0)
    pitch_over_at_s: float = _q("s", "pitch_over_at", default=6.0)
    pitch_rate_deg_s: float = _q("deg/s", "pitch_rate", default=-1.4)
    pitch_onset_s: float = _q("s", "pitch_onset", default=1.0)


@dataclass(frozen=True, kw_only=True)
class RoadTurn:
    """An unbanked (road-vehicle) turn through ``heading_change_deg`` at the current speed.

    The track rate V_h / ``radius_m`` (or ``rate_deg_s``, a magnitude; V_h is
    the horizontal speed) ramps in and out by smootherstep over ``ramp_s``;
    the hold is solved so the heading change is exact.  Roll stays zero, so
    the centripetal acceleration V^2 / R loads the body y axis, and the
    velocity stays along body x (no side slip).
    """

    heading_change_deg: float = _q("deg", "heading_change", required=True)
    radius_m: float | None = _q("m", "radius")
    rate_deg_s: float | None = _q("deg/s", "rate")
    ramp_s: float = _q("s", "ramp", default=2.0)


@dataclass(frozen=True, kw_only=True)
class Stop:
    """Brake to rest at ``decel_mps2`` (or ``decel_g``, a magnitude), then stand ``hold_s``.

    The braking time is solved from the current speed (V / decel); the
    deceleration ramps in and out by smootherstep over ``ramp_s`` (shortened
    to the braking time when that is shorter), as in :class:`Accelerate`.
    """

    decel_mps2: float | None = _q("m/s^2", "decel")
    decel_g: float | None = _q("g")
    ramp_s: float = _q("s", "ramp", default=2.0)
    hold_s: float = _q("s", "hold", default=0.0)


#: Segment kind (the TOML ``kind``) -> dataclass.
SEGMENT_KINDS = {
    "hold": Hold, "accelerate": Accelerate, "climb": Climb, "level_off": LevelOff,
    "turn": Turn, "roll": Roll, "pitch_over": PitchOver, "boost": Boost,
    "road_turn": RoadTurn, "stop": Stop,
}
_KIND_OF = {cls: kind for kind, cls in SEGMENT_KINDS.items()}


def _field_keys(cls):
    names = {f.name: f for f in dataclasses.fields(cls)}
    bases = {f.metadata["base"]: f for f in dataclasses.fields(cls) if f.metadata.get("base")}
    return names, bases


def _from_table(cls, table, where):
    """Build a start/segment dataclass from a TOML table (or dict)."""
    names, bases = _field_keys(cls)
    kwargs = {}
    for key, value in table.items():
        if key == "kind" and cls is not Start:
            continue
        if key in names:
            f = names[key]
        elif key in bases:
            f = bases[key]
            if not isinstance(value, str):
                raise CovanaTypeError(
                    f"{where}.{key}: a bare number needs the unit in the key ({f.name} = {value!r}), "
                    f"or give a string with a unit ('{value} {f.metadata['unit']}')"
                )
        else:
            valid = sorted(set(names) | set(bases) | ({"kind"} if cls is not Start else set()))
            raise CovanaValueError(f"{where}: unknown key {key!r}; valid keys: {', '.join(valid)}")
        if f.name in kwargs:
            raise CovanaValueError(f"{where}.{f.name}: given twice ({f.name} and {f.metadata['base']})")
        kwargs[f.name] = value
    return cls(**kwargs)


def _normalize(obj, where):
    """Parse every quantity field of a dataclass to a float in its unit."""
    values = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if value is None:
            if f.metadata.get("required"):
                raise CovanaValueError(f"{where}.{f.name}: missing (required)")
            values[f.name] = None
            continue
        x = parse_quantity(value, f.metadata["unit"], name=f"{where}.{f.name}")
        if not math.isfinite(x):
            raise CovanaValueError(f"{where}.{f.name}: expected a finite number, found {value!r}")
        values[f.name] = x
    return dataclasses.replace(obj, **values)


def _coerce_segment(seg, i):
    where = f"segment[{i}]"
    if isinstance(seg, dict):
        kind = seg.get("kind")
        if kind is None:
            raise CovanaValueError(f"{where}.kind: missing; valid kinds: {', '.join(sorted(SEGMENT_KINDS))}")
        if kind not in SEGMENT_KINDS:
            raise choice_error(f"{where}.kind", kind, SEGMENT_KINDS)
        seg = _from_table(SEGMENT_KINDS[kind], seg, where)
    elif type(seg) not in _KIND_OF:
        raise CovanaTypeError(
            f"{where}: expected a segment ({', '.join(c.__name__ for c in SEGMENT_KINDS.values())}) "
            f"or a dict with 'kind', found {type(seg).__name__}"
        )
    return _normalize(seg, where)


def _positive(x, where, what="a positive duration"):
    if x is None or not x > 0:
        raise CovanaValueError(f"{where}: expected {what}, found {x if x is not None else 'nothing'}")


def _nonnegative(x, where):
    if x < 0:
        raise CovanaValueError(f"{where}: expected a duration >= 0, found {x:g}")
