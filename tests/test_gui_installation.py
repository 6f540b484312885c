"""The GUI takes the installation (issue 18 item 8): lever arms, the odometer's scale factor
and the mounting as inputs, a choice per term, and the installation states over time.

Driven headless with Streamlit's AppTest on the built-in ``drive``, analysed to 120 s (the
page's "end of the analysis"; the first road turn is at 87-93 s), with the car example
whose 60 s tunnel outage (490-550 s) is moved to 95-115 s so that it lies in that span.
The page's numbers must be those of `covana.aided.closed_loop.analyse_aided` on an aiding
built here independently of the page: the file's, with ``dataclasses.replace`` on the
measurements' ``lever_arm_sigma`` / ``scale_factor_sigma`` and the aiding's
``mount_sigma_rad`` (SI), and `covana.aided.consider.with_choice` for a choice.  The
expected quantities are read from the library's ``sigma()`` columns by name, not through
the page's helpers.
"""

import dataclasses
import tomllib
from pathlib import Path

import numpy as np
import pytest
from gui_browser import Page, centre_of, chromium_page, free_port, needs_chromium, served, tab_js

from covana.aided.aiding import KEY_RANGES, load_aiding
from covana.aided.closed_loop import analyse_aided
from covana.aided.consider import with_choice
from covana.app.gui import APP, FILE_CHOICE, installation_edit, installation_inputs, installation_key, installation_tag
from covana.lincov.budget import budget, budget_table
from covana.nav.strapdown import BaroLoop
from covana.nav.trajectory import scenario
from covana.sensors.catalogue import load_sensor
from covana.units import ARCSEC

AppTest = pytest.importorskip("streamlit.testing.v1").AppTest
ROOT = Path(__file__).resolve().parents[1]
CAR = ROOT / "examples" / "aiding-car.toml"
END_S = 120.0
TIMES = [60.0, 120.0]
SENSOR = "tactical-mems"
# The page and this test call the same library functions on the same inputs: only float
# rounding may differ (1e-9 relative is far above it and far below any physical change:
# the edits below move the shown sigmas by percent or more).
RTOL = 1e-9
INSTALL = ("lever_arm", "scale_factor", "mount_misalignment")  # how the installation quantities are named

pytestmark = pytest.mark.skipif(not CAR.is_file(), reason="needs the repository's examples/ folder")


@pytest.fixture(scope="module")
def car120(tmp_path_factory) -> Path:
    """The car example with its GNSS outage at 95-115 s (inside the first 120 s of drive)."""
    text = CAR.read_text()
    assert "outages = [[490, 550]]" in text
    out = tmp_path_factory.mktemp("car") / "car120.toml"
    out.write_text(text.replace("outages = [[490, 550]]", "outages = [[95, 115]]"))
    return out


def _path():
    return scenario("drive").with_duration(END_S)


def _library(aiding, times=TIMES):
    path = _path()
    return analyse_aided(path, load_sensor(SENSOR), aiding, times_s=list(times),
                         baro=BaroLoop.at_path_start(path, 100.0))


def _page(aiding_file: Path, preset=None):
    """The page on drive to 120 s with ``aiding_file`` typed in, and the installation widgets
    ``preset`` ({(term, part): value}, part an axis, "value" or "choice") set before it runs."""
    at = AppTest.from_file(str(APP), default_timeout=180)
    ss = at.session_state
    ss["scenario"], ss["sensor"], ss["aiding"] = "drive", SENSOR, FILE_CHOICE
    ss["aiding_path"], ss["end_s"], ss["times"] = str(aiding_file), END_S, ", ".join(f"{t:g}" for t in TIMES)
    tag = installation_tag(str(aiding_file))
    for (term, part), value in (preset or {}).items():
        ss[installation_key(tag, term, part)] = value
    at.run()
    return at


def _no_trouble(at):
    assert not at.exception, [e.value for e in at.exception]
    assert not at.error, [e.value for e in at.error]


def _tab(at, label):
    return at.tabs[[t.label for t in at.tabs].index(label)]


