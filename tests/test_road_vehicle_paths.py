"""Road-vehicle paths (issue 18 item 7): the unbanked ``road_turn``, the ``stop`` and the built-in ``drive``.

The truths are the test's own: the WGS-84 radii and rates written out again here, the body frame of a
level vehicle built from its yaw (roll and pitch are checked to be zero), the centripetal acceleration
V^2 / R from the speed and the radius given, the rigid-body kinematics a_b = omega_nb_b x v_b + V-dot x_b
of a vehicle whose velocity stays along body x, and Simpson's rule on the path's velocity against its
position.  Tolerances are in physical units, each with its reason.
"""

import math

import numpy as np
import pytest

from covana.errors import CovanaTypeError, CovanaValueError
from covana.nav.imu import inverse_mechanization
from covana.nav.trajectory import Accelerate, Hold, Start, build_path, scenario

# -- the test's own constants -------------------------------------------------------------------------
A_M = 6378137.0  # WGS-84 semi-major axis
E2 = 6.69437999014e-3  # WGS-84 first eccentricity squared
OMEGA_IE = 7.292115e-5  # WGS-84 earth rate (rad/s)
D2R = math.pi / 180.0
START = dict(lat_deg=45.0, lon_deg=7.0, h_m=200.0)

# tolerances and why
V_NHC_MPS = 1e-9  # body-frame lateral/vertical speed: v_n and C_nb are built from the same (V, chi): rounding only
HEADING_DEG = 1e-9  # the heading change: the hold is solved to 1e-13 rad; DOP853 integrates the quintic rate exactly
F_MPS2 = 1e-9  # centripetal and kinematic accelerations of a few m/s^2: rounding of the exact a_n (1e-15 relative)


def radii(lat):
    s2 = np.sin(lat) ** 2
    return A_M * (1 - E2) / (1 - E2 * s2) ** 1.5, A_M / np.sqrt(1 - E2 * s2)  # R_M (meridian), R_N (prime vertical)


def body(tr, x_n):
    """x_b of a level vehicle (roll = pitch = 0): the yaw rotation only."""
    psi = tr.euler_rad[:, 2]
    c, s = np.cos(psi), np.sin(psi)
    return np.column_stack([c * x_n[:, 0] + s * x_n[:, 1], -s * x_n[:, 0] + c * x_n[:, 1], x_n[:, 2]])


def coriolis_transport_n(tr):
    """(2 omega_ie_n + omega_en_n) x v_n, eq. 9's Coriolis and transport term, from the textbook rates."""
    L, h, v = tr.lat_rad, tr.h_m, tr.v_n
    RM, RN = radii(L)
    w_ie = OMEGA_IE * np.column_stack([np.cos(L), 0 * L, -np.sin(L)])
    w_en = np.column_stack([v[:, 1] / (RN + h), -v[:, 0] / (RM + h), -v[:, 1] * np.tan(L) / (RN + h)])
    return np.cross(2 * w_ie + w_en, v)


def phases(path, label):
    return [(a, b) for k, a, b in path.phase_times if k == label]


def segments(path, kind):
    return [(a, b) for k, a, b in path.segment_times if k == kind]


@pytest.fixture(scope="module")
def turns():
    """Right and left road turns from 12 m/s, by radius and by rate, one whose ramps alone would overshoot,
    then a stop with a hold and a restart."""
    return build_path(Start(**START, speed_mps=12.0, heading_deg=10.0), [
        Hold(duration_s=3.0),
        {"kind": "road_turn", "heading_change_deg": 90.0, "radius_m": 20.0},
        Hold(duration_s=2.0),
        {"kind": "road_turn", "heading_change": "-270 deg", "radius": "25 m", "ramp_s": 1.5},
        {"kind": "road_turn", "heading_change_deg": 37.5, "rate_deg_s": 15.0},
        {"kind": "road_turn", "heading_change_deg": -5.0, "radius_m": 15.0, "ramp_s": 2.0},  # ramps overshoot
        Hold(duration_s=2.0),
        {"kind": "stop", "decel": "0.25 g", "hold_s": 12.0},
        Accelerate(accel_mps2=1.0, duration_s=5.0),
    ], name="turns")


