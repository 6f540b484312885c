"""How far to trust the linear model: the mean error of the neglected second-order tilt term.

The navigator resolves the measured specific force with its computed attitude,
C_nb' = (I - [phi x]) C_nb to first order.  The linear model (eq. 21) keeps
the first-order term f_n x phi of the velocity error; the next term of
exp(-[phi x]) is 1/2 [phi x]^2 f_n = 1/2 (phi phi^T - |phi|^2 I) f_n.  Unlike
the first-order terms it does not average to zero over the error population:

    E[1/2 [phi x]^2 f_n] = 1/2 (P_phi - tr(P_phi) I) f_n

with P_phi the attitude-error covariance the analysis predicts.  On a level
vehicle (f_n = -g down) its vertical part is 1/2 g (P_NN + P_EE): the
computed vehicle sinks whatever the sign of the tilt (the Monte Carlo finding
of the full-scale Table 1 flight).  Propagated through the same linear model,
this mean input gives the mean error m(t) the covariance cannot show; the
check compares |m| with the predicted 1-sigma of each output quantity.  A
mean of r sigma makes the RMS error sqrt(1 + r^2) sigma: the default
threshold 0.3 is a 4.4 % understatement.

Other second-order terms (attitude errors times body rates, scale factors
times attitude, transport-rate products) are smaller for navigation-grade
sensors and are not included; the tilt term dominates where Table 1's gyro
biases are large.  The mean is the response to the mean input, to second
order in the errors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from covana.lincov.discretize import van_loan
from covana.nav.earth import WGS84, Ellipsoid
from covana.lincov.error_model import error_model, specific_force_n
from covana.errors import CovanaValueError
from covana.lincov.propagate import QUANTITIES, analyse, default_baro, is_stationary, output_map
from covana.lincov.recursion import affine_recursion

#: |mean| / sigma above which a quantity is flagged (the RMS is then 4.4 % above sigma).
DEFAULT_THRESHOLD = 0.3


@dataclass(frozen=True)
class LinearityCheck:
    """Second-order mean errors against the linear model's sigmas at the output times.

    Attributes
    ----------
    mean : pandas.DataFrame
        ``time_s`` and the QUANTITIES: the mean error of the second-order tilt term.
    sigma : pandas.DataFrame
        The linear model's 1-sigma (``Analysis.sigma``).
    ratio : pandas.DataFrame
        |mean| / sigma.
    threshold : float
    """

    mean: object
    sigma: object
    ratio: object
    threshold: float

    @property
    def quantities(self) -> list:
        """The quantities compared (the columns after ``time_s``)."""
        return [c for c in self.ratio.columns if c != "time_s"]

    @property
    def flagged(self):
        """(quantity, time_s, ratio) where the ratio exceeds the threshold, largest first."""
        out = []
        for q in self.quantities:
            r = self.ratio[q].to_numpy()
            for t, v in zip(self.ratio.time_s, r):
                if np.isfinite(v) and v > self.threshold:
                    out.append((q, float(t), float(v)))
        return sorted(out, key=lambda x: -x[2])

    @property
    def passed(self) -> bool:
        return not self.flagged

    def summary(self) -> str:
        """One line: the worst quantity, or that none exceeds the threshold."""
        if self.passed:
            worst = np.nanmax(self.ratio[self.quantities].to_numpy())
            return (f"linear model adequate: second-order tilt means stay below {self.threshold:g} sigma "
                    f"(largest {worst:.2g} sigma)")
        q, t, r = self.flagged[0]
        return (f"linear model doubtful: the second-order tilt term biases {q} by {r:.2g} sigma at {t:g} s "
                f"({len(self.flagged)} quantity-times above {self.threshold:g} sigma); "
                f"check with covana validate")


def check_linearity(path, sensor, *, times_s, dt_s: float | None = None, baro="default",
                    step_s: float | None = None, threshold: float = DEFAULT_THRESHOLD,
                    earth: Ellipsoid = WGS84, progress=None) -> LinearityCheck:
    """The second-order tilt mean of the module docstring at ``times_s``.

    Parameters
    ----------
    path, sensor, times_s, dt_s, baro, earth
        As for :func:`covana.lincov.propagate.analyse` (the covariance that drives the
        mean and the sigmas it is compared with).
    step_s : float, optional
        Step of the mean's propagation (the input is smooth): default 1 s for a
        moving vehicle, 10 s at rest.
    threshold : float
        |mean| / sigma above which a quantity is flagged.
    progress : callable, optional
        ``progress(done_steps, total_steps)`` of the covariance propagation.

    Returns
    -------
    LinearityCheck
    """
    threshold = check_threshold(threshold)
    T = float(path.duration_s)
    step_s = forcing_step(path, step_s)
    times = np.unique(np.asarray(times_s, dtype=float).ravel())
    grid = forcing_grid(T, step_s, times)
    baro = default_baro(baro, path, earth=earth)
    a = analyse(path, sensor, times_s=grid, dt_s=dt_s, baro=baro, earth=earth, progress=progress)
    grid = a.time_s  # (times closer than 1 us are merged)
    b = tilt_forcing(a.covariance()[:, 0:3, 0:3], specific_force_n(a.reference, earth=earth))
    # propagate m-dot = F m + [0; b; 0] on the grid: F at each step's midpoint, b averaged
    mid = path.evaluate(0.5 * (grid[:-1] + grid[1:]))
    F = error_model(mid, earth=earth, baro=baro).F
    n = F.shape[1]
    dt = np.diff(grid)
    d = van_loan(F, dt, B=np.broadcast_to(np.eye(n), F.shape))
    u = np.zeros((len(dt), n, 1))
    u[:, 3:6, 0] = 0.5 * (b[:-1] + b[1:])
    at = np.minimum(np.searchsorted(grid, times - 1e-7), len(grid) - 1)
    # m_{k+1} = Phi_k m_k + Psi_k u_k: the sensitivity recursion with one column
    record = np.full(len(dt), -1)
    record[at[at > 0] - 1] = np.flatnonzero(at > 0)
    m = np.zeros((len(at), n, 1))  # m(0) = 0 stays for an output at t = 0
    affine_recursion(d.Phi, d.Gamma, u, np.arange(3, 6), np.zeros((n, 1)), record, m)
    H = output_map(a.reference, n, earth=earth)[at]
    return compare_means(np.einsum("tqn,tn->tq", H, m[:, :, 0]), list(QUANTITIES), grid[at],
                         a.sigma().iloc[at], threshold)


def check_threshold(threshold) -> float:
    """The flagging threshold as a float; CovanaValueError unless finite and positive."""
    try:
        ok = bool(np.isfinite(threshold) and threshold > 0)
    except TypeError:
        ok = False
    if not ok:
        raise CovanaValueError(f"threshold: expected a positive ratio, found {threshold!r}")
    return float(threshold)


def forcing_step(path, step_s) -> float:
    """The step of the forcing's samples: ``step_s`` checked, default 1 s moving, 10 s at rest."""
    if step_s is None:
        step_s = 10.0 if is_stationary(path) else 1.0
    if not (np.isfinite(step_s) and step_s > 0):
        raise CovanaValueError(f"step_s: expected a positive step in s, found {step_s!r}")
    return float(step_s)


