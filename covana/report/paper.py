"""Reports: the paper's section V reproduced (``covana report``), and users' studies.

:func:`paper_report` recomputes the three cases of Hong, Kwon & Kwon (2000),
section V, with the corrected model, and writes them as a self-contained HTML
page (``index.html``: figures embedded as base64 PNG) and a Markdown page
(``README.md`` with ``fig-*.png`` beside it) into one folder:

* the 41 h stationary run with a 0.01 deg/h gyro bias (Fig. 6) and the
  Schuler, Foucault and 24 h periods measured in it, against the eigenvalues
  of F and the closed forms;
* the 600 s general flight with the DTG T-100 and the FOG-910 (Figs. 7, 8):
  the trajectory with one Monte Carlo realisation of each sensor's computed
  trajectory, the navigation errors, and the north-axis gyro error broken
  down by the terms of eq. 23;
* the 63 s ballistic boost with the DTG (Figs. 9, 10): its trajectory, the
  gyro error by term with the growth of the g-sensitive terms, and the
  navigation errors;
* budget tables, the corrections to the paper that were applied, and a Monte
  Carlo check of the flight case against the covariance.

The cases are computed in :mod:`covana.report.cases`, drawn by
:mod:`covana.report.figures` and tabulated by :mod:`covana.report.tables`; the
document and its atomic writing are :mod:`covana.report.document`.

Every figure and table is also a function (``fig_*``, ``*_table``) usable in a
notebook; figures are :class:`matplotlib.figure.Figure` objects made without
pyplot (no global state; PNGs rendered by the Agg canvas).

A report folder is written into a temporary folder beside the destination and
swapped in when complete, so a failed run never destroys an earlier report.
An existing destination is replaced only when it is empty or an earlier
covana report (it holds the marker file :data:`MARKER`).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from covana.report.cases import (
    PAPER, SENSOR_LABEL, ballistic_case, flight_case, mc_confidence, monte_carlo_check, stationary_case,
)
from covana.report.document import ReportDocument, Steps, check_destination
from covana.report.figures import (
    fig_ballistic_gyro, fig_ballistic_navigation, fig_ballistic_trajectory, fig_flight_gyro, fig_flight_navigation,
    fig_flight_trajectory, fig_monte_carlo, fig_stationary,
)
from covana.report.tables import (
    budget_summary, corrections_table, linearity_table, mc_summary, monte_carlo_table, nees_table, periods_table,
    sensor_table,
)

#: Default output folder of the paper's report (relative to the current directory).
DEFAULT_OUT = os.path.join("reports", "paper")
#: The file of the report folder with the seconds per step (git-ignored: it changes every run).
RUNTIME_FILE = "runtime.md"


def timing_markdown(log, total_s: float) -> str:
    """The seconds per step of a :class:`Steps` log as a Markdown table, and the total."""
    rows = "".join(f"| {what} | {sec:.1f} |\n" for what, sec in log)
    return f"| step | seconds |\n|:---|---:|\n{rows}\nTotal {total_s:.1f} s before writing.\n"


# ---------------------------------------------------------------------------
# the paper's report
# ---------------------------------------------------------------------------
def paper_document(*, quick: bool = False, progress: bool = True, seed: int = 0, mc_runs: int | None = None,
                   mc_rate_hz: float | None = None) -> ReportDocument:
    """Compute the paper's section V and lay it out as a :class:`ReportDocument`."""
    from covana import __version__

    t_start = time.perf_counter()
    steps = Steps(8, progress)
    steps("stationary 41 h (paper-stationary): propagation, periods, eigenvalues")
    st = stationary_case(quick=quick)
    steps("flight (DTG T-100, FOG-910): propagation, gyro terms, one realisation each")
    fl = flight_case(quick=quick, seed=seed)
    steps("ballistic (DTG T-100): propagation, gyro terms")
    bc = ballistic_case(quick=quick)
    mc_n = mc_runs or (20 if quick else 100)
    mc_rate = mc_rate_hz or (25.0 if quick else 50.0)
    steps(f"monte carlo: flight with FOG-910, full scale and 0.1x, {mc_n} runs each at {mc_rate:g} Hz")
    mc = monte_carlo_check(quick=quick, runs=mc_n, rate_hz=mc_rate, seed=seed,
                           progress=progress and sys.stderr.isatty())

    doc = ReportDocument(f"Section V of {PAPER}, reproduced with covana")
    steps("figures and tables: introduction, corrections, stationary")
    mode = " (quick mode: coarser output grids, fewer Monte Carlo runs)" if quick else ""
    doc.para(f"Hong, Kwon & Kwon, *Performance Analysis of SDINS using Matlab/Simulink* (2000), section V, "
             f"recomputed by covana {__version__} with the paper's misprints corrected{mode}. "
             "Regenerate with `covana report` (or `python -c \"from covana.report.pages import paper_report; "
             "paper_report('reports/paper')\"`).")
    doc.para("Conventions: every error is computed minus true; attitude errors are phi-angles "
             "(C_computed = (I − [phi×]) C_true); position errors in metres north, east, down; the vertical "
             "channel is damped by a third-order baro-inertial loop (triple pole at 1/(100 s)). "
             "Signed responses use Table 1's values with their printed signs (the paper's figures); the "
             "covariance takes every term as a 1-sigma, with the random drift and random bias as first-order "
             "Gauss-Markov processes (τ = 1 h).")
    doc.heading("Corrections to the paper that were applied")
    doc.table("table-corrections", "Printed vs corrected", corrections_table(), text=True,
              note="Each correction is checked numerically by covana's tests: F and G against central differences "
                   "of the nonlinear navigation equations, the linear model against the nonlinear navigator.")
    doc.table("table-sensors", "Table 1 as used (datasheet units)", sensor_table(fl.sensors), text=True)

    # -- stationary
    doc.heading("Stationary vehicle, 41 h (Fig. 6)")
    doc.para("At rest at 36° N, 126° E, 0 m, heading north, with every error zero except a +0.01 deg/h bias on "
             "each gyro. The attitude errors show the Schuler oscillation (84.4 min) most clearly; the position "
             "errors are dominated by the 24 h and Foucault (40.7 h) periods, the Schuler oscillation riding on "
             "them as in the paper.")
    doc.figure("fig-6-stationary", fig_stationary(st),
               "Fig. 6: pitch, roll, north and east position errors of the stationary run (signed deterministic "
               "response of `analyse(...).response()`).")
    doc.table("table-periods", "Periods: measured in the Fig. 6 histories, eigenvalues of F and closed forms",
              periods_table(st), floatfmt=".5g",
              note="Measured: spectral peaks refined by a least-squares sinusoid fit (`modes.measure_periods`); "
                   "the Schuler pair is the Schuler frequency split by ±Ω sin L, Foucault is half their "
                   "difference (it has no eigenvalue of its own). Eigenvalue: the baro-damped stationary F "
                   "(`modes.eigen_periods`). Pass: measurements within 2 %, eigenvalue within 0.5 % of the "
                   "closed form.")
    T_st = float(st.analysis.time_s[-1])
    doc.table("table-budget-stationary", f"Budget at {T_st / 3600:g} h, stationary (1-sigma, per gyro axis)",
              budget_summary(st.analysis, T_st, by="axis"),
              note="Quantities in m, m/s and arcsec; horiz_% is the source's share of the horizontal variance.")

    # -- flight
    steps("figures and tables: flight")
    doc.heading("General flight, 600 s, DTG T-100 and FOG-910 (Figs. 7, 8)")
    seg = ", ".join(f"{k} {t0:.0f}–{t1:.0f} s" for k, t0, t1 in fl.path.segment_times)
    doc.para(f"From rest at 36° N, 126° E: accelerate north at 0.4 g, climb at 12°, level, 45°-bank turn through "
             f"90° to the east, level to 600 s ({seg}).")
    doc.figure("fig-7-flight-trajectory", fig_flight_trajectory(fl),
               f"Fig. 7: the true trajectory and the computed one of a single Monte Carlo realisation per sensor "
               f"(`montecarlo.simulate`, every Table 1 term drawn as a zero-mean random with its 1-sigma, "
               f"{fl.rate_hz:g} Hz). The DTG's accumulated error is much larger than the FOG's, as in the paper.")
    doc.figure("fig-8ab-flight-nav-errors", fig_flight_navigation(fl),
               "Fig. 8a-b: NED position errors, signed response (Table 1's signed values) and ±1-sigma "
               "covariance envelope. The baro loop keeps the vertical error bounded.")
    doc.figure("fig-8cd-flight-gyro-north", fig_flight_gyro(fl),
               "Fig. 8c-d: north-axis gyro error of each eq. 23 term along the flight, C_nb row N of "
               "(the term's coupling × its signed values); the random drift as its ±1-sigma band. The fixed bias "
               "dominates; the misalignment term jumps in the turn; the FOG has no g-sensitive terms.")
    for name, a in fl.analyses.items():
        T = float(a.time_s[-1])
        doc.table(f"table-budget-flight-{name}", f"Budget at {T:g} s, flight, {SENSOR_LABEL.get(name, name)} "
                  "(1-sigma)", budget_summary(a, T),
                  note="Quantities in m, m/s and arcsec; horiz_% is the source's share of the horizontal variance.")

    # -- ballistic
    steps("figures and tables: ballistic")
    doc.heading("Ballistic missile to burn-out, 63 s, DTG T-100 (Figs. 9, 10)")
    doc.para("Vertical rise for 6 s, then a pitch-over at 1.4 deg/s to 10.2° elevation at burn-out, the axial "
             "specific force rising from 2.3 g to 6 g as the propellant burns. The DTG's mass-unbalance term "
             "(∝ f) grows with the acceleration, from zero on the pad (the north gyro is then the body z axis, "
             "which Table 1's mass-unbalance row z does not couple to f_x) to "
             f"{bc.gyro_terms['mass unbalance'].iloc[-1]:.1f} deg/h at burn-out, against "
             f"{bc.gyro_terms['fixed bias'].iloc[-1]:.1f} deg/h of the fixed bias, which only turns with the body.")
    doc.para("One difference from the paper: with eq. 23's anisoelastic form B_ae [fy fz, fz fx, fx fy] and "
             "Table 1's diagonal B_ae, the term vanishes here, because the boost's specific force is purely "
             "axial (thrust along body x, drag neglected: fy = fz = 0). The paper's growing anisoelastic term "
             "needs lateral specific force (drag, a non-zero angle of attack, or an f_i² form of the model), "
             "which its text does not give.", note=True)
    doc.figure("fig-9-ballistic-trajectory", fig_ballistic_trajectory(bc),
               "Fig. 9: ballistic trajectory, velocity and acceleration to burn-out.")
    doc.figure("fig-10-ballistic-gyro-north", fig_ballistic_gyro(bc),
               "Fig. 10: (a) north-axis gyro error by term; (b) the mass-unbalance and anisoelastic terms with "
               "the specific-force magnitude (right axis). The anisoelastic term is zero under a purely axial "
               "specific force (see the note above).")
    doc.figure("fig-ballistic-nav-errors", fig_ballistic_navigation(bc),
               "Ballistic missile: NED position errors, signed response and ±1-sigma envelope.")
    Tb = float(bc.analysis.time_s[-1])
    doc.table("table-budget-ballistic", f"Budget at {Tb:g} s, ballistic, DTG T-100 (1-sigma)",
              budget_summary(bc.analysis, Tb),
              note="Quantities in m, m/s and arcsec; horiz_% is the source's share of the horizontal variance.")

    # -- Monte Carlo
    steps("figures and tables: monte carlo")
    doc.heading("Monte Carlo check of the flight (FOG-910)")
    doc.para(f"{mc.runs} realisations of the nonlinear strapdown navigator at {mc.rate_hz:g} Hz (every error term "
             f"drawn from its 1-sigma, noise sampled exactly at the IMU rate) against the linear covariance, at "
             f"full Table 1 scale and with every sensor term scaled by 0.1. Intervals at "
             f"{100 * mc_confidence():g} % per check (`montecarlo.compare`, `montecarlo.nees`).")
    doc.figure("fig-mc-flight", fig_monte_carlo(mc),
               "Monte Carlo against covariance: (a) sample-to-predicted sigma ratio with its chi-square interval "
               "per quantity and output time; (b) average NEES per block against its bounds.")
    doc.table("table-mc", "Sample sigma / predicted sigma, flight, FOG-910", monte_carlo_table(mc))
    doc.table("table-nees", "Average NEES (3 degrees of freedom)", nees_table(mc))
    doc.para(mc_summary(mc))
    doc.table("table-linearity", "Vertical mean error: the second-order tilt term predicted from the covariance "
              "(covana linearity) against the Monte Carlo", linearity_table(mc),
              note="The linear model's mean is zero; 1/2 (P_phi - tr P_phi I) f_n, propagated through it, "
                   "predicts the bias the nonlinear navigator shows (m, m/s; the standard error is the "
                   "sample's).")
    steps.done()

    doc.heading("How this report was made")
    import pandas as pd

    doc.table("table-runtime", "Steps", pd.DataFrame({"step": [w for w, _ in steps.log]}), text=True,
              note=f"The seconds per step are in `{RUNTIME_FILE}` beside this page (not committed: timings "
                   "change from run to run, the page does not).")
    total = time.perf_counter() - t_start
    doc.attach(RUNTIME_FILE, f"# Runtime of `covana report`\n\n{timing_markdown(steps.log, total)}")
    doc.runtime_s = time.perf_counter() - t_start
    return doc


