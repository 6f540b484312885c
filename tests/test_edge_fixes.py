"""Edges the fuzz suite found after the first round of fixes, each pinned by one direct test
(the fuzz cases in tests/fuzz_cases.py cover them end to end as well)."""

from __future__ import annotations

import pytest

from covana.app.cli import main
from covana.errors import CovanaValueError


def one_line_error(capsys, *argv) -> tuple[int, str]:
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("covana: error: "), err
    return code, lines[0]


def test_an_angle_is_not_a_ratio():
    """pint counts radians as dimensionless; a scale factor of '3 deg' is a mistake, not 0.052."""
    from covana.units import to_si

    with pytest.raises(CovanaValueError, match=r"k: expected a quantity in ppm, found '3 deg' \(an angle unit"):
        to_si("3 deg", "ppm", name="k")
    with pytest.raises(CovanaValueError, match=r"found '1 ppm/sqrt\(h\)' \(no angle unit where deg/sqrt\(h\) has one"):
        to_si("1 ppm/sqrt(h)", "deg/sqrt(h)", name="gyro.arw")  # and the converse
    assert to_si("300 ppm", "ppm", name="k") == pytest.approx(3e-4, rel=1e-15)
    assert to_si("1e-4", "rad", name="k") == 1e-4  # a bare ratio is still an angle in rad
    assert to_si("20 arcsec", "arcsec", name="k") == pytest.approx(20 * 4.84813681109536e-06, rel=1e-14)


@pytest.mark.parametrize("text, key", [
    ("lon_deg = 1e308\n[[segment]]\nkind = 'hold'\nduration_s = 10", "start.lon_deg: expected a longitude within [-360, 360] deg, found 1e+308"),
    ("lon_deg = 127\n[[segment]]\nkind = 'turn'\nbank_deg = 30\nheading_change_deg = 1e9",
     "segment[0].heading_change_deg: expected at most 3600 deg (ten full turns)"),
])
def test_start_longitude_and_turn_size(tmp_path, capsys, text, key):
    f = tmp_path / "p.toml"
    f.write_text(f"[start]\nlat_deg = 36\nh_m = 0\nspeed_mps = 50\n{text}\n")
    code, line = one_line_error(capsys, "trajectory", f, "--rate-hz", 1, "--out", tmp_path / "o.csv")
    assert code == 2 and key in line
    assert not (tmp_path / "o.csv").exists()


@pytest.mark.parametrize("argv, head", [
    (["trajectory", "flight", "--rate-hz", "0.001", "--out", "o.csv"], "--rate-hz: 0.001 Hz gives fewer"),
    (["validate", "flight", "--imu", "fog-910", "--times", "10", "--rate-hz", "10", "--workers", "1",
      "--runs", "1000000000000"], "--runs: "),
    (["validate", "flight", "--imu", "fog-910", "--times", "10", "--rate-hz", "10", "--workers", "1",
      "--runs", "2", "--checkpoint", ""], "--checkpoint: expected a folder path, found ''"),
])
def test_library_keywords_are_named_as_options(tmp_path, monkeypatch, capsys, argv, head):
    monkeypatch.chdir(tmp_path)
    code, line = one_line_error(capsys, *argv)
    assert code == 2 and line.startswith("covana: error: " + head), line
    assert list(tmp_path.iterdir()) == []


def test_study_keys_keep_their_names_and_solver_is_an_option(tmp_path, capsys, examples_dir):
    """In a study command `times_s` is the file's key (not --times); an unknown solver lists
    the installed ones under --solver."""
    import cvxpy as cp

    from covana.app.cli import _option_message

    assert _option_message(CovanaValueError("times_s: x"), "trade") == "times_s: x"
    assert _option_message(CovanaValueError("times_s: x"), "budget") == "--times: x"
    assert _option_message(CovanaValueError("dt_s (the default): x"), "budget") == "--dt-s (the default): x"
    code, line = one_line_error(capsys, "allocate", examples_dir / "study-allocate.toml", "--solver", "NOSUCH")
    assert code == 2 and line.startswith("covana: error: --solver: unknown value 'NOSUCH'; valid choices: ")
    assert all(s in line for s in cp.installed_solvers())


def test_a_sweep_time_beyond_the_stationary_extension_names_the_key(tmp_path):
    from covana.studies.study import study_from_dict

    d = {"scenarios": ["stationary"], "sensors": ["fog-910"], "times_s": [600],
         "sweep": {"parameter": "gyro.bias", "from": "0.01 deg/h", "to": "1 deg/h", "time_s": 1e308}}
    with pytest.raises(CovanaValueError, match=r"sweep.time_s: expected a time within 0..3.16224e\+07 s"):
        study_from_dict(d, source="s.toml", folder=tmp_path)


def test_a_closed_pipe_is_quiet(capsys, monkeypatch):
    """`covana ... | head`: when the reader has gone, writing raises BrokenPipeError; covana
    ends quietly with status 0 (issue 12 item 6; it printed 'covana: error: Broken pipe',
    then exited 141 as a tool killed by SIGPIPE)."""
    from covana.app import analysis_commands

    def closed(args):
        raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr(analysis_commands, "_emit", lambda *a, **k: closed(None))
    code = main(["response", "flight", "--imu", "fog-910", "--times", "10"])
    assert code == 0 and capsys.readouterr().err == ""
