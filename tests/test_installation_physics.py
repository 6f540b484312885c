"""The installation's physics (issue 18): observability and dead reckoning, as closed forms.

- A lever arm is a position offset C_nb l: while the attitude is constant it cannot be told
  from the position error, so its sigma stays at its prior on a straight road; in turns
  C_nb rotates and its horizontal components become observable; its vertical component
  never does on a flat road (a yaw leaves C_nb's z axis where it was).
- The odometer's scale factor enters as -u_x s: zero at rest, so it is learnt only while
  the vehicle moves.
- Dead reckoning with wheel speed and the constraints (no GNSS): the filter's velocity
  follows the odometer, so an unestimated scale factor s makes the along-track error grow
  at s V (its budget row: sigma_s V per second, sigma_s per metre driven), and a heading
  error psi, unobservable on a straight road, makes the cross-track error grow at psi V.

The sensors are built here with only the terms each check needs; the expected numbers
are the priors and the closed forms, not covana's output.
"""

from __future__ import annotations

import numpy as np
import pytest

from covana.aided.aiding import aiding_from_dict
from covana.aided.closed_loop import analyse_aided
from covana.lincov.budget import budget, budget_table
from covana.nav.trajectory import build_path
from covana.nav.trajectory.segments import Accelerate, Hold, RoadTurn, Start
from covana.sensors.files import sensor_from_dict

PLACE = {"lat_deg": 45.0, "lon_deg": 7.0, "h_m": 200.0}


def _sensor(**initial):
    """A tactical-class IMU with biases and white noise only (the filter then models every
    term), and the given initial errors."""
    return sensor_from_dict({
        "name": "test-imu",
        "gyro": {"bias": "1 deg/h", "arw": "0.05 deg/sqrt(h)"},
        "accel": {"bias": "100 ug", "vrw": "50 ug/sqrt(Hz)"},
        "initial": {"roll": "0.01 deg", "pitch": "0.01 deg", "heading": "0.1 deg", "velocity": "0.1 m/s",
                    "position": "0 m", **initial}})


def _gnss(**extra):
    return {"type": "gnss_position", "sigma": "1 m", "rate": "1 Hz", "lever_arm": ["1.0 m", "0.3 m", "-1.2 m"],
            "lever_arm_sigma": "0.5 m", **extra}


def _arm_sigma(a):
    s = a.sigma()
    return s[[f"gnss_position.lever_arm.{ax}_m" for ax in "xyz"]].to_numpy()


def test_a_lever_arm_stays_at_its_prior_on_a_straight_road():
    """Constant attitude: C_nb dl is a position offset like the position error (100 m prior
    here), so 300 s of GNSS leave the arm's sigma at its 0.5 m prior (within 1 %: the
    first fix's share, 0.5^2 / 100^2 of it, and the heading coupling)."""
    path = build_path(Start(**PLACE, speed_mps=15.0, heading_deg=30.0), [Hold(duration_s=300.0)])
    a = analyse_aided(path, _sensor(position="100 m"), aiding_from_dict({
        "measurement": [_gnss()], "filter": {"estimate": ["gyro.bias", "accel.bias", "gnss_position.lever_arm"]}}),
        times_s=[1.0, 100.0, 300.0], baro=None)
    sig = _arm_sigma(a)
    assert np.all(sig > 0.99 * 0.5) and np.all(sig <= 0.5 * (1 + 1e-12)), sig


def _town(turns: int):
    """10 m/s with ``turns`` pairs of 90 deg road turns (R 20 m) between straights, flat."""
    segs = [Hold(duration_s=30.0)]
    for _ in range(turns):
        segs += [RoadTurn(heading_change_deg=90.0, radius_m=20.0), Hold(duration_s=15.0),
                 RoadTurn(heading_change_deg=-90.0, radius_m=20.0), Hold(duration_s=15.0)]
    return build_path(Start(**PLACE, speed_mps=10.0), segs)


def test_turns_make_the_horizontal_lever_arm_observable_and_never_the_vertical():
    path = _town(3)
    T = float(path.duration_s)
    a = analyse_aided(path, _sensor(position="100 m"), aiding_from_dict({
        "measurement": [_gnss()], "filter": {"estimate": ["gyro.bias", "accel.bias", "gnss_position.lever_arm"]}}),
        times_s=[29.0, T], baro=None)
    before, after = _arm_sigma(a)
    assert np.all(before > 0.99 * 0.5), before  # the straight start: still the prior
    assert np.all(after[:2] < 0.3 * 0.5), after  # x, y learnt in the turns (0.13 m after three pairs)
    assert after[2] > 0.99 * 0.5, after  # z: a yaw keeps C_nb's z axis; never on a flat road


