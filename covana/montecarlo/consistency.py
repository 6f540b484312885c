"""Statistics of a Monte Carlo campaign against the covariance of the same case.

:func:`compare` (per quantity and time: the sample sigma against the predicted
one with a chi-square interval, the sample mean against zero) and :func:`nees`
(the normalized estimation error squared of 3-D blocks with its chi-square
bounds).  Both read only ``result.time_s``, ``result.errors`` and
``result.n_runs`` of a :class:`covana.montecarlo.campaign.MonteCarloResult`.
"""

from __future__ import annotations

import numpy as np

from covana.errors import CovanaValueError
from covana.lincov.propagate import QUANTITIES

#: Quantity blocks of the NEES check.
NEES_BLOCKS = {
    "position": ("pos_n_m", "pos_e_m", "pos_d_m"),
    "velocity": ("vel_n_mps", "vel_e_mps", "vel_d_mps"),
    "attitude": ("phi_n_arcsec", "phi_e_arcsec", "phi_d_arcsec"),
}

#: Default confidence of each verdict.  0.999 per check keeps false alarms rare
#: across the ~40 checks of a campaign (12 quantities x 3 times + NEES).
DEFAULT_CONFIDENCE = 0.999


def _check_times(result, analysis):
    """The analysis must be at the Monte Carlo's output times."""
    if len(analysis.time_s) != len(result.time_s) or np.any(np.abs(analysis.time_s - result.time_s) > 1e-6):
        fmt = lambda t: "[" + ", ".join(f"{x:g}" for x in t) + "]"  # noqa: E731
        raise CovanaValueError(f"analysis: expected the Monte Carlo times {fmt(result.time_s)} s, "
                               f"found {fmt(analysis.time_s)} s")


def _check_confidence(confidence):
    if not 0.0 < confidence < 1.0:
        raise CovanaValueError(f"confidence: expected a value in (0, 1), found {confidence}")


def _predicted(analysis):
    """Predicted output covariance Y = H P H^T, (T, 12, 12)."""
    P = analysis.covariance()
    return np.einsum("tqn,tnm,trm->tqr", analysis.H, P, analysis.H)


