"""Study reports answer the study (verdicts, ranking, sweep, allocation, the study's
quantities), the paper's report regenerates byte-identically (timings in the ignored
runtime file), and the figures' y-limits, shared scales and trade markers."""

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from covana.report.document import _fmt_cell

ROOT = Path(__file__).resolve().parents[1]

STUDY = """
name = "answers"
scenarios = ["ballistic"]
times_s = [30, 63]
quantities = ["horiz_m", "cep95_m", "heading_arcsec"]
rank_by = "horiz_m"
sensors = ["dtg-t100", "fog-910"]

[[requirement]]
id = "boost-2drms"
quantity = "horiz_m"
statistic = "2drms"
limit = 300
at_s = 63

[[requirement]]
id = "heading"
quantity = "heading_arcsec"
limit = "1 deg"
over_s = [0, 63]
step_s = 1

[sweep]
parameter = "gyro.bias"
from = "0.01 deg/h"
to = "20 deg/h"
points = 7
sensor = "fog-910"
scenario = "ballistic"
quantity = "horiz_m"
statistic = "2drms"
time_s = 63

[allocate]
sensor = "fog-910"
sources = ["gyro.bias", "accel.bias"]
name = "fog-910-allocated"

[costs."gyro.bias"]
price = 20000
at = "1 deg/h"
[costs."accel.bias"]
price = 4000
at = "100 ug"
"""


def _table(html: str, key: str):
    """Header and rows (cell texts) of the table ``key`` of a report page."""
    m = re.search(rf'<table id="{re.escape(key)}"[^>]*>(.*?)</table>', html, re.S)
    assert m, f"no table {key}"
    head = re.findall(r"<th>(.*?)</th>", m.group(1))
    rows = [re.findall(r"<td[^>]*>(.*?)</td>", r) for r in re.findall(r"<tr>(.*?)</tr>", m.group(1))[1:]]
    return head, rows


def _cells(df, fmt=".4g"):
    import html as h

    return [[h.escape(_fmt_cell(x, fmt)) for x in r] for r in df.itertuples(index=False, name=None)]


@pytest.fixture(scope="module")
def answered(tmp_path_factory):
    from covana.report.study_report import study_report
    from covana.studies.study import load_study

    d = tmp_path_factory.mktemp("answers")
    f = d / "answers.toml"
    f.write_text(STUDY, encoding="utf-8")
    out = study_report(f, d / "out", progress=False)
    return load_study(f), out, (out / "index.html").read_text(encoding="utf-8")


def test_verdicts_are_the_spec_check(answered):
    from covana.report.study_answers import VERDICT_COLUMNS
    from covana.studies.spec import check

    study, _, html = answered
    df = check(study)
    head, rows = _table(html, "table-verdicts")
    assert head == list(VERDICT_COLUMNS)
    assert rows == _cells(df[list(VERDICT_COLUMNS)])
    assert len(rows) == 4  # 2 requirements x 2 sensors
    # the verdict in words: how many pass and which fail
    n_pass = int(df.passed.sum())
    assert f"{n_pass} of 4 requirement checks pass" in html
    assert {"pass", "FAIL"} >= {r[head.index("passed")] for r in rows}


def test_ranking_and_summary_are_the_trade(answered):
    from covana.studies.trade import trade

    study, out, html = answered
    res = trade(study)
    assert _table(html, "table-ranking")[1] == _cells(res.ranking)
    head, rows = _table(html, "table-summary")
    assert head == ["scenario", "sensor", "time_s", *study.quantities]  # the study's quantities, nothing fixed
    assert len(rows) == 2 * 2  # 2 sensors x 2 times, no empty combinations
    e = res.errors
    for r in rows:
        for q, cell in zip(study.quantities, r[3:]):
            v = e[(e.sensor == r[1]) & (e.quantity == q) & np.isclose(e.time_s, float(r[2]))].value
            assert cell == _fmt_cell(float(v.iloc[0]), ".4g")
    assert (out / "fig-trade.png").is_file() and '<figure id="fig-trade">' in html


def test_sweep_curve_and_points(answered):
    from covana.studies.trade import study_sweep

    study, out, html = answered
    sw = study_sweep(study, study.sweeps[0])
    assert '<figure id="fig-sweep-1">' in html and (out / "fig-sweep-1.png").read_bytes()[:4] == b"\x89PNG"
    head, rows = _table(html, "table-sweep-1")
    assert rows == _cells(sw[["value", "error"]])
    assert len(rows) == 7