def test_the_odometer_scale_factor_is_learnt_only_while_moving():
    path = build_path(Start(**PLACE), [Hold(duration_s=60.0), Accelerate(accel_mps2=1.0, duration_s=15.0),
                                       Hold(duration_s=120.0)])
    aiding = aiding_from_dict({
        "measurement": [{"type": "gnss_position", "sigma": "1 m", "rate": "1 Hz"},
                        {"type": "odometer", "sigma": "0.02 m/s", "rate": "10 Hz", "scale_factor": "5000 ppm"}],
        "filter": {"estimate": ["gyro.bias", "accel.bias", "odometer.scale_factor"]}})
    a = analyse_aided(path, _sensor(), aiding, times_s=[30.0, 60.0, float(path.duration_s)], baro=None)
    s = a.sigma()["odometer.scale_factor_ppm"].to_numpy()
    # at rest u_x = 0: the wheel says nothing of its scale factor (exactly the prior)
    assert s[0] == pytest.approx(5000.0, rel=1e-12) and s[1] == pytest.approx(5000.0, rel=1e-12)
    assert s[2] < 0.05 * 5000.0, s  # 135 s of driving against GNSS: below 250 ppm


V_MPS = 20.0


def _dead_reckoning(gnss_until_s=None):
    """A straight road north at 20 m/s for 180 s with wheel speed and NHC at 10 Hz (and GNSS
    until ``gnss_until_s``); the scale factor (0.5 %) and the heading error (0.1 deg) are
    not estimated (the filter ignores the former; the latter is a state it cannot observe)."""
    path = build_path(Start(**PLACE, speed_mps=V_MPS), [Hold(duration_s=180.0)])
    ms = [{"type": "odometer", "sigma": "0.005 m/s", "rate": "10 Hz", "scale_factor": "5000 ppm"},
          {"type": "nhc", "sigma": "0.005 m/s", "rate": "10 Hz"}]
    if gnss_until_s is not None:
        ms.append({"type": "gnss_position", "sigma": "1 m", "rate": "1 Hz", "during": [[0, gnss_until_s]]})
    # a gyro bias of 1e-4 deg/h: the heading holds; its ARW (0.3 deg/sqrt(h), 1.3 deg/h over
    # 180 s) hides the earth rate's 0.026 deg/h share of a 0.1 deg heading error, so no
    # gyrocompassing; the VRW large beside the odometer's noise: the filter's velocity
    # settles on the odometer's within a second
    sensor = sensor_from_dict({
        "name": "dr-imu", "gyro": {"bias": "0.0001 deg/h", "arw": "0.3 deg/sqrt(h)"},
        "accel": {"bias": "10 ug", "vrw": "300 ug/sqrt(Hz)"},
        "initial": {"heading": "0.1 deg", "velocity": "0.5 m/s"}})
    a = analyse_aided(path, sensor, aiding_from_dict({"measurement": ms}), times_s=[60.0, 120.0, 180.0], baro=None)
    return a, budget(a)


def _row(b, source, quantity):
    t = b[(b.source == source) & (b.quantity == quantity)].sort_values("time_s")
    return t.time_s.to_numpy(), t.sigma.to_numpy()


@pytest.mark.parametrize("gnss_until_s", [None, 60.0], ids=["no-gnss", "outage-after-60s"])
def test_dead_reckoning_along_track_drift_is_the_scale_factor_times_the_distance(gnss_until_s):
    """Per second from 120 to 180 s (the filter settled, the offsets of its first seconds
    cancel): the unestimated scale factor's along-track (north) row grows at
    sigma_s V = 0.1 m/s within 1 %, from the start or through an outage after 60 s of GNSS."""
    _, b = _dead_reckoning(gnss_until_s)
    t, along = _row(b, "aiding.odometer.scale_factor", "pos_n_m")
    rate = (along[2] - along[1]) / (t[2] - t[1])
    assert rate == pytest.approx(0.005 * V_MPS, rel=0.01), along
    assert _row(b, "aiding.odometer.scale_factor", "pos_e_m")[1][-1] < 1e-3 * along[-1]


def test_dead_reckoning_cross_track_drift_is_the_heading_error_times_the_distance():
    """Without GNSS the heading is unobservable on a straight road: the initial heading's
    cross-track (east) row grows at sigma_psi V = 0.0349 m/s within 1 %.  (With GNSS before
    the outage, GNSS and NHC make the heading observable, the track being the heading.)"""
    _, b = _dead_reckoning(None)
    t, along = _row(b, "aiding.odometer.scale_factor", "pos_n_m")
    t, cross = _row(b, "initial.attitude", "pos_e_m")
    rate = (cross[2] - cross[1]) / (t[2] - t[1])
    assert rate == pytest.approx(np.radians(0.1) * V_MPS, rel=0.01), cross
    # and they are the drifts: the scale factor leaves the cross track, the heading the along track
    assert _row(b, "aiding.odometer.scale_factor", "pos_e_m")[1][-1] < 1e-3 * along[-1]
    assert _row(b, "initial.attitude", "pos_n_m")[1][-1] < 1e-2 * cross[-1]


def test_the_scale_factor_and_mounting_rows_are_in_the_budget():
    a, _ = _dead_reckoning()
    rows = set(budget_table(budget(a), 180.0).index)
    assert {"aiding.odometer", "aiding.nhc", "aiding.odometer.scale_factor"} <= rows