def compare(result: MonteCarloResult, analysis, *, confidence: float = DEFAULT_CONFIDENCE):
    """Sample statistics of the Monte Carlo errors against the predicted covariance.

    For each quantity and time: the sample mean with its interval (under the
    predicted sigma), the sample sigma with its chi-square interval, their ratio
    to the predicted sigma with its interval, the fractions of runs inside 1, 2
    and 3 predicted sigma, and the verdict: consistent when the ratio interval
    contains 1 (the sigma-ratio test) and the mean interval contains 0, i.e.
    |sample mean| <= its bound z sigma / sqrt(n) (the mean test).

    The fractions test is reported beside them, not in ``consistent``: the count of
    runs inside k predicted sigma (k = 1, 2, 3) against its binomial interval at
    the same confidence under a normal error of the predicted sigma.  It sees the
    tails (a non-Gaussian error, such as the second-order tilt term's in the
    vertical channel) that the sigma and the mean can miss; being neither
    independent of them nor calibrated jointly with them, it describes a failure
    and leaves the verdict (and its false-alarm rate) to the two tests above.

    Parameters
    ----------
    result : MonteCarloResult
    analysis : Analysis
        The covariance analysis of the same case at the same times.
    confidence : float
        Two-sided confidence of each interval, in (0, 1).

    Returns
    -------
    pandas.DataFrame
        Columns quantity, time_s, predicted_sigma, sample_sigma, ratio,
        ratio_ci_low, ratio_ci_high, sample_mean, mean_ci_low, mean_ci_high,
        within_1sigma, within_2sigma, within_3sigma, consistent; then the
        tests one by one: ratio_consistent, mean_bound (the half-width of the
        mean interval: the bound on |sample_mean|), mean_consistent,
        within_1sigma_consistent .. within_3sigma_consistent and
        fractions_consistent (all three).
    """
    import pandas as pd
    from scipy import stats

    _check_confidence(confidence)
    _check_times(result, analysis)
    Y = _predicted(analysis)
    N = result.n_runs
    alpha = 1.0 - confidence
    lo_chi, hi_chi = stats.chi2.ppf([alpha / 2, 1 - alpha / 2], N - 1)
    z = stats.norm.ppf(1 - alpha / 2)
    p_in = 2 * stats.norm.cdf([1.0, 2.0, 3.0]) - 1  # a normal's mass inside 1, 2, 3 sigma
    count_bounds: dict = {}  # n -> the binomial acceptance interval of each count

    def counts_ok(counts, n):
        if n not in count_bounds:
            count_bounds[n] = (stats.binom.ppf(alpha / 2, n, p_in), stats.binom.isf(alpha / 2, n, p_in))
        lo, hi = count_bounds[n]
        return [bool(a <= c <= b) for c, a, b in zip(counts, lo, hi)]

    rows = []
    names = getattr(analysis, "quantities", QUANTITIES)  # an aided analysis adds its sensor terms
    for qi, q in enumerate(names):
        if q not in result.errors:
            continue
        e = result.errors[q]
        for t in range(len(result.time_s)):
            sig_p = float(np.sqrt(max(Y[t, qi, qi], 0.0))) if np.isfinite(Y[t, qi, qi]) else np.nan
            x = e[t][np.isfinite(e[t])]
            if len(x) < 2 or not np.isfinite(sig_p) or sig_p == 0.0:
                continue  # undefined (Euler angles at pitch 90 deg) or identically zero (t = 0)
            m, s = float(np.mean(x)), float(np.std(x, ddof=1))
            n = len(x)
            lo_c, hi_c = (stats.chi2.ppf([alpha / 2, 1 - alpha / 2], n - 1) if n != N else (lo_chi, hi_chi))
            r_lo, r_hi = s * np.sqrt((n - 1) / hi_c) / sig_p, s * np.sqrt((n - 1) / lo_c) / sig_p
            half = z * sig_p / np.sqrt(n)
            counts = [int(np.sum(np.abs(x) <= k * sig_p)) for k in (1, 2, 3)]
            inside = [c / n for c in counts]
            frac_ok = counts_ok(counts, n)
            ratio_ok, mean_ok = bool(r_lo <= 1.0 <= r_hi), bool(abs(m) <= half)
            rows.append((q, float(result.time_s[t]), sig_p, s, s / sig_p, r_lo, r_hi, m, m - half, m + half,
                         *inside, ratio_ok and mean_ok, ratio_ok, half, mean_ok, *frac_ok, all(frac_ok)))
    return pd.DataFrame(rows, columns=["quantity", "time_s", "predicted_sigma", "sample_sigma", "ratio",
                                       "ratio_ci_low", "ratio_ci_high", "sample_mean", "mean_ci_low",
                                       "mean_ci_high", "within_1sigma", "within_2sigma", "within_3sigma",
                                       "consistent", "ratio_consistent", "mean_bound", "mean_consistent",
                                       "within_1sigma_consistent", "within_2sigma_consistent",
                                       "within_3sigma_consistent", "fractions_consistent"])


def nees(result: MonteCarloResult, analysis, *, confidence: float = DEFAULT_CONFIDENCE):
    """Average normalized estimation error squared per block (position, velocity, attitude).

    For each run, eps = e^T Y^-1 e with Y the predicted 3x3 covariance of the
    block; N eps-bar follows chi-square with 3N degrees of freedom when the
    covariance is right, which gives the two-sided bounds.
    """
    import pandas as pd
    from scipy import stats

    _check_confidence(confidence)
    _check_times(result, analysis)
    Y = _predicted(analysis)
    N = result.n_runs
    alpha = 1.0 - confidence
    rows = []
    for block, qs in NEES_BLOCKS.items():
        idx = [QUANTITIES.index(q) for q in qs]
        d = len(idx)
        lo, hi = stats.chi2.ppf([alpha / 2, 1 - alpha / 2], d * N) / N
        for t in range(len(result.time_s)):
            Yb = Y[t][np.ix_(idx, idx)]
            if not np.all(np.isfinite(Yb)) or np.linalg.eigvalsh(Yb).min() <= 0:
                continue
            E = np.stack([result.errors[q][t] for q in qs], axis=-1)  # (N, 3)
            eps = np.einsum("ni,ij,nj->n", E, np.linalg.inv(Yb), E)
            val = float(eps.mean())
            rows.append((block, float(result.time_s[t]), val, lo, hi, bool(lo <= val <= hi)))
    return pd.DataFrame(rows, columns=["block", "time_s", "nees", "low", "high", "consistent"])


__all__ = ["DEFAULT_CONFIDENCE", "NEES_BLOCKS", "compare", "nees"]
