"""A sensor with several datasheet stochastic terms reaches the GUI's sensor choice.

The page (driven headless with Streamlit's AppTest) is given the catalogue's
tactical-mems and an uploaded sensor file with a Gauss-Markov list; its budget must
show one row per stochastic term, named as the sensor file names it, with the
library's numbers (`covana.lincov.budget` on the same sensor, path and baro loop,
computed here independently of the page), and its list of the sensor's terms the
file's values in datasheet units.  The expected row names and values come from the
sensor TOML itself (read with tomllib), not from covana.
"""

import tomllib
from pathlib import Path

import numpy as np
import pytest

from covana.app.gui import APP, FILE_CHOICE
from covana.lincov.budget import budget, budget_table
from covana.lincov.propagate import analyse
from covana.nav.strapdown import BaroLoop
from covana.nav.trajectory import scenario
from covana.sensors.catalogue import load_sensor

AppTest = pytest.importorskip("streamlit.testing.v1").AppTest
ROOT = Path(__file__).resolve().parents[1]
TIMES = [150.0, 300.0, 600.0]  # the page's default output times on the 600 s flight
# the datasheet stochastic keys of a sensor file (covana.sensors docstring)
STOCHASTIC_KEYS = {"gyro": ("arw", "rrw", "bias_instability", "gauss_markov"),
                   "accel": ("vrw", "acc_rw", "bias_instability", "gauss_markov")}
# The page and this test call the same library functions on the same inputs: only float
# rounding may differ (1e-9 relative is far above it and far below any physical change).
RTOL = 1e-9

UPLOADED = """name = "uploaded-multi-term"
[gyro]
arw = "6 deg/h/sqrt(Hz)"
rrw = "0.2 deg/h/sqrt(h)"
gauss_markov = [{ sigma = "2 deg/h", tau = "300 s" }, { sigma = "0.5 deg/h", tau = "1 h" }]
[accel]
vrw = "50 ug/sqrt(Hz)"
bias_instability = { value = "10 ug", band = ["1 s", "1e4 s"] }
gauss_markov = [{ sigma = "30 ug", tau = "600 s" }]
"""


def _stochastic_rows(raw: dict) -> set:
    """Budget row names of a sensor file's stochastic terms, from its TOML text alone."""
    rows = set()
    for section, keys in STOCHASTIC_KEYS.items():
        for key in keys:
            value = raw.get(section, {}).get(key)
            if value is None:
                continue
            if key == "gauss_markov":
                rows |= {f"{section}.gauss_markov[{i}]" for i in range(len(value))}
            else:
                rows.add(f"{section}.{key}")
    return rows


def _shown_terms(at) -> dict:
    """term -> (number, unit) of the Budget tab's table of the sensor's stochastic terms."""
    (df,) = [d.value for d in at.tabs[0].dataframe if list(d.value.columns) == ["term", "value", "model"]]
    out = {}
    for term, value in zip(df.term, df.value):
        number, unit = value.split(" ", 1)
        out[term] = (float(number), unit)
    return out


def _file_terms(raw: dict, to_datasheet=None) -> dict:
    """term -> (number, unit) of the stochastic terms (and turn-on bias) of a sensor TOML;
    ``to_datasheet`` maps (term, number, unit) of the file to the datasheet unit."""
    out = {}
    for section, keys in STOCHASTIC_KEYS.items():
        for key in keys + ("bias",):
            v = raw.get(section, {}).get(key)
            if v is None:
                continue
            items = ([(f"{section}.gauss_markov[{i}]", g["sigma"]) for i, g in enumerate(v)] if key == "gauss_markov"
                     else [(f"{section}.{key}", v["value"] if isinstance(v, dict) else v)])
            for term, text in items:
                number, unit = text.split(" ", 1)
                out[term] = (to_datasheet or (lambda t, n, u: (n, u)))(term, float(number), unit)
    return out


def _library_budget(sensor_ref) -> object:
    path = scenario("flight")
    a = analyse(path, load_sensor(sensor_ref), times_s=TIMES, baro=BaroLoop.at_path_start(path, 100.0))
    return budget_table(budget(a), TIMES[-1])


def _page():
    at = AppTest.from_file(str(APP), default_timeout=120)
    at.run()
    return at


def _no_trouble(at):
    assert not at.exception, [e.value for e in at.exception]
    assert not at.error, [e.value for e in at.error]


