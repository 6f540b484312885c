"""The report's figures: matplotlib Figures made without pyplot.

Every figure is a function of a case (:mod:`covana.report.cases`) returning a
:class:`matplotlib.figure.Figure` with no global state (PNGs are rendered by the
Agg canvas in :meth:`covana.report.document.ReportDocument.figure`), so it can
be used in a notebook too.
"""

from __future__ import annotations

import numpy as np

from covana.report.cases import (
    DRIFT_LABEL, GYRO_TERMS, MC_QUANTITIES, MC_SHORT, PAPER, SENSOR_LABEL, TOTAL_LABEL, BallisticCase,
    FlightCase, MonteCarloCheck, StationaryCase, mc_confidence,
)

_TERM_COLORS = {
    "scale factor": "tab:blue", "misalignment": "tab:orange", "fixed bias": "tab:green",
    "mass unbalance": "tab:red", "anisoelastic": "tab:purple", TOTAL_LABEL: "black", DRIFT_LABEL: "0.55",
}


def _figure(w: float, h: float):
    from matplotlib.figure import Figure

    return Figure(figsize=(w, h), layout="constrained")


def _length_scale(values) -> tuple[float, str]:
    """(divisor, unit) for a length series: km above 10 km, else m."""
    v = np.asarray(values, dtype=float)
    big = np.nanmax(np.abs(v)) if v.size and np.any(np.isfinite(v)) else 0.0
    return (1000.0, "km") if big >= 1e4 else (1.0, "m")


def robust_ylim(series, *, percentile: float = 99.0, spike_span: float = 1.0, pad: float = 0.08,
                pooled: bool = False, symmetric: bool = False):
    """Y-limits from the bulk of ``series``, so that brief spikes do not set the scale.

    The bulk is the widest of each series' own ``percentile`` and ``100 -
    percentile`` (so that many flat curves, e.g. a far better sensor's, do not make
    another's real feature, such as the drift of an outage, look like a spike;
    ``pooled``: of every finite value of every series pooled), widened to include
    0 (``symmetric``: +-the percentile of the magnitudes, the padding a fraction
    of that half-range).  A side of the range keeps the
    data's extreme unless it lies more than ``spike_span`` bulk spans beyond the
    bulk: then that side is the bulk's (``pad`` of its span beyond) and the values
    beyond it are clipped (:func:`mark_clipped` marks them).  A curve that grows
    steadily to its end keeps its whole range.

    Returns
    -------
    (low, high, clipped) : (float, float, bool)
    """
    parts = [np.asarray(y, dtype=float).ravel() for y in series]
    v = np.concatenate(parts) if parts else np.zeros(0)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return -1.0, 1.0, False
    if symmetric:
        parts = [np.abs(p) for p in parts]
        v = np.abs(v)
    if pooled:
        b_lo, b_hi = float(np.percentile(v, 100.0 - percentile)), float(np.percentile(v, percentile))
    else:
        own = [p[np.isfinite(p)] for p in parts]
        b_lo = min(float(np.percentile(p, 100.0 - percentile)) for p in own if p.size)
        b_hi = max(float(np.percentile(p, percentile)) for p in own if p.size)
    b_lo, b_hi = min(b_lo, 0.0), max(b_hi, 0.0)
    if symmetric:
        b_lo, b_hi = -b_hi, b_hi
        v = np.concatenate([v, -v])
    span = b_hi - b_lo if not symmetric else b_hi
    if span <= 0.0:
        span = max(float(np.max(np.abs(v))), 1e-12)
    lo_full, hi_full = min(float(v.min()), 0.0), max(float(v.max()), 0.0)
    clip_hi = hi_full > b_hi + spike_span * span
    clip_lo = lo_full < b_lo - spike_span * span
    hi = b_hi + pad * span if clip_hi else hi_full
    lo = b_lo - pad * span if clip_lo else lo_full
    full = hi - lo
    hi = hi if clip_hi else hi + pad * full
    lo = lo if clip_lo else lo - pad * full
    return lo, hi, bool(clip_hi or clip_lo)


