"""The command line's aided Monte Carlo paths: ``validate --aiding --checkpoint`` (resume)
and ``simulate --aiding`` (one realisation with the filter's estimates).

The library's checkpoints and the simulation are tested in test_aided_checkpoint.py and
test_simulate_aided.py; here the commands: the options reach them, a resumed command
prints the same verdicts, a folder of another aiding is refused in one line, and the
simulated realisation spans the aiding at rest and carries the filter's estimates
(that it is run 0 of the campaign with the same seed: test_simulate_aided.py).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
ZUPT = """name = "zupt"
[[measurement]]
type = "zupt"
sigma = "{sigma}"
rate = "10 Hz"
during = [[0, 120]]
[filter]
estimate = ["gyro.bias", "accel.bias"]
"""


def _run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "covana", *args], capture_output=True, text=True, timeout=300,
                          cwd=cwd)


def _zupt(tmp_path, sigma="0.02 m/s", name="zupt.toml"):
    p = tmp_path / name
    p.write_text(ZUPT.format(sigma=sigma))
    return str(p)


def _validate(capsys, aiding, ck, runs="50", times="60,120"):
    """`covana validate --aiding --checkpoint` run here (covana.app.cli.main, as the command
    does: the imports are paid once): (exit status, stdout, stderr)."""
    from covana.app.cli import main

    code = main(["validate", "stationary", "--imu", "tactical-mems", "--runs", runs, "--times", times,
                 "--rate-hz", "20", "--workers", "1", "--format", "json", "--aiding", aiding, "--checkpoint", ck])
    out, err = capsys.readouterr()
    return subprocess.CompletedProcess("covana validate", code, out, err)


# lean by default: 30 runs (chunks of 25 and 5) to 60 s; the former 50 runs to 120 s is slow
@pytest.mark.parametrize("runs, times", [("30", "30,60"), pytest.param("50", "60,120", marks=pytest.mark.slow)])
def test_validate_aiding_resumes_from_its_checkpoint(tmp_path, capsys, runs, times):
    aiding, ck = _zupt(tmp_path), str(tmp_path / "ck")
    first = _validate(capsys, aiding, ck, runs, times)
    assert first.returncode in (0, 1), first.stderr
    chunks = sorted(Path(ck).glob("chunk-*.npz"))
    assert len(chunks) == 2  # two chunks: of 25 runs, and the rest
    chunks[1].unlink()  # as if interrupted after the first chunk
    again = _validate(capsys, aiding, ck, runs, times)
    assert again.returncode == first.returncode, again.stderr
    a, b = json.loads(first.stdout), json.loads(again.stdout)
    assert len(a) == len(b) > 0
    # the same numbers, whether run whole or resumed: exact, as both are this machine's
    # computation of the same seeded chunks (the resumed run reads chunk 0 back from its file)
    for x, y in zip(a, b):
        assert x["quantity"] == y["quantity"] and x["sample_sigma"] == y["sample_sigma"]
    assert len(list(Path(ck).glob("chunk-*.npz"))) == 2
    # another filter (a ZUPT of another sigma) is not resumed from this folder
    other = _validate(capsys, _zupt(tmp_path, "0.05 m/s", "other.toml"), ck, runs, times)
    assert other.returncode == 2 and len(other.stderr.strip().splitlines()) == 1, other.stderr
    assert "--checkpoint:" in other.stderr and "zupt.sigma" in other.stderr, other.stderr


def test_simulate_aiding_writes_the_filters_estimates_over_the_aidings_span(tmp_path):
    aiding = _zupt(tmp_path)
    out = tmp_path / "sim.csv"
    r = _run("simulate", "stationary", "--imu", "tactical-mems", "--seed", "3", "--rate-hz", "20", "--every-s",
             "60", "--aiding", aiding, "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "filter updates" in r.stdout
    df = pd.read_csv(out)
    # at rest the run spans the aiding's interval (the built-in scenario lasts 41 h)
    assert list(df.time_s) == [0.0, 60.0, 120.0]
    for q in ("gyro.bias.x_deg_per_h", "accel.bias.y_ug"):
        scale = df[f"true_{q}"].abs().max()
        np.testing.assert_allclose(df[q], df[f"true_{q}"] - df[f"est_{q}"], rtol=0, atol=1e-9 * scale)
    assert (df["sigma_heading_arcsec"].iloc[1:] > 0).all()  # the sensor has no initial heading error


def test_linearity_aiding_goes_through_the_closed_loop_and_reports_the_estimated_terms():
    from covana.aided.aiding import load_aiding
    from covana.aided.linearity import check_linearity_aided
    from covana.lincov.linearity import check_linearity
    from covana.nav.strapdown import BaroLoop
    from covana.nav.trajectory import load_path
    from covana.sensors.catalogue import load_sensor

    aiding = EXAMPLES / "aiding-gnss-outage.toml"
    r = _run("linearity", "flight", "--imu", "tactical-mems", "--times", "300,360,600", "--format", "json",
             "--aiding", str(aiding))
    assert r.returncode == 0, r.stderr
    recs = {(x["quantity"], x["time_s"]): x for x in json.loads(r.stdout)}
    assert ("gyro.bias.x_deg_per_h", 600.0) in recs
    path = load_path("flight")
    baro = BaroLoop.at_path_start(path, 100.0)
    lib = check_linearity_aided(path, load_sensor("tactical-mems"), load_aiding(aiding), times_s=[300, 360, 600],
                                baro=baro)
    # the JSON prints 8 significant digits
    np.testing.assert_allclose(recs[("pos_d_m", 600.0)]["second_order_mean"], lib.mean["pos_d_m"].iloc[-1], rtol=1e-7)
    # the filter removes most of the free-inertial mean: the aided one is far smaller at 600 s
    free = check_linearity(path, load_sensor("tactical-mems"), times_s=[600], baro=baro)
    assert abs(lib.mean["pos_d_m"].iloc[-1]) < 0.1 * abs(free.mean["pos_d_m"].iloc[-1])