def _check_budget(shown, expected, stochastic: set):
    assert shown.index.is_unique and shown.index[-1] == "total"
    assert stochastic <= set(shown.index), sorted(stochastic - set(shown.index))
    assert sorted(shown.index) == sorted(expected.index)
    assert list(shown.columns) == list(expected.columns)
    np.testing.assert_allclose(shown.loc[expected.index].to_numpy(dtype=float), expected.to_numpy(dtype=float),
                               rtol=RTOL, atol=0.0)
    for row in stochastic:  # each term drives the error: a silently dropped term would be a zero row
        assert shown.loc[row, "horiz_m"] > 0.0, row


def test_catalogue_multi_term_sensor_budget_rows():
    raw = tomllib.loads((ROOT / "covana" / "data" / "sensor-tactical-mems.toml").read_text(encoding="utf-8"))
    stochastic = _stochastic_rows(raw)
    assert stochastic == {"gyro.arw", "gyro.rrw", "gyro.bias_instability", "accel.vrw", "accel.acc_rw",
                          "accel.bias_instability"}  # the file is what this test is about
    at = _page()
    at.selectbox(key="sensor").set_value("tactical-mems").run()
    _no_trouble(at)
    _check_budget(at.tabs[0].dataframe[0].value, _library_budget("tactical-mems"), stochastic)
    # the page lists the sensor's terms as the file gives them (the file uses the datasheet units)
    shown = _shown_terms(at)
    assert shown == {k: (pytest.approx(n, rel=1e-12), u) for k, (n, u) in _file_terms(raw).items()}
    # the sensor trade takes the datasheet entries too
    at.multiselect(key="trade_sensors").select("adis16495-1").run()
    _no_trouble(at)
    table = at.tabs[2].dataframe[0].value
    assert list(table.index) == ["tactical-mems", "adis16495-1"]
    for name in table.index:
        path = scenario("flight")
        sig = analyse(path, load_sensor(name), times_s=TIMES, baro=BaroLoop.at_path_start(path, 100.0)).sigma()
        assert table.loc[name, "horiz_m"] == pytest.approx(sig.horiz_m.iloc[-1], rel=RTOL)


@pytest.mark.slow  # a long page run: the default run keeps a faster test of the same path
def test_uploaded_multi_term_sensor_budget_rows(tmp_path):
    """An uploaded file with two gyro and one accel Gauss-Markov terms, an ARW in deg/h/sqrt(Hz)
    and a bias instability table: one budget row each, the library's values."""
    stochastic = _stochastic_rows(tomllib.loads(UPLOADED))
    assert {"gyro.gauss_markov[0]", "gyro.gauss_markov[1]", "accel.gauss_markov[0]"} <= stochastic
    f = tmp_path / "multi.toml"
    f.write_text(UPLOADED, encoding="utf-8")
    expected = _library_budget(str(f))
    at = _page()
    at.selectbox(key="sensor").set_value(FILE_CHOICE).run()
    (up,) = at.sidebar.file_uploader
    up.set_value(("multi.toml", UPLOADED.encode(), "application/toml")).run()
    _no_trouble(at)
    shown = at.tabs[0].dataframe[0].value
    _check_budget(shown, expected, stochastic)
    assert set(shown.index) == stochastic | {"total"}  # the file has no other term
    # the terms listed in datasheet units: the ARW 6 deg/h/sqrt(Hz) is 6 / 60 deg/sqrt(h)
    # (1 deg/sqrt(h) = 60 deg/h/sqrt(Hz)); the others are given in their datasheet units
    def datasheet(term, n, unit):
        return (n / 60.0, "deg/sqrt(h)") if unit == "deg/h/sqrt(Hz)" else (n, unit)

    listed = _shown_terms(at)
    assert listed == {k: (pytest.approx(n, rel=1e-12), u)
                      for k, (n, u) in _file_terms(tomllib.loads(UPLOADED), datasheet).items()}
    assert listed["gyro.arw"] == (pytest.approx(0.1, rel=1e-12), "deg/sqrt(h)")
    # by axis, the noise terms are still one row each (they are not split per axis)
    at.radio(key="by").set_value("axis").run()
    _no_trouble(at)
    assert stochastic <= set(at.tabs[0].dataframe[0].value.index)


@pytest.mark.slow  # a long page run: the default run keeps a faster test of the same path
def test_typed_multi_term_sensor_path(tmp_path):
    """The same file by its typed path: the same budget as uploaded."""
    f = tmp_path / "multi.toml"
    f.write_text(UPLOADED, encoding="utf-8")
    at = _page()
    at.selectbox(key="sensor").set_value(FILE_CHOICE).run()
    at.text_input(key="sensor_path").input(str(f)).run()
    _no_trouble(at)
    _check_budget(at.tabs[0].dataframe[0].value, _library_budget(str(f)), _stochastic_rows(tomllib.loads(UPLOADED)))