def mark_clipped(ax, t, series: dict, low: float, high: float, unit: str, *, loc: str = "lower right") -> int:
    """Mark the values of ``series`` (label -> (y, color)) beyond [low, high]: a triangle
    at the axis edge where each clipped stretch peaks, and one note naming each clipped
    series' peak and its time.  Returns the number of clipped series."""
    t = np.asarray(t, dtype=float)
    notes = []
    for lab, (y, color) in series.items():
        y = np.asarray(y, dtype=float)
        out = np.isfinite(y) & ((y > high) | (y < low))
        if not np.any(out):
            continue
        k = np.flatnonzero(out)
        starts = np.flatnonzero(np.diff(np.concatenate([[-2], k])) > 1)  # stretches of clipped samples
        for a, b in zip(starts, np.append(starts[1:], len(k))):
            run = k[a:b]
            j = run[np.argmax(np.abs(y[run]))]
            up = y[j] > high
            ax.plot([t[j]], [high if up else low], "^" if up else "v", color=color, ms=6, clip_on=False,
                    zorder=5, markeredgecolor="black", markeredgewidth=0.5)
        j = k[np.argmax(np.abs(y[k]))]
        notes.append(f"{lab}: {y[j]:.3g} {unit} at {t[j]:.4g} s")
    if notes:
        x, ha = (0.99, "right") if loc.endswith("right") else (0.01, "left")
        ax.text(x, 0.02 if loc.startswith("lower") else 0.98, "beyond the axis (peak):\n" + "\n".join(notes),
                transform=ax.transAxes, ha=ha, va="bottom" if loc.startswith("lower") else "top", fontsize=7,
                color="0.2", bbox=dict(boxstyle="round,pad=0.3", fc="white", ec="0.7", alpha=0.9), zorder=6)
    return len(notes)


def _time_axis(t_s) -> tuple[np.ndarray, str]:
    t = np.asarray(t_s, dtype=float)
    if t.size and t[-1] > 6 * 3600:
        return t / 3600.0, "time (h)"
    return t, "time (s)"


def _north_east_m(lat_rad, lon_rad, lat0, lon0):
    """Local north/east offsets (m) from (lat0, lon0), radii at the start point."""
    from covana.nav.earth import WGS84

    R_N, R_E = WGS84.radii(lat0)
    return (np.asarray(lat_rad) - lat0) * R_N, (np.asarray(lon_rad) - lon0) * R_E * np.cos(lat0)


# ---------------------------------------------------------------------------
# figures
# ---------------------------------------------------------------------------
def fig_stationary(case: StationaryCase):
    """Fig. 6: pitch, roll, north and east position errors of the 41 h stationary run."""
    r = case.response
    t, tlabel = _time_axis(r.time_s)
    fig = _figure(11, 6.5)
    axs = fig.subplots(2, 2, sharex=True)
    panels = (("pitch_arcsec", "(a) pitch error", "pitch error (arcsec)"),
              ("roll_arcsec", "(b) roll error", "roll error (arcsec)"),
              ("pos_n_m", "(c) north position error", "north error (m)"),
              ("pos_e_m", "(d) east position error", "east error (m)"))
    for ax, (q, title, ylabel) in zip(axs.ravel(), panels):
        ax.plot(t, r[q], color="tab:blue", lw=0.9, label="signed response")
        ax.set_title(title)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.axhline(0.0, color="0.5", lw=0.5)
    for ax in axs[1]:
        ax.set_xlabel(tlabel)
    lat = np.degrees(float(case.analysis.reference.lat_rad[0]))
    fig.suptitle(f"Fig. 6 ({PAPER}): at rest at {lat:g} deg N for {r.time_s.iloc[-1] / 3600:.0f} h, "
                 "only a +0.01 deg/h bias on each gyro")
    return fig


