"""The GUI's sensor editor (issue 12 item 8): edit boxes per term and axis in datasheet units.

Driven headless with Streamlit's AppTest.  The expected numbers are the library's for a
sensor edited here independently of the page (``SensorModel.with_term`` on the
catalogue's model, values written in their datasheet units), propagated with the same
path, output times and baro loop as the page's defaults; the page and the test call the
same functions on equal inputs, so only float rounding may differ (1e-9 relative: far
below the 20 % change of the gyro bias the test makes, far above the round-off of the
sensor file's 15 significant digits, ~1e-15).
"""

from pathlib import Path

import numpy as np
import pytest
from gui_browser import app_page, needs_chromium, no_trouble

from covana.app.gui_editor import box_key, edited_model, editable_terms, sensor_tag, sensor_text, widget_key
from covana.lincov.budget import budget, budget_table
from covana.lincov.propagate import analyse
from covana.nav.strapdown import BaroLoop
from covana.nav.trajectory import scenario
from covana.sensors import load_sensor

pytest.importorskip("streamlit.testing.v1")
TIMES = [150.0, 300.0, 600.0]  # the page's default output times on the 600 s flight
RTOL = 1e-9


_page, _no_trouble = app_page, no_trouble


def _library_budget(sensor):
    path = scenario("flight")
    a = analyse(path, sensor, times_s=TIMES, baro=BaroLoop.at_path_start(path, 100.0))
    return budget_table(budget(a), 600.0), a.sigma().iloc[-1]


def _box(sensor, path, comp):
    """The page's widget key of a box of a catalogue sensor (keyed by the sensor: issue 17)."""
    return widget_key(sensor_tag(load_sensor(sensor)), box_key(path, None, comp))


def _metric(at, label_start):
    (m,) = [m for m in at.metric if m.label.startswith(label_start)]
    return float(m.value.replace(",", ""))


def test_boxes_start_at_the_sensor_values_and_change_nothing_untouched():
    m = load_sensor("dtg-t100")
    terms = {(t.path, t.part): t for t in editable_terms(m)}
    assert [b.value for b in terms[("gyro.bias", None)].boxes] == pytest.approx([25.0] * 3, rel=1e-12)
    assert terms[("gyro.bias", None)].unit == "deg/h" and terms[("accel.bias", None)].unit == "ug"
    assert [b.value for b in terms[("gyro.random_drift", "tau")].boxes] == [3600.0]
    # the misalignment's six off-diagonal entries, in the file's arcsec
    assert [b.value for b in terms[("gyro.misalignment", None)].boxes] == pytest.approx(
        [-100, 100, 100, -100, -100, 100], rel=1e-12)
    for path in ("gyro.arw", "gyro.rrw", "gyro.bias_instability", "accel.vrw", "accel.acc_rw"):
        assert path in {p for p, _ in terms}, path
    assert edited_model(m, {}) is m


def test_a_matrix_term_keeps_its_off_diagonal_entries():
    m = load_sensor("dtg-t100")  # mass unbalance: a full matrix in deg/h/g
    e = edited_model(m, {box_key("gyro.mass_unbalance", None, "z"): 7.0})
    k = np.pi / 180 / 3600 / 9.80665  # deg/h/g in SI (standard gravity)
    want = np.array([[5, -5, 0], [5, 5, 0], [0, 5, 7]]) * k
    assert np.allclose(e.gyro.mass_unbalance, want, rtol=1e-9, atol=0)
    assert not np.allclose(m.gyro.mass_unbalance, want, rtol=1e-9, atol=0)


def test_stochastic_terms_per_axis():
    m = load_sensor("nav-rlg")
    e = edited_model(m, {box_key("gyro.arw", None, "y"): 0.004, box_key("accel.vrw", None, "z"): 30.0})
    expect = m.with_term("gyro.arw", [0.002, 0.004, 0.002]).with_term("accel.vrw", [10.0, 10.0, 30.0])
    assert e.isclose(expect.replace(name=e.name), rtol=1e-12) and e.name == "nav-rlg-edited"


