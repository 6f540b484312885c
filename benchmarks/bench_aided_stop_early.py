"""Benchmark: the README's ZUPT example, the aided analysis stopping at its last output.

``covana budget stationary --imu tactical-mems --times 60,600 --aiding
examples/aiding-zupt-alignment.toml``: the built-in stationary scenario lasts 41 h; the
analysis used to propagate all of it at the ZUPT's 0.1 s step (1.48 million steps,
303 s of CPU for the command on the 2-core test machine, issue 17).  It now ends its
grid at the last output time (600 s: 6000 steps), as on a path cut there by hand.

Prints the best wall and CPU time of each (nothing is asserted).

Run: python benchmarks/bench_aided_stop_early.py [--repeat N]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from covana.aided.aiding import load_aiding
from covana.aided.closed_loop import analyse_aided
from covana.nav.strapdown import BaroLoop
from covana.nav.trajectory import load_path
from covana.sensors.catalogue import load_sensor

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _run(path, sensor, aiding):
    return analyse_aided(path, sensor, aiding, times_s=[60.0, 600.0], baro=BaroLoop.at_path_start(path, 100.0))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    repeat = ap.parse_args().repeat
    sensor = load_sensor("tactical-mems")
    aiding = load_aiding(EXAMPLES / "aiding-zupt-alignment.toml")
    whole = load_path("stationary")
    cases = {f"the {whole.duration_s / 3600:g} h scenario": whole, "a 600 s path cut by hand": whole.with_duration(600)}
    _run(cases["a 600 s path cut by hand"], sensor, aiding)  # warm up (numba's cache, imports)
    for name, path in cases.items():
        wall, cpu, a = float("inf"), float("inf"), None
        for _ in range(repeat):
            t, c = time.perf_counter(), time.process_time()
            a = _run(path, sensor, aiding)
            wall, cpu = min(wall, time.perf_counter() - t), min(cpu, time.process_time() - c)
        print(f"{name:>28}: {a.info['n_steps']} steps, best of {repeat}: {wall:.2f} s wall, {cpu:.2f} s CPU")


if __name__ == "__main__":
    main()
