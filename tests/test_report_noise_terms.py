"""A study report shows the noise model of every sensor with datasheet stochastic terms.

examples/study-tactical.toml (tactical-mems against adis16495-1 on the flight) is
reported into tmp_path: per sensor an Allan-deviation figure and a table of its
terms, whose values are compared with the sensor TOML read here with tomllib.
The figure's curves are checked against hand evaluations of the closed forms
(IEEE Std 952: white N/sqrt(tau), random walk K sqrt(tau/3)) in the datasheet units.
"""

import html
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from covana.report.allan_figure import (
    REPORT_TAU_S,
    fig_allan_model,
    has_datasheet_terms,
    model_rows,
    noise_terms_table,
)
from covana.report.study_report import study_report
from covana.sensors.catalogue import load_sensor

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "examples" / "study-tactical.toml"
DATA = ROOT / "covana" / "data"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
# datasheet stochastic keys and the turn-on bias (covana.sensors docstring)
TABLE_KEYS = {"gyro": ("arw", "rrw", "bias_instability", "gauss_markov", "bias"),
              "accel": ("vrw", "acc_rw", "bias_instability", "gauss_markov", "bias")}


def _quantity(text: str) -> tuple[float, str]:
    """'0.15 deg/sqrt(h)' -> (0.15, 'deg/sqrt(h)')."""
    number, unit = str(text).strip().split(" ", 1)
    return float(number), unit.strip()


def _expected_terms(toml_path: Path) -> dict:
    """term -> (number, unit) of a sensor file's stochastic terms, as the file writes them
    (the catalogue files use the datasheet units)."""
    raw = tomllib.loads(toml_path.read_text(encoding="utf-8"))
    out = {}
    for section, keys in TABLE_KEYS.items():
        for key in keys:
            v = raw.get(section, {}).get(key)
            if v is None:
                continue
            if key == "gauss_markov":
                for i, g in enumerate(v):
                    out[f"{section}.gauss_markov[{i}]"] = _quantity(g["sigma"])
            elif isinstance(v, dict):
                out[f"{section}.{key}"] = _quantity(v["value"])
            else:
                out[f"{section}.{key}"] = _quantity(v)
    return out


def _html_table(text: str, key: str) -> list[list[str]]:
    m = re.search(rf'<table id="{re.escape(key)}"[^>]*>(.*?)</table>', text, re.S)
    assert m, f"no table {key}"
    body = m.group(1).split("<tbody>", 1)[1]
    return [[html.unescape(c) for c in re.findall(r"<td[^>]*>(.*?)</td>", row, re.S)]
            for row in re.findall(r"<tr>(.*?)</tr>", body, re.S)]


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory):
    return study_report(STUDY, tmp_path_factory.mktemp("rep") / "tactical", progress=False)


@pytest.mark.parametrize("sensor", ["tactical-mems", "adis16495-1"])
def test_report_has_the_allan_figure_and_the_terms_table(report_dir, sensor):
    png = report_dir / f"fig-allan-{sensor}.png"
    assert png.is_file() and png.read_bytes()[:8] == PNG_MAGIC
    md = (report_dir / "README.md").read_text(encoding="utf-8")
    assert f"](fig-allan-{sensor}.png)" in md and f"**Stochastic terms of {sensor}**" in md
    text = (report_dir / "index.html").read_text(encoding="utf-8")
    assert f'<figure id="fig-allan-{sensor}">' in text
    rows = _html_table(text, f"table-noise-{sensor}")
    shown = {r[0]: _quantity(r[1]) for r in rows}
    expected = _expected_terms(DATA / f"sensor-{sensor}.toml")
    assert list(shown) == [t for t in shown if t in expected] and set(shown) == set(expected)
    for term, (value, unit) in expected.items():
        assert shown[term][1] == unit, term
        assert shown[term][0] == pytest.approx(value, rel=1e-12), term  # printed from the file's own number
    models = {r[0]: r[2] for r in rows}
    assert all("zero Allan deviation" in m for t, m in models.items() if t.endswith(".bias"))


def test_the_noise_section_precedes_the_scenarios(report_dir):
    md = (report_dir / "README.md").read_text(encoding="utf-8")
    assert md.index("## Sensor noise models") < md.index("fig-allan-tactical-mems") < md.index("## Scenario flight")
    assert md.count("![fig-allan-") == 2 and (report_dir / "fig-1-flight-nav-errors.png").is_file()


def _lines(ax) -> dict:
    return {ln.get_label(): (np.asarray(ln.get_xdata()), np.asarray(ln.get_ydata())) for ln in ax.get_lines()}


def _at(line, tau_s: float) -> float:
    """The curve at tau by log-log interpolation (exact on a power law, to rounding)."""
    t, a = line
    return float(10 ** np.interp(np.log10(tau_s), np.log10(t), np.log10(a)))