def test_allocation_table(answered):
    from covana.studies.allocate import allocate

    study, _, html = answered
    res = allocate(study)
    head, rows = _table(html, "table-allocation")
    assert head == list(res.table.columns)
    assert rows == _cells(res.table)
    assert f"cost {res.cost:.6g}" in html
    head, rows = _table(html, "table-allocation-check")
    assert len(rows) == len(res.verification)
    assert {r[head.index("active")] for r in rows} <= {"active", ""}  # words, not pass/FAIL


def test_navigation_figure_titles_are_the_study_labels(answered):
    """One spelling per sensor: the report's figures use the study's labels, as its tables."""
    _, out, html = answered
    assert "FOG-910" not in html and "DTG T-100" not in html


# ---------------------------------------------------------------------------
# figures
# ---------------------------------------------------------------------------
def test_robust_ylim_clips_a_one_sample_spike_and_marks_it():
    from matplotlib.figure import Figure

    from covana.report.figures import mark_clipped, robust_ylim

    t = np.linspace(0.0, 600.0, 601)
    y = 2.0 + np.sin(t / 40.0)  # bulk within [1, 3]
    y[300] = 500.0  # one sample
    lo, hi, clipped = robust_ylim([y])
    assert clipped
    assert 3.0 <= hi <= 3.5 and -0.5 <= lo <= 0.0  # the bulk (and 0) with 8 % padding, not the spike
    ax = Figure().subplots()
    assert mark_clipped(ax, t, {"term": (y, "C0")}, lo, hi, "deg/h") == 1
    (marker,) = [ln for ln in ax.lines if ln.get_marker() == "^"]
    assert marker.get_xdata()[0] == 300.0 and marker.get_ydata()[0] == hi  # at the edge, at the spike's time
    assert any("500 deg/h at 300 s" in txt.get_text() for txt in ax.texts)
    # a steady growth to the end keeps its whole range: nothing clipped
    g = t**2
    lo, hi, clipped = robust_ylim([g])
    assert not clipped and hi >= g.max()
    assert mark_clipped(ax, t, {"g": (g, "C1")}, lo, hi, "m") == 0
    # an outage's drift (10 % of the time) beside a far better sensor's flat curve is a feature,
    # not a spike: the flat curve does not set the bulk
    drift = np.where((t > 300) & (t <= 360), ((t - 300) / 60.0) ** 2 * 100.0, 1.0)
    flat = [np.zeros_like(t)] * 5 + [0.01 * np.ones_like(t)]
    lo, hi, clipped = robust_ylim(flat + [drift])
    assert not clipped and hi >= 100.0
    assert robust_ylim(flat + [drift], pooled=True)[2]  # pooled, the flat curves would clip it
    # symmetric: +-the bulk of the magnitudes
    lo, hi, clipped = robust_ylim([-y], symmetric=True)
    assert clipped and lo == -hi and 3.0 <= hi <= 3.5


def test_sensor_comparison_shares_one_scale_per_quantity():
    """DTG (tens of km) beside the navigation-grade RLG (about 100 m): one unit and one
    y-range per row, the columns titled by the keys as given."""
    from covana.lincov.propagate import analyse
    from covana.nav.strapdown import BaroLoop
    from covana.nav.trajectory import load_path
    from covana.report.figures import fig_navigation_errors
    from covana.sensors.catalogue import load_sensor

    path = load_path("flight")
    baro = BaroLoop.at_path_start(path, 100.0)
    times = np.linspace(0.0, 600.0, 61)
    an = {k: analyse(path, load_sensor(k), times_s=times, baro=baro) for k in ("dtg-t100", "nav-rlg")}
    fig = fig_navigation_errors(an, title="t")
    axs = np.array(fig.axes).reshape(3, 2)
    assert [ax.get_title() for ax in axs[0]] == ["dtg-t100", "nav-rlg"]
    for row in axs:
        assert row[0].get_ylim() == row[1].get_ylim()
        assert row[1].get_ylabel() in ("", row[0].get_ylabel())
    assert "(km)" in axs[0, 0].get_ylabel()


def test_trade_plot_marks_sample_times_without_lines(answered):
    from covana.studies.trade import plot_trade, trade

    study, _, _ = answered
    fig = plot_trade(trade(study), sweeps=False)
    (ax,) = [a for a in fig.axes if a.get_visible()]
    data = [ln for ln in ax.lines if len(ln.get_xdata()) > 1]
    assert len(data) == 2  # one per sensor
    for ln in data:
        assert ln.get_linestyle() == "None" and ln.get_marker() not in (None, "None", "")


# ---------------------------------------------------------------------------
# a clean checkout: the paper's report regenerates byte-identically
# ---------------------------------------------------------------------------
_PNG_URI = re.compile(r"data:image/png;base64,([A-Za-z0-9+/=]+)")