def fig_flight_trajectory(case: FlightCase):
    """Fig. 7: the flight's ground track and altitude, with one Monte Carlo realisation
    of each sensor's computed trajectory beside the true one."""
    any_df = next(iter(case.realisations.values()))
    lat0, lon0 = np.radians(any_df.true_lat_deg.iloc[0]), np.radians(any_df.true_lon_deg.iloc[0])
    fig = _figure(13, 4.6)
    ax_track, ax_alt, ax_err = fig.subplots(1, 3)
    n, e = _north_east_m(np.radians(any_df.true_lat_deg), np.radians(any_df.true_lon_deg), lat0, lon0)
    ax_track.plot(e / 1000, n / 1000, color="black", lw=2.0, label="true")
    ax_alt.plot(any_df.time_s, any_df.true_h_m, color="black", lw=2.0, label="true")
    colors = {"dtg-t100": "tab:red", "fog-910": "tab:blue"}
    for name, df in case.realisations.items():
        lab = f"computed, {SENSOR_LABEL.get(name, name)}"
        c = colors.get(name)
        nn, ee = _north_east_m(np.radians(df.nav_lat_deg), np.radians(df.nav_lon_deg), lat0, lon0)
        ax_track.plot(ee / 1000, nn / 1000, "--", color=c, lw=1.3, label=lab)
        ax_alt.plot(df.time_s, df.nav_h_m, "--", color=c, lw=1.3, label=lab)
        ax_err.semilogy(df.time_s, np.hypot(df.pos_n_m, df.pos_e_m), color=c, lw=1.3,
                        label=f"{SENSOR_LABEL.get(name, name)} horizontal")
        ax_err.semilogy(df.time_s, np.abs(df.pos_d_m), ":", color=c, lw=1.3,
                        label=f"{SENSOR_LABEL.get(name, name)} |vertical|")
    ax_track.plot([0], [0], "ko", ms=5)
    ax_track.set_xlabel("east of start (km)")
    ax_track.set_ylabel("north of start (km)")
    ax_track.set_title("(a) ground track")
    ax_track.set_aspect("equal", adjustable="datalim")
    ax_alt.set_xlabel("time (s)")
    ax_alt.set_ylabel("altitude (m)")
    ax_alt.set_title("(b) altitude (baro-damped)")
    for kind, t0, _ in case.path.segment_times[1:]:
        ax_alt.axvline(t0, color="0.7", lw=0.6, ls=":")
    ax_err.set_xlabel("time (s)")
    ax_err.set_ylabel("position error of the realisation (m)")
    ax_err.set_title("(c) accumulated error")
    for ax in (ax_track, ax_alt, ax_err):
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    ax_err.set_ylim(bottom=1e-2)
    fig.suptitle(f"Fig. 7 ({PAPER}): flight trajectory, true and computed "
                 f"(one Monte Carlo realisation per sensor at {case.rate_hz:g} Hz, Table 1 errors as 1-sigma)")
    return fig


def fig_navigation_errors(analyses: dict, *, title: str,
                          quantities=("pos_n_m", "pos_e_m", "pos_d_m"), signed: bool = True):
    """Navigation errors of several analyses side by side (columns) per quantity (rows).

    Each panel shows the signed deterministic response (solid; Table 1's terms
    at their signed values) and the +-1-sigma envelope of the covariance
    (shaded; every term as a 1-sigma, random terms included).  A row shares one
    unit and one y-range across the columns (:func:`robust_ylim`: brief spikes are
    clipped and marked); the columns are titled by the keys of ``analyses`` as given.
    """
    labels = {"pos_n_m": "north position error", "pos_e_m": "east position error",
              "pos_d_m": "down position error", "vel_n_mps": "north velocity error (m/s)",
              "vel_e_mps": "east velocity error (m/s)", "vel_d_mps": "down velocity error (m/s)",
              "roll_arcsec": "roll error (arcsec)", "pitch_arcsec": "pitch error (arcsec)",
              "heading_arcsec": "heading error (arcsec)"}
    names = list(analyses)
    w = 5.2 if len(names) <= 3 else 4.2
    fig = _figure(w * len(names) + 0.8, 2.5 * len(quantities) + 0.8)
    axs = np.atleast_2d(fig.subplots(len(quantities), len(names), sharex="col", sharey="row", squeeze=False))
    sig = {n: analyses[n].sigma() for n in names}
    resp = {n: analyses[n].response() for n in names} if signed else {}
    for i, q in enumerate(quantities):
        k, unit = (1.0, "")
        if q.endswith("_m"):  # one unit for the row: every sensor's sigma and response
            k, unit = _length_scale(np.concatenate([sig[n][q].to_numpy() for n in names]
                                                   + [resp[n][q].to_numpy() for n in resp]))
        row, drawn = [], []
        for j, name in enumerate(names):
            t, tlabel = _time_axis(analyses[name].time_s)
            ax = axs[i, j]
            s = sig[name][q].to_numpy() / k
            ax.fill_between(t, -s, s, color="tab:blue", alpha=0.2, lw=0, label="±1-sigma (covariance)")
            curves = {"1-sigma": (s, "tab:blue")}
            row += [s, -s]
            if signed:
                y = resp[name][q].to_numpy() / k
                ax.plot(t, y, color="tab:red", lw=1.1, label="signed response")
                curves["signed response"] = (y, "tab:red")
                row.append(y)
            ax.axhline(0.0, color="0.5", lw=0.5)
            ax.grid(alpha=0.3)
            if j == 0:
                yl = labels.get(q, q)
                ax.set_ylabel(f"{yl} ({unit})" if unit else yl)
            if i == 0:
                ax.set_title(str(name))
            if i == len(quantities) - 1:
                ax.set_xlabel(tlabel)
            drawn.append((ax, t, curves))
        lo, hi, clipped = robust_ylim(row)
        axs[i, 0].set_ylim(lo, hi)
        if clipped:
            for ax, t, curves in drawn:
                mark_clipped(ax, t, curves, lo, hi, unit or labels.get(q, q).split("(")[-1].rstrip(")"))
    for j in range(len(names)):
        axs[0, j].legend(fontsize=8, loc="upper left")
    fig.suptitle(title)
    return fig


