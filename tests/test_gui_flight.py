"""The GUI's flight view and its two sensors side by side (issue 12 item 8).

The flight samples are checked against the path itself by finite differences (speed
from the sampled positions), and at rest against gravity; the side-by-side sources
against the library's total (independent sources: their variances add up to the
total's); the page is driven headless with Streamlit's AppTest.
"""

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest
from gui_browser import app_page, no_trouble

from covana.app.gui_views import TWO_DEFAULT, fig_two_sensors, flight_samples, term_histories
from covana.lincov.propagate import analyse
from covana.nav.trajectory import scenario
from covana.sensors import load_sensor

pytest.importorskip("streamlit.testing.v1")


def test_flight_samples_agree_with_the_path():
    df = flight_samples(scenario("flight"), n_points=1200)  # 0.5 s apart
    t = df.time_s.to_numpy()
    # speed from central differences of north, east and altitude.  The view's north/east are
    # a flat-Earth projection with the start point's radii and cos(latitude): after the
    # flight's 56 km north, cos(lat) differs by 0.6 % from the start's, so the eastward leg's
    # projected speed is up to 0.6 % high (1 % allowed); where an acceleration starts, the
    # 0.5 s differences smear it by a * dt / 2 < 0.05 m/s (0.1 m/s allowed)
    v = np.stack([np.gradient(df[c].to_numpy(), t) for c in ("north_m", "east_m", "h_m")], axis=1)
    fd = np.linalg.norm(v, axis=1)[2:-2]
    assert np.allclose(fd, df.speed_mps.to_numpy()[2:-2], rtol=0.01, atol=0.1)
    assert not np.allclose(fd, 0.98 * df.speed_mps.to_numpy()[2:-2], rtol=0.01, atol=0.1)  # it can fail
    # at rest at the start: the specific force is the reaction to gravity, up (-z, body = NED)
    rest = df.iloc[0]
    assert rest.fz_mps2 == pytest.approx(-9.80, abs=0.03) and abs(rest.fx_mps2) < 1e-6 and abs(rest.fy_mps2) < 1e-6
    # the flight ends heading east (its 90 deg turn)
    assert df.heading_deg.iloc[-1] == pytest.approx(90.0, abs=1e-6)


def test_term_histories_add_up_to_the_total_and_share_one_scale():
    path = scenario("flight")
    t = np.linspace(0.0, 600.0, 61)
    hist = {}
    for name in ("dtg-t100", "fog-910"):
        a = analyse(path, load_sensor(name), times_s=t)
        hist[name] = term_histories(a, TWO_DEFAULT)
        total = a.sigma().set_index("time_s")
        for q in TWO_DEFAULT:  # independent sources: variances add
            assert np.allclose((hist[name][q] ** 2).sum(axis=1), total[q] ** 2, rtol=1e-9, atol=1e-12)
    for log in (False, True):
        fig = fig_two_sensors(hist, TWO_DEFAULT, log=log)
        axes = np.array(fig.axes[:6]).reshape(3, 2)
        for row in axes:
            assert row[0].get_ylim() == row[1].get_ylim()
    # the larger error is seen larger: dtg-t100's horizontal gyro.bias term exceeds the FOG's
    assert hist["dtg-t100"]["horiz_m"]["gyro.bias"].iloc[-1] > hist["fog-910"]["horiz_m"]["gyro.bias"].iloc[-1]


def test_the_page_shows_the_flight_and_two_sensors():
    at = app_page()
    no_trouble(at)
    labels = [t.label for t in at.tabs]
    two, flight = at.tabs[labels.index("Two sensors")], at.tabs[labels.index("Flight")]
    assert len(two.get("image")) == 1 and len(flight.get("image")) == 2
    at.slider(key="flight_time").set_value(320.0).run()
    assert not at.exception
    df = flight_samples(scenario("flight"))
    k = int(np.argmin(np.abs(df.time_s.to_numpy() - 320.0)))
    (cap,) = [c.value for c in at.tabs[labels.index("Flight")].caption]
    assert cap.startswith(f"flight at {df.time_s.iloc[k]:g} s: roll {df.roll_deg.iloc[k]:.2f} deg")
    at.selectbox(key="two_sensor").set_value("nav-rlg").run()
    assert not at.exception and not at.error
