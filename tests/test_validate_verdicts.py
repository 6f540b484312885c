"""`covana validate`'s verdicts name the test a check fails, in the right direction (issue 17 item 4).

Synthetic statistics: errors built here with a known sample sigma and mean (a seeded
normal sample standardised exactly, then scaled and shifted) against a predicted
covariance of exactly 1 per quantity, so each check's outcome is known before the
validator reads it:

* a sample sigma 1.6 x the prediction: the runs spread *more*, the covariance is
  optimistic (the verdict used to say "less ... pessimistic": it tested the ratio
  against its own interval's high end, which it never exceeds);
* 0.6 x: the runs spread *less*, pessimistic;
* a mean of 0.5 sigma at N = 200 runs, its bound z sigma / sqrt(N) = 0.233: the
  mean test fails alone; the verdict names the mean and no spread, and the table
  and the JSON records carry the sample mean, its bound and the test's result;
* the fractions inside 1/2/3 sigma against the binomial interval, counted here with
  math.comb;
* the pointer to ``covana linearity`` for a vertical channel that spreads more, is
  biased or has tails (the nonlinear tilt term's signature), never for one that
  spreads less or for a horizontal one.

Then one small seeded campaign (ballistic, 25 runs at 20 Hz, as test_truth_validate_exit)
judged through the command line against the covariance scaled by 0.5 and by 2, and the
aided case's note on the model step that makes validate's predicted sigma differ from
budget's total.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from covana.app import terminal as tm
from covana.app.analysis_commands import _validate_records
from covana.lincov.propagate import QUANTITIES, Analysis
from covana.montecarlo.campaign import DEFAULT_CONFIDENCE, MonteCarloResult, compare, nees
from covana.sensors.catalogue import SensorModel
from covana.sensors.sources import SourceSet

N = 200
Z = 3.2905267314918945  # the normal's 0.9995 quantile (two-sided 99.9 %), from tables


def _analysis(T=1):
    """An Analysis whose predicted output covariance is the identity (every sigma 1)."""
    src = SourceSet(SensorModel(name="none"), include_zero=False)
    Y = np.broadcast_to(np.eye(12), (T, 12, 12)).copy()
    return Analysis(time_s=np.arange(1.0, T + 1.0) * 300.0, sources=src, S=np.zeros((T, 12, 0)),
                    P_noise=Y[:, None].copy(), H=np.broadcast_to(np.eye(12), (T, 12, 12)).copy(),
                    states=tuple(f"x{i}" for i in range(12)), reference=None)


def _standard(rng, n=N):
    """A normal sample with sample mean exactly 0 and sample sigma (ddof 1) exactly 1."""
    x = rng.standard_normal(n)
    x -= x.mean()
    return x / x.std(ddof=1)


def _result(seed=0, scale=None, shift=None, sample=None):
    """Errors at one time (300 s): every quantity a standard sample, except those in
    ``scale`` (sigma times k), ``shift`` (mean plus m) and ``sample`` (given as is)."""
    rng = np.random.default_rng(seed)
    e = {}
    for q in QUANTITIES:
        x = _standard(rng)
        x = x * (scale or {}).get(q, 1.0) + (shift or {}).get(q, 0.0)
        e[q] = (sample or {}).get(q, x)[None, :]
    return MonteCarloResult(time_s=np.array([300.0]), errors=e, seed=seed, campaign=None)


def _judge(res):
    a = _analysis()
    table, ne = compare(res, a), nees(res, a)
    return table, ne, tm.validate_verdict(table, ne)


def test_standard_samples_are_consistent():
    table, _, verdict = _judge(_result())
    assert table.consistent.all() and table.fractions_consistent.all()
    assert verdict.startswith("12 of 12 checks consistent") and "covariance matches" in verdict


def test_a_wider_spread_reads_more_and_optimistic():
    table, _, verdict = _judge(_result(scale={"pos_n_m": 1.6}))
    row = table.set_index("quantity").loc["pos_n_m"]
    assert row.ratio == pytest.approx(1.6, rel=1e-12) and row.ratio_ci_low > 1.0
    assert not row.consistent and not row.ratio_consistent and row.mean_consistent
    # the fractions inside 1/2/3 sigma fall with it (named too: they are off a normal of the predicted sigma)
    assert "inconsistent: pos_n_m at 300 s (sigma ratio of pos_n_m at 300 s: the runs spread more than predicted" \
        in verdict
    assert "up to 1.600: the covariance is optimistic" in verdict
    assert "less" not in verdict and "pessimistic" not in verdict
    assert "linearity" not in verdict  # a horizontal channel


def test_a_narrower_spread_reads_less_and_pessimistic():
    table, _, verdict = _judge(_result(scale={"pos_n_m": 0.6}))
    row = table.set_index("quantity").loc["pos_n_m"]
    assert row.ratio_ci_high < 1.0 and not row.consistent
    assert "sigma ratio of pos_n_m at 300 s: the runs spread less than predicted (down to 0.6000: the covariance is " \
        "pessimistic)" in verdict
    assert "more" not in verdict and "optimistic" not in verdict
    assert "linearity" not in verdict


@pytest.mark.parametrize("q", ["pos_d_m", "vel_d_mps"])
def test_the_linearity_pointer_for_a_vertical_channel_that_spreads_more(q):
    _, _, more = _judge(_result(scale={q: 1.6}))
    assert "vertical channel beyond the linear model: see `covana linearity`" in more
    _, _, less = _judge(_result(scale={q: 0.6}))  # spreading less is not the tilt term's signature
    assert "linearity" not in less and "pessimistic" in less


def test_a_mean_failure_names_the_mean_and_shows_it():
    table, ne, verdict = _judge(_result(shift={"pos_e_m": 0.5}))
    row = table.set_index("quantity").loc["pos_e_m"]
    bound = Z / math.sqrt(N)  # z sigma / sqrt(N), sigma = 1
    assert row.sample_mean == pytest.approx(0.5, rel=1e-12)
    assert row.mean_bound == pytest.approx(bound, rel=1e-9)
    assert row.ratio == pytest.approx(1.0, rel=1e-12) and row.ratio_consistent
    assert not row.mean_consistent and not row.consistent
    assert f"inconsistent: pos_e_m at 300 s (mean: |sample mean| up to {tm.format_value(0.5 / bound)} times its " \
           "bound)" in verdict
    assert "spread" not in verdict
    # the table: the sample mean and its bound, and the test the check fails
    text = tm.validate_text(table, ne, width=400)
    assert "sample" in text and "mean" in text and "bound" in text
    line = next(s for s in text.splitlines() if s.startswith("pos_e_m"))
    assert tm.format_value(0.5) in line and tm.format_value(bound) in line and "NO: mean" in line
    # the JSON records of validate
    recs = _validate_records(table, ne, ["quantity", "time_s", "predicted_sigma", "sample_sigma", "ratio",
                                         "ratio_ci_low", "ratio_ci_high", "consistent"])
    rec = next(r for r in json.loads(json.dumps(recs)) if r["quantity"] == "pos_e_m")
    assert rec["sample_mean"] == pytest.approx(0.5, rel=1e-12)
    assert rec["mean_bound"] == pytest.approx(bound, rel=1e-9)
    assert rec["mean_consistent"] is False and rec["ratio_consistent"] is True and rec["consistent"] is False


def test_a_biased_vertical_channel_points_at_linearity():
    _, _, verdict = _judge(_result(shift={"vel_d_mps": 0.5}))
    assert "mean: |sample mean|" in verdict and "see `covana linearity`" in verdict


def test_two_tests_failing_name_their_checks():
    _, _, verdict = _judge(_result(scale={"vel_n_mps": 1.6}, shift={"pos_e_m": 0.5}))
    assert "sigma ratio of vel_n_mps at 300 s: the runs spread more than predicted" in verdict
    assert "mean of pos_e_m at 300 s: |sample mean|" in verdict


def _binom_cdf(c, n, p):
    return sum(math.comb(n, j) * p**j * (1 - p) ** (n - j) for j in range(c + 1))


def test_the_fractions_test_is_the_binomial_interval():
    """n = 100 runs with c of them outside 3 sigma (at +-3.5), the rest at +-0.5: the
    3-sigma fraction passes while P(inside <= 100 - c) >= alpha / 2, counted here."""
    n, alpha = 100, 1 - DEFAULT_CONFIDENCE
    p3 = math.erf(3 / math.sqrt(2))
    first_fail = next(c for c in range(n) if _binom_cdf(n - c, n, p3) < alpha / 2)
    assert first_fail == 4  # 0.27 expected outside; 4 has a probability of about 1.6e-4
    for c in (first_fail - 1, first_fail):
        x = np.where(np.arange(n) < c, 3.5, 0.5) * np.where(np.arange(n) % 2, 1, -1)
        res = _result(sample={"pos_n_m": x})
        res.errors = {q: v[:, :n] for q, v in res.errors.items()}
        row = compare(res, _analysis()).set_index("quantity").loc["pos_n_m"]
        assert row.within_3sigma == pytest.approx(1 - c / n)
        assert bool(row.within_3sigma_consistent) is (c < first_fail)


def test_heavy_tails_are_flagged_beside_the_verdict():
    """A Laplace error of the right sigma (1 - e^-sqrt(2) = 75.7 % inside 1 sigma, against a
    normal's 68.3 %): the fractions test fails, the ratio and mean tests pass, the verdict
    (and the exit status) stays consistent, the table stars the fraction."""
    rng = np.random.default_rng(5)
    x = rng.laplace(size=2000)
    x = (x - x.mean()) / x.std(ddof=1)
    res = _result(sample={"pos_n_m": x})
    res.errors = {q: (v if q == "pos_n_m" else np.resize(v, (1, 2000))) for q, v in res.errors.items()}
    table = compare(res, _analysis())
    row = table.set_index("quantity").loc["pos_n_m"]
    assert row.ratio_consistent and row.mean_consistent and row.consistent
    assert not row.within_1sigma_consistent and not row.fractions_consistent
    text = tm.validate_text(table, nees(res, _analysis()), width=400)
    line = next(s for s in text.splitlines() if s.startswith("pos_n_m"))
    assert "*" in line and "outside the fraction's binomial interval" in text


# -- the integrated case: a seeded campaign through the command line -------------------------
ARGS = ["validate", "ballistic", "--imu", "dtg-t100", "--runs", "25", "--seed", "1", "--rate-hz", "20",
        "--workers", "1"]


@pytest.fixture(scope="module")
def one_campaign():
    import covana.montecarlo.campaign as campaign

    real, memo = campaign.run_campaign, {}

    def cached(c, n_runs, **kw):
        key = (c, n_runs, kw.get("seed"))
        if key not in memo:
            memo[key] = real(c, n_runs, **kw)
        return memo[key]

    return cached


@pytest.mark.parametrize("k, reads, not_reads", [(0.5, "spread more than predicted", "spread less"),
                                                 (2.0, "spread less than predicted", "spread more")])
def test_a_scaled_covariance_reads_in_its_direction(monkeypatch, capsys, one_campaign, k, reads, not_reads):
    """The covariance halved: the runs spread twice the prediction (optimistic); doubled:
    half (pessimistic); at 25 runs the ratio intervals (about 0.67..1.8 of s / sigma)
    exclude 1 either way (test_truth_validate_exit.py)."""
    import covana.lincov.propagate as propagate
    import covana.montecarlo.campaign as campaign
    from covana.app.cli import main

    monkeypatch.setattr(campaign, "run_campaign", one_campaign)
    real = propagate.analyse

    def analyse(*a, **kw):
        an = real(*a, **kw)
        return dataclasses.replace(an, S=an.S * k, P_noise=an.P_noise * k**2)

    monkeypatch.setattr(propagate, "analyse", analyse)
    assert main(ARGS) == 1
    out = capsys.readouterr().out
    verdict = " ".join(out.rstrip().split("\n\n")[-1].split())  # the last paragraph, unwrapped
    assert reads in verdict and not_reads not in verdict
    assert ("optimistic" if k < 1 else "pessimistic") in verdict
    assert main(ARGS + ["--format", "json"]) == 1
    recs = json.loads(capsys.readouterr().out)
    assert all({"sample_mean", "mean_bound", "mean_consistent", "ratio_consistent"} <= set(r) for r in recs)
    assert all(abs(r["sample_mean"]) <= r["mean_bound"] or not r["mean_consistent"] for r in recs)


# -- validate --aiding's predicted sigma against budget's total -------------------------------
class _A:
    def __init__(self, dt_s):
        self.info = {"dt_s": dt_s, "baro": None}


def test_the_aided_step_note(capsys):
    """On a moving path with GNSS at 1 Hz the Monte Carlo's filter steps 1 s, budget 0.1 s by
    default: one note line says so and how budget gives validate's numbers; at rest with a
    10 Hz ZUPT both take 0.1 s: no note."""
    from covana.aided.aiding import load_aiding
    from covana.app.analysis_commands import _aided_step_note
    from covana.nav.trajectory import load_path
    from covana.sensors.catalogue import load_sensor
    from pathlib import Path

    ex = Path(__file__).resolve().parents[1] / "examples"
    sensor = load_sensor("tactical-mems")
    _aided_step_note(load_path("flight"), sensor, load_aiding(ex / "aiding-gnss-outage.toml"), _A(1.0))
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("covana: note: predicted sigma:")
    assert "filter's 1 s step" in err and "0.1 s model step by default" in err and "--dt-s 1 " in err
    _aided_step_note(load_path("stationary").with_duration(600.0), sensor,
                     load_aiding(ex / "aiding-zupt-alignment.toml"), _A(0.1))
    assert capsys.readouterr().err == ""


GNSS_1HZ = """name = "gnss-1hz"
[[measurement]]
type = "gnss_position"
sigma = ["2 m", "2 m", "4 m"]
rate = "1 Hz"
outages = [[30, 50]]
[filter]
estimate = ["gyro.bias", "accel.bias"]
"""


def test_validate_aiding_predicts_budgets_total_at_the_filter_step(tmp_path, capsys):
    """The same numbers: validate --aiding's predicted sigma is budget --aiding --dt-s 1's
    total (the CSV's 6 significant digits: 1e-5 relative), and the note says so."""
    import pandas as pd

    from covana.app.cli import main

    aiding = tmp_path / "gnss.toml"
    aiding.write_text(GNSS_1HZ)
    case = ["ballistic", "--imu", "tactical-mems", "--times", "30,50,60", "--aiding", str(aiding)]
    assert main(["validate", *case, "--runs", "2", "--rate-hz", "20", "--workers", "1", "--format", "json"]) in (0, 1)
    cap = capsys.readouterr()
    assert "budget --dt-s 1 gives these numbers" in cap.err
    recs = pd.DataFrame(json.loads(cap.out)).set_index(["quantity", "time_s"])
    assert main(["budget", *case, "--dt-s", "1", "--format", "csv"]) == 0
    from io import StringIO

    b = pd.read_csv(StringIO(capsys.readouterr().out))
    total = b[b.source == "total"].set_index(["quantity", "time_s"]).sigma
    both = recs.predicted_sigma.index.intersection(total.index)
    assert len(both) >= 36
    np.testing.assert_allclose(recs.predicted_sigma[both].to_numpy(), total[both].to_numpy(), rtol=1e-5)