def test_edited_gyro_bias_x_gives_the_librarys_budget(tmp_path):
    at = _page()
    _no_trouble(at)
    before = _metric(at, "horizontal DRMS (m) at 600 s")
    at.number_input(key=_box("dtg-t100", "gyro.bias", "x")).set_value(30.0).run()
    _no_trouble(at)
    edited = load_sensor("dtg-t100").with_term("gyro.bias", [30.0, 25.0, 25.0])
    expected, sig = _library_budget(edited)
    shown = at.tabs[0].dataframe[0].value
    assert shown.loc["gyro.bias", "horiz_m"] == pytest.approx(expected.loc["gyro.bias", "horiz_m"], rel=RTOL)
    assert np.allclose(shown.loc[expected.index].to_numpy(float), expected.to_numpy(float), rtol=RTOL)
    unedited, _ = _library_budget(load_sensor("dtg-t100"))
    assert abs(shown.loc["gyro.bias", "horiz_m"] / unedited.loc["gyro.bias", "horiz_m"] - 1) > 0.01
    assert _metric(at, "horizontal DRMS (m) at 600 s") == pytest.approx(sig.horiz_m, rel=1e-3)
    assert _metric(at, "horizontal DRMS (m) at 600 s") != before
    # the page names the sensor as the user knows it, never the file behind the edit
    shown_text = " ".join(c.value for c in at.caption)
    assert "dtg-t100 (edited) on flight" in shown_text and "covana-gui" not in shown_text
    # the download: a sensor file that --imu loads back to the edited model
    (code,) = [c.value for c in at.code if c.language == "toml"]
    f = tmp_path / "edited.toml"
    f.write_text(code, encoding="utf-8")
    loaded = load_sensor(str(f))
    assert loaded.isclose(edited.replace(name="dtg-t100-edited"), rtol=1e-12)
    assert code.strip() == sensor_text(loaded).strip()  # the download is this text (st.code drops the last newline)
    assert at.get("download_button"), "no download button"


@pytest.mark.slow  # a long page run: the default run keeps a faster test of the same path
def test_an_absent_stochastic_term_can_be_added():
    at = _page()
    at.number_input(key=_box("dtg-t100", "gyro.arw", "z")).set_value(0.05).run()
    _no_trouble(at)
    expected, _ = _library_budget(load_sensor("dtg-t100").with_term("gyro.arw", [0.0, 0.0, 0.05]))
    shown = at.tabs[0].dataframe[0].value
    assert "gyro.arw" in shown.index
    assert shown.loc["gyro.arw", "horiz_m"] == pytest.approx(expected.loc["gyro.arw", "horiz_m"], rel=RTOL)


def test_a_bad_value_is_one_red_line_and_a_new_sensor_resets_the_boxes():
    at = _page()
    at.number_input(key=_box("dtg-t100", "gyro.bias", "x")).set_value(1e9).run()
    assert not at.exception
    (err,) = [e.value for e in at.error]
    assert "gyro.bias" in err and "deg/h" in err and "valid range" in err
    at.selectbox(key="sensor").set_value("fog-910").run()
    _no_trouble(at)
    fog = load_sensor("fog-910")
    assert at.number_input(key=_box("fog-910", "gyro.bias", "x")).value == pytest.approx(
        float(fog.gyro.bias[0]) / (np.pi / 180 / 3600), rel=1e-12)
    expected, _ = _library_budget(fog)
    shown = at.tabs[0].dataframe[0].value
    assert np.allclose(shown.loc[expected.index].to_numpy(float), expected.to_numpy(float), rtol=RTOL)


def test_an_upload_is_named_by_its_own_name():
    """The upload's (path, name): the page names it by the name, the path is a temporary copy."""
    from types import SimpleNamespace

    from covana.app.gui import _typed_or_uploaded

    data = sensor_text(load_sensor("nav-rlg")).encode()
    up = SimpleNamespace(name="my-imu.toml", getvalue=lambda: data)
    st = SimpleNamespace(sidebar=SimpleNamespace(text_input=lambda *a, **k: "", file_uploader=lambda *a, **k: up))
    path, name = _typed_or_uploaded(st, "sensor", "sensor", [".toml"])
    assert name == "my-imu.toml" and path != name and Path(path).read_bytes() == data
    assert load_sensor(path).isclose(load_sensor("nav-rlg"), rtol=1e-12)


