"""Fitting datasheet noise terms to the Allan deviation of a static IMU log.

A static log (CSV) is read by :func:`read_log`, its overlapping Allan deviation is
computed with allantools (:func:`log_adev`), and :func:`fit_adev` fits, per axis, the
Allan variance as a sum of the terms' closed forms (:mod:`covana.sensors.allan`):

    AVAR(tau) = N^2 / tau + (0.664 B)^2 + K^2 tau / 3

(white noise N = ARW / VRW, the flicker floor of the bias instability B, random walk K =
RRW / acceleration random walk). The model is linear in the coefficients
``c = (N^2, (0.664 B)^2, K^2 / 3)``, so the fit is a non-negative weighted least squares
of the estimated AVAR, iterated so that the weights come from the model (not from the
noisy data, which would bias the fit low): the variance of the AVAR at a cluster time
``tau = m dt`` is taken as ``2 AVAR^2 / nu`` with ``nu`` its equivalent degrees of
freedom (Greenhall's, for the overlapping estimator and the noise type the log shows
there). At that fixed point the fit is the maximum-likelihood one for chi-square
distributed AVARs, so the long taus with few degrees of freedom count for little but
are not dropped: every octave tau up to a third of the log with at least
:data:`MIN_EDF` degrees of freedom is fitted (:data:`CLUSTERS_MIN`). The 95 % interval of each coefficient is
``c +- 1.96 f sqrt(cov)`` from the weighted normal equations, with ``f`` =
:data:`INTERVAL_INFLATION` for the correlation of neighbouring octave points, clipped at
zero and mapped to the parameter (square roots). A term whose
coefficient's 95 % interval reaches zero is *not resolved* by the log (typically
the random walk of a log too short to reach past the flicker floor): it gets no value,
only an upper bound, and is not written to the sensor file. The reduced chi-square of
the fit is reported; above :data:`CHI2_RED_LIMIT` the model does not describe the data
(a term missing from ``terms``, or a process the closed forms do not hold) and the fit
is flagged.

With ``gauss_markov`` in the terms, one first-order Gauss-Markov term (sigma^2 times its
closed form) is added; its correlation time is scanned on a log grid (the model is not
linear in it) and the intervals are profile intervals over the times the data do not
reject. It is written to the sensor file as one ``gauss_markov`` entry per axis.

The log's columns: ``time_s`` (uniform), and any of ``wx_radps, wy_radps, wz_radps``
(gyro rate), ``fx_mps2, fy_mps2, fz_mps2`` (specific force), or the increments
``dtheta_x_rad ...`` / ``dv_x_mps ...`` over each sample interval (divided by dt). Other
columns are ignored.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from covana.errors import CovanaTypeError, CovanaValueError
from covana.sensors.allan import FLICKER_FACTOR, avar_gauss_markov
from covana.units import si_factor

AXES = ("x", "y", "z")

#: Log columns per (sensor type, axis): (rate column, increment column).
LOG_COLUMNS = {
    ("gyro", a): (f"w{a}_radps", f"dtheta_{a}_rad") for a in AXES
} | {
    ("accel", a): (f"f{a}_mps2", f"dv_{a}_mps") for a in AXES
}

#: Fit term names per sensor type: (white, flicker, random walk, Gauss-Markov) in the JSON words of issue 10.
TERM_NAMES = {"gyro": ("arw", "bias_instability", "rrw", "gauss_markov"),
              "accel": ("vrw", "bias_instability", "acc_rw", "gauss_markov")}

#: The fixed output unit of every fitted term (issue 10).
TERM_UNITS = {
    ("gyro", "arw"): "deg/sqrt(h)", ("gyro", "bias_instability"): "deg/h", ("gyro", "rrw"): "deg/h/sqrt(h)",
    ("accel", "vrw"): "ug/sqrt(Hz)", ("accel", "bias_instability"): "ug", ("accel", "acc_rw"): "ug/sqrt(h)",
    ("gyro", "gauss_markov"): "deg/h", ("accel", "gauss_markov"): "ug",
}

#: Names accepted by ``terms`` (both sensor types' words): the kind each selects.
TERM_KINDS = {"arw": "white", "vrw": "white", "bias_instability": "flicker", "rrw": "random-walk",
              "acc_rw": "random-walk", "gauss_markov": "gauss-markov"}
KINDS = ("white", "flicker", "random-walk")
"""The kinds fitted by default."""
ALL_KINDS = KINDS + ("gauss-markov",)
"""Every kind the fit knows: a first-order Gauss-Markov term only when asked for (``gauss_markov``)."""

GM_GRID_PER_DECADE = 10
"""Correlation times tried per decade (the Gauss-Markov term is linear in sigma^2, not in tau_c)."""

MIN_SAMPLES = 100
"""Fewest samples of a log: below this the Allan deviation spans under two octaves of tau."""

STEP_RANGE_S = (1e-6, 1e4)
"""Valid sample interval of a log (s): an IMU at up to 1 MHz, down to one sample per 1e4 s
(the top of the default flicker band: a coarser log cannot show a bias instability there)."""

UNIFORM_TOLERANCE = 1e-3
"""Largest relative deviation of a time step from the median step (CSV rounding of time_s)."""

CLUSTERS_MIN = 3
"""Fewest non-overlapping clusters in the longest tau fitted: tau up to T / 3 of a log of length T.

