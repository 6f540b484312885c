"""An independent reference for the aided covariance analysis (tests only).

One joint linear system is propagated once, with no per-source split: the truth
state and the filter's estimate side by side,

    Y = [x (nav error, n); p (every random-constant sensor parameter with a non-zero
         sigma or estimated); s (the shaping states of every random-walk and
         Gauss-Markov sensor noise source); g (the Gauss-Markov measurement errors);
         z_hat (the filter's estimate, n_f)],

with the continuous model, on each step, held at the step's midpoint (the same
exponential-midpoint rule covana uses for the truth, so both discretize the same
continuous model and agree to round-off):

    x-dot = F x + G B(t) p + sum_j G_j s_j + w_x,   p-dot = 0,
    s-dot = 0 (random walk) or -s / tau (Gauss-Markov) + w_s,
    g-dot = -g / tau + w_g,   z_hat-dot = F_f z_hat,

discretized per step as ONE matrix exponential (scipy.linalg.expm) of the Van Loan
block [[-A, Qc], [0, A^T]] dt of the whole joint model.  At a measurement

    z_hat <- (I - K H_f) z_hat + K (H x + v),   v = g (Gauss-Markov) or white (R),

with the gain K of the filter's own Riccati recursion, recomputed here from the
assumed sensor (its own F_f, Van Loan Qd_f by scipy expm, Joseph update).  Nothing
of covana.aided or covana.lincov's propagation is used: only the model pieces
F_matrix, G_matrix, specific_force_n (covana.lincov.error_model), the coupling
and initial-state maps of covana.sensors.sources, and inverse_mechanization.

The estimation error is e = M Y (the navigation error minus its estimate, an
estimated term's true value minus its estimate) and its covariance M P_Y M^T.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from covana.lincov.error_model import F_matrix, G_matrix, specific_force_n
from covana.nav.earth import WGS84
from covana.nav.imu import inverse_mechanization
from covana.sensors.files import sensor_from_dict
from covana.sensors.sources import SourceSet

AXES = "xyz"


@dataclass
class RefMeasurement:
    """A measurement for the reference: kind (gnss_position, gnss_velocity, zupt),
    true and assumed 1-sigma (SI, per axis), an optional Gauss-Markov tau (s), times (s)."""

    kind: str
    sigma: np.ndarray
    sigma_assumed: np.ndarray
    times: np.ndarray
    tau_s: float | None = None


def periodic_times(rate_hz, T, outages=(), during=None):
    """k / rate, k >= 1, up to T, without (a, b] of each outage, inside [a, b] of during."""
    t = np.arange(1, int(np.floor(T * rate_hz + 1e-9)) + 1) / rate_hz
    keep = np.ones(t.size, bool)
    for a, b in outages:
        keep &= ~((t > a + 1e-9) & (t <= b + 1e-9))
    if during is not None:
        keep &= np.any([(t >= a - 1e-9) & (t <= b + 1e-9) for a, b in during], axis=0)
    return t[keep]


def _H_nav(kind, ref, k, n, earth):
    """H on the navigation error (d, n) at reference sample k, written out here."""
    H = np.zeros((3, n))
    if kind in ("gnss_position", "position_fix"):
        lat, h = float(ref.lat_rad[k]), float(ref.h_m[k])
        R_N, R_E = earth.radii(lat)
        H[0, 6] = R_N + h
        H[1, 7] = (R_E + h) * np.cos(lat)
        H[2, 8] = -1.0
    elif kind in ("gnss_velocity", "zupt"):
        H[:, 3:6] = np.eye(3)
    else:
        raise ValueError(kind)
    return H


def merged_sensor(truth_sensor, assumed: dict):
    """The filter's sensor: the truth's sensor-file tables with ``assumed``'s keys replaced."""
    if not assumed:
        return truth_sensor
    d = truth_sensor.to_dict()
    for section, keys in assumed.items():
        d[section] = {**d.get(section, {}), **keys}
    return sensor_from_dict(d)


def expm_van_loan(A, Qc, dt):
    """Phi and the symmetrised Qd of one step of x-dot = A x + w, cov(w) = Qc, by one scipy
    expm of the Van Loan block matrix [[-A, Qc], [0, A^T]] dt."""
    N = A.shape[0]
    M = np.zeros((2 * N, 2 * N))
    M[:N, :N] = -A
    M[:N, N:] = Qc
    M[N:, N:] = A.T
    E = scipy.linalg.expm(M * dt)
    Phi = E[N:, N:].T
    Qd = Phi @ E[:N, N:]
    return Phi, 0.5 * (Qd + Qd.T)


