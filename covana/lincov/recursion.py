"""The sequential step recursions of the covariance analysis, compiled.

Along a manoeuvring trajectory every step has its own discrete model, and
the recursions are inherently sequential: one small product per step.
numpy's per-call overhead on 10 x 10 matrices would dominate a Python loop
over 10^4-10^5 steps, so these loops are compiled with numba (``nogil``:
independent recursions run in parallel threads).

* sensitivities (and signed responses) of the random constants::

      S_{k+1} = Phi_k S_k + Psi_k <G b>_k

* the covariance of a noise source shaped by first-order filters, with the
  augmented covariance [[Pxx, Pxe], [Pxe^T, diag(Pee)]] propagated block by
  block through exp(A h) = [[Phi, Gamma], [0, alpha I]] and the Van Loan noise
  [[Qxx, Qxe], [Qxe^T, diag(Qee)]] (`covana.lincov.shaping`)::

      Y    = Phi Pxe
      Pxx' = Phi Pxx Phi^T + Y Gamma^T + Gamma Y^T + Gamma Pee Gamma^T + Qxx
      Pxe' = alpha (Y + Gamma Pee) + Qxe
      Pee' = alpha^2 Pee + Qee

  which is Phi_a P Phi_a^T + Qd_a written out for these blocks (the zero and
  diagonal blocks of Phi_a cost nothing).  A white-noise source is the case
  r = 0 (no filter states): P_{k+1} = Phi_k P_k Phi_k^T + Qd_k.

Covariances are formed on the upper triangle and mirrored, so they stay
exactly symmetric.  ``record[k]`` is the output slot of the state after step
k, or -1.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def affine_recursion(Phi, Psi, GB, gb_rows, x, record, out):  # pragma: no cover - compiled
    """S_{k+1} = Phi_k S_k + Psi_k <G b>_k for every step; x (n, P) is updated in place.

    Only the rows ``gb_rows`` of <G b> can be non-zero (the inputs drive the attitude,
    velocity and baro-loop rows), so Psi <G b> skips the others.
    """
    K, n, _ = Phi.shape
    P = x.shape[1]
    y = np.empty((n, P))
    for k in range(K):
        for i in range(n):
            for p in range(P):
                y[i, p] = 0.0
            for j in range(n):
                a = Phi[k, i, j]
                for p in range(P):
                    y[i, p] += a * x[j, p]
            for jj in range(gb_rows.size):
                j = gb_rows[jj]
                a = Psi[k, i, j]
                for p in range(P):
                    y[i, p] += a * GB[k, j, p]
        for i in range(n):
            for p in range(P):
                x[i, p] = y[i, p]
        s = record[k]
        if s >= 0:
            out[s] = x


@numba.njit(cache=True, nogil=True)
def _congruence(Phi, P, T, out):  # pragma: no cover - compiled
    """The upper triangle of out = Phi P Phi^T; T is work space."""
    n = P.shape[0]
    for i in range(n):
        for m in range(n):
            s = 0.0
            for j in range(n):
                s += Phi[i, j] * P[j, m]
            T[i, m] = s
    for i in range(n):
        for l in range(i, n):
            s = 0.0
            for m in range(n):
                s += T[i, m] * Phi[l, m]
            out[i, l] = s


@numba.njit(cache=True, nogil=True)
def shaped_covariance_recursion(Phi, Gamma, alpha, Qxx, Qxe, Qee, Pxx, Pxe, Pee, record,
                                out):  # pragma: no cover - compiled
    """The block recursion of the module docstring; Pxx, Pxe, Pee are updated in place."""
    K, n, r = Gamma.shape
    T = np.empty((n, n))
    N = np.empty((n, n))
    Y = np.empty((n, r))
    W = np.empty((n, r))
    for k in range(K):
        Ph = Phi[k]
        Ga = Gamma[k]
        for i in range(n):
            for a in range(r):
                s = 0.0
                for j in range(n):
                    s += Ph[i, j] * Pxe[j, a]
                Y[i, a] = s
                W[i, a] = s + Ga[i, a] * Pee[a]  # Y + Gamma Pee
        _congruence(Ph, Pxx, T, N)
        for i in range(n):
            for l in range(i, n):
                s = N[i, l] + Qxx[k, i, l]
                for a in range(r):
                    # Y G^T + G Y^T + G Pee G^T = W G^T + G Y^T
                    s += W[i, a] * Ga[l, a] + Ga[i, a] * Y[l, a]
                Pxx[i, l] = s
                Pxx[l, i] = s
        al = alpha[k]
        for i in range(n):
            for a in range(r):
                Pxe[i, a] = al * W[i, a] + Qxe[k, i, a]
        for a in range(r):
            Pee[a] = al * al * Pee[a] + Qee[k, a]
        s = record[k]
        if s >= 0:
            out[s] = Pxx


@numba.njit(cache=True, nogil=True)
def congruence_history(Phi, E, D, out):  # pragma: no cover - compiled
    """out[k + 1] = Phi out[k] Phi^T + Phi E[k] + (Phi E[k])^T + D[k] for k = 0 .. K - 1 (one
    constant Phi, symmetric D); out[0] holds the start.  Formed on the upper triangle and
    mirrored, so every out[k] is exactly symmetric."""
    K = D.shape[0]
    n = Phi.shape[0]
    T = np.empty((n, n))
    N = np.empty((n, n))
    X = np.empty((n, n))
    for k in range(K):
        _congruence(Phi, out[k], T, N)
        for i in range(n):
            for l in range(n):
                s = 0.0
                for j in range(n):
                    s += Phi[i, j] * E[k, j, l]
                X[i, l] = s
        for i in range(n):
            for l in range(i, n):
                s = N[i, l] + X[i, l] + X[l, i] + D[k, i, l]
                out[k + 1, i, l] = s
                out[k + 1, l, i] = s


@numba.njit(cache=True, nogil=True)
def affine_history(A, b, out):  # pragma: no cover - compiled
    """out[k + 1] = A out[k] + b for k = 0 .. K - 1 (one constant A (n, n) and b (n, P));
    out[0] holds the start.  The sensitivities of a history at rest, output to output."""
    n, P = b.shape
    for k in range(out.shape[0] - 1):
        for i in range(n):
            for p in range(P):
                out[k + 1, i, p] = b[i, p]
            for j in range(n):
                a = A[i, j]
                for p in range(P):
                    out[k + 1, i, p] += a * out[k, j, p]
