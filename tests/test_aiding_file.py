"""Aiding files: what they accept, what they refuse (one line naming the key), and the
`--aiding` option of budget, response and propagate."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from covana.aided.aiding import aiding_from_dict, load_aiding
from covana.aided.measurements.base import Schedule
from covana.errors import CovanaError

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
GNSS = {"type": "gnss_position", "sigma": ["2 m", "2 m", "4 m"], "rate": "1 Hz"}


def _aiding(*ms, **filt):
    d = {"measurement": list(ms)}
    if filt:
        d["filter"] = filt
    return aiding_from_dict(d)


def test_units_and_defaults():
    a = _aiding({**GNSS, "sigma_assumed": "100 cm"}, {"type": "heading", "sigma": "0.5 deg", "rate": "2 Hz"})
    g, h = a.measurements
    np.testing.assert_allclose(g.sigma, [2, 2, 4])
    np.testing.assert_allclose(g.sigma_assumed, [1, 1, 1])
    np.testing.assert_allclose(h.sigma, [np.radians(0.5)], rtol=1e-12)
    assert h.sigma_assumed[0] == h.sigma[0]  # default: the truth
    assert g.source == "aiding.gnss_position" and a.max_rate_hz == 2.0
    # two of one type get distinct names
    b = _aiding(GNSS, GNSS)
    assert [m.label for m in b.measurements] == ["gnss_position", "gnss_position[1]"]


def test_schedule_outage_is_half_open_and_during_closed():
    t = Schedule(rate_hz=1.0, outages=((300.0, 360.0),)).times(600.0)
    assert 300.0 in t and 360.0 not in t and 361.0 in t and not np.any((t > 300) & (t <= 360))
    t = Schedule(rate_hz=10.0, during=((0.0, 120.0),)).times(600.0)
    assert t[0] == pytest.approx(0.1) and t[-1] == pytest.approx(120.0) and len(t) == 1200
    t = Schedule(times_s=(10.0, 20.0)).times(30.0)
    np.testing.assert_array_equal(t, [10.0, 20.0])


@pytest.mark.parametrize("d, key", [
    ({"measurement": [{"type": "loran", "sigma": "1 m", "rate": "1 Hz"}]}, "measurement[0].type"),
    ({"measurement": [{**GNSS, "sigma": "0 m"}]}, "measurement[0].sigma"),
    ({"measurement": [{**GNSS, "sigma": "2 m/s"}]}, "measurement[0].sigma"),
    ({"measurement": [{**GNSS, "sigma": ["1 m", "2 m"]}]}, "measurement[0].sigma"),
    ({"measurement": [{**GNSS, "rate": "-1 Hz"}]}, "measurement[0].rate"),
    ({"measurement": [{**GNSS, "rate": "1 m"}]}, "measurement[0].rate"),
    ({"measurement": [{k: v for k, v in GNSS.items() if k != "rate"}]}, "measurement[0].rate"),
    ({"measurement": [{**GNSS, "outages": [[360, 300]]}]}, "measurement[0].outages[0]"),
    ({"measurement": [{**GNSS, "outages": [300, 360]}]}, "measurement[0].outages[0]"),
    ({"measurement": [{**GNSS, "colour": "red"}]}, "measurement[0].colour"),
    ({"measurement": [{"type": "zupt", "sigma": "0.01 m/s", "rate": "1 Hz", "tau": "10 s"}]},
     "measurement[0].tau"),
    ({"measurement": [{"type": "position_fix", "sigma": "5 m", "rate": "1 Hz"}]}, "measurement[0].rate"),
    ({"measurement": [{"type": "position_fix", "sigma": "5 m", "times": [10, 10]}]}, "measurement[0].times"),
    ({"measurement": []}, "measurement"),
    ({"measurement": [GNSS], "filter": {"estimate": "gyro.bias"}}, "filter.estimate"),
    ({"measurement": [GNSS], "filter": {"assumed": {"magnetometer": {}}}}, "filter.assumed.magnetometer"),
    ({"measurement": [GNSS], "extra": 1}, "extra"),
])
def test_refused_naming_the_key(d, key):
    with pytest.raises(CovanaError) as e:
        aiding_from_dict(d)
    assert str(e.value).startswith(key), str(e.value)
    assert "\n" not in str(e.value)


def _run(*args):
    return subprocess.run([sys.executable, "-m", "covana", *args], capture_output=True, text=True, timeout=300)


def _write(tmp_path, text, name="a.toml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


@pytest.mark.parametrize("text, scenario, needle", [
    ('[[measurement]]\ntype = "gnss_position"\nsigma = "2 m"\nrate = "1 Hz"\n[filter]\nestimate = ["gyro.turbo"]\n',
     "flight", "filter.estimate: cannot estimate 'gyro.turbo'"),
    ('[[measurement]]\ntype = "gnss_position"\nsigma = "2 m"\nrate = "1 Hz"\n[filter]\n'
     'estimate = ["gyro.bias_instability"]\n', "flight", "Gauss-Markov processes"),
    ('[[measurement]]\ntype = "gnss_position"\nsigma = "2 m"\nrate = "1 Hz"\noutages = [[300, 900]]\n',
     "flight", "measurement[0] (gnss_position).outages: expected intervals within the path's 0..600 s"),
    ('[[measurement]]\ntype = "zupt"\nsigma = "0.01 m/s"\nrate = "1 Hz"\n', "flight", "a zupt needs the vehicle at rest"),
    ('[[measurement]]\ntype = "gnss_position"\nsigma = "2 m"\nrate = "100 Hz"\n', "flight",
     "rate 100 Hz is above the model's"),
    ('[[measurement]]\ntype = "gnss_position"\nsigma = "2 m"\nrate = "1 Hz"\n[filter.assumed]\n'
     'gyro = { bias = "2 m" }\n', "flight", "filter.assumed: gyro.bias"),
    ('[[measurement]]\ntype = "gnss_position"\nsigma = 2 m\n', "flight", "not a valid TOML file"),
])
def test_cli_refuses_with_one_line_and_exit_2(tmp_path, text, scenario, needle):
    r = _run("budget", scenario, "--imu", "tactical-mems", "--times", "100", "--aiding", _write(tmp_path, text))
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("covana: error")]
    assert len(lines) == 1 and needle in lines[0], r.stderr
    assert "Traceback" not in r.stderr


def test_missing_aiding_file(tmp_path):
    r = _run("budget", "flight", "--imu", "dtg-t100", "--times", "100", "--aiding", str(tmp_path / "no.toml"))
    assert r.returncode == 2 and "--aiding: aiding file" in r.stderr and "does not exist" in r.stderr


@pytest.mark.parametrize("name", ["aiding-gnss-outage.toml", "aiding-zupt-alignment.toml",
                                  "aiding-gnss-heading.toml"])
def test_examples_load(name):
    a = load_aiding(EXAMPLES / name)
    assert a.measurements and a.filter.estimate == ("gyro.bias", "accel.bias")


def test_budget_has_design_and_ratio_rows_and_aiding_source():
    import io

    import pandas as pd

    r = _run("budget", "flight", "--imu", "nav-rlg", "--times", "300,360", "--format", "csv",
             "--aiding", str(EXAMPLES / "aiding-gnss-outage.toml"))
    assert r.returncode == 0, r.stderr
    df = pd.read_csv(io.StringIO(r.stdout))
    assert {"aiding.gnss_position", "total", "design", "ratio"} <= set(df.source)
    assert "gyro.bias.x_deg_per_h" in set(df.quantity)
    tot = df[(df.source == "total") & (df.quantity == "horiz_m")].set_index("time_s").sigma
    des = df[(df.source == "design") & (df.quantity == "horiz_m")].set_index("time_s").sigma
    rat = df[(df.source == "ratio") & (df.quantity == "horiz_m")].set_index("time_s").sigma
    np.testing.assert_allclose(rat, tot / des, rtol=1e-5)  # csv's 6 significant digits
    # the outage: 60 s without GNSS grows the error
    assert tot[360.0] > 1.5 * tot[300.0]  # 60 s of drift (nav-rlg: 0.65 m -> 1.56 m)


def test_propagate_writes_true_design_and_ratio(tmp_path):
    import pandas as pd

    out = tmp_path / "h.csv"
    r = _run("propagate", "flight", "--imu", "nav-rlg", "--every-s", "0.5", "--out", str(out),
             "--aiding", str(EXAMPLES / "aiding-gnss-outage.toml"))
    assert r.returncode == 0, r.stderr
    df = pd.read_csv(out)
    assert {"pos_n_m", "design_pos_n_m", "ratio_pos_n_m"} <= set(df.columns)
    # the saw-tooth: at the half seconds (between fixes) the error is above the fixes' on either side
    t = df.time_s.to_numpy()
    s = df.pos_n_m.to_numpy()
    k = np.flatnonzero((t > 100) & (t < 200) & (np.abs(t % 1 - 0.5) < 1e-9))
    assert np.all(s[k] > s[k - 1]) and np.all(s[k] > s[k + 1])


def test_validate_with_aiding_runs_the_filter_in_the_loop():
    """`validate --aiding`: a small EKF-in-the-loop campaign, consistent with the true covariance
    (the statistics are proven in tests/test_montecarlo_aided.py); the table shows the design
    sigma beside it, and the JSON carries both."""
    import json

    r = _run("validate", "flight", "--imu", "nav-rlg", "--runs", "12", "--times", "300,360", "--rate-hz", "25",
             "--workers", "1", "--format", "json", "--aiding", str(EXAMPLES / "aiding-gnss-outage.toml"))
    assert r.returncode == 0, r.stderr
    recs = json.loads(r.stdout)
    q = {(x["quantity"], x["time_s"]): x for x in recs}
    assert q[("pos_n_m", 360.0)]["consistent"] and q[("pos_n_m", 360.0)]["design_sigma"] > 0
    assert ("gyro.bias.x_deg_per_h", 300.0) in q


def test_validate_aiding_names_an_unreachable_scheduler(tmp_path):
    r = _run("validate", "flight", "--imu", "nav-rlg", "--runs", "4", "--times", "300", "--rate-hz", "25",
             "--scheduler", "tcp://127.0.0.1:9", "--scheduler-timeout-s", "2",
             "--aiding", str(EXAMPLES / "aiding-gnss-outage.toml"))
    assert r.returncode == 2 and "--scheduler: could not reach the Dask scheduler" in r.stderr, r.stderr


# lean by default: 30 runs (two chunks, of 25 and 5) to 100 s; the former 40 runs to 300 s is slow
@pytest.mark.parametrize("times, runs", [([50.0, 100.0], 30),
                                         pytest.param([100.0, 300.0], 40, marks=pytest.mark.slow)])
def test_aided_campaign_on_dask_equals_local_processes(times, runs):
    """The same seed on a Dask cluster gives the same numbers as local processes (the
    chunks' seeds do not depend on where they run)."""
    from distributed import Client, LocalCluster

    from covana.montecarlo.aided_campaign import run_aided_campaign

    aiding = load_aiding(EXAMPLES / "aiding-gnss-outage.toml")
    kw = dict(seed=5, rate_hz=25.0)
    local = run_aided_campaign("flight", "nav-rlg", aiding, times, runs, workers=1, **kw)
    assert local.info["chunks"] == 2
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with Client(cluster) as client:
            on_dask = run_aided_campaign("flight", "nav-rlg", aiding, times, runs, scheduler=client, **kw)
    # exact: the same code on the same machine computes the same seeded chunks, only in other
    # processes (numbers from another machine would need a tolerance)
    for q, v in local.errors.items():
        np.testing.assert_array_equal(on_dask.errors[q], v)


def test_fuzz_aiding_tables_fail_only_with_covana_errors():
    """Random aiding tables (wrong types, units, shapes, keys, intervals) either load or fail
    with a one-line CovanaError: never another exception, never a traceback-worthy bug."""
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    scalar = st.one_of(st.none(), st.booleans(), st.integers(-10, 10), st.floats(allow_nan=True),
                       st.sampled_from(["2 m", "0 m", "-1 m", "1 Hz", "0.5 deg", "1e400 m", "nan m", "3 m/s",
                                        "10 s", "", "abc", "2 m/s/s"]))
    value = st.one_of(scalar, st.lists(scalar, max_size=4), st.lists(st.lists(scalar, max_size=3), max_size=3),
                      st.dictionaries(st.sampled_from(["sigma", "x"]), scalar, max_size=2))
    keys = st.sampled_from(["type", "sigma", "sigma_assumed", "tau", "rate", "times", "during", "outages", "bogus"])
    types = st.one_of(st.sampled_from(["gnss_position", "gnss_velocity", "zupt", "baro_altitude", "heading",
                                       "position_fix", "loran"]), value)
    meas = st.builds(lambda t, extra: {"type": t, **extra}, types, st.dictionaries(keys, value, max_size=5))
    filt = st.dictionaries(st.sampled_from(["estimate", "assumed", "x"]),
                           st.one_of(value, st.dictionaries(st.sampled_from(["gyro", "accel", "mag"]),
                                                            st.dictionaries(st.sampled_from(["bias"]), scalar),
                                                            max_size=2)), max_size=2)
    table = st.fixed_dictionaries({"measurement": st.one_of(st.lists(meas, max_size=3), value)},
                                  optional={"filter": filt, "name": scalar})

    @settings(max_examples=1000, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.too_slow])
    @given(table)
    def check(d):
        try:
            a = aiding_from_dict(d)
        except CovanaError as exc:
            assert "\n" not in str(exc) and str(exc)
            return
        for m in a.measurements:  # a loaded file gives a usable schedule on a 600 s path, or a clear error
            try:
                t = m.schedule.times(600.0, where=m.where)
            except CovanaError:
                continue
            assert np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)
            assert np.all(m.sigma > 0) and np.all(np.isfinite(m.sigma))

    check()
