"""The aided covariance analysis (covana.aided) against independent truths (issue 11, items 2-4, 6).

* design == truth: a filter that models every term of the true sensor has a true
  covariance equal to its own (design) covariance to round-off; a mis-tuned one does not;
* exact per-source budget: the parts add up to the covariance of ONE joint propagation
  of truth and filter states (tests/aided_reference.py: scipy expm of the joint Van Loan
  block, the filter's Riccati recomputed there);
* a long stationary ZUPT alignment reproduces the textbook limits of the level tilts and
  the heading (Titterton & Weston 2004, ch. 10; Britting 1971);
* the Joseph-form design covariance stays symmetric and positive semi-definite over hours;
* the saw-tooth of a GNSS-aided flight and the drift in an outage.

Round-off of the true covariance.  covana.aided computes the true estimation error
e = M x - z_hat of each source from blocks of the free-inertial error x and the
filter's estimate z_hat (Pxx - C - C^T + Pzz), so its round-off is eps times the
*free-inertial* covariance, not the filtered one: relative to the filtered
covariance, about eps * r with r = (free-inertial variance) / (filtered variance).
The tolerances below are that bound, with r taken from the free-inertial analysis
(covana.lincov.propagate.analyse) of the same truth sensor.
"""

from __future__ import annotations

import numpy as np
import pytest

from aided_reference import RefMeasurement, periodic_times, reference_aided
from covana.aided.aiding import aiding_from_dict
from covana.aided.closed_loop import analyse_aided
from covana.lincov.budget import budget
from covana.lincov.propagate import analyse
from covana.nav import trajectory as tr
from covana.nav.earth import WGS84
from covana.nav.strapdown import BaroLoop
from covana.sensors.files import sensor_from_dict

EPS = np.finfo(float).eps
ARCSEC = np.pi / 180 / 3600
DEG_H = np.pi / 180 / 3600
UG = 9.80665e-6

#: A sensor whose every term a filter can model: turn-on biases (estimated), white
#: ARW / VRW (process noise), a gyro rate random walk and an accelerometer Gauss-Markov
#: term (estimated), initial errors.
MODELLED = {"name": "modelled",
            "gyro": {"bias": "1 deg/h", "arw": "0.05 deg/sqrt(h)", "rrw": "0.1 deg/h/sqrt(h)"},
            "accel": {"bias": "100 ug", "vrw": "50 ug/sqrt(Hz)",
                      "gauss_markov": [{"sigma": "50 ug", "tau": "300 s"}]},
            "initial": {"roll": "60 arcsec", "pitch": "60 arcsec", "heading": "600 arcsec",
                        "velocity": "0.1 m/s", "position": "5 m"}}
MODELLED_ESTIMATE = ["gyro.bias", "accel.bias", "gyro.rrw", "accel.gauss_markov[0]"]
GNSS_1HZ_OUTAGE = {"type": "gnss_position", "sigma": ["2 m", "2 m", "4 m"], "rate": "1 Hz",
                   "outages": [[300, 360]]}
POSITION, VELOCITY = (6, 7, 8), (3, 4, 5)
FLIGHT_TIMES = np.r_[np.arange(0.0, 600.01, 10.0), 200.9, 201.0, 299.0, 300.9, 301.0, 335.0, 361.0]


def _norm(P):
    """sqrt(P_ii P_jj), the scale of P_ij."""
    d = np.sqrt(np.maximum(np.diagonal(P, axis1=-2, axis2=-1), 0.0))
    return d[..., :, None] * d[..., None, :]


