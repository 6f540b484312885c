"""Blind spots of the suite (issue 17, item 7): the aided analysis against closed forms and
hand counts, each test shown to fail under a hand mutation that the rest of the suite let pass.

* a heading fix's H (the pitch row read instead of heading passed every test): one fix on a
  level vehicle at rest against the scalar Bayes posterior (1/s0^2 + 1/sh^2)^-1/2;
* ``during`` and ``outages`` schedules: the exact update times, counted by hand;
* the ZUPT speed limit (raised a million-fold, it passed): a path creeping at 1e-3 m/s is
  refused, one at 1e-7 m/s accepted;
* north/east symmetry: every aided reference case had sigma_N = sigma_E, so a swap of the
  north and east rows of the GNSS H was invisible; here a reference case with unequal sigmas;
* a mis-tuned filter: the scalar closed form of one update with an assumed prior P_a, an
  assumed noise R_a and the true P and R, k = P_a / (P_a + R_a), true posterior
  (1 - k)^2 P + k^2 R, design posterior (1 - k) P_a, with process noise between updates.

The Monte Carlo's blind spots (measurement rows, checkpoint manifest, validate's exit status)
are in test_blind_spots_aided.py.
"""

from __future__ import annotations

import numpy as np
import pytest

from aided_reference import RefMeasurement, periodic_times, reference_aided
from covana.aided.aiding import aiding_from_dict
from covana.aided.closed_loop import analyse_aided
from covana.aided.measurements import Schedule
from covana.errors import CovanaValueError
from covana.nav import trajectory as tr
from covana.sensors.files import sensor_from_dict

START = {"lat_deg": 36.0, "lon_deg": 126.0, "h_m": 0.0}


def _at_rest(T, heading_deg=0.0):
    """A level vehicle at rest for T s, pointing at ``heading_deg``."""
    return tr.build_path(dict(START, heading_deg=heading_deg), [{"kind": "hold", "duration_s": T}])


def _sig(r, t, q, *, design=False):
    df = (r.design_sigma() if design else r.sigma()).set_index("time_s")
    return float(df.loc[t, q])


# -- 1. the heading fix's H ------------------------------------------------------------------


@pytest.mark.parametrize("heading_deg", [0.0, 90.0, -135.0])
def test_one_heading_fix_gives_the_scalar_posterior(heading_deg):
    """A level vehicle at rest, only initial attitude errors (roll 60, pitch 90, heading 600
    arcsec), one heading fix of 0.1 deg = 360 arcsec at 1 s.  For a level vehicle
    d(yaw) = -phi_D whatever the heading (docs/design.md), so the fix is a scalar
    measurement of phi_D: the heading and phi_D sigmas after it are
    (1/600^2 + 1/360^2)^-1/2 = 308.697 arcsec, and roll, pitch, phi_N and phi_E keep their
    priors.  Over 1 s the only coupling is the Earth rate's, Omega t = 7.3e-5 rad: the
    heading moves by (Omega t)^2 ~ 5e-9 relative (1e-7 allowed), the tilts by ~1e-6
    (1e-5 allowed; 60 and 90 against 308.7 are told apart by far more)."""
    path = _at_rest(10.0, heading_deg)
    sensor = sensor_from_dict({"name": "attitude-only",
                               "initial": {"roll": "60 arcsec", "pitch": "90 arcsec", "heading": "600 arcsec"}})
    a = aiding_from_dict({"measurement": [{"type": "heading", "sigma": "0.1 deg", "rate": "1 Hz",
                                           "during": [[0, 1]]}]})
    r = analyse_aided(path, sensor, a, times_s=[0.0, 1.0])
    s0, sh = 600.0, 360.0
    post = (1.0 / s0**2 + 1.0 / sh**2) ** -0.5
    assert post == pytest.approx(308.6975, abs=1e-4)  # by hand
    assert _sig(r, 0.0, "heading_arcsec") == pytest.approx(s0, rel=1e-12)
    for q in ("heading_arcsec", "phi_d_arcsec"):
        assert _sig(r, 1.0, q) == pytest.approx(post, rel=1e-7), q
        assert _sig(r, 1.0, q, design=True) == pytest.approx(post, rel=1e-7), q
    # the level tilts: roll and pitch errors are the body-axis tilts, phi_N and phi_E their
    # rotation by the heading, so their quadrature sum is the same at either heading
    assert _sig(r, 1.0, "roll_arcsec") == pytest.approx(60.0, rel=1e-5)
    assert _sig(r, 1.0, "pitch_arcsec") == pytest.approx(90.0, rel=1e-5)
    assert np.hypot(_sig(r, 1.0, "phi_n_arcsec"), _sig(r, 1.0, "phi_e_arcsec")) == pytest.approx(
        np.hypot(60.0, 90.0), rel=1e-5)