The overlapping estimator is defined up to T / 2, but there a single difference of two
half-log means remains (N - 2 m + 1 = 1), its equivalent degrees of freedom are below one
and Greenhall's formula is undefined. At T / 3 the estimator averages N / 3 overlapping
differences, with 1.4 (random walk) to 2.7 (white noise) equivalent degrees of freedom
(Greenhall & Riley 1997): its interval is wide (a chi-square of 2 degrees of freedom
spans a factor of 12 in ADEV at 95 %) and the fit weights it accordingly."""

MIN_EDF = 4.0
"""Fewest equivalent degrees of freedom of an AVAR point the fit uses.

The overlapping estimates are computed up to T / 3 (:data:`CLUSTERS_MIN`), but below 4
degrees of freedom a chi-square is so skewed (its median 0.84 of its mean at 4, 0.69 at
2) that the fit of those points pulls a random walk low: on 20 seeded logs of white
noise plus a random walk (1e6 samples, the walk dominant past 350 s) its estimates
averaged 0.56 of the truth with every point up to T / 3, 0.75 with 4 degrees of freedom
or more (0.83 with the earlier rule, 8 non-overlapping clusters), and the intervals
(:data:`INTERVAL_INFLATION`) held the truth in 18 and 20 of 20. In practice the longest
tau fitted is T / 8 to T / 4 (the last octave with 4 degrees of freedom: 1311 s or 2621 s
of a 10 800 s log at 100 Hz, by the noise the log shows there), where the earlier rule
stopped at 655 s."""

INTERVAL_INFLATION = 1.8
"""Factor on the least-squares standard errors of the coefficients, for the correlation of the points.

The weighted least squares treats the octave points as independent; the overlapping
estimates at tau and 2 tau share their data, and a random walk's long-tau points are all
driven by the same slow wander. Measured on seeded logs of white noise plus a random
walk, taus up to T / 3 with 4 or more degrees of freedom (:data:`MIN_EDF`), the bounds of
:func:`_bound` (standard error taken at the bound):

* without the factor, the intervals held a dominant random walk in 27 of 40 logs (2e5
  samples; the white noise in 34), and 16 of 20 for a walk crossing the white noise at
  350 s (1e6 samples);
* with 1.4: 34 of 40 (random walk) and 37 of 40 (white noise); 19 of 20 for a walk
  crossing the white noise at 350 s (1e6 samples);
* with 1.8: 37 and 39 of 40; 20 of 20; and 40 of 40 for a weak walk (crossing at 870 s,
  40 logs of 1e6 samples, ``tests/test_allan_fit.py::test_interval_calibration_40_seeds``).