def _install_columns(a):
    return [c for c in a.sigma().columns if any(f".{k}" in c for k in INSTALL)]


def _check_page_is(at, a):
    """The Budget tab's total, design and ratio rows, the headline metrics and the Installation
    tab's table are the library analysis ``a``'s at 120 s."""
    expected = budget_table(budget(a), END_S)
    shown = _tab(at, "Budget").dataframe[0].value
    cols = list(expected.columns)
    np.testing.assert_allclose(shown.loc["total", cols].to_numpy(float), expected.loc["total"].to_numpy(float),
                               rtol=RTOL, atol=0.0)
    true, design = a.sigma().iloc[-1], a.design_sigma().iloc[-1]
    assert true.time_s == END_S
    np.testing.assert_allclose(shown.loc["design", cols].to_numpy(float), design[cols].to_numpy(float), rtol=RTOL)
    (m,) = [m for m in at.metric if m.label == f"horizontal DRMS (m) at {END_S:g} s"]
    assert float(m.value) == pytest.approx(true.horiz_m, rel=1e-3)  # 4 digits shown
    table = _tab(at, "Installation").dataframe[0].value
    qs = _install_columns(a)
    assert qs and sorted(table.index) == sorted(qs)
    np.testing.assert_allclose(table.loc[qs, "true"].to_numpy(float), true[qs].to_numpy(float), rtol=RTOL, atol=0.0)
    np.testing.assert_allclose(table.loc[qs, "design"].to_numpy(float), design[qs].to_numpy(float), rtol=RTOL,
                               atol=0.0)
    return table


# -------------------------------------------------------------------------------------------------
# the inputs, without the page

def test_inputs_are_the_files_installation():
    """One input a term with a 1-sigma in the file, in its key's unit, read here from the TOML
    text itself: the arms' "0.1 m" and "0.05 m" on every axis, "0.5 %" = 5000 ppm, the mounting
    0.5, 0.5, 1 deg; the choice as [filter] estimate has it (the odometer's arm: ignored)."""
    d = tomllib.loads(CAR.read_text())
    by_type = {m["type"]: m for m in d["measurement"]}
    arm = {t: float(by_type[t]["lever_arm_sigma"].split()[0]) for t in ("gnss_position", "odometer")}
    pct = float(by_type["odometer"]["scale_factor"].rstrip("%").strip())
    mount = [float(v.split()[0]) for v in d["vehicle"]["mount_misalignment"]]
    terms = {t.term: t for t in installation_inputs(load_aiding(CAR))}
    assert sorted(terms) == sorted(["gnss_position.lever_arm", "odometer.lever_arm", "odometer.scale_factor",
                                    "vehicle.mount_misalignment"])
    assert terms["gnss_position.lever_arm"].values == (arm["gnss_position"],) * 3
    assert terms["odometer.lever_arm"].values == (arm["odometer"],) * 3
    assert terms["odometer.scale_factor"].values == (pct * 1e4,)  # 1 % = 10^4 ppm
    assert terms["vehicle.mount_misalignment"].values == tuple(mount)
    np.testing.assert_allclose(terms["vehicle.mount_misalignment"].si, np.radians(mount), rtol=1e-15)
    assert {k: t.unit for k, t in terms.items()} == {k: KEY_RANGES[t.key].unit for k, t in terms.items()}
    est = d["filter"]["estimate"]
    assert {k: t.choice for k, t in terms.items()} == {k: "estimate" if k in est else "ignore" for k in terms}
    # the file's own values and choices are no edit: the page's case is then the file's
    values = {(t.term, ax): v for t in terms.values() for ax, v in zip(t.axes, t.values)}
    assert installation_edit(tuple(terms.values()), values, {k: t.choice for k, t in terms.items()}) == ((), ())


# -------------------------------------------------------------------------------------------------
# the page

EDITS = {("gnss_position.lever_arm", "x"): 0.5, ("odometer.scale_factor", "value"): 1000.0,
         ("vehicle.mount_misalignment", "z"): 2.0}


