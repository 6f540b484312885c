"""A campaign integrates only to its last output time, and its memory is estimated and
bounded before it starts (issue 9, item 2).

* Truncation: a campaign whose last output time is before the scenario's end gives,
  bit for bit, the numbers of the same campaign on the scenario cut there
  (``duration_s``, a path that ends at that time): the tail is not integrated and
  changes nothing.  The issue's case (stationary, 41 h, outputs at 300 and 600 s)
  integrates 60001 samples, not 14.8 million.
* Memory: a campaign that cannot fit is refused with one line naming the option before
  anything per sample is allocated (tracemalloc sees no large allocation); the
  estimate is an upper bound of the measured peaks (tracemalloc) of a setup and a
  worker call, and it grows with the chunk, not with the number of runs.
"""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from covana.errors import CovanaTypeError, CovanaValueError
from covana.lincov.propagate import QUANTITIES
from covana.montecarlo import campaign as cm
from covana.montecarlo.campaign import Campaign, estimate_campaign, run_campaign
from covana.montecarlo.simulate import simulate
from covana.montecarlo.resources import plan
from covana.sensors.catalogue import load_sensor

MiB = 2.0**20


def same(a, b) -> bool:
    """Bit for bit: both are this machine's computation of the same seeded chunks (in another
    process, batch or order, or read back from a checkpoint); never numbers from another machine."""
    return all(np.array_equal(a.errors[q], b.errors[q], equal_nan=True) for q in QUANTITIES)


# -- only to the last output time ---------------------------------------------------------
def test_campaign_stops_at_the_last_output_time():
    """Outputs at 20 and 40 s of the 63 s ballistic: 40 s x 25 Hz steps are integrated, and the
    numbers are those of the campaign on the ballistic cut at 40 s."""
    c = Campaign("ballistic", load_sensor("dtg-t100"), (20.0, 40.0), rate_hz=25.0)
    cut = Campaign("ballistic", load_sensor("dtg-t100"), (20.0, 40.0), rate_hz=25.0, duration_s=40.0)
    r = run_campaign(c, 30, seed=5, workers=1)
    assert cm._setup(c).imu.time_s[-1] == pytest.approx(40.0, abs=1e-12)
    assert cm._setup(c).imu.time_s.size == 1001 == estimate_campaign(c, 30).samples
    assert cm._setup(c).path.duration_s == pytest.approx(63.0, abs=0.5)  # the path itself is whole
    assert same(r, run_campaign(cut, 30, seed=5, workers=1))
    assert np.all(np.std(r.errors["pos_n_m"], axis=1) > 0)


def test_issue_case_integrates_600_s_not_41_h():
    """`covana validate stationary --imu nav-rlg --runs 20 --times 300,600` (killed by the
    kernel at 24 GB before): 60001 samples, under 0.5 GiB planned."""
    c = Campaign("stationary", load_sensor("nav-rlg"), (300.0, 600.0), rate_hz=100.0)
    est = estimate_campaign(c, 20, 2)
    assert est.samples == 60001
    assert est.total_bytes < 0.5 * 2**30
    whole = Campaign("stationary", load_sensor("nav-rlg"), (300.0, cm._grid(c).path.duration_s), rate_hz=100.0)
    assert estimate_campaign(whole, 20, 2).samples > 1.4e7  # the 41 h it integrated before


def test_simulate_stops_at_its_end():
    """simulate with duration_s integrates to that end only; its rows are those of the
    whole simulation up to there (same seed), bit for bit."""
    whole = simulate("ballistic", load_sensor("dtg-t100"), seed=3, rate_hz=25.0)
    part = simulate("ballistic", load_sensor("dtg-t100"), seed=3, rate_hz=25.0, duration_s=30.0)
    assert len(whole) == 64 and len(part) == 31 and part.time_s.iloc[-1] == 30.0
    # the noise is drawn for 30 s instead of 63 s, which shifts the random stream: compare
    # with a sensor without noise terms
    quiet = load_sensor("dtg-t100").with_term("gyro.random_drift", "none").with_term("accel.random_bias", "none")
    whole = simulate("ballistic", quiet, seed=3, rate_hz=25.0)
    part = simulate("ballistic", quiet, seed=3, rate_hz=25.0, duration_s=30.0)
    assert part.equals(whole.iloc[:31].reset_index(drop=True))


@pytest.mark.parametrize("kw, word", [
    (dict(every_s=1e9), "every_s"), (dict(every_s=0.0), "every_s"), (dict(every_s=float("nan")), "every_s"),
    (dict(seed=-1), "seed"), (dict(rate_hz=1e9), "--rate-hz"),
])
def test_simulate_refuses_bad_input(kw, word):
    args = dict(seed=1, rate_hz=25.0) | kw
    with pytest.raises(CovanaValueError) as err:
        simulate("ballistic", load_sensor("dtg-t100"), **args)
    assert word in str(err.value) and "\n" not in str(err.value)


