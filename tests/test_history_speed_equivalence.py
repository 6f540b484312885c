"""The history at rest (issue 17): its time-invariant path keeps the numbers.

An evenly sampled history at rest (at least REST_HISTORY_MIN_OUTPUTS outputs every m
model steps) is computed by `covana.lincov.propagate._rest_history`: one map per output
interval, a compiled output-to-output recursion for the sensitivities, the sum of the
noise sources without forming each, and each source's covariance only on demand.  Checked
on 2 days every 10 min (289 outputs) of nav-rlg (61 parameters; white, flicker as
Gauss-Markov terms and random-walk sources):

* against the general step loop (the path before issue 17), to 1e-10 relative (of each
  quantity's largest value over the history): the two compose exact step maps of the same
  model in another order (squared over an output interval against step by step, and the
  loop's noise steps from the shaping series), so they differ by round-off: 4e-14 measured
  here.  It grows through the undamped Schuler and Earth-rate modes: 3.6e-9 over 30 days
  every minute (the slow test below, to 1e-8);
* against an independent recursion written here: scipy's expm of the Van Loan block of
  each source's augmented model over one output interval (60 steps at once: at rest F is
  constant, so any step is exact; on 2^-14 of it, squared 14 times, as the 0.5 s
  Gauss-Markov terms need) and P <- Phi P Phi^T + Qd output to output; the
  sensitivities by the expm of [[F, I], [0, 0]] over the interval.  1e-9 relative: the
  engine's series exponential of a 10 s step raised to the 60th power against those.
"""

import dataclasses

import numpy as np
import pandas as pd
import pytest
import scipy.linalg

import covana.lincov.propagate as prop
from covana.io import csv_text
from covana.lincov.budget import source_variances
from covana.nav.strapdown import BaroLoop
from covana.nav.trajectory import scenario
from covana.sensors.catalogue import load_sensor
from covana.sensors.sources import SourceSet

DAYS, EVERY_S = 2.0, 600.0


def rel(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


@pytest.fixture(scope="module")
def case():
    path = scenario("stationary").with_duration(DAYS * 86400.0)
    baro = BaroLoop.at_path_start(path, 100.0)
    times = np.arange(0.0, path.duration_s + 1e-9, EVERY_S)
    return path, load_sensor("nav-rlg"), baro, times


@pytest.fixture(scope="module")
def both(case):
    path, sensor, baro, times = case
    fast = prop.analyse(path, sensor, times_s=times, baro=baro)
    keep = prop.REST_HISTORY_MIN_OUTPUTS
    prop.REST_HISTORY_MIN_OUTPUTS = 10**12  # the general loop
    try:
        slow = prop.analyse(path, sensor, times_s=times, baro=baro)
    finally:
        prop.REST_HISTORY_MIN_OUTPUTS = keep
    return fast, slow


def test_the_history_at_rest_takes_its_own_path(both):
    fast, slow = both
    assert fast.info["rest_history"] == int(EVERY_S / 10.0)
    assert isinstance(fast, prop.RestAnalysis) and "rest_history" not in slow.info
    assert fast.info["n_steps"] == slow.info["n_steps"]


def test_equals_the_general_loop(both):
    fast, slow = both
    np.testing.assert_array_equal(fast.time_s, slow.time_s)
    assert rel(fast.S, slow.S) < 1e-10
    assert rel(fast.noise_total(), slow.P_noise.sum(axis=1)) < 1e-10
    for j in range(slow.P_noise.shape[1]):  # each source, formed on demand
        assert rel(fast.P_noise[:, j], slow.P_noise[:, j]) < 1e-10
    a, b = fast.sigma(), slow.sigma()
    for col in b.columns:
        assert rel(a[col].to_numpy(), b[col].to_numpy()) < 1e-10, col
    (na, va), (nb, vb) = source_variances(fast), source_variances(slow)
    assert na == nb and rel(va, vb) < 1e-10


def test_equals_an_independent_recursion(case, both):
    path, sensor, baro, times = case
    fast, _ = both
    src = SourceSet(sensor)
    n, h = 10, EVERY_S
    F, GB, Gm = prop._step_averages(path, np.array([0.0]), np.array([h]), src, baro, prop.WGS84)
    F, GB, Gm = F[0], GB[0], Gm[0]
    # sensitivities: d/dt [S; B] = [[F, I], [0, 0]] [S; B], B = <G b> constant
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n], M[:n, n:] = F, np.eye(n)
    E = scipy.linalg.expm(M * h)
    Phi, Psi = E[:n, :n], E[:n, n:]
    S = [fast.S[0]]
    for _ in range(len(times) - 1):
        S.append(Phi @ S[-1] + Psi @ GB)
    assert rel(fast.S, np.array(S)) < 1e-9
    # noise: each source's augmented model, its own Van Loan over the interval
    total = np.zeros((len(times), n, n))
    for src_j in src.noise:
        ch = list(src_j.channels)
        r = 0 if src_j.model == "white" else len(ch)
        na = n + r
        A = np.zeros((na, na))
        Qc = np.zeros((na, na))
        A[:n, :n] = F
        if r:
            A[:n, n:] = Gm[:, ch]
            beta = 1.0 / src_j.tau_s if src_j.model == "gauss-markov" else 0.0
            A[n:, n:] = -beta * np.eye(r)
            Qc[n:, n:] = np.diag(src_j.q)
        else:
            Qc[:n, :n] = Gm[:, ch] @ np.diag(src_j.q) @ Gm[:, ch].T
        # Van Loan on h / 2^14 (beta h = 0.07 for the 0.5 s terms: exp(-A h) stays tame), then
        # 14 squarings of the map P -> Pa P Pa^T + Qd
        hs = h / 2**14
        Vl = np.zeros((2 * na, 2 * na))
        Vl[:na, :na], Vl[:na, na:], Vl[na:, na:] = -A, Qc, A.T
        Ev = scipy.linalg.expm(Vl * hs)
        Pa, Qd = Ev[na:, na:].T, Ev[na:, na:].T @ Ev[:na, na:]
        for _ in range(14):
            Pa, Qd = Pa @ Pa, Pa @ Qd @ Pa.T + Qd
        P = np.zeros((na, na))
        if src_j.model == "gauss-markov":
            P[n:, n:] = np.diag(np.asarray(src_j.sigma, dtype=float) ** 2 * np.ones(r))
        for k in range(len(times)):
            total[k] += P[:n, :n]
            P = Pa @ P @ Pa.T + 0.5 * (Qd + Qd.T)
    assert rel(fast.noise_total(), total) < 1e-9


