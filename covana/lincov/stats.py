"""Statistics of horizontal position errors: CEP and friends.

For a zero-mean bivariate normal horizontal error with covariance Sigma
(eigenvalues s1^2 >= s2^2), the probability of falling inside radius r is, in
units of s1 (t = r / s1, k = s2 / s1 in [0, 1]; x = t sin u along the major axis)::

    P(t) = 2 int_0^{pi/2} phi(t sin u) erf(t cos u / (sqrt(2) k)) t cos u du        (1)

with phi the standard normal density.  Its derivative, the density of the radius, is
closed form (the angular integral of the polar density is a Bessel function)::

    P'(t) = (t / k) exp(-t^2 / 2) i0e(t^2 (1 / k^2 - 1) / 4)                         (2)

(i0e the exponentially scaled I0; 2 phi(t) in the 1-D limit k = 0, t exp(-t^2 / 2)
for a circle), and so is its derivative (i1e).  The radius at probability p solves
P(t) = p by Halley's method on (1) with the exact derivatives, batched over all
covariances:

* (1) is integrated by Gauss-Legendre on 48 nodes while k / t >= 0.1.  A thinner
  ellipse puts a step of width k / t into erf near u = pi/2 that nodes do not
  resolve, so there (k / t < 0.1) the deficit from the 1-D value is integrated in
  its own variable s (y = t cos u = sqrt(2) k s), on 32 nodes over s in [0, 6]
  (erfc(6) = 2e-17)::

      P(t) = erf(t / sqrt(2)) - 4 k^2 int_0^6 phi(sqrt(t^2 - 2 k^2 s^2)) erfc(s) s / sqrt(t^2 - 2 k^2 s^2) ds

  whose 1/sqrt singularity lies beyond s = t / (sqrt(2) k) > 7.07.  The radii agree
  with independent references (tests/test_truth_cep.py) to 1e-13 s1 for p <= 0.95,
  2e-12 s1 at 0.999 and 2e-11 s1 at 0.9999 (the round-off of P near 1), over k in [0, 1].
* the start is interpolated (cubic, in v = (1 + t0) k / (k + t0), t0 the 1-D radius)
  in a table of 129 radii of the same p, solved once per p by bisection and Halley's
  method (and cached): ~1e-7 relative for 0.2 <= p <= 0.9999.  An element stops after
  a step below 1e-6 t, so its error is ~1e-18 t (cubic convergence), inside a bracket
  that a step never leaves (it bisects instead).  One evaluation of (1) for a 30-day
  history (43201 covariances) where the 60 bisection passes this replaced took 60, and
  erred by up to 9e-8 s1 for thin ellipses (issue 17).

CEP50 is r at P = 0.5, CEP95 at 0.95; DRMS = sqrt(s1^2 + s2^2), 2DRMS twice that.
"""

from __future__ import annotations

import functools

import numpy as np

from scipy.special import erf, erfc, erfinv, i0e, i1e

_SQRT2 = np.sqrt(2.0)
_PHI0 = 1.0 / np.sqrt(2.0 * np.pi)
#: Below this k / t the deficit form of (1) is used (its singularity then lies beyond s = 7.07).
_THIN = 0.1


def _rule(n, a, b):
    x, w = np.polynomial.legendre.leggauss(n)
    return a + 0.5 * (b - a) * (x + 1.0), 0.5 * (b - a) * w


_U, _WU = _rule(48, 0.0, 0.5 * np.pi)
_SIN_U, _COS_U = np.sin(_U), np.cos(_U)
_S, _WS = _rule(32, 0.0, 6.0)
_WS_ERFC = _WS * _S * erfc(_S)
#: Halley's method stops after a step below this fraction of t (the error is then ~1e-18 t).
_STEP_TOL = 1e-6
_MAX_ITER = 60
#: Largest radius searched, in s1: P(12) > 1 - 1e-32.
_T_MAX = 12.0
#: Nodes of the table of starting radii.
_TABLE_NODES = 129


def _prob(t, k):
    """P(t) of (1) for t > 0, 0 <= k <= 1 (arrays of one shape)."""
    out = np.empty_like(t)
    thin = k < _THIN * t
    wide = ~thin
    if np.any(wide):
        tw, kw = t[wide, None], k[wide, None]
        x, y = tw * _SIN_U, tw * _COS_U
        out[wide] = (2.0 * _PHI0) * ((np.exp(-0.5 * x * x) * erf(y / (_SQRT2 * kw)) * y) @ _WU)
    if np.any(thin):
        tt, kt = t[thin], k[thin]
        z2 = tt[:, None] ** 2 - 2.0 * (kt[:, None] * _S) ** 2
        z = np.sqrt(z2)
        deficit = (np.exp(-0.5 * z2) / z) @ _WS_ERFC
        out[thin] = erf(tt / _SQRT2) - 4.0 * _PHI0 * kt * kt * deficit
    return out