@pytest.fixture(scope="module")
def drive():
    return scenario("drive")


# -- road_turn ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("index, change_deg", [(1, 90.0), (3, -270.0), (4, 37.5), (5, -5.0)])
def test_road_turn_heading_change_is_exact(turns, index, change_deg):
    kind, a, b = turns.segment_times[index]
    assert kind == "road_turn"
    tr = turns.evaluate(np.linspace(a, b, 4001))
    yaw = np.unwrap(tr.euler_rad[:, 2])
    assert abs((yaw[-1] - yaw[0]) / D2R - change_deg) < HEADING_DEG
    # and the track (the velocity's azimuth) is the yaw: no side slip
    track = np.unwrap(np.arctan2(tr.v_n[:, 1], tr.v_n[:, 0]))
    assert np.max(np.abs(track - yaw)) / D2R < HEADING_DEG


def test_road_turn_is_unbanked_level_and_slips_nowhere(turns):
    tr = turns.evaluate(np.linspace(0.0, turns.duration_s, 20001))  # 5 ms apart
    assert np.all(tr.euler_rad[:, :2] == 0.0)  # roll and pitch held at zero
    v_b = body(tr, tr.v_n)
    assert np.max(np.abs(v_b[:, 1:])) < V_NHC_MPS
    # the code's own C_nb agrees with the level body frame used here
    np.testing.assert_allclose(np.einsum("kji,kj->ki", tr.C_nb, tr.v_n), v_b, rtol=0, atol=V_NHC_MPS)
    assert np.all(tr.h_m == 200.0) and np.all(tr.v_n[:, 2] == 0.0)  # a flat road


def test_road_turn_loads_the_body_y_axis_with_v2_over_r(turns):
    f_all = []
    for (a, b), radius, sign in zip(phases(turns, "road_turn.hold")[:2], (20.0, 25.0), (1.0, -1.0)):
        tr = turns.evaluate(np.linspace(a, b, 201))
        V = np.linalg.norm(tr.v_n, axis=1)
        np.testing.assert_allclose(V, 12.0, rtol=0, atol=1e-9)  # the current speed is kept (m/s, rounding)
        # the kinematic (Earth-relative) acceleration in body axes is V^2 / R to the side of the turn
        a_b = body(tr, tr.a_n)
        np.testing.assert_allclose(a_b[:, 1], sign * V**2 / radius, rtol=0, atol=F_MPS2)
        np.testing.assert_allclose(a_b[:, [0, 2]], 0.0, rtol=0, atol=F_MPS2)
        np.testing.assert_allclose(tr.omega_nb_b[:, 2], sign * V / radius, rtol=0, atol=1e-12)  # rad/s
        # the accelerometer's y: V^2 / R plus eq. 9's Coriolis and transport terms (2 Omega V sin L ~ 1.2 mm/s^2)
        f_b, _ = inverse_mechanization(tr)
        expected = sign * V**2 / radius + body(tr, coriolis_transport_n(tr))[:, 1]
        np.testing.assert_allclose(f_b[:, 1], expected, rtol=0, atol=F_MPS2)
        f_all.append(f_b[:, 1])
    assert f_all[0].min() > 7.0 and f_all[1].max() < -5.0  # right turns load +y, left turns -y
    # the rate-given turn: omega = 15 deg/s, so R = V / omega
    (a, b) = phases(turns, "road_turn.hold")[2]
    tr = turns.evaluate(np.linspace(a, b, 51))
    np.testing.assert_allclose(body(tr, tr.a_n)[:, 1], 12.0 * 15.0 * D2R, rtol=0, atol=F_MPS2)


def test_kinematics_of_a_vehicle_without_side_slip(turns):
    """a_b = omega_nb_b x v_b + V-dot x_b everywhere (ramps, turns, braking), with v_b = (V, 0, 0)."""
    t = np.linspace(0.0, turns.duration_s, 8001)
    tr = turns.evaluate(t)
    V = np.linalg.norm(tr.v_n, axis=1)
    v_b = np.column_stack([V, 0 * V, 0 * V])
    along = np.einsum("ki,ki->k", tr.a_n, tr.v_n) / np.where(V > 0, V, 1.0)  # V-dot
    expected = np.cross(tr.omega_nb_b, v_b) + np.column_stack([along, 0 * V, 0 * V])
    np.testing.assert_allclose(body(tr, tr.a_n), expected, rtol=0, atol=F_MPS2)
    # the yaw rate ramps from zero and back to zero at every road turn's ends (smooth entry and exit)
    for a, b in segments(turns, "road_turn"):
        ends = turns.evaluate([a, b])
        assert np.max(np.abs(ends.omega_nb_b)) < 1e-12  # rad/s


