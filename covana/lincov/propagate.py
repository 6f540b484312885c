"""Covariance and deterministic error propagation along a trajectory, in one pass.

The error sources are independent, so the navigation-error covariance is the
sum of per-source covariances.  covana computes all of them in one pass:

* every random-constant parameter p (a bias, a scale-factor entry, an initial
  error, ...) gets the sensitivity S_p(t) = d(dx)/dp, which obeys
  S-dot = F S + G b_p(t) with S(0) = d dx(0)/dp.  Discretized exactly per step
  (Van Loan; the input held at its step average)::

      S_{k+1} = Phi_k S_k + Psi_k <G b>_k,     Psi_k = int_0^dt exp(F s) ds

  All parameters ride along as the columns of one matrix S (n x P), so the
  loop over time steps is one small matrix product per step.  A parameter's
  covariance is sigma_p^2 S_p S_p^T and its signed response is S_p value_p
  (the paper's figures).
* every noise source (white, random walk, Gauss-Markov) gets its own
  covariance P_j, propagated with its shaping-filter states appended and its
  own Van Loan Qd_j: P_{k+1} = Phi_k P_k Phi_k^T + Qd_k.

Two ways through the steps, both exact:

* runs of identical steps (a vehicle at rest, a steady state) are applied at
  once by repeated squaring of the step map, with the noise sources' Van Loan
  exponentials of the augmented blocks (`covana.lincov.discretize`);
* along a manoeuvre, where every step differs, the noise terms come from their
  rank-r structure (`covana.lincov.shaping`) and the recursions run step by step,
  compiled (`covana.lincov.recursion`), in worker threads while the main thread builds
  the next chunk of steps' model.

The total is P = S diag(sigma^2) S^T + sum_j P_j, exactly the covariance of
the jointly propagated system (a test proves it to round-off).
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from covana.lincov.discretize import _THREADS, van_loan
from covana.nav.earth import WGS84, Ellipsoid
from covana.lincov.error_model import BARO_STATE, INS_STATES, F_matrix, G_matrix, specific_force_n
from covana.errors import CovanaValueError
from covana.nav.imu import inverse_mechanization
from covana.nav.frames import euler_defined
from covana.lincov.recursion import affine_history, affine_recursion, shaped_covariance_recursion
from covana.lincov.lti import (affine_step, covariance_step, power, rest_maps, rest_noise_sources,
                               rest_noise_total)
from covana.lincov.shaping import shaped_noise_terms, white_noise_terms
from covana.sensors.sources import SourceSet, euler_error_matrix
from covana.units import ARCSEC

#: Output quantities, in the order of ``covana response`` columns.
QUANTITIES = (
    "pos_n_m", "pos_e_m", "pos_d_m", "vel_n_mps", "vel_e_mps", "vel_d_mps",
    "phi_n_arcsec", "phi_e_arcsec", "phi_d_arcsec", "roll_arcsec", "pitch_arcsec", "heading_arcsec",
)

#: Longest a stationary scenario is extended to by its output times (s): one year and a
#: day.  A vehicle at rest has a constant F, so any model step is exact; the covariances
#: were checked symmetric and positive semi-definite to round-off over 365 days (issue 9).
STATIONARY_MAX_S = 366 * 86400.0
#: Longest model step of a moving vehicle (s).  F is held at each step's midpoint, which
#: errs by O(dt^2): against a 0.01 s reference the flight and ballistic sigmas differ by
#: 2.5e-7 and 4.2e-6 of their size at 0.1 s (the default), 6.8e-4 and 1.1e-3 at 1 s,
#: 7.4e-3 and 2.9e-2 at 2 s (fog-910, measured when the limit was set).
MAX_MOVING_DT_S = 1.0
#: Longest model step with a baro loop, times its height gain k1 (1/s): 30 / k1 is ten
#: time constants of the triple-pole loop (1000 s for tau = 100 s).  Longer steps lose the
#: stable loop poles to round-off in the Van Loan exponentials: at rest over 6 h the sigmas
#: differ from 10 s steps by 2e-11 at 1000 s, 1e-9..1e-5 at 1800 s, 0.6..70 (garbage) at
#: 3600 s (fog-910 and nav-rlg; measured when the limit was set).  Without the loop any
#: step up to the duration agrees to 3e-9.
BARO_STEPS = 30.0
#: Longest model step of a Gauss-Markov source, in its correlation times.  A step of
#: dt / tau > ~590 sends the step exponential to scipy's expm, whose exp(+dt / tau)
#: intermediate loses all precision: on the flight at 0.1 s steps the horizontal sigma
#: was 6e119 m instead of 2.35 m at dt / tau = 592 and NaN from ~700 (measured against
#: the white-noise equivalent, which it must match to ~tau / T).  100 keeps a margin of 5.
MAX_STEPS_PER_TAU = 100.0

_CHUNK_STEPS = 2048
# output times whose scaled sensitivities Analysis.covariance forms at once
_COVARIANCE_BLOCK = 4096
# chunks with at most this many runs of identical steps are walked run by run
_MAX_RUNS = 64
_NODES = 1


def output_map(traj, n_states: int, *, earth: Ellipsoid = WGS84):
    """H(t): error state to the output quantities, shape (T, 12, n_states).

    Position in metres (dN = (R_N + h) dL, dE = (R_E + h) cos L dlambda,
    dD = -dh), velocity in m/s, phi and Euler-angle errors in arcsec
    (d euler = -E(euler) C_bn phi; undefined at pitch +-90 deg, where roll
    and heading rows are NaN).
    """
    T = len(traj.time_s)
    H = np.zeros((T, len(QUANTITIES), n_states))
    R_N, R_E = earth.radii(traj.lat_rad)
    H[:, 0, 6] = R_N + traj.h_m
    H[:, 1, 7] = (R_E + traj.h_m) * np.cos(traj.lat_rad)
    H[:, 2, 8] = -1.0
    H[:, 3:6, 3:6] = np.eye(3)
    H[:, 6:9, 0:3] = np.eye(3) / ARCSEC
    with np.errstate(all="ignore"):
        M = euler_error_matrix(traj.C_nb, traj.euler_rad) / ARCSEC
    vertical = ~euler_defined(traj.euler_rad[:, 1])
    M[vertical] = np.nan
    H[:, 9:12, 0:3] = M
    return H


@dataclass
class Analysis:
    """Result of :func:`analyse`: sensitivities and noise covariances at the output times.

    Attributes
    ----------
    time_s : ndarray (T,)
    sources : SourceSet
    S : ndarray (T, n, P)
        Sensitivity of the error state to each random-constant parameter.
    P_noise : ndarray (T, J, n, n)
        Covariance due to each noise source.
    H : ndarray (T, 12, n)
        Output map to QUANTITIES.
    states : tuple of str
    reference : Trajectory
        The reference at the output times.
    quantities : tuple of str
        The rows of H: QUANTITIES, and for an aided analysis the estimated
        sensor terms (``gyro.bias.x_deg_per_h``).
    """

    time_s: np.ndarray
    sources: SourceSet
    S: np.ndarray
    P_noise: np.ndarray
    H: np.ndarray
    states: tuple
    reference: object
    info: dict = field(default_factory=dict)
    quantities: tuple = QUANTITIES

    # -- covariance ------------------------------------------------------------
    def covariance(self, sigma=None):
        """Total error-state covariance (T, n, n); ``sigma`` overrides the parameters' 1-sigma."""
        sig = self.sources.sigma if sigma is None else np.asarray(sigma, dtype=float)
        N = self.noise_total()
        out = np.empty(N.shape)
        for a in range(0, len(out), _COVARIANCE_BLOCK):  # the scaled S one block of times at a time
            SS = self.S[a:a + _COVARIANCE_BLOCK] * sig
            np.matmul(SS, np.swapaxes(SS, 1, 2), out=out[a:a + _COVARIANCE_BLOCK])
        out += N
        return out

    def noise_total(self):
        """The covariance of all noise sources together, sum_j P_j, shape (T, n, n)."""
        return self.P_noise.sum(axis=1)

    def parameter_variances(self):
        """Output variance per unit parameter variance, shape (T, 12, P): (H S_p)^2."""
        return np.einsum("tqn,tnp->tqp", self.H, self.S) ** 2

    def noise_variances(self):
        """Output variance of each noise source, shape (T, 12, J)."""
        return np.einsum("tqn,tjnm,tqm->tqj", self.H, self.P_noise, self.H)

    def horizontal_parameter_variances(self):
        """Per-parameter variance of the horizontal radial error (north + east), (T, P)."""
        v = self.parameter_variances()
        return v[:, 0] + v[:, 1]

    def sigma(self):
        """1-sigma of every quantity at the output times, with horiz_m (DRMS) and cep50_m."""
        return self._sigma_of(self.covariance())

    def _sigma_of(self, P):
        """The sigma table of an error-state covariance stack P (T, n, n)."""
        import pandas as pd

        from covana.lincov.stats import cep

        Y = self.H @ P @ np.swapaxes(self.H, 1, 2)
        var = np.diagonal(Y, axis1=1, axis2=2)
        df = pd.DataFrame(np.sqrt(np.maximum(var, 0.0)), columns=list(self.quantities))
        df.insert(0, "time_s", self.time_s)
        df["horiz_m"] = np.sqrt(var[:, 0] + var[:, 1])
        df["cep50_m"] = cep(Y[:, 0:2, 0:2], 0.5)
        return df

    def response(self, values=None):
        """Signed deterministic error at the output times (DataFrame, QUANTITIES columns).

        ``values`` (SI, shape (P,)) default to the parameters' signed values;
        noise sources have zero mean and add nothing.
        """
        import pandas as pd

        val = self.sources.value if values is None else np.asarray(values, dtype=float)
        Y = np.einsum("tqn,tnp,p->tq", self.H, self.S, val)
        df = pd.DataFrame(Y, columns=list(self.quantities))
        df.insert(0, "time_s", self.time_s)
        return df


