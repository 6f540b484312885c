"""Several stochastic terms per sensor type (issue 10): file keys, sources, budget, engine, MC.

Independent truths used here:

* closed forms at rest over a short time (t << the Schuler period 84 min and 1/Earth rate):
  white gyro noise (ARW N) gives a tilt growing as N sqrt(t), rate random walk (K) as
  K t^1.5 / sqrt(3); the Schuler coupling lowers the level tilt by a relative ~(omega_s t)^2 / 6
  (omega_s = 1.24e-3 rad/s: 0.09 % at t = 60 s; Earth rate on the vertical axis far less),
  so the tolerance is 0.3 %: a wrong unit factor (sqrt(3), 60, 2 pi) fails by far;
* re-propagation: each budget row equals the sigma of a fresh analysis of a sensor holding
  that one term alone (built field by field here); the bias-instability row equals the
  root-sum-square of the separate analyses of its Gauss-Markov terms, each given as a plain
  ``gauss_markov`` term from :func:`covana.sensors.allan.flicker_terms` (same linear algebra:
  round-off, 1e-9 relative);
* the total row equals the analysis' own sigma;
* a campaign of seeded Monte Carlo runs of a multi-term sensor against the covariance.

:data:`PINNED` is a regression guard, not a truth: the flight sigmas of four catalogue sensors
computed with the code BEFORE the new terms were added (one run of covana at commit 0ecc33a,
``analyse(scenario("flight"), load_sensor(name), times_s=[150, 600]).sigma()``, on another
machine); the new terms must leave every existing sensor's numbers as they were, to 1e-12
relative (:data:`PINNED_RTOL`): not bit for bit, since the last bits depend on the numpy, BLAS
and CPU of the machine (7.8e-16 relative seen on a fresh one).
"""

import dataclasses

import numpy as np
import pytest

from covana.errors import CovanaTypeError, CovanaValueError
from covana.lincov.budget import BUDGET_QUANTITIES, budget, budget_table
from covana.lincov.propagate import analyse
from covana.nav.trajectory import scenario
from covana.sensors import (
    AccelModel,
    GyroModel,
    SensorModel,
    SourceSet,
    load_sensor,
    sensor_from_dict,
)
from covana.sensors.allan import flicker_terms
from covana.sensors.model import NoiseModel

DEG_H = np.pi / 180 / 3600          # rad/s per deg/h
ARW_UNIT = np.pi / 180 / 60         # rad/sqrt(s) per deg/sqrt(h)
UG = 9.80665e-6
ARCSEC = np.pi / 180 / 3600
RTOL = 1e-9

PINNED = {
    'dtg-t100': [[150.0, 669.3958891880947, 673.1818733230647, 12.279068032139609, 13.083180666064978, 13.085398316589211, 0.33118101089666857, 3713.3358366889347, 3731.3417665667976, 3805.0057531660154, 3713.3358366889347, 3731.3417665667976, 3805.0057531660154, 949.3496147535272, 790.3812676147315], [600.0, 37455.381590613375, 37539.38194425993, 109.58295247529058, 165.29533550504715, 165.96807695422737, 3.699807523721467, 9783.013269511854, 9782.069516728365, 15079.595036268925, 9782.069516728365, 9783.013269511854, 15079.595036268925, 53029.3391138857, 44149.65272452762]],
    'fog-910': [[150.0, 402.06519040630934, 403.4010092628352, 10.17849031612302, 7.848368975483617, 7.84125890309979, 0.30588647342662967, 2226.0339419179218, 2237.0528085000174, 2239.7116266567004, 2226.0339419179218, 2237.0528085000174, 2239.7116266567004, 569.551395056439, 474.18177128939806], [600.0, 22497.58649293721, 22554.862893337206, 65.97651282590535, 99.49053651432929, 99.96463226925252, 2.2278752727165902, 5902.128715937178, 5899.769390614276, 8894.482867880386, 5899.769390614276, 5902.128715937178, 8894.482867880386, 31856.918214799596, 26522.58864548066]],
    'nav-rlg': [[150.0, 6.231853533890089, 6.259892429492799, 1.369423493844382, 0.08039296969523536, 0.08092451311858997, 0.04482307523582957, 1.5413303800202196, 1.5424146822601772, 1.544911753349551, 1.5413303800202196, 1.5424146822601772, 1.544911753349551, 8.833020530751622, 7.353947762159015], [600.0, 78.23694738241714, 77.6153038018982, 0.3098359706198099, 0.24057709743810318, 0.23853766489154307, 0.008313983641773683, 7.7069648235978585, 7.817877031217763, 6.729175272208672, 7.817877031217765, 7.706964823597857, 6.729175272208672, 110.20506031929779, 91.75074553107018]],
    'tactical-mems': [[150.0, 183.43904906262867, 208.1201452005262, 27.438642563882688, 3.1062578591301664, 3.503161783956094, 0.9093869686689637, 814.0566270021388, 753.7246166923095, 1657.5829434566592, 814.0566270021388, 753.7246166923095, 1657.5829434566592, 277.42364635929937, 230.3729656444413], [600.0, 7716.590941829359, 8003.301707174532, 23.284827285212096, 33.61700206769936, 34.59755657782459, 0.7750367955543597, 2010.6112960664998, 1975.041015338469, 6667.83468450465, 1975.041015338469, 2010.6112960664998, 6667.83468450465, 11117.49135280013, 9253.781259331761]],
}
#: the new terms kept the numbers; the pinned ones came from another machine, whose numpy, BLAS
#: and CPU round the last bits differently (7.8e-16 relative seen), so not bit for bit
PINNED_RTOL = 1e-12
COLUMNS = ['time_s', 'pos_n_m', 'pos_e_m', 'pos_d_m', 'vel_n_mps', 'vel_e_mps', 'vel_d_mps', 'phi_n_arcsec', 'phi_e_arcsec', 'phi_d_arcsec', 'roll_arcsec', 'pitch_arcsec', 'heading_arcsec', 'horiz_m', 'cep50_m']