def forcing_grid(duration_s: float, step_s: float, times) -> np.ndarray:
    """The uniform samples of 0..duration_s at about ``step_s``, with ``times``."""
    T = float(duration_s)
    return np.union1d(np.linspace(0.0, T, max(2, int(np.ceil(T / step_s)) + 1)), times)


def tilt_forcing(P_phi, f_n) -> np.ndarray:
    """The mean second-order tilt input b = 1/2 (P_phi - tr(P_phi) I) f_n, (T, 3), of the
    attitude-error covariances ``P_phi`` (T, 3, 3) and the specific forces ``f_n`` (T, 3)."""
    return 0.5 * (np.einsum("tij,tj->ti", P_phi, f_n) - np.trace(P_phi, axis1=1, axis2=2)[:, None] * f_n)


def compare_means(mean, quantities, time_s, sigma, threshold: float) -> LinearityCheck:
    """The :class:`LinearityCheck` of the means ``mean`` (T, Q) of ``quantities`` at ``time_s``
    against the 1-sigma table ``sigma`` (its rows at those times, with those columns);
    a quantity whose sigma is 0 has ratio 0."""
    import pandas as pd

    quantities = list(quantities)
    mean = pd.DataFrame(np.asarray(mean, dtype=float), columns=quantities)
    mean.insert(0, "time_s", np.asarray(time_s, dtype=float))
    sigma = sigma.reset_index(drop=True)
    s = sigma[quantities].to_numpy()
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.abs(mean[quantities].to_numpy()) / s
    ratio = pd.DataFrame(np.where(s > 0, r, 0.0), columns=quantities)
    ratio.insert(0, "time_s", mean.time_s.to_numpy())
    return LinearityCheck(mean=mean, sigma=sigma, ratio=ratio, threshold=float(threshold))