def is_stationary(path) -> bool:
    """True when the path never moves relative to the Earth (probed at 64 times)."""
    probe = path.evaluate(np.linspace(0.0, path.duration_s, 64))
    return not (np.any(np.abs(probe.v_n) > 1e-9) or np.any(np.abs(probe.omega_nb_b) > 1e-12))


def default_model_step(duration_s: float, *, moving: bool) -> float:
    """The default model step: 0.1 s moving, 10 s at rest, at most the duration."""
    return min(0.1 if moving else 10.0, float(duration_s))


def check_model_step(dt_s, duration_s: float, *, moving: bool, baro=None, noise=(), name: str = "dt_s") -> float:
    """A model step the discretization represents: positive, at most the scenario's
    duration, at most :data:`MAX_MOVING_DT_S` for a moving vehicle, with a baro loop at
    most :data:`BARO_STEPS` / k1 (ten time constants of the triple-pole loop), and at most
    :data:`MAX_STEPS_PER_TAU` correlation times of every Gauss-Markov source in ``noise``
    (:class:`covana.sensors.sources.NoiseSource`).

    Raises CovanaValueError naming ``name`` with the valid range and its reason.
    """
    try:
        dt = float(dt_s)
    except (TypeError, ValueError):
        raise CovanaValueError(f"{name}: expected a model step in s, found {dt_s!r}") from None
    T = float(duration_s)
    limits = [(T, f"the scenario lasts {T:g} s")]
    if moving:
        limits.append((MAX_MOVING_DT_S, f"a moving vehicle's model holds F over each step, at most "
                                        f"{MAX_MOVING_DT_S:g} s"))
    if baro is not None and baro.k1 > 0:
        limits.append((BARO_STEPS / baro.k1, f"the baro loop's discretization holds up to {BARO_STEPS:g} / k1 = "
                                             f"{BARO_STEPS / baro.k1:g} s, ten loop time constants"))
    for src in noise:
        if src.model == "gauss-markov" and src.tau_s:
            limits.append((MAX_STEPS_PER_TAU * src.tau_s,
                           f"{MAX_STEPS_PER_TAU:g} x {src.source}.tau = {src.tau_s:g} s; or model that term "
                           f"as white noise"))
    hi, why = min(limits, key=lambda x: x[0])
    if not (np.isfinite(dt) and 0.0 < dt <= hi):
        raise CovanaValueError(f"{name}: expected a model step within (0, {hi:g}] s ({why}), found {dt:g} s")
    return dt