# -- 3. during and outage schedules, counted by hand ------------------------------------------


@pytest.mark.parametrize("schedule, expected", [
    (Schedule(rate_hz=1.0, during=((10.0, 20.0),)), list(range(10, 21))),  # closed [10, 20]
    (Schedule(rate_hz=2.0, during=((10.0, 12.0),)), [10.0, 10.5, 11.0, 11.5, 12.0]),
    (Schedule(rate_hz=1.0, during=((10.5, 13.5),)), [11, 12, 13]),
    (Schedule(rate_hz=1.0, during=((0.0, 2.0), (28.0, 30.0))), [1, 2, 28, 29, 30]),
    (Schedule(rate_hz=1.0, outages=((10.0, 20.0),)), list(range(1, 11)) + list(range(21, 31))),  # (10, 20]
    (Schedule(rate_hz=1.0, during=((5.0, 25.0),), outages=((10.0, 20.0),)), [5, 6, 7, 8, 9, 10, 21, 22, 23, 24, 25]),
    (Schedule(times_s=(5.0, 10.0, 15.0, 20.0, 25.0), during=((10.0, 20.0),)), [10, 15, 20]),
    (Schedule(times_s=(5.0, 10.0, 15.0, 20.0, 25.0), outages=((10.0, 20.0),)), [5, 10, 25]),
])
def test_schedule_times_are_the_hand_count(schedule, expected):
    """``during`` is the closed [a, b], an outage the half-open (a, b] (aiding.py's docs), on a
    30 s path; the lists are written out by hand."""
    t = schedule.times(30.0)
    assert t.tolist() == pytest.approx([float(x) for x in expected], abs=1e-12)


def test_the_analysis_updates_at_exactly_the_scheduled_times():
    """ZUPT at 1 Hz during [10, 20] on 30 s at rest: the analysis updates at 10, 11, ..., 20 s
    and nowhere else (its event plan), and a second ZUPT with an outage (10, 20] updates at
    1..10 and 21..30 s."""
    path = _at_rest(30.0)
    sensor = sensor_from_dict({"name": "v", "initial": {"velocity": "0.1 m/s"}})
    for m, expected in ((dict(during=[[10, 20]]), range(10, 21)),
                        (dict(outages=[[10, 20]]), list(range(1, 11)) + list(range(21, 31)))):
        a = aiding_from_dict({"measurement": [dict(type="zupt", sigma="0.01 m/s", rate="1 Hz", **m)]})
        r = analyse_aided(path, sensor, a, times_s=[0.0, 30.0])
        grid, due = r.info["grid"], r.info["due"]
        assert sorted(float(grid[k]) for k in due) == pytest.approx([float(x) for x in expected], abs=1e-9)
        assert all(len(v) == 1 for v in due.values())


# -- 4. the ZUPT speed limit ------------------------------------------------------------------