def test_an_edit_is_analysed_as_the_replaced_aiding(car120):
    """The antenna's arm 0.5 m along x, the scale factor 1000 ppm and the mounting's z 2 deg:
    the page shows the library's numbers for the file's aiding with those values replaced
    (SI), not the file's, and its caption says "(installation edited)"."""
    at = _page(car120, EDITS)
    _no_trouble(at)
    aiding = load_aiding(car120)
    ms = list(aiding.measurements)
    gnss = [i for i, m in enumerate(ms) if m.label == "gnss_position"][0]
    odo = [i for i, m in enumerate(ms) if m.label == "odometer"][0]
    ms[gnss] = dataclasses.replace(ms[gnss], lever_arm_sigma=np.array([0.5, 0.1, 0.1]))
    ms[odo] = dataclasses.replace(ms[odo], scale_factor_sigma=1000e-6)
    replaced = dataclasses.replace(aiding, measurements=tuple(ms),
                                   mount_sigma_rad=np.radians([0.5, 0.5, 2.0]))
    a = _library(replaced)
    table = _check_page_is(at, a)
    assert table.loc["gnss_position.lever_arm.x_m", "prior"] == pytest.approx(0.5, rel=1e-12)
    assert table.loc["vehicle.mount_misalignment.z_arcsec", "prior"] == pytest.approx(2 * 3600.0, rel=1e-12)
    # the edit changed them: the file's aiding gives other numbers (by far more than the rounding)
    before = _library(aiding).sigma().iloc[-1]
    after = a.sigma().iloc[-1]
    # (the mounting's z is learnt well by 120 s: a prior of 2 deg instead of 1 deg moves it 0.85 %)
    for q in ("gnss_position.lever_arm.x_m", "odometer.scale_factor_ppm", "vehicle.mount_misalignment.z_arcsec"):
        assert abs(after[q] / before[q] - 1) > 1e-3, q
        assert abs(table.loc[q, "true"] / before[q] - 1) > 1e-3, q
    (cap,) = [c.value for c in at.caption if c.value.startswith(f"{SENSOR} on drive")]
    assert cap.endswith("(installation edited)"), cap
    assert len(_tab(at, "Installation").get("image")) == 1


def test_choices_are_with_choice(car120):
    """Considering the antenna's arm and ignoring the scale factor, the values untouched: the
    boxes hold the file's values, the numbers are the library's for `with_choice` of each;
    the table lists the arm as considered (prior: the file's 1-sigma) and has no scale
    factor row, the filter line names what is considered, the caption says the choices are
    edited and not the installation, and the Installation tab shows its figure."""
    at = _page(car120, {("gnss_position.lever_arm", "choice"): "consider",
                        ("odometer.scale_factor", "choice"): "ignore"})
    _no_trouble(at)
    tag = installation_tag(str(car120))
    assert at.number_input(key=installation_key(tag, "gnss_position.lever_arm", "y")).value == 0.1
    assert at.number_input(key=installation_key(tag, "odometer.scale_factor", "value")).value == 5000.0
    assert at.number_input(key=installation_key(tag, "vehicle.mount_misalignment", "z")).value == 1.0
    assert at.radio(key=installation_key(tag, "odometer.lever_arm", "choice")).value == "ignore"
    assert len(_tab(at, "Installation").get("image")) == 1
    chosen = with_choice(with_choice(load_aiding(car120), "gnss_position.lever_arm", "consider"),
                         "odometer.scale_factor", "ignore")
    table = _check_page_is(at, _library(chosen))
    assert set(table.loc[[q for q in table.index if q.startswith("gnss_position.lever_arm")], "filter"]) == {"consider"}
    assert "odometer.scale_factor_ppm" not in table.index
    assert table.loc["vehicle.mount_misalignment.z_arcsec", "prior"] == pytest.approx(3600.0, rel=1e-12)
    assert table.loc["gnss_position.lever_arm.x_m", "prior"] == pytest.approx(0.1, rel=1e-12)
    assert any("and considers gnss_position.lever_arm." in md.value for md in at.markdown)
    ignored = [md.value for md in _tab(at, "Installation").markdown if "Ignored" in md.value]
    assert ignored and "odometer.scale_factor" in ignored[0]
    (cap,) = [c.value for c in at.caption if c.value.startswith(f"{SENSOR} on drive")]
    assert cap.endswith("(filter choices edited)"), cap


