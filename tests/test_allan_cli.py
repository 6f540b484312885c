"""``covana allan`` through covana.app.cli.main: model tables, JSON records, plots, the fit, bad input."""

import json
import math

import numpy as np
import pandas as pd
import pytest

from covana.app.cli import main
from covana.sensors import allan, load_sensor

DEG_PER_H = math.pi / 180 / 3600
UG = 1e-6 * 9.80665


def _run(argv) -> int:
    """main's status, also for argparse's refusals (which exit)."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


def _sensor_file(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('name = "two-term"\n[gyro]\narw = "0.1 deg/sqrt(h)"\nrrw = "0.5 deg/h/sqrt(h)"\n'
                 'bias_instability = "1 deg/h"\n[accel]\nvrw = "60 ug/sqrt(Hz)"\n', encoding="utf-8")
    return p


def test_model_json_records_and_total(tmp_path, capsys):
    assert main(["allan", str(_sensor_file(tmp_path)), "--format", "json", "--tau-max-s", "1e3"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert all(set(r) == {"sensor", "axis", "term", "tau_s", "adev", "unit"} for r in rows)
    assert {r["unit"] for r in rows if r["sensor"] == "gyro"} == {"deg/h"}
    assert {r["unit"] for r in rows if r["sensor"] == "accel"} == {"ug"}
    df = pd.DataFrame(rows)
    assert df.tau_s.min() == pytest.approx(0.01) and df.tau_s.max() == pytest.approx(1e3)
    gx = df[(df.sensor == "gyro") & (df.axis == "z")]
    assert set(gx.term) == {"arw", "rrw", "bias_instability", "total"}
    wide = gx.pivot(index="tau_s", columns="term", values="adev")
    # total is the root sum of the terms' Allan variances
    np.testing.assert_allclose(wide.total ** 2, wide.arw ** 2 + wide.rrw ** 2 + wide.bias_instability ** 2, rtol=1e-9)
    # ARW 0.1 deg/sqrt(h) = 6 deg/h/sqrt(Hz): ADEV 6 / sqrt(tau) deg/h (independent unit arithmetic)
    np.testing.assert_allclose(wide.arw, 6.0 / np.sqrt(wide.index), rtol=1e-9)
    # RRW 0.5 deg/h/sqrt(h): K sqrt(tau / 3) with tau in h
    np.testing.assert_allclose(wide.rrw, 0.5 * np.sqrt(wide.index / 3600 / 3), rtol=1e-9)
    # bias instability 1 deg/h: floor 0.664 deg/h within 10 % over 1 - 1e3 s
    band = wide.bias_instability[(wide.index >= 1) & (wide.index <= 1e3)]
    assert np.all(np.abs(band / 0.6643 - 1) < 0.10)
    ax = df[(df.sensor == "accel") & (df.term == "vrw")]
    np.testing.assert_allclose(ax.adev, 60 / np.sqrt(ax.tau_s), rtol=1e-9)


def test_model_table_and_plot(tmp_path, capsys):
    png = tmp_path / "a.png"
    assert main(["allan", "dtg-t100", "--plot", str(png), "--rate-hz", "10"]) == 0
    out = capsys.readouterr().out
    assert "gyro x, deg/h" in out and "accel z, ug" in out and "total" in out and f"wrote {png}" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the catalogue sensor's total at 0.1 s (first row at --rate-hz 10) from the closed forms
    from covana.sensors.sources import SourceSet
    want = allan.model_adev(SourceSet(load_sensor("dtg-t100")).noise, [0.1])[0]["total"][0] / DEG_PER_H
    first = out.split("gyro x, deg/h\n")[1].splitlines()[1].split()
    assert float(first[0]) == pytest.approx(0.1) and float(first[-1]) == pytest.approx(want, rel=1e-3)


@pytest.mark.parametrize("argv, words", [
    (["allan", "no-such-imu"], "unknown catalogue name"),
    (["allan"], "expected SENSOR"),
    (["allan", "dtg-t100", "--out", "x.toml"], "--out: only with --fit"),
    (["allan", "dtg-t100", "--rate-hz", "-1"], "--rate-hz"),
    (["allan", "dtg-t100", "--rate-hz", "1", "--tau-max-s", "0.5"], "--tau-max-s"),
    (["allan", "dtg-t100", "--plot", "x.nope"], "--plot"),
    (["allan", "--fit", "log.csv"], "--out: required with --fit"),
])
def test_bad_input_one_line_exit_2(tmp_path, monkeypatch, capsys, argv, words):
    monkeypatch.chdir(tmp_path)
    assert _run(argv) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and "\n" not in err


def _log(tmp_path, n=200_000, seed=4):
    rng = np.random.default_rng(seed)
    dt = 0.01
    N = 0.1 * DEG_PER_H * 60  # 0.1 deg/sqrt(h) in rad/sqrt(s)
    V = 60 * UG               # 60 ug/sqrt(Hz)
    d = {"time_s": np.round(np.arange(n) * dt, 6)}
    for a in "xyz":
        d[f"w{a}_radps"] = N / np.sqrt(dt) * rng.standard_normal(n)
        d[f"dv_{a}_mps"] = V / np.sqrt(dt) * rng.standard_normal(n) * dt
    p = tmp_path / "log.csv"
    pd.DataFrame(d).to_csv(p, index=False, float_format="%.9g")
    return p


def test_fit_json_file_and_plot(tmp_path, capsys):
    log, out, png = _log(tmp_path), tmp_path / "fitted.toml", tmp_path / "fit.png"
    assert main(["allan", "--fit", str(log), "--out", str(out), "--plot", str(png), "--format", "json"]) == 0
    cap = capsys.readouterr()
    rows = json.loads(cap.out)
    assert f"wrote {out}" in cap.err
    keys = {"sensor", "axis", "term", "value", "unit", "ci_low", "ci_high"}
    assert all(keys <= set(r) for r in rows)
    units = {(r["sensor"], r["term"]): r["unit"] for r in rows}
    assert units == {("gyro", "arw"): "deg/sqrt(h)", ("gyro", "bias_instability"): "deg/h",
                     ("gyro", "rrw"): "deg/h/sqrt(h)", ("accel", "vrw"): "ug/sqrt(Hz)",
                     ("accel", "bias_instability"): "ug", ("accel", "acc_rw"): "ug/sqrt(h)"}
    by = {(r["sensor"], r["axis"], r["term"]): r for r in rows}
    for a in "xyz":
        arw, vrw = by[("gyro", a, "arw")], by[("accel", a, "vrw")]
        assert arw["value"] == pytest.approx(0.1, rel=0.02) and arw["ci_low"] <= arw["value"] <= arw["ci_high"]
        assert vrw["value"] == pytest.approx(60, rel=0.02)
        assert by[("gyro", a, "rrw")]["value"] is None  # a white-only 2000 s log: not resolved, not invented
    assert png.read_bytes()[:4] == b"\x89PNG"
    sensor = load_sensor(out)  # the fitted file loads and gives the fitted densities
    from covana.sensors.sources import SourceSet
    noise = {s.source: s for s in SourceSet(sensor).noise}
    assert noise["gyro.arw"].sigma[0] == pytest.approx(by[("gyro", "x", "arw")]["value"] * DEG_PER_H * 60, rel=1e-5)
    assert noise["accel.vrw"].sigma[2] == pytest.approx(by[("accel", "z", "vrw")]["value"] * UG, rel=1e-5)
    assert "gyro.rrw" not in noise


def test_fit_table_and_bad_fit_warning(tmp_path, capsys):
    log, out = _log(tmp_path), tmp_path / "f.toml"
    assert main(["allan", "--fit", str(log), "--out", str(out), "--terms", "rrw"]) == 0
    cap = capsys.readouterr()
    assert "rrw" in cap.out and f"wrote {out}" in cap.out
    assert "bad fit, reduced chi-square" in cap.err  # white data fitted as a random walk


@pytest.mark.parametrize("mutate, words", [
    (lambda d: d.assign(time_s=d.time_s * np.where(d.index > 100, 1.5, 1.0)), "non-uniform time"),
    (lambda d: d.assign(wz_radps=d.wz_radps.where(d.index != 3, np.nan)), "wz_radps: expected a finite number at row 5"),
    (lambda d: d.head(20), "expected at least 100"),
])
def test_fit_bad_log_exit_2(tmp_path, capsys, mutate, words):
    p = _log(tmp_path, n=1000)
    pd.read_csv(p).pipe(mutate).to_csv(p, index=False)
    assert main(["allan", "--fit", str(p), "--out", str(tmp_path / "f.toml")]) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and "\n" not in err
    assert not (tmp_path / "f.toml").exists()


def test_fit_unknown_term_exit_2(tmp_path, capsys):
    assert main(["allan", "--fit", str(_log(tmp_path, n=1000)), "--out", str(tmp_path / "f.toml"),
                 "--terms", "arw,gm"]) == 2
    assert "--terms: unknown term 'gm'" in capsys.readouterr().err


def test_fit_bad_plot_leaves_out_untouched(tmp_path, capsys):
    out = tmp_path / "f.toml"
    out.write_text("earlier", encoding="utf-8")
    assert main(["allan", "--fit", str(_log(tmp_path, n=1000)), "--out", str(out), "--plot", str(tmp_path / "x.nope")]) == 2
    assert "--plot" in capsys.readouterr().err
    assert out.read_text(encoding="utf-8") == "earlier"


def test_fit_gauss_markov_term_to_a_sensor_file(tmp_path, capsys):
    rng = np.random.default_rng(11)
    n, dt, sigma, tau_c = 400_000, 0.01, 2.0 * DEG_PER_H, 20.0
    phi = np.exp(-dt / tau_c)
    from scipy.signal import lfilter
    gm, _ = lfilter([1.0], [1.0, -phi], sigma * np.sqrt(1 - phi ** 2) * rng.standard_normal(n),
                    zi=[phi * sigma * rng.standard_normal()])
    df = pd.DataFrame({"time_s": np.round(np.arange(n) * dt, 6),
                       "wy_radps": 0.05 * DEG_PER_H * 60 / np.sqrt(dt) * rng.standard_normal(n) + gm})
    log = tmp_path / "gm.csv"
    df.to_csv(log, index=False, float_format="%.9g")
    out = tmp_path / "gm.toml"
    assert main(["allan", "--fit", str(log), "--out", str(out), "--terms", "arw,gauss_markov", "--format", "json"]) == 0
    rec = {r["term"]: r for r in json.loads(capsys.readouterr().out)}
    gmr = rec["gauss_markov"]
    assert gmr["unit"] == "deg/h" and gmr["value"] == pytest.approx(2.0, rel=0.2)
    assert gmr["tau_s"] == pytest.approx(tau_c, rel=0.5)
    from covana.sensors.sources import SourceSet
    noise = [s for s in SourceSet(load_sensor(out)).noise if s.model == "gauss-markov"]
    assert len(noise) == 1 and noise[0].tau_s == pytest.approx(gmr["tau_s"], rel=1e-5)
    np.testing.assert_allclose(noise[0].sigma, [0.0, gmr["value"] * DEG_PER_H, 0.0], rtol=1e-5)


# -- issue 17: refusals before any work, the table's width, a log to try the fit on ------------------
@pytest.mark.parametrize("argv, words", [
    (["allan", "tactical-mems", "--rate-hz", "1e300", "--tau-max-s", "1e300"], "--rate-hz: expected a number within (0, 1e+06] Hz"),
    (["allan", "tactical-mems", "--tau-max-s", "1e300"], "--tau-max-s: expected a number within (0, 1e+12] s"),
    (["allan", "tactical-mems", "--simulate-log", "x.csv", "--duration-s", "1e300"], "--duration-s"),
    (["allan", "tactical-mems", "--simulate-log", "x.csv", "--duration-s", "5"], "at least 1000"),
    (["allan", "tactical-mems", "--seed", "3"], "--seed: only with --simulate-log"),
    (["allan", "--fit", "log.csv", "--out", "f.toml", "--simulate-log", "x.csv"], "--fit: not with --simulate-log"),
])
def test_out_of_range_options_exit_2_before_any_work(tmp_path, monkeypatch, capsys, argv, words):
    monkeypatch.chdir(tmp_path)
    assert _run(argv) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and "\n" not in err and "internal error" not in err
    assert not (tmp_path / "x.csv").exists()


def test_log_with_a_huge_time_step_exit_2_naming_file_column_and_range(tmp_path, capsys):
    p = tmp_path / "huge.csv"
    n = 200
    pd.DataFrame({"time_s": np.arange(n) * 1e300, "wx_radps": np.random.default_rng(0).standard_normal(n)}).to_csv(p, index=False)
    assert main(["allan", "--fit", str(p), "--out", str(tmp_path / "f.toml")]) == 2
    err = capsys.readouterr().err.strip()
    assert str(p) in err and "time_s" in err and "1e+300 s" in err and "[1e-06, 10000] s" in err, err
    assert "\n" not in err


@pytest.mark.parametrize("columns", [80, 120])
def test_fit_table_fits_the_terminal_and_shows_no_none(tmp_path, monkeypatch, capsys, columns):
    monkeypatch.setenv("COLUMNS", str(columns))
    assert main(["allan", "--fit", str(_log(tmp_path)), "--out", str(tmp_path / "f.toml")]) == 0
    out = capsys.readouterr().out
    # "wrote <path>" prints the path whole (to be copied), however long pytest's tmp_path is
    # (pytest-xdist adds popen-gw0/); every other line fits
    wide = [ln for ln in out.splitlines() if len(ln) > columns and not ln.startswith("wrote ")]
    assert not wide, wide
    assert "None" not in out and "nan" not in out
    assert "up to" in out and "not resolved" in out  # the white-only log's rrw: its bound and why


@pytest.mark.parametrize("rate", [pytest.param("10", id="10Hz"), pytest.param("100", id="100Hz", marks=pytest.mark.slow)])
def test_simulated_log_fits_back_to_the_sensor(tmp_path, capsys, rate):
    """covana allan tactical-mems --simulate-log (10800 s; 10 Hz by default to keep the test lean,
    the README's 100 Hz under -m slow): fitting it gives back the sensor file's ARW, bias
    instability and RRW within the fit's 95 % intervals (an unresolved RRW: its upper bound at
    least the truth), per axis and sensor type."""
    log, out = tmp_path / "log.csv", tmp_path / "fitted.toml"
    assert main(["allan", "tactical-mems", "--simulate-log", str(log), "--duration-s", "10800",
                 "--rate-hz", rate, "--seed", "1"]) == 0
    assert f"wrote {log}" in capsys.readouterr().out
    df = pd.read_csv(log)
    assert len(df) == 10800 * int(rate) and list(df.columns)[:2] == ["time_s", "dtheta_x_rad"]
    assert main(["allan", "--fit", str(log), "--out", str(out), "--format", "json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    # the datasheet of covana/data/sensor-tactical-mems.toml, in the fit's units
    truth = {("gyro", "arw"): 0.15, ("gyro", "bias_instability"): 1.0, ("gyro", "rrw"): 0.5,
             ("accel", "vrw"): 60.0, ("accel", "bias_instability"): 20.0, ("accel", "acc_rw"): 10.0}
    assert len(rows) == 18
    for r in rows:
        want = truth[(r["sensor"], r["term"])]
        assert r["ci_low"] <= want <= r["ci_high"], r
        if r["term"] in ("arw", "vrw"):
            assert r["value"] == pytest.approx(want, rel=0.02)
    # the same seed writes the same log
    again = tmp_path / "again.csv"
    assert main(["allan", "tactical-mems", "--simulate-log", str(again), "--duration-s", "10800",
                 "--rate-hz", rate, "--seed", "1"]) == 0
    assert again.read_bytes() == log.read_bytes()
