"""The strapdown step, written once, and its compiled loop over time.

:func:`nav_step` is the navigation-frame step of :func:`covana.nav.strapdown.navigate`
(its algorithm is described there): plain arithmetic on the state scalars, so
the same code runs uncompiled on Python floats or on numpy arrays of N
realisations (the reference path) and compiled by numba, one realisation at a
time (:func:`run_block`, the path :func:`~covana.nav.strapdown.navigate` takes).
The Earth terms are WGS-84's formulas of :mod:`covana.nav.earth` (radii of
curvature, Somigliana gravity with the second-order height correction) written
out on the ellipsoid's constants, so the compiled code needs no Python object.

:func:`run_block` integrates a block of steps for all N realisations inside
compiled code: per step the body-frame terms (:func:`body_terms`, the scalar
form of ``strapdown._body_terms``: rotation compensation, two-sample coning and
sculling, the quaternion of the coning-corrected angle), then :func:`nav_step`.
Everything is float64; without fastmath the compiled arithmetic is the
uncompiled one's up to the last bits of ``sin``/``cos``/``sqrt`` (numpy's SIMD
loops against libm), i.e. round-off.
"""

from __future__ import annotations

import numba
import numpy as np


def earth_constants(earth) -> np.ndarray:
    """The constants :func:`nav_step` takes from an Ellipsoid: [a, e2, f, m, gamma_e, k, omega_ie]."""
    return np.array([earth.a, earth.e2, earth.f, earth.m, earth.gamma_e, earth.k_somigliana, earth.omega_ie])


def _earth_terms(L, h, ec):
    # radii (earth.radii) and normal gravity (earth.gravity) at (L, h)
    a, e2, f, m, ge, ks = ec[0], ec[1], ec[2], ec[3], ec[4], ec[5]
    s2 = np.sin(L) ** 2
    w = 1.0 - e2 * s2
    sw = np.sqrt(w)
    R_E = a / sw
    R_N = a * (1.0 - e2) / (w * sw)  # w^1.5 without a pow (round-off apart)
    c1 = 2.0 / a * (1.0 + f + m - 2.0 * f * s2)
    g = ge * (1.0 + ks * s2) / sw * (1.0 - c1 * h + 3.0 * (h * h) / (a * a))
    return R_N, R_E, g