def _check_sources(sources) -> None:
    """Finite error sources whose variances do not overflow (a 1e308 deg/h bias squares to inf)."""
    for p in sources.parameters:
        with np.errstate(over="ignore", invalid="ignore"):
            ok = np.isfinite(p.value) and np.isfinite(p.sigma) and np.isfinite(p.sigma * p.sigma)
        if not ok:
            raise CovanaValueError(f"sensor: {p.label}: expected a finite 1-sigma whose square (the variance) "
                                   f"is finite, found {p.sigma:g} (SI)")
    for src in sources.noise:
        sig = np.asarray(src.sigma, dtype=float)
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            ok = np.all(np.isfinite(sig)) and np.all(np.isfinite(src.q))
        if not ok:
            raise CovanaValueError(f"sensor: {src.source}: expected a finite sigma whose spectral density is "
                                   f"finite, found sigma {sig.tolist()} (SI)"
                                   + (f", tau {src.tau_s:g} s" if src.tau_s is not None else ""))


def _check_finite_model(F, GB, t0, sources) -> None:
    """The error model of a chunk of steps is finite, or one line says where it is not."""
    if not np.all(np.isfinite(F)):
        k = int(np.flatnonzero(~np.all(np.isfinite(F), axis=(1, 2)))[0])
        raise CovanaValueError(f"the trajectory's error model is not finite at t = {t0[k]:g} s: its position, "
                               f"velocity or specific force is outside what the linear model represents")
    if not np.all(np.isfinite(GB)):
        bad = np.flatnonzero(~np.all(np.isfinite(GB), axis=(0, 1)))
        labels = ", ".join(sources.parameters[i].label for i in sources.channel_order()[bad][:3])
        raise CovanaValueError(f"sensor: the input of {labels} is not finite along the trajectory (a value "
                               f"times the body rate or specific force overflows)")