def test_per_source_covariances_survive_replace(both):
    """report/cases.py slices an analysis with dataclasses.replace: the slice of a history
    at rest keeps its per-source covariances and a consistent total."""
    fast, slow = both
    idx = np.array([0, 5, 288])
    cut = dataclasses.replace(fast, time_s=fast.time_s[idx], S=fast.S[idx], P_noise=fast.P_noise[idx],
                              H=fast.H[idx])
    assert rel(cut.noise_total(), slow.P_noise[idx].sum(axis=1)) < 1e-10
    assert rel(cut.covariance(), slow.covariance()[idx]) < 1e-10


@pytest.mark.parametrize("kind", ["uneven", "few"])
def test_other_histories_take_the_general_loop(case, kind):
    path, sensor, baro, times = case
    t = np.append(times[:200], times[200] + 7.0) if kind == "uneven" else times[:20]
    a = prop.analyse(path, sensor, times_s=t, baro=baro)
    assert "rest_history" not in a.info and not isinstance(a, prop.RestAnalysis)


def test_csv_text_is_pandas_text():
    """The propagate command's CSV writer (covana.io.csv_text) writes what pandas writes,
    NaN as an empty field, infinities, signed zero and subnormals included."""
    rng = np.random.default_rng(3)
    df = pd.DataFrame(rng.lognormal(size=(50, 4)) * 1e3, columns=["time_s", "pos_n_m", "nan", "cep50_m"])
    df.iloc[3, 1], df.iloc[4, 2], df.iloc[5, 3], df.iloc[6, 0] = np.nan, np.inf, -np.inf, -0.0
    df.iloc[7, 1], df.iloc[8, 2] = 5e-324, 1e300
    df.iloc[9, :] = np.nan
    for fmt in (None, "%.17g", "%.6g"):
        assert csv_text(df, fmt) == df.to_csv(index=False, float_format=fmt)
    mixed = df.assign(name="a,b")  # not all floats: pandas itself
    assert csv_text(mixed, "%.17g") == mixed.to_csv(index=False, float_format="%.17g")


@pytest.mark.slow
def test_thirty_days_every_minute_equals_the_general_loop():
    """The case of issue 17 itself (43201 outputs, 259200 steps; the general loop takes
    ~20 s of CPU).  1e-8 relative: round-off grows through the undamped Schuler and Earth-rate
    modes over 30 days, and two exact compositions of the same model part by 3.6e-9 on the
    noise covariance (1.8e-9 on the sigmas), where the independent Van Loan recursion of
    test_equals_an_independent_recursion parts from either by 3e-8."""
    path = scenario("stationary").with_duration(30 * 86400.0)
    baro = BaroLoop.at_path_start(path, 100.0)
    times = np.arange(0.0, path.duration_s + 1e-9, 60.0)
    sensor = load_sensor("nav-rlg")
    fast = prop.analyse(path, sensor, times_s=times, baro=baro)
    keep = prop.REST_HISTORY_MIN_OUTPUTS
    prop.REST_HISTORY_MIN_OUTPUTS = 10**12
    try:
        slow = prop.analyse(path, sensor, times_s=times, baro=baro)
    finally:
        prop.REST_HISTORY_MIN_OUTPUTS = keep
    assert "rest_history" in fast.info
    assert rel(fast.S, slow.S) < 1e-10
    assert rel(fast.noise_total(), slow.P_noise.sum(axis=1)) < 1e-8
    a, b = fast.sigma(), slow.sigma()
    for col in b.columns:
        assert rel(a[col].to_numpy(), b[col].to_numpy()) < 1e-8, col
