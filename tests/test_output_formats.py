"""The machine formats are exact and the Markdown budget is laid out for reading (issue 17, item 6).

The exactness tests read a command's CSV/JSON back and compare every float with the one
the library computed for that command, captured in the same process (a spy on the
library call the command makes). Bit equality is legitimate here, and only here: the
same process on the same machine computed both floats, and what is under test is that
the text in between loses nothing (before, CSV kept 6 significant digits and JSON 10).
"""

from __future__ import annotations

import csv
import io
import json
import math
import re

import pytest

from covana.app.cli import main

CASE = ["ballistic", "--imu", "dtg-t100", "--times", "30,63"]


def _same(a: float, b: float) -> bool:
    """Bit-for-bit equal floats (NaN equal to NaN); see the module docstring for why."""
    return (math.isnan(a) and math.isnan(b)) or a == b


def _csv_rows(text):
    return list(csv.DictReader(io.StringIO(text)))


def _num(cell) -> float:
    return float("nan") if cell in ("", None) else float(cell)  # Python's float(): correctly rounded


def _spy(monkeypatch, module, name) -> list:
    """``module.name`` replaced by itself keeping what it returns: the list of its results."""
    seen, real = [], getattr(module, name)

    def call(*a, **kw):
        seen.append(real(*a, **kw))
        return seen[-1]

    monkeypatch.setattr(module, name, call)
    return seen


@pytest.fixture
def spy(monkeypatch):
    """What the library returned to the command: ``budget`` frames and ``_analyse`` results."""
    from covana.app import analysis_commands as ac
    from covana.lincov import budget as lb

    return {"budget": _spy(monkeypatch, lb, "budget"), "analysis": _spy(monkeypatch, ac, "_analyse")}


def test_budget_csv_and_json_are_exact(spy, capsys):
    assert main(["budget", *CASE, "--format", "csv"]) == 0
    rows = _csv_rows(capsys.readouterr().out)
    assert main(["budget", *CASE, "--format", "json"]) == 0
    recs = json.loads(capsys.readouterr().out)
    lib_csv, lib_json = spy["budget"]
    for lib, got in ((lib_csv, rows), (lib_json, recs)):
        assert len(got) == len(lib)
        for r, (_, e) in zip(got, lib.iterrows()):
            assert (r["source"], r["quantity"]) == (e.source, e.quantity)
            for k in ("time_s", "sigma", "percent"):
                assert _same(_num(r[k]), float(e[k])), (k, r[k], e[k])
    # the test has teeth: most of these sigmas need more than 6 significant digits
    assert sum(float(f"{s:.6g}") != s for s in lib_csv.sigma) > len(lib_csv) // 2


def test_response_csv_and_json_are_exact(spy, capsys):
    assert main(["response", *CASE, "--format", "csv"]) == 0
    rows = _csv_rows(capsys.readouterr().out)
    assert main(["response", *CASE, "--format", "json"]) == 0
    recs = json.loads(capsys.readouterr().out)
    for an, got in zip(spy["analysis"], (rows, recs)):
        lib = an.response()  # the same call cmd_response prints, on the same analysis
        assert len(got) == len(lib) == 2
        for r, (_, e) in zip(got, lib.iterrows()):
            assert list(r) == list(lib.columns)
            assert all(_same(_num(r[k]), float(e[k])) for k in lib.columns), r
        assert sum(float(f"{v:.6g}") != v for v in lib.to_numpy().ravel()) > 0


def test_propagate_csv_is_exact(monkeypatch, tmp_path, capsys):
    from covana.app import analysis_commands as ac

    seen = _spy(monkeypatch, ac, "_run_analysis")
    out = tmp_path / "h.csv"
    assert main(["propagate", "ballistic", "--imu", "dtg-t100", "--every-s", "21", "--out", str(out)]) == 0
    lib = seen[0].sigma()
    rows = _csv_rows(out.read_text())
    assert len(rows) == len(lib) == 4
    for r, (_, e) in zip(rows, lib.iterrows()):
        assert all(_same(_num(r[k]), float(e[k])) for k in lib.columns), r


def test_validate_json_is_exact(monkeypatch, capsys):
    from covana.montecarlo import campaign

    seen = _spy(monkeypatch, campaign, "compare")
    code = main(["validate", "ballistic", "--imu", "dtg-t100", "--runs", "20", "--times", "20,40", "--rate-hz", "25",
                 "--workers", "1", "--format", "json"])
    assert code in (0, 1)
    recs = json.loads(capsys.readouterr().out)
    lib = seen[0]
    assert len(recs) == len(lib)
    for r, (_, e) in zip(recs, lib.iterrows()):
        for k in ("time_s", "predicted_sigma", "sample_sigma", "ratio", "ratio_ci_low", "ratio_ci_high"):
            assert _same(float(r[k]), float(e[k])), (k, r[k], e[k])


def test_json_records_nan_is_null_and_numpy_is_plain():
    import numpy as np
    import pandas as pd

    from covana.io import format_table

    df = pd.DataFrame({"a": [0.1, np.nan, np.inf, 1 / 3], "b": [True, False, True, False], "n": np.arange(4)})
    recs = json.loads(format_table(df, "json"))
    assert [r["a"] for r in recs] == [0.1, None, None, 1 / 3]
    assert [r["b"] for r in recs] == [True, False, True, False] and [r["n"] for r in recs] == [0, 1, 2, 3]