def _check_finite_result(noise, S_out, P_out, T: float, dt_s: float) -> None:
    """A result that overflowed is refused, naming the source, rather than printed as NaN."""
    for j, src in enumerate(noise):
        if not np.all(np.isfinite(P_out[:, j])):
            tau = f", tau {src.tau_s:g} s" if src.tau_s is not None else ""
            raise CovanaValueError(f"sensor: {src.source} ({src.model}{tau}): its covariance is not finite over "
                                   f"{T:g} s at a {dt_s:g} s model step; the value is outside what the "
                                   f"discretization represents")
    if not np.all(np.isfinite(S_out)):
        raise CovanaValueError(f"the error sensitivities are not finite over {T:g} s at a {dt_s:g} s model step: "
                               f"the trajectory or the sensor values are outside what the linear model represents")


def _model_grid(duration_s: float, dt_s: float, times_s):
    grid = np.arange(0.0, duration_s + 0.5 * dt_s, dt_s)
    grid = grid[grid <= duration_s * (1 + 1e-12)]
    if duration_s - grid[-1] > 1e-9:
        grid = np.append(grid, duration_s)
    if times_s is not None:
        grid = np.union1d(grid, times_s)
    # merge points closer than 1 us (round-off of the uniform grid)
    keep = np.concatenate([[True], np.diff(grid) > 1e-6])
    return grid[keep]


def _constant_reference(ref) -> bool:
    """True when every reference sample equals the first (a vehicle at rest)."""
    return all(np.all(a == a[0]) for a in (ref.lat_rad, ref.h_m, ref.v_n, ref.a_n, ref.C_nb, ref.omega_nb_b))


def _step_averages(path, t0, t1, sources, baro, earth, order=None):
    """F, <G b> and <G> (for white noise) of each step, by Gauss-Legendre quadrature on
    `_NODES` nodes: one, the midpoint (the exponential midpoint rule, a second-order
    Magnus integrator).

    Holding F constant over a step errs by O(dt^2) (the Magnus commutator term)
    whatever the quadrature: at 0.1 s steps the flight and ballistic sigmas differ
    from a 0.005 s reference by 1.8e-7 and 4.8e-6 of their size with the midpoint,
    by 3.4e-7 and 5.4e-6 with two or three nodes (tests pin the midpoint's).
    ``order`` (parameter indices) orders the columns of <G b>; with
    `SourceSet.channel_order` each channel's columns are one block, written as a slice.
    """
    x, w = np.polynomial.legendre.leggauss(_NODES)
    w = 0.5 * w
    dt = t1 - t0
    tn = (t0[:, None] + 0.5 * (x[None, :] + 1.0) * dt[:, None]).ravel()
    ref = path.evaluate(np.clip(tn, 0.0, path.duration_s))
    K = len(t0)
    if K > 1 and _constant_reference(ref) and np.all(dt == dt[0]):
        # the vehicle is at rest (or in an exactly steady state) over the whole stack:
        # one step serves them all
        F, GB, Gm = _step_averages(path, t0[:1], t1[:1], sources, baro, earth, order)
        return (np.broadcast_to(F, (K,) + F.shape[1:]), np.broadcast_to(GB, (K,) + GB.shape[1:]),
                np.broadcast_to(Gm, (K,) + Gm.shape[1:]))
    f_b, omega_ib_b = inverse_mechanization(ref, earth=earth)
    f_n = specific_force_n(ref, earth=earth)
    N = _NODES
    F = F_matrix(ref.lat_rad, ref.h_m, ref.v_n, f_n, earth=earth, baro=baro)
    n = F.shape[-1]
    F = (w @ F.reshape(K, N, n * n)).reshape(K, n, n)
    G = G_matrix(ref.C_nb, baro=baro).reshape(K, N, n, 7)
    Gw = G * w[None, :, None, None]
    # G b_p: each input parameter drives one channel c, so G b_p = G[:, c] signal_p, and
    # G[:, c] is non-zero in a few rows only (3 for a sensor axis): work on those
    params, rows, signal = sources.coupling_columns(omega_ib_b, f_b)
    signal = signal.reshape(K, N, -1)
    P = sources.n_params
    column = np.arange(P)
    if order is not None:
        column[order] = np.arange(P)
    GB = np.zeros((K, n, P))
    for c in np.unique(rows):
        q = np.flatnonzero(rows == c)
        nz = np.flatnonzero(np.any(G[:, :, :, c] != 0.0, axis=(0, 1)))
        if nz.size == 0:
            continue  # a channel that drives nothing (the baro input without the baro loop)
        blk = np.swapaxes(Gw[:, :, nz, c], 1, 2) @ signal[:, :, q]  # (K, rows, params of c)
        cols = column[params[q]]
        if np.array_equal(cols, cols[0] + np.arange(cols.size)):  # one block of columns
            if np.array_equal(nz, nz[0] + np.arange(nz.size)):
                GB[:, nz[0]:nz[-1] + 1, cols[0]:cols[-1] + 1] = blk
            else:
                GB[:, nz, cols[0]:cols[-1] + 1] = blk
        else:
            GB[:, nz[:, None], cols[None, :]] = blk
    return F, GB, Gw.sum(axis=1)


