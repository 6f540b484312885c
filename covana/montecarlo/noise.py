"""Exact sampling of the stochastic sensor errors at the IMU rate, in blocks of time.

White noise, random walk and first-order Gauss-Markov processes are sampled
*exactly* from their spectral density: the pair (process value, its integral
over the sample interval) is propagated with the Van Loan discretization of
its shaping filter, so the discrete variance of every increment is the
integral of the density and does not change with the sample rate (a known
trap of simulators that add sigma-per-sample noise).

The samples are drawn and filtered in blocks of time (:data:`NOISE_BLOCK_VALUES`
normal draws at a time), so a chunk's noise needs memory for one block, not
for the whole run.  The blocks are bit for bit the numbers of one draw of the
whole span: a generator's normals drawn in consecutive pieces are the same
sequence, and the shaping filter carries its state from block to block.  For a
Gauss-Markov process started in its stationary distribution the initial value
is drawn *after* every innovation of the source (the order of the original
single draw): the generator is run past the innovations once, the initial
value drawn, and then rewound to redraw them block by block.

Speed: the shaping of a block (the pair factor times the draws, the recursion
of the process value, its integral) is one compiled loop
(:func:`_shape_block`, numba), the same arithmetic in the same order as the
numpy expression and ``scipy.signal.lfilter`` of a first-order recursion it
replaces, so the numbers are unchanged bit for bit.  The campaign does not
need the values themselves, only their sum into the increments:
:func:`noise_terms` yields *additive* contributions and, for the stationary
Gauss-Markov start, draws the innovations once (not twice): the process is
linear, so its response to the initial value, ``phi^k b0``, is added after
b0 is drawn.  The draws are the same numbers in the same order; the sums
differ from :func:`noise_blocks` by round-off (the product ``phi^k`` against
k repeated multiplications: relative 1e-16 k of the b0 term).
"""

from __future__ import annotations

import numba
import numpy as np

#: Normal draws per block of a noise source's innovations (2 MiB of them).
NOISE_BLOCK_VALUES = 1 << 18


def block_bytes() -> float:
    """Peak bytes of the arrays of one block (draws, innovations, filter input and output,
    values and integrals: four times the draws)."""
    return 4.0 * 8.0 * NOISE_BLOCK_VALUES


def _shaping_discrete(model: str, tau_s, q: np.ndarray, dt: float):
    """Exact discrete joint statistics of (process value b, its integral I over a step).

    Returns phi (decay of b over a step), a = d I / d b_k, and the per-channel
    2x2 covariance of the step's innovations (w, e): b_{k+1} = phi b_k + w,
    I_k = a b_k + e.  From the Van Loan discretization of
    [b, I]' = [[-1/tau, 0], [1, 0]] [b, I] + [noise, 0].
    """
    from covana.lincov.discretize import van_loan

    inv_tau = 0.0 if model == "random-walk" else 1.0 / tau_s
    F = np.array([[-inv_tau, 0.0], [1.0, 0.0]])
    out = []
    for qi in np.atleast_1d(q):
        d = van_loan(F, dt, Qc=np.diag([qi, 0.0]))
        out.append(d.Qd[0])
    Phi = d.Phi[0]
    return Phi[0, 0], Phi[1, 0], np.array(out)


def _pair_factor(cov):
    """Per channel, L with L L^T = cov (2x2): Cholesky, or a symmetric square root when singular."""
    L = np.zeros_like(cov)
    for i, C in enumerate(cov):
        ev = np.linalg.eigvalsh(C)
        if ev.min() <= 1e-300 * max(ev.max(), 1e-300):
            # a (numerically) singular pair: fall back to a symmetric square root
            w, V = np.linalg.eigh(C)
            L[i] = V @ np.diag(np.sqrt(np.maximum(w, 0.0)))
        else:
            L[i] = np.linalg.cholesky(C)
    return L


def _spans(n: int, per: int):
    return [(k0, min(n, k0 + per)) for k0 in range(0, n, per)]


