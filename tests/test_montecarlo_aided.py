"""Monte Carlo proof of the aided covariance analysis (issue 11 item 7).

The nonlinear navigator with the error-state EKF in the loop
(:mod:`covana.montecarlo.ekf`, :mod:`covana.montecarlo.aided_campaign`) against the
*true* covariance of :func:`covana.aided.closed_loop.analyse_aided`, with the
chi-square verdicts of :func:`covana.montecarlo.consistency.compare` (0.999 per
check, as ``covana validate``).  Small run counts and IMU rates keep the default
tests short; the larger campaigns are @pytest.mark.slow.
"""

from __future__ import annotations

import numpy as np
import pytest

from covana.aided.aiding import aiding_from_dict
from covana.aided.riccati import joseph_update
from covana.errors import CovanaValueError
from covana.montecarlo.aided_campaign import (
    aided_analysis,
    run_aided_campaign,
    run_aided_chunks,
    validate_aided,
)
from covana.montecarlo.ekf import AidedEkf, batched_joseph
from covana.nav import frames
from covana.nav.state import NavState
from covana.sensors.files import sensor_from_dict

GNSS = {"type": "gnss_position", "sigma": ["2 m", "2 m", "4 m"], "rate": "1 Hz", "outages": [[300, 360]]}
BIASES = {"estimate": ["gyro.bias", "accel.bias"]}

#: A sensor whose every term the filter models (biases estimated, white noise as process
#: noise): with the filter tuned to it, true and design covariance are the same, so a
#: mis-tuned filter is the only cause of their difference.
MODELLED = {"name": "modelled", "gyro": {"bias": "1 deg/h", "arw": "0.05 deg/sqrt(h)"},
            "accel": {"bias": "100 ug", "vrw": "50 ug/sqrt(Hz)"},
            "initial": {"roll": "60 arcsec", "pitch": "60 arcsec", "heading": "600 arcsec",
                        "velocity": "0.1 m/s", "position": "5 m"}}


def _aiding(measurements, filt=BIASES):
    return aiding_from_dict({"measurement": measurements, "filter": filt})


def _verdicts(result, analysis=None, design=False):
    table = validate_aided(result, analysis, design=design)
    assert len(table) >= 12 * len(result.time_s)  # every quantity was checked (none skipped)
    return table


def _assert_consistent(table):
    bad = table[~table.consistent]
    assert bad.empty, bad[["quantity", "time_s", "predicted_sigma", "sample_sigma", "ratio", "sample_mean"]]


# -- the filter's pieces -----------------------------------------------------------------------
def test_batched_joseph_is_the_riccati_update():
    rng = np.random.default_rng(11)
    n, d, N = 12, 3, 4
    A = rng.standard_normal((N, n, n))
    P = A @ np.swapaxes(A, 1, 2) + np.eye(n)
    H = rng.standard_normal((N, d, n))
    R = np.diag([1.0, 2.0, 4.0])
    K, Pp = batched_joseph(P, H, R)
    for i in range(N):
        Ki, _, Pi = joseph_update(P[i], H[i], R)
        np.testing.assert_allclose(K[i], Ki, rtol=1e-10, atol=1e-12)  # round-off of two solvers
        np.testing.assert_allclose(Pp[i], Pi, rtol=1e-10, atol=1e-12)


def _design(sensor_dict=MODELLED, baro=True):
    from covana.aided.design import FilterDesign
    from covana.sensors.sources import SourceSet

    s = SourceSet(sensor_from_dict(sensor_dict), include_zero=True)
    return FilterDesign(s, s, ["gyro.bias", "accel.bias"], 10 if baro else 9)