The price is resolution: the walk crossing at 350 s is resolved (its interval clear of
zero) in 6 of 20 logs of 1e4 s with 1.8, 16 of 20 with 1.4; the others get an upper bound."""

CHI2_RED_LIMIT = 3.0
"""Reduced chi-square above which a fit is flagged as not describing the data."""

_Z95 = 1.959963984540054


@dataclass
class StaticLog:
    """A static log: sample interval (s) and rate samples per (sensor type, axis), SI."""

    dt_s: float
    signals: dict
    source: str = ""

    @property
    def n_samples(self) -> int:
        return len(next(iter(self.signals.values())))


def read_log(path: str | os.PathLike) -> StaticLog:
    """Read a static log CSV (see the module docstring); errors are one line naming the column or row."""
    import pandas as pd

    name = os.fspath(path)
    try:
        df = pd.read_csv(name)
    except FileNotFoundError:
        raise CovanaValueError(f"{name}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CovanaValueError(f"{name}: cannot read: {exc}".splitlines()[0]) from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise CovanaValueError(f"{name}: not a CSV log: {str(exc).splitlines()[0]}") from None
    if "time_s" not in df.columns:
        raise CovanaValueError(f"{name}: missing column 'time_s' (found {', '.join(map(str, df.columns)) or 'none'})")
    cols = {}
    for key, (rate_col, inc_col) in LOG_COLUMNS.items():
        present = [c for c in (rate_col, inc_col) if c in df.columns]
        if len(present) == 2:
            raise CovanaValueError(f"{name}: columns {rate_col} and {inc_col} both given; give one of them")
        if present:
            cols[key] = present[0]
    if not cols:
        valid = ", ".join(c for pair in LOG_COLUMNS.values() for c in pair)
        raise CovanaValueError(f"{name}: no sensor column; expected any of {valid}")
    t = _numeric(df, "time_s", name)
    n = len(t)
    if n < MIN_SAMPLES:
        raise CovanaValueError(f"{name}: {n} samples; expected at least {MIN_SAMPLES}")
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        raise CovanaValueError(f"{name}: time_s: not increasing at row {bad[0] + 2} ({t[bad[0]]:g} s then "
                               f"{t[bad[0] + 1]:g} s)")
    step = float(np.median(dt))
    lo, hi = STEP_RANGE_S
    if not lo <= step <= hi:
        raise CovanaValueError(f"{name}: time_s: median time step {step:g} s; expected a step within "
                               f"[{lo:g}, {hi:g}] s (an IMU log at 1 MHz down to one sample per {hi:g} s)")
    dev = np.abs(dt - step) / step
    bad = np.flatnonzero(dev > UNIFORM_TOLERANCE)
    if bad.size:
        i = bad[0]
        raise CovanaValueError(f"{name}: time_s: non-uniform time at row {i + 2}: step {dt[i]:g} s against the "
                               f"median {step:g} s (tolerance {UNIFORM_TOLERANCE:g} relative)")
    signals = {}
    for key, col in cols.items():
        y = _numeric(df, col, name)
        if np.all(y == y[0]):
            raise CovanaValueError(f"{name}: {col}: constant ({y[0]:g}) over the whole log: no noise to fit")
        signals[key] = y / step if col.startswith(("dtheta_", "dv_")) else y
    return StaticLog(step, signals, name)


def _numeric(df, col: str, name: str) -> np.ndarray:
    import pandas as pd

    v = pd.to_numeric(df[col], errors="coerce").to_numpy(dtype=float)
    bad = np.flatnonzero(~np.isfinite(v))
    if bad.size:
        raw = str(df[col].iloc[bad[0]])  # str: a parsed NaN shows as 'nan', not as numpy's repr
        raise CovanaValueError(f"{name}: {col}: expected a finite number at row {bad[0] + 2}, found {raw!r}")
    return v


def log_adev(y, dt_s: float):
    """Overlapping Allan deviation of rate samples ``y`` (allantools ``oadev``, octave taus).

    Returns
    -------
    tau_s, adev, nu : ndarray
        Cluster times (s), ADEV (unit of y) and the equivalent degrees of freedom of each
        AVAR, for the octave taus up to a third of the log (:data:`CLUSTERS_MIN`) with
        at least :data:`MIN_EDF` degrees of freedom.

    Notes
    -----
    ``nu`` is Greenhall's equivalent degrees of freedom of the overlapping AVAR
    (``allantools.edf_greenhall``, Greenhall & Riley 1997) for the power-law noise the log
    shows at that tau: white frequency noise where the measured AVAR falls as 1/tau,
    flicker where it is flat, random walk where it rises as tau (the local log-log slope
    of the AVAR over the neighbouring octaves, rounded to the nearest of the three).
    """
    import allantools

    y = np.asarray(y, dtype=float)
    n = len(y)
    tau, adev, _err, _ns = allantools.oadev(y, rate=1.0 / dt_s, data_type="freq", taus="octave")
    tau, adev = np.asarray(tau, dtype=float), np.asarray(adev, dtype=float)
    m = np.rint(tau / dt_s).astype(np.int64)
    keep = (m * CLUSTERS_MIN <= n) & (adev > 0)
    tau, adev, m = tau[keep], adev[keep], m[keep]
    nu = _edf(np.log(tau), 2.0 * np.log(adev), m, n)
    keep = nu >= MIN_EDF
    return tau[keep], adev[keep], nu[keep]


def _edf(log_tau, log_avar, m, n: int) -> np.ndarray:
    """Greenhall's edf of each overlapping AVAR, the noise type from the local AVAR slope."""
    import warnings

    import allantools

    k = len(log_tau)
    out = np.empty(k)
    for i in range(k):
        lo, hi = max(0, i - 1), min(k, i + 2)
        slope = np.polyfit(log_tau[lo:hi], log_avar[lo:hi], 1)[0] if hi - lo >= 2 else -1.0
        alpha = int(np.clip(np.rint(-1.0 - slope), -2, 0))  # AVAR ~ tau^(-alpha - 1)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            try:
                out[i] = float(allantools.edf_greenhall(alpha, 2, int(m[i]), n, overlapping=True))
            except (ZeroDivisionError, ValueError, OverflowError):
                out[i] = 0.0
    return np.where(np.isfinite(out), out, 0.0)