def _make_nav_step(_earth_terms):
    def nav_step(L, lam, h, vN, vE, vD, q0, q1, q2, q3, ac, a0, a1, a2, a3, ux, uy, uz, hb0, hb1,
                 dt, ec, use_baro, k1, k2, k3):
        """One navigation-frame step (the midpoint RK2 of ``navigate``'s docstring).

        State (L, lambda, h, v_n, q_nb, a_c) at t_k, the body terms q(alpha) and u
        of the step, the baro altitude at t_k and t_k+1; returns the state at t_k+1.
        ``ec`` is :func:`earth_constants`.
        """
        om = ec[6]
        hdt = 0.5 * dt
        # specific-force increment in n(k): w = C_nb(k) u  (q u q*)
        tx = 2.0 * (q2 * uz - q3 * uy)
        ty = 2.0 * (q3 * ux - q1 * uz)
        tz = 2.0 * (q1 * uy - q2 * ux)
        wN = ux + q0 * tx + q2 * tz - q3 * ty
        wE = uy + q0 * ty + q3 * tx - q1 * tz
        wD = uz + q0 * tz + q1 * ty - q2 * tx

        # -- predictor: Euler step from t_k ---------------------------------
        R_N, R_E, g = _earth_terms(L, h, ec)
        sL = np.sin(L)
        cL = np.cos(L)
        rn = R_N + h
        re = R_E + h
        oN = om * cL + vE / re                  # omega_in_n = omega_ie_n + omega_en_n
        oE = -vN / rn
        oD = -om * sL - vE * sL / (cL * re)
        cN = oN + om * cL                       # 2 omega_ie_n + omega_en_n
        cD = oD - om * sL
        xN = oN * dt
        xE = oE * dt
        xD = oD * dt
        aN = cD * vE - oE * vD                  # -(c x v) + g_n
        aE = cN * vD - cD * vN
        aD = g + oE * vN - cN * vE
        hd = -vD
        if use_baro:
            e = h - hb0
            aD = aD + k2 * e + ac
            hd = hd - k1 * e
            acm = ac + hdt * k3 * e
        else:
            acm = ac
        vNp = vN + wN - 0.5 * (xE * wD - xD * wE) + aN * dt
        vEp = vE + wE - 0.5 * (xD * wN - xN * wD) + aE * dt
        vDp = vD + wD - 0.5 * (xN * wE - xE * wN) + aD * dt
        # midpoint state
        Lm = L + hdt * vN / rn
        hm = h + hdt * hd
        vNm = 0.5 * (vN + vNp)
        vEm = 0.5 * (vE + vEp)
        vDm = 0.5 * (vD + vDp)

        # -- corrector: everything at the midpoint -----------------------------
        R_N, R_E, g = _earth_terms(Lm, hm, ec)
        sL = np.sin(Lm)
        cL = np.cos(Lm)
        rn = R_N + hm
        re = R_E + hm
        oN = om * cL + vEm / re
        oE = -vNm / rn
        oD = -om * sL - vEm * sL / (cL * re)
        cN = oN + om * cL
        cD = oD - om * sL
        xN = oN * dt
        xE = oE * dt
        xD = oD * dt
        aN = cD * vEm - oE * vDm
        aE = cN * vDm - cD * vNm
        aD = g + oE * vNm - cN * vEm
        h_loop = 0.0
        if use_baro:
            e = hm - 0.5 * (hb0 + hb1)
            aD = aD + k2 * e + acm
            ac = ac + dt * k3 * e
            h_loop = k1 * e * dt
        vN1 = vN + wN - 0.5 * (xE * wD - xD * wE) + aN * dt
        vE1 = vE + wE - 0.5 * (xD * wN - xN * wD) + aE * dt
        vD1 = vD + wD - 0.5 * (xN * wE - xE * wN) + aD * dt
        L1 = L + hdt * (vN + vN1) / rn
        lam1 = lam + hdt * (vE + vE1) / (re * cL)
        h1 = h - hdt * (vD + vD1)
        if use_baro:
            h1 = h1 - h_loop

        # -- attitude: q(-xi) * q * q(alpha) -----------------------------------------
        p0 = q0 * a0 - q1 * a1 - q2 * a2 - q3 * a3
        p1 = q0 * a1 + q1 * a0 + q2 * a3 - q3 * a2
        p2 = q0 * a2 - q1 * a3 + q2 * a0 + q3 * a1
        p3 = q0 * a3 + q1 * a2 - q2 * a1 + q3 * a0
        x2 = xN * xN + xE * xE + xD * xD
        c = 1.0 - x2 * (0.125 - x2 * (1.0 / 384.0 - x2 / 46080.0))      # cos(x/2)
        s = 0.5 - x2 * (1.0 / 48.0 - x2 * (1.0 / 3840.0 - x2 / 645120.0))  # sin(x/2)/x
        b1 = -s * xN
        b2 = -s * xE
        b3 = -s * xD
        r0 = c * p0 - b1 * p1 - b2 * p2 - b3 * p3
        r1 = c * p1 + b1 * p0 + b2 * p3 - b3 * p2
        r2 = c * p2 - b1 * p3 + b2 * p0 + b3 * p1
        r3 = c * p3 + b1 * p2 - b2 * p1 + b3 * p0
        inv = 1.0 / np.sqrt(r0 * r0 + r1 * r1 + r2 * r2 + r3 * r3)
        return (L1, lam1, h1, vN1, vE1, vD1, r0 * inv, r1 * inv, r2 * inv, r3 * inv, ac)

    return nav_step


#: The step on Python floats or numpy arrays (the reference, uncompiled).
nav_step = _make_nav_step(_earth_terms)

_earth_terms_c = numba.njit(cache=True, nogil=True, inline="always")(_earth_terms)
_nav_step_c = numba.njit(cache=True, nogil=True)(_make_nav_step(_earth_terms_c))


