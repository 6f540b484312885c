"""The aided second-order tilt check (covana.aided.linearity) against the nonlinear aided
Monte Carlo, the free-inertial check, the analysis' own Riccati, and bad input.

The Monte Carlo case: at rest, a level attitude error (roll and pitch, 1-sigma s) that
no aid observes, and a barometric altitude at 1 Hz with the accelerometer biases
estimated.  The tilt's second-order term is a steady sinking input g s^2 the filter
does not model; the baro updates pull the vertical channel back and the filter takes
part of the input for an accelerometer bias, so the aided mean differs from the
free-inertial one (by a factor 2.3 in vel_d at 20 s) and the estimated bias has a
mean of its own.  The tilt is not observable here, so the Monte Carlo's EKF, whose
model is linearised at its own (tilted) state, gains nothing of first order from it;
the remaining disagreement is of higher order: about 2 * ratio^2 of the mean (19 %
at s = 0.35 deg, 35 % at 0.5 deg, below the standard error of 20 000 runs at
0.25 deg), which the tolerances below allow for.  Where the aid observes the tilt
(a ZUPT with a large tilt) the EKF's linearisation point adds a second-order mean of
its own, of the size of the tilt term's, which this check does not model.
"""

from __future__ import annotations

import numpy as np
import pytest

from covana.aided import linearity as L
from covana.aided.aiding import aiding_from_dict
from covana.aided.closed_loop import analyse_aided
from covana.aided.linearity import check_linearity_aided
from covana.errors import CovanaValueError
from covana.lincov.linearity import check_linearity
from covana.lincov.propagate import default_baro
from covana.montecarlo.aided_campaign import run_aided_campaign
from covana.nav.earth import WGS84
from covana.nav.trajectory import scenario
from covana.sensors.catalogue import load_sensor
from covana.sensors.files import sensor_from_dict

BARO = {"measurement": [{"type": "baro_altitude", "sigma": "0.2 m", "rate": "1 Hz"}],
        "filter": {"estimate": ["accel.bias"]}}
#: Before an update (19.96 s) and after it (20 s): the mean's jump at the update.
MC_TIMES = [5.0, 10.0, 15.0, 19.96, 20.0]
VERTICAL = ("pos_d_m", "vel_d_mps", "accel.bias.z_ug")


def _tilted(tilt_deg: float):
    return sensor_from_dict({"name": "tilted", "gyro": {"bias": "1 deg/h", "arw": "0.01 deg/sqrt(h)"},
                             "accel": {"bias": "100 ug", "vrw": "20 ug/sqrt(Hz)"},
                             "initial": {"roll": f"{tilt_deg} deg", "pitch": f"{tilt_deg} deg",
                                         "heading": "1 deg", "velocity": "0.01 m/s", "position": "0.1 m"}})


def _against_monte_carlo(tilt_deg, runs, seed, rel):
    """Sample means against the prediction: within 3 standard errors plus ``rel`` of the
    predicted mean (the higher-order disagreement of the module docstring); the mean is
    real (the prediction over 4 standard errors at 20 s) and the free-inertial mean,
    the alternative without the updates, is refused (over 5 standard errors off)."""
    sensor, aiding = _tilted(tilt_deg), aiding_from_dict(BARO)
    path = scenario("stationary", duration_s=20.0)
    c = check_linearity_aided(path, sensor, aiding, times_s=MC_TIMES, baro=None)
    free = check_linearity(path, sensor, times_s=MC_TIMES, baro=None)
    r = run_aided_campaign("stationary", sensor, aiding, MC_TIMES, runs, seed=seed, rate_hz=25, workers=1,
                           duration_s=20.0, baro_tau_s=None)
    for q in VERTICAL:
        for k, t in enumerate(MC_TIMES):
            e = r.errors[q][k]
            mean, se = e.mean(), e.std(ddof=1) / np.sqrt(e.size)
            pred = c.mean[q].iloc[k]
            assert abs(mean - pred) < 3 * se + rel * abs(pred), (q, t, mean, se, pred)
        e = r.errors[q][-1]
        se = e.std(ddof=1) / np.sqrt(e.size)
        assert abs(c.mean[q].iloc[-1]) > 4 * se, (q, c.mean[q].iloc[-1], se)
        if q in free.mean:
            assert abs(e.mean() - free.mean[q].iloc[-1]) > 5 * se, (q, e.mean(), free.mean[q].iloc[-1], se)
    return c, r