def _design(tau: np.ndarray, kinds, tau_c: float | None = None) -> np.ndarray:
    cols = {"white": lambda: 1.0 / tau, "flicker": lambda: np.ones_like(tau), "random-walk": lambda: tau,
            "gauss-markov": lambda: avar_gauss_markov(1.0, tau_c, tau)}
    return np.column_stack([cols[k]() for k in kinds])


@dataclass
class TermFit:
    """One fitted term in SI (density per sqrt(s), or B): value None when not resolved."""

    kind: str
    value: float | None
    ci_low: float
    ci_high: float
    note: str = ""
    tau_s: float | None = None  # the Gauss-Markov correlation time (best on the grid; the interval is given it)


@dataclass
class AxisFit:
    """The fit of one axis: terms by kind, the data and the reduced chi-square."""

    terms: dict
    tau_s: np.ndarray
    adev: np.ndarray
    nu: np.ndarray
    chi2_red: float
    dof: int
    coef: np.ndarray = field(repr=False, default=None)
    kinds: tuple = ()
    tau_c: float | None = None

    @property
    def ok(self) -> bool:
        return self.chi2_red <= CHI2_RED_LIMIT

    def model_avar(self, tau_s) -> dict:
        """AVAR of each fitted kind and the total at ``tau_s`` (SI)."""
        t = np.asarray(tau_s, dtype=float)
        A = _design(t, self.kinds, self.tau_c)
        out = {k: A[:, i] * self.coef[i] for i, k in enumerate(self.kinds)}
        out["total"] = A @ self.coef
        return out


def parse_terms(text: str | None) -> tuple:
    """``"arw,bias_instability,rrw"`` to the kinds it selects (default all three)."""
    if text is None:
        return KINDS
    if not isinstance(text, str):
        raise CovanaTypeError(f"--terms: expected a comma-separated list, found {text!r}")
    kinds = []
    for word in (w.strip() for w in text.split(",")):
        if word not in TERM_KINDS:
            raise CovanaValueError(f"--terms: unknown term {word!r}; valid choices: {', '.join(sorted(TERM_KINDS))}")
        if TERM_KINDS[word] not in kinds:
            kinds.append(TERM_KINDS[word])
    return tuple(k for k in ALL_KINDS if k in kinds)