def test_the_figure_draws_the_closed_forms_in_datasheet_units():
    """tactical-mems: ARW 0.15 deg/sqrt(h) is 0.15 deg/h at tau = 1 h; RRW 0.5 deg/h/sqrt(h) is
    0.5 deg/h at tau = 3 h (K sqrt(tau/3)); VRW 60 ug/sqrt(Hz) is 60 ug at 1 s; acceleration
    random walk 10 ug/sqrt(h) is 10 ug at 3 h; the bias instability's floor is 0.664 B."""
    fig = fig_allan_model(model_rows(load_sensor("tactical-mems"), REPORT_TAU_S), "tactical-mems",
                          merge_equal_axes=True)
    gyro, accel = fig.axes
    assert gyro.get_title() == "gyro (x, y and z alike)" and accel.get_title() == "accel (x, y and z alike)"
    assert "deg/h" in gyro.get_ylabel() and "ug" in accel.get_ylabel()
    g, a = _lines(gyro), _lines(accel)
    assert set(g) == {"arw", "rrw", "bias_instability", "total"} and set(a) == {"vrw", "acc_rw", "bias_instability",
                                                                               "total"}
    rel = 1e-9  # log-log interpolation of a power law: rounding only
    assert _at(g["arw"], 3600.0) == pytest.approx(0.15, rel=rel)
    assert _at(g["rrw"], 3 * 3600.0) == pytest.approx(0.5, rel=rel)
    assert _at(a["vrw"], 1.0) == pytest.approx(60.0, rel=rel)
    assert _at(a["acc_rw"], 3 * 3600.0) == pytest.approx(10.0, rel=rel)
    # flicker approximation: its documented worst error over the band is 2.0 %
    floor = np.sqrt(2 * np.log(2) / np.pi)
    band = (REPORT_TAU_S >= 1.0) & (REPORT_TAU_S <= 1e4)
    assert np.allclose(g["bias_instability"][1][band], floor * 1.0, rtol=0.025)
    assert np.allclose(a["bias_instability"][1][band], floor * 20.0, rtol=0.025)
    for lines in (g, a):  # the total is the root sum of squares of the terms
        rss = np.sqrt(sum(y ** 2 for k, (_t, y) in lines.items() if k != "total"))
        assert np.allclose(lines["total"][1], rss, rtol=1e-12)


def test_uneven_axes_get_a_panel_each(tmp_path):
    """An ARW that differs per axis: x, y, z panels, each with its own closed form."""
    f = tmp_path / "uneven.toml"
    f.write_text('name = "uneven"\n[gyro]\narw = ["0.1 deg/sqrt(h)", "0.2 deg/sqrt(h)", "0.4 deg/sqrt(h)"]\n',
                 encoding="utf-8")
    fig = fig_allan_model(model_rows(load_sensor(str(f)), REPORT_TAU_S), "uneven", merge_equal_axes=True)
    assert [ax.get_title() for ax in fig.axes] == ["gyro x", "gyro y", "gyro z"]
    for ax, n in zip(fig.axes, (0.1, 0.2, 0.4)):
        assert _at(_lines(ax)["arw"], 3600.0) == pytest.approx(n, rel=1e-9)


def test_terms_table_in_datasheet_units(tmp_path):
    """Values given in other units are shown in the datasheet unit: an ARW of 6 deg/h/sqrt(Hz)
    is 6 / 60 = 0.1 deg/sqrt(h); a Gauss-Markov list is one row per term with its tau."""
    f = tmp_path / "gm.toml"
    f.write_text('name = "gm"\n[gyro]\narw = "6 deg/h/sqrt(Hz)"\n'
                 'gauss_markov = [{ sigma = "2 deg/h", tau = "300 s" }, { sigma = "0.5 deg/h", tau = "1 h" }]\n'
                 '[accel]\nacc_rw = "0.001 m/s^2/sqrt(h)"\n', encoding="utf-8")
    table = noise_terms_table(load_sensor(str(f))).set_index("term")
    assert list(table.index) == ["gyro.arw", "gyro.gauss_markov[0]", "gyro.gauss_markov[1]", "accel.acc_rw"]
    assert _quantity(table.loc["gyro.arw", "value"]) == (pytest.approx(0.1, rel=1e-12), "deg/sqrt(h)")
    assert _quantity(table.loc["gyro.gauss_markov[1]", "value"]) == (pytest.approx(0.5, rel=1e-12), "deg/h")
    assert "τ = 3600 s" in table.loc["gyro.gauss_markov[1]", "model"]
    # 0.001 m/s^2 / 9.80665e-6 m/s^2 per ug = 101.97 ug
    assert _quantity(table.loc["accel.acc_rw", "value"]) == (pytest.approx(1e-3 / 9.80665e-6, rel=1e-9), "ug/sqrt(h)")


def test_only_sensors_with_datasheet_terms_get_a_noise_section():
    assert has_datasheet_terms(load_sensor("tactical-mems")) and has_datasheet_terms(load_sensor("adis16495-1"))
    assert not has_datasheet_terms(load_sensor("dtg-t100"))  # Table 1's random drift alone
