"""Help texts, error lines, the file-format pages and the files covana writes (issue 12 items 4 and 6).

The page ``docs/study-format.md`` is generated from the docstring it documents
(:mod:`covana.studies.study`), and the key table of ``docs/sensor-format.md`` from the unit
and range tables of :mod:`covana.sensors.terms` (the rest of that page is written by hand),
so those stay the one source: after changing one, regenerate with

    python tests/test_help_and_files.py

and the tests here check that the committed pages are the generated ones and hold every key.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
STUDY_PAGE = DOCS / "study-format.md"
SENSOR_PAGE = DOCS / "sensor-format.md"
REGENERATE = "regenerate the page: python tests/test_help_and_files.py"


# -- the pages, generated from the docstrings ------------------------------------------------
def _inline(text: str) -> str:
    """reST inline markup as Markdown: ``x`` and :role:`~a.b.x` as `x`."""
    def role(m):
        name = m.group(2)
        return f"`{name.split('.')[-1] if m.group(1) else name}`"

    text = re.sub(r":[a-z]+:`(~?)([^`]+)`", role, text)
    return text.replace("``", "`")


def rst_to_markdown(doc: str, *, level: int = 2) -> str:
    """A numpydoc docstring's reST as Markdown: section titles (underlined with - or ~), literal
    blocks after ``::`` as fenced TOML, definition lists as bullets with the term in bold,
    reST tables and other indented blocks kept as preformatted text."""
    lines = textwrap.dedent(doc).strip("\n").splitlines()
    out, i = [], 0
    while i < len(lines):
        line = lines[i]
        nxt = lines[i + 1] if i + 1 < len(lines) else ""
        if line.strip() and re.fullmatch(r"-{3,}|~{3,}", nxt.strip()) and len(nxt.strip()) >= len(line.strip()):
            out += ["#" * (level + (nxt.strip()[0] == "~")) + " " + _inline(line.strip()), ""]
            i += 2
            continue
        if re.fullmatch(r"=+( +=+)+", line.strip()):  # a reST simple table: as it is, preformatted
            j = i + 1
            ends = 1
            while j < len(lines) and ends < 3:
                ends += bool(re.fullmatch(r"=+( +=+)+", lines[j].strip()))
                j += 1
            out += ["```text", *lines[i:j], "```", ""]
            i = j
            continue
        if line.strip() and not line.startswith(" ") and nxt.startswith("    ") and not line.rstrip().endswith("::"):
            j = i + 1
            body = []
            while j < len(lines) and (lines[j].startswith("    ") or not lines[j].strip()):
                if not lines[j].strip() and (j + 1 >= len(lines) or not lines[j + 1].startswith("    ")):
                    break
                body.append(lines[j].strip())
                j += 1
            out += [f"- **{_inline(line.strip())}**: {_inline(' '.join(body))}"]
            i = j
            continue
        if line.rstrip().endswith("::"):
            head = line.rstrip()[:-2].rstrip()
            j = i + 1
            while j < len(lines) and not lines[j].strip():
                j += 1
            k = j
            while k < len(lines) and (lines[k].startswith(" ") or not lines[k].strip()):
                k += 1
            block = textwrap.dedent("\n".join(lines[j:k])).strip("\n")
            out[-1:] = [out[-1] + " " + _inline(head) + ":"] if out and out[-1] and head else out[-1:]
            if head and not (out and out[-1].endswith(_inline(head) + ":")):
                out.append(_inline(head) + ":")
            lang = "toml" if "=" in block else "python"
            out += ["", f"```{lang}", block, "```", ""]
            i = k
            continue
        if line.strip():
            if out and out[-1] and not out[-1].startswith(("#", "```", "- **")):
                out[-1] += " " + _inline(line.strip())
            else:
                out.append(_inline(line.strip()))
        elif out and out[-1]:
            out.append("")
        i += 1
    text = "\n".join(out)
    return re.sub(r"\n{3,}", "\n\n", text).strip() + "\n"


def _doc_toml_blocks(doc: str) -> list:
    """Every literal block (after ``::``) of ``doc`` that is TOML, parsed."""
    out = []
    for m in re.finditer(r"::\n\n((?:(?: {4}.*)?\n)+)", textwrap.dedent(doc)):
        try:
            out.append(tomllib.loads(textwrap.dedent(m.group(1))))
        except tomllib.TOMLDecodeError:
            pass
    return out


def _doc_example(doc: str, after: str) -> str:
    """The literal block of ``doc`` that follows the first ``::`` after the text ``after``."""
    rest = doc[doc.index(after):]
    body = rest[rest.index("::\n") + 3:]
    lines = body.splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.strip())
    end = next((i for i in range(start, len(lines)) if lines[i].strip() and not lines[i].startswith(" ")),
               len(lines))
    return textwrap.dedent("\n".join(lines[start:end])).strip("\n") + "\n"


def toml_keys(d, prefix: str = "") -> set:
    """Every key of a parsed TOML document, the bare and the dotted ones (``gyro``, ``gyro.bias``)."""
    keys = set()
    items = d.items() if isinstance(d, dict) else ()
    for k, v in items:
        keys |= {k, prefix + k}
        if isinstance(v, dict):
            keys |= toml_keys(v, prefix + k + ".")
        elif isinstance(v, list):
            for e in v:
                keys |= toml_keys(e, prefix + k + ".")
    return keys


def study_format_page() -> str:
    """docs/study-format.md from the :mod:`covana.studies.study` docstring."""
    import covana.studies.study as st

    doc = textwrap.dedent(st.__doc__)
    title, _, body = doc.strip().partition("\n")
    # the paragraph about the Python modules behind the format is for programmers: left out
    body = re.sub(r"\nThis module is the public face.*?\n\n", "\n\n", body, flags=re.DOTALL)
    return ("<!-- Generated from the docstring of covana/studies/study.py by tests/test_help_and_files.py:"
            " edit the docstring, then run python tests/test_help_and_files.py -->\n"
            f"# Study files\n\n{_inline(title.strip())}\n\n" + rst_to_markdown(body) +
            "\nCommands: `covana trade STUDY.toml`, `covana check STUDY.toml`, `covana allocate STUDY.toml`, "
            "`covana report STUDY.toml`. Sensor files (inline sensors, `base`): "
            "[sensor-format.md](sensor-format.md).\n")


def _term_rows():
    """(key, shape, unit, valid range) of every term of a sensor file."""
    from covana.sensors import terms as tm

    shape = {"vec3": "scalar or 3-vector (x, y, z)", "mat3": "scalar, 3-vector (diagonal) or 3x3",
             "misalign": "3x3 (off-diagonal) or 0", "scalar": "scalar", "noise": "table { sigma, model, tau } "
             "or a sigma", "white": "scalar or 3-vector", "random-walk": "scalar or 3-vector",
             "flicker": "scalar or 3-vector, or { value, band }", "gm-list": "list of { sigma, tau }"}
    rows = []
    for section, terms in tm._TERMS.items():
        for name, kind in terms.items():
            key = f"{section}.{name}"
            if key in tm.NOISE_UNITS:
                units = ", ".join(f"{u} ({m})" for m, u in tm.NOISE_UNITS[key].items())
                hi = max(tm.NOISE_LIMITS[key].values())
                rows.append((key, shape[kind], f"sigma: {units}", f"0 to {hi:g} in its unit"))
                lo_t, hi_t = tm.TAU_RANGE_S
                rows.append((f"{key}.tau", "scalar", tm.TERM_UNITS[f"{key}.tau"],
                             f"{lo_t:g} to {hi_t:g} s (default {tm.DEFAULT_TAU_S:g} s with model "
                             f"{tm.DEFAULT_NOISE_MODEL})"))
            elif key in tm.STOCHASTIC_UNITS:
                lo_b, hi_b = tm.FLICKER_BAND_S
                extra = f"; band default {lo_b:g} to {hi_b:g} s" if kind == "flicker" else (
                    "; tau in s" if kind == "gm-list" else "")
                rows.append((key, shape[kind], tm.STOCHASTIC_UNITS[key] + extra,
                             f"0 to {tm.STOCHASTIC_LIMITS[key]:g} {tm.STOCHASTIC_UNITS[key]}"))
            else:
                hi = tm.TERM_LIMITS[key]
                rows.append((key, shape[kind], tm.TERM_UNITS[key], f"-{hi:g} to {hi:g} {tm.TERM_UNITS[key]}"))
    return rows


def sensor_key_table() -> str:
    """The table of every key of a sensor file, its unit and range, from the tables of
    covana.sensors.terms: the generated part of docs/sensor-format.md (the rest of the page is
    written by hand, issue 17: the docstrings' fragments read badly as a user's page)."""
    table = ["| key | shape | unit (a bare number takes the first) | valid range |", "|---|---|---|---|"]
    table += [f"| `{k}` | {s} | {u} | {r} |" for k, s, u, r in _term_rows()]
    return "\n".join(table) + "\n"


_TABLE_START = "(python tests/test_help_and_files.py rewrites it); the rest of the page is written by hand. -->\n\n"
_TABLE_END = "\n<!-- end of the generated table -->"


def _sensor_page_with_table() -> str:
    page = SENSOR_PAGE.read_text(encoding="utf-8")
    head, start, rest = page.partition(_TABLE_START)
    _old, end, tail = rest.partition(_TABLE_END)
    assert start and end, "docs/sensor-format.md: the markers around the generated table are missing"
    return head + start + sensor_key_table() + end + tail


def _write_pages() -> None:
    STUDY_PAGE.write_text(study_format_page(), encoding="utf-8")
    SENSOR_PAGE.write_text(_sensor_page_with_table(), encoding="utf-8")
    print(f"wrote {STUDY_PAGE} and {SENSOR_PAGE}")


# -- the parser ------------------------------------------------------------------------------
def _sub_parsers():
    from covana.app.cli import build_parser

    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return sub.choices


def _arguments():
    """(command, name, action) of every argument of every sub-command but -h."""
    for command, p in _sub_parsers().items():
        for a in p._actions:
            if not isinstance(a, argparse._HelpAction):
                yield command, ("/".join(a.option_strings) or a.metavar or a.dest), a


def _names_unit(text: str, unit: str) -> bool:
    """Whether ``text`` names ``unit`` as a word of its own (``s``, not the s of m/s or of days)."""
    return re.search(rf"(?<![\w/^]){re.escape(unit)}(?![\w/^])", text) is not None


#: Name endings of options that carry a unit, and the unit the help must name.
UNIT_OF_SUFFIX = {"_s": "s", "_hz": "Hz", "_deg": "deg", "_m": "m", "_gb": "GB"}


def test_there_are_the_commands_of_the_readme():
    assert len(_sub_parsers()) >= 13


def test_every_argument_of_every_command_has_a_help():
    bare = [f"{c} {n}" for c, n, a in _arguments() if not (a.help and a.help.strip()) or a.help == argparse.SUPPRESS]
    assert bare == []


def test_helps_name_the_unit_and_the_default():
    missing = []
    for command, name, a in _arguments():
        text = a.help or ""
        unit = next((u for suffix, u in UNIT_OF_SUFFIX.items() if a.dest.endswith(suffix)), None)
        if unit is not None and not _names_unit(text, unit):
            missing.append(f"{command} {name}: no unit {unit!r} in {text!r}")
        has_default = a.default not in (None, False, argparse.SUPPRESS) and not a.required
        if has_default and "default" not in text:
            missing.append(f"{command} {name}: default {a.default!r} not in {text!r}")
        if a.option_strings and a.required and "required" not in text:
            missing.append(f"{command} {name}: required, not said in {text!r}")
        for choice in a.choices or ():
            if isinstance(a.choices, (list, tuple)) and choice not in text:
                missing.append(f"{command} {name}: choice {choice!r} undescribed in {text!r}")
    assert missing == []


def test_the_unit_check_can_fail():
    """The keyword check of the test above finds a help without its unit."""
    assert not _names_unit("output interval (default 1)", "s")
    assert _names_unit("output interval in s (default 1 s)", "s")
    assert _names_unit("output times (s); at most 366 days", "s")
    assert not _names_unit("speed in m/s (default 0 m/s)", "m")
    assert not _names_unit("memory (default: half of it, GBs)", "GB")


def _help(command: str) -> str:
    return _sub_parsers()[command].format_help()


@pytest.mark.parametrize("command", ["trade", "check", "allocate", "report"])
def test_study_commands_point_to_the_study_page(command):
    assert "docs/study-format.md" in " ".join(_help(command).split())


@pytest.mark.parametrize("command", ["response", "budget", "linearity", "propagate", "validate", "simulate",
                                     "allan"])
def test_sensor_commands_point_to_the_sensor_page(command):
    assert "docs/sensor-format.md" in " ".join(_help(command).split())


def test_aiding_options_point_to_the_aiding_page():
    helps = [a.help for c, n, a in _arguments() if n == "--aiding"]
    assert len(helps) >= 4 and all("docs/aiding.md" in h for h in helps)
    for page in ("aiding.md", "study-format.md", "sensor-format.md"):
        assert (DOCS / page).is_file()


# -- the pages -------------------------------------------------------------------------------
def test_the_study_page_is_generated_from_the_docstring():
    assert STUDY_PAGE.read_text(encoding="utf-8") == study_format_page(), REGENERATE


def test_the_study_page_has_every_key_of_the_docstring_example():
    import covana.studies.study as st

    example = _doc_example(st.__doc__, "Study file format")
    keys = toml_keys(tomllib.loads(example))
    assert {"scenarios", "times_s", "requirement", "allocate", "costs", "sweep", "over_s", "grades"} - keys <= {
        "grades"}  # grades is commented in the example; the rest are keys of it
    page = STUDY_PAGE.read_text(encoding="utf-8")
    absent = sorted(k for k in keys if not re.search(rf"(?<![\w.]){re.escape(k.split('.')[-1])}\b", page))
    assert absent == [], REGENERATE
    assert example.strip() in page, REGENERATE


def test_the_sensor_page_is_generated_and_has_every_key_with_its_unit():
    from covana.sensors import terms as tm

    page = SENSOR_PAGE.read_text(encoding="utf-8")
    assert page == _sensor_page_with_table(), REGENERATE
    rows = {ln.split("|")[1].strip(" `"): ln for ln in page.splitlines() if ln.startswith("| `")}
    for key, unit in {**tm.TERM_UNITS, **tm.STOCHASTIC_UNITS}.items():
        assert key in rows and unit in rows[key], key
    for key, units in tm.NOISE_UNITS.items():
        assert all(u in rows[key] for u in units.values()), key
    import covana.sensors.files as files

    blocks = _doc_toml_blocks(files.__doc__)
    assert len(blocks) >= 2  # the file example and the stochastic terms' example
    for block in blocks:
        for k in toml_keys(block):
            assert re.search(rf"(?<![\w.]){re.escape(k.split('.')[-1])}\b", page), k


# -- error lines -----------------------------------------------------------------------------
@pytest.mark.parametrize("argv, word", [
    (["budget"], "SCENARIO"),
    (["budget", "flight", "--imu", "fog-910", "--times", "10", "--bogus"], "--bogus"),
    (["budget", "flight", "--imu", "fog-910", "--times", "10", "--format", "xml"], "--format"),
    (["budget", "flight", "--imu", "fog-910", "--times", "10", "--by", "sensor"], "--by"),
    (["validate", "flight", "--imu", "fog-910", "--runs", "1"], "--runs"),
    (["nosuch"], "nosuch"),
])
def test_argparse_errors_are_one_line(argv, word, capsys):
    from covana.app.cli import main

    with pytest.raises(SystemExit) as e:
        main(argv)
    err = capsys.readouterr().err
    assert e.value.code == 2
    assert err.count("\n") == 1 and err.startswith("covana: error: ") and word in err and "usage" not in err
    if argv and argv[0] == "budget":
        assert "covana budget --help" in err  # the sub-command's help, an unknown option included


@pytest.mark.parametrize("argv, word", [
    (["budget", "nosuch-scenario", "--imu", "fog-910", "--times", "10"], "SCENARIO: "),
    (["budget", "flight", "--imu", "nosuch-imu", "--times", "10"], "--imu: "),
    (["trade", "nosuch-study.toml"], "STUDY.toml: "),
    (["allan", "nosuch-imu"], "SENSOR: "),
    (["trajectory", "--out", "x.csv"], "SCENARIO: "),
])
def test_errors_use_the_users_words(argv, word, capsys):
    from covana.app.cli import main

    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("covana: error: " + word) and err.count("\n") == 1
    assert not re.search(r"path_or_name|n_runs|\bsensor:", err)


def test_library_keywords_become_options_and_prefixes_are_not_repeated():
    from covana.app.cli import _option_message
    from covana.errors import CovanaValueError

    assert _option_message(CovanaValueError("n_runs: expected at least 2 runs, found 1"), "validate") == \
        "--runs: expected at least 2 runs, found 1"
    assert _option_message(CovanaValueError("--times: --times: expected seconds"), "budget") == \
        "--times: expected seconds"
    assert _option_message(CovanaValueError("rate_hz: rate_hz: expected > 0"), "simulate") == \
        "--rate-hz: expected > 0"
    assert _option_message(CovanaValueError("study.toml: times_s: expected s"), "trade") == \
        "study.toml: times_s: expected s"  # a study file's key keeps its name


# -- files -----------------------------------------------------------------------------------
def test_trajectory_csv_keeps_full_precision(tmp_path, capsys):
    """lat/lon read back within 1e-10 deg (0.01 mm; %.10g gave ~1e-8 deg, 1 mm): exactly, as every
    float is written by repr.  The old format is shown to fail the same bound."""
    import pandas as pd

    from covana.app.analysis_commands import trajectory_table
    from covana.app.cli import main
    from covana.nav.trajectory import load_path

    out = tmp_path / "f.csv"
    assert main(["trajectory", "flight", "--rate-hz", "2", "--out", str(out)]) == 0
    back = pd.read_csv(out)
    ref = trajectory_table(load_path("flight"), 2.0)
    assert list(back.columns) == list(ref.columns)
    latlon = ["lat_deg", "lon_deg"]
    err = np.max(np.abs(back[latlon].to_numpy() - ref[latlon].to_numpy()))
    assert err <= 1e-10, err
    old = np.vectorize(lambda v: float(f"{v:.10g}"))(ref[latlon].to_numpy())
    assert np.max(np.abs(old - ref[latlon].to_numpy())) > 1e-10  # the bound tells the formats apart
    np.testing.assert_array_equal(back.to_numpy(), ref.to_numpy())


@pytest.mark.parametrize("mask", [0o022, 0o027, 0o002])
def test_output_files_honour_the_umask(tmp_path, mask, capsys):
    from covana.app.cli import main
    from covana.io import current_umask, write_text_atomic

    old = os.umask(mask)
    try:
        assert current_umask() == mask
        p = write_text_atomic(tmp_path / "a.txt", "x\n")
        assert p.stat().st_mode & 0o777 == 0o666 & ~mask
        out = tmp_path / "t.csv"
        assert main(["trajectory", "flight", "--rate-hz", "1", "--duration-s", "5", "--out", str(out)]) == 0
        assert out.stat().st_mode & 0o777 == 0o666 & ~mask
    finally:
        os.umask(old)
    assert os.umask(old) == old  # restored


_COVANA = [sys.executable, "-c", "import sys; from covana.app.cli import main; sys.exit(main())"]


def test_a_closed_stdout_ends_quietly_with_status_0():
    """The reader has gone before covana writes (deterministic, unlike a race with head):
    every write is EPIPE."""
    r, w = os.pipe()
    os.close(r)
    try:
        p = subprocess.run(_COVANA + ["trajectory", "--list"], stdout=w, stderr=subprocess.PIPE, text=True,
                           timeout=120)
    finally:
        os.close(w)
    assert p.returncode == 0 and p.stderr == ""


def test_head_minus_one_exits_0_with_empty_stderr():
    cmd = " ".join(f"'{c}'" for c in _COVANA) + " trajectory --list | head -1"
    p = subprocess.run(["bash", "-c", f"set -o pipefail; {cmd}"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and p.stderr == "" and p.stdout.count("\n") == 1


if __name__ == "__main__":  # regenerate the pages from the docstrings
    _write_pages()