def test_feedback_removes_the_estimated_errors_with_covanas_signs():
    """Feeding back the exact error (computed minus true, phi of C_c = (I - [phi x]) C_t)
    returns the true state: the correction's signs are covana's."""
    from covana.montecarlo.corrupt import navigation_errors
    from covana.nav.state import NavHistory
    from covana.nav.trajectory import load_path
    from covana.units import ARCSEC

    design = _design()
    ekf = AidedEkf(design, np.eye(design.n), 2)
    ref = load_path("flight").evaluate(np.array([120.0]))
    phi = np.array([[2e-3, -1e-3, 5e-3], [-4e-3, 3e-3, -2e-3]])  # rad
    C_t = ref.C_nb[0]
    C_c = frames.rotvec_to_dcm(-phi) @ C_t  # exp(-[phi x]) C_t
    dv = np.array([[0.3, -0.2, 0.1], [-0.1, 0.4, 0.2]])
    dlat, dlon, dh = np.array([2e-6, -1e-6]), np.array([-3e-6, 1e-6]), np.array([4.0, -2.0])
    computed = NavState.from_dcm(ref.lat_rad[0] + dlat, ref.lon_rad[0] + dlon, ref.h_m[0] + dh,
                                 ref.v_n[0] + dv, C_c, a_c=np.array([1e-3, -2e-3]))
    hist = lambda s: NavHistory(np.array([120.0]), s.lat_rad[None], s.lon_rad[None], s.h_m[None],
                                s.v_n[None], s.q_nb[None], s.a_c[None])
    before = navigation_errors(hist(computed), ref)
    np.testing.assert_allclose(np.stack([before[q][0] for q in ("phi_n_arcsec", "phi_e_arcsec", "phi_d_arcsec")],
                                        -1) * ARCSEC, phi, rtol=1e-5)  # the test's phi is covana's
    x = np.zeros((2, design.n))
    x[:, 0:3], x[:, 3:6], x[:, 6], x[:, 7], x[:, 8], x[:, 9] = phi, dv, dlat, dlon, dh, computed.a_c
    x[:, 10:13] = [1e-6, 2e-6, 3e-6]  # gyro bias estimate (rad/s)
    out = ekf.feedback(computed, x)
    after = navigation_errors(hist(out), ref)
    for q in ("pos_n_m", "pos_e_m", "pos_d_m"):
        np.testing.assert_allclose(after[q], 0.0, atol=1e-6)  # m: round-off of lat/lon in rad
    for q in ("vel_n_mps", "vel_e_mps", "vel_d_mps"):
        np.testing.assert_allclose(after[q], 0.0, atol=1e-12)
    for q in ("phi_n_arcsec", "phi_e_arcsec", "phi_d_arcsec"):
        np.testing.assert_allclose(after[q], 0.0, atol=1e-6)  # arcsec: the rotation is exact
    np.testing.assert_allclose(out.a_c, 0.0, atol=1e-15)
    np.testing.assert_allclose(ekf.comp[:, :3], [[1e-6, 2e-6, 3e-6]] * 2)


def test_compensation_removes_a_bias_exactly():
    design = _design()
    ekf = AidedEkf(design, np.eye(design.n), 3)
    ekf.comp[:] = np.array([1e-5, -2e-5, 3e-5, 1e-3, -2e-3, 5e-4])  # gyro rad/s, accel m/s^2
    rng = np.random.default_rng(4)
    dth, dv = rng.standard_normal((7, 3, 3)) * 1e-3, rng.standard_normal((7, 3, 3)) * 0.2
    c_th, c_dv = ekf.compensate(dth, dv, 0.02)
    # tolerances: the round-off of the increments themselves (1e-3 rad, 0.2 m/s)
    np.testing.assert_allclose(dth - c_th, np.broadcast_to(ekf.comp[:, :3] * 0.02, dth.shape), rtol=0, atol=1e-18)
    np.testing.assert_allclose(dv - c_dv, np.broadcast_to(ekf.comp[:, 3:] * 0.02, dv.shape), rtol=0, atol=1e-16)


def test_refuses_what_it_cannot_simulate():
    sens = dict(MODELLED, baro={"noise": {"sigma": "1 m", "model": "gauss-markov", "tau": "100 s"}})
    a = _aiding([GNSS], {"estimate": ["gyro.bias", "baro.noise"]})
    with pytest.raises(CovanaValueError, match="baro.noise"):
        run_aided_campaign("flight", sensor_from_dict(sens), a, [60.0], 2, rate_hz=25, workers=1)
    a = _aiding([dict(GNSS, rate="3 Hz", outages=[[30, 40]])])
    with pytest.raises(CovanaValueError, match="IMU grid"):
        run_aided_campaign("flight", "dtg-t100", a, [60.0], 2, rate_hz=25, workers=1)