# -- refused before allocation ---------------------------------------------------------------
@pytest.mark.parametrize("rate", [1e9, 1e300])
def test_campaign_too_large_is_refused_in_one_line_before_allocating(rate):
    """--rate-hz 1e9 on flight: 6e11 IMU samples per run.  The refusal names the option and
    the remedy and comes before anything per sample exists (peak traced memory < 20 MiB)."""
    c = Campaign("flight", load_sensor("dtg-t100"), (100.0, 300.0, 600.0), rate_hz=rate)
    cm._grid(c)  # the scenario and the sensor load outside the traced part
    tracemalloc.start()
    try:
        with pytest.raises(CovanaValueError) as err:
            run_campaign(c, 1000, seed=0, workers=2)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    msg = str(err.value)
    assert msg.startswith("--rate-hz:") and "\n" not in msg, msg
    assert f"{600 * rate:.3g} IMU samples per run" in msg and "lower --rate-hz or the last --times" in msg, msg
    assert peak < 20 * MiB


def test_memory_limit_shrinks_the_batch_then_the_processes_then_refuses():
    """With less memory allowed the campaign first navigates fewer runs per call, then (when
    the number of processes was not given) uses fewer processes; when even one chunk in one
    process does not fit it is refused, and so is an explicit --workers that does not fit."""
    c = Campaign("flight", load_sensor("fog-910"), (100.0, 300.0, 600.0), rate_hz=100.0)
    g = cm._grid(c)
    kw = dict(chunk_runs=25, max_batch_chunks=4, noise_block_bytes=0.0)

    def best(limit, workers=2, fixed=False):
        return plan(int(g.steps) + 1, g.outputs, 3, 1000, workers=workers, workers_fixed=fixed, limit_bytes=limit,
                    **kw)

    big = best(1e12)
    assert (big.workers, big.batch_runs) == (2, 100)
    one = estimate_campaign(c, 1000, 1, batch_runs=25)
    two_small = estimate_campaign(c, 1000, 2, batch_runs=25)
    assert one.total_bytes < two_small.total_bytes < big.total_bytes
    assert (best(two_small.total_bytes).workers, best(two_small.total_bytes).batch_runs) == (2, 25)
    assert (best(one.total_bytes).workers, best(one.total_bytes).batch_runs) == (1, 25)
    with pytest.raises(CovanaValueError, match="lower --rate-hz or the last --times$"):
        run_campaign(c, 1000, max_memory_gb=0.9 * one.total_bytes / 2**30)
    with pytest.raises(CovanaValueError, match="or --workers$"):
        run_campaign(c, 1000, workers=2, max_memory_gb=0.9 * two_small.total_bytes / 2**30)


def test_memory_grows_with_the_chunk_not_the_runs():
    """10 times the runs: the same per-process memory, only the kept errors grow (12 floats
    per output time and run, twice)."""
    c = Campaign("flight", load_sensor("fog-910"), (100.0, 300.0, 600.0), rate_hz=100.0)
    a, b = estimate_campaign(c, 1000, 2), estimate_campaign(c, 10000, 2)
    assert a.process_bytes == b.process_bytes
    assert b.total_bytes - a.total_bytes == pytest.approx(9000 * 3 * 12 * 8 * 2)


def test_estimate_bounds_the_measured_peaks():
    """tracemalloc peaks of a process's setup and of one worker call of 50 runs (flight to
    60 s at 25 Hz, with outputs at every sample so the per-output terms count too) are
    below the estimate, and the setup's within a factor 2 of it."""
    c = Campaign("flight", load_sensor("fog-910"), tuple(np.arange(1, 1501) / 25.0), rate_hz=25.0)
    est = estimate_campaign(c, 50, 1)
    cm._grid(c)
    tracemalloc.start()
    try:
        st = cm._build_setup(c)
        held, setup_peak = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        st_cache = cm._setup(c)  # the campaign's own (cached) setup, as a worker has it
        held = tracemalloc.get_traced_memory()[0]
        cm.run_chunks(c, np.random.SeedSequence(0).spawn(2), [25, 25])
        _, call_peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert st.imu.time_s.size == est.samples == st_cache.imu.time_s.size
    assert 0.5 * est.setup_peak_bytes < setup_peak <= est.setup_peak_bytes, (setup_peak, est.setup_peak_bytes)
    assert call_peak - held <= est.call_bytes, (call_peak - held, est.call_bytes)


# -- arguments ----------------------------------------------------------------------------------
@pytest.mark.parametrize("kw, exc, word", [
    (dict(seed=-1), CovanaValueError, "seed"),
    (dict(seed=1.5), CovanaTypeError, "seed"),
    (dict(workers=0), CovanaValueError, "workers"),
    (dict(progress="yes"), CovanaTypeError, "progress"),
    (dict(checkpoint=3), CovanaTypeError, "checkpoint"),
])
def test_run_campaign_refuses_bad_arguments(kw, exc, word, tmp_path):
    c = Campaign("ballistic", load_sensor("dtg-t100"), (5.0,), rate_hz=25.0, duration_s=5.0)
    with pytest.raises(exc, match=word):
        run_campaign(c, 10, **kw)


def test_campaign_refuses_times_off_the_grid_and_infinite():
    with pytest.raises(CovanaValueError, match="times_s"):
        Campaign("ballistic", "dtg-t100", (1.0, float("inf")))
    c = Campaign("ballistic", load_sensor("dtg-t100"), (5.01,), rate_hz=25.0)
    with pytest.raises(CovanaValueError, match="grid"):
        run_campaign(c, 10)
