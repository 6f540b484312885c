"""Benchmark: the 30-day stationary history at 1-min outputs (issue 17, item 5).

A marine or submarine mission wants the 1-sigma history at rest over 30 days every
minute: 43,201 output times on the default 10 s model grid (259,200 steps).  Prints, for
``nav-rlg`` (61 parameters, 14 noise sources: white, flicker as 5 Gauss-Markov terms per
sensor and random walks) and ``paper-stationary`` (a gyro bias only), best of N:

* ``analyse``: covana.lincov.propagate.analyse at the output times;
* ``sigma``: Analysis.sigma() (the sums of the sources, H P H^T, DRMS and CEP50), with
  ``cep`` alone on the horizontal covariances;
* ``propagate``: the whole ``covana propagate SCENARIO.toml --imu ... --every-s 60 --out
  FILE.csv`` command in this process (loading, checks, analysis, sigmas, CSV), and the
  CSV write alone (pandas' to_csv at %.17g, as the command writes it);
* wall and CPU time (the CPU time is the steadier figure on a shared machine), and the
  process's peak resident memory after each case (ru_maxrss; each case runs in a fresh
  process unless --one-process).

``--before`` also times the general step loop (the path before issue 17, which walks
the outputs in Python; forced in that process, the command included): the CEP before
the change (60 bisection passes of a 128-node rule) is not kept in the code, so its
sigma row holds today's CEP.

Run: python benchmarks/bench_history.py [--repeat N] [--before] [--imu NAME ...]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

DAYS = 30.0
EVERY_S = 60.0


def timed(fn, repeat: int):
    """Best wall and best CPU time of ``repeat`` calls, and the last result."""
    wall, cpu, result = float("inf"), float("inf"), None
    for _ in range(repeat):
        w, c = time.perf_counter(), time.process_time()
        result = fn()
        wall, cpu = min(wall, time.perf_counter() - w), min(cpu, time.process_time() - c)
    return wall, cpu, result


def scenario_file(folder: Path) -> Path:
    """The built-in stationary case held for DAYS (a scenario TOML, as a user writes it)."""
    p = folder / "stationary-30d.toml"
    p.write_text('name = "stationary-30d"\n[start]\nlat_deg = 36\nlon_deg = 126\nh_m = 0\n'
                 'heading_deg = 0\nroll_deg = 0\npitch_deg = 0\n'
                 f'[[segment]]\nkind = "hold"\nduration_s = {DAYS * 86400:.0f}\n')
    return p


def run_case(imu: str, repeat: int, before: bool) -> None:
    import covana.lincov.propagate as prop
    from covana.app.cli import main
    from covana.io import csv_text, write_text_atomic
    from covana.lincov.stats import cep
    from covana.nav.strapdown import BaroLoop
    from covana.nav.trajectory import load_path
    from covana.sensors.catalogue import load_sensor

    if before:
        prop.REST_HISTORY_MIN_OUTPUTS = 10**12
    with tempfile.TemporaryDirectory() as tmp:
        toml = scenario_file(Path(tmp))
        path = load_path(str(toml))
        sensor = load_sensor(imu)
        baro = BaroLoop.at_path_start(path, 100.0)
        times = np.arange(0.0, path.duration_s + 1e-9, EVERY_S)
        prop.analyse(path, sensor, times_s=times[:300], baro=baro).sigma()  # numba's cache, imports
        wa, ca, a = timed(lambda: prop.analyse(path, sensor, times_s=times, baro=baro), repeat)
        ws, cs, df = timed(a.sigma, repeat)
        Y = a.H[:, 0:2] @ a.covariance() @ np.swapaxes(a.H[:, 0:2], 1, 2)
        wc, cc, _ = timed(lambda: cep(Y, 0.5), repeat)
        out = Path(tmp) / "history.csv"
        wv, cv, _ = timed(lambda: df.to_csv(out, index=False, float_format="%.17g"), repeat)
        wt, ct, _ = timed(lambda: write_text_atomic(out, csv_text(df, "%.17g")), repeat)
        argv = ["propagate", str(toml), "--imu", imu, "--every-s", f"{EVERY_S:g}", "--out", str(out)]
        with open(os.devnull, "w") as null:
            stdout, sys.stdout = sys.stdout, null
            try:
                wp, cp, code = timed(lambda: main(argv), repeat)
            finally:
                sys.stdout = stdout
        assert code == 0
    label = f"{imu}{' (before)' if before else ''}"
    print(f"{label:<28} {len(times)} outputs, {a.info['n_steps']} steps"
          f"{', rest history path' if 'rest_history' in a.info else ', general loop'}")
    for name, w, c in (("analyse", wa, ca), ("sigma (with CEP50)", ws, cs), ("  cep alone", wc, cc),
                       ("analyse + sigma", wa + ws, ca + cs), ("CSV, pandas to_csv", wv, cv),
                       ("CSV, io.csv_text", wt, ct), ("propagate command", wp, cp)):
        print(f"  {name:<24} wall {w:8.3f} s   cpu {c:8.3f} s")
    print(f"  peak resident memory     {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20:.2f} GiB")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--before", action="store_true", help="also time the general loop (slow: minutes a case)")
    ap.add_argument("--imu", nargs="+", default=["nav-rlg", "paper-stationary"])
    ap.add_argument("--one-process", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--case", nargs=2, metavar=("IMU", "BEFORE"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.case:
        run_case(args.case[0], args.repeat, args.case[1] == "1")
        return
    print(f"stationary history: {DAYS:g} days every {EVERY_S:g} s; best of {args.repeat}")
    cases = [(imu, b) for imu in args.imu for b in ((False, True) if args.before else (False,))]
    for imu, before in cases:
        if args.one_process:
            run_case(imu, args.repeat, before)
        else:  # a fresh process per case: its peak memory is its own
            subprocess.run([sys.executable, __file__, "--repeat", str(args.repeat if not before else 1),
                            "--case", imu, "1" if before else "0"], check=True)
        sys.stdout.flush()


if __name__ == "__main__":
    main()
