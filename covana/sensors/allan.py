"""Allan variance of the sensor noise terms, in closed form, and the flicker approximation.

All quantities are SI: tau and the correlation times in s; a gyro term in rad/s (its
density in rad/s/sqrt(Hz) = rad/sqrt(s)), an accelerometer term in m/s^2. The Allan
variance (AVAR) of a rate signal y over clusters of length T is

    AVAR(T) = 4 * integral_0^inf S(f) sin^4(pi f T) / (pi f T)^2 df,

with S the two-sided power spectral density (its integral over all f is the variance;
IEEE Std 952-1997, annex C). The closed
forms below are the textbook ones (IEEE Std 952, El-Sheimy, Hou & Niu 2008):

* white noise, density N:             AVAR = N^2 / T;
* random walk, driving density K:     AVAR = K^2 T / 3;
* first-order Gauss-Markov, steady-state sigma and correlation time tau_c, x = T / tau_c:
  AVAR = sigma^2 / x^2 * (2 x - 3 + 4 e^-x - e^-2x);
* flicker (bias instability B):       ADEV floor sqrt(2 ln 2 / pi) B = 0.664 B;
* turn-on bias (a random constant):   AVAR = 0;
* quantization, step Q (angle or velocity): AVAR = 3 Q^2 / T^2.

Flicker noise is not finite-dimensional; :func:`flicker_terms` replaces it by a few
first-order Gauss-Markov processes whose summed Allan deviation stays within 2.0 % of
the floor over the default band (1 s to 1e4 s) and within 3 % over any band (2.98 % at
worst, for a band of 1 s to 200 s: the error depends only on the band's ratio; measured
over ratios from 10 to 1e8).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
from scipy.optimize import nnls

from covana.errors import CovanaTypeError, CovanaValueError

FLICKER_FACTOR = math.sqrt(2.0 * math.log(2.0) / math.pi)
"""ADEV floor of flicker noise per unit bias instability B: sqrt(2 ln 2 / pi) = 0.6643."""

DEFAULT_FLICKER_BAND_S = (1.0, 1e4)
"""Default band (s) over which the flicker approximation holds the floor."""

FLICKER_TOLERANCE = 0.03
"""Relative ADEV error the flicker approximation keeps over any band (measured 2.98 % at worst,
2.0 % over the default band; issue 10 asked for 10 %)."""

_TERMS_PER_DECADE = 1
_GM_PEAK_RATIO = 2.0  # a GM term's ADEV peaks near T = 1.89 tau_c: centre the taus on the band / 2
_FIT_POINTS = 200


def _finite_float(name: str, value, *, low: float | None = None, low_open: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise CovanaTypeError(f"{name}: expected a real number, found {value!r}") from None
    if not math.isfinite(v):
        raise CovanaValueError(f"{name}: expected a finite number, found {v!r}")
    if low is not None and (v <= low if low_open else v < low):
        op = ">" if low_open else ">="
        raise CovanaValueError(f"{name}: expected {op} {low:g}, found {v:g}")
    return v


def _tau_array(tau_s) -> np.ndarray:
    try:
        t = np.asarray(tau_s, dtype=float)
    except (TypeError, ValueError):
        raise CovanaTypeError(f"tau_s: expected real numbers, found {tau_s!r}") from None
    if not np.all(np.isfinite(t)) or np.any(t <= 0.0):
        bad = t[~(np.isfinite(t) & (t > 0.0))].ravel()[0]
        raise CovanaValueError(f"tau_s: expected finite values > 0 s, found {bad!r}")
    return t


def avar_white(density, tau_s) -> np.ndarray:
    """AVAR of white noise of density ``density`` (SI per sqrt(Hz)): N^2 / tau."""
    n = _finite_float("density", density, low=0.0)
    t = _tau_array(tau_s)
    return n * n / t


def avar_random_walk(density, tau_s) -> np.ndarray:
    """AVAR of a random walk driven by white noise of density K (SI per sqrt(s)): K^2 tau / 3."""
    k = _finite_float("density", density, low=0.0)
    t = _tau_array(tau_s)
    return k * k * t / 3.0


def avar_gauss_markov(sigma, tau_c_s, tau_s) -> np.ndarray:
    """AVAR of a first-order Gauss-Markov process (steady-state ``sigma``, correlation ``tau_c_s``).

    ``sigma^2 / x^2 (2 x - 3 + 4 e^-x - e^-2x)`` with ``x = tau / tau_c``; for small x
    (below 1e-3) the series ``sigma^2 x (2/3 - x/2)`` avoids the cancellation.
    Limits: ``sigma^2 * 2 tau / (3 tau_c)`` (random walk of density
    sigma sqrt(2/tau_c)) for tau << tau_c, ``2 sigma^2 tau_c / tau`` (white of density
    sigma sqrt(2 tau_c)) for tau >> tau_c.
    """
    s = _finite_float("sigma", sigma, low=0.0)
    tc = _finite_float("tau_c_s", tau_c_s, low=0.0, low_open=True)
    x = _tau_array(tau_s) / tc
    with np.errstate(over="ignore", invalid="ignore"):
        full = (2.0 * x - 3.0 + 4.0 * np.exp(-x) - np.exp(-2.0 * x)) / (x * x)
    series = x * (2.0 / 3.0 - 0.5 * x)
    return s * s * np.where(x < 1e-3, series, full)


def avar_quantization(step, tau_s) -> np.ndarray:
    """AVAR of quantization noise of step Q (rad or m/s per sample): 3 Q^2 / tau^2."""
    q = _finite_float("step", step, low=0.0)
    t = _tau_array(tau_s)
    return 3.0 * q * q / (t * t)


def avar_turn_on_bias(tau_s) -> np.ndarray:
    """AVAR of a random constant: zero at every tau."""
    return np.zeros_like(_tau_array(tau_s))


def flicker_taus(band_s=DEFAULT_FLICKER_BAND_S) -> np.ndarray:
    """Correlation times (s) of the Gauss-Markov terms of :func:`flicker_terms` for a band."""
    low, high = _check_band(band_s)
    decades = math.log10(high / low)
    n = int(math.ceil(_TERMS_PER_DECADE * decades - 1e-9)) + 1
    return np.logspace(math.log10(low / _GM_PEAK_RATIO), math.log10(high / _GM_PEAK_RATIO), n)


def _check_band(band_s) -> tuple[float, float]:
    try:
        low, high = band_s
    except (TypeError, ValueError):
        raise CovanaTypeError(f"band_s: expected a pair (low_s, high_s), found {band_s!r}") from None
    low = _finite_float("band_s low", low, low=0.0, low_open=True)
    high = _finite_float("band_s high", high, low=0.0, low_open=True)
    if high < 10.0 * low:
        raise CovanaValueError(f"band_s: expected high >= 10 * low, found ({low:g}, {high:g}) s")
    return low, high


def flicker_terms(B, band_s=DEFAULT_FLICKER_BAND_S) -> tuple[tuple[float, float], ...]:
    """Gauss-Markov terms ``((sigma, tau_s), ...)`` whose summed ADEV approximates flicker noise.

    Parameters
    ----------
    B : float
        Bias instability, SI (rad/s for a gyro, m/s^2 for an accelerometer), >= 0. The
        flicker floor of the Allan deviation is ``0.664 B``.
    band_s : (float, float)
        ``(low, high)`` in s, ``0 < low``, ``high >= 10 low``: the cluster times over which
        the approximation holds the floor. The default (1 s, 1e4 s) is where a bias
        instability is read on a tactical or navigation datasheet: below about 1 s white
        noise (ARW/VRW) dominates, beyond a few hours rate random walk does, and a mission
        longer than 1e4 s is covered by the RRW term.

    Returns
    -------
    tuple of (sigma, tau_s)
        Steady-state 1-sigma (same unit as B) and correlation time (s) of each term.

    Notes
    -----
    Design: one term per decade of the band plus one (5 terms for the default band),
    correlation times log-spaced from ``low / 2`` to ``high / 2`` (a Gauss-Markov term's
    ADEV peaks at ``T = 1.89 tau_c``, so the peaks span the band). The variances are the
    non-negative least-squares fit of the summed closed-form AVAR
    (:func:`avar_gauss_markov`), relative to the floor ``(2 ln 2 / pi) B^2``, on 200
    log-spaced cluster times over the band. The worst ADEV error over the default band
    is 2.0 %, over any band 2.98 % (1 s to 200 s; issue 10 asked for 10 %). With the same spacing rule, 3 terms give
    19 % and 4 terms 4.5 % over the default band: one term per decade plus one keeps a
    five-fold margin, and more terms would add states (three per term and sensor type) to
    the covariance propagation for no visible gain. Outside the
    band the ADEV falls off (as sqrt(T) below, 1/sqrt(T) above): this is not flicker
    noise there.
    """
    b = _finite_float("B", B, low=0.0)
    taus = flicker_taus(band_s)
    low, high = _check_band(band_s)
    grid = np.logspace(math.log10(low), math.log10(high), _FIT_POINTS)
    floor = FLICKER_FACTOR ** 2
    A = np.column_stack([avar_gauss_markov(1.0, tc, grid) for tc in taus]) / floor
    w, _ = nnls(A, np.ones_like(grid))
    return tuple((b * math.sqrt(wi), float(tc)) for wi, tc in zip(w, taus))


def avar_flicker_approx(B, tau_s, band_s=DEFAULT_FLICKER_BAND_S) -> np.ndarray:
    """AVAR of the :func:`flicker_terms` approximation of bias instability B."""
    t = _tau_array(tau_s)
    out = np.zeros_like(t)
    for sigma, tc in flicker_terms(B, band_s):
        out = out + avar_gauss_markov(sigma, tc, t)
    return out


def avar_flicker(B, tau_s) -> np.ndarray:
    """The ideal flicker floor ``(2 ln 2 / pi) B^2`` at every tau (the fit's model of B)."""
    b = _finite_float("B", B, low=0.0)
    return np.full_like(_tau_array(tau_s), FLICKER_FACTOR ** 2 * b * b)


def _source_avar(src, channel_index: int, tau: np.ndarray) -> np.ndarray:
    sigma = float(np.asarray(src.sigma, dtype=float).reshape(-1)[channel_index])
    if src.model == "white":
        return avar_white(sigma, tau)
    if src.model == "random-walk":
        return avar_random_walk(sigma, tau)
    if src.model == "gauss-markov":
        if src.tau_s is None:
            raise CovanaValueError(f"{src.source}: gauss-markov source needs tau_s, found None")
        return avar_gauss_markov(sigma, src.tau_s, tau)
    raise CovanaValueError(
        f"{src.source}: model: unknown value {src.model!r}; valid choices: gauss-markov, random-walk, white")


def model_adev(noise_sources: Iterable, tau_s) -> dict[int, dict[str, np.ndarray]]:
    """Allan deviation of each term and of the total, per IMU channel.

    Parameters
    ----------
    noise_sources : iterable of covana.sensors.sources.NoiseSource
        Sources sharing one ``source`` name are one term (their AVARs add).
    tau_s : array_like
        Cluster times, s, > 0.

    Returns
    -------
    dict
        ``{channel: {term_name: adev, ..., "total": adev}}`` (SI, the unit of the
        channel: rad/s for 0-2, m/s^2 for 3-5, and so on), for every channel any source
        drives; ``total`` is the square root of the summed AVARs.
    """
    tau = _tau_array(tau_s)
    avars: dict[int, dict[str, np.ndarray]] = {}
    for src in noise_sources:
        for k, ch in enumerate(src.channels):
            per = avars.setdefault(int(ch), {})
            a = _source_avar(src, k, tau)
            per[src.source] = per.get(src.source, 0.0) + a
    out: dict[int, dict[str, np.ndarray]] = {}
    for ch, per in sorted(avars.items()):
        total = np.zeros_like(tau)
        row = {}
        for name, a in per.items():
            row[name] = np.sqrt(a)
            total = total + a
        row["total"] = np.sqrt(total)
        out[ch] = row
    return out