def test_chunks_do_not_depend_on_their_grouping():
    """Chunk c's numbers (sensor draws, measurement noise, the filter) are the same alone or
    navigated with another chunk."""
    from covana.montecarlo.aided_campaign import AidedCampaign
    from covana.montecarlo.campaign import Campaign

    a = _aiding([{"type": "zupt", "sigma": "0.01 m/s", "rate": "1 Hz"}])
    ac = AidedCampaign(Campaign("stationary", "dtg-t100", (10.0, 20.0), rate_hz=10, duration_s=20.0), a, 1.0)
    s = np.random.SeedSequence(5).spawn(2)
    both = run_aided_chunks(ac, s, [3, 2])
    alone = run_aided_chunks(ac, s[1:], [2])[0]
    for q in ("pos_n_m", "phi_d_arcsec", "gyro.bias.z_deg_per_h"):
        np.testing.assert_allclose(both[1][q], alone[q], rtol=1e-9, atol=1e-12)  # round-off of batched ops
        assert np.all(np.abs(both[0][q][-1] - both[0][q][-1].mean()) > 0)  # runs differ


# -- Monte Carlo against the true covariance ---------------------------------------------------------
def test_zupt_alignment_at_rest_is_consistent():
    """10 min at rest, ZUPT 1 Hz, gyro and accel biases estimated, a tactical IMU."""
    a = _aiding([{"type": "zupt", "sigma": "0.01 m/s", "rate": "1 Hz"}])
    r = run_aided_campaign("stationary", "dtg-t100", a, [60.0, 300.0, 600.0], 30, seed=1, rate_hz=25,
                           workers=1, duration_s=600.0)
    assert r.info["updates"] == 600 and r.n_runs == 30
    table = _verdicts(r)
    assert {"gyro.bias.x_deg_per_h", "accel.bias.y_ug"} <= set(table.quantity)
    _assert_consistent(table)
    # the filter did its job: the level tilt at 600 s is far below its free-inertial size
    an = aided_analysis(r)
    assert an.sigma()["phi_n_arcsec"].iloc[-1] < 30.0  # arcsec; free inertial: ~1e3 after 10 min


def test_gnss_outage_flight_tactical_is_consistent():
    """The paper's flight with GNSS position 1 Hz, the outage (300, 360] s; a lean campaign."""
    r = run_aided_campaign("flight", "dtg-t100", _aiding([GNSS]), [100.0, 300.0, 360.0], 30, seed=2,
                           rate_hz=25, workers=1)
    table = _verdicts(r)
    _assert_consistent(table)
    s = aided_analysis(r).sigma().set_index("time_s")
    assert s.loc[360.0, "horiz_m"] > 5 * s.loc[300.0, "horiz_m"]  # the outage drift is there


def test_mistuned_filter_sides_with_the_true_covariance():
    """Assumed values 3x off (GNSS sigma 3x, gyro and accel bias 1/3): the true and the
    design covariance differ, and the Monte Carlo agrees with the true one."""
    filt = {"estimate": ["gyro.bias", "accel.bias"],
            "assumed": {"gyro": {"bias": "0.333 deg/h"}, "accel": {"bias": "33.3 ug"}}}
    gnss = dict(GNSS, sigma_assumed=["6 m", "6 m", "12 m"])
    r = run_aided_campaign("flight", sensor_from_dict(MODELLED), _aiding([gnss], filt), [100.0, 300.0, 360.0],
                           30, seed=4, rate_hz=25, workers=1)
    an = aided_analysis(r)
    _assert_consistent(_verdicts(r, an))
    design = _verdicts(r, an, design=True)
    ratio = an.sigma_ratio().set_index("time_s")
    assert abs(ratio.loc[360.0, "pos_n_m"] - 1.0) > 0.3  # the mis-tuning matters here
    wrong = design[~design.consistent]
    assert len(wrong) >= len(design) // 4, design  # the design covariance is refused widely


@pytest.mark.slow
@pytest.mark.parametrize("sensor", ["nav-rlg", "dtg-t100"])
def test_gnss_outage_flight_slow(sensor):
    r = run_aided_campaign("flight", sensor, _aiding([GNSS]), [100.0, 300.0, 330.0, 360.0, 600.0], 100,
                           seed=7, rate_hz=50, workers=2)
    _assert_consistent(_verdicts(r))


