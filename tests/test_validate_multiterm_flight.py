"""Monte Carlo consistency of the 600 s ``flight`` with multi-term tactical-grade sensors (issue 10).

The sensors carry every stochastic term of a datasheet at once (gyro ARW, bias instability,
rate random walk; accelerometer VRW, bias instability, acceleration random walk) on top of the
random constants (turn-on biases, scale factors, misalignments, g-sensitivity):

* ``tactical-mems``: the catalogue entry as shipped (ILLUSTRATIVE round numbers).  Its 5 deg/h
  turn-on gyro bias dominates every horizontal and tilt quantity (83-92 % of the variance at
  600 s); the 1 deg/h bias instability is only ~6 % of it, too little for any campaign of a
  few hundred runs to see it (a sigma 3 % off).
* :data:`CALIBRATED`: the same sensor with its turn-on gyro bias reduced to a 0.5 deg/h
  residual (what remains after a field bias calibration, e.g. a zero-rate update before
  take-off; every other number is the catalogue's).  The in-run terms then matter: the gyro
  bias instability is 68-76 % of the phi_E variance at 120-600 s, ~50 % of phi_N's at
  300-600 s and 49-60 % of the north position and velocity variance at 600 s (the 10 deg/h/g
  g-sensitivity keeps phi_D and heading, the baro loop the vertical channel before 600 s), so
  a prediction without it is refused by the Monte Carlo.  This is the check of the
  multi-term model that can fail.

Linearity (``covana linearity flight --imu X --times 120,300,600``, default baro loop
tau = 100 s, threshold 0.3): both sensors pass over the whole 600 s flight, no reduced
variant or shorter time is needed.  Largest |mean| / sigma of the second-order tilt term:
0.063 for tactical-mems (pos_d at 600 s; vel_d 0.057), 0.018 for CALIBRATED (pos_d at
600 s), i.e. the neglected mean shifts the RMS by 0.2 % and 0.02 %.  The level tilts (1 sigma)
stay below 0.6 deg (2075 arcsec for tactical-mems at 600 s, 720 arcsec for CALIBRATED;
heading 1.9 and 1.7 deg, which does not enter the vertical term 1/2 g (P_NN + P_EE)), far
from the 1.5-4 deg at which the full Table 1 flight goes nonlinear in the vertical channel
(tests/test_montecarlo.py).

Campaigns: the nonlinear navigator at 25 Hz (its closure error there is < 1 cm and < 0.01 arcsec,
tests/test_montecarlo.py), every noise term sampled exactly at the IMU rate, seeded
(``run_campaign(..., seed=...)`` splits the seed into per-chunk numpy Generators), judged by
:func:`covana.montecarlo.consistency.compare` (sample sigma against the predicted one with
its chi-square interval, sample mean against zero) and :func:`~covana.montecarlo.consistency.nees`
at the module's 99.9 % per check; nothing here widens those intervals.

Measured (seed 20261216, 2-core machine shared with other jobs, workers=1; the two slow
campaigns draw the same standard normals, so their ratios move together):

* slow, 200 runs to 600 s, ~22 s per campaign: every quantity and NEES block consistent at
  120, 300, 600 s.  Sample / predicted sigma 0.889-0.986 for tactical-mems (NEES 2.61-2.86),
  0.887-0.989 for CALIBRATED (NEES 2.52-2.80), bounds [2.46, 3.60].  CALIBRATED against the
  prediction without its bias instability: ratios 1.27-1.83 (interval low ends 1.09-1.57)
  where the term is >= 50 % of the variance, 0.98-0.99 for heading; attitude NEES 4.7-6.4.
* lean default, 50 runs to 300 s, ~5 s: ratios 0.859-1.088 with the full prediction; 1.61-1.76
  (low ends 1.20-1.31) for phi_E / pitch without the bias instability; attitude NEES 6.5 at
  300 s (bound 4.27).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from covana.app.cli import main
from covana.lincov.linearity import check_linearity
from covana.lincov.propagate import analyse
from covana.montecarlo.campaign import Campaign, run_campaign
from covana.montecarlo.consistency import compare, nees
from covana.nav.trajectory import load_path
from covana.sensors import load_sensor, sensor_from_dict

RATE_HZ = 25.0
FLIGHT_TIMES = (120.0, 300.0, 600.0)
SEED = 20261216
N_SLOW = 200
#: Lean campaign: enough runs for a sigma ratio interval of about [0.76, 1.38] (99.9 %),
#: to 300 s only (the navigator integrates to the last output time).
N_LEAN, LEAN_TIMES = 50, (120.0, 300.0)
LEVEL_TILT = ("phi_n_arcsec", "phi_e_arcsec", "roll_arcsec", "pitch_arcsec")

#: tactical-mems with its turn-on gyro bias calibrated down to a 0.5 deg/h residual (see the
#: module docstring); every stochastic term and every other constant is the catalogue's.
CALIBRATED = {"name": "tactical-mems-calibrated", "base": "tactical-mems", "gyro": {"bias": "0.5 deg/h"}}
CALIBRATED_TOML = 'name = "tactical-mems-calibrated"\nbase = "tactical-mems"\n\n[gyro]\nbias = "0.5 deg/h"\n'

_CASES: dict = {}


def _sensor(name):
    return sensor_from_dict(CALIBRATED) if name == "calibrated" else load_sensor(name)


def _without(sensor, section, term):
    """The same sensor with one stochastic term removed (for the prediction only)."""
    empty = () if term == "gauss_markov" else None
    part = dataclasses.replace(getattr(sensor, section), **{term: empty})
    return sensor.replace(**{section: part})


def case(name, n_runs, times):
    """(sensor, result, analysis) of a seeded flight campaign, run once per session."""
    key = (name, n_runs, times)
    if key not in _CASES:
        m = _sensor(name)
        r = run_campaign(Campaign("flight", m, times, rate_hz=RATE_HZ), n_runs, seed=SEED, workers=1)
        _CASES[key] = (m, r, analyse(load_path("flight"), m, times_s=times))
    return _CASES[key]


def describe(table):
    cols = ["quantity", "time_s", "predicted_sigma", "ratio", "ratio_ci_low", "ratio_ci_high", "sample_mean",
            "mean_ci_low", "mean_ci_high", "consistent"]
    return "\n" + table[cols].to_string(index=False)


def _rows(table, quantities, time_s):
    return table[table.quantity.isin(quantities) & np.isclose(table.time_s, time_s)]


# -- the linear model holds over the flight (the premise of the campaigns) ------------------
def test_calibrated_is_the_catalogue_sensor_but_its_turn_on_gyro_bias():
    """CALIBRATED keeps every term of tactical-mems (the multi-term sensor) but the gyro bias."""
    cat, cal = load_sensor("tactical-mems"), _sensor("calibrated")
    assert cal.replace(name=cat.name, description=cat.description,
                       gyro=dataclasses.replace(cal.gyro, bias=cat.gyro.bias)) == cat
    np.testing.assert_allclose(cal.gyro.bias, np.radians(0.5) / 3600, rtol=1e-12)
    for sec, terms in (("gyro", ("arw", "bias_instability", "rrw")), ("accel", ("vrw", "bias_instability", "acc_rw"))):
        for t in terms:
            assert getattr(getattr(cal, sec), t) is not None, f"{sec}.{t}"


@pytest.mark.parametrize("imu,worst_max", [("tactical-mems", 0.1), ("calibrated", 0.05)])
def test_linearity_holds_over_the_flight(imu, worst_max, tmp_path, capsys):
    """``covana linearity`` accepts both sensors over the 600 s flight (exit 0), and the API's
    largest |mean| / sigma is well below the 0.3 threshold (measured 0.063 and 0.018: the bound
    leaves room for round-off, not for a doubling)."""
    arg = imu
    if imu == "calibrated":
        arg = str(tmp_path / "tactical-mems-calibrated.toml")
        (tmp_path / "tactical-mems-calibrated.toml").write_text(CALIBRATED_TOML)
    assert main(["linearity", "flight", "--imu", arg, "--times", "120,300,600"]) == 0
    assert capsys.readouterr().out.startswith("linear model adequate")
    c = check_linearity(load_path("flight"), _sensor(imu), times_s=FLIGHT_TIMES)
    worst = float(np.nanmax(c.ratio.drop(columns="time_s").to_numpy()))
    assert c.passed and worst < worst_max, c.ratio.to_string()


# -- lean default campaign: few runs, a check that can fail ----------------------------------
def _dropped(m, times, section="gyro", term="bias_instability"):
    """The prediction without one term, and that term's share of each predicted variance:
    share = 1 - (sigma without / sigma with)^2, by quantity and time (a pandas.DataFrame)."""
    full = analyse(load_path("flight"), m, times_s=times).sigma()
    a_less = analyse(load_path("flight"), _without(m, section, term), times_s=times)
    less = a_less.sigma()
    share = 1.0 - (less / full) ** 2
    share["time_s"] = full.time_s
    return a_less, share.melt(id_vars="time_s", var_name="quantity", value_name="share")


def _with_share(table, share):
    return table.merge(share, on=["quantity", "time_s"], how="left")


def test_lean_flight_campaign_sees_the_bias_instability():
    """50 seeded runs of CALIBRATED to 300 s: every quantity consistent with the full
    multi-term prediction.  The prediction without the gyro bias instability is refused
    where the term is at least 65 % of the predicted variance (phi_E and pitch at 120 and
    300 s: shares 0.68 and 0.76, so the sample sigma is 1.8-2x that prediction and the
    ratio interval's lower end ~1.2-1.3 for a sample sigma equal to the full prediction's;
    it would pass only for a sample sigma below ~0.75 of the truth, a 2.5-sigma fluke at 50
    runs), and its attitude NEES at 300 s is out of bounds (measured 6.5, bound 4.27)."""
    m, r, a = case("calibrated", N_LEAN, LEAN_TIMES)
    table = compare(r, a)
    assert len(table) == 24  # 12 quantities at 2 times, nothing skipped
    assert table.consistent.all(), describe(table[~table.consistent])
    a_less, share = _dropped(m, LEAN_TIMES)
    less = _with_share(compare(r, a_less), share)
    big = less[less.share >= 0.65]
    assert set(big.quantity) == {"phi_e_arcsec", "pitch_arcsec"} and len(big) == 4, describe(less)
    assert (big.ratio_ci_low > 1.0).all(), describe(big)
    ne = nees(r, a_less)
    att = ne[(ne.block == "attitude") & (ne.time_s == 300.0)]
    assert len(att) == 1 and (att.nees > att.high).all(), ne.to_string()


# -- slow: 200 runs over the whole flight ---------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("imu", ["tactical-mems", "calibrated"])
def test_flight_campaign_consistent_with_multi_term_sensor(imu):
    """200 seeded runs of the 600 s flight: every quantity (position, velocity, phi, Euler
    angles) and every NEES block (position, velocity, attitude) consistent at 120, 300, 600 s."""
    _, r, a = case(imu, N_SLOW, FLIGHT_TIMES)
    table, ne = compare(r, a), nees(r, a)
    assert len(table) == 36, describe(table)
    assert table.consistent.all(), describe(table[~table.consistent])
    assert len(ne) == 9 and ne.consistent.all(), ne.to_string()


@pytest.mark.slow
def test_flight_campaign_refuses_a_prediction_without_the_bias_instability():
    """The same 200 runs of CALIBRATED against a prediction without the gyro bias instability.
    Refused wherever the term is at least half the predicted variance (11 quantity-times: the
    level tilt phi_N / roll at 300 and 600 s, phi_E / pitch at every time, vel_N at 600 s; a
    sigma ratio >= 1.41 against an interval half-width of ~15 %); still consistent where it
    is under 5 % (heading, phi_D, and the baro-held vertical channel before 600 s), so the
    refusal is the term's and not a broken campaign; the attitude NEES is out of bounds at
    every time (measured 4.7-6.4, bound 3.60).  The full prediction passes (the test above)."""
    m, r, _ = case("calibrated", N_SLOW, FLIGHT_TIMES)
    a_less, share = _dropped(m, FLIGHT_TIMES)
    table = _with_share(compare(r, a_less), share)
    big = table[table.share >= 0.5]
    assert len(big) == 11, describe(table)
    assert (big.ratio_ci_low > 1.0).all(), describe(big)
    small = table[table.share < 0.05]
    assert len(small) >= 10 and small.consistent.all(), describe(small)
    ne = nees(r, a_less)
    att = ne[ne.block == "attitude"]
    assert len(att) == 3 and (att.nees > att.high).all(), ne.to_string()