def roundoff_tolerance(P_design, P_free, n_nav, measured, *, k=100.0, floor=1e-10):
    """Tolerance on |P_true - P_design|_ij (T, n_f, n_f), in the covariance's units.

    (k eps R_ij + floor) sqrt(P_ii P_jj), with r_i the free-inertial over the filtered
    variance of navigation state i (at least 1) and R_ij = max(sqrt(r_i r_j), r_m), r_m
    the largest r of the ``measured`` states (rows of H): each state's own cancellation
    (module docstring), and that of the measured states, which every update spreads to
    all states through the gain.  An estimated sensor term is estimated from the
    navigation error: its r is the largest navigation r.  k = 100: the constants measured
    are 7.8 (600 s flight, GNSS) and 0.7 (1 h at rest, ZUPT).  The floor (1e-10) is the
    accumulation of per-step round-off (~ steps * eps <= 1e-12 here; 3e-12 measured on the
    60 s joint-reference case, where r is small) with a margin.
    """
    dd = np.diagonal(P_design, axis1=1, axis2=2)
    df = np.diagonal(P_free, axis1=1, axis2=2)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(dd[:, :n_nav] > 0, df / dd[:, :n_nav], 1.0)
    r = np.maximum(r, 1.0)
    r_m = r[:, list(measured)].max(axis=1)
    r = np.concatenate([r, np.repeat(r.max(axis=1, keepdims=True), dd.shape[1] - n_nav, axis=1)], axis=1)
    R = np.maximum(np.sqrt(r[:, :, None] * r[:, None, :]), r_m[:, None, None])
    return (k * EPS * R + floor) * _norm(P_design)


def worst(err, tol):
    """max err / tol over the entries with tol > 0 (for messages)."""
    return float(np.max(np.where(tol > 0, err / np.where(tol > 0, tol, 1.0), 0.0)))


def _aiding(measurements, estimate, assumed=None):
    f = {"estimate": list(estimate)}
    if assumed:
        f["assumed"] = assumed
    return aiding_from_dict({"measurement": measurements, "filter": f})


@pytest.fixture(scope="module")
def flight():
    return tr.load_path("flight")


@pytest.fixture(scope="module")
def flight_gnss(flight):
    """The paper's flight, GNSS position at 1 Hz with an outage (300, 360], design == truth."""
    sensor = sensor_from_dict(MODELLED)
    a = _aiding([GNSS_1HZ_OUTAGE], MODELLED_ESTIMATE)
    r = analyse_aided(flight, sensor, a, times_s=FLIGHT_TIMES, dt_s=0.1)
    free = analyse(flight, sensor, times_s=FLIGHT_TIMES, dt_s=0.1)
    return sensor, r, free


# -- item 3: design == truth ---------------------------------------------------------------


def test_design_equals_truth_flight_gnss(flight_gnss):
    """Every true term modelled, sigma_assumed == sigma: true == design covariance to round-off
    (the eps * r bound of roundoff_tolerance) at every output time of the 600 s flight."""
    sensor, r, free = flight_gnss
    assert r.info["unmodelled"] == ()
    C, D = r.covariance(), r.P_design
    tol = roundoff_tolerance(D, free.covariance(), 10, POSITION)
    assert np.all(np.abs(C - D) <= tol), worst(np.abs(C - D), tol)
    ratio = r.sigma_ratio()
    cols = [c for c in ratio.columns if c != "time_s"]
    # sigma ratios to 1e-7: half the relative variance bound k eps r_m / 2, r_m ~ 4e6 for the
    # position at the end (free-inertial ~1 km against 0.5 m filtered); measured 3.5e-10
    assert np.nanmax(np.abs(ratio[cols].to_numpy()[1:] - 1.0)) < 1e-7


def test_design_equals_truth_stationary_zupt():
    """The same on the stationary scenario with ZUPT at 1 Hz for 1 h (model step 1 s)."""
    path = tr.load_path("stationary").with_duration(3600.0)
    sensor = sensor_from_dict(MODELLED)
    a = _aiding([{"type": "zupt", "sigma": "0.01 m/s", "rate": "1 Hz"}], MODELLED_ESTIMATE)
    times = np.arange(0.0, 3601.0, 300.0)
    r = analyse_aided(path, sensor, a, times_s=times)
    assert r.info["dt_s"] == 1.0
    free = analyse(path, sensor, times_s=times, dt_s=1.0)
    C, D = r.covariance(), r.P_design
    tol = roundoff_tolerance(D, free.covariance(), 10, VELOCITY)
    assert np.all(np.abs(C - D) <= tol), worst(np.abs(C - D), tol)


