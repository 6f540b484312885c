"""The GUI never shows numbers that are not the named sensor's (issue 17 item 2).

The bug: the editor's number boxes had one key for every sensor (``edit-gyro-bias-x``), and
Streamlit identifies a keyed box by its key alone; the browser kept the values it showed for
dtg-t100 under that identity and sent them back on the next rerun after tactical-mems was
picked.  Open the page, pick tactical-mems (right: 11,462 m), pick the scenario stationary and
then flight: the page said "tactical-mems (edited)", 53,019 m (dtg-t100's terms on
tactical-mems' name) and the stochastic terms were gone.  Streamlit's AppTest does not keep
widget values as a browser does, so the steps run in headless chromium
(:func:`test_the_issues_steps_in_a_browser`, slow: the 41 h stationary case; the default run
keeps :func:`test_a_rerun_after_a_sensor_change_keeps_the_sensors_numbers`, the same bug with
the 63 s ballistic scenario in between).

Expected numbers are the library's (`covana.lincov.propagate.analyse`,
`covana.aided.closed_loop.analyse_aided`, `covana.lincov.budget.budget`) on the page's default
inputs (the 600 s flight, output times 150, 300, 600 s, baro loop 100 s), computed here; the
page shows 4 significant digits (`covana.app.gui.format_value`), compared as that text.
"""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import numpy as np
import pytest
from gui_browser import Page, app_page, centre_of, chromium_page, free_port, needs_chromium, no_trouble, served, tab_js

from covana.app.gui import format_value
from covana.app.gui_editor import box_key, edited_model, is_edited, sensor_tag, widget_key
from covana.lincov.budget import budget, budget_table
from covana.lincov.propagate import analyse
from covana.nav.strapdown import BaroLoop
from covana.nav.trajectory import scenario
from covana.sensors.catalogue import load_sensor

pytest.importorskip("streamlit.testing.v1")
TIMES = [150.0, 300.0, 600.0]  # the page's default output times on the 600 s flight
LABEL = "horizontal DRMS (m) at 600 s"
# the Budget tab's share chart: Vega draws it after Streamlit has stopped running (on a slow
# machine, seconds later), so a step is read once its title is on the page too
CHART = "percent of the variance of horiz_m at 600 s"
ROOT = Path(__file__).resolve().parents[1]
# The page and this test call the same library functions on equal inputs: only float rounding
# may differ (1e-9 relative: far above it, far below any physical change).
RTOL = 1e-9


def _library(sensor: str):
    """(budget table at 600 s, 1-sigma at 600 s) of a catalogue sensor on the page's default flight."""
    path = scenario("flight")
    a = analyse(path, load_sensor(sensor), times_s=TIMES, baro=BaroLoop.at_path_start(path, 100.0))
    return budget_table(budget(a), 600.0), a.sigma().iloc[-1]


def _key(sensor: str, path: str, comp: str, part=None) -> str:
    return widget_key(sensor_tag(load_sensor(sensor)), box_key(path, part, comp))


def _captions(at) -> str:
    return " ".join(c.value for c in at.caption)


# -------------------------------------------------------------------------------------------------
# the editor's state, in Streamlit's AppTest

def test_edited_means_a_value_that_differs_from_the_sensors_file():
    m = load_sensor("tactical-mems")
    assert not is_edited(m, m)
    same = edited_model(m, {box_key("gyro.bias", None, "x"): 5.0})  # tactical-mems' own 5 deg/h
    assert not is_edited(same, m)
    assert not is_edited(m.replace(name="other"), m)  # the name alone is no edit
    assert is_edited(edited_model(m, {box_key("gyro.bias", None, "x"): 6.0}), m)