def test_zupt_refused_on_a_creeping_path_and_accepted_below_the_limit():
    """A ZUPT means the vehicle is at rest: a path creeping north at 1 mm/s (1e-3 m/s) is
    refused, naming the measurement and the speed; one at 1e-7 m/s (the limit is 1e-6 m/s)
    is taken as at rest, and its ZUPTs pull the velocity sigma from 0.1 m/s down to the
    order of the ZUPT's 0.01 m/s."""
    sensor = sensor_from_dict({"name": "v", "initial": {"velocity": "0.1 m/s"}})
    a = aiding_from_dict({"measurement": [{"type": "zupt", "sigma": "0.01 m/s", "rate": "1 Hz"}]})
    slow = tr.build_path(dict(START, speed_mps=1e-3), [{"kind": "hold", "duration_s": 20.0}])
    assert np.linalg.norm(slow.evaluate(np.array([1.0])).v_n) == pytest.approx(1e-3, rel=1e-9)
    with pytest.raises(CovanaValueError, match=r"zupt.*at rest.*0\.001 m/s"):
        analyse_aided(slow, sensor, a, times_s=[0.0, 20.0])
    still = tr.build_path(dict(START, speed_mps=1e-7), [{"kind": "hold", "duration_s": 20.0}])
    assert np.linalg.norm(still.evaluate(np.array([1.0])).v_n) == pytest.approx(1e-7, rel=1e-9)
    r = analyse_aided(still, sensor, a, times_s=[0.0, 20.0])
    assert _sig(r, 0.0, "vel_n_mps") == pytest.approx(0.1, rel=1e-12)
    assert _sig(r, 20.0, "vel_n_mps") < 0.01


# -- 7. north/east symmetry broken in a joint-reference case ------------------------------------

NE_SENSOR = {"name": "ne", "gyro": {"bias": "1 deg/h", "arw": "0.05 deg/sqrt(h)"},
             "accel": {"bias": "100 ug", "vrw": "50 ug/sqrt(Hz)"},
             "initial": {"roll": "60 arcsec", "pitch": "60 arcsec", "heading": "600 arcsec",
                         "velocity": "0.1 m/s", "position": "5 m"}}


def test_gnss_with_unequal_north_and_east_sigmas_equals_the_joint_reference():
    """60 s at rest, GNSS position at 1 Hz with sigma (1, 4, 2) m north/east/down, assumed
    (1.5, 3, 2) m, out in (30, 40], gyro and accelerometer biases estimated: the true and the
    design covariance of every state equal one joint propagation of truth and filter
    (tests/aided_reference.py, whose H is written out there).  With sigma_N != sigma_E a
    swap of the north and east rows of covana's GNSS H is a measurement with the sigmas
    swapped, off by about 3 m in each horizontal sigma.

    Tolerance 1e-10 of sqrt(P_ii P_jj): the e = M x - z_hat cancellation's round-off (eps
    times free-inertial over filtered variance, <= ~200 here) and per-step round-off;
    measured 5e-13."""
    T = 60.0
    path = tr.load_path("stationary").with_duration(T)
    sensor = sensor_from_dict(NE_SENSOR)
    est = ["gyro.bias", "accel.bias"]
    a = aiding_from_dict({"measurement": [{"type": "gnss_position", "sigma": ["1 m", "4 m", "2 m"],
                                           "sigma_assumed": ["1.5 m", "3 m", "2 m"], "rate": "1 Hz",
                                           "outages": [[30, 40]]}],
                          "filter": {"estimate": est}})
    times = np.array([0.0, 10.0, 30.0, 35.0, 40.0, 41.0, 60.0])
    r = analyse_aided(path, sensor, a, times_s=times, dt_s=1.0, baro=None)
    ms = [RefMeasurement("gnss_position", np.array([1.0, 4.0, 2.0]), np.array([1.5, 3.0, 2.0]),
                         periodic_times(1.0, T, [(30.0, 40.0)]))]
    labels, Pe, Pd = reference_aided(path, sensor, {}, est, ms, times_s=times, dt_s=1.0, baro=None)
    assert list(r.states) == labels
    Pe, Pd = np.stack([Pe[t] for t in times]), np.stack([Pd[t] for t in times])
    for what, mine, ref in (("true", r.covariance(), Pe), ("design", r.P_design, Pd)):
        d = np.sqrt(np.diagonal(ref, axis1=1, axis2=2))
        scale = d[:, :, None] * d[:, None, :]
        rel = np.abs(mine - ref) / np.where(scale > 0, scale, 1.0)
        assert np.all(np.abs(mine - ref) <= 1e-10 * scale), (what, float(rel.max()))
    # the case is not symmetric: north is held by the 1 m fix, east by the 4 m one
    s = r.sigma().set_index("time_s")
    assert s.loc[60.0, "pos_e_m"] > 2.0 * s.loc[60.0, "pos_n_m"]


