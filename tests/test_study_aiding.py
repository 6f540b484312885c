"""Study files with aiding: per study and per scenario, sweeps and allocations with the
filter's design held, check/allocate/report of examples/study-gnss-outage.toml."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from covana.aided.aiding import load_aiding
from covana.aided.closed_loop import AidedAnalysis, analyse_aided
from covana.errors import CovanaError
from covana.studies.study import load_study, study_from_dict

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
GNSS = str(EXAMPLES / "aiding-gnss-outage.toml")


def _study(**extra):
    d = {"scenarios": [{"ref": "flight", "label": "aided"}, {"ref": "flight", "label": "free", "aiding": "none"}],
         "times_s": [300, 360], "sensors": ["nav-rlg"], "aiding": GNSS}
    d.update(extra)
    return study_from_dict(d, source="<test>", folder=EXAMPLES)


def test_study_and_scenario_aiding():
    st = _study()
    assert st.aiding["aided"].name == "gnss-1hz-outage" and st.aiding["free"] is None
    a, f = st.analysis("aided", "nav-rlg"), st.analysis("free", "nav-rlg")
    assert isinstance(a, AidedAnalysis) and not isinstance(f, AidedAnalysis)
    # aiding bounds the error: at 300 s (GNSS on) the filtered error is far below the free one
    assert a.sigma().horiz_m.iloc[0] < 0.05 * f.sigma().horiz_m.iloc[0]  # 0.65 m against 34 m (nav-rlg)
    direct = analyse_aided(st.path("aided"), st.sensors["nav-rlg"], load_aiding(GNSS), times_s=[300, 360],
                           baro=st.baro(st.path("aided")))
    np.testing.assert_allclose(a.sigma().horiz_m, direct.sigma().horiz_m, rtol=1e-12)


def test_scenario_aiding_errors_name_the_key(tmp_path):
    with pytest.raises(CovanaError, match=r"^<test>: scenarios\[0\]\.aiding: aiding file .*does not exist"):
        study_from_dict({"scenarios": [{"ref": "flight", "aiding": "nope.toml"}], "sensors": ["nav-rlg"]},
                        source="<test>", folder=tmp_path)
    with pytest.raises(CovanaError, match=r"^<test>: aiding: expected the path of an aiding file"):
        study_from_dict({"scenarios": ["flight"], "sensors": ["nav-rlg"], "aiding": 3}, source="<test>",
                        folder=tmp_path)


@pytest.mark.parametrize("term, values", [
    ("gyro.mass_unbalance", [0.5, 3.0]),  # absent from nav-rlg: a reference sensor at 1 deg/h/g
    ("gyro.arw", [0.001, 0.01]),          # present and white: in the filter's process noise
])
def test_sweep_holds_the_filter_design(term, values):
    """Every sweep point equals a direct analysis of the swept sensor with the filter designed
    for the study's sensor (its tuning held): exact, as the gains are fixed."""
    from covana.studies.terms import with_isotropic
    from covana.studies.trade import sweep

    st = _study()
    sensor = st.sensors["nav-rlg"]
    path = st.path("aided")
    baro = st.baro(path)
    aiding = load_aiding(GNSS)
    df = sweep(path, sensor, term, values, quantity="horiz_m", time_s=360.0, baro=baro, aiding=aiding,
               analysis=st.analysis("aided", "nav-rlg"))
    for v, got in zip(values, df["error"]):
        s_v = with_isotropic(sensor, term, v)
        want = analyse_aided(path, s_v, aiding.designed_for(sensor), times_s=[360.0], baro=baro).sigma().horiz_m[0]
        assert got == pytest.approx(want, rel=1e-8)
        if term == "gyro.arw":
            # a filter re-tuned for the swept ARW (its process noise) gives another answer
            retuned = analyse_aided(path, s_v, aiding, times_s=[360.0], baro=baro).sigma().horiz_m[0]
            assert abs(retuned / want - 1) > 1e-3


def _run(*args):
    return subprocess.run([sys.executable, "-m", "covana", *args], capture_output=True, text=True, timeout=600)


def test_gnss_outage_study_check_and_allocate():
    study = str(EXAMPLES / "study-gnss-outage.toml")
    r = _run("check", study, "--format", "csv")
    assert r.returncode == 1, r.stderr  # only nav-rlg meets 10 m CEP95 at the outage's end
    import io

    import pandas as pd

    df = pd.read_csv(io.StringIO(r.stdout))
    assert set(df[df.passed].sensor) == {"nav-rlg"}
    r = _run("allocate", study)
    assert r.returncode == 0, r.stderr
    assert "every requirement met: yes" in r.stdout and "tight (a bound within 0.001 of its limit): yes" in r.stdout


def test_report_shows_the_aided_history_and_the_outage(tmp_path):
    study = tmp_path / "s.toml"
    study.write_text(f'scenarios = [{{ ref = "flight", label = "flight-gnss", aiding = "{GNSS}" }}]\n'
                     'times_s = [300, 360]\nsensors = ["nav-rlg"]\n')
    out = tmp_path / "rep"
    r = _run("report", str(study), "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert (out / "fig-1-flight-gnss-aided-history.png").stat().st_size > 20000
    md = (out / "README.md").read_text()
    assert "drift over each outage" in md and "(300, 360] s" in md and "aiding.gnss_position" in md
    st = load_study(study)
    a = st.analysis("flight-gnss", "nav-rlg")
    h = a.sigma().set_index("time_s").horiz_m
    # the outage table's numbers are the analysis's (4 significant figures in the page)
    assert f"{h[360.0]:.4g}" in md or f"{h[360.0]:.3g}" in md


def test_coinciding_design_curves_show_both_colours():
    """Two filters that differ only in a term they estimate quickly (the gyro bias prior,
    15 vs 25 deg/h, of fog-910 and dtg-t100 with the same accelerometers) believe nearly
    the same after the first minute: their dashed design curves are drawn with the same
    dash and gap but offset by one dash, so where they coincide both colours show."""
    from covana.aided.aiding import load_aiding
    from covana.aided.closed_loop import analyse_aided
    from covana.nav.strapdown import BaroLoop
    from covana.nav.trajectory import load_path
    from covana.report.aided_figures import fig_aided_history, history_times
    from covana.sensors.catalogue import load_sensor

    path = load_path("flight")
    aiding = load_aiding(EXAMPLES / "aiding-gnss-outage.toml")
    times = history_times(path.duration_s, aiding)[::4]
    baro = BaroLoop.at_path_start(path, 100.0)
    analyses = {s: analyse_aided(path, load_sensor(s), aiding, times_s=times, baro=baro)
                for s in ("fog-910", "dtg-t100")}
    a, b = (analyses[s].design_sigma().horiz_m.to_numpy() for s in analyses)
    late = times >= 100.0
    assert np.all(np.abs(a - b)[late] <= 0.02 * a[late])  # the case really coincides
    fig = fig_aided_history(analyses, title="t")
    lines = {ln.get_label(): ln for ln in fig.axes[0].get_lines()}
    fog, dtg = lines["fog-910: design"], lines["dtg-t100: design"]
    (o1, seq1), (o2, seq2) = fog._unscaled_dash_pattern, dtg._unscaled_dash_pattern
    assert list(seq1) == list(seq2) and seq1[0] == seq1[1]  # one dash, one gap of the same length
    assert abs(o2 - o1) == seq1[0]  # offset by one dash: the gaps of one are the dashes of the other