BAD = {  # (term, part) -> value, and what the red line must say
    "zero arm": (("gnss_position.lever_arm", "x"), 0.0,
                 "installation: gnss_position.lever_arm_sigma x: expected a value > 0 m"),
    "negative arm": (("odometer.lever_arm", "z"), -0.05,
                     "installation: odometer.lever_arm_sigma z: expected a value > 0 m"),
    "arm above 100 m": (("gnss_position.lever_arm", "y"), 150.0,
                        "installation: gnss_position.lever_arm_sigma y: expected a value within [0.0001, 100] m"),
    "scale factor above 10 %": (("odometer.scale_factor", "value"), 2e5,
                                "installation: odometer.scale_factor: expected a value within [0.001, 100000] ppm"),
    "mounting above 10 deg": (("vehicle.mount_misalignment", "x"), 20.0,
                              "installation: vehicle.mount_misalignment x: expected a value within [1e-06, 10] deg"),
}


@pytest.mark.parametrize("name", list(BAD))
def test_a_bad_value_is_one_red_line_and_no_numbers(car120, name):
    key, value, message = BAD[name]
    at = _page(car120, {key: value})
    assert not at.exception, [e.value for e in at.exception]
    assert len(at.error) == 1, [e.value for e in at.error]
    shown = at.error[0].value
    assert shown.startswith(message) and f"found {value:g}" in shown and "\n" not in shown, shown
    assert all(not tab.error for tab in at.tabs)  # at the top, not in a tab
    assert not at.metric and not at.dataframe  # no numbers until the value is changed


def test_figure_has_true_and_design_of_every_carried_state(car120):
    """fig_installation on the library's history: one panel a term the filter estimates or
    considers, and in it, per axis, the true (solid) and design (dashed) 1-sigma exactly as
    ``sigma()`` / ``design_sigma()`` give them; the 95-115 s outage shaded on every panel."""
    from covana.app.gui_views import fig_installation

    aiding = with_choice(load_aiding(car120), "odometer.lever_arm", "consider")  # every term carried
    times = np.unique(np.r_[np.linspace(0.0, END_S, 121), 95.0, 115.0])
    a = _library(aiding, times)
    fig = fig_installation(a, title="t")
    true, design = a.sigma(), a.design_sigma()
    terms = ["gnss_position.lever_arm", "odometer.lever_arm", "odometer.scale_factor", "vehicle.mount_misalignment"]
    assert len(fig.axes) == len(terms)
    for ax in fig.axes:
        (term,) = [t for t in terms if ax.get_title().startswith(t + " (")]
        qs = [c for c in true.columns if c.startswith(term + ".") or c.startswith(term + "_")]
        lines = ax.get_lines()
        assert len(lines) == 2 * len(qs) and len(qs) in (1, 3)
        for q, solid, dashed in zip(qs, lines[0::2], lines[1::2]):
            assert solid.get_linestyle() == "-" and dashed.get_linestyle() == "--"
            np.testing.assert_array_equal(solid.get_xdata(), times)
            np.testing.assert_array_equal(solid.get_ydata(), true[q].to_numpy())
            np.testing.assert_array_equal(dashed.get_ydata(), design[q].to_numpy())
        assert ("considered" in ax.get_title()) == (term == "odometer.lever_arm")
        spans = [(p.get_x(), p.get_x() + p.get_width()) for p in ax.patches]
        assert (95.0, 115.0) in spans
    # the mounting's curves are in arcsec: at the start, the file's 0.5, 0.5, 1 deg
    (ax,) = [ax for ax in fig.axes if ax.get_title().startswith("vehicle.mount_misalignment")]
    np.testing.assert_allclose([ln.get_ydata()[0] for ln in ax.get_lines()[0::2]],
                               np.radians([0.5, 0.5, 1.0]) / ARCSEC, rtol=1e-12)


