"""Benchmark: the aided analysis' measured time and memory against its estimate
(:func:`covana.workload.aided_work`, through :func:`covana.app.case_check.aided_estimate`).

Prints, per case, the wall time (best of 2 after a warm-up) and the tracemalloc peak of
``analyse_aided`` followed by its true and design sigmas (what the CLI and the GUI
compute), beside the estimate and their ratio; nothing is asserted.  The estimate is
meant to be within about 2x and on the safe side (ratio estimate / measured >= 1).
The cases vary what the estimate counts: the joint sources (dtg-t100: 3 with one GNSS,
tactical-mems: 15, nav-rlg with three aids: 17), the updates (1 Hz and 10 Hz GNSS, ZUPTs
at rest), the model steps (0.1 and 0.01 s, 1 h) and the output times (3 to 6001).

The last three cases (issue 17) are the many-entries and many-fixes inputs of the fuzz
run: 40 and 100 [[measurement]] entries (each a joint source: the update cost grows as
entries x sources) and 20000 listed position fixes.

Run: python benchmarks/bench_workload_aided.py [LABEL-PART]
"""

from __future__ import annotations

import tracemalloc
from pathlib import Path

import numpy as np
from _timing import best_of

from covana.aided.aiding import aiding_from_dict, load_aiding
from covana.aided.closed_loop import analyse_aided
from covana.app.case_check import aided_estimate
from covana.nav.strapdown import BaroLoop
from covana.nav.trajectory import load_path
from covana.sensors.catalogue import load_sensor

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _gnss(rate):
    return aiding_from_dict({"name": f"gnss-{rate}", "measurement": [
        {"type": "gnss_position", "sigma": "2 m", "rate": rate}], "filter": {"estimate": ["gyro.bias", "accel.bias"]}})


def _zupt(rate, during=None):
    m = {"type": "zupt", "sigma": "0.01 m/s", "rate": rate}
    if during:
        m["during"] = during
    return aiding_from_dict({"name": f"zupt-{rate}", "measurement": [m],
                             "filter": {"estimate": ["gyro.bias", "accel.bias"]}})


def _entries(n, rate):
    """``n`` [[measurement]] entries of GNSS velocity, each a joint source of its own (issue 17)."""
    return aiding_from_dict({"name": f"{n}-gnss-velocity", "measurement": [
        {"type": "gnss_velocity", "sigma": "0.1 m/s", "rate": rate}] * n, "filter": {"estimate": ["gyro.bias"]}})


def _fixes(n, spacing_s):
    """``n`` position fixes at listed times (bare numbers, s)."""
    return aiding_from_dict({"name": f"{n}-fixes", "measurement": [
        {"type": "position_fix", "sigma": "5 m", "times": (np.arange(1, n + 1) * spacing_s).tolist()}],
        "filter": {"estimate": ["gyro.bias"]}})


CASES = [  # label, scenario, duration (stationary), sensor, aiding, times, dt
    ("flight, GNSS 1 Hz", "flight", None, "dtg-t100", _gnss("1 Hz"), [150, 300, 600], None),
    ("flight, GNSS 10 Hz", "flight", None, "dtg-t100", _gnss("10 Hz"), [150, 300, 600], None),
    ("flight, GNSS 1 Hz, dt 0.01 s", "flight", None, "dtg-t100", _gnss("1 Hz"), [150, 300, 600], 0.01),
    ("flight, tactical-mems, GNSS 1 Hz", "flight", None, "tactical-mems", _gnss("1 Hz"), [150, 300, 600], None),
    ("flight, tactical-mems, GNSS 10 Hz", "flight", None, "tactical-mems", _gnss("10 Hz"), [150, 300, 600], None),
    ("flight, tactical-mems, 601 outputs", "flight", None, "tactical-mems", _gnss("1 Hz"),
     np.arange(0.0, 601.0), None),
    ("flight, tactical-mems, 6001 outputs", "flight", None, "tactical-mems", _gnss("1 Hz"),
     np.arange(0, 6001) / 10.0, None),
    ("flight, nav-rlg, gnss-heading", "flight", None, "nav-rlg", load_aiding(EXAMPLES / "aiding-gnss-heading.toml"),
     [150, 300, 600], None),
    ("flight-1h, GNSS 1 Hz", str(EXAMPLES / "flight-1h.toml"), None, "dtg-t100", _gnss("1 Hz"),
     [150, 300, 600], None),
    ("rest 1 h, ZUPT 10 Hz", "stationary", 3600.0, "dtg-t100", _zupt("10 Hz"), [60, 600, 3600], None),
    ("rest 1 h, ZUPT 10 Hz 10 min, 3601 outputs", "stationary", 3600.0, "dtg-t100", _zupt("10 Hz", [[0, 600]]),
     np.arange(0.0, 3601.0), None),
    ("rest 10 min, tactical-mems, zupt-alignment", "stationary", 600.0, "tactical-mems",
     load_aiding(EXAMPLES / "aiding-zupt-alignment.toml"), [60, 300, 600], None),
    ("flight, 40 GNSS velocity entries 0.5 Hz", "flight", None, "fog-910", _entries(40, "0.5 Hz"), [600], None),
    ("ballistic, 100 GNSS velocity entries 1 Hz", "ballistic", None, "fog-910", _entries(100, "1 Hz"), [60], None),
    ("rest 1 h, 20000 position fixes", "stationary", 3600.0, "fog-910", _fixes(20000, 0.18), [3600], None),
]


def main(argv=None):
    """Every case, or those whose label contains the first argument."""
    import sys

    argv = sys.argv[1:] if argv is None else argv
    mib = 2.0**20
    print(f"{'case':<44}{'Jt':>4}{'steps':>7}{'updates':>8}{'outputs':>8}"
          f"{'s meas':>9}{'s est':>8}{'ratio':>7}{'MiB meas':>10}{'MiB est':>9}{'ratio':>7}")
    for label, scen, dur, imu, aiding, times, dt in CASES:
        if argv and argv[0] not in label:
            continue
        path = load_path(scen)
        if dur is not None:
            path = path.with_duration(dur)
        sensor = load_sensor(imu)
        baro = BaroLoop.at_path_start(path, 100.0)

        def run(path=path, sensor=sensor, aiding=aiding, times=times, dt=dt, baro=baro):
            a = analyse_aided(path, sensor, aiding, times_s=times, dt_s=dt, baro=baro)
            a.sigma(), a.design_sigma()
            return a

        seconds, a = best_of(run, 2, warm_up=True)
        tracemalloc.start()
        run()
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        work = aided_estimate(path, sensor, aiding, dt_s=dt, n_outputs=len(times), baro=baro)
        n_updates = sum(len(m.schedule.times(path.duration_s)) for m in aiding.measurements)
        print(f"{label:<44}{a.P_noise.shape[1]:>4}{a.info['n_steps']:>7}{n_updates:>8}{len(a.time_s):>8}"
              f"{seconds:>9.3f}{work.seconds:>8.3f}{work.seconds / seconds:>7.2f}"
              f"{peak / mib:>10.1f}{work.bytes / mib:>9.1f}{work.bytes / peak:>7.2f}", flush=True)


if __name__ == "__main__":
    main()
