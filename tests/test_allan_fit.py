"""Fitting noise terms to seeded synthetic static logs, and the log reader's refusals.

Truth: the parameters the test generates the log with (numpy Generator, exact
discretisations: white noise as its mean over each sample, a random walk as the sum of
its exact increments, Gauss-Markov as its AR(1) recursion through scipy.signal.lfilter).
The fit's own 95 % intervals must hold the truth in most seeds (7 of 10; the calibration
is quoted at covana.sensors.allan_fit.INTERVAL_INFLATION), and a fit told to omit a term
present in the log must be flagged by its reduced chi-square.
"""

import math

import numpy as np
import pandas as pd
import pytest
from scipy.signal import lfilter

from covana.errors import CovanaValueError
from covana.sensors import allan
from covana.sensors.allan_fit import CHI2_RED_LIMIT, fit_adev, fit_log, log_adev, parse_terms, read_log

DT = 0.01


def _white_rw(rng, n, N, K):
    return N / np.sqrt(DT) * rng.standard_normal(n) + np.cumsum(K * np.sqrt(DT) * rng.standard_normal(n))


def _gm(rng, n, sigma, tau_c):
    phi = np.exp(-DT / tau_c)
    w = sigma * np.sqrt(1 - phi ** 2) * rng.standard_normal(n)
    y, _ = lfilter([1.0], [1.0, -phi], w, zi=[phi * sigma * rng.standard_normal()])
    return y


def test_fit_recovers_arw_and_rrw_in_most_seeds():
    N, K = 1e-3, 1e-5  # ADEVs cross at sqrt(3) N / K = 173 s; a 1e4 s log fits tau up to 2621 s
    hits = {"white": 0, "random-walk": 0}
    for seed in range(10):
        y = _white_rw(np.random.default_rng(100 + seed), 1_000_000, N, K)
        f = fit_adev(*log_adev(y, DT), ("white", "random-walk"))
        for kind, truth in (("white", N), ("random-walk", K)):
            t = f.terms[kind]
            assert t.value is not None
            assert truth / 3 < t.value < 3 * truth  # never far off (the long taus scatter widely)
            hits[kind] += t.ci_low <= truth <= t.ci_high
        assert f.ok
    assert hits["white"] >= 7 and hits["random-walk"] >= 7, hits  # measured: 10 and 8 of 10


def test_fit_uses_the_long_taus_with_enough_degrees_of_freedom():
    """Issue 17: a log of T = 1e4 s was fitted only up to tau = 655 s (T / 15, 8 non-overlapping
    clusters); now every octave tau up to T / 3 with 4 or more equivalent degrees of freedom
    (Greenhall's, falling with tau: the intervals widen)."""
    y = _white_rw(np.random.default_rng(1), 1_000_000, 1e-3, 1e-5)
    tau, adev, nu = log_adev(y, DT)
    assert tau.max() == pytest.approx(1310.72)  # the last octave with 4 or more edf (2621 s has 2.3)
    assert np.all(np.diff(nu) < 0) and 4 <= nu[-1] < 8 and nu[0] > 1e5  # the intervals widen with tau


_FLICKER_TAUS = (0.5, 5.0, 50.0, 500.0, 5000.0)


def _flicker_like(rng, n, B, N):
    """White noise plus five Gauss-Markov terms of 0.88 B each, tau 0.5 to 5000 s: an ADEV
    within -8 %/+4 % of 0.664 B over 1 to 1e4 s (checked in the test by the closed form,
    itself checked against the PSD integral in test_allan.py), past the longest tau fitted
    on a 1e4 s log (T / 3)."""
    y = N / np.sqrt(DT) * rng.standard_normal(n)
    for tc in _FLICKER_TAUS:
        y += _gm(rng, n, 0.88 * B, tc)
    return y


def test_fit_recovers_bias_instability_on_a_flicker_like_log():
    B, N = 1e-5, 2e-5
    T = np.logspace(0, 3.5, 200)
    level = np.sqrt(sum(allan.avar_gauss_markov(0.88 * B, tc, T) for tc in _FLICKER_TAUS))
    B_eff = float(np.mean(level)) / allan.FLICKER_FACTOR  # the floor the log really has
    assert B_eff == pytest.approx(B, rel=0.02)
    hits = 0
    for seed in range(10):
        f = fit_adev(*log_adev(_flicker_like(np.random.default_rng(seed), 1_000_000, B, N), DT))
        t = f.terms["flicker"]
        assert t.value == pytest.approx(B_eff, rel=0.1)
        assert f.terms["white"].value == pytest.approx(N, rel=0.01)
        hits += t.ci_low <= B_eff <= t.ci_high
        assert f.ok
    assert hits >= 7  # measured: 8 of 10


def test_fit_omitting_a_present_term_is_flagged():
    B, N = 1e-5, 2e-5
    y = _flicker_like(np.random.default_rng(0), 1_000_000, B, N)
    stats = log_adev(y, DT)
    assert fit_adev(*stats).ok
    bad = fit_adev(*stats, ("white", "random-walk"))
    assert not bad.ok and bad.chi2_red > 10 * CHI2_RED_LIMIT


