"""The file-format pages say what the readers do (issue 17 item 6).

* docs/trajectory-format.md: every fenced TOML block parses and builds a path; every key the
  trajectory reader accepts (the start's and every segment kind's fields, from the reader's own
  dataclasses, and the top-level keys) is documented in its section; the CSV columns are the
  reader's and the writer's.
* docs/sensor-format.md: every fenced TOML block loads as a sensor, and the accuracy the page
  states for the flicker approximation (2.0 % over the default band, 3 % over any) is the one
  measured here from the Gauss-Markov terms' power spectral density, integrated numerically
  (independent of covana's closed forms).
"""

import dataclasses
import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
TRAJECTORY_PAGE = ROOT / "docs" / "trajectory-format.md"
SENSOR_PAGE = ROOT / "docs" / "sensor-format.md"


def _toml_blocks(page: Path) -> list:
    return re.findall(r"```toml\n(.*?)```", page.read_text(encoding="utf-8"), flags=re.DOTALL)


def _section(text: str, heading: str) -> str:
    """The text of the section whose heading is ``heading``, up to the next heading of any level."""
    start = text.index(heading + "\n")
    nxt = re.search(r"\n#{1,3} ", text[start + len(heading):])
    return text[start:start + len(heading) + (nxt.start() if nxt else len(text))]


# -- docs/trajectory-format.md ---------------------------------------------------------------------
def test_trajectory_page_blocks_build_paths(tmp_path):
    from covana.nav.trajectory import load_path, scenario

    blocks = _toml_blocks(TRAJECTORY_PAGE)
    assert len(blocks) >= 4
    kinds = set()
    for i, block in enumerate(blocks):
        doc = tomllib.loads(block)
        kinds |= {s["kind"] for s in doc["segment"]}
        for seg in doc["segment"]:
            if seg["kind"] == "csv":  # the CSV it names: a written trajectory (its first ten columns)
                scenario("flight").sample(1.0).to_pandas().to_csv(tmp_path / seg["file"], index=False)
        f = tmp_path / f"block{i}.toml"
        f.write_text(block, encoding="utf-8")
        path = load_path(f)
        assert path.duration_s > 0 and path.name == doc.get("name", f.stem)
    assert {"hold", "turn", "boost", "csv", "accelerate", "climb", "level_off"} <= kinds


def test_the_flight_block_is_the_builtin_flight():
    from covana.nav.trajectory import scenario
    from covana.nav.trajectory.files import _load_toml

    (block,) = [b for b in _toml_blocks(TRAJECTORY_PAGE) if 'name = "flight"' in b]
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "flight.toml"
        f.write_text(block, encoding="utf-8")
        mine = _load_toml(f)
    ref = scenario("flight")
    assert mine.duration_s == pytest.approx(ref.duration_s, abs=1e-9)
    a, b = mine.evaluate(np.array([100.0, 400.0, 600.0])), ref.evaluate(np.array([100.0, 400.0, 600.0]))
    np.testing.assert_allclose(a.v_n, b.v_n, rtol=0, atol=1e-9)  # the same segments: the same path (m/s)


def test_every_key_the_trajectory_reader_accepts_is_documented():
    from covana.nav.trajectory import SEGMENT_KINDS, Start
    from covana.nav.trajectory.files import _TOP_KEYS

    text = TRAJECTORY_PAGE.read_text(encoding="utf-8")

    def keys(cls):
        out = set()
        for f in dataclasses.fields(cls):
            out.add(f.name)
            if f.metadata.get("base"):
                out.add(f.metadata["base"])
        return out

    sections = {"start": (_section(text, "## `[start]`"), Start)}
    sections |= {kind: (_section(text, f"### `{kind}`"), cls) for kind, cls in SEGMENT_KINDS.items()}
    missing = []
    for kind, (body, cls) in sections.items():
        missing += [f"{kind}.{k}" for k in sorted(keys(cls)) if f"`{k}`" not in body]
    assert missing == [], missing
    # every kind has its section, and the csv segment's own keys
    assert set(re.findall(r"^### `(\w+)`", text, flags=re.MULTILINE)) == set(SEGMENT_KINDS) | {"csv"}
    assert "`file`" in _section(text, "### `csv`")
    top = _section(text, "## The TOML file")
    assert all(f"`{k}`" in top or f"`[{k}]`" in top or f"`[[{k}]]`" in top for k in _TOP_KEYS), _TOP_KEYS


