"""The covana command: columns, exit codes and one-line errors."""

import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from covana.app.cli import TRAJECTORY_COLUMNS, main


def run(*args):
    """Run the CLI in a subprocess (as a user would), return (code, stdout, stderr)."""
    p = subprocess.run([sys.executable, "-m", "covana.app.cli", *args], capture_output=True, text=True)
    return p.returncode, p.stdout, p.stderr


def test_trajectory_csv_columns_and_values(tmp_path):
    out = tmp_path / "flight.csv"
    assert main(["trajectory", "flight", "--rate-hz", "10", "--out", str(out)]) == 0
    df = pd.read_csv(out)
    assert tuple(df.columns) == TRAJECTORY_COLUMNS
    assert df.time_s.iloc[-1] == pytest.approx(600.0)
    assert len(df) == 6001
    # at rest on the pad: f_b = (0, 0, -g) and the heading is north
    from covana.nav.earth import WGS84

    assert df.fz_mps2.iloc[0] == pytest.approx(-WGS84.gravity(np.radians(36.0), 0.0), abs=1e-9)
    assert df.yaw_deg.iloc[0] == pytest.approx(0.0, abs=1e-9)
    # after the turn the heading is east
    assert df.yaw_deg.iloc[-1] == pytest.approx(90.0, abs=1e-6)
    # 188.3 m/s after the 0.4 g acceleration
    v = np.sqrt(df.vn_mps**2 + df.ve_mps**2 + df.vd_mps**2)
    assert v[df.time_s == 60.0].iloc[0] == pytest.approx(188.3, abs=0.1)


def test_trajectory_list_and_duration(tmp_path):
    code, out, _ = run("trajectory", "--list")
    assert code == 0
    for name in ("stationary", "flight", "ballistic"):
        assert name in out
    f = tmp_path / "s.csv"
    assert main(["trajectory", "stationary", "--rate-hz", "1", "--duration-s", "120", "--out", str(f)]) == 0
    assert len(pd.read_csv(f)) == 121


def test_trajectory_from_toml(tmp_path):
    from pathlib import Path

    ex = Path(__file__).resolve().parents[1] / "examples" / "flight.toml"
    f = tmp_path / "f.csv"
    assert main(["trajectory", str(ex), "--rate-hz", "5", "--out", str(f)]) == 0
    assert pd.read_csv(f).time_s.iloc[-1] == pytest.approx(600.0)


BAD_TOML = {
    "kind": ('[start]\nlat_deg = 36\nlon_deg = 126\n[[segment]]\nkind = "loop"\nduration_s = 5\n', "kind"),
    "duration": ('[start]\nlat_deg = 36\nlon_deg = 126\n[[segment]]\nkind = "hold"\nduration_s = -5\n', "duration"),
    "latitude": ('[start]\nlat_deg = 95\nlon_deg = 126\n[[segment]]\nkind = "hold"\nduration_s = 5\n', "lat"),
    "turn": ('[start]\nlat_deg = 36\nlon_deg = 126\nspeed_mps = 200\n[[segment]]\nkind = "turn"\n'
             'bank_deg = 10\nheading_change_deg = 180\nduration_s = 10\n', "turn"),
}


@pytest.mark.parametrize("case", sorted(BAD_TOML))
def test_bad_input_is_one_line_and_exit_2(tmp_path, case):
    text, word = BAD_TOML[case]
    f = tmp_path / "bad.toml"
    f.write_text(text)
    code, out, err = run("trajectory", str(f), "--out", str(tmp_path / "x.csv"))
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("covana: error:")
    assert word in lines[0]
    assert "Traceback" not in err
    assert not (tmp_path / "x.csv").exists()


def test_unknown_scenario_and_missing_folder(tmp_path):
    code, _, err = run("trajectory", "nosuch", "--out", str(tmp_path / "x.csv"))
    assert code == 2 and "nosuch" in err and "flight" in err  # lists the valid names
    code, _, err = run("trajectory", "flight", "--out", str(tmp_path / "no" / "x.csv"))
    assert code == 2 and "does not exist" in err


def test_failed_run_keeps_earlier_output(tmp_path):
    f = tmp_path / "keep.csv"
    f.write_text("precious\n")
    bad = tmp_path / "bad.toml"
    bad.write_text(BAD_TOML["kind"][0])
    code, _, _ = run("trajectory", str(bad), "--out", str(f))
    assert code == 2
    assert f.read_text() == "precious\n"


# -- the analysis commands (issue 3) -------------------------------------------------
def runi(capsys, *args):
    """Run the CLI in-process (faster than a subprocess), return (code, stdout, stderr)."""
    code = main(list(args))
    cap = capsys.readouterr()
    return code, cap.out, cap.err

