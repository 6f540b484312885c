"""The "filter does not model" note names the random constants the filter does not estimate (issue 17 item 6).

Before, the note of an aided analysis named only the non-white noise terms the filter neither
estimates nor models; the random constants it does not estimate (scale factor, misalignment,
mass unbalance...), which dominate the true/design ratio, went unnamed. The expected names come
from the sensor file itself (read with tomllib here, not through covana's model): every
non-zero constant term of [gyro] and [accel] less the ones the aiding file estimates.
"""

import re
import tomllib
from pathlib import Path

import pytest

from covana.aided.aiding import load_aiding
from covana.aided.closed_loop import aided_design
from covana.app.cli import main
from covana.sensors import load_sensor

ROOT = Path(__file__).resolve().parents[1]
AIDING = ROOT / "examples" / "aiding-gnss-outage.toml"
NOISE_KEYS = {"random_drift", "random_bias", "arw", "vrw", "rrw", "acc_rw", "bias_instability", "gauss_markov"}


def _constants(name: str, estimated) -> list:
    """The sensor file's non-zero random constants (its own keys), less the estimated ones."""
    doc = tomllib.loads((ROOT / "covana" / "data" / f"sensor-{name}.toml").read_text(encoding="utf-8"))

    def nonzero(v):
        if isinstance(v, list):
            return any(nonzero(e) for e in v)
        return float(str(v).split()[0]) != 0.0

    return sorted(f"{sec}.{k}" for sec in ("gyro", "accel") for k, v in doc.get(sec, {}).items()
                  if k not in NOISE_KEYS and nonzero(v) and f"{sec}.{k}" not in estimated)


@pytest.mark.parametrize("imu", ["dtg-t100", "tactical-mems"])
def test_note_names_the_unestimated_random_constants(imu):
    aiding = load_aiding(AIDING)
    _truth, design = aided_design(load_sensor(imu), aiding, 10)
    want = _constants(imu, set(aiding.filter.estimate))
    assert want  # these sensors have them: the check below is really made
    assert sorted(design.unestimated) == want
    note = design.unmodelled_note()
    assert "does not estimate the random constants " + ", ".join(design.unestimated) in note
    for name in want:
        assert name in note
    for name in aiding.filter.estimate:  # estimated: not named as left out
        assert f" {name}," not in note and not note.endswith(name)


def test_budget_prints_the_note_with_the_constants(capsys):
    assert main(["budget", "flight", "--imu", "dtg-t100", "--times", "60", "--aiding", str(AIDING)]) == 0
    err = capsys.readouterr().err
    (line,) = [ln for ln in err.splitlines() if "the filter does not model" in ln]
    for name in _constants("dtg-t100", {"gyro.bias", "accel.bias"}):
        assert name in line
    assert "gyro.random_drift" in line  # the noise terms are still named
    # the size of what is left out: the printed ratio is the analysis' true / design horizontal sigma
    from covana.aided.closed_loop import analyse_aided
    from covana.nav.trajectory import scenario

    a = analyse_aided(scenario("flight"), load_sensor("dtg-t100"), load_aiding(AIDING), times_s=[60.0])
    want = float(a.sigma().horiz_m.iloc[-1] / a.design_sigma().horiz_m.iloc[-1])
    (shown,) = re.findall(r"true/design at 60 s: ([0-9.e+-]+) for horiz_m, up to [0-9.e+-]+ for \S+\)", line)
    assert float(shown) == pytest.approx(want, rel=5e-3)  # 3 significant figures shown
    assert want > 1.0  # the filter is optimistic: the note has something to say
