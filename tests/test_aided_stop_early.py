"""The aided analysis stops at its last output time (issue 17 item 5, first bullet).

The README's ZUPT example (``budget stationary --times 60,600 --aiding
examples/aiding-zupt-alignment.toml``) used to propagate the 41 h stationary scenario to
its end at the ZUPT's 0.1 s step (1.5 million steps, about 4 min of CPU) for outputs that
end at 600 s.  The filter is causal, so nothing after the last output time changes an
output: the analysis on the whole path must equal, to 1e-12 relative ("the same
numbers": the same grid nodes, the same operations), the analysis on the path cut by
hand at the last output time, and run the same number of steps.
"""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from covana.aided.aiding import aiding_from_dict
from covana.aided.closed_loop import analyse_aided
from covana.nav.strapdown import BaroLoop
from covana.nav.trajectory import load_path
from covana.sensors.catalogue import load_sensor

ZUPT = """name = "zupt"
[[measurement]]
type = "zupt"
sigma = "0.01 m/s"
rate = "10 Hz"
during = [[0, 120]]
[filter]
estimate = ["gyro.bias", "accel.bias"]
"""
GNSS = """name = "gnss"
[[measurement]]
type = "gnss_position"
sigma = ["2 m", "3 m", "4 m"]
rate = "1 Hz"
outages = [[20, 25]]
[filter]
estimate = ["gyro.bias", "accel.bias"]
"""


def _aiding(text):
    return aiding_from_dict(tomllib.loads(text), source="test.toml")


def _same(a, b):
    """Every output of the two analyses equal to 1e-12 of its array's largest magnitude."""
    for name in ("S", "P_noise", "P_design"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape, name
        np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12 * np.abs(y).max(), err_msg=name)
    np.testing.assert_allclose(a.sigma().to_numpy(), b.sigma().to_numpy(), rtol=1e-12)


@pytest.mark.parametrize("scenario, aiding, times, long_s", [
    ("stationary", ZUPT, [60.0, 120.0], 3600.0),  # at rest, a 10 Hz ZUPT for 2 min, outputs to 120 s of 1 h
    ("ballistic", GNSS, [20.0, 30.0], None),       # moving, GNSS at 1 Hz, outputs to 30 s of 63 s
])
def test_the_analysis_stops_at_the_last_output_and_keeps_the_numbers(scenario, aiding, times, long_s):
    sensor = load_sensor("tactical-mems")
    whole = load_path(scenario)
    if long_s is not None:
        whole = whole.with_duration(long_s)
    cut = whole.with_duration(times[-1])
    ai = _aiding(aiding)
    dt = 0.1  # both paths at the same model step (at rest the default is min(10 s, 1 / 10 Hz) either way)
    a = analyse_aided(whole, sensor, ai, times_s=times, dt_s=dt, baro=BaroLoop.at_path_start(whole, 100.0))
    b = analyse_aided(cut, sensor, ai, times_s=times, dt_s=dt, baro=BaroLoop.at_path_start(cut, 100.0))
    steps = round(times[-1] / dt)
    assert b.info["n_steps"] == steps
    assert a.info["n_steps"] == steps  # not the whole path's (36000 at rest, 630 on ballistic)
    assert a.info["grid"][-1] == pytest.approx(times[-1], abs=1e-9)
    _same(a, b)
