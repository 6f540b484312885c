"""The sequential part of the aided propagation, compiled: one pass over the events of
a chunk (:mod:`covana.aided.engine` has the algebra).

Per event: the joint covariances of every source advance over the interval, the
constants' errors and the design covariance too, then each measurement due there
updates them (the gain from the design covariance; Joseph form), and an output
slot records them.  Many products of 10-30 square matrices per event: numpy's
per-call overhead would dominate a Python loop over 10^4 events.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def _sym(A):  # pragma: no cover - compiled
    return 0.5 * (A + A.T)


@numba.njit(cache=True, nogil=True)
def event_pass(Pa, D, QMt, MQMt, Qx, Phif, Qf, Uf, Pxx, Cxe, Pee, ec, Pf,
               upd_ptr, upd_meas, upd_H, upd_Hp, inst_cols, gmask, L, R, Ra, dims, slots,
               S_out, P_out, Pd_out):  # pragma: no cover - compiled
    """Advance the state over ``nc`` intervals, updating and recording at their ends.

    Shapes: Pa (nc, Jt, na, na), D (nc, Jt, nf, na), QMt (nc, Jt, na, nf), MQMt and the
    design's Phif, Qf (nc, ..., nf, nf), Qx (nc, Jt, na, na), Uf (nc, nf, P); state Pxx
    (Jt, na, na), Cxe (Jt, na, nf), Pee (Jt, nf, nf), ec (nf, P), Pf (nf, nf), updated in
    place.  Updates of interval q: u in upd_ptr[q]:upd_ptr[q+1], measurement upd_meas[u]
    with H upd_H[u] (3, nf; its first dims[i] rows) and the truth's sensitivity upd_Hp[u]
    (3, Pi) to the installation's constants the filter does not carry (ec's columns
    inst_cols); the gain's rows times gmask (nf,: 0 on consider states); L (M, Jt, 3, na),
    R (M, Jt, 3, 3) and the assumed Ra (M, 3, 3) per measurement.  slots[q] >= 0: record there.
    """
    nc = Pa.shape[0]
    Jt = Pa.shape[1]
    nf = Pf.shape[0]
    for q in range(nc):
        F = np.ascontiguousarray(Phif[q])
        Ft = np.ascontiguousarray(F.T)
        for j in range(Jt):
            A = np.ascontiguousarray(Pa[q, j])
            Dj = np.ascontiguousarray(D[q, j])
            Dt = np.ascontiguousarray(Dj.T)
            P = np.ascontiguousarray(Pxx[j])
            C = np.ascontiguousarray(Cxe[j])
            PaP = A @ P
            CF = C @ Ft
            DC = Dj @ CF
            Pee[j] = _sym(Dj @ P @ Dt + DC + DC.T + F @ np.ascontiguousarray(Pee[j]) @ Ft + MQMt[q, j])
            Cxe[j] = PaP @ Dt + A @ CF + QMt[q, j]
            Pxx[j] = _sym(PaP @ np.ascontiguousarray(A.T) + Qx[q, j])
        ec[:, :] = F @ ec + Uf[q]
        Pf[:, :] = _sym(F @ Pf @ Ft + Qf[q])
        for u in range(upd_ptr[q], upd_ptr[q + 1]):
            i = upd_meas[u]
            d = dims[i]
            H = np.ascontiguousarray(upd_H[u, :d, :])
            Rai = np.ascontiguousarray(Ra[i, :d, :d])
            PHt = Pf @ np.ascontiguousarray(H.T)
            S = _sym(H @ PHt + Rai)
            K = np.ascontiguousarray(np.linalg.solve(S, np.ascontiguousarray(PHt.T)).T)
            for r in range(nf):
                K[r, :] *= gmask[r]
            Am = np.eye(nf) - K @ H
            Amt = np.ascontiguousarray(Am.T)
            Kt = np.ascontiguousarray(K.T)
            Pf[:, :] = _sym(Am @ Pf @ Amt + K @ Rai @ Kt)
            for j in range(Jt):
                Lj = np.ascontiguousarray(L[i, j, :d, :])
                Rj = np.ascontiguousarray(R[i, j, :d, :d])
                P = np.ascontiguousarray(Pxx[j])
                C = np.ascontiguousarray(Cxe[j])
                KL = K @ Lj
                KLt = np.ascontiguousarray(KL.T)
                cross = Am @ np.ascontiguousarray(C.T) @ KLt
                Pee[j] = _sym(Am @ np.ascontiguousarray(Pee[j]) @ Amt + KL @ P @ KLt + cross + cross.T
                              + K @ Rj @ Kt)
                Cxe[j] = C @ Amt + P @ KLt
            ec[:, :] = Am @ ec
            for c in range(inst_cols.shape[0]):
                Hc = np.ascontiguousarray(upd_Hp[u, :d, c])
                ec[:, inst_cols[c]] -= K @ Hc
        s = slots[q]
        if s >= 0:
            S_out[s] = ec
            P_out[s] = Pee
            Pd_out[s] = Pf
