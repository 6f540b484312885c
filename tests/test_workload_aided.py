"""The aided analysis' workload estimate (covana.workload.aided_work) and the check shared by the
CLI and the GUI (covana.app.case_check.check_case): the estimate grows with what it counts, and an
oversized run is refused in one line naming what to change, before anything runs."""

import pytest

from covana import workload
from covana.aided.aiding import aiding_from_dict
from covana.app.case_check import CLI, PAGE, aided_estimate, check_case
from covana.errors import CovanaValueError
from covana.nav.strapdown import BaroLoop
from covana.nav.trajectory import scenario
from covana.sensors.catalogue import load_sensor
from covana.workload import aided_work

COUNTS = {"n_nav": 10, "n_filter": 16, "n_params": 61, "n_sources": 3}


def _gnss(rate="1 Hz"):
    return aiding_from_dict({"name": "g", "measurement": [{"type": "gnss_position", "sigma": "2 m", "rate": rate}],
                             "filter": {"estimate": ["gyro.bias", "accel.bias"]}})


def test_aided_work_grows_by_its_constants_with_outputs_updates_and_sources():
    base = aided_work("x", 600.0, 0.1, 3, 600, **COUNTS)
    more_out = aided_work("x", 600.0, 0.1, 1003, 600, **COUNTS)
    more_upd = aided_work("x", 600.0, 0.1, 3, 1600, **COUNTS)
    more_src = aided_work("x", 600.0, 0.1, 3, 600, **{**COUNTS, "n_sources": 4})
    # 1000 more outputs: each holds 8 c (Jt nf^2 + nf P + nf^2 + (12 + nf - n) nf) bytes, plus one model step
    per_out = 8 * workload.AIDED_COPIES_PER_OUTPUT * (3 * 256 + 16 * 61 + 256 + 18 * 16)
    share = (600 + 3) / 6003, (600 + 1003) / 7003  # events over steps: the intervals composed at once
    interval = workload.AIDED_CHUNK_STEPS * 3 * workload.AIDED_BYTES_PER_SOURCE_INTERVAL * (share[1] - share[0])
    assert more_out.bytes - base.bytes == pytest.approx(1000 * (per_out + workload.ANALYSIS_BYTES_PER_STEP)
                                                        + interval, rel=1e-12)
    t_out = workload.AIDED_SECONDS_PER_OUTPUT + 3 * workload.AIDED_SECONDS_PER_OUTPUT_SOURCE
    t_step = workload.AIDED_SECONDS_PER_STEP + 3 * workload.AIDED_SECONDS_PER_STEP_SOURCE
    assert more_out.seconds - base.seconds == pytest.approx(1000 * (t_out + t_step), rel=1e-12)
    t_upd = workload.AIDED_SECONDS_PER_UPDATE + 3 * workload.AIDED_SECONDS_PER_UPDATE_SOURCE
    assert more_upd.seconds - base.seconds == pytest.approx(1000 * t_upd, rel=1e-12)
    assert more_upd.bytes > base.bytes + 1000 * workload.AIDED_BYTES_PER_UPDATE
    assert more_src.seconds > base.seconds and more_src.bytes > base.bytes + 256 * 8 * 3  # a source: its P_out


def test_aided_work_counts_in_the_unit_that_dominates():
    assert aided_work("x", 600.0, 0.1, 3, 600, **COUNTS).unit == "model steps"
    assert aided_work("x", 600.0, 0.1, 6001, 600, **COUNTS).unit == "output times"
    assert aided_work("x", 600.0, 0.1, 3, 6000, by="seconds", **COUNTS).unit == "measurement updates"
    with pytest.raises(CovanaValueError, match="by: expected 'memory' or 'seconds'"):
        aided_work("x", 600.0, 0.1, 3, 600, by="time", **COUNTS)


def test_aided_estimate_counts_the_schedules_and_the_filter():
    path, sensor = scenario("flight"), load_sensor("dtg-t100")
    w = aided_estimate(path, sensor, _gnss("10 Hz"), dt_s=None, n_outputs=3, baro=BaroLoop.at_path_start(path, 100.0),
                       by="seconds")
    assert w.unit == "measurement updates" and w.count == 6000  # 10 Hz over 600 s, the first at 0.1 s


def test_an_aided_run_too_long_names_the_aiding(monkeypatch):
    monkeypatch.setattr(workload, "MAX_SECONDS", 0.1)
    path, sensor = scenario("flight"), load_sensor("dtg-t100")
    kw = {"dt_s": None, "n_outputs": 3, "baro": BaroLoop.at_path_start(path, 100.0), "scenario_name": "flight",
          "option": "--times"}
    with pytest.raises(CovanaValueError, match=r"^--aiding: 3 output times with 6000 measurement updates of 'g'.*"
                                               r"lower the measurement rates of the --aiding file.*--force"):
        check_case(path, sensor, _gnss("10 Hz"), **kw)
    with pytest.raises(CovanaValueError, match=r"^aiding: .*of work.*lower the measurement rates of the aiding "
                                               r"file \(rate\) or limit them \(during\)$"):
        check_case(path, sensor, _gnss("10 Hz"), words=PAGE, **kw)
    assert check_case(path, sensor, _gnss("10 Hz"), force=True, **kw) == 0.1


def test_an_aided_run_too_big_names_the_output_times():
    path, sensor = scenario("flight"), load_sensor("dtg-t100")
    with pytest.raises(CovanaValueError, match=r"^--every-s: 1-sigma every 0.1 s with 600 measurement updates .*"
                                               r"output times .*give fewer output times \(--every-s\)"):
        check_case(path, sensor, _gnss(), dt_s=None, n_outputs=6001, baro=None, scenario_name="flight",
                   option="--every-s", what="1-sigma every 0.1 s", max_memory_gb=0.15)


def test_an_aided_model_step_is_checked_against_the_rates():
    path, sensor = scenario("flight"), load_sensor("dtg-t100")
    with pytest.raises(CovanaValueError, match=r"rate 10 Hz is above the model's 1 / --dt-s = 5 Hz"):
        check_case(path, sensor, _gnss("10 Hz"), dt_s=0.2, n_outputs=3, baro=None, scenario_name="flight",
                   option="--times")


def test_the_free_inertial_check_is_the_cli_one():
    """check_case without aiding refuses as `covana response --dt-s 1e-6` does, in the CLI's words."""
    path, sensor = scenario("flight"), load_sensor("fog-910")
    with pytest.raises(CovanaValueError, match=r"^--dt-s: 1 output time over 600 s of 'flight' at a 1e-06 s "
                                               r"model step needs 6e\+08 model steps .*raise --dt-s"):
        check_case(path, sensor, None, dt_s=1e-6, n_outputs=1, baro=None, scenario_name="flight", option="--times",
                   words=CLI)
    assert check_case(path, sensor, None, dt_s=None, n_outputs=3, baro=None, scenario_name="flight",
                      option="--times") == pytest.approx(0.1)
