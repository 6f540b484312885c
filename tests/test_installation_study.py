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


def test_allocate_and_sweep_take_the_installation(tmp_path):
    """A study around the car's aiding (its outage moved into the drive's first 100 s): the
    allocation relaxes the tactical IMU to a 1-sigma horizontal limit that its verification
    meets, and a sweep point is the library's analysis of the swept sensor with the filter's
    design held."""
    from covana.studies.allocate import allocate
    from covana.studies.study import study_from_dict
    from covana.studies.terms import with_isotropic
    from covana.studies.trade import sweep

    car = (EXAMPLES / "aiding-car.toml").read_text().replace("outages = [[490, 550]]", "outages = [[60, 100]]")
    (tmp_path / "car.toml").write_text(car)
    st = study_from_dict({
        "scenarios": [{"ref": "drive", "label": "car", "aiding": "car.toml"}], "times_s": [100],
        "sensors": ["tactical-mems"], "quantities": ["horiz_m"],
        "requirement": [{"id": "r", "quantity": "horiz_m", "limit": "3 m", "at_s": 100}],
        "allocate": {"sensor": "tactical-mems", "sources": ["gyro.arw", "gyro.scale_factor"], "name": "x"},
        "costs": {"gyro.arw": {"price": 100, "at": "0.1 deg/sqrt(h)"},
                  "gyro.scale_factor": {"price": 100, "at": "300 ppm"}}}, source="<t>", folder=tmp_path)
    alloc = allocate(st)
    assert bool(alloc.verification.passed.all()) and alloc.cost < alloc.base_cost  # relaxed, and it holds
    # the allocated sensor analysed here: the 3 m limit met and active (the optimum sits on it;
    # 1e-6 relative: the solver's tolerance)
    mine = analyse_aided(st.path("car"), alloc.sensor, st.aiding["car"].designed_for(st.sensors["tactical-mems"]),
                         times_s=[100.0], baro=st.baro(st.path("car")))
    assert float(mine.sigma().horiz_m.iloc[-1]) == pytest.approx(3.0, rel=1e-6)
    sources = {p.source for p in st.analysis("car", "tactical-mems").sources.parameters}
    assert "aiding.gnss_position.lever_arm" in sources
    path, sensor, aiding = st.path("car"), st.sensors["tactical-mems"], st.aiding["car"]
    df = sweep(path, sensor, "gyro.scale_factor", [1e-4], quantity="horiz_m", time_s=100.0, aiding=aiding,
               baro=st.baro(path))
    swept = with_isotropic(sensor, "gyro.scale_factor", 1e-4)
    direct = analyse_aided(path, swept, aiding.designed_for(sensor), times_s=[100.0], baro=st.baro(path))
    assert float(df.error.iloc[0]) == pytest.approx(float(direct.sigma().horiz_m.iloc[-1]), rel=1e-9)