MULTI = {
    "name": "multi",
    "gyro": {
        "arw": "0.15 deg/sqrt(h)",
        "rrw": ["1 deg/h/sqrt(h)", "2 deg/h/sqrt(h)", "0.5 deg/h/sqrt(h)"],
        "bias_instability": {"value": "1 deg/h", "band": ["1 s", "1e4 s"]},
        "gauss_markov": [{"sigma": "2 deg/h", "tau": "30 s"}, {"sigma": "0.5 deg/h", "tau": "1 h"}],
        "bias": "3 deg/h",
    },
    "accel": {
        "vrw": "0.05 m/s/sqrt(h)",
        "acc_rw": "20 ug/sqrt(h)",
        "bias_instability": "50 ug",
        "gauss_markov": {"sigma": "100 ug", "tau": "100 s"},
    },
}


#: The catalogue's tactical-mems before it was re-expressed with datasheet terms (issue 10
#: item 5): its ARW and VRW were the white random_drift / random_bias, and it had no bias
#: instability or random walk.
OLD_TACTICAL_MEMS = {
    "base": "tactical-mems",
    "gyro": {"arw": "none", "bias_instability": "none", "rrw": "none",
             "random_drift": {"sigma": "0.15 deg/sqrt(h)", "model": "white"}},
    "accel": {"vrw": "none", "bias_instability": "none", "acc_rw": "none",
              "random_bias": {"sigma": "60 ug/sqrt(Hz)", "model": "white"}},
}

#: The catalogue's nav-rlg before it was re-expressed the same way (issue 10 item 5).
OLD_NAV_RLG = {
    "base": "nav-rlg",
    "gyro": {"arw": "none", "bias_instability": "none", "rrw": "none",
             "random_drift": {"sigma": "0.002 deg/sqrt(h)", "model": "white"}},
    "accel": {"vrw": "none", "bias_instability": "none", "acc_rw": "none",
              "random_bias": {"sigma": "10 ug/sqrt(Hz)", "model": "white"}},
}
OLD_CATALOGUE = {"tactical-mems": OLD_TACTICAL_MEMS, "nav-rlg": OLD_NAV_RLG}


@pytest.mark.parametrize("name", sorted(PINNED))
def test_existing_sensors_keep_their_numbers(name):
    sensor = sensor_from_dict(OLD_CATALOGUE[name]) if name in OLD_CATALOGUE else load_sensor(name)
    s = analyse(scenario("flight"), sensor, times_s=[150.0, 600.0]).sigma()
    assert list(s.columns) == COLUMNS
    np.testing.assert_allclose(np.asarray(s, dtype=float), np.array(PINNED[name]), rtol=PINNED_RTOL, atol=0)


