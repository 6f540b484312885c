"""Every line a command prints for a person fits ``COLUMNS`` (issue 17, item 6).

The commands run in-process (:func:`covana.app.cli.main`) on short cases (the 63 s
``ballistic`` scenario, 20 Monte Carlo runs): only the text layout is under test here,
the numbers are the library's and are tested elsewhere.
"""

from __future__ import annotations

import pytest

from covana.app import terminal as tm
from covana.app.cli import main

WIDTHS = (80, 100, 120)

GNSS = """name = "gnss-1hz-with-a-15-s-outage"
[[measurement]]
type = "gnss_position"
sigma = ["2 m", "2 m", "4 m"]
rate = "1 Hz"
outages = [[30, 45]]
[filter]
estimate = ["gyro.bias", "accel.bias"]
"""

# three sensors failing two requirements: the verdict of `check` names six failures (a
# 400-character line before the fix); a long study name stretches every heading
STUDY = """name = "a-study-with-a-rather-long-name-for-its-headings"
scenarios = ["ballistic"]
times_s = [30, 63]
quantities = ["horiz_m", "pos_d_m", "heading_arcsec"]
sensors = ["fog-910", "dtg-t100", "tactical-mems"]
[[requirement]]
id = "horizontal-position-at-impact"
quantity = "horiz_m"
statistic = "cep95"
limit = "0.5 m"
at_s = 63
[[requirement]]
id = "vertical-position-over-the-flight"
quantity = "pos_d_m"
limit = "1 cm"
over_s = [0, 63]
step_s = 9
"""


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("widths")
    (d / "gnss.toml").write_text(GNSS)
    (d / "study.toml").write_text(STUDY)
    return d


COMMANDS = {
    # the case of the issue: 128-character lines at COLUMNS=120 before the fix
    "budget": (["budget", "flight", "--imu", "fog-910", "--times", "600"], (0,)),
    "budget-by-axis": (["budget", "ballistic", "--imu", "dtg-t100", "--times", "63", "--by", "axis"], (0,)),
    "budget-aided": (["budget", "ballistic", "--imu", "tactical-mems", "--times", "30,63", "--aiding", "{d}/gnss.toml"],
                     (0,)),
    "validate": (["validate", "ballistic", "--imu", "dtg-t100", "--runs", "20", "--times", "20,40", "--rate-hz", "25",
                  "--workers", "1"], (0, 1)),
    "check": (["check", "{d}/study.toml"], (1,)),
    "trade": (["trade", "{d}/study.toml"], (0,)),
    "linearity": (["linearity", "ballistic", "--imu", "dtg-t100", "--times", "30,63"], (0, 1)),
    "modes": (["modes", "--lat-deg", "36"], (0, 1)),
}


@pytest.fixture
def analyse_once(monkeypatch):
    """``budget``'s analysis run once per case, not once per width (the layout is under test)."""
    from covana.app import analysis_commands as ac

    real, memo = ac._analyse, {}

    def analyse(args, times):
        key = (args.scenario, args.imu, tuple(times), getattr(args, "aiding", None), getattr(args, "by", None))
        if key not in memo:
            memo[key] = real(args, times)
        return memo[key]

    monkeypatch.setattr(ac, "_analyse", analyse)


@pytest.mark.parametrize("name", list(COMMANDS))
def test_every_line_fits_the_terminal(name, files, analyse_once, monkeypatch, capsys):
    argv, codes = COMMANDS[name]
    argv = [a.format(d=files) for a in argv]
    for width in WIDTHS:
        monkeypatch.setenv("COLUMNS", str(width))
        assert main(argv) in codes
        out = capsys.readouterr().out
        lines = out.splitlines()
        assert len(lines) > 3, out
        too_wide = [s for s in lines if len(s) > width]
        assert not too_wide, f"{name} at COLUMNS={width}: {len(too_wide[0])} columns: {too_wide[0]!r}"


def test_check_verdict_is_wrapped_with_every_word(files, monkeypatch, capsys):
    """The verdict wraps with a hanging indent and keeps its information: joined again, the
    wrapped lines are the one-line verdict of :func:`check_verdict`."""
    from covana.studies.spec import check
    from covana.studies.study import load_study

    monkeypatch.setenv("COLUMNS", "80")
    assert main(["check", str(files / "study.toml")]) == 1
    out = capsys.readouterr().out
    one_line = tm.check_verdict(check(load_study(files / "study.toml")))
    assert len(one_line) > 240  # six failures: three lines at least
    start = out.index(one_line.split()[0] + " of ")
    wrapped = out[start:].rstrip("\n").splitlines()
    assert len(wrapped) >= 3 and all(s.startswith("  ") and not s.startswith("   ") for s in wrapped[1:])
    assert " ".join(wrapped).split() == one_line.split()


def test_packing_counts_the_padded_header():
    """Ten columns whose headers (7 characters) are wider than their cells (3): tabulate pads
    a header by 2, so each prints 9 wide; the blocks are packed by that width, and no block
    is narrower than it has to be (a block holds as many columns as fit)."""
    keys = [tm.Column("source", ["a", "b"], align="left")]  # prints 8 wide (6 + 2)
    cols = [tm.Column(f"head_{k:02d}", ["1.0", "2.0"]) for k in range(10)]
    for width in (40, 60, 80, 100, 120):
        text = tm.render(keys, cols, width=width)
        blocks = text.rstrip("\n").split("\n\n")
        assert max(len(s) for s in text.splitlines()) <= width
        # key 8 + (2 + 9) per column: n columns fit when 8 + 11 n <= width
        per_block = (width - 8) // 11
        assert [b.splitlines()[0].count("head_") for b in blocks[:-1]] == [per_block] * (len(blocks) - 1)
        assert sum(b.splitlines()[0].count("head_") for b in blocks) == 10


def test_a_column_wider_than_the_terminal_prints_whole():
    """A single column the terminal cannot hold (a 60-character name at 40 columns) is printed
    whole in a block of its own, wider than the terminal, rather than cut; the other columns
    still fit where they can."""
    long = "a-source-name-of-sixty-characters-which-no-terminal-wraps-xx"
    keys = [tm.Column("source", ["s"], align="left")]
    cols = [tm.Column("value", ["1.0"]), tm.Column(long, ["2.0"]), tm.Column("other", ["3.0"])]
    text = tm.render(keys, cols, width=40)
    blocks = text.rstrip("\n").split("\n\n")
    assert len(blocks) == 3 and long in blocks[1]
    assert max(len(s) for s in blocks[0].splitlines() + blocks[2].splitlines()) <= 40


def test_notes_wrap_on_a_terminal_and_stay_one_line_in_a_pipe(monkeypatch, capsys):
    """A long note (the filter's unmodelled terms: 441 characters) fits COLUMNS on a terminal,
    every word kept, and stays one line for a program reading a pipe."""
    import sys

    from covana.app.analysis_commands import note

    text = " ".join(f"word{i}" for i in range(80))
    monkeypatch.setenv("COLUMNS", "80")
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    note(text)
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) > 1 and all(len(x) <= 80 for x in lines)
    assert " ".join(x.strip() for x in lines) == f"covana: note: {text}"
    monkeypatch.setattr(sys.stderr, "isatty", lambda: False)
    note(text)
    assert capsys.readouterr().err == f"covana: note: {text}\n"