def fig_gyro_terms(panels: dict, *, title: str, axis: str = "N", show_f: bool = False, zoom: bool = False,
                   share_y: bool = False):
    """Gyro error by term, one panel per entry of ``panels``: ``title -> (DataFrame, labels)``.

    ``labels`` None plots every term, their total and the random drift's
    +-1-sigma band; otherwise only the listed term labels.  ``show_f`` adds the
    specific-force magnitude (g) on a right-hand axis.  ``zoom`` adds a second
    row with the terms other than the fixed bias, the y-axis limited to the
    bulk of their curves.  Every row's y-range comes from the bulk of its curves
    (:func:`robust_ylim`): short peaks, such as the scale-factor term in a fast
    roll-in, are clipped, marked at the edge and named with their peak value.
    ``share_y``: one y-range per row across the panels (sensors side by side).
    """
    rows = 2 if zoom else 1
    fig = _figure(6.2 * len(panels) + 0.6, 4.4 * rows + 0.2)
    axs = fig.subplots(rows, len(panels), squeeze=False, sharex="col", sharey="row" if share_y else False)
    drawn = {r: [] for r in range(rows)}
    for col, (ptitle, (df, only)) in enumerate(panels.items()):
        t = df.time_s.to_numpy()
        terms = [lab for _, lab in GYRO_TERMS] if only is None else list(only)
        for r in range(rows):
            ax = axs[r, col]
            shown = terms if r == 0 else [lab for lab in terms if lab != "fixed bias"]
            curves, values = {}, []
            if only is None and np.any(np.isfinite(df[DRIFT_LABEL])):
                s = df[DRIFT_LABEL].to_numpy()
                ax.fill_between(t, -s, s, color=_TERM_COLORS[DRIFT_LABEL], alpha=0.3, lw=0,
                                label="random drift ±1-sigma")
                values += [s, -s]
            for lab in shown:
                y = df[lab].to_numpy()
                zero = not np.any(y != 0.0)
                ax.plot(t, y, color=_TERM_COLORS.get(lab), lw=1.3, label=lab + (" (zero)" if zero else ""))
                curves[lab] = (y, _TERM_COLORS.get(lab))
                values.append(y)
            if only is None and r == 0:
                y = df[TOTAL_LABEL].to_numpy()
                ax.plot(t, y, color="black", lw=1.0, ls="--", label=TOTAL_LABEL)
                curves[TOTAL_LABEL] = (y, "black")
                values.append(y)
            ax.axhline(0.0, color="0.5", lw=0.5)
            ax.grid(alpha=0.3)
            if col == 0 or not share_y:
                ax.set_ylabel(f"{axis}-axis gyro error (deg/h)")
            if r == rows - 1:
                ax.set_xlabel("time (s)")
            if r == 0:
                ax.set_title(ptitle)
            else:
                ax.set_title("the terms other than the fixed bias (y-axis from their bulk)", fontsize=10)
            drawn[r].append((ax, t, curves, values))
            handles, labels = ax.get_legend_handles_labels()
            if show_f:
                ax2 = ax.twinx()
                ax2.plot(t, df.f_g, color="0.4", lw=1.0, ls=":", label="|specific force| (g)")
                ax2.set_ylabel("specific force magnitude (g)")
                h2, l2 = ax2.get_legend_handles_labels()
                handles, labels = handles + h2, labels + l2
            ax.legend(handles, labels, fontsize=8, loc="upper right")
    for r in range(rows):
        groups = [drawn[r]] if share_y else [[d] for d in drawn[r]]
        for group in groups:
            # the zoom row: the widest bulk of each smaller term (a plateau of one term is not a spike)
            vals = [v for _, _, _, vs in group for v in vs]
            lo, hi, clipped = (robust_ylim(vals) if r == 0 else
                               robust_ylim(vals, percentile=97.0, symmetric=True, pad=0.3))
            for ax, t, curves, _ in group:
                ax.set_ylim(lo, hi)
                if clipped:
                    mark_clipped(ax, t, curves, lo, hi, "deg/h", loc="lower left" if r == 0 else "lower right")
    fig.suptitle(title)
    return fig


