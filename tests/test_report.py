"""covana report: the paper's section V as HTML and Markdown, its numbers against the
library and closed forms, the study hook, atomic writes.  (Its speed is
benchmarks/bench_report.py's.)"""

import sys
import types

import numpy as np
import pytest

from covana.report import pages as report
from covana.errors import CovanaValueError

FIGURES = (
    "fig-6-stationary", "fig-7-flight-trajectory", "fig-8ab-flight-nav-errors", "fig-8cd-flight-gyro-north",
    "fig-9-ballistic-trajectory", "fig-10-ballistic-gyro-north", "fig-ballistic-nav-errors", "fig-mc-flight",
)
TABLES = (
    "table-corrections", "table-sensors", "table-periods", "table-budget-stationary",
    "table-budget-flight-dtg-t100", "table-budget-flight-fog-910", "table-budget-ballistic", "table-mc",
    "table-nees", "table-linearity", "table-runtime",
)
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "paper"
    return report.paper_report(out, quick=True, progress=False)


def test_quick_report_is_complete(quick_report):
    out = quick_report
    for name in FIGURES:
        png = (out / f"{name}.png").read_bytes()
        assert png.startswith(PNG_MAGIC) and len(png) > 20_000  # a real plot, not an empty canvas
    assert (out / "index.html").is_file() and (out / "README.md").is_file() and (out / report.MARKER).is_file()
    # nothing else: no temporary folders left beside it
    assert sorted(p.name for p in out.parent.iterdir()) == [out.name]


def test_html_embeds_every_figure_and_table(quick_report):
    out = quick_report
    text = (out / "index.html").read_text(encoding="utf-8")
    assert text.count('src="data:image/png;base64,') == len(FIGURES)
    assert 'src="fig-' not in text  # self-contained: no links to the PNG files
    for name in FIGURES:
        assert f'<figure id="{name}">' in text
    for key in TABLES:
        assert f'<table id="{key}"' in text
    # the corrections table lists the paper's misprints, printed vs corrected
    for item in ("F19", "F65", "F69", "eq. 2 (Euler DCM)", "eq. 12", "u, G rows", "Foucault period", "µg"):
        assert item in text


def test_markdown_references_every_png_and_table(quick_report):
    out = quick_report
    md = (out / "README.md").read_text(encoding="utf-8")
    for name in FIGURES:
        assert f"]({name}.png)" in md
    assert md.count("**Budget at") == 4
    for title in ("**Printed vs corrected**", "**Periods:", "**Sample sigma / predicted sigma",
                  "**Average NEES", "**Table 1 as used"):
        assert title in md
    # every table row has the header's number of cells
    for block in md.split("\n\n"):
        lines = [ln for ln in block.splitlines() if ln.startswith("|")]
        if lines:
            n = lines[0].replace("\\|", "").count("|")
            assert all(ln.replace("\\|", "").count("|") == n for ln in lines)


# --------------------------------------------------------------------------
# the report's numbers, read back from README.md, against the library and closed forms
# --------------------------------------------------------------------------

#: Cells are printed with 4 significant digits (".4g"): a printed x is within 5e-4 |x| of
#: the value (half a unit in the 4th digit, relative to a leading digit of 1 at worst).
PRINTED_RTOL = 5.01e-4


def markdown_tables(md: str) -> dict:
    """Title -> pandas DataFrame (cells as strings) of every table in a report's README.md."""
    import pandas as pd

    tables, title, rows = {}, None, []
    for line in md.splitlines() + [""]:
        if line.startswith("|"):
            rows.append([c.strip().replace("\\|", "|") for c in line.strip("|").split(" | ")])
            continue
        if rows and title is not None:
            tables[title] = pd.DataFrame([r for r in rows[2:]], columns=rows[0])
        rows = []
        if line.startswith("**") and line.endswith("**"):
            title = line[2:-2]
    return tables


@pytest.fixture(scope="module")
def tables(quick_report):
    return markdown_tables((quick_report / "README.md").read_text(encoding="utf-8"))


