"""Reference trajectories: manoeuvre segments to a continuous reference path.

A start state and a list of segments (Python dataclasses or a TOML file)
become a :class:`Path`: a continuous reference that can be evaluated at any
time in ``[0, duration_s]`` (:meth:`Path.evaluate`) and sampled on a uniform
grid (:meth:`Path.sample`).  Each evaluation returns a :class:`Trajectory`,
a frozen stack of samples with time as the leading axis.

How the path is made
--------------------
Every segment is cut into pieces on which its commands are smooth, and each
piece is one ODE integrated by scipy's DOP853 (rtol 1e-12) with dense output.
At evaluation time the state is read from the dense output and every
derivative is the ODE's right-hand side at that state, so

* latitude, longitude and height are the integral of ``v_n`` through eq. 15
  (:meth:`covana.nav.earth.Ellipsoid.position_rates`);
* ``a_n`` is the exact time derivative of the NED components of ``v_n``
  (never a finite difference);
* ``omega_nb_b`` is the exact body rate of ``C_nb``: the Euler-angle rates
  mapped by :func:`covana.nav.frames.body_rate_matrix` (the inverse of eq. 3, not
  singular at pitch 90 deg).

Two kinds of motion are integrated:

*Path segments* (hold, accelerate, climb, level_off, turn, roll, pitch_over,
road_turn, stop) fly a kinematic path whose state is (L, lambda, h, V, gamma, chi): speed,
flight-path angle and track.  The velocity is
``v_n = V [cos g cos chi, cos g sin chi, -sin g]`` and the attitude follows
the velocity: yaw = track, pitch = flight-path angle, roll = bank.  Turns are
coordinated for the local normal gravity gamma(L, h)::

    chi-dot = tan(bank) (gamma cos g + V g-dot) / (V cos g)

which is g tan(bank) / V in a level turn: the body-y specific force is then
zero apart from the Coriolis and transport terms of eq. 9,
``(2 omega_ie_n + omega_en_n) x v_n``, at most 2 Omega V + V^2/R (about
3.5 mg at 190 m/s), which a straight track on the rotating Earth also needs.
A road vehicle's turn (``road_turn``) is unbanked: the bank stays zero and the
track rate is commanded instead, ``chi-dot = V cos g / R``, so the centripetal
acceleration V^2 / R loads the body y axis (``a_b = omega_nb_b x v_b``) and the
velocity stays along body x: ``C_bn v_n = [V, 0, 0]`` at every instant, the
non-holonomic constraint of a wheeled vehicle that does not slip.

*Boost* segments integrate the navigation equation (eq. 9,
:meth:`covana.nav.earth.Ellipsoid.velocity_rate_n`) with a thrust specific force
along body x, ``f_b = [F / m(t), 0, 0]``, gravity acting, drag neglected,
constant mass flow.  The attitude is prescribed: roll and yaw held, pitch by a
pitch program.  At ignition the body specific force blends (smootherstep over
``ignition_s``) from its value at the end of the previous segment (at rest on
the pad: the 1 g ground reaction) into thrust / mass, so the vehicle leaves
rest smoothly.  After a boost only ``hold`` (constant velocity and attitude)
or another ``boost`` may follow, unless the body x axis is along the velocity.

Smooth transitions
------------------
Every commanded quantity changes with the quintic smootherstep
s(x) = 10 x^3 - 15 x^4 + 6 x^5 (s' and s'' vanish at both ends):

* rates that ramp (along-track acceleration, flight-path-angle rate of a
  pitch-over, a road turn's track rate, the boost's pitch rate) follow a trapezoid whose ramps are
  smootherstep; the ramps keep the area: ``accelerate`` at a for duration_s
  gains exactly a * duration_s of speed and lasts ``duration_s + ramp_s``
  (half a ramp at each end is added);
* angles that change (bank in roll/turn, flight-path angle in the pull-up of
  ``climb`` and in ``level_off``) follow smootherstep from the old to the new
  value over the transition time, so their rate starts and ends at zero with
  a continuous angular acceleration.

So ``a_n`` and ``omega_nb_b`` are continuous at every segment boundary and
the IMU signals have no impulses (a ``hold`` appended by
:meth:`Path.with_duration` after a burn is the exception: an engine cut-off
steps the specific force).

Segments (Python dataclasses; TOML ``[[segment]]`` with ``kind = ...``)
------------------------------------------------------------------------
All angles are signed: a positive heading change turns right (clockwise seen
from above: north to east); positive rates raise the nose.  Segments are
numbered from 0 in error messages (``segment[3].duration_s``).

``hold`` :class:`Hold` (``duration_s`` or ``until_s``, exactly one)
    Continue in steady state: at rest, or at constant speed, flight-path
    angle and bank (a banked hold keeps turning); after a boost, constant
    velocity and attitude.  ``until_s`` is the end time on the path's clock.
``accelerate`` :class:`Accelerate` (``accel_g`` or ``accel_mps2``, ``duration_s``, ``ramp_s`` = 1)
    Along-track acceleration (negative slows down); lasts duration_s + ramp_s.
``climb`` :class:`Climb` (``flight_path_deg``, ``duration_s``, ``pullup_s`` = 3)
    Pull up (or push over) to a flight-path angle over ``pullup_s``, then
    hold it for ``duration_s``.
``level_off`` :class:`LevelOff` (``duration_s`` = 3)
    Back to zero flight-path angle over ``duration_s``.
``turn`` :class:`Turn` (``bank_deg``, ``heading_change_deg``, ``roll_s`` = 2, ``duration_s`` optional)
    Roll in to the bank over ``roll_s``, hold it, roll out over ``roll_s``;
    the hold time is solved so that the heading change (roll-in and roll-out
    included) is exact.  ``bank_deg`` is a magnitude: the side is the sign of
    ``heading_change_deg`` (a negative bank must agree with it).  When the
    roll-in and roll-out alone would overshoot the heading change, the bank is
    reduced.  With ``duration_s`` the segment lasts that long: the turn first,
    then wings-level flight; too short a duration is an error.  Starts
    wings-level.
``roll`` :class:`Roll` (``bank_deg``, ``duration_s`` = 2)
    Roll to a bank angle; in flight the turn that bank implies starts with it.
    At rest it is a pure attitude change.
``pitch_over`` :class:`PitchOver` (``rate_deg_s``, ``duration_s``, ``onset_s`` = 1)
    Change the flight-path angle at a rate (negative: nose down) for an
    equivalent duration_s (rate * duration_s exactly); lasts duration_s + onset_s.
``boost`` :class:`Boost` (Scud-class defaults)
    ``thrust_N`` = 130e3, ``mass_kg`` = 5900 (at ignition), ``propellant_kg``
    = 3700, ``burn_time_s`` = 63 (constant mass flow), ``duration_s`` (default:
    the burn time, at most the burn time), ``ignition_s`` = 1,
    ``pitch_over_at_s`` = 6 (centre of the onset of the pitch program),
    ``pitch_rate_deg_s`` = -1.4, ``pitch_onset_s`` = 1.  The pitch rate ramps
    from 0 to ``pitch_rate_deg_s`` over ``pitch_onset_s`` centred on
    ``pitch_over_at_s``, so the pitch at time t > onset is exactly
    ``pitch0 + rate (t - pitch_over_at_s)``.
``road_turn`` :class:`RoadTurn` (``heading_change_deg``, ``radius_m`` or ``rate_deg_s``, ``ramp_s`` = 2)
    An unbanked turn at the current speed: the track rate V_h / R (V_h the
    horizontal speed; or ``rate_deg_s``) ramps in and out by smootherstep
    over ``ramp_s``, and the hold between is solved so the heading change is
    exact (it lasts |heading change| / rate + ramp_s).  ``radius_m`` and
    ``rate_deg_s`` are magnitudes: the side is the sign of the heading change.
    When the ramps alone would overshoot, the rate is lowered (no hold).  Roll
    stays zero; needs speed and an unbanked vehicle.
``stop`` :class:`Stop` (``decel_mps2`` or ``decel_g``, ``ramp_s`` = 2, ``hold_s`` = 0)
    Brake to rest at the deceleration (a magnitude): the braking time V / a
    is solved from the current speed, the deceleration ramped in and out over
    ``ramp_s`` (at most the braking time) as in ``accelerate``, so the stop
    lasts V / a + ramp_s; then stand for ``hold_s``.
``csv`` (TOML only, ``file``; the only segment, no ``[start]``)
    The user's time series, see :func:`path_from_csv`.

The start :class:`Start`: ``lat_deg``, ``lon_deg`` (required), ``h_m`` = 0,
``speed_mps`` = 0, ``heading_deg`` = 0, ``roll_deg`` = 0, ``pitch_deg`` = 0.
The velocity points along (pitch, heading) and the roll is the bank; at rest
they are the attitude (``pitch_deg = 90`` stands a missile on its pad).

TOML files
----------
Top-level keys: ``name`` and ``description`` (strings, optional), a
``[start]`` table and ``[[segment]]`` tables, each with ``kind``.  A key is a
field name with its unit (``duration_s = 48``, a bare number in that unit), or
the field name without its unit suffix with a unit string parsed by
:mod:`covana.units` (``duration = "48 s"``, ``accel = "0.4 g"``,
``bank = "45 deg"``, ``thrust = "130 kN"``, ``mass = "5.9 t"``).  A unit
string is also accepted under the full name (``accel_mps2 = "0.4 g"``).
Unknown keys are errors.  See ``examples/flight.toml``,
``examples/ballistic.toml`` and ``examples/stationary.toml``, which reproduce
the built-in scenarios.

Built-in scenarios (:data:`SCENARIOS`, :func:`scenario`)
--------------------------------------------------------
The first three are section V of Hong, Kwon & Kwon (2000), with the
corrections of ``shared/docs/equations.md``; ``drive`` is a car's.  Every
number is an override of :func:`scenario` (see :data:`SCENARIO_DEFAULTS`).

``stationary``
    36 deg N, 126 deg E, 0 m, level, heading north, 41 h.
``flight``
    From rest at the same point: accelerate north at 0.4 g for 48 s (1 s
    ramps, area kept: 188.29 m/s), climb at 12 deg for 50 s (3 s pull-up),
    level off (3 s), level 200 s, a 45 deg-bank coordinated turn through
    exactly 90 deg to the east (2 s roll-in and roll-out, hold solved), level
    until 600 s.
``ballistic``
    A Scud-class boost to burn-out at 63 s from the pad, pitch 90 deg (body x
    up), heading north: 6 s vertical rise, then a pitch-over at 1.4 deg/s to
    10.2 deg at burn-out; thrust 130 kN, 5900 kg at ignition, 3700 kg of
    propellant, so the axial specific force rises from 2.25 g to 6.0 g.
``drive``
    1200 s by car on a flat road at 45 deg N, 7 deg E, 200 m, from rest heading
    north: 10 s at rest, town at 13 m/s (1.5 m/s^2, 2 s ramps) with a right and
    a left 90 deg turn (slowed to 7 m/s, radius 20 m, 0.25 g), a stop at 2 m/s^2
    held 20 s, a roundabout (45 deg right, 270 deg left, 45 deg right, radius
    20 m), the road at 25 m/s with a 30 deg bend (radius 400 m), a straight
    tunnel of 120 s at 25 m/s (``path.info["tunnel_s"]``, its start and end on
    the path's clock: 468.1 to 588.1 s with the defaults), the road on (it takes up whatever
    ``duration_s`` leaves), bends of -45 and 60 deg, back to town, a right
    turn and a final stop held 30 s.  Roll and pitch are zero throughout and
    the body-frame velocity is (V, 0, 0).  ``path.info["stops"]`` and
    ``path.info["road_turns"]`` list what each stop and turn solved.

Physical limits
---------------
A start, a scenario override, a CSV row and every instant of the integrated
path must keep the latitude within (-90, 90) deg (and 0.1 deg off the poles
while integrating), the height within [-12, 100] km (the validity range of
the normal gravity formula) and the speed below the orbital 7905 m/s; the
error names the key or segment, the value found, the range and, during the
integration, the time (:mod:`covana.nav.limits`).

Modules
-------
:mod:`~covana.nav.trajectory.path`
    :class:`Trajectory` (the samples), :class:`Path` (evaluate, sample,
    with_duration) and :func:`build_path`.
:mod:`~covana.nav.trajectory.segments`
    :class:`Start` and the segment dataclasses, parsed from TOML tables.
:mod:`~covana.nav.trajectory.maneuvers`
    One compiler per segment kind: segment and state to smooth pieces.
:mod:`~covana.nav.trajectory.pieces`
    The ODE of each kind of piece and its integration.
:mod:`~covana.nav.trajectory.shapes`
    :func:`smootherstep` and the blends built on it.
:mod:`~covana.nav.trajectory.scenarios`
    :data:`SCENARIOS`, :data:`SCENARIO_DEFAULTS`, :func:`scenario`.
:mod:`~covana.nav.trajectory.files`
    :func:`load_path` (a name, a TOML or a CSV file) and :func:`path_from_csv`.

Every name is importable from ``covana.nav.trajectory`` itself.
"""

from __future__ import annotations

from covana.nav.trajectory.files import load_path, path_from_csv
from covana.nav.trajectory.path import CSV_COLUMNS, Path, Trajectory, build_path  # noqa: F401 (CSV_COLUMNS)
from covana.nav.trajectory.pieces import POLE_LIMIT_RAD, RTOL  # noqa: F401 (module constants, as before)
from covana.nav.trajectory.scenarios import SCENARIO_DEFAULTS, SCENARIOS, scenario
from covana.nav.trajectory.segments import (SEGMENT_KINDS, Accelerate, Boost, Climb, Hold, LevelOff, PitchOver, RoadTurn,
                                            Roll, Start, Stop, Turn)
from covana.nav.trajectory.shapes import smootherstep

__all__ = [
    "Trajectory", "Path", "Start", "Hold", "Accelerate", "Climb", "LevelOff", "Turn", "Roll",
    "PitchOver", "Boost", "RoadTurn", "Stop", "SEGMENT_KINDS", "SCENARIOS", "SCENARIO_DEFAULTS", "build_path",
    "scenario", "load_path", "path_from_csv", "smootherstep",
]