def test_mistuned_filter_is_caught(flight, flight_gnss):
    """The same flight with a filter whose assumed GNSS noise and biases are 3x the truth:
    the true covariance departs from the design one by far more than round-off, and the
    filter is pessimistic (true / design sigma well below 1)."""
    sensor, _, free = flight_gnss
    gnss = dict(GNSS_1HZ_OUTAGE, sigma_assumed=["6 m", "6 m", "12 m"])
    a = _aiding([gnss], MODELLED_ESTIMATE, assumed={"gyro": {"bias": "3 deg/h"}, "accel": {"bias": "300 ug"}})
    r = analyse_aided(flight, sensor, a, times_s=FLIGHT_TIMES, dt_s=0.1)
    C, D = r.covariance(), r.P_design
    tol = roundoff_tolerance(D, free.covariance(), 10, POSITION)
    assert worst(np.abs(C - D), tol) > 1e3
    ratio = r.sigma_ratio()
    late = ratio.time_s > 30.0
    for q in ("pos_n_m", "pos_e_m", "vel_n_mps", "vel_e_mps"):
        assert ratio.loc[late, q].max() < 0.8, q  # true sigma < 0.8 x design everywhere after 30 s


# -- item 4: exact per-source budget against one joint propagation -------------------------

BUDGET_SENSOR = {
    "name": "budget",
    "gyro": {"bias": "1 deg/h", "scale_factor": "100 ppm",
             "misalignment": [[0, "20 arcsec", "-10 arcsec"], ["15 arcsec", 0, "5 arcsec"],
                              ["-8 arcsec", "12 arcsec", 0]],
             "arw": "0.05 deg/sqrt(h)", "rrw": "0.1 deg/h/sqrt(h)",
             "random_drift": {"sigma": "0.5 deg/h", "model": "gauss-markov", "tau": "100 s"}},
    "accel": {"bias": "100 ug", "scale_factor": "200 ppm",
              "misalignment": [[0, "30 arcsec", 0], [0, 0, "-20 arcsec"], ["25 arcsec", 0, 0]],
              "vrw": "50 ug/sqrt(Hz)", "gauss_markov": [{"sigma": "30 ug", "tau": "50 s"}]},
    "baro": {"bias": "3 m"},
    "initial": {"roll": "60 arcsec", "pitch": "60 arcsec", "heading": "600 arcsec", "velocity": "0.1 m/s",
                "position": "5 m"}}
BUDGET_ASSUMED = {"gyro": {"bias": "2 deg/h", "arw": "0.1 deg/sqrt(h)", "rrw": "0.2 deg/h/sqrt(h)"},
                  "accel": {"bias": "50 ug"}, "initial": {"heading": "900 arcsec"}}
BUDGET_ESTIMATE = ["gyro.bias", "accel.bias", "gyro.rrw"]


def _budget_case(T, outage, times, dt_s=0.1):
    path = tr.load_path("flight").with_duration(T)
    baro = BaroLoop.at_path_start(path, 100.0)
    sensor = sensor_from_dict(BUDGET_SENSOR)
    # GNSS position with a Gauss-Markov true error (tau 30 s) the filter takes as white and
    # too small; GNSS velocity white, assumed too large; both out in the outage
    a = _aiding([{"type": "gnss_position", "sigma": ["2 m", "2 m", "4 m"],
                  "sigma_assumed": ["1.5 m", "1.5 m", "3 m"], "tau": "30 s", "rate": "1 Hz", "outages": [outage]},
                 {"type": "gnss_velocity", "sigma": "0.1 m/s", "sigma_assumed": "0.2 m/s", "rate": "1 Hz",
                  "outages": [outage]}], BUDGET_ESTIMATE, BUDGET_ASSUMED)
    r = analyse_aided(path, sensor, a, times_s=times, dt_s=dt_s, baro=baro)
    ms = [RefMeasurement("gnss_position", np.array([2.0, 2.0, 4.0]), np.array([1.5, 1.5, 3.0]),
                         periodic_times(1.0, T, [outage]), tau_s=30.0),
          RefMeasurement("gnss_velocity", np.full(3, 0.1), np.full(3, 0.2), periodic_times(1.0, T, [outage]))]
    labels, Pe, Pd = reference_aided(path, sensor, BUDGET_ASSUMED, BUDGET_ESTIMATE, ms, times_s=times,
                                     dt_s=dt_s, baro=baro)
    free = analyse(path, sensor, times_s=times, dt_s=dt_s, baro=baro)
    return r, labels, np.stack([Pe[t] for t in times]), np.stack([Pd[t] for t in times]), free