def budget_rows(tables, title):
    df = tables[title].set_index("source")
    return df.drop(columns=["horiz_%"]).astype(float), df["horiz_%"].astype(float)


def only(sensor, source):
    """The sensor with every error term but ``source`` set to zero."""
    from covana.sensors.catalogue import TERM_UNITS

    others = [k for k in TERM_UNITS if not k.endswith(".tau") and k != source]
    return sensor.scaled(0.0, terms=others)


def assert_printed(printed, value, what):
    """A printed cell against the value it should show (0 is printed as 0)."""
    np.testing.assert_allclose(printed, value, rtol=PRINTED_RTOL, atol=0, err_msg=what)


@pytest.mark.parametrize("title, scenario_name, sensor_name, t", [
    ("Budget at 600 s, flight, DTG T-100 (1-sigma)", "flight", "dtg-t100", 600.0),
    ("Budget at 600 s, flight, FOG-910 (1-sigma)", "flight", "fog-910", 600.0),
    ("Budget at 63 s, ballistic, DTG T-100 (1-sigma)", "ballistic", "dtg-t100", 63.0),
    ("Budget at 41 h, stationary (1-sigma, per gyro axis)", "stationary", "paper-stationary", 41 * 3600.0),
])
def test_budget_totals_are_the_analysis_sigmas(tables, title, scenario_name, sensor_name, t):
    """The total row is the sigma of a fresh analysis at that one time (not the budget's sum),
    every quantity including horiz_m, and horiz_m is the root of the north and east
    variances (not, e.g., N + D); the shares add up to 100 %."""
    from covana.lincov.propagate import analyse
    from covana.nav.trajectory import scenario
    from covana.sensors.catalogue import load_sensor

    rows, pct = budget_rows(tables, title)
    sigma = analyse(scenario(scenario_name), load_sensor(sensor_name), times_s=[t]).sigma().iloc[-1]
    total = rows.loc["total"]
    assert len(total) == 10
    for q, printed in total.items():
        assert_printed(printed, sigma[q], f"{title}: total {q}")
    # from the printed N and E: each rounded by up to PRINTED_RTOL, the root within that too
    np.testing.assert_allclose(total["horiz_m"], np.hypot(total["pos_n_m"], total["pos_e_m"]), rtol=2 * PRINTED_RTOL)
    assert pct["total"] == 100.0
    # each share printed to 4 digits, down to 1e-5 %: the sum within 0.01 %
    assert pct.drop("total").sum() == pytest.approx(100.0, abs=0.01)


@pytest.mark.parametrize("title, scenario_name, sensor_name, t, sources", [
    ("Budget at 63 s, ballistic, DTG T-100 (1-sigma)", "ballistic", "dtg-t100", 63.0,
     ("gyro.bias", "gyro.mass_unbalance", "gyro.misalignment", "accel.bias", "gyro.random_drift",
      "accel.random_bias")),
    ("Budget at 600 s, flight, FOG-910 (1-sigma)", "flight", "fog-910", 600.0, ("gyro.bias", "accel.bias")),
])
def test_budget_rows_are_single_source_propagations(tables, title, scenario_name, sensor_name, t, sources):
    """A source's row (a parameter group or a noise source) is the sigma of a propagation of
    the sensor with every other term zero: independent of the budget's one-pass grouping."""
    from covana.lincov.propagate import analyse
    from covana.nav.trajectory import scenario
    from covana.sensors.catalogue import load_sensor

    rows, pct = budget_rows(tables, title)
    path, sensor = scenario(scenario_name), load_sensor(sensor_name)
    total_h2 = rows.loc["total", "horiz_m"] ** 2
    for src in sources:
        sigma = analyse(path, only(sensor, src), times_s=[t]).sigma().iloc[-1]
        for q, printed in rows.loc[src].items():
            assert_printed(printed, sigma[q], f"{title}: {src} {q}")
        # the share of the horizontal variance, against the printed total (rounded too)
        assert pct[src] == pytest.approx(100 * sigma["horiz_m"] ** 2 / total_h2, rel=3 * PRINTED_RTOL)