@numba.njit(cache=True, nogil=True)
def _shape_block(z, L, phi, a, prev, I_out, b_out):
    """One block of a shaped source: z (B, N, r, 2) draws, L (r, 2, 2) the pair factors,
    prev (N, r) the process value at the block's first sample (updated to its last+1).

    ``w, e = L z``; ``I_k = a b_k + e_k``, ``b_k+1 = w_k + phi b_k`` into I_out, b_out (B, N, r)."""
    B, N, r = z.shape[0], z.shape[1], z.shape[2]
    for k in range(B):
        for n in range(N):
            for i in range(r):
                z0 = z[k, n, i, 0]
                z1 = z[k, n, i, 1]
                w = L[i, 0, 0] * z0 + L[i, 0, 1] * z1
                e = L[i, 1, 0] * z0 + L[i, 1, 1] * z1
                bk = prev[n, i]
                I_out[k, n, i] = a * bk + e
                y = w + phi * bk
                b_out[k, n, i] = y
                prev[n, i] = y


def _shaping(src, dt):
    r = len(src.channels)
    q = np.broadcast_to(np.asarray(src.q, dtype=float), (r,))
    phi, a, cov = _shaping_discrete(src.model, src.tau_s, q, dt)
    return r, q, float(phi), float(a), _pair_factor(cov)


