"""Benchmark: the aided Monte Carlo (EKF in the loop) against the free-inertial one, per run.

Case (issue 11 items 7 and 9): ``flight`` (600 s) with ``dtg-t100``, GNSS position at
1 Hz with an outage (300, 360] s, gyro and accel biases estimated, output times
100, 300, 360 and 600 s.  Both campaigns run in this process (``workers=1``) with
the same runs, seed and IMU rate, so the ratio is the filter's cost (segments
between filter steps, online Phi_f/Qd_f, updates, feedback) over the navigator's.
Prints wall times, runs/s and their ratio (nothing is asserted).

Run: python benchmarks/bench_montecarlo_aided.py [--runs 50] [--rate-hz 100]
"""

from __future__ import annotations

import argparse
import time

from covana.aided.aiding import aiding_from_dict
from covana.montecarlo.aided_campaign import run_aided_campaign
from covana.montecarlo.campaign import Campaign, run_campaign

TIMES = (100.0, 300.0, 360.0, 600.0)
AIDING = {"measurement": [{"type": "gnss_position", "sigma": ["2 m", "2 m", "4 m"], "rate": "1 Hz",
                           "outages": [[300, 360]]}],
          "filter": {"estimate": ["gyro.bias", "accel.bias"]}}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=50)
    ap.add_argument("--rate-hz", type=float, default=100.0)
    ap.add_argument("--sensor", default="dtg-t100")
    args = ap.parse_args(argv)
    a = aiding_from_dict(AIDING)
    t = time.perf_counter()
    run_campaign(Campaign("flight", args.sensor, TIMES, rate_hz=args.rate_hz), args.runs, seed=1, workers=1)
    free = time.perf_counter() - t
    t = time.perf_counter()
    r = run_aided_campaign("flight", args.sensor, a, TIMES, args.runs, seed=1, rate_hz=args.rate_hz, workers=1)
    aided = time.perf_counter() - t
    print(f"flight 600 s, {args.sensor}, {args.rate_hz:g} Hz, {args.runs} runs, 1 process")
    print(f"free inertial: {free:7.2f} s  {args.runs / free:6.2f} runs/s")
    print(f"aided (EKF):   {aided:7.2f} s  {args.runs / aided:6.2f} runs/s  "
          f"({r.info['updates']} updates, filter step {r.info['dt_filter_s']:g} s)")
    print(f"aided / free per run: {aided / free:.2f}")


if __name__ == "__main__":
    main()
