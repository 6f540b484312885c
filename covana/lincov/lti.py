"""Time-invariant linear recursions: the maps of many identical steps, and their histories.

An output interval of m identical model steps at rest maps the sensitivities and every noise
source's covariance by the same affine map each time: x -> A x + b (sensitivities) and
P -> M P M^T + Q (covariances).  :func:`power` composes the m-fold map by squaring;
:func:`column_history` and :func:`covariance_history` walk K intervals by doubling (log2 K
batched products instead of K dependent steps); :func:`rest_noise_total` sums the noise
sources' covariances without forming each (the structured blocks of
`covana.lincov.recursion`).  Used by `covana.lincov.propagate` for the general loop's runs of
identical steps and for the history at rest (issue 17).
"""

from __future__ import annotations

import numpy as np

from covana.lincov.recursion import congruence_history


def affine_step(A, x, d):
    """x -> A x + d (the sensitivity recursion)."""
    return A @ x + d


def covariance_step(A, x, d):
    """P -> A P A^T + d (the covariance recursion)."""
    return A @ x @ np.swapaxes(A, -1, -2) + d


def power(Phi, D, m: int, step):
    """The map x -> step(Phi, x, D) applied m times, as one map (A, b), by squaring."""
    A = np.broadcast_to(np.eye(Phi.shape[-1]), Phi.shape).copy()
    b = np.zeros_like(D)
    Pb, Db = Phi, D
    while m:
        if m & 1:
            A, b = Pb @ A, step(Pb, b, Db)
        m >>= 1
        if m:
            Pb, Db = Pb @ Pb, step(Pb, Db, Db)
    return A, b


#: Largest m n k of one matrix product in the history at rest: OpenBLAS runs a product
#: below 2^18 multiply-adds on one thread and spreads larger ones over its threads, which
#: made these thin, memory-bound products 5 to 20 times slower on a loaded 2-core machine
#: (measured for issue 17); the products are cut into row blocks below it.
_GEMM_MNK = 2**18