def _noise_blocks(noise, F, Gm):
    """Augmented F and Qc of each noise source, padded to n + 3 states: (K, J, na, na)."""
    K, n, _ = F.shape
    J = len(noise)
    na = n + 3
    Fa = np.zeros((K, J, na, na))
    Qc = np.zeros((K, J, na, na))
    Fa[:, :, :n, :n] = F[:, None]
    for j, src in enumerate(noise):
        ch = list(src.channels)
        r = len(ch)
        Gj = Gm[:, :, ch]  # (K, n, r)
        if src.model == "white":
            Qc[:, j, :n, :n] = np.einsum("knr,r,kmr->knm", Gj, src.q, Gj)
        else:
            Fa[:, j, :n, n:n + r] = Gj
            if src.model == "gauss-markov":
                Fa[:, j, n + np.arange(r), n + np.arange(r)] = -1.0 / src.tau_s
            Qc[:, j, n + np.arange(r), n + np.arange(r)] = src.q
    return Fa, Qc


def _input_rows(baro):
    """The rows of <G b> that can be non-zero: those of G's non-zero entries at a
    generic attitude (G's structure; the baro column adds the loop rows)."""
    from covana.nav.frames import euler_to_dcm

    G = G_matrix(euler_to_dcm(np.array([0.3, 0.2, 0.1])), baro=baro)[0]
    return np.flatnonzero(np.any(G != 0.0, axis=1)).astype(np.int64)


def _noise_augmented(noise, F, Gm, dt, steps):
    """Phi_a and Qd_a of every noise source at the given steps, padded to n + 3 states:
    (K, J, na, na) arrays (zero elsewhere), by the Van Loan block exponential."""
    Fa, Qc = _noise_blocks(noise, F[steps], Gm[steps])
    J, na = len(noise), Fa.shape[-1]
    # one stack, source-major, so that repeated steps stay consecutive
    dn = van_loan(np.swapaxes(Fa, 0, 1).reshape(-1, na, na), np.tile(dt[steps], J),
                  Qc=np.swapaxes(Qc, 0, 1).reshape(-1, na, na))
    Phia = np.zeros((len(F), J, na, na))
    Qda = np.zeros((len(F), J, na, na))
    Phia[steps] = np.swapaxes(dn.Phi.reshape(J, -1, na, na), 0, 1)
    Qda[steps] = np.swapaxes(dn.Qd.reshape(J, -1, na, na), 0, 1)
    return Phia, Qda, dn.n_expm


class _Streams:
    """The compiled recursions of successive chunks, in worker threads.

    While the main thread builds the next chunk's model (numpy), the workers run
    the recursions of the chunks built so far (numba, without the GIL).  Each
    stream (the sensitivities; each noise source) runs its chunks in order: a task
    first does its independent work (a noise source's series), then waits for the
    stream's previous task, then runs its recursion on the shared state.  Tasks
    start in submission order, so a waited-for task has always started.
    """

    def __init__(self, n_streams: int):
        self.pool = ThreadPoolExecutor(_THREADS) if _THREADS > 1 else None
        self.last = [None] * n_streams

    def submit(self, i, recursion, prepare=None):
        prev = self.last[i]

        def run():
            x = prepare() if prepare is not None else None
            if prev is not None:
                prev.result()
            recursion(x)

        if self.pool is None:
            run()
        else:
            self.last[i] = self.pool.submit(run)

    def drain(self):
        """Wait for every submitted task (re-raising its error)."""
        for i, f in enumerate(self.last):
            if f is not None:
                self.last[i] = None
                f.result()

    def close(self):
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)