def _density(t, k):
    """P'(t) of (2) and its log-derivative P''/P', for t > 0, 0 <= k <= 1.

    With b = t^2 (1 / k^2 - 1) / 4: P'' / P' = 1/t - t + (2 b / t)(i1e(b) / i0e(b) - 1).  For
    b > 1e6 (k -> 0) the asymptotic series of the Bessel functions are used:
    sqrt(b) i0e(b) = (1 + 1/(8b) + 9/(128 b^2)) / sqrt(2 pi) and i1e / i0e = 1 - 1/(2b) - 1/(8 b^2),
    with t / k = 2 sqrt(b) / sqrt(1 - k^2) (errors below 1e-18).
    """
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        b = 0.25 * t * t * (1.0 / (k * k) - 1.0)
        big = b > 1e6
        bb = np.where(big, 1.0, b)  # the direct forms where b is moderate
        i0 = i0e(bb)
        f = (t / k) * np.exp(-0.5 * t * t) * i0
        slope = 1.0 / t - t + (2.0 * bb / t) * (i1e(bb) / i0 - 1.0)
        ib = np.where(big, 1.0 / b, 0.0)  # 0 for k = 0 (b = inf)
        f_big = (2.0 * _PHI0) * np.exp(-0.5 * t * t) * (1.0 + ib / 8.0 + 9.0 / 128.0 * ib * ib) / np.sqrt(1.0 - k * k)
        slope_big = -t - 0.25 * ib / t
    return np.where(big, f_big, f), np.where(big, slope_big, slope)


def _solve(k, p, t):
    """t with P(t; k) = p (arrays), by Halley's method on (1) from t, kept inside a bracket
    (a step out of it bisects instead); an element stops after a step below _STEP_TOL t,
    whose error is then ~(_STEP_TOL)^3: Halley's method converges cubically."""
    t = np.array(t, dtype=float)
    lo, hi = np.zeros_like(t), np.full_like(t, _T_MAX)
    todo = np.arange(t.size)
    for _ in range(_MAX_ITER):
        tt, kk = t[todo], k[todo]
        g = _prob(tt, kk) - p
        lo[todo] = np.where(g < 0, tt, lo[todo])
        hi[todo] = np.where(g < 0, hi[todo], tt)
        f, slope = _density(tt, kk)
        newton = g / f
        step = newton / (1.0 - 0.5 * newton * slope)
        new = tt - step
        inside = (new >= lo[todo]) & (new <= hi[todo]) & np.isfinite(new)
        new = np.where(inside, new, 0.5 * (lo[todo] + hi[todo]))
        t[todo] = new
        todo = todo[~(inside & (np.abs(step) <= _STEP_TOL * new))]
        if todo.size == 0:
            return t
    raise RuntimeError(f"cep: Halley's method did not converge for {todo.size} covariances")  # pragma: no cover


@functools.lru_cache(maxsize=16)
def _table(p):
    """Starting radii: ln t at probability p on a uniform grid of v = (k / (k + t0)) (1 + t0)
    in [0, 1], t0 the 1-D radius (the radius changes fastest near k = t0); (grid, ln t)."""
    t0 = _SQRT2 * erfinv(p)
    v = np.linspace(0.0, 1.0, _TABLE_NODES)
    vm = v / (1.0 + t0)
    k = np.minimum(t0 * vm / (1.0 - vm), 1.0)
    k[-1] = 1.0
    lo, hi = np.zeros_like(k), np.full_like(k, _T_MAX)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        below = _prob(mid, k) < p
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    return t0, np.log(_solve(k, p, 0.5 * (lo + hi)))


def _start(k, p):
    """The radius at k by cubic Lagrange interpolation in _table(p) (~1e-7 relative for
    0.2 <= p <= 0.9999)."""
    t0, y = _table(p)
    n = y.size
    x = (k / (k + t0)) * (1.0 + t0) * (n - 1)
    i = np.clip(np.floor(x).astype(int) - 1, 0, n - 4)
    s = x - i
    return np.exp(-(s - 1) * (s - 2) * (s - 3) / 6 * y[i] + s * (s - 2) * (s - 3) / 2 * y[i + 1]
                  - s * (s - 1) * (s - 3) / 2 * y[i + 2] + s * (s - 1) * (s - 2) / 6 * y[i + 3])


def cep(cov2, p: float = 0.5):
    """Radius containing probability p of a 2-D normal error, shape (...).

    Parameters
    ----------
    cov2 : array_like, shape (..., 2, 2)
        Horizontal (north, east) covariance in m^2.
    p : float
        Containment probability, 0 < p < 1 (0.5 for CEP, 0.95 for R95).
    """
    if not 0.0 < p < 1.0:
        from covana.errors import CovanaValueError

        raise CovanaValueError(f"p: expected a probability in (0, 1), found {p}")
    cov2 = np.asarray(cov2, dtype=float)
    shape = cov2.shape[:-2]
    C = cov2.reshape(-1, 2, 2)
    ev = np.linalg.eigvalsh(0.5 * (C + np.swapaxes(C, 1, 2)))
    s1 = np.sqrt(np.maximum(ev[:, 1], 0.0))
    s2 = np.sqrt(np.maximum(ev[:, 0], 0.0))
    out = np.zeros(len(C))
    ok = s1 > 0
    if np.any(ok):
        k = np.minimum(s2[ok] / s1[ok], 1.0)
        out[ok] = s1[ok] * _solve(k, p, _start(k, float(p)))
    return out.reshape(shape)


def drms(cov2):
    """Distance root-mean-square sqrt(trace) of a 2x2 covariance."""
    cov2 = np.asarray(cov2, dtype=float)
    return np.sqrt(np.maximum(cov2[..., 0, 0] + cov2[..., 1, 1], 0.0))