def test_stop_decelerates_to_rest_and_holds(turns):
    (a, b), = segments(turns, "stop")
    speed_before = np.linalg.norm(turns.evaluate([a]).v_n)
    np.testing.assert_allclose(speed_before, 12.0, atol=1e-9)
    decel = 0.25 * 9.80665
    brake = 12.0 / decel  # the braking time at full deceleration; the 2 s ramps keep the area
    assert b - a == pytest.approx(brake + 2.0 + 12.0, abs=1e-9)  # brake + ramp + hold (s)
    tr = turns.evaluate(np.linspace(a, b, 3001))
    V = np.linalg.norm(tr.v_n, axis=1)
    rest = tr.time_s >= a + brake + 2.0 - 1e-9
    assert np.all(V[rest] == 0.0) and np.all(np.diff(V[~rest]) <= 1e-12)  # monotone braking, then at rest
    mid = turns.evaluate([a + 1.0 + brake / 2]).a_n  # full deceleration in the middle
    assert np.linalg.norm(mid) == pytest.approx(decel, abs=1e-9)


# -- the drive -------------------------------------------------------------------------------------------
def test_drive_lasts_about_20_minutes_and_stops(drive):
    assert 15 * 60 <= drive.duration_s <= 25 * 60
    tr = drive.sample(10.0)
    V = np.linalg.norm(tr.v_n, axis=1)
    # runs of rest (speed < 1e-6 m/s) of at least 10 s: the start, the traffic light, the end
    still = np.concatenate([[0], (V < 1e-6).astype(int), [0]])
    edges = np.flatnonzero(np.diff(still))
    runs = [(tr.time_s[i], tr.time_s[j - 1]) for i, j in zip(edges[::2], edges[1::2])]
    long_runs = [r for r in runs if r[1] - r[0] >= 10.0]
    assert len(long_runs) >= 3 and long_runs[-1][1] == drive.duration_s
    assert any(a > 60.0 and b < drive.duration_s - 60.0 for a, b in long_runs)  # a stop on the way
    assert 12.0 < V.max() < 30.0  # town and road speeds of a car


def test_drive_turns_both_ways_with_a_roundabout(drive):
    tr = drive.sample(10.0)
    heading = np.unwrap(tr.euler_rad[:, 2])  # the yaw: the track while moving, held at rest
    rate = np.gradient(heading, tr.time_s)
    assert rate.max() > 0.2 and rate.min() < -0.2  # rad/s: right and left town turns
    # the largest heading change in one direction without a pause: the roundabout, at least 240 deg
    side = np.where(rate > 0.05, 1, np.where(rate < -0.05, -1, 0))
    cut = np.flatnonzero(np.diff(side)) + 1
    best = max(abs(heading[run[-1]] - heading[run[0]]) / D2R
               for run in np.split(np.arange(len(side)), cut) if side[run[0]] != 0)
    assert best > 240.0
    # a car's lateral acceleration: below 0.3 g everywhere
    f_b, _ = inverse_mechanization(tr)
    assert np.max(np.abs(f_b[:, 1])) < 0.3 * 9.80665


def test_drive_tunnel_is_straight_at_constant_speed(drive):
    a, b = drive.info["tunnel_s"]
    assert b - a >= 90.0 and 0.0 < a < b < drive.duration_s
    tr = drive.evaluate(np.linspace(a, b, 2001))
    yaw = tr.euler_rad[:, 2]
    assert np.max(np.abs(yaw - yaw[0])) / D2R < 1e-9
    track = np.arctan2(tr.v_n[:, 1], tr.v_n[:, 0])
    assert np.max(np.abs(track - yaw[0])) / D2R < 1e-9
    V = np.linalg.norm(tr.v_n, axis=1)
    assert np.max(np.abs(V - V[0])) < 1e-9 and V[0] > 20.0  # m/s: a road speed
    assert np.max(np.abs(tr.a_n)) < 1e-12 and np.max(np.abs(tr.omega_nb_b)) < 1e-15


