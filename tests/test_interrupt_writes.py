"""Ctrl-C in the middle of writing leaves no half-written output, for every command that
writes a file (issue 9, item 5).

Each test lets the command run, then makes the low-level writer (pandas' ``to_csv``,
matplotlib's ``savefig``, ``open(...).write`` of a sensor file, ``Path.write_text`` of a
report page) write part of its output and raise KeyboardInterrupt, as a Ctrl-C at that
moment would.  Truth: the bytes of the file that was there before, and the folder's listing.
The Monte Carlo checkpoint files are covered by tests/test_montecarlo_faults.py.
"""

from __future__ import annotations

import builtins
from pathlib import Path

import pytest

from covana.app.cli import main

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
OLD = b"an earlier good file\n"


def _interrupting(real):
    """A writer that writes a few bytes to its target and then is interrupted."""

    def fake(self, target, *a, **kw):
        with open(target, "wb") as fh:
            fh.write(b"half")
        raise KeyboardInterrupt

    return fake


def _run_interrupted(tmp_path, capsys, argv, out_name):
    out = tmp_path / out_name
    out.write_bytes(OLD)
    before = sorted(p.name for p in tmp_path.iterdir())
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert code == 130, err
    assert [ln for ln in err.splitlines() if ln.strip()] == ["covana: interrupted"], err
    assert out.read_bytes() == OLD, "the earlier file was replaced by a half-written one"
    assert sorted(p.name for p in tmp_path.iterdir()) == before, "a temporary file was left behind"


@pytest.mark.parametrize("argv", [
    ["trajectory", "flight", "--rate-hz", "1", "--duration-s", "20", "--out", "{out}"],
    ["simulate", "ballistic", "--imu", "fog-910", "--seed", "1", "--rate-hz", "20", "--every-s", "10",
     "--out", "{out}"],
], ids=["trajectory", "simulate"])
def test_csv_commands(tmp_path, capsys, monkeypatch, argv):
    import pandas as pd

    monkeypatch.setattr(pd.DataFrame, "to_csv", _interrupting(pd.DataFrame.to_csv))
    out = tmp_path / "out.csv"
    _run_interrupted(tmp_path, capsys, [a.format(out=out) for a in argv], "out.csv")


def test_trade_plot(tmp_path, capsys, monkeypatch):
    from matplotlib.figure import Figure

    monkeypatch.setattr(Figure, "savefig", _interrupting(Figure.savefig))
    study = tmp_path / "s.toml"
    study.write_text('scenarios = ["ballistic"]\ntimes_s = [30, 63]\nquantities = ["horiz_m"]\n'
                     'sensors = ["dtg-t100", "fog-910"]\n', encoding="utf-8")
    _run_interrupted(tmp_path, capsys, ["trade", study, "--plot", tmp_path / "t.png"], "t.png")


def _interrupting_io_open(monkeypatch):
    """covana.io's text writes (write_text_atomic) write half their text, then are interrupted."""
    import covana.io

    def fake_open(file, mode="r", *a, **kw):
        fh = builtins.open(file, mode, *a, **kw)
        if "w" in mode:
            real_write = fh.write

            def write(text):
                real_write(text[: len(text) // 2])
                raise KeyboardInterrupt

            fh.write = write
        return fh

    monkeypatch.setattr(covana.io, "open", fake_open, raising=False)


def test_allocate_out(tmp_path, capsys, monkeypatch):
    _interrupting_io_open(monkeypatch)
    _run_interrupted(tmp_path, capsys, ["allocate", EXAMPLES / "study-allocate.toml", "--out",
                                        tmp_path / "a.toml"], "a.toml")


def test_propagate_out(tmp_path, capsys, monkeypatch):
    """propagate writes its CSV text (covana.io.csv_text) through write_text_atomic."""
    _interrupting_io_open(monkeypatch)
    out = tmp_path / "out.csv"
    _run_interrupted(tmp_path, capsys, ["propagate", "flight", "--imu", "fog-910", "--every-s", "60", "--out", out],
                     "out.csv")


def test_report_folder(tmp_path, monkeypatch):
    """A report folder is replaced as a whole: an interrupt while writing the new pages keeps
    the old folder and leaves no temporary folder beside it."""
    import pandas as pd
    from matplotlib.figure import Figure

    from covana.report.document import ReportDocument

    def doc(text):
        fig = Figure(figsize=(2, 2))
        fig.subplots().plot([0, 1], [0, 1])
        d = ReportDocument("tiny")
        d.para(text)
        d.figure("fig-a", fig, "a line")
        d.table("table-a", "numbers", pd.DataFrame({"x": [1.0, 2.0]}))
        return d

    out = tmp_path / "rep"
    doc("the old report").write(out)
    old = {p.name: p.read_bytes() for p in out.iterdir()}
    real = Path.write_text

    def write_text(self, text, *a, **kw):
        if self.name == "index.html":
            real(self, text[:10], *a, **kw)
            raise KeyboardInterrupt
        return real(self, text, *a, **kw)

    monkeypatch.setattr(Path, "write_text", write_text)
    with pytest.raises(KeyboardInterrupt):
        doc("the new report").write(out)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == old
    assert [p.name for p in tmp_path.iterdir()] == ["rep"]