def _check_budget_case(r, labels, Pe, Pd, free, times):
    assert list(r.states) == labels
    assert np.allclose(r.time_s, times, atol=1e-9)
    C = r.covariance()
    # both sides carry the eps * r round-off of the e = M x - z_hat cancellation
    tol = roundoff_tolerance(Pe, free.covariance(), 10, POSITION + VELOCITY)
    assert np.all(np.abs(C - Pe) <= tol), worst(np.abs(C - Pe), tol)
    assert np.all(np.abs(r.P_design - Pd) <= 1e-10 * _norm(Pd))
    # the budget's rows (one per source) add up to the reference's variances
    b = budget(r)
    qs = ["pos_n_m", "pos_e_m", "pos_d_m", "vel_n_mps", "vel_e_mps", "vel_d_mps", "phi_n_arcsec",
          "phi_e_arcsec", "phi_d_arcsec", "gyro.bias.x_deg_per_h", "accel.bias.y_ug", "gyro.rrw.z_deg_per_h"]
    Y = np.einsum("tqn,tnm,trm->tqr", r.H, Pe, r.H)
    ref_var = np.diagonal(Y, axis1=1, axis2=2)
    parts = b[b.source != "total"]
    for q in qs:
        qi = list(r.quantities).index(q)
        for t_i, t in enumerate(times):
            rows = parts[(parts.quantity == q) & np.isclose(parts.time_s, t)]
            s = (rows.sigma.to_numpy() ** 2).sum()
            assert s == pytest.approx(ref_var[t_i, qi], rel=1e-8, abs=1e-300), (q, t)
    # every kind of source is there and contributes: unestimated constants, an estimated
    # constant, an estimated random walk, Gauss-Markov and white sensor noise, both aids
    last = parts[np.isclose(parts.time_s, times[-1])]
    for src in ("gyro.scale_factor", "gyro.misalignment", "accel.scale_factor", "accel.misalignment",
                "gyro.bias", "accel.bias", "gyro.rrw", "gyro.random_drift", "accel.gauss_markov[0]",
                "gyro.arw", "accel.vrw", "baro.bias", "initial.attitude", "aiding.gnss_position",
                "aiding.gnss_velocity"):
        assert last[last.source == src].sigma.max() > 0, src


def test_budget_equals_joint_reference():
    """52 s of the flight (the take-off run and the first 3 s of the climb), model step
    0.25 s, GNSS position (Gauss-Markov truth error) and velocity (white) at 1 Hz, out in
    (30, 45]: the total true covariance of the estimation error (all states) and the filter's
    own covariance equal the joint reference's, right after an update (30, 46 s), between
    updates (20.5 s), mid-outage (37.5 s) and at the end of it (45 s).  The lean default (the
    reference's scipy Van Loan blocks cost most): the same case at 0.1 s to 60 s is
    :func:`test_budget_equals_joint_reference_at_a_fine_step`."""
    times = np.array([0.0, 10.0, 20.5, 30.0, 37.5, 45.0, 46.0, 52.0])
    _check_budget_case(*_budget_case(52.0, [30.0, 45.0], times, dt_s=0.25), times)


@pytest.mark.slow
def test_budget_equals_joint_reference_at_a_fine_step():
    """The same as the default test at model step 0.1 s, to 60 s (take-off run and climb)."""
    times = np.array([0.0, 10.0, 20.5, 30.0, 37.5, 45.0, 46.0, 60.0])
    _check_budget_case(*_budget_case(60.0, [30.0, 45.0], times), times)


@pytest.mark.slow
def test_budget_equals_joint_reference_through_the_turn():
    """The same through the climb, the cruise and the 90 deg turn (0-340 s), outage (300, 330]."""
    times = np.array([0.0, 60.0, 120.5, 250.0, 300.0, 315.0, 330.0, 331.0, 340.0])
    _check_budget_case(*_budget_case(340.0, [300.0, 330.0], times), times)


# -- item 6: alignment limits -----------------------------------------------------------------