def fit_adev(tau_s, adev, nu, kinds=KINDS, *, iterations: int = 20) -> AxisFit:
    """Weighted non-negative least squares of the AVAR as a sum of the kinds' closed forms.

    Parameters
    ----------
    tau_s, adev, nu : array_like
        From :func:`log_adev`.
    kinds : tuple of {"white", "flicker", "random-walk", "gauss-markov"}
        With ``"gauss-markov"``, its correlation time is the best (least chi-square) of
        :data:`GM_GRID_PER_DECADE` per decade over the data's taus, and costs one more
        degree of freedom; every interval is then the union of the intervals at the
        correlation times whose chi-square is within 3.84 of the best (a profile interval).

    Returns
    -------
    AxisFit
        Each term's value in SI (N, B, K or the Gauss-Markov sigma) with its 95 % interval.
    """
    tau = np.asarray(tau_s, dtype=float)
    avar = np.asarray(adev, dtype=float) ** 2
    nu = np.asarray(nu, dtype=float)
    kinds = tuple(kinds)
    if not kinds:
        raise CovanaValueError("--terms: expected at least one term")
    n_par = len(kinds) + ("gauss-markov" in kinds)
    dof = len(tau) - n_par
    if dof < 1:
        raise CovanaValueError(f"log: {len(tau)} Allan deviation points; expected more than {n_par} "
                               f"(the number of parameters fitted): the log is too short")
    if "gauss-markov" in kinds:
        n = int(math.ceil(GM_GRID_PER_DECADE * math.log10(tau.max() / tau.min()))) + 1
        trials = [_linear_fit(tau, avar, nu, kinds, float(tc), iterations) + (float(tc),)
                  for tc in np.logspace(math.log10(tau.min()), math.log10(tau.max()), n)]
        coef, se, chi2, tau_c = min(trials, key=lambda t: t[2])
        # the correlation times the data do not reject (chi-square within 3.84 of the best: 95 %
        # for one parameter); every interval below is the union over them (a profile interval)
        near = [t for t in trials if t[2] <= chi2 + 3.84]
    else:
        coef, se, chi2 = _linear_fit(tau, avar, nu, kinds, None, iterations)
        tau_c, near = None, [(coef, se, chi2, None)]
    tmax = float(tau.max())
    terms = {}
    for i, k in enumerate(kinds):
        scale = FLICKER_FACTOR ** 2 if k == "flicker" else (1.0 / 3.0 if k == "random-walk" else 1.0)
        hi = max(math.sqrt(_bound(tau, nu, kinds, t, c, i, +1.0) / scale) for c, _e, _x, t in near)
        tc = tau_c if k == "gauss-markov" else None
        lo = min(math.sqrt(_bound(tau, nu, kinds, t, c, i, -1.0) / scale) for c, _e, _x, t in near)
        if lo <= 0.0:  # the 95 % interval reaches zero: the log does not resolve the term
            why = {"random-walk": f"the log (tau up to {tmax:.3g} s) is too short to reach past the flicker floor",
                   "flicker": f"the log (tau up to {tmax:.3g} s) does not reach the flicker floor",
                   "white": "the white noise is below the resolution of the log",
                   "gauss-markov": "no Gauss-Markov term stands out of the others in this log"}[k]
            terms[k] = TermFit(k, None, 0.0, hi, f"not resolved: {why}; 95 % upper bound given", tc)
        else:
            terms[k] = TermFit(k, math.sqrt(coef[i] / scale), lo, hi, "", tc)
    return AxisFit(terms, tau, np.asarray(adev, dtype=float), nu, chi2 / dof, dof, coef, kinds, tau_c)


def _standard_errors(A, nu, coef) -> np.ndarray:
    """Standard errors of the coefficients from the normal equations, the AVAR's variance
    ``2 model^2 / nu`` taken at the model of ``coef``."""
    sd = np.sqrt(2.0 / nu) * np.maximum(A @ coef, 1e-300)
    Aw = A / sd[:, None]
    return np.sqrt(np.maximum(np.diag(np.linalg.pinv(Aw.T @ Aw)), 0.0))


def _bound(tau, nu, kinds, tau_c, coef, i: int, sign: float, iterations: int = 60) -> float:
    """One end of coefficient ``i``'s 95 % interval, its standard error taken at the bound.

    The AVAR's spread grows with its mean (``2 AVAR^2 / nu``), so a standard error taken
    at the estimate is too small above a low estimate and too large below a high one; as
    in Wilson's score interval, the bound ``x`` solves ``x = c + sign z f se(x)``, ``se(x)``
    from the model with coefficient ``i`` at ``x`` (the others at their estimates), z =
    1.96 and f = :data:`INTERVAL_INFLATION`. Clipped at zero.
    """
    A = _design(tau, kinds, tau_c)
    c = np.array(coef, dtype=float)
    x = float(c[i])
    for _ in range(iterations):
        trial = c.copy()
        trial[i] = max(x, 0.0)
        new = float(coef[i]) + sign * _Z95 * INTERVAL_INFLATION * float(_standard_errors(A, nu, trial)[i])
        if new <= 0.0:
            return 0.0
        if abs(new - x) <= 1e-9 * abs(new):
            return new
        x = new
    return max(x, 0.0)


