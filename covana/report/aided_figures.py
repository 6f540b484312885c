"""Figures and tables of aided scenarios: the true and design sigma histories (the
saw-tooth of the updates, the drift in an outage) and the drift over each outage.

Functions of :class:`covana.aided.closed_loop.AidedAnalysis` objects, returning a
matplotlib Figure or a DataFrame, with no global state.
"""

from __future__ import annotations

import numpy as np

#: (column of sigma(), axis label) of the history panels.
_PANELS = (("horiz_m", "horizontal DRMS (m)"), ("vel_n_mps", "north velocity (m/s)"),
           ("heading_arcsec", "heading (arcsec)"))


def _outages(aiding):
    """Every (a, b] outage of the aiding's measurements, with the measurement's label."""
    return [(m.label, a, b) for m in aiding.measurements for a, b in m.schedule.outages]


def _ylim(ax, series, t, after_s: float) -> None:
    """A log y range from the values after ``after_s`` (the start, where an error-free
    initial state gives zero sigma, would set it otherwise)."""
    v = np.concatenate([np.asarray(y)[(t > after_s) & (np.asarray(y) > 0)] for y in series])
    if v.size:
        ax.set_ylim(0.5 * v.min(), 2.0 * v.max())


def fig_aided_history(analyses: dict, *, title: str):
    """Per sensor (one colour): the true 1-sigma (solid) and the filter's design 1-sigma
    (dashed) of the horizontal position, the north velocity and the heading against time,
    outages shaded; on the right, the horizontal sigma zoomed on the updates just before
    the first outage (the saw-tooth: each update lowers the sigma, the free inertial
    propagation between updates raises it).

    ``analyses``: label -> AidedAnalysis on one scenario with one aiding.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 7.5), layout="constrained")
    names = [col for col, _ in _PANELS]
    axd = fig.subplot_mosaic([[n, "zoom" if i == 0 else f"legend{i}"] for i, n in enumerate(names)],
                             width_ratios=[3, 1])
    axs = [axd[n] for n in names]
    for n in names[1:]:
        axs[names.index(n)].sharex(axs[0])
    colors = [f"C{i}" for i in range(10)]
    first = next(iter(analyses.values()))
    outages = _outages(first.aiding)
    for _, a, b in outages:
        for ax in axs:
            ax.axvspan(a, b, color="0.9", zorder=0)
    t_end = float(first.time_s[-1])
    z1 = outages[0][1] + 2.0 if outages else min(t_end, 0.5 * t_end + 5.0)
    z0 = max(0.0, z1 - 10.0)
    handles = []
    curves = {n: [] for n in names}
    zoom = axd["zoom"]
    # the design curves' dashes interleave (each sensor's offset by one dash): two filters
    # that believe the same (sensors differing only in terms the filter neither estimates
    # nor models) show both colours instead of the last one drawn
    n_s = len(analyses)
    dash = 3.0
    for k, ((s_label, an), color) in enumerate(zip(analyses.items(), colors)):
        true, design = an.sigma(), an.design_sigma()
        t = true.time_s.to_numpy()
        ls = (k * dash, (dash, dash * max(1, n_s - 1)))
        for ax, col in zip(axs, names):
            h1, = ax.plot(t, true[col], color=color, lw=1.2, label=f"{s_label}: true")
            h2, = ax.plot(t, design[col], color=color, lw=1.0, ls=ls, label=f"{s_label}: design")
            curves[col] += [true[col].to_numpy(), design[col].to_numpy()]
            if col == names[0]:
                handles += [h1, h2]
        w = (t >= z0) & (t <= z1)
        zoom.plot(t[w], true.horiz_m.to_numpy()[w], color=color, lw=1.2, marker=".", ms=3)
        zoom.plot(t[w], design.horiz_m.to_numpy()[w], color=color, lw=1.0, ls=ls)
    t_all = first.time_s
    for ax, (col, ylabel) in zip(axs, _PANELS):
        ax.set_yscale("log")
        _ylim(ax, curves[col], t_all, min(10.0, 0.05 * t_end))
        ax.set_ylabel(ylabel)
        ax.grid(True, which="both", alpha=0.3)
    axs[-1].set_xlabel("time (s)")
    zoom.set_yscale("log")
    zoom.set_title(f"horizontal, {z0:g}-{z1:g} s", fontsize=9)
    zoom.set_xlabel("time (s)")
    zoom.grid(True, which="both", alpha=0.3)
    for i in range(1, len(names)):
        axd[f"legend{i}"].axis("off")
    axd["legend1"].legend(handles=handles, fontsize=8, loc="upper left", frameon=False)
    fig.suptitle(title)
    labels = [axs[0].annotate(f"{' and '.join(names)} outage", (0.5 * (a + b), 1.0),
                              xycoords=axs[0].get_xaxis_transform(), xytext=(0, _LABEL_PAD_PT),
                              textcoords="offset points", ha="center", va="bottom", fontsize=8, color="0.35")
              for a, b, names in _outage_spans(outages)]
    _stack_labels(fig, labels)
    return fig


#: The outage labels' gap above the axes and between their rows (points).
_LABEL_PAD_PT, _LABEL_ROW_PT = 2.0, 11.0


def _outage_spans(outages):
    """(a, b, labels) of each distinct outage span of ``outages`` ((label, a, b) rows), in
    time order: the aids that share an outage named in one label, not in labels drawn over
    each other."""
    spans = {}
    for label, a, b in outages:
        names = spans.setdefault((float(a), float(b)), [])
        if label not in names:
            names.append(label)
    return [(a, b, names) for (a, b), names in sorted(spans.items())]


def outage_spans(aiding):
    """(a, b, labels) of each distinct outage span of ``aiding``'s measurements, in time order
    (:func:`_outage_spans` of :func:`_outages`)."""
    return _outage_spans(_outages(aiding))


def _stack_labels(fig, labels, gap_px: float = 4.0) -> None:
    """Put each outage label (annotations above the top axes) in the lowest row where it clears
    the labels already there by ``gap_px``, their extents measured on the laid-out figure
    (overlapping or nearby outages get stacked labels); repeated until the rows hold, as a
    taller label area can move the axes."""
    if len(labels) < 2:
        return
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    renderer = (fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)).get_renderer()
    rows = None
    for _ in range(4):
        fig.draw_without_rendering()
        boxes = [t.get_window_extent(renderer) for t in labels]
        new, placed = [], []  # placed: per row, the (x0, x1) of its labels
        for i in sorted(range(len(labels)), key=lambda i: boxes[i].x0):
            x0, x1 = boxes[i].x0 - gap_px, boxes[i].x1 + gap_px
            r = next((r for r, row in enumerate(placed) if all(x1 <= u0 or x0 >= u1 for u0, u1 in row)), len(placed))
            if r == len(placed):
                placed.append([])
            placed[r].append((x0, x1))
            new.append((i, r))
        new = dict(new)
        if new == rows:
            return
        rows = new
        for i, t in enumerate(labels):
            t.xyann = (0, _LABEL_PAD_PT + _LABEL_ROW_PT * rows[i])


def outage_table(analyses: dict):
    """The drift over each outage (a, b]: true and design horizontal 1-sigma at a and at b
    per sensor, and the true / design ratio at b.  Needs a and b among the output times."""
    import pandas as pd

    rows = []
    for s_label, an in analyses.items():
        true, design = an.sigma(), an.design_sigma()
        t = true.time_s.to_numpy()
        for label, a, b in _outages(an.aiding):
            ia, ib = int(np.argmin(np.abs(t - a))), int(np.argmin(np.abs(t - b)))
            if abs(t[ia] - a) > 1e-6 or abs(t[ib] - b) > 1e-6:
                continue
            ht, hd = true.horiz_m.to_numpy(), design.horiz_m.to_numpy()
            rows.append({"sensor": s_label, "aid": label, "outage": f"({a:g}, {b:g}] s",
                         "true_start_m": ht[ia], "true_end_m": ht[ib], "design_start_m": hd[ia],
                         "design_end_m": hd[ib], "true/design_end": ht[ib] / hd[ib] if hd[ib] > 0 else np.nan})
    return pd.DataFrame(rows)


def history_times(path_duration_s: float, aiding, extra=()) -> np.ndarray:
    """Output times that show the saw-tooth: four per interval of the fastest periodic aid
    (at most 4 Hz, at least 601 points), the outage ends, and ``extra``."""
    rate = max([m.schedule.rate_hz for m in aiding.measurements if m.schedule.rate_hz] or [1.0])
    step = 1.0 / (4.0 * min(rate, 1.0)) if rate <= 1.0 else 0.25
    T = float(path_duration_s)
    n = int(min(max(T / step, 600), 20000))
    t = np.linspace(0.0, T, n + 1)
    ends = [x for _, a, b in _outages(aiding) for x in (a, b) if 0 <= x <= T]
    return np.unique(np.concatenate([t, ends, np.asarray(list(extra), dtype=float)]))