def fig_flight_gyro(case: FlightCase):
    """Fig. 8c-d: north-axis gyro error by term along the flight, DTG and FOG."""
    panels = {f"({chr(ord('c') + i)}) {SENSOR_LABEL.get(n, n)}": (df, None)
              for i, (n, df) in enumerate(case.gyro_terms.items())}
    return fig_gyro_terms(panels, title=f"Fig. 8c-d ({PAPER}): north-axis gyro error by term of eq. 23, "
                                        "flight, Table 1 values as signed", zoom=True, share_y=True)


def fig_flight_navigation(case: FlightCase):
    """Fig. 8a-b: NED position errors of the flight, DTG and FOG."""
    return fig_navigation_errors({SENSOR_LABEL.get(n, n): a for n, a in case.analyses.items()},
                                 title=f"Fig. 8a-b ({PAPER}): NED navigation errors, flight "
                                                     "(baro-damped vertical channel)")


def fig_ballistic_trajectory(case: BallisticCase):
    """Fig. 9: the ballistic boost's trajectory, speed and specific force."""
    ref = case.reference
    lat0, lon0 = float(ref.lat_rad[0]), float(ref.lon_rad[0])
    n, e = _north_east_m(ref.lat_rad, ref.lon_rad, lat0, lon0)
    fig = _figure(13, 4.2)
    a1, a2, a3 = fig.subplots(1, 3)
    a1.plot(np.hypot(n, e) / 1000, ref.h_m / 1000, color="black")
    a1.set_xlabel("downrange (km)")
    a1.set_ylabel("altitude (km)")
    a1.set_title("(a) trajectory to burn-out")
    a1.set_aspect("equal", adjustable="datalim")
    t = ref.time_s
    a2.plot(t, np.linalg.norm(ref.v_n, axis=1), color="tab:blue", label="speed")
    a2.plot(t, -ref.v_n[:, 2], color="tab:green", ls="--", label="vertical speed")
    a2.set_xlabel("time (s)")
    a2.set_ylabel("speed (m/s)")
    a2.set_title("(b) velocity")
    a2.legend(fontsize=8)
    a3.plot(t, np.linalg.norm(case.f_b, axis=1) / 9.80665, color="tab:red", label="|specific force|")
    a3.plot(t, case.f_b[:, 0] / 9.80665, color="tab:orange", ls="--", label="body-x specific force")
    pitch = np.degrees(ref.euler_rad[:, 1])
    a3b = a3.twinx()
    a3b.plot(t, pitch, color="0.4", ls=":", label="pitch (deg)")
    a3b.set_ylabel("pitch (deg)")
    a3.set_xlabel("time (s)")
    a3.set_ylabel("specific force (g)")
    a3.set_title("(c) acceleration and pitch")
    h1, l1 = a3.get_legend_handles_labels()
    h2, l2 = a3b.get_legend_handles_labels()
    a3.legend(h1 + h2, l1 + l2, fontsize=8, loc="center left")
    for ax in (a1, a2, a3):
        ax.grid(alpha=0.3)
    fig.suptitle(f"Fig. 9 ({PAPER}): ballistic missile to burn-out (Scud-class stand-in: 130 kN, 5900 kg, 63 s)")
    return fig