def test_the_editor_widgets_are_keyed_by_their_sensor():
    """A sensor's boxes never share a widget key (Streamlit's identity of a keyed box) with
    another sensor's; after a sensor change the boxes hold the new sensor's values and the
    page its numbers."""
    at = app_page()
    no_trouble(at)
    dtg = {w.key for w in at.number_input if w.key.startswith("edit-")}
    at.selectbox(key="sensor").set_value("tactical-mems").run()
    no_trouble(at)
    mems = {w.key for w in at.number_input if w.key.startswith("edit-")}
    assert min(len(dtg), len(mems)) > 30 and not dtg & mems
    assert at.number_input(key=_key("tactical-mems", "gyro.bias", "x")).value == pytest.approx(5.0, rel=1e-12)
    table, sig = _library("tactical-mems")
    shown = at.tabs[0].dataframe[0].value
    assert np.allclose(shown.loc[table.index].to_numpy(float), table.to_numpy(float), rtol=RTOL)
    assert "tactical-mems on flight" in _captions(at) and "(edited)" not in _captions(at)


def test_reset_puts_the_boxes_and_the_numbers_back():
    """The reset button sets every box to the sensor's own value through the session state
    (which Streamlit also sends to the browser), and the page shows the sensor's numbers."""
    at = app_page()
    key = _key("dtg-t100", "gyro.bias", "x")
    at.number_input(key=key).set_value(30.0).run()
    no_trouble(at)
    assert "dtg-t100 (edited) on flight" in _captions(at)
    at.button(key=f"editor_reset-{sensor_tag(load_sensor('dtg-t100'))}").click().run()
    no_trouble(at)
    assert at.number_input(key=key).value == pytest.approx(25.0, rel=1e-12)
    _, sig = _library("dtg-t100")
    (m,) = [m for m in at.metric if m.label == LABEL]
    assert m.value == format_value(sig.horiz_m) and "(edited)" not in _captions(at)


def test_an_out_of_range_edit_is_refused_at_the_top_and_shows_no_numbers():
    """Gyro bias x = 1e9 deg/h: one red line at the top of the page (above the tabs, naming the
    term, its unit and range), and no headline, budget or other tab's numbers: before, the
    headline and budget stayed on the unedited sensor, the error at the editor's bottom."""
    at = app_page()
    at.number_input(key=_key("dtg-t100", "gyro.bias", "x")).set_value(1e9).run()
    assert not at.exception
    assert not at.metric and not at.dataframe and not at.get("image") and not at.get("arrow_vega_lite_chart")
    (err,) = [e.value for e in at.error]
    assert all(not tab.error for tab in at.tabs)  # at the top, not in a tab
    assert err.startswith("sensor editor: gyro.bias") and "deg/h" in err and "valid range" in err
    editor = next(t for t in at.tabs if t.label == "Sensor editor")
    assert editor.number_input(key=_key("dtg-t100", "gyro.bias", "x")).value == 1e9  # still there to change
    at.number_input(key=_key("dtg-t100", "gyro.bias", "x")).set_value(30.0).run()
    no_trouble(at)
    assert "dtg-t100 (edited) on flight" in _captions(at) and at.metric


class _Stub:
    """Just enough of ``streamlit`` for `covana.app.gui_views.two_sensors_panel`: every control at
    its default, captions, errors and images recorded."""

    def __init__(self):
        self.captions, self.errors, self.images = [], [], []

    def columns(self, spec):
        return [self] * (spec if isinstance(spec, int) else len(spec))

    def selectbox(self, label, options, index=0, **k):
        return options[index]

    def multiselect(self, label, options, default=(), **k):
        return list(default)

    def checkbox(self, label, value=False, **k):
        return value

    def caption(self, text):
        self.captions.append(text)

    def error(self, text):
        self.errors.append(text)

    def image(self, png, **k):
        self.images.append(png)

    def cache_resource(self, **k):
        return lambda f: f


@pytest.fixture
def recorded_terms(monkeypatch):
    """(the GNSS outage example, the list that every `term_histories` result of the Two sensors
    panel is appended to)."""
    from covana.app import gui_views

    example = ROOT / "examples" / "aiding-gnss-outage.toml"
    if not example.is_file():
        pytest.skip("needs the repository's examples/ folder")
    shown = []
    real = gui_views.term_histories
    monkeypatch.setattr(gui_views, "term_histories", lambda a, qs: shown.append(real(a, qs)) or shown[-1])
    return example, shown