def _linear_fit(tau, avar, nu, kinds, tau_c, iterations):
    """Iteratively reweighted NNLS at a fixed correlation time: (coef, standard errors, chi-square)."""
    from scipy.optimize import nnls

    A = _design(tau, kinds, tau_c)
    sd = avar * math.sqrt(2.0) / np.sqrt(nu)  # first pass: weights from the data
    for _ in range(iterations):
        coef, _ = nnls(A / sd[:, None], avar / sd)
        model = A @ coef
        new_sd = np.sqrt(2.0 / nu) * np.maximum(model, 1e-300)
        if np.allclose(new_sd, sd, rtol=1e-6):
            break
        sd = new_sd
    Aw = A / sd[:, None]
    cov = np.linalg.pinv(Aw.T @ Aw)
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    chi2 = float(np.sum(((avar - A @ coef) / sd) ** 2))
    return coef, se, chi2


def fit_log(log: StaticLog, kinds=KINDS) -> dict:
    """Fit every (sensor type, axis) of a log: ``{(sensor, axis): AxisFit}``."""
    out = {}
    for key, y in log.signals.items():
        tau, adev, nu = log_adev(y, log.dt_s)
        out[key] = fit_adev(tau, adev, nu, kinds)
    return out


def _kind_name(sensor: str, kind: str) -> str:
    return TERM_NAMES[sensor][ALL_KINDS.index(kind)]


def fit_records(fits: dict) -> list[dict]:
    """JSON records ``{sensor, axis, term, value, unit, ci_low, ci_high}`` in the fixed units."""
    rows = []
    for (sensor, axis), f in fits.items():
        for kind, t in f.terms.items():
            term = _kind_name(sensor, kind)
            unit = TERM_UNITS[(sensor, term)]
            k = si_factor(unit)
            rows.append({"sensor": sensor, "axis": axis, "term": term,
                         "value": None if t.value is None else t.value / k, "unit": unit,
                         "ci_low": t.ci_low / k, "ci_high": t.ci_high / k, "tau_s": t.tau_s,
                         "chi2_red": f.chi2_red, "note": t.note})
    return rows


def sensor_toml(fits: dict, name: str, source: str) -> str:
    """A sensor file with the resolved fitted terms, per axis, in the datasheet units."""
    lines = [f"# fitted by covana allan --fit {source}",
             "# overlapping Allan deviation (allantools), weighted least squares of the closed forms",
             f"name = {_q(name)}",
             f"description = {_q('fitted from the static log ' + os.path.basename(source))}", ""]
    for sensor in ("gyro", "accel"):
        axes = [(a, fits[(sensor, a)]) for a in AXES if (sensor, a) in fits]
        if not axes:
            continue
        lines.append(f"[{sensor}]")
        for kind in KINDS:
            term = _kind_name(sensor, kind)
            unit = TERM_UNITS[(sensor, term)]
            k = si_factor(unit)
            vals = {a: f.terms[kind].value for a, f in axes if kind in f.terms}
            if not vals:
                continue
            if len(vals) < 3 or any(v is None for v in vals.values()):
                missing = [a for a in AXES if vals.get(a) is None]
                lines.append(f"# {term}: not written, not resolved (or not in the log) on axis "
                             f"{', '.join(missing)}")
                continue
            lines.append(f"{term} = [{', '.join(_q(f'{vals[a] / k:.6g} {unit}') for a in AXES)}]")
        gm = [(a, f.terms["gauss-markov"]) for a, f in axes if "gauss-markov" in f.terms]
        entries = []
        for a, t in gm:  # each axis its own correlation time: one entry per axis, the others' sigma 0
            if t.value is None:
                lines.append(f"# gauss_markov: not written on axis {a}, not resolved")
                continue
            unit = TERM_UNITS[(sensor, "gauss_markov")]
            sig = [_q(f"{t.value / si_factor(unit):.6g} {unit}" if b == a else f"0 {unit}") for b in AXES]
            entries.append(f"{{ sigma = [{', '.join(sig)}], tau = {_q(f'{t.tau_s:.6g} s')} }}")
        if entries:
            lines.append(f"gauss_markov = [{', '.join(entries)}]")
        lines.append("")
    return "\n".join(lines)


def _q(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'