# -------------------------------------------------------------------------------------------------
# the served page in a real browser (the Installation tab's screenshot)

_BOX = ("(() => {const b = [...document.querySelectorAll('[data-testid=%s]')]"
        ".find(e => e.innerText.split('\\n')[0].trim() === %r);"
        " if (!b) return null; const i = b.querySelector('input') || b; i.scrollIntoView({block: 'center'});"
        " const r = i.getBoundingClientRect();"
        " return JSON.stringify({x: r.x + r.width / 2, y: r.y + r.height / 2});})()")
_OPTION = "[...document.querySelectorAll('[role=option]')].find(e => e.innerText.trim() === '%s')"


async def _installation_screenshot(ws_url: str, aiding_file: Path, out: Path, timeout_s: float) -> dict:
    """As a user: the scenario drive and the aiding "a file..." chosen with mouse clicks, the
    file's path, the end and the output times typed (Enter), the Installation tab opened;
    a screenshot of it to ``out``; the page's state then."""
    import asyncio

    async with Page(ws_url, timeout_s) as page:
        await page.call("Emulation.setDeviceMetricsOverride", width=1500, height=2700, deviceScaleFactor=1,
                        mobile=False)
        await page.settled(lambda s: "horizontal DRMS" in s["text"])

        async def choose(label, option):
            await page.click(await page.until(_BOX % ("stSelectbox", label)))
            await page.click(await page.until(centre_of(_OPTION % option)))
            await asyncio.sleep(1.0)
            await page.settled()

        async def type_in(kind, label, text):
            await page.click(await page.until(_BOX % (kind, label)))
            await page.call("Runtime.evaluate", expression="document.execCommand('selectAll')")
            await page.type_text(text)
            await page.key("Enter", "Enter", 13)
            await asyncio.sleep(1.0)
            await page.settled()

        # the end and the times first: every page on the way analyses 120 s, not the whole drive
        await type_in("stNumberInput", "end of the analysis (s, 0: the whole path)", f"{END_S:g}")
        await type_in("stTextInput", "output times (s)", ", ".join(f"{t:g}" for t in TIMES))
        await choose("scenario", "drive")
        await choose("aiding", FILE_CHOICE)
        await type_in("stTextInput", "aiding file path", str(aiding_file))
        await page.settled(lambda s: "Installation" in s["text"] and "Aided by" in s["text"])
        await page.click(await page.until(centre_of(tab_js("Installation"))))
        await asyncio.sleep(1.0)
        state = await page.settled(lambda s: s["images"] > 0 and "installation history as CSV" in s["text"])
        await asyncio.sleep(1.5)  # the image decoded
        await page.screenshot(out)
        return state


@needs_chromium
@pytest.mark.slow  # a served page and a browser: the default run keeps the AppTest tests above
def test_the_served_installation_tab_renders(car120, tmp_path):
    """A real browser sets up drive to 120 s with the car aiding by mouse and keyboard and
    opens the Installation tab: no exception box, the sidebar's inputs and the figure shown;
    the screenshot installation-tab.png is kept in the test's folder."""
    import asyncio

    port = free_port()
    shot = tmp_path / "installation-tab.png"
    with served(port), chromium_page(f"http://127.0.0.1:{port}/", tmp_path / "profile") as ws_url:
        state = asyncio.run(_installation_screenshot(ws_url, car120, shot, 240))
    assert state["exceptions"] == 0, state["text"][-2000:]
    text = state["text"]
    assert "Aided by car" in text and "gnss_position.lever_arm" in text and "reset to the file's values" in text
    assert "drive (120 s)" in text and "Ignored (in the truth, not in the filter): odometer.lever_arm." in text
    assert state["images"] > 0 and shot.stat().st_size > 10_000
    print(f"screenshot: {shot}")
