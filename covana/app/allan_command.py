"""``covana allan``: the Allan deviation of a sensor model, or a sensor file fitted to a static log.

``covana allan SENSOR`` prints (and ``--plot`` draws) the Allan deviation of every
stochastic term of a sensor (catalogue name or file) and their total, per sensor type
and axis, from the closed forms of :mod:`covana.sensors.allan`; ``--format json``
prints records ``{sensor, axis, term, tau_s, adev, unit}`` (gyro deg/h, accel ug).

``covana allan --fit LOG.csv --out FITTED.toml`` fits the terms to a static log
(:mod:`covana.sensors.allan_fit`), writes the sensor file and prints the fitted terms
with their 95 % intervals; ``--format json`` prints records
``{sensor, axis, term, value, unit, ci_low, ci_high, chi2_red, note}``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from covana.app import options as opt
from covana.errors import CovanaValueError
from covana.report.allan_figure import AXES as _AXES, SENSOR_TYPES as _SENSORS
from covana.report.allan_figure import allan_axes as _figure, finish_axes as _finish
from covana.report.allan_figure import fig_allan_model as _plot_model, model_rows as _model_rows

_POINTS_PER_DECADE = 4


def register(sub) -> None:
    """Add ``allan`` to the sub-parsers ``sub``."""
    p = sub.add_parser("allan", help="Allan deviation of a sensor model per term, or fit a sensor file to a log",
                       description="Without --fit: the Allan deviation of every stochastic term of SENSOR "
                                   "(catalogue name or sensor file) and the total, per sensor type and axis, "
                                   "from the IMU sample time to --tau-max-s. With --fit LOG.csv --out F.toml: "
                                   "fit ARW/VRW, bias instability and RRW/acceleration random walk to the "
                                   "overlapping Allan deviation of a static log and write a sensor file.")
    p.add_argument("sensor", nargs="?", metavar="SENSOR", help="catalogue name or sensor TOML file (format: docs/sensor-format.md)")
    p.add_argument("--rate-hz", type=opt.positive("--rate-hz"), default=100.0,
                   help="IMU rate: the shortest tau is its sample time (default 100 Hz)")
    p.add_argument("--tau-max-s", type=opt.positive("--tau-max-s"), default=1e5,
                   help="longest tau (default 1e5 s)")
    p.add_argument("--fit", metavar="LOG.csv", default=None, help="fit a sensor file to this static log")
    p.add_argument("--out", metavar="FITTED.toml", default=None, help="the fitted sensor file (with --fit; format: docs/sensor-format.md)")
    p.add_argument("--terms", default=None, metavar="LIST",
                   help="terms to fit, comma-separated (default arw,bias_instability,rrw; "
                        "vrw and acc_rw are the accel words of arw and rrw; gauss_markov adds one "
                        "first-order Gauss-Markov term per axis)")
    p.add_argument("--plot", metavar="FILE.png", default=None, help="write the Allan deviation figure")
    p.add_argument("--format", choices=("table", "json"), default="table")
    p.set_defaults(func=cmd_allan)


def cmd_allan(args) -> int:
    if args.fit is None:
        for flag, value in (("--out", args.out), ("--terms", args.terms)):
            if value is not None:
                raise CovanaValueError(f"{flag}: only with --fit LOG.csv")
        if args.sensor is None:
            raise CovanaValueError("allan: expected SENSOR (catalogue name or file) or --fit LOG.csv")
        return _cmd_model(args)
    if args.sensor is not None:
        raise CovanaValueError(f"allan: give SENSOR or --fit LOG.csv, not both (found {args.sensor!r} and --fit)")
    if args.out is None:
        raise CovanaValueError("--out: required with --fit (the fitted sensor file, e.g. --out fitted.toml)")
    return _cmd_fit(args)


# --------------------------------------------------------------------------- the model


def _tau_grid(rate_hz: float, tau_max_s: float) -> np.ndarray:
    t0 = 1.0 / rate_hz
    if tau_max_s <= t0:
        raise CovanaValueError(f"--tau-max-s: expected more than the sample time {t0:g} s, found {tau_max_s:g} s")
    n = int(math.ceil(_POINTS_PER_DECADE * math.log10(tau_max_s / t0) - 1e-9)) + 1
    return np.logspace(math.log10(t0), math.log10(tau_max_s), n)


def _cmd_model(args) -> int:
    import pandas as pd

    from covana.sensors import load_sensor

    sensor = load_sensor(args.sensor)
    tau = _tau_grid(args.rate_hz, args.tau_max_s)
    rows = _model_rows(sensor, tau)
    if args.plot:
        path = _save(_plot_model(rows, getattr(sensor, "name", args.sensor)), args.plot)
    if args.format == "json":
        print(json.dumps(rows))
    else:
        df = pd.DataFrame(rows, columns=["sensor", "axis", "term", "tau_s", "adev", "unit"])
        for name, _channels, unit in _SENSORS:
            part = df[df.sensor == name]
            if part.empty:
                print(f"\n{name}: no stochastic terms")
                continue
            for axis in _AXES:
                sub = part[part.axis == axis]
                if sub.empty:
                    continue
                wide = sub.pivot(index="tau_s", columns="term", values="adev")
                cols = [c for c in dict.fromkeys(sub.term) if c != "total"] + ["total"]
                wide = wide[cols].reset_index()
                print(f"\nAllan deviation of {args.sensor}: {name} {axis}, {unit}")
                with pd.option_context("display.width", 250, "display.max_columns", 60,
                                       "display.float_format", "{:.4g}".format):
                    print(wide.to_string(index=False))
    if args.plot:
        _note(f"wrote {path}", args.format)
    return 0


def _note(text: str, fmt: str) -> None:
    """A status line: on stdout with a table, on stderr with JSON (stdout stays one JSON document)."""
    import sys

    print(text, file=sys.stderr if fmt == "json" else sys.stdout)


def _save(fig, path):
    from covana.studies.trade import save_figure

    return save_figure(fig, path, flag="--plot")


# --------------------------------------------------------------------------- the fit


def _cmd_fit(args) -> int:
    import pandas as pd

    from covana.io import write_text_atomic
    from covana.sensors.allan_fit import fit_log, fit_records, parse_terms, read_log, sensor_toml

    kinds = parse_terms(args.terms)
    log = read_log(args.fit)
    fits = fit_log(log, kinds)
    records = fit_records(fits)
    text = sensor_toml(fits, Path(args.out).stem, args.fit)
    if args.plot:  # first: a refused --plot leaves --out untouched
        path = _save(_plot_fit(fits, args.fit), args.plot)
    out = write_text_atomic(args.out, text, flag="--out")
    if args.format == "json":
        print(json.dumps(records))
    else:
        print(f"fit of {args.fit}: {log.n_samples} samples at {1.0 / log.dt_s:g} Hz "
              f"({log.n_samples * log.dt_s:g} s); 95 % intervals")
        df = pd.DataFrame(records)
        with pd.option_context("display.width", 250, "display.max_columns", 60, "display.max_colwidth", 120,
                               "display.float_format", "{:.4g}".format):
            print(df.to_string(index=False))
    for (sensor, axis), f in fits.items():
        if not f.ok:
            _note(f"warning: {sensor} {axis}: bad fit, reduced chi-square {f.chi2_red:.3g} over {f.dof} degrees of "
                  f"freedom: the terms fitted ({', '.join(f.kinds)}) do not describe this log", "json")
    _note(f"wrote {out}", args.format)
    if args.plot:
        _note(f"wrote {path}", args.format)
    return 0


def _plot_fit(fits, source: str):
    from scipy.stats import chi2

    from covana.sensors.allan_fit import ALL_KINDS, TERM_NAMES
    from covana.units import si_factor

    sensors = [s for s, _c, _u in _SENSORS if any(k[0] == s for k in fits)]
    fig, axs = _figure(len(sensors), 3)
    for i, name in enumerate(sensors):
        unit = next(u for s, _c, u in _SENSORS if s == name)
        k = si_factor(unit)
        for j, axis in enumerate(_AXES):
            ax = axs[i][j]
            ax.set_title(f"{name} {axis}")
            f = fits.get((name, axis))
            if f is None:
                ax.set_axis_off()
                continue
            # chi-square interval of each AVAR with nu degrees of freedom
            lo = f.adev * np.sqrt(f.nu / chi2.ppf(0.975, f.nu))
            hi = f.adev * np.sqrt(f.nu / chi2.ppf(0.025, f.nu))
            ax.fill_between(f.tau_s, lo / k, hi / k, color="0.85", label="data 95 %")
            ax.loglog(f.tau_s, f.adev / k, "o", ms=3, color="0.3", label="data")
            t = np.logspace(np.log10(f.tau_s.min()), np.log10(f.tau_s.max()), 100)
            model = f.model_avar(t)
            for kind in f.kinds:
                if np.any(model[kind] > 0):
                    resolved = f.terms[kind].value is not None
                    label = TERM_NAMES[name][ALL_KINDS.index(kind)] + ("" if resolved else " (not resolved)")
                    ax.loglog(t, np.sqrt(model[kind]) / k, "--" if resolved else ":", label=label)
            ax.loglog(t, np.sqrt(model["total"]) / k, "k-", lw=1.5, label="total")
            _finish(ax, unit)
    fig.suptitle(f"Allan deviation fit of {source}")
    return fig