RESPONSE_COLUMNS = ["time_s", "pos_n_m", "pos_e_m", "pos_d_m", "vel_n_mps", "vel_e_mps", "vel_d_mps",
                    "phi_n_arcsec", "phi_e_arcsec", "phi_d_arcsec", "roll_arcsec", "pitch_arcsec",
                    "heading_arcsec"]


def test_modes_json(capsys):
    import json

    code, out, err = runi(capsys, "modes", "--lat-deg", "36", "--format", "json")
    assert code == 0, err
    d = json.loads(out)
    names = [p["name"] for p in d["periods"]]
    assert names == ["schuler", "schuler_low", "schuler_high", "foucault", "earth"]
    for p in d["periods"]:
        assert set(p) == {"name", "period_s", "expected_s", "pass"} and p["pass"] is True
    assert len(d["eigenvalues"]) == 10  # 9 INS states + the baro loop state
    code, out, _ = runi(capsys, "modes", "--no-baro", "--format", "json")
    assert len(json.loads(out)["eigenvalues"]) == 9
    assert runi(capsys, "modes", "--lat-deg", "91")[0] == 2


def test_response_csv_and_json(capsys):
    import io
    import json

    code, out, err = runi(capsys, "response", "flight", "--imu", "paper-stationary", "--times", "100,600")
    assert code == 0, err
    df = pd.read_csv(io.StringIO(out))
    assert list(df.columns) == RESPONSE_COLUMNS
    assert list(df.time_s) == [100.0, 600.0]
    code, out, _ = runi(capsys, "response", "flight", "--imu", "fog-910", "--times", "300", "--format", "json")
    rec = json.loads(out)
    assert len(rec) == 1 and list(rec[0]) == RESPONSE_COLUMNS


def test_budget_json_records_add_up(capsys):
    import json

    code, out, err = runi(capsys, "budget", "flight", "--imu", "dtg-t100", "--times", "300,600", "--format", "json")
    assert code == 0, err
    rec = pd.DataFrame(json.loads(out))
    assert list(rec.columns) == ["source", "quantity", "time_s", "sigma", "percent"]
    assert "total" in set(rec.source) and "horiz_m" in set(rec.quantity)
    for (q, t), g in rec.groupby(["quantity", "time_s"]):
        tot = g[g.source == "total"].sigma.iloc[0]
        parts = g[g.source != "total"]
        assert np.sqrt((parts.sigma**2).sum()) == pytest.approx(tot, rel=1e-9)
        assert parts.percent.sum() == pytest.approx(100.0, abs=1e-6) or tot == 0
    code, out, _ = runi(capsys, "budget", "flight", "--imu", "dtg-t100", "--times", "600", "--by", "axis", "--format", "csv")
    assert "gyro.bias.x" in out and "gyro.mass_unbalance.xy" in out


def test_budget_markdown_and_table(capsys):
    code, out, _ = runi(capsys, "budget", "ballistic", "--imu", "dtg-t100", "--times", "63", "--format", "md")
    assert code == 0 and out.startswith("## 1-sigma budget at t = 63 s") and "\n| source " in out
    code, out, _ = runi(capsys, "budget", "ballistic", "--imu", "dtg-t100", "--times", "63")
    assert code == 0 and "gyro.mass_unbalance" in out and "total" in out


def test_stationary_times_extend_the_scenario_and_others_refuse(capsys):
    code, out, err = runi(capsys, "response", "stationary", "--imu", "paper-stationary", "--times", "180000")
    assert code == 0, err
    code, out, err = runi(capsys, "response", "flight", "--imu", "fog-910", "--times", "700")
    assert code == 2 and "--times" in err and "600" in err


def test_propagate_history(tmp_path, capsys):
    f = tmp_path / "h.csv"
    code, out, err = runi(capsys, "propagate", "ballistic", "--imu", "dtg-t100", "--out", str(f), "--every-s", "7")
    assert code == 0, err
    df = pd.read_csv(f)
    assert list(df.time_s) == [0.0, 7.0, 14.0, 21.0, 28.0, 35.0, 42.0, 49.0, 56.0, 63.0]
    assert {"horiz_m", "cep50_m", "pos_n_m", "heading_arcsec"} <= set(df.columns)
    assert np.all(np.diff(df.horiz_m) >= 0)


def test_unknown_imu_is_clear(capsys):
    code, _, err = runi(capsys, "response", "flight", "--imu", "nosuch-imu", "--times", "10")
    assert code == 2 and "nosuch-imu" in err and "dtg-t100" in err
