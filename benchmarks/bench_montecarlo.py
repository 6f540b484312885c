"""Benchmark: a Monte Carlo campaign against the covariance budget of the same case.

Case (issue 4): ``flight`` (600 s) with ``dtg-t100``, output times 100, 300 and
600 s.  The Monte Carlo runs the nonlinear navigator on the 100 Hz IMU with
sampled sensor errors, 1000 runs by default, on 1 and on 2 local processes
(``--workers 1,2``); its wall time is end to end, as a user sees it (process
start, each worker's scenario and ideal IMU, every chunk).  The covariance side
is ``budget(analyse(...))`` on the same case (default 0.1 s model steps), best
of two.  Prints, per process count, the Monte Carlo's wall time, **runs/s** and
CPU seconds per run (this process and its workers: less sensitive than the
wall time to other load on the machine), the ratio to the covariance, and
where the time of one worker call of 100 runs goes (ideal IMU set-up, the
errors' sampling: corruption of the increments and the noise, the
navigator, the error extraction); nothing is asserted.  Also the number of the
validation's checks that came out inconsistent, for information (at full
Table 1 scale the vertical channel is expected to be: see tests/test_montecarlo.py).

Issue 11 item 9 asks for >= 20 runs/s at 100 Hz (it was 8.7).  Measured on the
2-core development machine (shared with other work, so wall times vary with
its load; the CPU ms/run vary less), 600 s flight, 100 Hz:

* before (the navigator's loop over time in Python on numpy arrays of the
  batch, the noise filtered with numpy/scipy, the stationary Gauss-Markov
  innovations drawn twice), 200 runs: 6.0 runs/s on 1 process, 9.1 on 2;
  165 CPU ms/run; a worker call of 100 runs: navigator 129 ms, sampling 72 ms
  a run;
* after (compiled loop over time, compiled noise shaping drawn once, compiled
  corruption), 1000 runs: 42.0 runs/s on 1 process, 72.8 on 2 (200 runs:
  36.8 and 55.2); 24-27 CPU ms/run; a worker call: navigator 8.5 ms, sampling
  14.8 ms (of which about 8 the normal draws themselves) a run.

Run: python benchmarks/bench_montecarlo.py [--runs 1000] [--rate-hz 100] [--workers 1,2]

``--memory`` instead measures the memory of the campaign's parts, each in a fresh
process (tracemalloc peaks of numpy's allocations, and the process's peak RSS):
building the setup (the ideal IMU to the last output time) and one worker call
of B runs, at a couple of sizes, against :func:`covana.montecarlo.campaign.estimate_campaign`
(the constants of :mod:`covana.montecarlo.resources` come from these figures).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

from covana.lincov.budget import budget
from covana.lincov.propagate import analyse
from covana.montecarlo.campaign import Campaign, compare, nees, run_campaign
from covana.nav.trajectory import load_path
from covana.sensors.catalogue import load_sensor

TIMES = (100.0, 300.0, 600.0)


#: (scenario, rate_hz, batch runs, sensor, output times) measured by --memory.
MEMORY_CASES = (
    ("flight", 25.0, 25, "fog-910", "100,300,600"),
    ("flight", 50.0, 25, "fog-910", "100,300,600"),
    ("flight", 50.0, 100, "fog-910", "100,300,600"),
    ("flight", 100.0, 100, "fog-910", "100,300,600"),
    ("flight", 50.0, 25, "nav-rlg", "100,300,600"),
    ("stationary", 100.0, 25, "nav-rlg", "300,600"),
    ("flight", 50.0, 25, "fog-910", "0.02,600"),
)


def _rss():
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def _memory_one(scenario, rate_hz, batch, sensor, times):
    """One case in this (fresh) process: measured peaks and the estimate, as a dict.

    The setup's peak by tracemalloc (numpy's allocations; it is vectorised, so
    tracing costs little); the worker call's by the process's peak RSS above the
    RSS the setup left (tracing the navigator's Python loop would slow it 20x).
    """
    import resource
    import tracemalloc

    from covana.montecarlo import campaign as cm
    from covana.sensors.catalogue import load_sensor

    c = cm.Campaign(scenario, load_sensor(sensor), tuple(float(t) for t in times.split(",")), rate_hz=rate_hz)
    est = cm.estimate_campaign(c, batch, 1)
    cm.run_chunks(cm.Campaign("ballistic", load_sensor(sensor), (1.0,), rate_hz=10.0),
                  np.random.SeedSequence(0).spawn(1), [2])  # imports, compiled code
    tracemalloc.start()
    st = cm._setup(c)
    held, setup_peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss_held = _rss()
    max0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    sizes = [cm.CHUNK_RUNS] * (batch // cm.CHUNK_RUNS) + ([batch % cm.CHUNK_RUNS] if batch % cm.CHUNK_RUNS else [])
    t0 = time.perf_counter()
    cm.run_chunks(c, np.random.SeedSequence(0).spawn(len(sizes)), sizes)
    seconds = time.perf_counter() - t0
    max1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    return {"case": f"{scenario} {rate_hz:g} Hz {sensor} to {c.times_s[-1]:g} s, {batch} runs",
            "samples": int(st.imu.time_s.size), "outputs": est.outputs, "setup_peak": setup_peak, "held": held,
            "call": max1 - rss_held if max1 > max0 else float("nan"), "est_setup_peak": est.setup_peak_bytes,
            "est_held": est.setup_bytes, "est_call": est.call_bytes, "maxrss": max1,
            "est_process": est.process_bytes, "seconds": seconds}


def memory_report():
    """Each of MEMORY_CASES in a fresh process; prints measured and estimated bytes."""
    mib = 2.0**20
    print("peaks (MiB) measured / estimated; floats per IMU sample in brackets")
    for case in MEMORY_CASES:
        out = subprocess.run([sys.executable, __file__, "--memory-one", json.dumps(case)], capture_output=True,
                             text=True, check=True).stdout
        r = json.loads(out.strip().splitlines()[-1])
        def per(b, n=r["samples"]):
            return b / n / 8

        print(f"{r['case']}: {r['samples']} samples, {r['outputs']} outputs")
        print(f"  setup (tracemalloc) peak {r['setup_peak'] / mib:8.1f} / {r['est_setup_peak'] / mib:8.1f}  "
              f"[{per(r['setup_peak']):6.1f} / {per(r['est_setup_peak']):6.1f}]   "
              f"held {r['held'] / mib:6.1f} / {r['est_held'] / mib:6.1f}")
        print(f"  worker call (peak RSS)   {r['call'] / mib:8.1f} / {r['est_call'] / mib:8.1f}  "
              f"[{per(r['call']):6.1f} / {per(r['est_call']):6.1f}]   "
              f"process peak RSS {r['maxrss'] / mib:6.0f}; call {r['seconds']:.1f} s")


def _cpu_s():
    """CPU seconds (user + system) of this process and of its finished child processes."""
    import resource

    return sum(resource.getrusage(w).ru_utime + resource.getrusage(w).ru_stime
               for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))


def breakdown(campaign, runs: int = 100):
    """Seconds of the parts of one worker call of ``runs`` runs in this process (after a warm-up)."""
    from covana.montecarlo import campaign as cm
    from covana.montecarlo import corrupt
    from covana.nav import strapdown

    spent = {}

    def timed(mod, name, key):
        f = getattr(mod, name)

        def g(*a, **k):
            t = time.perf_counter()
            try:
                return f(*a, **k)
            finally:
                spent[key] = spent.get(key, 0.0) + time.perf_counter() - t
        return f, g

    t = time.perf_counter()
    cm._setup(campaign)
    setup = time.perf_counter() - t
    cm.run_chunks(campaign, np.random.SeedSequence(0).spawn(1), [2])  # compiled code loaded
    patches = [(corrupt, "corrupt_increments", "corrupt"), (cm, "_sample_chunk", "sample"),
               (strapdown, "navigate", "navigate"), (corrupt, "navigation_errors", "errors")]
    saved = []
    for mod, name, key in patches:
        f, g = timed(mod, name, key)
        saved.append((mod, name, f))
        setattr(mod, name, g)
    sizes = cm._chunks(runs)
    try:
        t = time.perf_counter()
        cm.run_chunks(campaign, np.random.SeedSequence(1).spawn(len(sizes)), sizes)
        total = time.perf_counter() - t
    finally:
        for mod, name, f in saved:
            setattr(mod, name, f)
    ms = 1e3 / runs
    print(f"  one worker call of {runs} runs: {total:.2f} s ({runs / total:.1f} runs/s in one process), per run: "
          f"sampling {spent['sample'] * ms:.1f} ms (corruption {spent['corrupt'] * ms:.1f}, noise "
          f"{(spent['sample'] - spent['corrupt']) * ms:.1f}), navigator {spent['navigate'] * ms:.1f} ms, "
          f"errors {spent['errors'] * ms:.2f} ms, rest {(total - spent['sample'] - spent['navigate']) * ms:.1f} ms; "
          f"set-up once per process (scenario, ideal IMU, reference) {setup:.2f} s")


def _campaign_one(runs, rate_hz, workers, seed):
    """One campaign in this (fresh) process: wall and CPU seconds (with the workers'), as a dict."""
    c = Campaign("flight", load_sensor("dtg-t100"), TIMES, rate_hz=rate_hz)
    c0 = _cpu_s()
    t0 = time.perf_counter()
    result = run_campaign(c, runs, seed=seed, workers=workers)
    out = {"seconds": time.perf_counter() - t0, "cpu_s": _cpu_s() - c0, "chunks": result.info["chunks"],
           "chunk_runs": result.info["chunk_runs"]}
    a = analyse(load_path("flight"), c.sensor, times_s=TIMES)
    table, ne = compare(result, a), nees(result, a)
    out["bad_q"] = [f"{q}@{t:g}s" for q, t in zip(table.quantity[~table.consistent], table.time_s[~table.consistent])]
    out["bad_n"] = [f"{q}@{t:g}s" for q, t in zip(ne.block[~ne.consistent], ne.time_s[~ne.consistent])]
    out["n_q"], out["n_n"] = len(table), len(ne)
    return out


def main():
    if len(sys.argv) == 3 and sys.argv[1] == "--campaign-one":
        print(json.dumps(_campaign_one(*json.loads(sys.argv[2]))))
        return
    if len(sys.argv) == 3 and sys.argv[1] == "--memory-one":
        print(json.dumps(_memory_one(*json.loads(sys.argv[2]))))
        return
    if "--memory" in sys.argv[1:]:
        memory_report()
        return
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000, help="Monte Carlo runs (default 1000; fewer for a quick run)")
    ap.add_argument("--rate-hz", type=float, default=100.0, help="IMU rate (default 100 Hz)")
    ap.add_argument("--workers", default="1,2", help="local process counts to measure, comma separated (default 1,2)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--memory", action="store_true", help="measure memory instead (see the module docstring)")
    args = ap.parse_args()
    workers = [int(w) for w in args.workers.split(",")]
    sensor = load_sensor("dtg-t100")

    t0 = time.perf_counter()
    path = load_path("flight")
    path.evaluate(np.array([0.0]))
    print(f"(scenario built in {time.perf_counter() - t0:.2f} s; not counted)")

    best = np.inf
    for _ in range(2):
        t0 = time.perf_counter()
        a = analyse(load_path("flight"), sensor, times_s=TIMES)
        b = budget(a)
        best = min(best, time.perf_counter() - t0)
    t_cov = best

    campaign = Campaign("flight", sensor, TIMES, rate_hz=args.rate_hz)
    print(f"flight, dtg-t100, output times {', '.join(f'{t:g}' for t in TIMES)} s")
    print(f"  covariance budget (analyse + budget, {a.info['n_steps']} model steps, {len(b)} rows): "
          f"{t_cov:9.3f} s")
    for nw in workers:  # each in a fresh process, as a user's run (its set-up included, nothing cached)
        out = subprocess.run([sys.executable, __file__, "--campaign-one",
                              json.dumps([args.runs, args.rate_hz, nw, args.seed])],
                             capture_output=True, text=True, check=True).stdout
        r = json.loads(out.strip().splitlines()[-1])
        t_mc = r["seconds"]
        print(f"  Monte Carlo ({args.runs} runs at {args.rate_hz:g} Hz, {nw} process{'es' if nw > 1 else ''}, "
              f"{r['chunks']} chunks of <= {r['chunk_runs']}): {t_mc:8.2f} s, "
              f"{args.runs / t_mc:7.2f} runs/s, {r['cpu_s'] / args.runs * 1e3:6.1f} CPU ms/run "
              f"({args.runs * 600.0 * args.rate_hz / t_mc / 1e6:.2f} M run-steps/s), "
              f"{t_mc / t_cov:.1f} x the covariance")
    print(f"  (validation of the last: {len(r['bad_q'])} of {r['n_q']} quantity checks inconsistent {r['bad_q']}; "
          f"{len(r['bad_n'])} of {r['n_n']} NEES checks inconsistent {r['bad_n']})")
    breakdown(campaign)

if __name__ == "__main__":
    main()