def test_zupt_alignment_limits():
    """A 2 h ZUPT alignment at rest (stationary scenario: body axes = NED, L = 36 deg),
    estimating gyro and accelerometer biases, with nearly noise-free sensors.

    At rest f_n = (0, 0, -g), omega_ie = Omega (cos L, 0, -sin L), and covana's eq. 18/20
    (phi-dot = -omega_ie x phi - C_nb d omega, dv-dot = f_n x phi + C_nb d f) give, with
    eps = C_nb d omega and b = C_nb d f (NED),

        dvN-dot = g phi_e + b_N,   dvE-dot = -g phi_n + b_E,
        phi_n-dot = -Omega sin L phi_e - eps_N,
        phi_e-dot =  Omega sin L phi_n + Omega cos L phi_d - eps_E,
        phi_d-dot = -Omega cos L phi_e - eps_D.

    With dv held at zero the error that no ZUPT sees is, per (b_N, b_E, eps_E),
    phi_n = b_E / g, phi_e = -b_N / g, phi_d = eps_E / (Omega cos L) - tan L b_E / g,
    eps_N = Omega sin L b_N / g, eps_D = Omega cos L b_N / g (a 3-dimensional subspace U of
    theta = (phi, b_N, b_E, eps)).  After a long alignment the estimation error is the prior
    N(0, S) restricted to that subspace: Cov = U (U^T S^-1 U)^-1 U^T.  For priors wide against
    the limit it is the textbook L diag(s_bN^2, s_bE^2, s_eE^2) L^T: tilts s_b / g, heading
    sqrt((tan L s_bE / g)^2 + (s_eE / (Omega cos L))^2), and a negative phi_n-phi_d correlation.
    """
    T = 7200.0
    path = tr.load_path("stationary").with_duration(T)
    ref = path.evaluate(np.array([0.0]))
    assert np.all(ref.euler_rad == 0.0) and np.all(ref.v_n == 0.0)
    L = float(ref.lat_rad[0])
    g = float(np.linalg.norm(WGS84.gravity_n(ref.lat_rad, ref.h_m)[0]))
    W, s, c = WGS84.omega_ie, np.sin(L), np.cos(L)
    s_b, s_e, s_tilt, s_head = 50 * UG, 0.01 * DEG_H, np.radians(1.0), np.radians(5.0)
    sensor = sensor_from_dict({"name": "nav-grade",
                               "gyro": {"bias": "0.01 deg/h", "arw": "0.0001 deg/sqrt(h)"},
                               "accel": {"bias": "50 ug", "vrw": "0.1 ug/sqrt(Hz)"},
                               "initial": {"roll": "1 deg", "pitch": "1 deg", "heading": "5 deg",
                                           "velocity": "0.1 m/s"}})
    a = _aiding([{"type": "zupt", "sigma": "0.001 m/s", "rate": "1 Hz"}], ["gyro.bias", "accel.bias"])
    r = analyse_aided(path, sensor, a, times_s=[T / 2, T])
    P = r.covariance()[:, :3, :3]

    U = np.array([[0, 1 / g, 0], [-1 / g, 0, 0], [0, -np.tan(L) / g, 1 / (W * c)],
                  [1, 0, 0], [0, 1, 0], [W * s / g, 0, 0], [0, 0, 1], [W * c / g, 0, 0]])
    S = np.diag(np.r_[s_tilt**2, s_tilt**2, s_head**2, s_b**2, s_b**2, s_e**2, s_e**2, s_e**2])
    P_lim = (U @ np.linalg.inv(U.T @ np.linalg.inv(S) @ U) @ U.T)[:3, :3]
    # the limit is for noise-free sensors after infinite time; with ARW 1e-4 deg/sqrt(h) and
    # VRW 0.1 ug/sqrt(Hz) the residual at 2 h is ~1e-4 of the heading sigma (0.02 arcsec of
    # 170) and shrinks with time (checked below): 1e-3 relative on sigma, 1e-3 on the
    # phi_n-phi_d covariance (its sign is the check of the error model's conventions)
    sig, sig_lim = np.sqrt(np.diagonal(P, axis1=1, axis2=2)), np.sqrt(np.diag(P_lim))
    err = np.abs(sig / sig_lim - 1.0)
    assert np.all(err[1] < 1e-3), err
    assert np.all(err[1] <= err[0])  # converging
    assert P_lim[0, 2] < 0 and P[1, 0, 2] == pytest.approx(P_lim[0, 2], rel=1e-3)
    # the textbook forms: the priors of eps_N, eps_D (Omega s_b / g against s_e: 0.6 % of
    # the variance) and of the tilts sharpen phi_e and the heading by at most 0.3 %
    textbook = np.array([s_b / g, s_b / g, np.hypot(np.tan(L) * s_b / g, s_e / (W * c))])
    assert sig[1] == pytest.approx(textbook, rel=5e-3)
    # by hand: 0.01 deg/h / (15.041 deg/h cos 36 deg) = 8.22e-4 rad = 169.5 arcsec, and
    # tan 36 deg x 50e-6 = 3.6e-5 rad = 7.5 arcsec: 169.67 arcsec in quadrature
    assert sig[1, 2] / ARCSEC == pytest.approx(169.67, abs=0.5)