def reference_aided(path, sensor, assumed: dict, estimate, measurements, *, times_s, dt_s, baro,
                    earth=WGS84):
    """Propagate the joint system; return (labels, {t: P_e}, {t: P_design}) at ``times_s``.

    ``estimate``: sensor-term names (random-constant groups such as ``gyro.bias``, or a
    single random-walk / Gauss-Markov source such as ``gyro.rrw``).
    """
    T = float(path.duration_s)
    n = 9 if baro is None else 10
    truth = SourceSet(sensor, include_zero=True)
    asum = SourceSet(merged_sensor(sensor, assumed), include_zero=True)
    assert [p.label for p in truth.parameters] == [p.label for p in asum.parameters]
    P = truth.n_params
    tsig, asig = truth.sigma, asum.sigma
    est_params = {k for k, p in enumerate(truth.parameters) if p.source in estimate and p.kind == "input"}
    inputs = [k for k, p in enumerate(truth.parameters) if p.kind == "input" and (tsig[k] > 0 or k in est_params)]
    initials = [k for k, p in enumerate(truth.parameters) if p.kind == "initial"]

    # ---- filter states -------------------------------------------------------------
    labels = ["phi_n", "phi_e", "phi_d", "dv_n", "dv_e", "dv_d", "dlat", "dlon", "dh"] + (["baro_ac"] if n == 10
                                                                                          else [])
    f_const = []  # (filter row, truth param index, assumed sigma)
    f_noise = []  # (filter rows, truth noise index, assumed NoiseSource)
    row = n
    for name in estimate:
        idx = [k for k, p in enumerate(truth.parameters) if p.source == name and p.kind == "input"]
        if idx:
            for k in idx:
                f_const.append((row, k, asig[k]))
                labels.append(truth.parameters[k].label)
                row += 1
            continue
        j = [i for i, s in enumerate(truth.noise) if s.source == name]
        a = [s for s in asum.noise if s.source == name]
        assert len(j) == 1 and len(a) == 1 and a[0].model != "white", name
        r = len(truth.noise[j[0]].channels)
        f_noise.append((list(range(row, row + r)), j[0], a[0]))
        labels += [f"{name}.{'h' if c == 6 else AXES[c % 3]}" for c in truth.noise[j[0]].channels]
        row += r
    nf = row

    # ---- joint state layout ----------------------------------------------------------
    ix = np.arange(n)
    ip = {k: n + i for i, k in enumerate(inputs)}
    o = n + len(inputs)
    shaping = {}
    for j, src in enumerate(truth.noise):
        if src.model != "white":
            shaping[j] = np.arange(o, o + len(src.channels))
            o += len(src.channels)
    igm = {}
    for i, m in enumerate(measurements):
        if m.tau_s is not None:
            igm[i] = np.arange(o, o + 3)
            o += 3
    iz = np.arange(o, o + nf)
    N = o + nf

    # ---- initial covariances -------------------------------------------------------------
    ref0 = path.evaluate(np.array([0.0]))
    lat0, h0, C0, e0 = float(ref0.lat_rad[0]), float(ref0.h_m[0]), ref0.C_nb[0], ref0.euler_rad[0]
    X0 = truth.initial_state(lat0, h0, C0, e0, n, earth=earth)
    PY = np.zeros((N, N))
    PY[:n, :n] = (X0[:, initials] * tsig[initials] ** 2) @ X0[:, initials].T
    for k, r in ip.items():
        PY[r, r] = tsig[k] ** 2
    for j, r in shaping.items():
        if truth.noise[j].model == "gauss-markov":
            PY[r, r] = truth.noise[j].sigma ** 2
    for i, r in igm.items():
        PY[r, r] = measurements[i].sigma ** 2
    X0a = asum.initial_state(lat0, h0, C0, e0, n, earth=earth)
    Pf = np.zeros((nf, nf))
    Pf[:n, :n] = (X0a[:, initials] * asig[initials] ** 2) @ X0a[:, initials].T
    for r, k, s in f_const:
        Pf[r, r] = s ** 2
    for rows, j, a in f_noise:
        if a.model == "gauss-markov":
            Pf[rows, rows] = a.sigma ** 2

    # ---- error map e = M Y ---------------------------------------------------------------
    Me = np.zeros((nf, N))
    Me[:n, :n] = np.eye(n)
    for r, k, _ in f_const:
        Me[r, ip[k]] = 1.0
    for rows, j, _ in f_noise:
        Me[rows, shaping[j]] = 1.0
    Me[:, iz] -= np.eye(nf)

    # ---- grid and events -----------------------------------------------------------------
    grid = np.arange(0.0, T + 0.5 * dt_s, dt_s)
    grid = grid[grid <= T + 1e-9]

    def on_grid(t):
        k = int(np.rint(t / dt_s))
        assert abs(grid[k] - t) < 1e-9, f"time {t} is not on the {dt_s} s grid"
        return k

    due: dict[int, list] = {}
    for i, m in enumerate(measurements):
        for t in m.times:
            due.setdefault(on_grid(t), []).append(i)
    want = {on_grid(t): float(t) for t in times_s}
    out_e, out_d = {}, {}

    ref_grid = path.evaluate(grid)

    def update(k):
        nonlocal PY, Pf
        for i in due.get(k, ()):
            m = measurements[i]
            Hn = _H_nav(m.kind, ref_grid, k, n, earth)
            Hf = np.zeros((3, nf))
            Hf[:, :n] = Hn
            Ra = np.diag(m.sigma_assumed ** 2)
            S = Hf @ Pf @ Hf.T + Ra
            K = np.linalg.solve(S, Hf @ Pf).T
            A = np.eye(nf) - K @ Hf
            Pf = A @ Pf @ A.T + K @ Ra @ K.T
            Pf = 0.5 * (Pf + Pf.T)
            Tm = np.eye(N)
            Tm[np.ix_(iz, iz)] = A
            Tm[np.ix_(iz, ix)] = K @ Hn
            if m.tau_s is not None:
                Tm[np.ix_(iz, igm[i])] = K
                PY = Tm @ PY @ Tm.T
            else:
                Kz = np.zeros((N, 3))
                Kz[iz] = K
                PY = Tm @ PY @ Tm.T + Kz @ np.diag(m.sigma ** 2) @ Kz.T
            PY = 0.5 * (PY + PY.T)

    def record(k):
        if k in want:
            out_e[want[k]] = Me @ PY @ Me.T
            out_d[want[k]] = Pf.copy()

    # the model at every step's midpoint
    mid = path.evaluate(0.5 * (grid[:-1] + grid[1:]))
    f_b, w_b = inverse_mechanization(mid, earth=earth)
    Fs = F_matrix(mid.lat_rad, mid.h_m, mid.v_n, specific_force_n(mid, earth=earth), earth=earth, baro=baro)
    Gs = G_matrix(mid.C_nb, baro=baro)
    GBs = Gs @ truth.coupling(w_b, f_b)  # (K, n, P)

    update(0)
    record(0)
    for k in range(len(grid) - 1):
        dt = grid[k + 1] - grid[k]
        F, G, GB = Fs[k], Gs[k], GBs[k]
        # joint truth + estimate model
        A = np.zeros((N, N))
        Qc = np.zeros((N, N))
        A[:n, :n] = F
        for k_, r in ip.items():
            A[:n, r] = GB[:, k_]
        for j, src in enumerate(truth.noise):
            Gj = G[:, list(src.channels)]
            if src.model == "white":
                Qc[:n, :n] += Gj @ np.diag(src.q) @ Gj.T
                continue
            r = shaping[j]
            A[:n, r] = Gj
            if src.model == "gauss-markov":
                A[r, r] = -1.0 / src.tau_s
            Qc[r, r] = src.q
        for i, r in igm.items():
            tau, s = measurements[i].tau_s, measurements[i].sigma
            A[r, r] = -1.0 / tau
            Qc[r, r] = 2.0 * s ** 2 / tau
        # the filter's own model
        Ff = np.zeros((nf, nf))
        Qf = np.zeros((nf, nf))
        Ff[:n, :n] = F
        for src in asum.noise:
            if src.model == "white":
                Gj = G[:, list(src.channels)]
                Qf[:n, :n] += Gj @ np.diag(src.q) @ Gj.T
        for r, k_, _ in f_const:
            Ff[:n, r] = GB[:, k_]
        for rows, j, a in f_noise:
            Ff[:n, rows] = G[:, list(a.channels)]
            if a.model == "gauss-markov":
                Ff[rows, rows] = -1.0 / a.tau_s
            Qf[rows, rows] = a.q
        A[np.ix_(iz, iz)] = Ff
        PhiY, QdY = expm_van_loan(A, Qc, dt)
        PY = PhiY @ PY @ PhiY.T + QdY
        PY = 0.5 * (PY + PY.T)
        # the design covariance: the filter's own Van Loan (its Qc differs from the truth's)
        Phif, Qdf = expm_van_loan(Ff, Qf, dt)
        Pf = Phif @ Pf @ Phif.T + Qdf
        Pf = 0.5 * (Pf + Pf.T)
        update(k + 1)
        record(k + 1)
    return labels, out_e, out_d