def fig_ballistic_gyro(case: BallisticCase):
    """Fig. 10: north-axis gyro error of the ballistic boost by term, and the growth of
    the mass-unbalance and anisoelastic terms."""
    df = case.gyro_terms
    return fig_gyro_terms({"(a) north-axis gyro error by term": (df, None),
                           "(b) mass unbalance and anisoelastic": (df, ("mass unbalance", "anisoelastic"))},
                          title=f"Fig. 10 ({PAPER}): gyro error of the ballistic missile, DTG T-100", show_f=True)


def fig_ballistic_navigation(case: BallisticCase):
    """NED position errors of the ballistic boost (DTG)."""
    return fig_navigation_errors({SENSOR_LABEL["dtg-t100"]: case.analysis},
                                 title="Ballistic missile: NED navigation errors to burn-out, DTG T-100")


def fig_monte_carlo(check: MonteCarloCheck):
    """Monte Carlo against the covariance: sample/predicted sigma ratio with its interval
    per quantity and time, and the NEES per block against its chi-square bounds."""
    fig = _figure(13, 4.8)
    a1, a2 = fig.subplots(1, 2, width_ratios=(1.7, 1.0))
    qs = MC_QUANTITIES
    x = np.arange(len(qs))
    colors = ("tab:red", "tab:blue", "tab:green", "tab:purple")
    markers = ("o", "s", "^", "D", "v")
    times = list(check.times_s)
    n_s, n_t = len(check.scales), len(times)
    width = 0.8 / (n_s * n_t)
    for k, (label, d) in enumerate(check.scales.items()):
        c = d["compare"]
        for m, T in enumerate(times):
            sel = c[np.isclose(c.time_s, T)].set_index("quantity").reindex(list(qs))
            off = ((k * n_t + m) - (n_s * n_t - 1) / 2) * width
            yerr = np.vstack([sel.ratio - sel.ratio_ci_low, sel.ratio_ci_high - sel.ratio])
            a1.errorbar(x + off, sel.ratio, yerr=yerr, fmt=markers[m % 5], color=colors[k % 4], ms=4, capsize=2,
                        lw=0.9, label=f"{label}, t = {T:g} s")
    a1.axhline(1.0, color="black", lw=0.8)
    a1.set_xticks(x, [MC_SHORT[q] for q in qs], rotation=30, ha="right")
    a1.set_ylabel("sample sigma / predicted sigma")
    a1.set_title(f"(a) sigma ratio with its {100 * mc_confidence():g} % interval")
    a1.grid(alpha=0.3)
    a1.legend(fontsize=7, ncol=2)
    blocks = list(dict.fromkeys(next(iter(check.scales.values()))["nees"].block))
    for k, (label, d) in enumerate(check.scales.items()):
        ne = d["nees"]
        for b_i, b in enumerate(blocks):
            for m, T in enumerate(times):
                sel = ne[(ne.block == b) & np.isclose(ne.time_s, T)]
                if sel.empty:
                    continue
                xs = b_i + ((k * n_t + m) - (n_s * n_t - 1) / 2) * 0.12
                a2.plot([xs], sel.nees.to_numpy(), markers[m % 5], color=colors[k % 4],
                        label=f"{label}, t = {T:g} s" if b_i == 0 else None)
    ne0 = next(iter(check.scales.values()))["nees"]
    a2.axhspan(float(ne0.low.iloc[0]), float(ne0.high.iloc[0]), color="0.85", label="chi-square bounds")
    a2.axhline(3.0, color="black", lw=0.8)
    a2.set_xticks(np.arange(len(blocks)), blocks)
    a2.set_ylabel("average NEES (3 dof; 3 if consistent)")
    a2.set_title("(b) NEES per block")
    a2.grid(alpha=0.3)
    a2.legend(fontsize=7, ncol=2)
    fig.suptitle(f"Monte Carlo check of the flight, {SENSOR_LABEL.get(check.sensor_name, check.sensor_name)}: {check.runs} runs at {check.rate_hz:g} Hz "
                 "(nonlinear navigator) against the linear covariance")
    return fig