# -- item 2: Joseph form ------------------------------------------------------------------------


def test_design_covariance_symmetric_psd_over_hours():
    """6 h of ZUPT at 1 Hz at rest: the design covariance stays exactly symmetric and
    positive semi-definite (its correlation matrix, whose smallest eigenvalue falls to
    ~1e-5 as tilt and accelerometer bias become fully correlated, has no eigenvalue
    below -1e-12: the round-off of eigvalsh on a 19x19 matrix of norm <= 19 is ~1e-14)."""
    T = 6 * 3600.0
    path = tr.load_path("stationary").with_duration(T)
    sensor = sensor_from_dict({"name": "nav-grade",
                               "gyro": {"bias": "0.01 deg/h", "arw": "0.0001 deg/sqrt(h)",
                                        "rrw": "0.001 deg/h/sqrt(h)"},
                               "accel": {"bias": "50 ug", "vrw": "0.1 ug/sqrt(Hz)"},
                               "initial": {"roll": "1 deg", "pitch": "1 deg", "heading": "5 deg",
                                           "velocity": "0.1 m/s"}})
    a = _aiding([{"type": "zupt", "sigma": "0.001 m/s", "rate": "1 Hz"}], ["gyro.bias", "accel.bias", "gyro.rrw"])
    r = analyse_aided(path, sensor, a, times_s=np.arange(0.0, T + 1.0, 900.0))
    D = r.P_design
    assert np.all(np.isfinite(D))
    assert np.array_equal(D, np.swapaxes(D, 1, 2))
    smallest = []
    for P in D[1:]:
        d = np.sqrt(np.diag(P))
        assert np.all(d > 0)
        smallest.append(np.linalg.eigvalsh(P / np.outer(d, d)).min())
    assert min(smallest) > -1e-12
    assert min(smallest) < 1e-3  # nearly singular: the test is not trivially met


# -- item 5 / saw-tooth ---------------------------------------------------------------------------


def test_saw_tooth_and_outage(flight_gnss):
    """GNSS position at 1 Hz: the position sigma just before an update (200.9 s, 300.9 s is
    in the outage) exceeds the one just after (201 s, after the update); it grows through
    the outage (300, 360] and falls at the first fix after it; the budget has the aid's row."""
    _, r, _ = flight_gnss
    h = r.sigma().set_index("time_s")["horiz_m"]
    # the 1 Hz saw-tooth (0.85 m after an update, 0.89 m 0.9 s later; round-off ~1e-8)
    assert h.loc[200.9] > 1.02 * h.loc[201.0]
    assert h.loc[200.9] > 1.02 * h.loc[200.0]
    # the outage: 0.82 m at its start, 16.8 m at its end, 2.7 m after the first fix
    outage = h.loc[(h.index >= 300.0) & (h.index <= 360.0)]
    assert np.all(np.diff(outage.to_numpy()) > 0)
    assert outage.iloc[-1] > 10.0 * h.loc[300.0]
    assert h.loc[361.0] < 0.2 * h.loc[360.0]
    b = budget(r, quantities=["horiz_m"])
    aid = b[b.source == "aiding.gnss_position"].set_index("time_s").sigma
    total = b[b.source == "total"].set_index("time_s").sigma
    # with updates the aid's noise dominates the horizontal error (89 % of the variance at 200 s)
    assert aid.loc[200.0] ** 2 > 0.5 * total.loc[200.0] ** 2