def test_drive_is_a_flat_road_without_side_slip(drive):
    tr = drive.sample(20.0)
    assert np.all(tr.euler_rad[:, :2] == 0.0)  # roll and pitch zero everywhere
    assert np.all(tr.h_m == 200.0) and np.all(tr.v_n[:, 2] == 0.0)
    v_b = body(tr, tr.v_n)
    assert np.max(np.abs(v_b[:, 1:])) < V_NHC_MPS  # NHC: body-frame lateral and vertical velocity zero
    np.testing.assert_allclose(np.einsum("kji,kj->ki", tr.C_nb, tr.v_n)[:, 1:], 0.0, rtol=0, atol=V_NHC_MPS)
    assert np.all(v_b[:, 0] >= -1e-9)  # never backwards


def test_drive_position_is_the_integral_of_its_velocity(drive):
    """Simpson's rule on eq. 15's rates (the test's own radii) at 20 Hz against the path's positions.

    Simpson's error is (h^4 / 180) int |f''''| dt: the velocity's 4th derivative reaches ~20 m/s^5 only in
    the ~40 s of turn ramps (V omega / ramp^3 x 60, the smootherstep's 3rd derivative), so
    0.05^4 / 180 x 40 s x 20 m/s^5 = 3e-5 m; 1e-4 m is that bound with margin.
    """
    tr = drive.sample(20.0)
    h = tr.time_s[1] - tr.time_s[0]
    L, lam, H = tr.lat_rad, tr.lon_rad, tr.h_m
    RM, RN = radii(L)
    rates = [tr.v_n[:, 0] / (RM + H), tr.v_n[:, 1] / ((RN + H) * np.cos(L)), -tr.v_n[:, 2]]

    def simpson(f):
        return np.concatenate([[0.0], np.cumsum((f[0:-2:2] + 4 * f[1:-1:2] + f[2::2]) * h / 3)])

    north_m = (L[0] + simpson(rates[0]) - L[::2]) * (RM[::2] + H[::2])
    east_m = (lam[0] + simpson(rates[1]) - lam[::2]) * (RN[::2] + H[::2]) * np.cos(L[::2])
    up_m = H[0] + simpson(rates[2]) - H[::2]
    assert max(np.max(np.abs(north_m)), np.max(np.abs(east_m)), np.max(np.abs(up_m))) < 1e-4
    # and it went somewhere: kilometres from the start
    assert np.hypot((L - L[0]) * RM, (lam - lam[0]) * RN * np.cos(L)).max() > 2000.0


def test_drive_duration_is_taken_up_by_the_road_after_the_tunnel(drive):
    long = scenario("drive", duration_s="1 h")
    assert long.duration_s == 3600.0 and drive.duration_s == 1200.0
    assert long.info["tunnel_s"] == pytest.approx(drive.info["tunnel_s"], abs=1e-9)  # the tunnel does not move
    assert long.evaluate([3000.0]).v_n[0] @ long.evaluate([3000.0]).v_n[0] > 20.0**2  # on the road at 50 min