def _submit_recursions(streams, Phi, Psi, GB, gb_rows, F, Gm, dt, noise, S, Pj, record, S_out, P_out):
    """Queue every step of a chunk: S and the noise covariances Pj (padded augmented,
    (J, n+3, n+3)) are updated in place; the states after the steps with record >= 0
    go to those slots of S_out and P_out."""
    n = F.shape[1]
    GB = np.ascontiguousarray(GB)  # a copy only of a broadcast stack (a vehicle at rest)
    streams.submit(0, lambda _: affine_recursion(Phi, Psi, GB, gb_rows, S, record, S_out))
    for j, src in enumerate(noise):
        G = Gm[:, :, list(src.channels)]
        if src.model == "white":  # no filter states: the same recursion with r = 0
            def prepare(G=G, src=src):
                return white_noise_terms(F, dt, G, src.q)
        else:
            beta = 1.0 / src.tau_s if src.model == "gauss-markov" else 0.0

            def prepare(G=G, src=src, beta=beta):
                return shaped_noise_terms(F, dt, G, src.q, beta)

        def recursion(t, j=j, r=src.n_states):
            Pxx = Pj[j, :n, :n].copy()  # contiguous, writable
            Pxe = Pj[j, :n, n:n + r].copy()
            Pee = np.diagonal(Pj[j, n:n + r, n:n + r]).copy()
            shaped_covariance_recursion(Phi, t.Gamma, t.alpha, t.Qxx, t.Qxe, t.Qee, Pxx, Pxe, Pee,
                                        record, P_out[:, j])
            Pj[j, :n, :n] = Pxx
            Pj[j, :n, n:n + r] = Pxe
            Pj[j, n:n + r, :n] = Pxe.T
            Pj[j, n + np.arange(r), n + np.arange(r)] = Pee
        streams.submit(1 + j, recursion, prepare)


def _noise_P0(noise, n):
    J = len(noise)
    P0 = np.zeros((J, n + 3, n + 3))
    for j, src in enumerate(noise):
        if src.model == "gauss-markov":
            r = len(src.channels)
            P0[j, n + np.arange(r), n + np.arange(r)] = src.sigma**2
    return P0


#: A history at rest with at least this many output times, evenly spaced on a uniform
#: model grid, takes the time-invariant path (:func:`_rest_history`); fewer are walked by
#: the general loop above.
REST_HISTORY_MIN_OUTPUTS = 128


class RestAnalysis(Analysis):
    """The :class:`Analysis` of an evenly sampled history at rest (:func:`_rest_history`).

    The sum of the noise covariances is computed with the analysis (``covariance`` and
    ``sigma`` use it); the per-source ``P_noise`` (T, J, n, n), which costs J times as
    much, is formed on first access (a budget, ``noise_variances``) and kept.
    """

    @property
    def P_noise(self):
        v = self.__dict__["_P_noise"]
        if callable(v):
            v = self.__dict__["_P_noise"] = v()
        return v

    @P_noise.setter
    def P_noise(self, value):
        self.__dict__["_P_noise"] = value
        self.__dict__.pop("_noise_sum", None)

    def noise_total(self):
        v = self.__dict__.get("_noise_sum")
        return super().noise_total() if v is None else v


def _rest_plan(grid, out_idx, moving: bool):
    """m, the model steps per output interval, when the outputs are every m-th point of a
    uniform grid from 0 (at rest, at least REST_HISTORY_MIN_OUTPUTS of them); else None."""
    if moving or len(out_idx) < REST_HISTORY_MIN_OUTPUTS or out_idx[0] != 0:
        return None
    m = int(out_idx[1] - out_idx[0])
    if m < 1 or np.any(np.diff(out_idx) != m):
        return None
    steps = np.diff(grid[:out_idx[-1] + 1])
    return m if np.all(steps == steps[0]) else None


def _rest_history(path, sources, baro, earth, grid, m: int, n_out: int, order, S0, n: int, states,
                  dt_s: float, progress):
    """The analysis at n_out outputs every m steps of a uniform grid at rest.

    Every model step is the same (a constant reference), so every output interval has the
    same maps: S -> A S + b and, per noise source, P -> M P M^T + Q (the m-fold powers of
    the step's maps, by squaring as the general loop's runs are).  The outputs are then a
    time-invariant recursion of one n x n map, walked output to output in compiled code
    (the sensitivities: `covana.lincov.recursion.affine_history`; the noise sources'
    sum: :func:`rest_noise_total`) instead of by the chunked step loop.
    """
    noise = sources.noise
    K = len(grid) - 1
    F, GB, Gm = _step_averages(path, grid[0:1], grid[1:2], sources, baro, earth, order)
    _check_finite_model(F, GB, grid[0:1], sources)
    dt = grid[1:2] - grid[0:1]
    d = van_loan(F, dt, B=np.eye(n)[None])
    n_expm = d.n_expm
    A, b = power(d.Phi[0], d.Gamma[0] @ GB[0], m, affine_step)
    b_src = np.empty_like(b)
    b_src[:, order] = b  # back in the sources' order
    S = np.empty((n_out,) + S0.shape)
    S[0] = S0
    affine_history(np.ascontiguousarray(A), np.ascontiguousarray(b_src), S)
    P0 = _noise_P0(noise, n)
    J = len(noise)
    if J:
        Phia, Qda, k_expm = _noise_augmented(noise, F, Gm, dt, np.array([0]))
        n_expm += k_expm
        maps = rest_maps(noise, Phia[0], Qda[0], n, m)
        total = rest_noise_total(noise, maps, P0, n_out - 1)
    else:
        maps, total = [], np.zeros((n_out, n, n))
    if not (np.all(np.isfinite(S)) and np.all(np.isfinite(total))):
        P_out = rest_noise_sources(noise, maps, P0, n, n_out - 1)
        _check_finite_result(noise, S, P_out, float(path.duration_s), dt_s)
    if progress is not None:
        progress(K, K)
    times = grid[::m][:n_out]
    ref_out = path.evaluate(times)
    H = output_map(ref_out, n, earth=earth)
    a = RestAnalysis(time_s=times, sources=sources, S=S,
                     P_noise=lambda: rest_noise_sources(noise, maps, P0, n, n_out - 1), H=H, states=states,
                     reference=ref_out,
                     info={"n_steps": K, "n_expm": n_expm, "dt_s": dt_s, "baro": baro, "rest_history": m})
    a.__dict__["_noise_sum"] = total
    return a


