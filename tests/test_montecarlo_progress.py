"""Long Monte Carlo runs say what they do (issue 17 item 5, third bullet).

* The library: ``run_campaign`` / ``run_aided_campaign`` call ``on_start(runs_loaded,
  n_runs)`` once, before any chunk runs (the runs a checkpoint holds, 0 without), and
  ``progress(runs_done, n_runs)`` after each finished group, as before.
* ``covana validate`` on a terminal: a bar over the runs from the start (not from the first
  finished group) and the analysis' bar after it; in a pipe no bar; a resume from
  --checkpoint says in one line how many runs it loaded, terminal or not.

The terminal is faked: sys.stderr replaced by a text buffer whose isatty() is True (the
test of the pipe case runs under pytest's capture, which is not a terminal).
"""

from __future__ import annotations

import io
import sys

import pytest

from covana.app.cli import main
from covana.montecarlo.campaign import Campaign, run_campaign
from covana.sensors.catalogue import load_sensor

SMALL = Campaign("ballistic", load_sensor("dtg-t100"), (5.0, 10.0), rate_hz=25.0, duration_s=10.0)
ARGS = ["validate", "ballistic", "--imu", "dtg-t100", "--runs", "50", "--times", "5,10", "--rate-hz", "25",
        "--workers", "1", "--format", "json"]


def _chunks(folder):
    return sorted(folder.glob("chunk-*.npz"))


def test_on_start_reports_the_runs_a_checkpoint_holds(tmp_path):
    folder = tmp_path / "ck"
    starts, steps = [], []

    def hooks():
        return dict(on_start=lambda done, total: starts.append((done, total)),
                    progress=lambda done, total: steps.append((done, total)))

    run_campaign(SMALL, 50, seed=2, workers=1, checkpoint=folder, **hooks())
    assert starts == [(0, 50)] and steps[-1] == (50, 50)
    _chunks(folder)[1].unlink()  # as if interrupted after the first chunk
    starts.clear(), steps.clear()
    run_campaign(SMALL, 50, seed=2, workers=1, checkpoint=folder, **hooks())
    assert starts == [(25, 50)] and steps == [(50, 50)]  # called before the missing chunk runs


def test_on_start_must_be_callable():
    from covana.errors import CovanaTypeError

    with pytest.raises(CovanaTypeError, match="on_start: expected None or a callable"):
        run_campaign(SMALL, 50, seed=2, workers=1, on_start=3)


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_validate_shows_its_bars_on_a_terminal_only(monkeypatch, capsys):
    fake = _Terminal()
    monkeypatch.setattr(sys, "stderr", fake)
    assert main(ARGS) in (0, 1)
    shown = fake.getvalue()
    assert "monte carlo:" in shown and "0/50" in shown and "50/50" in shown  # from the start to the end
    assert "propagate:" in shown  # the analysis after the runs
    monkeypatch.setattr(sys, "stderr", sys.__stderr__)
    capsys.readouterr()
    assert main(ARGS) in (0, 1)
    assert "monte carlo" not in capsys.readouterr().err  # a pipe: no bar


def test_validate_says_what_a_resume_loaded(tmp_path, capsys):
    ck = tmp_path / "ck"
    assert main(ARGS + ["--checkpoint", str(ck)]) in (0, 1)
    first = capsys.readouterr()
    assert "resumed" not in first.err
    _chunks(ck)[0].unlink()
    assert main(ARGS + ["--checkpoint", str(ck)]) in (0, 1)
    again = capsys.readouterr()
    line = [s for s in again.err.splitlines() if "resumed" in s]
    assert line == [f"covana: note: --checkpoint {ck}: resumed, 25 of 50 runs loaded from it, 25 to run"]
    assert again.out == first.out  # the same numbers, whether run whole or resumed
