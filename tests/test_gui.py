"""The GUI page shows the library's numbers, reports bad input in one line, and is served.

The page's content is driven headless with Streamlit's AppTest.  The served page:
`covana gui` runs in its own process group, which is ended as a whole (Streamlit is its
child) and checked empty afterwards; with a headless chromium on the machine
(``apt-get install chromium``; the test skips without it) a real browser loads the
page and the test reads the rendered text over the DevTools protocol.
"""

import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from gui_browser import CHROMIUM, NO_CHROMIUM, Page, chromium_page
from gui_browser import end_group as _end_group  # noqa: F401  (the names the GUI tests used)
from gui_browser import free_port as _free_port
from gui_browser import live_in_group as _live_in_group
from gui_browser import served as _served

from covana.lincov.budget import budget, budget_table
from covana.errors import CovanaValueError
from covana.app.gui import APP, FILE_CHOICE, parse_times
from covana.lincov.propagate import analyse
from covana.sensors.catalogue import load_sensor
from covana.nav.strapdown import BaroLoop
from covana.nav.trajectory import scenario

AppTest = pytest.importorskip("streamlit.testing.v1").AppTest
ROOT = Path(__file__).resolve().parents[1]


def _page():
    at = AppTest.from_file(str(APP), default_timeout=120)
    at.run()
    return at


def _library_sigma(path, sensor, times, tau=100.0):
    return analyse(path, sensor, times_s=times, baro=BaroLoop.at_path_start(path, tau)).sigma()


def _metric(at, label_start):
    (m,) = [m for m in at.metric if m.label.startswith(label_start)]
    return float(m.value.replace(",", ""))


def _no_trouble(at):
    assert not at.exception, [e.value for e in at.exception]
    assert not at.error, [e.value for e in at.error]


def test_default_page_shows_the_library_budget():
    at = _page()
    _no_trouble(at)
    sig = _library_sigma(scenario("flight"), load_sensor("dtg-t100"), [150.0, 300.0, 600.0])
    assert _metric(at, "horizontal DRMS (m) at 600 s") == pytest.approx(sig.horiz_m.iloc[-1], rel=1e-3)
    assert _metric(at, "heading (arcsec) at 600 s") == pytest.approx(sig.heading_arcsec.iloc[-1], rel=1e-3)
    a = analyse(scenario("flight"), load_sensor("dtg-t100"), times_s=[150.0, 300.0, 600.0])
    table = budget_table(budget(a), 600.0)
    shown = at.tabs[0].dataframe[0].value
    assert sorted(shown.index) == sorted(table.index) and shown.index[-1] == "total"
    assert np.allclose(shown.loc[table.index].to_numpy(dtype=float), table.to_numpy(dtype=float), rtol=1e-9)
    ranked = shown.horiz_m.drop("total")
    assert ranked.is_monotonic_decreasing and ranked.index[0] == "gyro.bias"


def test_the_page_says_when_the_linear_model_is_doubtful():
    """Table 1's DTG on the flight: the second-order tilt warning (covana.lincov.linearity);
    the ballistic boost: a caption that the linear model is adequate."""
    at = _page()
    assert len(at.warning) == 1 and at.warning[0].value.startswith("linear model doubtful")
    at.selectbox(key="scenario").set_value("ballistic").run()
    _no_trouble(at)
    assert not at.warning and any(c.value.startswith("linear model adequate") for c in at.caption)


def test_sensor_times_and_baro_follow_the_sidebar():
    at = _page()
    at.selectbox(key="sensor").set_value("fog-910")
    at.text_input(key="times").input("100, 250")
    at.number_input(key="baro_tau_s").set_value(50.0)
    at.run()
    _no_trouble(at)
    sig = _library_sigma(scenario("flight"), load_sensor("fog-910"), [100.0, 250.0], tau=50.0)
    assert _metric(at, "down (m) at 250 s") == pytest.approx(sig.pos_d_m.iloc[-1], rel=1e-3)
    at.checkbox(key="baro").uncheck().run()
    _no_trouble(at)
    free = analyse(scenario("flight"), load_sensor("fog-910"), times_s=[100.0, 250.0], baro=None).sigma()
    assert _metric(at, "down (m) at 250 s") == pytest.approx(free.pos_d_m.iloc[-1], rel=1e-3)


def test_sensor_file_and_stationary_duration():
    at = _page()
    imu = str(ROOT / "examples" / "my-imu.toml")
    at.selectbox(key="sensor").set_value(FILE_CHOICE).run()
    at.text_input(key="sensor_path").input(imu)
    at.selectbox(key="scenario").set_value("stationary").run()
    at.number_input(key="duration_h").set_value(2.0)
    at.run()
    _no_trouble(at)
    sig = _library_sigma(scenario("stationary").with_duration(7200.0), load_sensor(imu), [1800.0, 3600.0, 7200.0])
    assert _metric(at, "horizontal DRMS (m) at 7200 s") == pytest.approx(sig.horiz_m.iloc[-1], rel=1e-3)
    modes = at.tabs[3].dataframe[0].value
    assert set(modes["mode"]) >= {"schuler", "foucault", "earth"} and modes["pass"].all()


def test_an_edited_sensor_file_is_analysed_afresh(tmp_path):
    """The page caches analyses by input, and a file's size and time are part of it."""
    imu = tmp_path / "imu.toml"
    imu.write_text('name = "x"\n[gyro]\nbias = "0.1 deg/h"\n')
    at = _page()
    at.selectbox(key="sensor").set_value(FILE_CHOICE).run()
    at.text_input(key="sensor_path").input(str(imu)).run()
    _no_trouble(at)
    before = _metric(at, "horizontal DRMS")
    time.sleep(0.01)
    imu.write_text('name = "x"\n[gyro]\nbias = "1 deg/h"\n')
    at.run()
    _no_trouble(at)
    assert _metric(at, "horizontal DRMS") == pytest.approx(10 * before, rel=0.05)


