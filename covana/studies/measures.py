"""Study quantities and statistics: what a requirement or a trade ranks, from an analysis.

A study quantity is a budget quantity (:data:`covana.lincov.budget.BUDGET_QUANTITIES`)
or one of three horizontal statistics named as quantities (``cep50_m``, ``cep95_m``,
``2drms_m``); a statistic is a k-sigma, a (2)DRMS or a CEP (the study file format
is in :mod:`covana.studies.study`).  The functions here evaluate them from the
12 x 12 output covariance of an analysis, and find output times and the largest
sources of a quantity.
"""

from __future__ import annotations

import math

import numpy as np

from covana.errors import CovanaValueError, choice_error
from covana.lincov.budget import BUDGET_QUANTITIES
from covana.lincov.propagate import QUANTITIES

#: Quantities of a study: the budget quantities and three horizontal statistics.
STUDY_QUANTITIES = BUDGET_QUANTITIES + ("cep50_m", "cep95_m", "2drms_m")

#: Statistics of a requirement.
STATISTICS = ("1sigma", "2sigma", "3sigma", "drms", "2drms", "cep50", "cep95")
#: The statistics of ``horiz_m`` (1sigma is the DRMS).
HORIZONTAL_STATISTICS = ("1sigma", "drms", "2drms", "cep50", "cep95")
#: The statistics of every other quantity.
AXIS_STATISTICS = ("1sigma", "2sigma", "3sigma")
_STAT_QUANTITIES = {"cep50_m": "cep50", "cep95_m": "cep95", "2drms_m": "2drms"}

#: The conservative linear bound of each statistic: value <= KAPPA * sqrt(variance),
#: the variance being the quantity's (for horiz_m the sum of the north and east
#: variances).  Exact for the k-sigma statistics and (2)DRMS; for the CEPs the
#: worst case over the ellipticity of CEP / DRMS: the circular case for CEP50,
#: sqrt(2 ln 2) / sqrt(2) = 0.83255 (1.1774 sigma over DRMS sqrt(2) sigma),
#: the one-dimensional case for CEP95, 1.95996 (verified by tests/test_allocate.py).
KAPPA = {
    "1sigma": 1.0, "2sigma": 2.0, "3sigma": 3.0, "drms": 1.0, "2drms": 2.0,
    "cep50": math.sqrt(math.log(2.0)),
    "cep95": 1.959963984540054,
}


def quantity_unit(quantity: str) -> str:
    """The unit of a study quantity ("m", "m/s", "arcsec")."""
    if quantity.endswith("_mps"):
        return "m/s"
    if quantity.endswith("_arcsec"):
        return "arcsec"
    return "m"


# --------------------------------------------------------------------------
# statistics of the output covariance
# --------------------------------------------------------------------------

def normalise_measure(quantity: str, statistic: str | None, where: str = "quantity"):
    """(quantity, statistic) of a study quantity: ``cep95_m`` -> ("horiz_m", "cep95")."""
    if quantity not in STUDY_QUANTITIES:
        raise choice_error(where, quantity, STUDY_QUANTITIES)
    stat_key = where.rsplit(".", 1)[0] + ".statistic" if "." in where else "statistic"
    if quantity in _STAT_QUANTITIES:
        implied = _STAT_QUANTITIES[quantity]
        if statistic not in (None, implied):
            raise CovanaValueError(f"{stat_key}: {quantity} is horiz_m with statistic {implied!r}; "
                                   f"found statistic {statistic!r} (use quantity 'horiz_m')")
        return "horiz_m", implied
    statistic = "1sigma" if statistic is None else statistic
    if statistic not in STATISTICS:
        raise choice_error(stat_key, statistic, STATISTICS)
    valid = HORIZONTAL_STATISTICS if quantity == "horiz_m" else AXIS_STATISTICS
    if statistic not in valid:
        raise CovanaValueError(f"{stat_key}: statistic {statistic!r} does not apply to {quantity}; "
                               f"valid for {quantity}: {', '.join(valid)}")
    return quantity, statistic


def output_covariance(analysis, sigma=None) -> np.ndarray:
    """Covariance of the 12 QUANTITIES, (T, 12, 12) (NaN rows where undefined)."""
    P = analysis.covariance(sigma)
    return np.einsum("tqn,tnm,trm->tqr", analysis.H, P, analysis.H)


def variance_rows(quantity: str):
    """Indices of QUANTITIES whose variances add up to the quantity's variance."""
    if quantity == "horiz_m":
        return [0, 1]
    return [QUANTITIES.index(quantity)]


def statistic_value(Y, quantity: str, statistic: str) -> np.ndarray:
    """The statistic of a quantity from output covariances Y (..., 12, 12)."""
    from covana.lincov.stats import cep

    Y = np.asarray(Y, dtype=float)
    var = sum(Y[..., i, i] for i in variance_rows(quantity))
    if statistic in ("cep50", "cep95"):
        C = Y[..., 0:2, 0:2]
        out = np.full(var.shape, np.nan)
        ok = np.all(np.isfinite(C), axis=(-1, -2))
        out[ok] = cep(C[ok], 0.5 if statistic == "cep50" else 0.95)
        return out
    return KAPPA[statistic] * np.sqrt(np.maximum(var, 0.0))


def label(quantity: str, statistic: str) -> str:
    """A short column label: ``horiz_m`` / ``horiz_m cep95``."""
    return quantity if statistic == "1sigma" else f"{quantity} {statistic}"


# --------------------------------------------------------------------------
# output helpers shared by the commands
# --------------------------------------------------------------------------

def top_sources(analysis, t_index: int, quantity: str, n: int = 3, *, variances=None):
    """The n sources with the largest variance shares of a quantity at one output time.

    Returns a list of (source, percent) (budget grouping: ``gyro.bias``, ...).
    ``variances`` is :func:`covana.lincov.budget.source_variances` of the analysis,
    when already computed.
    """
    from covana.lincov.budget import source_variances

    names, var = source_variances(analysis, by="group") if variances is None else variances
    from covana.lincov.budget import budget_quantities

    v = np.nan_to_num(var[t_index, budget_quantities(analysis).index(quantity)], nan=0.0)
    total = v.sum()
    if not total > 0:
        return []
    order = np.argsort(-v, kind="stable")[:n]
    return [(names[k], float(100.0 * v[k] / total)) for k in order if v[k] > 0]


def time_index(analysis, t: float) -> int:
    """The index of an output time of an analysis (to 1e-6 s)."""
    k = int(np.argmin(np.abs(analysis.time_s - t)))
    if abs(analysis.time_s[k] - t) > 1e-6:
        raise CovanaValueError(f"time_s: {t:g} s is not an output time of the analysis")
    return k


def time_indices(analysis, times) -> np.ndarray:
    times = np.asarray(times, dtype=float)
    k = np.searchsorted(analysis.time_s, times - 1e-6)
    k = np.minimum(k, len(analysis.time_s) - 1)
    bad = np.abs(analysis.time_s[k] - times) > 1e-6
    if np.any(bad):
        raise CovanaValueError(f"time_s: {times[bad][0]:g} s is not an output time of the analysis")
    return k


__all__ = [
    "AXIS_STATISTICS", "HORIZONTAL_STATISTICS", "KAPPA", "STATISTICS", "STUDY_QUANTITIES", "label",
    "normalise_measure", "output_covariance", "quantity_unit", "statistic_value", "time_index", "time_indices",
    "top_sources", "variance_rows",
]