def _z(r, c, q, k, scale=1.0):
    """(sample mean - scale * prediction) / standard error of quantity q at time k."""
    e = r.errors[q][k]
    return (e.mean() - scale * c.mean[q].iloc[k]) / (e.std(ddof=1) / np.sqrt(e.size))


def test_tilt_mean_through_baro_updates_matches_the_monte_carlo():
    """s = 0.35 deg, 1000 runs (about 3 s): vel_d's mean is 0.25 sigma at 20 s; the
    Monte Carlo finds it 19 % below the prediction (2 * 0.25^2 = 12 %, the higher
    order), 1.5 standard errors here, so rel = 0.25 of the prediction plus 3 standard
    errors; twice the prediction fails (over 10 standard errors off), and so does the
    free-inertial mean (14 in vel_d)."""
    c, r = _against_monte_carlo(0.35, 1000, seed=3, rel=0.25)
    for q in VERTICAL:
        assert abs(_z(r, c, q, -1, 2.0)) > 6, q
    assert c.ratio.vel_d_mps.iloc[-1] > 0.2
    # the update pulls vel_d's mean back: after it, below its value just before
    assert 0 < c.mean.vel_d_mps.iloc[4] < 0.95 * c.mean.vel_d_mps.iloc[3]


@pytest.mark.slow
def test_tilt_mean_through_baro_updates_matches_a_large_monte_carlo():
    """s = 0.25 deg, 20 000 runs (about 30 s): standard errors of 0.007 sigma, and the
    higher-order part (2 * 0.13^2 = 3 % of a 0.13-sigma mean, 0.004 sigma) within them:
    3 standard errors and no allowance.  Found: |z| < 1.7 at every time and quantity;
    half or twice the prediction is 7 standard errors off or more."""
    c, r = _against_monte_carlo(0.25, 20000, seed=3, rel=0.0)
    for q in VERTICAL:
        assert abs(_z(r, c, q, -1, 0.5)) > 5 and abs(_z(r, c, q, -1, 2.0)) > 5, q


def test_without_updates_it_is_the_free_inertial_check():
    """GNSS only during [150, 200] s, outputs before: the estimation error is the
    free-inertial error, so mean and sigma equal check_linearity's to round-off when both
    sample the forcing on the model grid (step_s = dt_s); the estimated terms' means are 0."""
    path = scenario("flight").with_duration(200.0)
    sensor = load_sensor("dtg-t100")
    aiding = aiding_from_dict({"measurement": [{"type": "gnss_position", "sigma": "2 m", "rate": "1 Hz",
                                                "during": [[150, 200]]}],
                               "filter": {"estimate": ["gyro.bias", "accel.bias"]}})
    times = [30.0, 90.0, 140.0]
    a = check_linearity_aided(path, sensor, aiding, times_s=times, step_s=0.1, dt_s=0.1)
    f = check_linearity(path, sensor, times_s=times, step_s=0.1, dt_s=0.1)
    q = f.quantities
    assert a.quantities[:len(q)] == q and len(a.quantities) == len(q) + 6
    assert np.abs(f.mean[q].to_numpy()).max(axis=0).min() > 0  # every quantity has a mean
    np.testing.assert_allclose(a.mean[q].to_numpy(), f.mean[q].to_numpy(), rtol=1e-12, atol=0)
    np.testing.assert_allclose(a.sigma[q].to_numpy(), f.sigma[q].to_numpy(), rtol=1e-12, atol=0)
    assert np.all(a.mean[a.quantities[len(q):]].to_numpy() == 0.0)
    # the default samples (1 s): the same to their interpolation error, 0.2 %
    d = check_linearity_aided(path, sensor, aiding, times_s=times)
    np.testing.assert_allclose(d.mean[q].to_numpy(), f.mean[q].to_numpy(), rtol=5e-3, atol=1e-9)