def output_times(times_s, duration_s: float):
    """Sorted unique output times within the trajectory (None stays None: every step).

    Raises CovanaValueError naming ``times_s`` when empty or outside 0..duration_s."""
    if times_s is None:
        return None
    T = float(duration_s)
    times_s = np.unique(np.asarray(times_s, dtype=float).ravel())
    if times_s.size == 0:
        raise CovanaValueError("times_s: expected at least one output time")
    if times_s[0] < 0 or times_s[-1] > T * (1 + 1e-12):
        raise CovanaValueError(f"times_s: expected times within the trajectory's 0..{T:g} s, "
                               f"found {times_s[0]:g}..{times_s[-1]:g} s")
    return times_s


def default_baro(baro, path, *, earth: Ellipsoid = WGS84):
    """``"default"``: the third-order baro loop with a 100 s triple pole at the path's start."""
    if isinstance(baro, str) and baro == "default":
        from covana.nav.strapdown import BaroLoop

        return BaroLoop.at_path_start(path, 100.0, earth=earth)
    return baro


def analyse(path, sensor, *, times_s=None, dt_s: float | None = None, baro="default",
            earth: Ellipsoid = WGS84, include_zero: bool = True, progress=None) -> Analysis:
    """Propagate every error source of a sensor along a reference path, in one pass.

    Parameters
    ----------
    path : Path
        Continuous reference (``covana.nav.trajectory``).
    sensor : SensorModel or SourceSet
        The sensor error model (``covana.sensors.catalogue``).
    times_s : array_like, optional
        Output times; the model grid is refined to contain them exactly.
        Default: every model step.
    dt_s : float, optional
        Model step (s). Default 0.1 s for a moving vehicle, 10 s for a
        stationary one (exact there: constant F makes the step length free).
    baro : BaroLoop, None or "default"
        The baro-inertial loop; ``"default"`` is the third-order loop with a
        100 s triple pole at the start point; ``None`` leaves the vertical
        channel free (it diverges).
    earth : Ellipsoid
    include_zero : bool
        Keep zero-valued parameters (their sensitivities serve sweeps).
    progress : callable, optional
        ``progress(done_steps, total_steps)``.

    Returns
    -------
    Analysis
    """
    sources = sensor if isinstance(sensor, SourceSet) else SourceSet(sensor, include_zero=include_zero)
    _check_sources(sources)
    T = float(path.duration_s)
    times_s = output_times(times_s, T)
    baro = default_baro(baro, path, earth=earth)
    moving = not is_stationary(path)
    name = "dt_s"
    if dt_s is None:
        dt_s, name = default_model_step(T, moving=moving), "dt_s (the default)"
    dt_s = check_model_step(dt_s, T, moving=moving, baro=baro, noise=sources.noise, name=name)
    grid = _model_grid(T, float(dt_s), times_s)
    out_idx = np.arange(len(grid)) if times_s is None else np.searchsorted(grid, times_s - 1e-7)
    out_idx = np.minimum(out_idx, len(grid) - 1)
    is_out = np.zeros(len(grid), dtype=bool)
    is_out[out_idx] = True
    slot = np.full(len(grid), -1)
    slot[np.flatnonzero(is_out)] = np.arange(is_out.sum())

    n = 9 if baro is None else 10
    states = INS_STATES + ((BARO_STATE,) if baro is not None else ())
    ref0 = path.evaluate(np.array([0.0]))
    Pn = sources.n_params
    # the parameters in channel order inside (each channel's input columns one block),
    # back in the sources' order at the end
    order = sources.channel_order()
    gb_rows = _input_rows(baro)
    S0 = sources.initial_state(float(ref0.lat_rad[0]), float(ref0.h_m[0]), ref0.C_nb[0], ref0.euler_rad[0],
                               n, earth=earth)
    n_out = int(is_out.sum())
    m = _rest_plan(grid, out_idx, moving)
    if m is not None:  # an evenly sampled history at rest: all output intervals alike
        return _rest_history(path, sources, baro, earth, grid, m, n_out, order, S0, n, states, float(dt_s),
                             progress)
    S = S0[:, order]
    noise = sources.noise
    J = len(noise)
    Pj = _noise_P0(noise, n)
    S_out = np.zeros((n_out, n, Pn))
    P_out = np.zeros((n_out, J, n, n))

    def record(k):
        s = slot[k]
        if s >= 0:
            S_out[s] = S
            P_out[s] = Pj[:, :n, :n]

    record(0)
    n_expm = 0
    K = len(grid) - 1
    streams = _Streams(1 + J)
    try:
        for c0 in range(0, K, _CHUNK_STEPS):
            c1 = min(K, c0 + _CHUNK_STEPS)
            t0, t1 = grid[c0:c1], grid[c0 + 1:c1 + 1]
            F, GB, Gm = _step_averages(path, t0, t1, sources, baro, earth, order)
            _check_finite_model(F, GB, t0, sources)
            dt = t1 - t0
            # Phi and Psi = int exp(F s) ds from one block exponential [[F, I], [0, 0]]
            # (one thread: the other core runs the previous chunks' recursions)
            d = van_loan(F, dt, B=np.broadcast_to(np.eye(n), F.shape), threads=1 if _THREADS > 1 else None)
            n_expm += d.n_expm
            Phi, Psi = d.Phi, d.Gamma
            # Runs of identical consecutive steps (a vehicle at rest, a steady cruise) with no
            # output inside are applied at once by repeated squaring; other steps one by one.
            # Identical inputs give bit-identical discrete models (van_loan computes a
            # repeated step once), so the runs are found on the inputs.
            m = c1 - c0
            same = np.zeros(m, dtype=bool)
            same[1:] = (dt[1:] == dt[:-1]) & np.all(F[1:] == F[:-1], axis=(1, 2))
            cand = np.flatnonzero(same)  # few along a manoeuvre: compare the rest only there
            if cand.size:
                same[cand] = np.all(GB[cand] == GB[cand - 1], axis=(1, 2))
                if J:
                    same[cand] &= np.all(Gm[cand] == Gm[cand - 1], axis=(1, 2))
            brk = np.ones(m, dtype=bool)
            brk[1:] = ~same[1:] | is_out[c0 + 1:c0 + m]
            starts = np.flatnonzero(brk)
            if len(starts) <= _MAX_RUNS:
                streams.drain()  # S and Pj are needed here
                if J:
                    Phia, Qda, k_expm = _noise_augmented(noise, F, Gm, dt, starts)
                    n_expm += k_expm
                ends = np.append(starts[1:], m)
                D = Psi[starts] @ GB[starts]  # the input over each run's step
                for r, (i, e) in enumerate(zip(starts, ends)):
                    if e - i == 1:
                        S = affine_step(Phi[i], S, D[r])
                        if J:
                            Pj = covariance_step(Phia[i], Pj, Qda[i])
                    else:
                        A, b = power(Phi[i], D[r], e - i, affine_step)
                        S = affine_step(A, S, b)
                        if J:
                            A, Q = power(Phia[i], Qda[i], e - i, covariance_step)
                            Pj = covariance_step(A, Pj, Q)
                    record(c0 + e)
            else:
                # every step differs (a manoeuvring vehicle): compiled sequential recursions,
                # in worker threads while the next chunk is built
                S = np.ascontiguousarray(S)  # the same array while chunks are pending
                _submit_recursions(streams, Phi, Psi, GB, gb_rows, F, Gm, dt, noise, S, Pj, slot[c0 + 1:c1 + 1],
                                   S_out, P_out)
                n_expm += m * J
            if progress is not None:
                progress(c1, K)
        streams.drain()
    finally:
        streams.close()
    _check_finite_result(noise, S_out, P_out, T, float(dt_s))
    S_out[:, :, order] = S_out.copy()
    if J:
        P_out = 0.5 * (P_out + np.swapaxes(P_out, 2, 3))
    ref_out = path.evaluate(grid[is_out])
    H = output_map(ref_out, n, earth=earth)
    return Analysis(time_s=grid[is_out], sources=sources, S=S_out, P_noise=P_out, H=H, states=states,
                    reference=ref_out, info={"n_steps": K, "n_expm": n_expm, "dt_s": float(dt_s), "baro": baro})