def _white(rng, r, q, K, N, dt):
    per = max(1, NOISE_BLOCK_VALUES // (N * r))
    for k0, k1 in _spans(K, per):
        yield "I", k0, rng.standard_normal((k1 - k0, N, r)) * np.sqrt(q * dt)
    for k0, k1 in _spans(K + 1, per):
        yield "b", k0, rng.standard_normal((k1 - k0, N, r)) * np.sqrt(q / dt)


def _shaped(rng, spans, N, r, phi, a, L, prev):
    """The blocks of a shaped source from the process value ``prev`` at sample 0 (updated)."""
    for k0, k1 in spans:
        z = rng.standard_normal((k1 - k0, N, r, 2))
        I_blk = np.empty((k1 - k0, N, r))
        b_blk = np.empty((k1 - k0, N, r))
        _shape_block(z, L, phi, a, prev, I_blk, b_blk)
        del z
        yield "I", k0, I_blk
        yield "b", k0 + 1, b_blk


def noise_blocks(rng, src, K: int, N: int, dt: float, *, initial: bool):
    """Sample a noise source block by block, in the order of the generator's draws.

    Yields ``(kind, k0, x)``: ``kind == "I"`` gives the integrals ``I[k0:k0 + len(x)]``
    over the steps (of the K), ``kind == "b"`` the process values ``b[k0:k0 + len(x)]``
    at the samples (of the K+1), each of shape (len, N, r).  Together they are the
    ``(b, I)`` of :func:`sample_process`.
    """
    if src.model == "white":
        r = len(src.channels)
        yield from _white(rng, r, np.broadcast_to(np.asarray(src.q, dtype=float), (r,)), K, N, dt)
        return
    r, _, phi, a, L = _shaping(src, dt)
    spans = _spans(K, max(1, NOISE_BLOCK_VALUES // (2 * N * r)))
    b0 = np.zeros((N, r))
    after = None
    if src.model == "gauss-markov" and initial:
        bits = rng.bit_generator
        start = bits.state
        for k0, k1 in spans:  # past the innovations, as one draw of them all would be
            rng.standard_normal((k1 - k0, N, r, 2))
        b0 = rng.standard_normal((N, r)) * np.broadcast_to(src.sigma, (r,))
        after = bits.state
        bits.state = start
    yield "b", 0, b0[None]
    yield from _shaped(rng, spans, N, r, phi, a, L, b0.copy())
    if after is not None:
        rng.bit_generator.state = after


def noise_terms(rng, src, K: int, N: int, dt: float, *, initial: bool, want_b: bool = True):
    """Additive contributions to a noise source's (b, I), in the order of the generator's draws.

    Yields ``(kind, k0, x)`` as :func:`noise_blocks`, but a span may be yielded more
    than once: the sum of its contributions (from zero) is the value of
    :func:`noise_blocks` (to round-off, see the module docstring), with the same
    draws.  ``want_b=False`` leaves out the contributions to b that are not
    draws themselves (the response to the initial value), for a consumer that
    only needs I.
    """
    if src.model == "white" or not (src.model == "gauss-markov" and initial):
        yield from noise_blocks(rng, src, K, N, dt, initial=initial)
        return
    r, _, phi, a, L = _shaping(src, dt)
    per = max(1, NOISE_BLOCK_VALUES // (2 * N * r))
    # the innovations with b0 = 0, then b0 (drawn after them, as noise_blocks does) ...
    yield from _shaped(rng, _spans(K, per), N, r, phi, a, L, np.zeros((N, r)))
    b0 = rng.standard_normal((N, r)) * np.broadcast_to(src.sigma, (r,))
    # ... and the process's response to it: b_k += phi^k b0, I_k += a phi^k b0
    for k0, k1 in _spans(K + 1, max(1, NOISE_BLOCK_VALUES // (N * r))):
        pk = np.power(phi, np.arange(k0, k1, dtype=float))[:, None, None]
        if k0 < K:
            yield "I", k0, (a * pk[:K - k0]) * b0
        if want_b:
            yield "b", k0, pk * b0


def noise_targets(channels, dtheta, dv, h_baro):
    """Where a noise source's channels go: (kind, array (K or K+1, n, c), (its columns, the
    source's)) -- integrals of the gyro (0-2) and accelerometer (3-5) channels into the
    increments, process values of the others into the baro altitude -- one
    slice per target (a basic slice when the columns are consecutive)."""
    groups = {}
    for c_i, c in enumerate(channels):
        if c < 3:
            groups.setdefault(("I", 0), []).append((c, c_i))
        elif c < 6:
            groups.setdefault(("I", 1), []).append((c - 3, c_i))
        elif h_baro is not None:
            groups.setdefault(("b", 2), []).append((0, c_i))
    out = []
    for (kind, t), pairs in groups.items():
        arr = (dtheta, dv, None if h_baro is None else h_baro[..., None])[t]
        cols, src_cols = [p[0] for p in pairs], [p[1] for p in pairs]
        if t == 2:  # one baro column: each channel added in turn
            out += [(kind, arr, (slice(0, 1), slice(ci, ci + 1))) for ci in src_cols]
            continue
        if cols == list(range(cols[0], cols[0] + len(cols))) and \
                src_cols == list(range(src_cols[0], src_cols[0] + len(cols))):
            out.append((kind, arr, (slice(cols[0], cols[0] + len(cols)), slice(src_cols[0], src_cols[0] + len(cols)))))
        else:
            out += [(kind, arr, (slice(c, c + 1), slice(ci, ci + 1))) for c, ci in pairs]
    return out


def sample_process(rng, src, K: int, N: int, dt: float, *, initial: bool):
    """Sample a noise source: process values at the K+1 samples and integrals over the K steps.

    Returns (b, I): b (K+1, N, r) and I (K, N, r).  For white noise b is the
    white sequence a sampled measurement sees (variance q / dt) and I the
    integral over each step (variance q dt).  For a Gauss-Markov source
    ``initial`` draws b[0] from the stationary distribution (else 0); a random
    walk starts at 0.
    """
    r = len(src.channels)
    b = np.empty((K + 1, N, r))
    I = np.empty((K, N, r))
    for kind, k0, x in noise_blocks(rng, src, K, N, dt, initial=initial):
        (I if kind == "I" else b)[k0:k0 + len(x)] = x
    return b, I


__all__ = ["NOISE_BLOCK_VALUES", "block_bytes", "noise_blocks", "noise_targets", "noise_terms",
           "sample_process"]