def test_keys_units_and_sources():
    m = sensor_from_dict(MULTI)
    assert np.allclose(m.gyro.arw.sigma, 0.15 * ARW_UNIT, rtol=1e-15)
    assert m.gyro.arw.model == "white" and m.gyro.rrw.model == "random-walk"
    assert np.allclose(m.gyro.rrw.sigma, np.array([1, 2, 0.5]) * DEG_H / 60, rtol=1e-15)
    assert np.allclose(m.accel.vrw.sigma, 0.05 / 60, rtol=1e-15)   # m/s/sqrt(h) -> m/s/sqrt(s)
    assert np.allclose(m.accel.acc_rw.sigma, 20 * UG / 60, rtol=1e-15)
    assert np.allclose(m.gyro.bias_instability.value, DEG_H) and m.gyro.bias_instability.band_s == (1.0, 1e4)
    assert [g.tau_s for g in m.gyro.gauss_markov] == [30.0, 3600.0]
    # the same ARW in the other datasheet units
    for text in ("0.0025 deg/s/sqrt(Hz)", f"{0.15 * ARW_UNIT!r} rad/sqrt(s)", "9 deg/h/sqrt(Hz)"):
        got = sensor_from_dict({"gyro": {"arw": text}}).gyro.arw.sigma
        np.testing.assert_allclose(got, 0.15 * ARW_UNIT, rtol=1e-12)
    names = [n.source for n in SourceSet(m).noise]
    n_flicker = len(flicker_terms(1.0))
    assert names == (["gyro.arw", "gyro.rrw"] + ["gyro.bias_instability"] * n_flicker
                     + ["gyro.gauss_markov[0]", "gyro.gauss_markov[1]", "accel.vrw", "accel.acc_rw"]
                     + ["accel.bias_instability"] * n_flicker + ["accel.gauss_markov[0]"])


@pytest.mark.parametrize("key, value, words", [
    ("gyro.arw", "0.1 deg/h", ["gyro.arw", "deg/sqrt(h)"]),
    ("gyro.rrw", "0.1 deg/sqrt(h)", ["gyro.rrw", "deg/h/sqrt(h)"]),
    ("gyro.bias_instability", "0.1 deg/sqrt(h)", ["gyro.bias_instability", "deg/h"]),
    ("accel.vrw", "50 ug", ["accel.vrw", "ug/sqrt(Hz)"]),
    ("accel.acc_rw", "50 ug/sqrt(Hz)", ["accel.acc_rw", "ug/sqrt(h)"]),
    ("accel.bias_instability", "1 deg/h", ["accel.bias_instability", "ug"]),
    ("gyro.arw", "-0.1", ["gyro.arw", "valid range: 0 to"]),
    ("gyro.gauss_markov", [{"sigma": "1 deg/h"}], ["gyro.gauss_markov[0]", "tau"]),
    ("gyro.gauss_markov", [{"sigma": "1 deg/h", "tau": "-1 s"}], ["gyro.gauss_markov[0].tau"]),
    ("accel.gauss_markov", [{"sigma": "1 deg/h", "tau": "1 s"}], ["accel.gauss_markov[0].sigma", "ug"]),
    ("gyro.bias_instability", {"value": "1 deg/h", "band": ["100 s", "1 s"]}, ["gyro.bias_instability.band"]),
    ("gyro.bias_instability", {"value": "1 deg/h", "bnd": ["1 s", "1e4 s"]}, ["gyro.bias_instability", "bnd"]),
])
def test_bad_values_name_key_and_unit(key, value, words):
    section, k = key.split(".")
    with pytest.raises((CovanaValueError, CovanaTypeError)) as exc:
        sensor_from_dict({section: {k: value}})
    for w in words:
        assert w in str(exc.value)


def test_datasheet_form_round_trip(tmp_path):
    m = sensor_from_dict(MULTI)
    d = m.to_dict()
    assert d["gyro"]["arw"] == "0.15 deg/sqrt(h)" and d["accel"]["acc_rw"] == "20 ug/sqrt(h)"
    assert sensor_from_dict(d).isclose(m, rtol=1e-14)
    # a sensor file with several terms, read from disk, gives the same model
    f = tmp_path / "multi.toml"
    f.write_text('''name = "multi"
[gyro]
arw = "0.15 deg/sqrt(h)"
rrw = ["1 deg/h/sqrt(h)", "2 deg/h/sqrt(h)", "0.5 deg/h/sqrt(h)"]
bias_instability = { value = "1 deg/h", band = ["1 s", "1e4 s"] }
gauss_markov = [{ sigma = "2 deg/h", tau = "30 s" }, { sigma = "0.5 deg/h", tau = "1 h" }]
bias = "3 deg/h"
[accel]
vrw = "0.05 m/s/sqrt(h)"
acc_rw = "20 ug/sqrt(h)"
bias_instability = "50 ug"
gauss_markov = [{ sigma = "100 ug", tau = "100 s" }]
''', encoding="utf-8")
    assert load_sensor(f).isclose(m, rtol=1e-14)
    assert load_sensor(f).isclose(sensor_from_dict(load_sensor(f).to_dict()), rtol=1e-14)