def test_periods_against_closed_forms_and_eigenvalues(tables):
    """The periods table against textbook formulas written here (WGS-84 radii, Somigliana
    gravity, the Earth rate) and against the library's eigenvalues of F."""
    from covana.lincov.modes import eigen_periods
    from covana.nav.strapdown import BaroLoop
    from covana.nav.trajectory import scenario

    df = tables["Periods: measured in the Fig. 6 histories, eigenvalues of F and closed forms"].set_index("mode")
    lat = np.radians(36.0)
    a, e2, omega = 6378137.0, 6.69437999014e-3, 7.292115e-5  # WGS-84
    s2 = np.sin(lat) ** 2
    R = np.sqrt(a * (1 - e2) / (1 - e2 * s2) ** 1.5 * a / np.sqrt(1 - e2 * s2))
    g = 9.7803253359 * (1 + 0.00193185265241 * s2) / np.sqrt(1 - e2 * s2)
    ws, wf = np.sqrt(g / R), omega * np.sin(lat)
    w0 = np.sqrt(ws**2 + wf**2)
    closed = {  # in the table's units: min, min, min, h, h
        "Schuler (unsplit)": 2 * np.pi / ws / 60, "Schuler pair, long": 2 * np.pi / (w0 - wf) / 60,
        "Schuler pair, short": 2 * np.pi / (w0 + wf) / 60, "Foucault": 2 * np.pi / wf / 3600,
        "24 h (sidereal day)": 2 * np.pi / omega / 3600,
    }
    assert closed["Schuler (unsplit)"] == pytest.approx(84.4, abs=0.1) and closed["Foucault"] == pytest.approx(40.72, abs=0.01)
    path = scenario("stationary")
    baro = BaroLoop.at_path_start(path, 100.0)  # the report's loop: triple pole at 1/(100 s)
    modes = eigen_periods(lat, 0.0, baro=baro)
    keys = {"Schuler (unsplit)": ("schuler", 60.0), "Schuler pair, long": ("schuler_low", 60.0),
            "Schuler pair, short": ("schuler_high", 60.0), "Foucault": ("foucault", 3600.0),
            "24 h (sidereal day)": ("earth", 3600.0)}
    for mode, (key, unit) in keys.items():
        row = df.loc[mode]
        # printed with 5 digits (".5g"): within 5e-5 relative
        assert float(row["closed form"]) == pytest.approx(closed[mode], rel=5e-5), mode
        assert float(row["eigenvalue of F"]) == pytest.approx(modes.period(key).period_s / unit, rel=5e-5), mode
        assert float(row["eigenvalue of F"]) == pytest.approx(closed[mode], rel=5e-3), mode  # the table's rule
        for col in ("measured: pitch", "measured: roll", "measured: north", "measured: east"):
            assert float(row[col]) == pytest.approx(closed[mode], rel=0.02), (mode, col)  # the table's rule
        assert row["pass"] == "pass"


def test_stationary_periods_match_theory():
    case = report.stationary_case(quick=True)
    df = report.periods_table(case)
    assert list(df["mode"]) == ["Schuler (unsplit)", "Schuler pair, long", "Schuler pair, short", "Foucault",
                                "24 h (sidereal day)"]
    assert df["pass"].all()
    foucault = df.set_index("mode").loc["Foucault"]
    assert foucault["closed form"] == pytest.approx(40.72, abs=0.01)  # h, 2 pi / (Omega sin 36 deg)