# -------------------------------------------------------------------------------------------------
# the served page in a real browser (issue 12 item 9)

_BOX = "document.querySelector('.st-key-%s input')"


async def _edit_in_browser(ws_url: str, key: str, value: str, out: Path, timeout_s: float) -> tuple:
    """Over the DevTools protocol: wait for the page, open the editor tab, type ``value`` into
    the box ``key`` as a user does (click, select all, type, Enter), wait for the edited
    page, screenshot the editor (editor.png beside ``out``), open the Budget tab and
    screenshot it (``out``); the page's state before and after."""
    import asyncio

    from gui_browser import Page, centre_of, tab_js

    async with Page(ws_url, timeout_s) as page:
        await page.call("Emulation.setDeviceMetricsOverride", width=1500, height=1400, deviceScaleFactor=1,
                        mobile=False)
        before = await page.settled(lambda s: s["metrics"] > 0)
        await page.click(await page.until(centre_of(tab_js("Sensor editor"))))
        await page.click(await page.until(centre_of(_BOX % key)))
        await page.value(f"(() => {{{_BOX % key}.select(); return 'true';}})()")
        await page.type_text(value)
        await page.key("Enter", "Enter", 13)
        await asyncio.sleep(1.0)
        after = await page.settled(lambda s: "(edited) on" in s["text"])
        await asyncio.sleep(1.0)
        await page.screenshot(out.with_name("editor.png"))
        await page.click(await page.until(centre_of(tab_js("Budget"))))
        await asyncio.sleep(1.5)  # the table and chart drawn
        after = await page.settled()
        await page.screenshot(out)
        for tab, name in (("Two sensors", "two-sensors.png"), ("Flight", "flight.png")):
            await page.click(await page.until(centre_of(tab_js(tab))))
            await asyncio.sleep(2.0)  # the figures decoded
            await page.settled()
            await page.screenshot(out.with_name(name))
        return before, after


@pytest.mark.slow  # the served page driven in Chromium (about 25 s); the default run keeps the editor's AppTest tests and test_gui_sensor_state's browser test
@needs_chromium
def test_the_served_page_edits_a_sensor_in_a_browser(tmp_path):
    """Headless chromium types a gyro bias x of 30 deg/h into the served page's editor: the
    page's horizontal DRMS becomes the library's value for the edited sensor (it was the
    catalogue sensor's), no exception box; screenshots editor.png and edited-budget.png are
    kept in the test's folder."""
    import asyncio

    from gui_browser import chromium_page, free_port, served
    from covana.app.gui import format_value

    port = free_port()
    shot = tmp_path / "edited-budget.png"
    with served(port), chromium_page(f"http://127.0.0.1:{port}/", tmp_path / "profile") as ws_url:
        before, after = asyncio.run(_edit_in_browser(ws_url, _box("dtg-t100", "gyro.bias", "x"), "30", shot, 180))
    label = "horizontal DRMS (m) at 600 s"
    _, sig0 = _library_budget(load_sensor("dtg-t100"))
    _, sig1 = _library_budget(load_sensor("dtg-t100").with_term("gyro.bias", [30.0, 25.0, 25.0]))
    assert format_value(sig0.horiz_m) != format_value(sig1.horiz_m)
    assert f"{label}\n\n{format_value(sig0.horiz_m)}" in before["text"]
    assert after["exceptions"] == 0, after["text"][-2000:]
    assert f"{label}\n\n{format_value(sig1.horiz_m)}" in after["text"], after["text"][:1500]
    assert "dtg-t100 (edited) on flight" in after["text"] and "covana-gui" not in after["text"]
    for name in ("editor.png", "two-sensors.png", "flight.png"):
        assert shot.with_name(name).stat().st_size > 10_000, name