def test_isclose_compares_gauss_markov_terms_with_tolerance():
    m = sensor_from_dict(MULTI)
    near = m.with_term("gyro.gauss_markov", [{"sigma": "2.000000000001 deg/h", "tau": "30 s"},
                                             {"sigma": "0.5 deg/h", "tau": "1 h"}])
    assert near != m and near.isclose(m, rtol=1e-9) and not near.isclose(m, rtol=1e-14)
    assert not m.with_term("gyro.gauss_markov", [{"sigma": "2 deg/h", "tau": "30 s"}]).isclose(m)
    assert hash(sensor_from_dict(MULTI)) == hash(m)


def test_with_term_and_scaled():
    m = sensor_from_dict(MULTI)
    m2 = m.with_term("gyro.arw", "0.3 deg/sqrt(h)").with_term("accel.gauss_markov", "none")
    np.testing.assert_allclose(m2.gyro.arw.sigma, 2 * m.gyro.arw.sigma, rtol=1e-14)
    assert m2.accel.gauss_markov == ()
    s = m.scaled(2.0)
    np.testing.assert_allclose(s.gyro.rrw.sigma, 2 * m.gyro.rrw.sigma, rtol=0)
    np.testing.assert_allclose(s.gyro.bias_instability.value, 2 * m.gyro.bias_instability.value, rtol=0)
    assert [g.tau_s for g in s.gyro.gauss_markov] == [g.tau_s for g in m.gyro.gauss_markov]
    np.testing.assert_allclose(s.accel.gauss_markov[0].sigma, 2 * m.accel.gauss_markov[0].sigma, rtol=0)
    assert s.accel.bias_instability.band_s == m.accel.bias_instability.band_s


def _alone(**fields):
    """A sensor holding only the given gyro / accel fields (built from the dataclasses)."""
    g = {k[5:]: v for k, v in fields.items() if k.startswith("gyro_")}
    a = {k[6:]: v for k, v in fields.items() if k.startswith("accel_")}
    return SensorModel("alone", gyro=GyroModel(**g), accel=AccelModel(**a))


def _single_terms(m):
    """(row name, sensor with that term alone) for every stochastic term of ``m``."""
    out = []
    for sec, white, walk in (("gyro", "arw", "rrw"), ("accel", "vrw", "acc_rw")):
        obj = getattr(m, sec)
        out.append((f"{sec}.{white}", _alone(**{f"{sec}_{white}": getattr(obj, white)})))
        out.append((f"{sec}.{walk}", _alone(**{f"{sec}_{walk}": getattr(obj, walk)})))
        out.append((f"{sec}.bias_instability", _alone(**{f"{sec}_bias_instability": obj.bias_instability})))
        for i, g in enumerate(obj.gauss_markov):
            out.append((f"{sec}.gauss_markov[{i}]", _alone(**{f"{sec}_gauss_markov": (g,)})))
    return out


@pytest.fixture(scope="module")
def flight_multi():
    m = sensor_from_dict(MULTI)
    return m, analyse(scenario("flight"), m, times_s=[150.0, 600.0])


def test_budget_rows_equal_separate_propagations(flight_multi):
    m, a = flight_multi
    df = budget(a)
    sig = a.sigma()
    qs = list(BUDGET_QUANTITIES)
    for t_i, t in enumerate([150.0, 600.0]):
        tab = budget_table(df, t)
        # total: the analysis' own sigma
        np.testing.assert_allclose(tab.loc["total", qs].to_numpy(float), sig[qs].to_numpy(float)[t_i], rtol=RTOL)
        for row, alone in _single_terms(m):
            s = analyse(scenario("flight"), alone, times_s=[150.0, 600.0]).sigma()[qs].to_numpy(float)[t_i]
            got = tab.loc[row, qs].to_numpy(float)
            np.testing.assert_allclose(got, s, rtol=RTOL, atol=1e-12 * float(np.max(s)), err_msg=row)
        assert tab.loc["gyro.bias", "heading_arcsec"] > 0  # the turn-on bias keeps its row