def test_gyro_terms_add_up_to_the_north_gyro_error():
    from covana.nav.imu import inverse_mechanization
    from covana.sensors.catalogue import load_sensor
    from covana.sensors.sources import SourceSet
    from covana.nav.trajectory import scenario

    path = scenario("flight")
    s = load_sensor("dtg-t100")
    t = np.array([0.0, 30.0, 100.0, 320.0, 600.0])
    df = report.gyro_error_terms(path, s, t, axis="N")
    ref = path.evaluate(t)
    f_b, w = inverse_mechanization(ref)
    src = SourceSet(s)
    d_omega_b = src.coupling(w, f_b)[:, 0:3, :] @ src.value
    north = np.einsum("tj,tj->t", ref.C_nb[:, 0, :], d_omega_b) / report.DEG_PER_H
    terms = [lab for _, lab in report.GYRO_TERMS]
    np.testing.assert_allclose(df[terms].sum(axis=1), north, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(df[report.TOTAL_LABEL], north, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(df[report.DRIFT_LABEL], 0.02, rtol=1e-12)  # equal sigmas on the 3 axes
    # at rest, level, heading north: the north gyro is body x, only its bias shows
    rest = report.gyro_error_terms(scenario("stationary"), load_sensor("paper-stationary"), [0.0, 3600.0])
    np.testing.assert_allclose(rest["fixed bias"], 0.01, rtol=1e-12)
    for lab in terms:
        if lab != "fixed bias":
            np.testing.assert_allclose(rest[lab], 0.0, atol=1e-15)
    with pytest.raises(CovanaValueError, match="axis"):
        report.gyro_error_terms(path, s, t, axis="up")


def _tiny_doc(text):
    from matplotlib.figure import Figure
    import pandas as pd

    fig = Figure(figsize=(2, 2))
    fig.subplots().plot([0, 1], [0, 1])
    doc = report.ReportDocument("tiny")
    doc.para(text)
    doc.figure("fig-a", fig, "a line")
    doc.table("table-a", "numbers | pipes", pd.DataFrame({"x": [1.0, np.nan], "ok": [True, False]}))
    return doc


def test_write_replaces_an_earlier_report_atomically(tmp_path, monkeypatch):
    out = tmp_path / "rep"
    _tiny_doc("first").write(out)
    first = (out / "index.html").read_text(encoding="utf-8")
    assert "first" in first and "pass" in first and "FAIL" in first
    md = (out / "README.md").read_text(encoding="utf-8")
    assert "numbers \\| pipes" not in md and "| x | ok |" in md and "](fig-a.png)" in md

    # a failure while writing leaves the earlier report untouched and no temporary folder behind
    def boom(self):
        raise RuntimeError("disk full")

    monkeypatch.setattr(report.ReportDocument, "to_html", boom)
    with pytest.raises(RuntimeError):
        _tiny_doc("second").write(out)
    assert (out / "index.html").read_text(encoding="utf-8") == first
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]
    monkeypatch.undo()

    _tiny_doc("third").write(out)
    assert "third" in (out / "index.html").read_text(encoding="utf-8")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]