def test_the_documented_csv_columns_are_the_readers_and_the_writers():
    from covana.app.analysis_commands import TRAJECTORY_COLUMNS
    from covana.nav.trajectory import CSV_COLUMNS

    body = " ".join(_section(TRAJECTORY_PAGE.read_text(encoding="utf-8"), "## CSV files").split())
    assert ", ".join(CSV_COLUMNS) in body
    assert ", ".join(TRAJECTORY_COLUMNS) in body


# -- docs/sensor-format.md ---------------------------------------------------------------------------
def test_sensor_page_blocks_load_as_sensors(tmp_path):
    from covana.sensors import load_sensor

    blocks = _toml_blocks(SENSOR_PAGE)
    assert len(blocks) >= 2
    for i, block in enumerate(blocks):
        f = tmp_path / f"s{i}.toml"
        f.write_text(block, encoding="utf-8")
        load_sensor(f)


def _adev_from_psd(terms, tau):
    """ADEV of a sum of first-order Gauss-Markov processes from its two-sided PSD,
    S(f) = sum 2 sigma^2 tc / (1 + (2 pi f tc)^2), and AVAR(T) = 4 int_0^inf S(f) sin^4(pi f T) / (pi f T)^2 df
    (IEEE Std 952 annex C), integrated on a log grid of f (trapezoid in ln f)."""
    out = []
    for T in tau:
        u = np.linspace(math.log(1e-7 / T), math.log(50.0 / T), 200_001)
        f = np.exp(u)
        S = sum(2 * s * s * tc / (1 + (2 * math.pi * f * tc) ** 2) for s, tc in terms)
        x = math.pi * f * T
        g = 4 * S * np.sin(x) ** 4 / x ** 2 * f  # d f = f d u
        out.append(math.sqrt(float(np.sum((g[1:] + g[:-1]) * np.diff(u)) / 2)))
    return np.array(out)


def test_flicker_accuracy_stated_in_the_docs_is_the_measured_one():
    from covana.sensors.allan import flicker_terms

    floor = math.sqrt(2 * math.log(2) / math.pi)  # the ADEV floor per unit B
    text = " ".join(SENSOR_PAGE.read_text(encoding="utf-8").split())
    assert "within 2.0 % of 0.664 B over the default band, 1 s to 1e4 s, and within 3 % over any band" in text
    assert "2.98 %, for a band of 1 s to 200 s" in text
    # 0.05 %: the PSD integral's own accuracy here (checked on white noise below)
    default = np.abs(_adev_from_psd(flicker_terms(1.0), np.logspace(0, 4, 81)) / floor - 1)
    assert 0.019 < default.max() <= 0.0205
    worst = np.abs(_adev_from_psd(flicker_terms(1.0, (1.0, 200.0)), np.logspace(0, math.log10(200), 61)) / floor - 1)
    assert 0.029 < worst.max() <= 0.0305
    # the integral itself: a Gauss-Markov far beyond T is a random walk, K^2 T / 3 with K^2 = 2 sigma^2 / tc
    T = np.array([1.0, 10.0])
    np.testing.assert_allclose(_adev_from_psd([(1.0, 1e6)], T), np.sqrt(2.0 / 1e6 * T / 3), rtol=5e-4)


@pytest.mark.parametrize("command", ["trajectory", "budget", "validate"])
def test_scenario_help_points_to_the_trajectory_page(command, capsys):
    from covana.app.cli import main

    with pytest.raises(SystemExit):
        main([command, "--help"])
    assert "docs/trajectory-format.md" in "".join(capsys.readouterr().out.split())
