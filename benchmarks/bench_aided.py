"""Benchmark: the aided (Kalman filter) per-source budget against a naive per-source
propagation of the joint truth + filter system.

Prints wall times and ratios (nothing is asserted).  Case (issue 11, item 9): the
full per-source budget of ``dtg-t100`` on the 1 h flight ``examples/flight-1h.toml``
with GNSS position at 1 Hz (``examples/aiding-gnss-outage.toml``: 2/2/4 m, a 60 s
outage, gyro and accel biases estimated) at the default 0.1 s model step.

The naive method is what a straightforward per-source script does: for each budget
row, the joint system [x; source states; z_hat] (the navigation error, that source's
parameters or shaping states, the filter's states) is propagated step by step with a
fresh scipy expm of its Van Loan block (the truth's and the design's), the filter's
own Riccati run beside it, and at each GNSS fix the joint update z_hat <- (I - K H)
z_hat + K (H x + v).  It is timed on a leading stretch and extrapolated linearly in
the number of steps (the per-step cost is constant); the stretch is printed.

Run: python benchmarks/bench_aided.py [--naive-steps N]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from _timing import best_of
from scipy.linalg import expm

from covana.aided.aiding import load_aiding
from covana.aided.closed_loop import analyse_aided
from covana.aided.design import FilterDesign
from covana.lincov.budget import budget
from covana.lincov.propagate import _model_grid, _noise_blocks, _noise_P0, _step_averages
from covana.nav.earth import WGS84
from covana.nav.strapdown import BaroLoop
from covana.nav.trajectory import load_path
from covana.sensors.catalogue import load_sensor
from covana.sensors.sources import SourceSet

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _van_loan(A, Qc, h):
    """Phi and Qd of one step by one scipy expm of the Van Loan block."""
    N = A.shape[0]
    M = np.zeros((2 * N, 2 * N))
    M[:N, :N] = -A
    M[:N, N:] = Qc
    M[N:, N:] = A.T
    E = expm(M * h)
    Phi = E[N:, N:].T
    return Phi, Phi @ E[:N, N:]


def naive_aided(path, sensor, aiding, n_steps, baro):
    """One joint truth + filter propagation per budget row over the first ``n_steps`` steps."""
    src = SourceSet(sensor, include_zero=False)
    design = FilterDesign(src, src, aiding.filter.estimate, 10)
    n, nf = 10, design.n
    grid = _model_grid(path.duration_s, 0.1, None)[: n_steps + 1]
    m = aiding.measurements[0]
    fix = set(np.round(m.schedule.times(path.duration_s) * 10).astype(int).tolist())
    ref0 = path.evaluate(np.array([0.0]))
    X0 = src.initial_state(float(ref0.lat_rad[0]), float(ref0.h_m[0]), ref0.C_nb[0], ref0.euler_rad[0], n,
                           earth=WGS84)
    Pf0 = design.initial_covariance(float(ref0.lat_rad[0]), float(ref0.h_m[0]), ref0.C_nb[0], ref0.euler_rad[0],
                                    earth=WGS84)
    R = np.diag(np.asarray(m.sigma) ** 2)
    rows = list(src.groups("group").items()) + [(s.source, j) for j, s in enumerate(src.noise)] + [("aid", None)]
    out = {}
    for name, which in rows:  # each row from scratch, as a per-source script
        F, GB, Gm = _step_averages(path, grid[:-1], grid[1:], src, baro, WGS84)
        Fa_all, Qc_all = _noise_blocks(src.noise, F, Gm) if src.noise else (None, None)
        if isinstance(which, list):
            k = len(which)
            Nt = n + k
            Pt = np.zeros((Nt, Nt))
            T0 = np.zeros((Nt, Nt))
            T0[:n, n:] = X0[:, which]
            T0[n:, n:] = np.eye(k)
            Pt[n:, n:] = np.diag(src.sigma[which] ** 2)
            Pt = T0 @ Pt @ T0.T
        elif which is not None:
            Nt = n + 3
            Pt = _noise_P0(src.noise, n)[which]
        else:
            Nt = n
            Pt = np.zeros((n, n))
        N = Nt + nf
        P = np.zeros((N, N))
        P[:Nt, :Nt] = Pt
        Pf = Pf0.copy()
        for s in range(len(grid) - 1):
            h = grid[s + 1] - grid[s]
            A = np.zeros((Nt, Nt))
            Qc = np.zeros((Nt, Nt))
            if isinstance(which, list):
                A[:n, :n] = F[s]
                A[:n, n:] = GB[s][:, which]
            elif which is not None:
                A, Qc = Fa_all[s, which], Qc_all[s, which]
            else:
                A = F[s]
            Phi_t, Qd_t = _van_loan(A, Qc, h)
            Ff, Qcf = design_blocks(design, F[s], GB[s], Gm[s])
            Phi_f, Qd_f = _van_loan(Ff, Qcf, h)
            Phi = np.zeros((N, N))
            Phi[:Nt, :Nt] = Phi_t
            Phi[Nt:, Nt:] = Phi_f
            P = Phi @ P @ Phi.T
            P[:Nt, :Nt] += Qd_t
            Pf = Phi_f @ Pf @ Phi_f.T + Qd_f
            if s + 1 in fix:
                H = m.H(path.evaluate(np.array([grid[s + 1]])), n, earth=WGS84)[0]
                Hf = np.zeros((3, nf))
                Hf[:, :n] = H
                K = Pf @ Hf.T @ np.linalg.inv(Hf @ Pf @ Hf.T + R)
                Am = np.eye(nf) - K @ Hf
                Pf = Am @ Pf @ Am.T + K @ R @ K.T
                T = np.eye(N)
                T[Nt:, :n] = K @ H
                T[Nt:, Nt:] = Am
                P = T @ P @ T.T
                if which is None:
                    P[Nt:, Nt:] += K @ R @ K.T
        out[name] = P
    return out


def design_blocks(design, F, GB, Gm):
    """The design's continuous F_f and Qc_f at one step (as FilterDesign.step_model builds them)."""
    nn, nf = design.n_nav, design.n
    Ff = np.zeros((nf, nf))
    Qc = np.zeros((nf, nf))
    Ff[:nn, :nn] = F
    for s in design.white:
        G = Gm[:, list(s.channels)]
        Qc[:nn, :nn] += G @ np.diag(s.q) @ G.T
    for t in design.terms:
        Ff[:nn, list(t.rows)] = GB[:, list(t.params)]
    return Ff, Qc


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--naive-steps", type=int, default=300, help="leading steps the naive method is timed on")
    args = ap.parse_args()
    path = load_path(EXAMPLES / "flight-1h.toml")
    sensor = load_sensor("dtg-t100")
    aiding = load_aiding(EXAMPLES / "aiding-gnss-outage.toml")
    baro = BaroLoop.at_path_start(path, 100.0)
    times = [300, 360, 1800, 3600]
    K = len(_model_grid(path.duration_s, 0.1, None)) - 1
    run = (lambda: budget(analyse_aided(path, sensor, aiding, times_s=times, baro=baro)))
    t_engine, b = best_of(run, 3, warm_up=True)
    rows = b.source.nunique() - 1
    print("1 h flight (examples/flight-1h.toml), dtg-t100, GNSS position 1 Hz, biases estimated")
    print(f"  {'model steps':<30}: {K} x 0.1 s, 3600 fixes, {rows} budget rows")
    print(f"  {'covana aided budget':<30}: {t_engine:8.3f} s (every row, one pass; best of 3)")
    ns = min(K, args.naive_steps)
    t_part, _ = best_of(lambda: naive_aided(path, sensor, aiding, ns, baro), 1)
    t_naive = t_part * K / ns
    print(f"  {'naive, one joint run per row':<30}: {t_naive:8.1f} s (extrapolated from {ns} of {K} steps); "
          f"speed-up {t_naive / t_engine:6.1f} x")


if __name__ == "__main__":
    main()