# -- 8. a mis-tuned filter: the scalar closed form ------------------------------------------------


def test_mistuned_heading_filter_follows_the_scalar_closed_form():
    """Heading fixes at 10 and 20 s on a level vehicle at rest: true sigma 0.1 deg (R = 360^2
    arcsec^2), assumed 0.3 deg (R_a = 1080^2); true initial heading 600 arcsec (P), assumed
    900 (P_a); true ARW 0.05 deg/sqrt(h) (q = 3^2 arcsec^2/s), assumed 0.5 (q_a = 30^2).  The
    heading error is then a scalar random walk (the Earth-rate coupling to the tilts is
    (Omega t)^2 ~ 5e-7 of it over 10 s): before each fix P += q dt, P_a += q_a dt; at it

        k = P_a / (P_a + R_a),   P <- (1 - k)^2 P + k^2 R,   P_a <- (1 - k) P_a,

    so the true and design heading sigmas at 10, 20 and 30 s are written out here (1e-5
    relative).  Taking the design's P(0) or its process noise from the truth, or the gain
    from the true R, moves them by 1 % to 50 %."""
    path = _at_rest(30.0)
    sensor = sensor_from_dict({"name": "h", "gyro": {"arw": "0.05 deg/sqrt(h)"},
                               "initial": {"heading": "600 arcsec"}})
    a = aiding_from_dict({"measurement": [{"type": "heading", "sigma": "0.1 deg", "sigma_assumed": "0.3 deg",
                                           "rate": "0.1 Hz", "during": [[0, 20]]}],
                          "filter": {"assumed": {"gyro": {"arw": "0.5 deg/sqrt(h)"},
                                                 "initial": {"heading": "900 arcsec"}}}})
    r = analyse_aided(path, sensor, a, times_s=[0.0, 10.0, 20.0, 30.0])
    P, Pa, R, Ra = 600.0**2, 900.0**2, 360.0**2, 1080.0**2
    q, qa, dt = (0.05 * 60.0) ** 2, (0.5 * 60.0) ** 2, 10.0  # deg/sqrt(h) x 3600 / 60 = arcsec/sqrt(s)
    expected = {}
    for t in (10.0, 20.0):
        P, Pa = P + q * dt, Pa + qa * dt
        k = Pa / (Pa + Ra)
        P, Pa = (1 - k) ** 2 * P + k**2 * R, (1 - k) * Pa
        expected[t] = (np.sqrt(P), np.sqrt(Pa))
    expected[30.0] = (np.sqrt(P + q * dt), np.sqrt(Pa + qa * dt))
    assert expected[10.0][0] == pytest.approx(382.54, abs=0.01)  # by hand, a check of the loop
    for t, (true, design) in expected.items():
        assert _sig(r, t, "heading_arcsec") == pytest.approx(true, rel=1e-5), t
        assert _sig(r, t, "heading_arcsec", design=True) == pytest.approx(design, rel=1e-5), t
    # the filter is pessimistic about its heading (it believes 2 x the true sigma)
    assert _sig(r, 30.0, "heading_arcsec", design=True) > 2.0 * _sig(r, 30.0, "heading_arcsec")