def test_fit_recovers_a_gauss_markov_term_in_most_seeds():
    N, sigma, tau_c = 1e-4, 1e-4, 30.0
    hits = 0
    for seed in range(10):
        rng = np.random.default_rng(seed)
        y = N / np.sqrt(DT) * rng.standard_normal(1_000_000) + _gm(rng, 1_000_000, sigma, tau_c)
        stats = log_adev(y, DT)
        f = fit_adev(*stats, ("white", "gauss-markov"))
        t = f.terms["gauss-markov"]
        assert t.value == pytest.approx(sigma, rel=0.2) and t.tau_s == pytest.approx(tau_c, rel=0.5)
        hits += t.ci_low <= sigma <= t.ci_high
        assert f.ok and f.dof == len(stats[0]) - 3  # sigma, tau_c and the white density
        assert not fit_adev(*stats, ("white",)).ok  # the hump without its term: flagged
    assert hits >= 7  # measured: 9 of 10 (profile interval over tau_c)


def test_short_log_does_not_invent_rrw():
    N, K = 1e-3, 2e-6  # RRW only shows beyond ~1000 s; this log is 400 s long
    y = _white_rw(np.random.default_rng(5), 40_000, N, K)
    f = fit_adev(*log_adev(y, DT))
    rw = f.terms["random-walk"]
    assert rw.value is None and "too short" in rw.note
    assert rw.ci_high > 0 and math.isfinite(rw.ci_high)
    assert f.terms["white"].value == pytest.approx(N, rel=0.02)


def test_parse_terms():
    assert parse_terms(None) == ("white", "flicker", "random-walk")
    assert parse_terms("rrw,arw") == ("white", "random-walk")
    assert parse_terms("vrw,acc_rw") == ("white", "random-walk")
    assert parse_terms("gauss_markov,arw") == ("white", "gauss-markov")
    with pytest.raises(CovanaValueError, match="--terms: unknown term 'gm'"):
        parse_terms("arw,gm")


def _write(tmp_path, df, name="log.csv"):
    p = tmp_path / name
    df.to_csv(p, index=False)
    return p


def _log_df(n=2000, rng=None):
    rng = rng or np.random.default_rng(0)
    return pd.DataFrame({"time_s": np.arange(n) * DT, "wx_radps": 1e-3 * rng.standard_normal(n),
                         "dv_z_mps": 1e-4 * rng.standard_normal(n)})


def test_read_log_rates_and_increments(tmp_path):
    df = _log_df()
    log = read_log(_write(tmp_path, df))
    assert log.dt_s == pytest.approx(DT)
    assert set(log.signals) == {("gyro", "x"), ("accel", "z")}
    np.testing.assert_allclose(log.signals[("accel", "z")], df.dv_z_mps / DT)
    np.testing.assert_allclose(log.signals[("gyro", "x")], df.wx_radps)


@pytest.mark.parametrize("edit, words", [
    (lambda d: d.assign(time_s=d.time_s.where(d.index != 500, d.time_s + 0.003)), "time_s: non-uniform time at row"),
    (lambda d: d.assign(wx_radps=d.wx_radps.where(d.index != 7, np.nan)), "wx_radps: expected a finite number at row 9"),
    (lambda d: d.head(50), "50 samples; expected at least 100"),
    (lambda d: d.drop(columns="time_s"), "missing column 'time_s'"),
    (lambda d: d[["time_s"]], "no sensor column"),
    (lambda d: d.assign(dtheta_x_rad=0.0), "wx_radps and dtheta_x_rad both given"),
    (lambda d: d.assign(time_s=d.time_s[::-1].to_numpy()), "time_s: not increasing at row 2"),
    (lambda d: d.assign(wx_radps=0.5), "wx_radps: constant"),
])
def test_read_log_refusals(tmp_path, edit, words):
    p = _write(tmp_path, edit(_log_df()))
    with pytest.raises(CovanaValueError, match=words) as e:
        read_log(p)
    assert "\n" not in str(e.value)


def test_fit_log_all_axes(tmp_path):
    log = read_log(_write(tmp_path, _log_df(20_000)))
    fits = fit_log(log, ("white",))
    assert fits[("gyro", "x")].terms["white"].value == pytest.approx(1e-3 * math.sqrt(DT), rel=0.03)
    assert fits[("accel", "z")].terms["white"].value == pytest.approx(1e-4 / DT * math.sqrt(DT), rel=0.03)


@pytest.mark.slow
def test_interval_calibration_40_seeds():
    """The calibration quoted at covana.sensors.allan_fit.INTERVAL_INFLATION: 40 logs of white noise plus a
    random walk (1e6 samples); the 95 % intervals (upper bounds for a walk the log does not
    resolve) hold the truth in at least 34 of 40 (binomial 0.95 x 40 = 38; 34 is its 1st
    percentile; measured 39 and 40 of 40)."""
    N, K = 1e-3, 2e-6
    hits = {"white": 0, "random-walk": 0}
    for seed in range(40):
        y = _white_rw(np.random.default_rng(100 + seed), 1_000_000, N, K)
        f = fit_adev(*log_adev(y, DT), ("white", "random-walk"))
        for kind, truth in (("white", N), ("random-walk", K)):
            hits[kind] += f.terms[kind].ci_low <= truth <= f.terms[kind].ci_high
    assert hits["white"] >= 34 and hits["random-walk"] >= 34, hits