@pytest.mark.slow
def test_mistuned_tactical_slow():
    """The tactical IMU with its unmodelled terms and a GNSS sigma assumed 3x: the design
    is far off, the true covariance holds."""
    gnss = dict(GNSS, sigma_assumed=["6 m", "6 m", "12 m"])
    r = run_aided_campaign("flight", "dtg-t100", _aiding([gnss]), [100.0, 300.0, 360.0, 600.0], 100, seed=8,
                           rate_hz=50, workers=2)
    _assert_consistent(_verdicts(r))
    assert (~_verdicts(r, design=True).consistent).mean() > 0.5


def test_estimated_random_walk_gyro_is_consistent():
    """An estimated random-walk gyro term (gyro.rrw) with GNSS position and velocity: its
    compensation is held between updates, its truth the sampled walk."""
    sens = dict(MODELLED, gyro={"bias": "1 deg/h", "arw": "0.05 deg/sqrt(h)", "rrw": "3 deg/h/sqrt(h)"})
    a = _aiding([GNSS, {"type": "gnss_velocity", "sigma": "0.1 m/s", "rate": "1 Hz"}],
                {"estimate": ["gyro.bias", "accel.bias", "gyro.rrw"]})
    r = run_aided_campaign("flight", sensor_from_dict(sens), a, [100.0, 300.0, 360.0], 30, seed=5, rate_hz=25,
                           workers=1)
    table = _verdicts(r)
    assert {"gyro.rrw.x_deg_per_h", "gyro.rrw.z_deg_per_h"} <= set(table.quantity)
    _assert_consistent(table)


def test_gauss_markov_accel_and_correlated_gnss_are_consistent():
    """An estimated Gauss-Markov accelerometer bias (its compensation decays with the
    assumed tau) and a GNSS error that is Gauss-Markov in the truth (tau 60 s) while the
    filter assumes it white: the filter is optimistic, the Monte Carlo follows the truth."""
    sens = dict(MODELLED, accel={"vrw": "50 ug/sqrt(Hz)",
                                 "random_bias": {"sigma": "300 ug", "model": "gauss-markov", "tau": "200 s"}})
    a = _aiding([dict(GNSS, tau="60 s")], {"estimate": ["gyro.bias", "accel.random_bias"]})
    r = run_aided_campaign("flight", sensor_from_dict(sens), a, [100.0, 300.0, 360.0], 30, seed=6, rate_hz=25,
                           workers=1)
    an = aided_analysis(r)
    table = _verdicts(r, an)
    assert "accel.random_bias.x_ug" in set(table.quantity)
    _assert_consistent(table)
    assert an.sigma_ratio().set_index("time_s").loc[300.0, "pos_n_m"] > 1.3  # the filter is optimistic


def test_gauss_markov_compensation_decays_with_the_assumed_tau():
    """The compensation of an estimated Gauss-Markov term follows the filter's model of it:
    over m steps the increments lose exactly int c0 exp(-t / tau) dt, and advance(T)
    leaves c0 exp(-T / tau)."""
    from covana.aided.design import FilterDesign
    from covana.sensors.sources import SourceSet

    sens = dict(MODELLED, accel={"vrw": "50 ug/sqrt(Hz)",
                                 "random_bias": {"sigma": "300 ug", "model": "gauss-markov", "tau": "200 s"}})
    s = SourceSet(sensor_from_dict(sens), include_zero=True)
    design = FilterDesign(s, s, ["accel.random_bias"], 10)
    ekf = AidedEkf(design, np.eye(design.n), 2)
    c0 = np.array([[1e-3, -2e-3, 3e-3], [4e-4, 5e-4, -6e-4]])  # m/s^2
    ekf.noise_comp[:] = c0
    m, dt, tau = 50, 0.04, 200.0
    dth, dv = np.zeros((m, 2, 3)), np.zeros((m, 2, 3))
    c_th, c_dv = ekf.compensate(dth, dv, dt)
    np.testing.assert_array_equal(c_th, 0.0)  # an accelerometer term leaves the gyros alone
    np.testing.assert_allclose(-c_dv.sum(axis=0), c0 * tau * (1 - np.exp(-m * dt / tau)), rtol=1e-12)
    ekf.advance(m * dt)
    np.testing.assert_allclose(ekf.noise_comp, c0 * np.exp(-m * dt / tau), rtol=1e-14)