# -- bad input -------------------------------------------------------------------------------------------
MOVING = Start(**START, speed_mps=10.0)
AT_REST = Start(**START)
BAD = [
    (MOVING, {"kind": "road_turn", "heading_change_deg": 90, "radius_m": 0}, "segment[0].radius_m",
     "expected a positive radius", "found 0"),
    (MOVING, {"kind": "road_turn", "heading_change_deg": 90, "radius_m": -20}, "segment[0].radius_m",
     "expected a positive radius", "found -20"),
    (MOVING, {"kind": "road_turn", "heading_change_deg": 90, "rate_deg_s": -5}, "segment[0].rate_deg_s",
     "expected a positive rate", "found -5"),
    (MOVING, {"kind": "road_turn", "heading_change_deg": 90}, "segment[0]", "exactly one of radius_m and rate_deg_s",
     "found neither"),
    (MOVING, {"kind": "road_turn", "heading_change_deg": 90, "radius_m": 20, "rate_deg_s": 5}, "segment[0]",
     "exactly one of radius_m and rate_deg_s", "found both"),
    (MOVING, {"kind": "road_turn", "heading_change_deg": 0, "radius_m": 20}, "segment[0].heading_change_deg",
     "expected a nonzero heading change", "found 0"),
    (MOVING, {"kind": "road_turn", "heading_change_deg": 4000, "radius_m": 20}, "segment[0].heading_change_deg",
     "expected at most 3600", "found 4000"),
    (MOVING, {"kind": "road_turn", "heading_change_deg": 90, "radius_m": 20, "ramp_s": 0}, "segment[0].ramp_s",
     "expected a positive duration", "found 0"),
    (AT_REST, {"kind": "road_turn", "heading_change_deg": 90, "radius_m": 20}, "segment[0] (road_turn)",
     "expected a moving vehicle", "found it at rest"),
    (Start(**START, speed_mps=10.0, roll_deg=10.0), {"kind": "road_turn", "heading_change_deg": 90, "radius_m": 20},
     "segment[0] (road_turn)", "expected an unbanked", "found a bank of 10 deg"),
    (MOVING, {"kind": "stop", "decel_mps2": 0}, "segment[0].decel_mps2", "expected a positive deceleration",
     "found 0"),
    (MOVING, {"kind": "stop", "decel_g": -0.2}, "segment[0].decel_g", "expected a positive deceleration",
     "found -0.2"),
    (MOVING, {"kind": "stop"}, "segment[0]", "exactly one of decel_mps2 and decel_g", "found neither"),
    (MOVING, {"kind": "stop", "decel_mps2": 2, "decel_g": 0.2}, "segment[0]", "exactly one of decel_mps2 and decel_g",
     "found both"),
    (MOVING, {"kind": "stop", "decel_mps2": 2, "hold_s": -1}, "segment[0].hold_s", "expected a duration >= 0",
     "found -1"),
    (AT_REST, {"kind": "stop", "decel_mps2": 2}, "segment[0] (stop)", "expected a moving vehicle",
     "found it at rest"),
    (Start(**START, speed_mps=10.0, roll_deg=5.0), {"kind": "stop", "decel_mps2": 2}, "segment[0] (stop)",
     "expected an unbanked", "found a bank of 5 deg"),
    (MOVING, {"kind": "stop", "decel_mps2": 2, "brake_s": 3}, "segment[0]", "unknown key 'brake_s'",
     "valid keys: decel, decel_g, decel_mps2, hold, hold_s, kind, ramp, ramp_s"),
]


@pytest.mark.parametrize("start, seg, key, expected, found", BAD, ids=[f"{s['kind']}-{i}" for i, (_, s, *_r) in
                                                                        enumerate(BAD)])
def test_bad_input_is_one_line_naming_key_expected_found(start, seg, key, expected, found):
    with pytest.raises(CovanaValueError) as exc:
        build_path(start, [seg])
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(key) and expected in msg and found in msg, msg


def test_a_bare_number_needs_the_unit_in_the_key():
    with pytest.raises(CovanaTypeError, match=r"segment\[0\]\.radius: a bare number needs the unit in the key"):
        build_path(MOVING, [{"kind": "road_turn", "heading_change_deg": 90, "radius": 20}])


@pytest.mark.parametrize("overrides, key, expected", [
    ({"town_mps": 0}, "town_mps", "expected a positive value for the drive, found 0"),
    ({"turn_radius_m": -3}, "turn_radius_m", "expected a positive value for the drive, found -3"),
    ({"stop_s": -1}, "stop_s", "expected a duration >= 0 for the drive, found -1"),
    ({"duration_s": 600}, "duration_s", "expected at least 8"),
    ({"tunnel": 60}, "scenario 'drive': override", "unknown value 'tunnel'"),
])
def test_bad_drive_overrides(overrides, key, expected):
    with pytest.raises(CovanaValueError) as exc:
        scenario("drive", **overrides)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(key) and expected in msg, msg