def _aided_terms_are_the_librarys(example, shown, rtol: float) -> None:
    """dtg-t100's and fog-910's per-source horizontal 1-sigma at 600 s, as the panel got them,
    are the library's aided budget of each."""
    from covana.aided.aiding import load_aiding
    from covana.aided.closed_loop import analyse_aided

    path, aiding = scenario("flight"), load_aiding(example)
    for sensor, h in zip(("dtg-t100", "fog-910"), shown, strict=True):
        a = analyse_aided(path, load_sensor(sensor), aiding, times_s=TIMES, baro=BaroLoop.at_path_start(path, 100.0))
        want = budget_table(budget(a), 600.0)
        for source in ("gyro.bias", "accel.bias"):
            assert h["horiz_m"].loc[600.0, source] == pytest.approx(want.loc[source, "horiz_m"], rel=rtol), source


def test_the_two_sensors_panel_with_an_aiding_analyses_both_sensors_aided(recorded_terms):
    """The lean variant of the page test below: the panel on an aided case with the page's
    analysis at the output times: both sensors' per-source 1-sigma at 600 s are the library's
    aided budget, and the tab says they are aided (it said "free inertial")."""
    from covana.app import gui_views
    from covana.app.gui import Case, file_stamps, run_analysis

    example, shown = recorded_terms
    case = Case("flight", "dtg-t100", tuple(TIMES), None, 100.0, None, file_stamps("flight", "dtg-t100", str(example)),
                str(example), None)
    st = _Stub()
    gui_views.two_sensors_panel(st, case, "dtg-t100", {}, run_analysis, True)
    assert not st.errors and len(st.images) == 1
    assert any("both aided by gnss-1hz-outage" in c for c in st.captions), st.captions
    _aided_terms_are_the_librarys(example, shown, RTOL)


@pytest.mark.slow  # two aided histories of 2401 times (about 40 s of CPU): the default run keeps the panel's test above
def test_the_two_sensors_tab_follows_the_aiding(recorded_terms):
    """With an aiding, both sensors of the Two sensors tab are analysed with it: the figure's
    per-source 1-sigma at 600 s is the library's aided budget of each sensor (fog-910's
    free-inertial gyro bias term is over 10x larger), and the tab says so."""
    import streamlit as st

    example, shown = recorded_terms
    st.cache_resource.clear()  # the figure's PNG is cached by its inputs: draw it afresh
    at = app_page()
    shown.clear()  # the free-inertial page's
    at.selectbox(key="aiding").set_value(example.name).run()
    no_trouble(at)
    two = next(t for t in at.tabs if t.label == "Two sensors")
    assert any("both aided by gnss-1hz-outage" in c.value for c in two.caption)
    assert len(shown) == 2  # dtg-t100 and fog-910 (the default beside it)
    # 1e-6: the page's history has 2401 output times, which split the model steps otherwise
    # (round-off only), far below the free-inertial / aided difference checked next
    _aided_terms_are_the_librarys(example, shown, 1e-6)
    free, _ = _library("fog-910")
    assert free.loc["gyro.bias", "horiz_m"] > 10 * shown[1]["horiz_m"].loc[600.0, "gyro.bias"]


# -------------------------------------------------------------------------------------------------
# the issue's steps in a real browser

_SELECTBOX = ("(() => {const b = [...document.querySelectorAll('[data-testid=stSelectbox]')]"
              ".find(e => e.innerText.split('\\n')[0].trim() === %s);"
              " if (!b) return null; b.scrollIntoView({block: 'center'}); const r = b.getBoundingClientRect();"
              " return JSON.stringify({x: r.x + r.width / 2, y: r.y + r.height - 18});})()")  # the box itself
_OPTION = "[...document.querySelectorAll('[role=option]')].find(e => e.innerText.trim() === %s)"


async def _choose(page: Page, label: str, option: str) -> None:
    """Pick ``option`` in the sidebar's select box ``label`` with mouse clicks, as a user does."""
    await page.click(await page.until(_SELECTBOX % json.dumps(label)))
    await page.click(await page.until(centre_of(_OPTION % json.dumps(option))))
    await asyncio.sleep(1.0)