@numba.njit(cache=True, nogil=True)
def body_terms(tx, ty, tz, vx, vy, vz, px, py, pz, wx, wy, wz, coning, sculling):
    """q(alpha) and u of one step from its increments dtheta = t, dv = v and the
    previous ones p (dtheta), w (dv): the scalar form of ``strapdown._body_terms``."""
    th2 = tx * tx + ty * ty + tz * tz
    if th2 < 1e-4:
        a = 0.5 - th2 * (1.0 / 24.0 - th2 / 720.0)
        b = 1.0 / 6.0 - th2 * (1.0 / 120.0 - th2 / 5040.0)
    else:
        t = np.sqrt(th2)
        a = (1.0 - np.cos(t)) / (t * t)
        b = (t - np.sin(t)) / (t * t * t)
    rx = ty * vz - tz * vy
    ry = tz * vx - tx * vz
    rz = tx * vy - ty * vx
    ux = vx + a * rx + b * (ty * rz - tz * ry)
    uy = vy + a * ry + b * (tz * rx - tx * rz)
    uz = vz + a * rz + b * (tx * ry - ty * rx)
    if sculling:
        ux = ux + ((py * vz - pz * vy) + (wy * tz - wz * ty)) / 12.0
        uy = uy + ((pz * vx - px * vz) + (wz * tx - wx * tz)) / 12.0
        uz = uz + ((px * vy - py * vx) + (wx * ty - wy * tx)) / 12.0
    if coning:
        ax = tx + (py * tz - pz * ty) / 12.0
        ay = ty + (pz * tx - px * tz) / 12.0
        az = tz + (px * ty - py * tx) / 12.0
    else:
        ax, ay, az = tx, ty, tz
    ang = np.sqrt(ax * ax + ay * ay + az * az)
    half = 0.5 * ang
    k = 0.5 - ang**2 / 48.0 if ang < 1e-4 else np.sin(half) / ang
    return np.cos(half), k * ax, k * ay, k * az, ux, uy, uz


@numba.njit(cache=True, nogil=True)
def run_block(state, dth, dv, dth_prev, dv_prev, hb, use_baro, k0, stride, outs, dt, ec, k1, k2, k3,
              coning, sculling):
    """Integrate steps k0 .. k0 + B - 1 for the N realisations of ``state``.

    state : (N, 11) [L, lambda, h, vN, vE, vD, q0..q3, a_c], updated in place.
    dth, dv : (B, 1 or N, 3) the block's increments (1: shared by all);
    dth_prev, dv_prev : (1 or N, 3) the increments before the block.
    hb : (B + 1, 1 or N) baro altitude at the block's samples (unused without baro).
    outs : (lat, lon, h, a_c (n_out, N), v (n_out, N, 3), q (n_out, N, 4)); the
    state after global step k + 1 is stored at row (k + 1) // stride when
    stride divides k + 1.
    """
    lat_o, lon_o, h_o, ac_o, v_o, q_o = outs
    N = state.shape[0]
    B = dth.shape[0]
    sd = dth.shape[1] > 1
    sh = hb.shape[1] > 1
    for i in range(B):
        j = k0 + i + 1
        keep = j % stride == 0
        row = j // stride
        for n in range(N):
            m = n if sd else 0
            if i == 0:
                px, py, pz = dth_prev[m, 0], dth_prev[m, 1], dth_prev[m, 2]
                wx, wy, wz = dv_prev[m, 0], dv_prev[m, 1], dv_prev[m, 2]
            else:
                px, py, pz = dth[i - 1, m, 0], dth[i - 1, m, 1], dth[i - 1, m, 2]
                wx, wy, wz = dv[i - 1, m, 0], dv[i - 1, m, 1], dv[i - 1, m, 2]
            a0, a1, a2, a3, ux, uy, uz = body_terms(dth[i, m, 0], dth[i, m, 1], dth[i, m, 2],
                                                    dv[i, m, 0], dv[i, m, 1], dv[i, m, 2],
                                                    px, py, pz, wx, wy, wz, coning, sculling)
            if use_baro:
                mh = n if sh else 0
                hb0, hb1 = hb[i, mh], hb[i + 1, mh]
            else:
                hb0, hb1 = 0.0, 0.0
            s = state[n]
            r = _nav_step_c(s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8], s[9], s[10],
                            a0, a1, a2, a3, ux, uy, uz, hb0, hb1, dt, ec, use_baro, k1, k2, k3)
            for c in range(11):
                s[c] = r[c]
            if keep:
                lat_o[row, n] = r[0]
                lon_o[row, n] = r[1]
                h_o[row, n] = r[2]
                v_o[row, n, 0] = r[3]
                v_o[row, n, 1] = r[4]
                v_o[row, n, 2] = r[5]
                q_o[row, n, 0] = r[6]
                q_o[row, n, 1] = r[7]
                q_o[row, n, 2] = r[8]
                q_o[row, n, 3] = r[9]
                ac_o[row, n] = r[10]


__all__ = ["body_terms", "earth_constants", "nav_step", "run_block"]
