"""The filter's Riccati recursion: its gain and the Joseph-form update.

With the design covariance P^- before a measurement z = H z_f + v of assumed
covariance R (Maybeck 1979, eqs. 5-52 to 5-57; Gelb 1974, table 4.2-1)::

    K   = P^- H^T (H P^- H^T + R)^-1
    P^+ = (I - K H) P^- (I - K H)^T + K R K^T          (Joseph form)

The Joseph form keeps P^+ symmetric and positive semi-definite to round-off for
any gain; the propagation between measurements is P^- = Phi P^+ Phi^T + Qd.
"""

from __future__ import annotations

import numpy as np


def symmetric(P: np.ndarray) -> np.ndarray:
    """(P + P^T) / 2 over the last two axes."""
    return 0.5 * (P + np.swapaxes(P, -1, -2))


def gain(P: np.ndarray, H: np.ndarray, R: np.ndarray) -> np.ndarray:
    """The Kalman gain K = P H^T (H P H^T + R)^-1 (a solve with the innovation covariance,
    symmetric positive definite as R is)."""
    PHt = P @ H.T
    S = symmetric(H @ PHt + R)
    return np.linalg.solve(S, PHt.T).T


def joseph_update(P: np.ndarray, H: np.ndarray, R: np.ndarray, *, mask=None):
    """One measurement update of the design covariance.

    ``mask`` (n,), optional, multiplies the gain's rows: 0 on a consider state, whose
    estimate is never corrected (the Schmidt-Kalman filter; the Joseph form holds for
    any gain).

    Returns
    -------
    K : ndarray (n, m)
        The gain.
    A : ndarray (n, n)
        I - K H, the map of the estimation error through the update.
    P_plus : ndarray (n, n)
        Joseph form, symmetrized.
    """
    K = gain(P, H, R)
    if mask is not None:
        K = K * np.asarray(mask, float)[:, None]
    A = np.eye(P.shape[0]) - K @ H
    return K, A, symmetric(A @ P @ A.T + K @ R @ K.T)


def propagate(P: np.ndarray, Phi: np.ndarray, Qd: np.ndarray) -> np.ndarray:
    """P^- = Phi P Phi^T + Qd, symmetrized."""
    return symmetric(Phi @ P @ Phi.T + Qd)