def test_trade_tab_compares_sensors():
    at = _page()
    at.multiselect(key="trade_sensors").select("fog-910").run()
    _no_trouble(at)
    table = at.tabs[2].dataframe[0].value
    assert list(table.index) == ["dtg-t100", "fog-910"]
    for name in table.index:
        sig = _library_sigma(scenario("flight"), load_sensor(name), [150.0, 300.0, 600.0])
        assert table.loc[name, "horiz_m"] == pytest.approx(sig.horiz_m.iloc[-1], rel=1e-9)


@pytest.mark.parametrize("field, value, message", [
    ("times", "100, abc", "output times: expected comma-separated seconds"),
    ("times", "100, 900", "output times: expected times within 0..600 s"),
    ("sensor_path", "/no/such/imu.toml", "no/such/imu.toml"),
])
def test_bad_input_is_one_red_line(field, value, message):
    at = _page()
    if field == "sensor_path":
        at.selectbox(key="sensor").set_value(FILE_CHOICE).run()
    at.text_input(key=field).input(value).run()
    assert not at.exception
    assert len(at.error) == 1 and message in at.error[0].value
    assert not at.metric  # nothing half-computed is shown


def test_format_value():
    from covana.app.gui import format_value

    assert format_value(53031.4) == "53,031" and format_value(109.63) == "109.6"
    assert format_value(0.012345) == "0.01235" and format_value(float("nan")) == "n/a"
    assert format_value(0.0) == "0" and format_value(-0.0) == "0" and format_value(1.15e-18) == "1.15e-18"


def test_parse_times():
    assert parse_times("300, 100,100", 600.0) == (100.0, 300.0)
    for text in ("", "x", "-1", "nan", "601"):
        with pytest.raises(CovanaValueError, match="output times"):
            parse_times(text, 600.0)


def test_covana_gui_serves_and_leaves_no_process():
    """The command answers Streamlit's health check, runs Streamlit as its child, and ending
    its process group ends both (the old test terminated only `covana`, orphaning Streamlit)."""
    with _served(_free_port()) as pgid:
        cmds = [c for _, c in _live_in_group(pgid)]
        assert any("streamlit run" in c and str(APP) in c for c in cmds), cmds
        # loopback by default, and the viewer's toolbar (no Deploy button)
        (st_cmd,) = [c for c in cmds if "streamlit run" in c]
        assert "--server.address 127.0.0.1" in st_cmd and "--client.toolbarMode viewer" in st_cmd, st_cmd


def test_covana_gui_address_and_port_are_checked(capsys):
    from covana.app.cli import main

    assert main(["gui", "--address", "", "--headless"]) == 2
    assert "--address: expected a host name or IP address" in capsys.readouterr().err
    assert main(["gui", "--port", "0", "--headless"]) == 2
    assert "--port: expected a TCP port 1..65535, found 0" in capsys.readouterr().err


def test_covana_gui_ends_streamlit_when_it_is_terminated():
    """SIGTERM to `covana gui` alone (as a service manager sends it) ends its Streamlit child
    too: nothing of its process group is left within the command's 10 s grace."""
    with _served(_free_port()) as pgid:
        os.kill(pgid, signal.SIGTERM)  # the covana process only, not the group
        deadline = time.monotonic() + 20
        while _live_in_group(pgid) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not _live_in_group(pgid), _live_in_group(pgid)


async def _rendered_page(ws_url: str, timeout_s: float) -> dict:
    """The page's state once Streamlit has shown its metrics and is no longer running the
    script (or the time is up)."""
    async with Page(ws_url, timeout_s) as page:
        return await page.settled(lambda s: s["metrics"] or s["exceptions"])


@pytest.mark.skipif(CHROMIUM is None, reason=NO_CHROMIUM)
def test_the_served_page_renders_the_library_numbers(tmp_path):
    """A real browser on the served page: the title, the library's headline numbers and
    budget rows are shown, and no exception box (a page that raises fails here)."""
    import asyncio

    from covana.app.gui import format_value

    port = _free_port()
    with _served(port), chromium_page(f"http://127.0.0.1:{port}/", tmp_path) as ws_url:
        state = asyncio.run(_rendered_page(ws_url, 150))
    assert state["exceptions"] == 0, state["text"][-2000:]
    assert state["title"] == "covana"
    text = state["text"]
    assert "covana: SDINS error budget" in text
    sig = _library_sigma(scenario("flight"), load_sensor("dtg-t100"), [150.0, 300.0, 600.0]).iloc[-1]
    for q, label in (("horiz_m", "horizontal DRMS (m) at 600 s"), ("pos_d_m", "down (m) at 600 s"),
                     ("heading_arcsec", "heading (arcsec) at 600 s")):
        assert f"{label}\n\n{format_value(sig[q])}" in text, (label, format_value(sig[q]))
    assert "gyro.bias" in text and "linear model doubtful" in text


def test_covana_gui_without_streamlit_says_how_to_install(monkeypatch, capsys):
    import importlib.util

    from covana.app.cli import main

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "streamlit" else real(name, *a))
    assert main(["gui"]) == 2
    assert "pip install -e '.[gui]'" in capsys.readouterr().err