# -- budget --format md ---------------------------------------------------------------
GNSS = """name = "gnss"
[[measurement]]
type = "gnss_position"
sigma = ["2 m", "2 m", "4 m"]
rate = "1 Hz"
[filter]
estimate = ["gyro.bias", "accel.bias"]
"""


def _md_tables(text):
    """``[(time heading, group heading, header cells, rows of cells)]`` of a Markdown budget."""
    out, time_h, group_h, lines = [], None, None, text.splitlines()
    i = 0
    while i < len(lines):
        s = lines[i]
        if s.startswith("## "):
            time_h = s
        elif s.startswith("### "):
            group_h = s[4:]
        elif s.startswith("|"):
            block = []
            while i < len(lines) and lines[i].startswith("|"):
                block.append([c.strip() for c in lines[i].strip("|").split("|")])
                i += 1
            assert all(re.fullmatch(r":?-+:?", c) for c in block[1]), block[1]  # the pipe table's rule
            out.append((time_h, group_h, block[0], block[2:]))
            continue
        i += 1
    return out


@pytest.mark.parametrize("aided", [False, True])
def test_budget_markdown_is_a_table_per_time_and_group(aided, spy, tmp_path, capsys):
    from covana.app.terminal import quantity_group, ranked_budget, split_unit

    argv = ["budget", *CASE, "--format", "md"]
    if aided:
        (tmp_path / "gnss.toml").write_text(GNSS)
        argv = ["budget", "ballistic", "--imu", "tactical-mems", "--times", "30,63", "--aiding",
                str(tmp_path / "gnss.toml"), "--format", "md"]
    assert main(argv) == 0
    text = capsys.readouterr().out
    lib = spy["budget"][0]  # the library's budget: its sources (with total) and quantities
    sources, quantities = list(dict.fromkeys(lib.source)), list(dict.fromkeys(lib.quantity))
    header_of = {(lambda b, u: f"{b} ({u})" if u else b)(*split_unit(q)): q for q in quantities}
    tables = _md_tables(text)
    times = [float(re.search(r"t = (\S+) s", h).group(1)) for h in text.splitlines() if h.startswith("## ")]
    assert times == [30.0, 63.0]
    n_groups = len(dict.fromkeys(quantity_group(q) for q in quantities))
    assert len(tables) == 2 * n_groups  # one table per time and quantity group
    tail = ["total", "design", "ratio"] if aided else ["total"]
    shown = {}
    for time_h, group_h, header, rows in tables:
        t = float(re.search(r"t = (\S+) s", time_h).group(1))
        assert header[:2] == ["source", "% var horiz_m"]
        qs = [header_of[h] for h in header[2:]]  # quantities as columns, "name (unit)"
        assert len({quantity_group(q) for q in qs}) == 1
        shown.setdefault(t, []).extend(qs)
        # the sources as rows, each once, ranked as the terminal ranks them, total (design, ratio) last
        wide, _ = ranked_budget(lib, t)  # the library's sources (ranked) and total: no design rows
        names = [r[0] for r in rows]
        assert names == list(wide.index)[:-1] + tail and len(names) == len(sources) + len(tail) - 1
        # the numbers as the terminal shows them: 4 significant figures of the library's total
        for k, q in enumerate(qs, start=2):
            total = float(lib[(lib.source == "total") & (lib.quantity == q) & (lib.time_s == t)].sigma.iloc[0])
            assert float(rows[names.index("total")][k]) == pytest.approx(total, rel=5e-4), q  # 4 figures
    assert {t: sorted(qs) for t, qs in shown.items()} == {t: sorted(quantities) for t in times}  # each once
    # nothing but the tables, their headings and the blank lines between (not a 379-line list of records)
    assert len(text.splitlines()) <= sum(len(rows) + 2 + 3 for *_, rows in tables) + 3 * len(times) + 3


def test_trade_and_allocate_json_are_exact(tmp_path):
    """``trade --format json`` and ``allocate --format json`` keep every float of their
    frames (they used pandas' ``to_json`` with 10 digits)."""
    from covana.studies import allocate as al
    from covana.studies import trade as tr

    class _R:  # the fields report() reads, holding floats that 10 digits would round
        pass

    import pandas as pd

    x = [1.0 / 3.0, 2.0 ** 0.5 * 1e-7, 12345.678901234567]
    r = _R()
    r.errors = pd.DataFrame({"quantity": ["horiz_m"] * 3, "value": x})
    r.ranking = pd.DataFrame({"sensor": ["a", "b", "c"], "score": x})
    r.sweeps = [pd.DataFrame({"sigma": x, "value": x[::-1]})]
    doc = json.loads(tr.report(r, "json"))
    assert [d["value"] for d in doc["errors"]] == x
    assert [d["score"] for d in doc["ranking"]] == x
    assert [d["value"] for d in doc["sweeps"][0]] == x[::-1]

    r = _R()
    r.sensor = type("S", (), {"name": "s"})()
    r.label, r.method, r.status, r.cost, r.base_cost, r.met, r.tight = "s", "convex", "optimal", x[2], x[0], True, True
    r.table = pd.DataFrame({"source": ["gyro.bias"] * 3, "sigma": x})
    r.verification = pd.DataFrame({"value": x})
    doc = json.loads(al.report(r, "json"))
    assert [d["sigma"] for d in doc["allocation"]] == x
    assert [d["value"] for d in doc["verification"]] == x