def _png_texts(data: bytes) -> list:
    """The tEXt chunks of a PNG (matplotlib writes its version in one, "Software")."""
    import struct

    out, i = [], 8
    while i + 8 <= len(data):
        n, kind = struct.unpack(">I4s", data[i:i + 8])
        if kind == b"tEXt":
            out.append(data[i + 8:i + 8 + n])
        i += 12 + n
    return out


def _same_figure(new: bytes, old: bytes) -> bool:
    """Byte for byte when the same matplotlib wrote both; a newcomer's pip may bring another
    one, whose version is written in the PNG and whose anti-aliasing and text rendering differ
    at edges: then the same size and at most 1 % of the pixels off by more than a quarter of
    full scale (a moved curve, axis or label changes far more)."""
    if new == old:
        return True
    if _png_texts(new) == _png_texts(old):
        return False
    import io

    from matplotlib.image import imread

    a, b = imread(io.BytesIO(new)), imread(io.BytesIO(old))
    return a.shape == b.shape and float(np.mean(np.abs(a - b).max(axis=-1) > 0.25)) <= 0.01


def _same_report_file(new: bytes, old: bytes, name: str) -> bool:
    """A regenerated report file against the committed one: text exactly (its numbers are
    printed to 4 significant digits), figures (PNG files, and those embedded in index.html)
    as :func:`_same_figure`."""
    import base64

    if name.endswith(".png"):
        return _same_figure(new, old)
    if name.endswith(".html"):
        new_t, old_t = new.decode("utf-8"), old.decode("utf-8")
        new_png, old_png = _PNG_URI.findall(new_t), _PNG_URI.findall(old_t)
        return (_PNG_URI.sub("PNG", new_t) == _PNG_URI.sub("PNG", old_t) and len(new_png) == len(old_png)
                and all(_same_figure(base64.b64decode(x), base64.b64decode(y)) for x, y in zip(new_png, old_png)))
    return new == old


def test_a_figure_of_another_matplotlib_is_the_same_figure():
    """The comparison of the report's figures: another matplotlib version (written in the
    PNG) with the same picture passes; the same version with other bytes, or another picture,
    fails."""
    import io

    import matplotlib.pyplot as plt

    def png(y, software):
        fig, ax = plt.subplots(figsize=(4, 3))
        ax.plot([0, 1, 2], y)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=80, metadata={"Software": software})
        plt.close(fig)
        return buf.getvalue()

    here = png([0, 1, 0], "Matplotlib version1.0")
    assert _same_figure(here, png([0, 1, 0], "Matplotlib version1.0"))
    assert _same_figure(png([0, 1, 0], "Matplotlib version9.9"), here)
    assert not _same_figure(png([0, 1, 1e-3], "Matplotlib version1.0"), here)  # same version: exact
    assert not _same_figure(png([1, 0, 1], "Matplotlib version9.9"), here)  # another curve
    html = '<p>1.234</p><img src="data:image/png;base64,{}">'
    import base64

    page = html.format(base64.b64encode(here).decode()).encode()
    other = html.format(base64.b64encode(png([0, 1, 0], "Matplotlib version9.9")).decode()).encode()
    assert _same_report_file(other, page, "index.html")
    assert not _same_report_file(other.replace(b"1.234", b"1.235"), page, "index.html")


def test_paper_report_rerun_leaves_the_committed_files_unchanged(tmp_path):
    from covana.report.paper import RUNTIME_FILE, paper_report

    committed = subprocess.run(["git", "ls-files", "reports/paper"], cwd=ROOT, capture_output=True, text=True)
    files = [Path(p).name for p in committed.stdout.split()]
    if committed.returncode != 0 or not files:
        pytest.skip("not a git checkout with reports/paper committed")
    out = paper_report(tmp_path / "paper", progress=False)
    written = sorted(p.name for p in out.iterdir())
    assert sorted(files + [RUNTIME_FILE]) == written  # nothing else, nothing missing
    changed = [f for f in files
               if not _same_report_file((out / f).read_bytes(), (ROOT / "reports" / "paper" / f).read_bytes(), f)]
    assert changed == []
    assert "| step | seconds |" in (out / RUNTIME_FILE).read_text(encoding="utf-8")
    assert "seconds" not in _table((out / "index.html").read_text(encoding="utf-8"), "table-runtime")[0]
    ignored = subprocess.run(["git", "check-ignore", "-q", f"reports/paper/{RUNTIME_FILE}"], cwd=ROOT)
    assert ignored.returncode == 0, f"reports/paper/{RUNTIME_FILE} is not git-ignored"