async def _steps(ws_url: str, between: str, out: Path, timeout_s: float) -> dict:
    """Pick tactical-mems, then the scenario ``between``, then flight again; screenshots of each
    step and of the editor (beside ``out``); the page's state at each step."""
    states = {}
    async with Page(ws_url, timeout_s) as page:
        await page.call("Emulation.setDeviceMetricsOverride", width=1500, height=1300, deviceScaleFactor=1,
                        mobile=False)
        states["dtg-t100"] = await page.settled(lambda s: LABEL in s["text"])
        await _choose(page, "sensor", "tactical-mems")
        states["tactical-mems"] = await page.settled(
            lambda s: "tactical-mems" in s["text"] and LABEL in s["text"] and CHART in s["text"])
        await page.screenshot(out / "1-tactical-mems.png")
        await _choose(page, "scenario", between)
        states[between] = await page.settled(lambda s: f"on {between}" in s["text"])
        await page.screenshot(out / f"2-{between}.png")
        await _choose(page, "scenario", "flight")
        states["flight"] = await page.settled(
            lambda s: "on flight" in s["text"] and LABEL in s["text"] and CHART in s["text"])
        await page.screenshot(out / "3-flight-again.png")
        await page.click(await page.until(centre_of(tab_js("Sensor editor"))))
        await asyncio.sleep(1.5)
        states["editor"] = await page.settled()
        await page.screenshot(out / "4-editor.png")
    return states


def _sources_in_chart(text: str) -> list:
    """The source labels of the Budget tab's share chart, as the page's text lists them."""
    part = text.split(CHART, 1)[1].split("budget as CSV", 1)[0]
    return [line.strip() for line in part.splitlines() if line.strip()]


def _check_steps(states: dict, between: str) -> None:
    table, sig = _library("tactical-mems")
    dtg_table, dtg_sig = _library("dtg-t100")
    assert format_value(sig.horiz_m) != format_value(dtg_sig.horiz_m)
    for step in ("tactical-mems", "flight"):
        text = states[step]["text"]
        assert states[step]["exceptions"] == 0, text[-2000:]
        assert "tactical-mems on flight" in text and "(edited)" not in text, (step, text[:1500])
        assert f"{LABEL}\n\n{format_value(sig.horiz_m)}" in text, (step, text[:1500])
        sources = table.index.drop("total")
        shares = sources[(table.loc[sources, "horiz_m"] > 0).to_numpy()]
        assert sorted(_sources_in_chart(text)) == sorted(shares), step  # the stochastic terms among them
        for term in ("gyro.arw", "gyro.rrw", "gyro.bias_instability", "accel.vrw", "accel.acc_rw"):
            assert term in _sources_in_chart(text), (step, term)
    assert "(edited)" not in states[between]["text"]
    editor = states["editor"]["text"]
    assert "Every error term of tactical-mems" in editor and "(edited)" not in editor


@needs_chromium
def test_a_rerun_after_a_sensor_change_keeps_the_sensors_numbers(tmp_path):
    """The issue's steps with the 63 s ballistic scenario for the 41 h stationary one (the same
    reruns, a shorter analysis): tactical-mems' own numbers, not dtg-t100's, at every step."""
    port = free_port()
    with served(port), chromium_page(f"http://127.0.0.1:{port}/", tmp_path / "profile") as ws_url:
        states = asyncio.run(_steps(ws_url, "ballistic", tmp_path, 240))
    _check_steps(states, "ballistic")


@needs_chromium
@pytest.mark.slow  # the stationary step analyses 41 h (about 4 min under load); the default run keeps the ballistic one
def test_the_issues_steps_in_a_browser(tmp_path):
    """Issue 17's steps exactly: open the page (dtg-t100), pick tactical-mems, the scenario
    stationary, then flight: the headline is the library's 11,462 m of tactical-mems on flight,
    no "(edited)", the stochastic terms in the budget (before: 53,019 m, "(edited)", none)."""
    port = free_port()
    with served(port), chromium_page(f"http://127.0.0.1:{port}/", tmp_path / "profile") as ws_url:
        states = asyncio.run(_steps(ws_url, "stationary", tmp_path, 480))
    _check_steps(states, "stationary")
