"""examples/study-land-vehicle.toml (issue 18 item 9): which IMU keeps a car within 2 m CEP95
through the tunnel with wheel speed and NHC, and estimating the antenna's lever arm against
surveying it to 5 cm.  The study's numbers are the library's aided analyses; the full check
(four sensors, two installations) runs with -m slow."""

from __future__ import annotations

import numpy as np
import pytest

from covana.aided.aiding import load_aiding
from covana.aided.closed_loop import analyse_aided
from covana.nav.trajectory import scenario
from covana.studies.study import load_study

from conftest import EXAMPLES

STUDY = EXAMPLES / "study-land-vehicle.toml"


def test_the_study_reads_its_two_installations_and_the_consumer_sensor():
    st = load_study(STUDY)
    assert set(st.aiding) == {"lever-arm-estimated", "lever-arm-surveyed"}
    est, srv = st.aiding["lever-arm-estimated"], st.aiding["lever-arm-surveyed"]
    assert "gnss_position.lever_arm" in est.filter.estimate
    assert srv.filter.consider == ("gnss_position.lever_arm",)
    assert srv.measurements[0].lever_arm_sigma == pytest.approx([0.05] * 3)
    assert "consumer-mems" in st.sensors
    # the outage lies inside the drive's straight tunnel
    a, b = scenario("drive").info["tunnel_s"]
    (outage,) = est.measurements[0].schedule.outages
    assert a <= outage[0] and outage[1] <= b


def test_the_studys_number_is_the_librarys_aided_analysis():
    st = load_study(STUDY)
    a = st.analysis("lever-arm-surveyed", "nav-rlg")
    direct = analyse_aided(st.path("lever-arm-surveyed"), st.sensors["nav-rlg"],
                           load_aiding(EXAMPLES / "aiding-car-surveyed.toml"), times_s=[490, 520, 550],
                           baro=st.baro(st.path("lever-arm-surveyed")))
    np.testing.assert_allclose(a.sigma().horiz_m, direct.sigma().horiz_m, rtol=1e-12)
    # the navigation-grade IMU is well within 2 m at the tunnel's end (its CEP95 was 1.04 m when written)
    assert float(a.sigma().horiz_m.iloc[-1]) < 2.0


@pytest.mark.slow  # eight aided analyses of the 550 s drive (45 s)
def test_the_check_answers_the_question(capsys):
    from covana.app.cli import main

    assert main(["check", str(STUDY)]) == 1  # some sensors fail: exit 1
    out = capsys.readouterr().out
    assert "2 of 8 pass" in out