def _matmul_rows(X, W, out):
    """out = X @ W for a 2-D X (rows, k) and W (k, n), in row blocks of fewer than
    `_GEMM_MNK` multiply-adds (``out`` may be a strided view)."""
    rows = max(1, _GEMM_MNK // max(1, W.shape[0] * W.shape[1]))
    for a in range(0, X.shape[0], rows):
        np.matmul(X[a:a + rows], W, out=out[a:a + rows])
    return out


def column_history(Mt, d, z0, K: int):
    """Rows z_c(0 .. K) of z_c(k + 1) = M_c z_c(k) + d_c for a stack of columns c, written
    as rows (z^T <- z^T M_c^T + d_c^T; Mt (R, m, m) holds the M_c^T, d and z0 (R, m)),
    shape (R, K + 1, m).

    By doubling: z_{j+B} = M^B z_j + c_B for j < B, c_B = sum_{i<B} M^i d, with
    (M^{2B}, c_{2B}) = (M^B M^B, M^B c_B + c_B) as in :func:`power`: log2(K) levels of
    one batched product each, instead of K dependent steps."""
    R, m = z0.shape
    out = np.empty((R, K + 1, m))
    out[:, 0] = z0
    Mb, db = Mt, d[:, None, :]
    B = 1
    while B <= K:
        nb = min(B, K + 1 - B)
        blk = out[:, B:B + nb]
        for c in range(R):
            _matmul_rows(out[c, :nb], Mb[c], blk[c])
        blk += db
        if 2 * B <= K:
            Mb, db = Mb @ Mb, db @ Mb + db
        B *= 2
    return out


def covariance_history(M, Q, P0, K: int):
    """P_0 .. P_K of P_{k+1} = M P_k M^T + Q (symmetric Q, P0), shape (K + 1, m, m), by
    doubling as :func:`column_history` (P_{j+B} = M^B P_j M^{B T} + W_B); each level's M^B P M^{B T} is two matrix
    products over the whole block (P M^T, then (P M^T)^T M^T = M P M^T), symmetrised."""
    m = M.shape[0]
    out = np.empty((K + 1, m, m))
    out[0] = P0
    Mb, Qb = M, Q
    B = 1
    while B <= K:
        nb = min(B, K + 1 - B)
        X = _matmul_rows(out[:nb].reshape(nb * m, m), Mb.T, np.empty((nb * m, m))).reshape(nb, m, m)
        Y = _matmul_rows(np.swapaxes(X, 1, 2).reshape(nb * m, m), Mb.T, np.empty((nb * m, m))).reshape(nb, m, m)
        out[B:B + nb] = 0.5 * (Y + np.swapaxes(Y, 1, 2)) + Qb
        if 2 * B <= K:
            Mb, Qb = Mb @ Mb, covariance_step(Mb, Qb, Qb)
        B *= 2
    return out


def rest_maps(noise, Phia, Qda, n: int, m: int):
    """Each noise source's map over an output interval of m identical model steps:
    (M, Q) of P -> M P M^T + Q, over its own states (n, or n + r with its filter states)."""
    maps = []
    for j, src in enumerate(noise):
        na = n + (0 if src.model == "white" else src.n_states)
        M, Q = power(Phia[j, :na, :na], Qda[j, :na, :na], m, covariance_step)
        maps.append((M, 0.5 * (Q + Q.T)))
    return maps


def rest_noise_total(noise, maps, P0, K: int):
    """sum_j P_j at the K + 1 output times, (K + 1, n, n), without forming each P_j.

    A source with filter states e (r channels, one scale a = exp(-beta h) of the interval
    for all of them) has M = [[Phi, Gamma], [0, a I]], and its blocks obey (as in
    `covana.lincov.recursion`)::

        Pxx' = Phi Pxx Phi^T + U Gamma^T + Gamma U^T + Qxx,   U = Phi Pxe + Gamma Pee / 2
        Pxe' = a (Phi Pxe + Gamma Pee) + Qxe,                  Pee' = a^2 Pee + Qee

    Pxe and Pee are column by column an affine recursion of their own (doubled over all
    times at once), and the sum of the Pxx over the sources is then one recursion
    N' = Phi N Phi^T + sum_j (U_j Gamma_j^T + Gamma_j U_j^T + Qxx_j) of n x n matrices.
    Phi is the INS block of every source's M: the same step exponential of F, and the same
    m-th power (a source's Van Loan block gives it, not the sensitivities' exponential, which
    may differ in the last digits: the sum stays that of the per-source P_j).
    """
    n = P0.shape[1] - 3
    Phi = maps[0][0][:n, :n]
    Qxx = np.zeros((n, n))
    Mt, d, z0, G = [], [], [], []
    for j, (src, (M, Q)) in enumerate(zip(noise, maps)):
        Qxx += Q[:n, :n]
        if src.model == "white":
            continue
        a = M[n, n]
        for c in range(src.n_states):
            Mc = np.zeros((n + 1, n + 1))
            Mc[:n, :n] = a * M[:n, :n]
            Mc[:n, n] = a * M[:n, n + c]
            Mc[n, n] = a * a
            Mt.append(Mc.T)
            d.append(np.append(Q[:n, n + c], Q[n + c, n + c]))
            z0.append(np.append(np.zeros(n), P0[j, n + c, n + c]))
            G.append(M[:n, n + c])
    if G:
        Z = column_history(np.array(Mt), np.array(d), np.array(z0), K - 1)  # (R, K, n + 1): [Pxe_c, Pee_c]
        G = np.array(G)  # (R, n): gamma_c, the columns of the sources' Gamma
        R = len(G)
        # sum_c (U_c gamma_c^T + gamma_c U_c^T) = Phi E + E^T Phi^T + D, with E = sum_c Pxe_c gamma_c^T
        # and D = sum_c Pee_c gamma_c gamma_c^T: E and D are products over the columns c (E's
        # rows are those of Z: the last, sum_c Pee_c gamma_c, goes unused), Phi E is formed
        # in the compiled recursion
        E = _matmul_rows(Z.reshape(R, K * (n + 1)).T, G, np.empty((K * (n + 1), n))).reshape(K, n + 1, n)[:, :n]
        GG = (G[:, :, None] * G[:, None, :]).reshape(R, n * n)
        D = _matmul_rows(Z[:, :, n].T, GG, np.empty((K, n * n))).reshape(K, n, n)
        D += Qxx
    else:
        E = np.zeros((K, n, n))
        D = np.broadcast_to(Qxx, (K, n, n))
    out = np.empty((K + 1, n, n))
    out[0] = 0.0
    congruence_history(np.ascontiguousarray(Phi), np.ascontiguousarray(E), np.ascontiguousarray(D), out)
    return out


def rest_noise_sources(noise, maps, P0, n: int, K: int):
    """Each source's P_j at the K + 1 output times, (K + 1, J, n, n)."""
    out = np.empty((K + 1, len(noise), n, n))
    for j, (M, Q) in enumerate(maps):
        na = M.shape[0]
        out[:, j] = covariance_history(M, Q, P0[j, :na, :na], K)[:, :n, :n]
    return out