def test_its_riccati_is_the_analysis():
    """The gains: the recursion's own filter covariance equals analyse_aided's P_design at
    the output times, per element relative to sqrt(P_ii P_jj): 5e-11 found, the
    round-off of the Riccati's cancellation where a prior shrinks 1e4-fold (the
    estimated biases); a missed or extra update, or another step model, is O(1)."""
    path = scenario("flight").with_duration(300.0)
    aiding = aiding_from_dict({"measurement": [
        {"type": "gnss_position", "sigma": ["2 m", "2 m", "4 m"], "rate": "1 Hz", "outages": [[100, 160]]},
        {"type": "gnss_velocity", "sigma": "0.1 m/s", "rate": "2 Hz"}],
        "filter": {"estimate": ["gyro.bias", "accel.bias", "gyro.scale_factor", "accel.random_bias"]}})
    knots = np.array([0.0, 50.0, 100.5, 160.0, 200.0, 300.0])
    an = analyse_aided(path, load_sensor("dtg-t100"), aiding, times_s=knots)
    K = len(an.info["grid"]) - 1
    m, P = L.closed_loop_mean(an, path, aiding, np.zeros((K, 3)), default_baro("default", path), WGS84)
    d = np.sqrt(np.einsum("tii,tjj->tij", an.P_design, an.P_design))
    ok = d > 0
    assert (np.abs(P - an.P_design)[ok] / d[ok]).max() < 1e-9
    assert np.all(P[~ok] == 0.0) and np.all(m == 0.0)  # no input, no mean


def test_step_forcing_integrates_a_saw_tooth_exactly():
    """b linear between knots with a jump at an update: each step's average is the
    exact mean of that piecewise-linear function over the step (the trapezoid is exact
    for a linear function; the before-sample gives the left limit)."""
    knot_t = np.array([0.0, 0.9999, 1.0, 2.0])  # an update at 1 s, its before-sample
    b = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 2.0], [0.0, 0.0, 0.5], [0.0, 0.0, 1.5]])
    left = b.copy()
    left[2] = b[1]  # just before the update: the before-sample
    grid = np.array([0.0, 0.25, 0.5, 0.9999, 1.0, 1.5, 2.0])
    u = L.step_forcing(grid, knot_t, b, left)

    def exact(t):  # the piecewise-linear truth (right-continuous at the update)
        return np.where(t < 0.9999, 1.0 + t / 0.9999, np.where(t < 1.0, 2.0, 0.5 + (t - 1.0)))

    for k in range(len(grid) - 1):
        s = np.linspace(grid[k], grid[k + 1], 2001)[:-1] + 0.5 * (grid[k + 1] - grid[k]) / 2000
        assert u[k, 2] == pytest.approx(exact(s).mean(), rel=1e-9), k
    assert np.all(u[:, :2] == 0.0)


def test_bad_arguments():
    path = scenario("stationary", duration_s=20.0)
    sensor, aiding = _tilted(0.3), aiding_from_dict(BARO)
    for bad in (0.0, -1.0, float("nan"), "big"):
        with pytest.raises(CovanaValueError, match="threshold: expected a positive ratio"):
            check_linearity_aided(path, sensor, aiding, times_s=[10.0], threshold=bad)
    with pytest.raises(CovanaValueError, match="step_s"):
        check_linearity_aided(path, sensor, aiding, times_s=[10.0], step_s=0.0)
    with pytest.raises(CovanaValueError, match=r"times_s: expected times within the trajectory's 0..20 s"):
        check_linearity_aided(path, sensor, aiding, times_s=[30.0])
    with pytest.raises(CovanaValueError, match="times_s"):
        check_linearity_aided(path, sensor, aiding, times_s=None)
    with pytest.raises(CovanaValueError, match="times_s: expected at least one"):
        check_linearity_aided(path, sensor, aiding, times_s=[])