def paper_report(out_dir=DEFAULT_OUT, *, quick: bool = False, progress: bool = True, seed: int = 0,
                 mc_runs: int | None = None, mc_rate_hz: float | None = None) -> Path:
    """Reproduce the paper's section V as a report folder (``index.html``, ``README.md``, ``fig-*.png``).

    Parameters
    ----------
    out_dir : str or os.PathLike
        Destination folder (default ``reports/paper``, relative to the current
        directory); replaced as a whole, atomically, when the report is complete.
    quick : bool
        Coarser output grids and a small Monte Carlo (20 runs at 25 Hz):
        every figure and table, in a fraction of the time (tests, previews).
    progress : bool
        One status line per step on stderr.
    seed : int
        Seed of the Monte Carlo realisations.
    mc_runs, mc_rate_hz : optional
        Monte Carlo size and IMU rate (default 100 runs at 50 Hz).

    Returns
    -------
    Path
        The report folder.
    """
    check_destination(Path(out_dir))  # before minutes of work, not after
    doc = paper_document(quick=quick, progress=progress, seed=seed, mc_runs=mc_runs, mc_rate_hz=mc_rate_hz)
    out = doc.write(out_dir)
    if progress:
        print(f"covana report: wrote {out}/index.html and README.md ({len(doc.figures)} figures, "
              f"{len(doc.tables)} tables) in {doc.runtime_s:.0f} s", file=sys.stderr, flush=True)
    return out