def test_bias_instability_row_is_its_gauss_markov_terms(flight_multi):
    """The budget sums the flicker's Gauss-Markov sources into one row: equal to the RSS of
    separate analyses of each term given as a plain gauss_markov term (B scales each sigma)."""
    _, a = flight_multi
    tab = budget_table(budget(a), 600.0)
    B = 1.0 * DEG_H
    var = 0.0
    for s, tau in flicker_terms(B, band_s=(1.0, 1e4)):
        alone = _alone(gyro_gauss_markov=(NoiseModel(np.full(3, s), "gauss-markov", tau),))
        qs = list(BUDGET_QUANTITIES)
        var = var + analyse(scenario("flight"), alone, times_s=[600.0]).sigma()[qs].to_numpy(float)[0] ** 2
    np.testing.assert_allclose(tab.loc["gyro.bias_instability", qs].to_numpy(float), np.sqrt(var), rtol=1e-8)


@pytest.mark.parametrize("term", ["arw", "rrw"])
def test_tilt_at_rest_closed_form(term):
    """Level tilt of a gyro-noise-only sensor at rest: N sqrt(t) (white), K t^1.5/sqrt(3) (RRW)."""
    N = 0.2 * ARW_UNIT if term == "arw" else 5.0 * DEG_H / 60
    sensor = _alone(**{f"gyro_{term}": NoiseModel(np.full(3, N), "white" if term == "arw" else "random-walk")})
    times = [20.0, 60.0]
    s = analyse(scenario("stationary"), sensor, times_s=times, dt_s=1.0).sigma()
    t = np.array(times)
    want = N * np.sqrt(t) if term == "arw" else N * t**1.5 / np.sqrt(3)
    for q in ("phi_n_arcsec", "phi_e_arcsec", "phi_d_arcsec"):
        np.testing.assert_allclose(s[q].to_numpy(float) * ARCSEC, want, rtol=0.003, err_msg=q)


MC_SENSOR = {
    "name": "mc-multi",
    "gyro": {"arw": "0.05 deg/sqrt(h)", "rrw": "3 deg/h/sqrt(h)", "bias_instability": "2 deg/h",
             "gauss_markov": [{"sigma": "2 deg/h", "tau": "20 s"}]},
    "accel": {"vrw": "300 ug/sqrt(Hz)", "acc_rw": "500 ug/sqrt(h)", "bias_instability": "500 ug",
              "gauss_markov": [{"sigma": "500 ug", "tau": "30 s"}]},
}


@pytest.mark.slow
def test_monte_carlo_consistent_with_multi_term_sensor():
    """200 seeded runs at rest (25 Hz, every term sampled exactly, several sources on the same
    channels) against the covariance: every quantity's sample-sigma ratio interval (95 %)
    contains 1.  The gyro terms are small enough (tilt ~800 arcsec at 300 s) for the linear
    model to hold: 10x larger ones make the vertical channel inconsistent (nonlinear), as
    the linearity check warns.  Power: the prediction without the gyro bias instability is
    refused by the same campaign."""
    from covana.montecarlo.campaign import Campaign, run_campaign
    from covana.montecarlo.consistency import compare

    m = sensor_from_dict(MC_SENSOR)
    times = (60.0, 300.0)
    r = run_campaign(Campaign("stationary", m, times, rate_hz=25.0), 200, seed=3, workers=1)
    c = compare(r, analyse(scenario("stationary"), m, times_s=times))
    assert c.consistent.all(), c[~c.consistent].to_string()
    less = m.replace(gyro=dataclasses.replace(m.gyro, bias_instability=None))
    c2 = compare(r, analyse(scenario("stationary"), less, times_s=times))
    att = c2[(c2.quantity == "heading_arcsec") & (c2.time_s == 300.0)]
    assert not att.consistent.all()


def test_tactical_mems_datasheet_terms():
    """The re-expressed catalogue entry: its ARW/VRW equal the old white terms (same density),
    the bias instability and random walks are new rows, and only they raise the sigmas."""
    new = load_sensor("tactical-mems")
    old = sensor_from_dict(OLD_TACTICAL_MEMS)
    np.testing.assert_array_equal(new.gyro.arw.sigma, old.gyro.random_drift.sigma)
    np.testing.assert_array_equal(new.accel.vrw.sigma, old.accel.random_bias.sigma)
    a = analyse(scenario("flight"), new, times_s=[600.0])
    tab = budget_table(budget(a), 600.0)
    for row in ("gyro.arw", "gyro.bias_instability", "gyro.rrw", "accel.vrw", "accel.bias_instability",
                "accel.acc_rw"):
        assert tab.loc[row, "heading_arcsec"] > 0, row
    s_new = a.sigma()[list(BUDGET_QUANTITIES)].to_numpy(float)[0]
    s_old = np.array(PINNED["tactical-mems"])[1][1:len(BUDGET_QUANTITIES) + 1]
    assert np.all(s_new >= s_old * (1 - 1e-12))
