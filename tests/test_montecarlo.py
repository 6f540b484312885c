"""Monte Carlo validation of the covariance (issue 4).

The nonlinear navigator runs with sampled sensor errors (``covana.montecarlo.campaign``)
and its error statistics are compared with the linear covariance
(``covana.lincov.propagate.analyse``) by ``compare`` (per quantity: the sample sigma
against the predicted one with a chi-square interval, the sample mean against
zero) and ``nees`` (3-D blocks, chi-square bounds), all at the module's
99.9 % confidence per check.  Nothing here widens those intervals.

What is consistent at which scale (IMU at 25 Hz; the navigator's own closure
error there is < 1 cm and < 0.01 arcsec, negligible against every sigma):

* ``ballistic`` (63 s) with the full Table 1 ``dtg-t100``: every quantity and
  every NEES block.
* ``flight`` (600 s) at full Table 1 scale, ``fog-910`` and ``dtg-t100``: the
  horizontal position and velocity and the attitude (phi and Euler angles) at
  100, 300 and 600 s, the attitude NEES, the horizontal (N, E) NEES, and the
  3-D position and velocity NEES at 100 s.  Not the vertical channel: the
  15-25 deg/h gyro biases tilt the platform by 1.5-4 deg (1 sigma) within 600 s, and the
  second-order term of the tilt, ``1/2 g (phi_N^2 + phi_E^2)``, shortens the
  computed vertical specific force by several hundred micro-g whatever the
  sign of the tilt (more than the 200 ug accelerometer bias).  The computed
  vehicle sinks: the vertical errors get a positive mean a zero-mean linear
  model cannot have, and the linear model's vertical sigma is exceeded.  The
  3-D NEES amplifies this: the linear model predicts pos_d strongly correlated
  with pos_n / pos_e (correlation coefficients up to 0.9 at 500-600 s), so a
  small unmodelled vertical part inflates it (position NEES at 600 s in 200-run
  campaigns: 7-9 for fog-910, 50-90 for dtg-t100; bound 3.6), while the
  horizontal (N, E) NEES stays consistent.
  ``test_flight_full_scale_vertical_channel_is_nonlinear`` pins this.
* ``flight`` with the sensors scaled down (``SensorModel.scaled``): everything.
  The nonlinear part relative to the linear one shrinks with the scale s, the
  NEES excess with s^2 (1000-run campaigns: dtg-t100 position NEES at 500 s
  124.6 at full scale, 4.0 at 0.1x, 2.97 at 0.03x).  fog-910 is consistent at
  0.1x; dtg-t100 (larger bias and g-sensitive drift) still has a 3-4 sigma
  vertical mean and a position NEES of ~3.5-4 at 500-600 s at 0.1x, and is
  consistent at 0.03x.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from covana.app.cli import main
from covana.errors import CovanaValueError
from covana.montecarlo.noise import sample_process as _process
from covana.montecarlo.campaign import (
    DEFAULT_CONFIDENCE, Campaign, compare, nees, run_campaign, run_chunk, run_chunks,
)
from covana.lincov.propagate import QUANTITIES, analyse
from covana.sensors.catalogue import load_sensor, sensor_from_dict
from covana.sensors.sources import NoiseSource
from covana.nav.trajectory import load_path

RATE_HZ = 25.0
SEED = 4
FLIGHT_TIMES = (100.0, 300.0, 600.0)
BALLISTIC_TIMES = (20.0, 40.0, 63.0)
N_FLIGHT = 200
N_BALLISTIC = 400
#: Reduced scale at which each flight case is consistent (see the module docstring).
REDUCED = {"fog-910": 0.1, "dtg-t100": 0.03}

HORIZONTAL = ("pos_n_m", "pos_e_m", "vel_n_mps", "vel_e_mps")
VERTICAL = ("pos_d_m", "vel_d_mps")
ATTITUDE = ("phi_n_arcsec", "phi_e_arcsec", "phi_d_arcsec", "roll_arcsec", "pitch_arcsec", "heading_arcsec")
ARCSEC = np.pi / 180 / 3600

_CASES: dict = {}


def _sensor(name: str, scale: float):
    s = load_sensor(name)
    return s if scale == 1.0 else s.scaled(scale)


def case(scenario: str, imu: str, scale: float = 1.0):
    """(result, analysis) of a campaign, run once per session."""
    key = (scenario, imu, scale)
    if key not in _CASES:
        times, n = (FLIGHT_TIMES, N_FLIGHT) if scenario == "flight" else (BALLISTIC_TIMES, N_BALLISTIC)
        sensor = _sensor(imu, scale)
        r = run_campaign(Campaign(scenario, sensor, times, rate_hz=RATE_HZ), n, seed=SEED, workers=2)
        a = analyse(load_path(scenario), sensor, times_s=times)
        _CASES[key] = (r, a)
    return _CASES[key]


def predicted(analysis):
    P = analysis.covariance()
    return np.einsum("tqn,tnm,trm->tqr", analysis.H, P, analysis.H)


def block_nees(result, analysis, quantities):
    """Average NEES of any block of quantities, per output time, with its chi-square bounds."""
    Y = predicted(analysis)
    idx = [QUANTITIES.index(q) for q in quantities]
    N, d = result.n_runs, len(idx)
    alpha = 1 - DEFAULT_CONFIDENCE
    lo, hi = stats.chi2.ppf([alpha / 2, 1 - alpha / 2], d * N) / N
    out = []
    for t in range(len(result.time_s)):
        E = np.stack([result.errors[q][t] for q in quantities], axis=-1)
        out.append(float(np.einsum("ni,ij,nj->n", E, np.linalg.inv(Y[t][np.ix_(idx, idx)]), E).mean()))
    return np.array(out), lo, hi


def rows(table, quantities=None, time_s=None):
    sel = table
    if quantities is not None:
        sel = sel[sel.quantity.isin(quantities)]
    if time_s is not None:
        sel = sel[np.isclose(sel.time_s, time_s)]
    return sel


def describe(table):
    cols = ["quantity", "time_s", "predicted_sigma", "ratio", "ratio_ci_low", "ratio_ci_high", "sample_mean",
            "mean_ci_low", "mean_ci_high", "consistent"]
    return "\n" + table[cols].to_string(index=False)


# -- consistency -----------------------------------------------------------------------
def test_ballistic_full_scale_is_consistent():
    """The 63 s ballistic with the full Table 1 dtg-t100: every quantity and every NEES block."""
    r, a = case("ballistic", "dtg-t100")
    table, ne = compare(r, a), nees(r, a)
    # nothing skipped: 12 quantities at 3 times (the launch is vertical only at t = 0)
    assert len(table) == 36
    assert table.consistent.all(), describe(table[~table.consistent])
    assert len(ne) == 9 and ne.consistent.all(), ne.to_string()


@pytest.mark.parametrize("imu", ["fog-910", "dtg-t100"])
def test_flight_full_scale_horizontal_and_attitude_are_consistent(imu):
    """Full Table 1 scale on the 600 s flight: the horizontal channel and the attitude agree
    with the covariance (attitude errors of 1-4 deg are still linear enough), and so do
    the attitude NEES, the horizontal (N, E) NEES of position and velocity, and the 3-D
    NEES at 100 s, before the tilt has grown.  The vertical channel does not: see
    test_flight_full_scale_vertical_channel_is_nonlinear."""
    r, a = case("flight", imu)
    table = compare(r, a)
    sel = rows(table, HORIZONTAL + ATTITUDE)
    assert len(sel) == len(HORIZONTAL + ATTITUDE) * len(FLIGHT_TIMES)
    assert sel.consistent.all(), describe(sel[~sel.consistent])
    ne = nees(r, a)
    att = ne[ne.block == "attitude"]
    assert len(att) == 3 and att.consistent.all(), att.to_string()
    early = ne[np.isclose(ne.time_s, 100.0)]
    assert early.consistent.all(), early.to_string()
    for block in (("pos_n_m", "pos_e_m"), ("vel_n_mps", "vel_e_mps")):
        val, lo, hi = block_nees(r, a, block)
        assert np.all((lo <= val) & (val <= hi)), (block, val, lo, hi)


@pytest.mark.parametrize("imu", ["fog-910", "dtg-t100"])
def test_flight_reduced_scale_is_consistent(imu):
    """With the sensors scaled down (REDUCED: fog-910 0.1x, dtg-t100 0.03x, every gyro and
    accelerometer term) the tilts stay below ~0.25 deg, the second-order vertical term
    falls below the test's resolution, and every quantity (vertical included) and every
    NEES block is consistent.  The scale is the reason: at full scale the vertical
    channel is second-order dominated (module docstring); dtg-t100 needs 0.03x because
    at 0.1x its vertical mean (3-4 sigma of the mean in 1000 runs) and 3-D position NEES
    at 500-600 s (3.5-4) are still out of bounds."""
    r, a = case("flight", imu, REDUCED[imu])
    table, ne = compare(r, a), nees(r, a)
    assert len(table) == 36
    assert table.consistent.all(), describe(table[~table.consistent])
    assert len(ne) == 9 and ne.consistent.all(), ne.to_string()


@pytest.mark.parametrize("imu", ["fog-910", "dtg-t100"])
def test_flight_full_scale_vertical_channel_is_nonlinear(imu):
    """Pins the full-scale vertical inconsistency and its cause.

    A tilt phi shortens the computed vertical specific force by 1/2 g (phi_N^2 + phi_E^2)
    whatever its sign (second order; the linear model has only the first-order terms), so
    the computed vehicle sinks: at 300 s the sample means of pos_d and vel_d are positive
    and outside their 99.9 % interval (the linear model's errors have zero mean), the RMS
    vertical velocity error exceeds the linear model's sigma (sum e^2 / sigma^2 above the
    chi-square(N) bound), and at 600 s the 3-D position and velocity NEES are above their
    bounds while the horizontal (N, E) NEES is not.  At the reduced scale the same
    statistics are within their bounds: the effect is the nonlinearity, not a model error.
    """
    alpha = 1 - DEFAULT_CONFIDENCE
    chi_lo, chi_hi = stats.chi2.ppf([alpha / 2, 1 - alpha / 2], N_FLIGHT)
    stats_at = {}
    for scale in (1.0, REDUCED[imu]):
        r, a = case("flight", imu, scale)
        table = compare(r, a)
        v300 = rows(table, VERTICAL, 300.0).set_index("quantity")
        t = list(r.time_s).index(300.0)
        sig_vd = v300.loc["vel_d_mps", "predicted_sigma"]
        ms_vd = float(np.sum(r.errors["vel_d_mps"][t] ** 2) / sig_vd**2)
        ne = nees(r, a).set_index(["block", "time_s"])
        horiz = [block_nees(r, a, b) for b in (("pos_n_m", "pos_e_m"), ("vel_n_mps", "vel_e_mps"))]
        stats_at[scale] = (v300, ms_vd, ne, horiz)

    v300, ms_vd, ne, horiz = stats_at[1.0]
    for q in VERTICAL:  # a positive mean, its whole interval above zero
        assert v300.loc[q, "mean_ci_low"] > 0 and not v300.loc[q, "consistent"], describe(v300.reset_index())
    assert ms_vd > chi_hi, (ms_vd, chi_hi)
    for block in ("position", "velocity"):
        assert ne.loc[(block, 600.0), "nees"] > ne.loc[(block, 600.0), "high"], ne
    for val, lo, hi in horiz:
        assert np.all((lo <= val) & (val <= hi)), (val, lo, hi)

    v300, ms_vd, ne, horiz = stats_at[REDUCED[imu]]
    assert v300.consistent.all(), describe(v300.reset_index())
    assert chi_lo <= ms_vd <= chi_hi, (ms_vd, chi_lo, chi_hi)
    assert ne.consistent.all(), ne
    for val, lo, hi in horiz:
        assert np.all((lo <= val) & (val <= hi)), (val, lo, hi)


# -- the validator can fail --------------------------------------------------------------------
WRONG = {
    # one source left out of the covariance while the Monte Carlo keeps it
    "gyro bias left out": lambda s: s.with_term("gyro.bias", "0 deg/h"),
    # one source's 1-sigma halved (0.1 x 15 deg/h = 1.5 deg/h -> 0.75 deg/h)
    "gyro bias sigma halved": lambda s: s.with_term("gyro.bias", "0.75 deg/h"),
    # every 1-sigma halved
    "all sigmas halved": lambda s: s.scaled(0.5),
}


@pytest.mark.parametrize("imu", ["fog-910", "dtg-t100"])
def test_second_order_tilt_mean_predicts_the_monte_carlo_vertical_bias(imu):
    """`covana.lincov.linearity` predicts the Monte Carlo's vertical bias from the covariance alone.

    At full scale the sample means of pos_d and vel_d at 300 s are real (over 3 standard
    errors from zero) and the predicted second-order tilt mean lies within 3 standard
    errors of them (fog-910, 6.7 m and 0.26 m/s predicted; campaigns of 100 runs gave
    7.0 +- 1.4 m and 4.5 +- 1.4 m); a factor of 2 in the prediction would fail.  The check flags
    full scale and passes the reduced scale and the ballistic boost, as the consistency
    tests above find."""
    from covana.lincov.linearity import check_linearity

    r, _ = case("flight", imu)
    c = check_linearity(load_path("flight"), _sensor(imu, 1.0), times_s=FLIGHT_TIMES)
    t = list(r.time_s).index(300.0)
    for q in VERTICAL:
        e = r.errors[q][t]
        mean, se = e.mean(), e.std(ddof=1) / np.sqrt(e.size)
        assert mean > 3 * se, (q, mean, se)
        assert abs(mean - c.mean[q].iloc[t]) < 3 * se, (q, mean, se, c.mean[q].iloc[t])
    assert not c.passed and c.flagged[0][0] in VERTICAL
    assert check_linearity(load_path("flight"), _sensor(imu, REDUCED[imu]), times_s=FLIGHT_TIMES).passed
    assert check_linearity(load_path("ballistic"), _sensor(imu, 1.0), times_s=BALLISTIC_TIMES).passed


@pytest.mark.parametrize("wrong", list(WRONG))
def test_a_wrong_covariance_is_found_inconsistent(wrong):
    """The Monte Carlo of the consistent case (fog-910 at 0.1x) against a covariance that is
    wrong: the gyro bias dominates the attitude (and, through the tilt, the horizontal
    channel), so every attitude quantity is flagged with its whole ratio interval above 1,
    and so is the attitude NEES at every time."""
    r, _ = case("flight", "fog-910", 0.1)
    sensor = _sensor("fog-910", 0.1)
    bad = analyse(load_path("flight"), WRONG[wrong](sensor), times_s=FLIGHT_TIMES)
    table, ne = compare(r, bad), nees(r, bad)
    att = rows(table, ATTITUDE)
    assert len(att) == 18
    assert (~att.consistent).all() and (att.ratio_ci_low > 1.0).all(), describe(att)
    natt = ne[ne.block == "attitude"]
    assert (natt.nees > natt.high).all(), natt.to_string()
    if wrong == "all sigmas halved":
        assert (~table.consistent).all() and (table.ratio_ci_low > 1.0).all(), describe(table)
        assert (~ne.consistent).all(), ne.to_string()


def test_compare_refuses_an_analysis_at_other_times():
    r, _ = case("ballistic", "dtg-t100")
    other = analyse(load_path("ballistic"), load_sensor("dtg-t100"), times_s=(10.0, 30.0, 50.0))
    with pytest.raises(CovanaValueError, match="times"):
        compare(r, other)


def test_nees_refuses_an_analysis_at_other_times():
    r, _ = case("ballistic", "dtg-t100")
    other = analyse(load_path("ballistic"), load_sensor("dtg-t100"), times_s=(10.0, 30.0, 50.0))
    with pytest.raises(CovanaValueError, match="times"):
        nees(r, other)


# -- reproducibility ---------------------------------------------------------------------------
def _same(a, b):
    """Bit for bit: both are this machine's computation of the same seeded chunks (in another
    process, batch or order); never numbers from another machine."""
    return all(np.array_equal(a.errors[q], b.errors[q], equal_nan=True) for q in QUANTITIES)


def test_same_seed_same_numbers_serial_processes_and_dask():
    """Chunk c draws from SeedSequence(seed).spawn(n_chunks)[c], whoever runs it: serially,
    in local processes and on a Dask cluster (passed as a Client and as its address) the
    numbers are bit-identical; another seed gives other numbers; more runs leave the
    complete chunks of fewer runs unchanged."""
    from distributed import Client, LocalCluster

    c = Campaign("ballistic", load_sensor("dtg-t100"), (5.0, 10.0), rate_hz=RATE_HZ, duration_s=10.0)
    n = 60  # chunks of 25, 25, 10
    serial = run_campaign(c, n, seed=11, workers=1)
    assert serial.n_runs == n and serial.info["chunks"] == 3
    assert all(np.all(np.isfinite(serial.errors[q])) for q in QUANTITIES[:9])
    assert np.all(np.std(serial.errors["phi_n_arcsec"], axis=1) > 0)
    local = run_campaign(c, n, seed=11, workers=2)
    assert _same(serial, local)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with Client(cluster) as client:
            on_client = run_campaign(c, n, seed=11, scheduler=client)
        on_address = run_campaign(c, n, seed=11, scheduler=cluster.scheduler_address)
    assert _same(serial, on_client)
    assert _same(serial, on_address)
    other = run_campaign(c, n, seed=12, workers=2)
    for q in QUANTITIES[:9]:
        assert not np.any(other.errors[q][-1] == serial.errors[q][-1]), q
    fewer = run_campaign(c, 30, seed=11, workers=1)  # chunks of 25, 5
    for q in QUANTITIES:
        np.testing.assert_array_equal(fewer.errors[q][:, :25], serial.errors[q][:, :25])
    long = serial.to_pandas()
    assert len(long) == 2 * n and set(QUANTITIES) <= set(long.columns)
    # navigating chunks together (one batch) changes no chunk's numbers, bit for bit
    seeds = np.random.SeedSequence(11).spawn(3)
    together = run_chunks(c, seeds, [25, 25, 10])
    for s_, n_, t in zip(seeds, [25, 25, 10], together):
        alone = run_chunk(c, s_, n_)
        assert all(np.array_equal(alone[q], t[q], equal_nan=True) for q in QUANTITIES)


# -- noise sampling ----------------------------------------------------------------------------
N_NOISE = 10000
T_NOISE = 1.0
SIG = 2.0e-4  # arbitrary SI
TAU = 0.5  # s: T_NOISE / TAU = 2, so the Gauss-Markov correlation matters


def _var_ok(x, var):
    """sum x^2 / var ~ chi-square(n) for zero-mean x of variance var."""
    x = np.ravel(x)
    n = x.size
    alpha = 1 - DEFAULT_CONFIDENCE
    lo, hi = stats.chi2.ppf([alpha / 2, 1 - alpha / 2], n)
    s = float(np.sum(x**2) / var)
    msg = f"sum x^2 / var = {s:.1f}, expected within [{lo:.1f}, {hi:.1f}] (sample/expected variance {s / n:.4f})"
    return lo <= s <= hi, msg


def _corr_ok(x, y, rho):
    """Fisher z of the sample correlation of jointly normal pairs (channels pooled)."""
    x, y = np.ravel(x), np.ravel(y)
    r = float(np.corrcoef(x, y)[0, 1])
    z = (np.arctanh(r) - np.arctanh(rho)) * np.sqrt(x.size - 3)
    return abs(z) <= stats.norm.ppf(1 - (1 - DEFAULT_CONFIDENCE) / 2), f"r = {r:.4f}, expected {rho:.4f} (z = {z:.2f})"


def _sample(model, rate, *, initial=True, seed=0):
    q = SIG**2 if model != "gauss-markov" else 2 * SIG**2 / TAU
    src = NoiseSource("gyro.random_drift", (0, 1, 2), model, np.full(3, SIG), TAU if model == "gauss-markov" else None)
    assert np.allclose(src.q, q)
    K = int(round(T_NOISE * rate))
    b, I = _process(np.random.default_rng(seed), src, K, N_NOISE, 1.0 / rate, initial=initial)
    assert b.shape == (K + 1, N_NOISE, 3) and I.shape == (K, N_NOISE, 3)
    return q, b, I


@pytest.mark.parametrize("rate", [10.0, 100.0])
def test_white_noise_sampling_is_rate_independent(rate):
    """White noise of density q: the increments summed over 1 s have variance q T at any
    rate (sigma-per-sample noise would scale it with the rate); the sampled sequence
    has variance q / dt."""
    q, b, I = _sample("white", rate)
    ok, msg = _var_ok(I.sum(axis=0), q * T_NOISE)
    assert ok, msg
    ok, msg = _var_ok(b[-1], q * rate)
    assert ok, msg


@pytest.mark.parametrize("rate", [10.0, 100.0])
def test_random_walk_sampling_is_rate_independent(rate):
    """Random walk of driving density q from 0: var b(T) = q T, var int_0^T b = q T^3 / 3,
    corr(b(T), int b) = sqrt(3) / 2, at any rate."""
    q, b, I = _sample("random-walk", rate)
    assert np.all(b[0] == 0.0)
    ok, msg = _var_ok(b[-1], q * T_NOISE)
    assert ok, msg
    ok, msg = _var_ok(I.sum(axis=0), q * T_NOISE**3 / 3)
    assert ok, msg
    ok, msg = _corr_ok(b[-1], I.sum(axis=0), np.sqrt(3) / 2)
    assert ok, msg


@pytest.mark.parametrize("rate", [10.0, 100.0])
def test_gauss_markov_sampling_is_rate_independent(rate):
    """Stationary first-order Gauss-Markov (sigma, tau): var b = sigma^2 at every sample,
    corr(b(0), b(T)) = exp(-T / tau), var int_0^T b = 2 sigma^2 tau^2 (T / tau - 1 + exp(-T / tau)),
    cov(b(T), int_0^T b) = sigma^2 tau (1 - exp(-T / tau)); started at zero
    (initial=False): var b(T) = sigma^2 (1 - exp(-2 T / tau))."""
    q, b, I = _sample("gauss-markov", rate)
    e = np.exp(-T_NOISE / TAU)
    var_int = 2 * SIG**2 * TAU**2 * (T_NOISE / TAU - 1 + e)
    checks = [
        _var_ok(b[0], SIG**2),
        _var_ok(b[-1], SIG**2),
        _var_ok(b[len(b) // 2], SIG**2),
        _corr_ok(b[0], b[-1], e),
        _var_ok(I.sum(axis=0), var_int),
        _corr_ok(b[-1], I.sum(axis=0), SIG**2 * TAU * (1 - e) / np.sqrt(SIG**2 * var_int)),
    ]
    for ok, msg in checks:
        assert ok, msg
    _, b0, _ = _sample("gauss-markov", rate, initial=False, seed=1)
    assert np.all(b0[0] == 0.0)
    ok, msg = _var_ok(b0[-1], SIG**2 * (1 - np.exp(-2 * T_NOISE / TAU)))
    assert ok, msg


def test_arw_heading_sigma_is_the_same_at_10_and_50_hz():
    """A stationary vehicle with only angle random walk (1 deg/sqrt(h)): the Monte Carlo
    heading sigma at 120 s is the covariance's (N sqrt(t), 657 arcsec) at 10 Hz and at
    50 Hz, and the two sample variances agree (F test)."""
    sensor = sensor_from_dict({"gyro": {"random_drift": {"sigma": "1 deg/sqrt(h)", "model": "white"}}})
    times, n = (60.0, 120.0), 300
    a = analyse(load_path("stationary").with_duration(120.0), sensor, times_s=times)
    arw = 1.0 * np.pi / 180 / 60  # rad/sqrt(s)
    sig = a.sigma()
    np.testing.assert_allclose(sig.phi_d_arcsec, arw * np.sqrt(times) / ARCSEC, rtol=5e-3)
    var = {}
    for k, rate in enumerate((10.0, 50.0)):
        c = Campaign("stationary", sensor, times, rate_hz=rate, duration_s=120.0)
        r = run_campaign(c, n, seed=100 + k, workers=2)
        table = rows(compare(r, a), ("phi_n_arcsec", "phi_e_arcsec", "phi_d_arcsec", "heading_arcsec"))
        assert len(table) == 8 and table.consistent.all(), describe(table)
        var[rate] = float(np.var(r.errors["phi_d_arcsec"][-1], ddof=1))
    alpha = 1 - DEFAULT_CONFIDENCE
    lo, hi = stats.f.ppf([alpha / 2, 1 - alpha / 2], n - 1, n - 1)
    assert lo <= var[10.0] / var[50.0] <= hi, (var, lo, hi)


# -- CLI ---------------------------------------------------------------------------------------
VALIDATE_KEYS = {"quantity", "time_s", "predicted_sigma", "sample_sigma", "ratio", "ratio_ci_low",
                 "ratio_ci_high", "consistent"}
VALIDATE_ADDED_KEYS = {"within_1sigma", "within_2sigma", "within_3sigma", "nees_block", "nees", "nees_low",
                       "nees_high", "nees_consistent",
                       # issue 17: each test's result, the mean test with its bound
                       "ratio_consistent", "sample_mean", "mean_bound", "mean_consistent", "fractions_consistent"}


def test_cli_validate_json_records(capsys):
    code = main(["validate", "ballistic", "--imu", "dtg-t100", "--runs", "30", "--times", "20,40",
                 "--rate-hz", "25", "--workers", "2", "--format", "json"])
    out = capsys.readouterr().out
    assert code in (0, 1)
    recs = json.loads(out)
    assert len(recs) == 24
    for rec in recs:
        assert set(rec) == VALIDATE_KEYS | VALIDATE_ADDED_KEYS  # issue 12: fractions and NEES added
        assert rec["quantity"] in QUANTITIES and rec["time_s"] in (20.0, 40.0)
        assert isinstance(rec["consistent"], bool)
        assert rec["ratio"] == pytest.approx(rec["sample_sigma"] / rec["predicted_sigma"], rel=1e-9)
        assert rec["ratio_ci_low"] < rec["ratio"] < rec["ratio_ci_high"]


def test_cli_simulate_writes_true_and_nav_columns(tmp_path, capsys):
    out = tmp_path / "run.csv"
    assert main(["simulate", "ballistic", "--imu", "dtg-t100", "--seed", "3", "--rate-hz", "25",
                 "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    df = pd.read_csv(out)
    names = ("lat_deg", "lon_deg", "h_m", "vn_mps", "ve_mps", "vd_mps", "roll_deg", "pitch_deg", "yaw_deg")
    for n in names:
        assert f"true_{n}" in df.columns and f"nav_{n}" in df.columns
    assert set(QUANTITIES) <= set(df.columns)
    assert len(df) == 64 and df.time_s.iloc[-1] == pytest.approx(63.0)
    # the catalogue sensor has no initial errors: the two trajectories start together
    for n in names:
        assert df[f"nav_{n}"].iloc[0] == pytest.approx(df[f"true_{n}"].iloc[0], abs=1e-9)
    # the error columns are the computed minus true trajectories (the CSV holds 10 significant digits)
    np.testing.assert_allclose(df.nav_h_m - df.true_h_m, -df.pos_d_m, atol=1e-9 * df.true_h_m.abs().max() + 1e-9)
    np.testing.assert_allclose(df.nav_vd_mps - df.true_vd_mps, df.vel_d_mps,
                               atol=1e-9 * df.true_vd_mps.abs().max() + 1e-9)
    assert abs(df.pos_n_m.iloc[-1]) > 1.0  # the sensor errors act


@pytest.mark.parametrize("argv, word", [
    (["validate", "ballistic", "--imu", "dtg-t100", "--runs", "1"], "runs"),
    (["validate", "ballistic", "--imu", "dtg-t100", "--runs", "0"], "runs"),
    (["validate", "ballistic", "--imu", "no-such-imu", "--runs", "10"], "no-such-imu"),
    (["simulate", "ballistic", "--imu", "no-such-imu", "--seed", "1", "--out", "never.csv"], "no-such-imu"),
])
def test_cli_bad_input_exits_2_with_one_line(argv, word, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    try:
        code = main(argv)
    except SystemExit as exc:  # the option parser's own errors exit
        code = exc.code
    assert code == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("covana: error:") and word in lines[0], cap.err
    assert cap.out == ""
    assert not (tmp_path / "never.csv").exists()