def test_write_refuses_folders_that_are_not_reports(tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("precious")
    with pytest.raises(CovanaValueError, match="not a covana report"):
        _tiny_doc("x").write(mine)
    assert (mine / "thesis.tex").read_text() == "precious"
    f = tmp_path / "file"
    f.write_text("")
    with pytest.raises(CovanaValueError, match="is a file"):
        _tiny_doc("x").write(f)
    empty = tmp_path / "empty"
    empty.mkdir()
    _tiny_doc("x").write(empty)  # an empty folder is fine
    assert (empty / "index.html").is_file()
    _tiny_doc("x").write(tmp_path / "new" / "deeper")  # missing parents are made
    assert (tmp_path / "new" / "deeper" / "README.md").is_file()


def _parser():
    from covana.app.cli import build_parser

    return build_parser()


def test_register_adds_the_report_command():
    args = _parser().parse_args(["report"])
    from covana.app.study_commands import cmd_report

    assert args.func is cmd_report and args.study is None and args.out is None and not args.quick
    args = _parser().parse_args(["report", "s.toml", "--out", "x", "--quick"])
    assert (args.study, args.out, args.quick) == ("s.toml", "x", True)


def test_study_report_needs_covana_study(tmp_path, monkeypatch):
    study = tmp_path / "s.toml"
    study.write_text("")
    monkeypatch.setitem(sys.modules, "covana.studies.study", None)  # as if covana/study.py did not exist
    args = _parser().parse_args(["report", str(study), "--out", str(tmp_path / "out")])
    with pytest.raises(CovanaValueError, match="need covana.studies.study"):
        args.func(args)
    with pytest.raises(CovanaValueError, match="not a file"):
        report.study_report(tmp_path / "missing.toml", tmp_path / "out", progress=False)
    monkeypatch.setitem(sys.modules, "covana.studies.study", types.ModuleType("covana.studies.study"))  # no load_study
    with pytest.raises(CovanaValueError, match="need covana.studies.study"):
        report.study_report(study, tmp_path / "out", progress=False)


def test_study_report_with_a_study_object(tmp_path, monkeypatch):
    from covana.sensors.catalogue import load_sensor

    study = tmp_path / "missile.toml"
    study.write_text("")
    fake = types.ModuleType("covana.studies.study")
    fake.load_study = lambda p: types.SimpleNamespace(
        name="missile", scenarios=["ballistic"], sensors=[load_sensor("dtg-t100"), "fog-910"], times_s=[30, 63])
    monkeypatch.setitem(sys.modules, "covana.studies.study", fake)
    monkeypatch.chdir(tmp_path)
    args = _parser().parse_args(["report", str(study)])
    assert args.func(args) == 0
    out = tmp_path / "reports" / "missile"  # the default folder of a study
    text = (out / "index.html").read_text(encoding="utf-8")
    assert text.count("data:image/png;base64,") == 1
    for key in ("table-budget-ballistic-dtg-t100", "table-budget-ballistic-fog-910", "table-summary"):
        assert f'<table id="{key}"' in text
    assert "Budget at 63 s, ballistic" in text  # the budget at the last study time
    assert text.count("<td>ballistic</td>") == 4  # the summary: 2 sensors x 2 times
    md = (out / "README.md").read_text(encoding="utf-8")
    assert "](fig-1-ballistic-nav-errors.png)" in md and (out / "fig-1-ballistic-nav-errors.png").is_file()
    # times beyond a moving scenario are refused in one line
    fake.load_study = lambda p: types.SimpleNamespace(scenarios=["ballistic"], sensors=["dtg-t100"], times_s=[100])
    with pytest.raises(CovanaValueError, match="beyond"):
        report.study_report(study, tmp_path / "out2", progress=False)


def test_study_report_from_a_real_study_file(tmp_path):
    study_mod = pytest.importorskip("covana.studies.study")
    if not hasattr(study_mod, "load_study"):
        pytest.skip("covana.studies.study has no load_study")
    f = tmp_path / "s.toml"
    f.write_text('name = "two"\nscenarios = ["ballistic"]\ntimes_s = [20, 63]\nsensors = ["dtg-t100"]\n'
                 '[[sensor]]\nref = "fog-910"\nlabel = "fog"\n', encoding="utf-8")
    out = report.study_report(f, tmp_path / "out", progress=False)
    text = (out / "index.html").read_text(encoding="utf-8")
    assert text.count("data:image/png;base64,") == 2  # the navigation errors and the ranking's trade figure
    for key in ("table-budget-ballistic-dtg-t100", "table-budget-ballistic-fog", "table-summary"):
        assert f'<table id="{key}"' in text


def test_study_report_refuses_an_analysis_that_cannot_fit(tmp_path):
    """347 days of the stationary scenario at a 1 ms model step is 3e10 model steps (~5 TB):
    refused in one line before the propagation, no folder written."""
    f = tmp_path / "s.toml"
    f.write_text('scenarios = ["stationary"]\ntimes_s = [3e7]\ndt_s = 1e-3\nsensors = ["fog-910"]\n',
                 encoding="utf-8")
    with pytest.raises(CovanaValueError, match=r"^dt_s: .* of scenario 'stationary'.* needs 3e\+10 model steps"):
        report.study_report(f, tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()
