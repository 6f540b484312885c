"""The paper's three cases computed for the report, and the gyro error by term.

Each case function runs the library (:func:`covana.lincov.propagate.analyse`,
:mod:`covana.lincov.modes`, :mod:`covana.montecarlo.campaign`) on one case of
Hong, Kwon & Kwon (2000), section V, and returns a dataclass the figures
(:mod:`covana.report.figures`) and tables (:mod:`covana.report.tables`) read:

* :func:`stationary_case`: the 41 h stationary run and its periods (Fig. 6);
* :func:`flight_case`: the 600 s flight with the DTG and the FOG (Figs. 7, 8);
* :func:`ballistic_case`: the 63 s ballistic boost with the DTG (Figs. 9, 10);
* :func:`monte_carlo_check`: the flight's Monte Carlo against the covariance.

:func:`gyro_error_terms` is the north-axis gyro error by term of eq. 23
(Figs. 8c-d, 10).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from covana.errors import CovanaValueError
from covana.units import ARCSEC, DEG, DEG_PER_H

#: Gyro terms of eq. 23 with a signed value: (source name, label).
GYRO_TERMS = (
    ("gyro.scale_factor", "scale factor"),
    ("gyro.misalignment", "misalignment"),
    ("gyro.bias", "fixed bias"),
    ("gyro.mass_unbalance", "mass unbalance"),
    ("gyro.anisoelastic", "anisoelastic"),
)
TOTAL_LABEL = "total (deterministic)"
DRIFT_LABEL = "random drift 1-sigma"
#: The paper, as cited in titles.
PAPER = "Hong, Kwon & Kwon (2000)"
_FLIGHT_SENSORS = ("dtg-t100", "fog-910")
#: Display names of the paper's sensors.
SENSOR_LABEL = {"dtg-t100": "DTG T-100", "fog-910": "FOG-910"}
_AXES_NED = {"N": 0, "E": 1, "D": 2}


def mc_confidence() -> float:
    """The confidence of the Monte Carlo checks' intervals (:data:`covana.montecarlo.campaign.DEFAULT_CONFIDENCE`)."""
    from covana.montecarlo.campaign import DEFAULT_CONFIDENCE

    return DEFAULT_CONFIDENCE


#: Quantities of the Monte Carlo check, and their short names.
MC_QUANTITIES = ("pos_n_m", "pos_e_m", "pos_d_m", "vel_n_mps", "vel_e_mps", "vel_d_mps",
                 "phi_n_arcsec", "phi_e_arcsec", "phi_d_arcsec")
MC_SHORT = {"pos_n_m": "pos N", "pos_e_m": "pos E", "pos_d_m": "pos D", "vel_n_mps": "vel N",
            "vel_e_mps": "vel E", "vel_d_mps": "vel D", "phi_n_arcsec": "phi N", "phi_e_arcsec": "phi E",
            "phi_d_arcsec": "phi D"}


def slice_analysis(a, times_s):
    """The Analysis at some of its output times (nearest), for budgets."""
    from covana.nav.trajectory import Trajectory

    idx = np.array([int(np.argmin(np.abs(a.time_s - t))) for t in np.atleast_1d(times_s)])
    ref = a.reference
    if ref is not None:
        ref = Trajectory(**{f.name: getattr(ref, f.name)[idx] for f in dataclasses.fields(ref)})
    return dataclasses.replace(a, time_s=a.time_s[idx], S=a.S[idx], P_noise=a.P_noise[idx], H=a.H[idx],
                               reference=ref)


def _grid(duration_s: float, step_s: float) -> np.ndarray:
    t = np.arange(0.0, duration_s + 1e-9, step_s)
    if duration_s - t[-1] > 1e-9:
        t = np.append(t, duration_s)
    return t


# ---------------------------------------------------------------------------
# gyro error by term (Figs. 8c-d, 10)
# ---------------------------------------------------------------------------
def gyro_error_terms(path, sensor, times_s, *, axis: str = "N"):
    """The gyro error of each term of eq. 23 resolved on one navigation axis.

    For each term the signed body-rate error ``d omega_b = B_term(t) p_term``
    (``SourceSet.coupling`` of the true ``omega_ib_b`` and ``f_b`` from
    inverse mechanization, times the term's signed values) is resolved in n,
    ``C_nb @ d omega_b``, and the row of ``axis`` kept.  The random drift has
    no signed value: its column is the 1-sigma of the same component,
    ``sqrt(sum_j C_aj^2 sigma_j^2)`` (Gauss-Markov or random-constant drift;
    NaN for a white or random-walk drift, whose rate has no finite sigma).

    Parameters
    ----------
    path : Path
        Reference path (``covana.nav.trajectory``).
    sensor : SensorModel
    times_s : array_like
        Times in [0, path.duration_s].
    axis : {"N", "E", "D"}

    Returns
    -------
    pandas.DataFrame
        ``time_s``, one column per label of :data:`GYRO_TERMS`,
        :data:`TOTAL_LABEL` (their sum) and :data:`DRIFT_LABEL`, in deg/h;
        plus ``f_g``, the specific-force magnitude in g.
    """
    import pandas as pd

    from covana.errors import choice_error
    from covana.nav.imu import inverse_mechanization
    from covana.sensors.sources import SourceSet

    if axis not in _AXES_NED:
        raise choice_error("axis", axis, _AXES_NED)
    row = _AXES_NED[axis]
    t = np.asarray(times_s, dtype=float).ravel()
    ref = path.evaluate(t)
    f_b, omega_ib_b = inverse_mechanization(ref)
    src = SourceSet(sensor)
    B = src.coupling(omega_ib_b, f_b)[:, 0:3, :]  # gyro channels, (T, 3, P)
    c = ref.C_nb[:, row, :]  # (T, 3)
    val = src.value
    out = {"time_s": t}
    total = np.zeros(len(t))
    for name, label in GYRO_TERMS:
        idx = [k for k, p in enumerate(src.parameters) if p.source == name]
        if idx:
            d_omega_b = B[:, :, idx] @ val[idx]
            y = np.einsum("tj,tj->t", c, d_omega_b) / DEG_PER_H
        else:
            y = np.zeros(len(t))
        out[label] = y
        total = total + y
    out[TOTAL_LABEL] = total
    sig = np.zeros(3)
    ok = True
    for noise in src.noise:
        if noise.source == "gyro.random_drift":
            if noise.model == "gauss-markov":
                sig[[ch for ch in noise.channels]] = noise.sigma
            else:
                ok = False
    for p in src.parameters:  # a random-constant drift rides as parameters
        if p.source == "gyro.random_drift":
            sig["xyz".index(p.axis)] = p.sigma
    out[DRIFT_LABEL] = np.sqrt(np.einsum("tj,j->t", c**2, sig**2)) / DEG_PER_H if ok else np.full(len(t), np.nan)
    out["f_g"] = np.linalg.norm(f_b, axis=1) / 9.80665
    return pd.DataFrame(out)


# ---------------------------------------------------------------------------
# the cases
# ---------------------------------------------------------------------------
@dataclass
class StationaryCase:
    """The 41 h stationary run (Fig. 6) and its periods."""

    path: object
    sensor: object
    analysis: object
    response: object
    measured: dict  # quantity -> tuple of modes.Period (or None when the fit failed)
    modes: object  # modes.ModeReport of the baro-damped stationary F
    closed_form: dict


def stationary_case(*, quick: bool = False, every_s: float | None = None) -> StationaryCase:
    """Propagate ``paper-stationary`` (0.01 deg/h gyro bias) at rest for 41 h (paper Fig. 6).

    ``every_s`` is the output interval (60 s; 240 s when ``quick``).  The
    41 h are kept in quick mode: at rest the propagation takes well under a
    second and a shorter record cannot resolve the Foucault beat.
    """
    from covana.lincov.modes import closed_form_periods, eigen_periods, measure_periods
    from covana.lincov.propagate import analyse
    from covana.sensors.catalogue import load_sensor
    from covana.nav.trajectory import scenario

    every = every_s or (240.0 if quick else 60.0)
    path = scenario("stationary")
    sensor = load_sensor("paper-stationary")
    a = analyse(path, sensor, times_s=_grid(path.duration_s, every))
    resp = a.response()
    lat0 = float(a.reference.lat_rad[0])
    h0 = float(a.reference.h_m[0])
    measured = {}
    for q in ("pitch_arcsec", "roll_arcsec", "pos_n_m", "pos_e_m"):
        try:
            measured[q] = measure_periods(resp.time_s.to_numpy(), resp[q].to_numpy(), lat_rad=lat0, h_m=h0)
        except CovanaValueError:
            measured[q] = None
    modes = eigen_periods(lat0, h0, baro=a.info["baro"])
    return StationaryCase(path=path, sensor=sensor, analysis=a, response=resp, measured=measured, modes=modes,
                          closed_form=closed_form_periods(lat0, h0))


@dataclass
class FlightCase:
    """The general flight with the DTG and the FOG (Figs. 7, 8)."""

    path: object
    sensors: dict  # name -> SensorModel
    analyses: dict  # name -> Analysis (history)
    gyro_terms: dict  # name -> DataFrame of gyro_error_terms (north axis)
    realisations: dict  # name -> DataFrame of montecarlo.simulate
    rate_hz: float
    seed: int


def flight_case(*, quick: bool = False, seed: int = 0, rate_hz: float | None = None) -> FlightCase:
    """The 600 s flight with ``dtg-t100`` and ``fog-910``: covariance and signed response
    every 1 s (2 s quick), the north-axis gyro error by term every 0.2 s (1 s quick), and
    one Monte Carlo realisation of each sensor's computed trajectory at ``rate_hz``
    (50 Hz; 25 Hz quick)."""
    from covana.montecarlo.simulate import simulate
    from covana.lincov.propagate import analyse
    from covana.sensors.catalogue import load_sensor
    from covana.nav.trajectory import scenario

    path = scenario("flight")
    rate = rate_hz or (25.0 if quick else 50.0)
    sensors = {n: load_sensor(n) for n in _FLIGHT_SENSORS}
    times = _grid(path.duration_s, 2.0 if quick else 1.0)
    term_times = _grid(path.duration_s, 1.0 if quick else 0.2)
    analyses, terms, real = {}, {}, {}
    for i, (name, s) in enumerate(sensors.items()):
        analyses[name] = analyse(path, s, times_s=times)
        terms[name] = gyro_error_terms(path, s, term_times, axis="N")
        real[name] = simulate("flight", s, seed=seed + i, rate_hz=rate, every_s=2.0 if quick else 1.0)
    return FlightCase(path=path, sensors=sensors, analyses=analyses, gyro_terms=terms, realisations=real,
                      rate_hz=rate, seed=seed)


@dataclass
class BallisticCase:
    """The 63 s ballistic boost with the DTG (Figs. 9, 10)."""

    path: object
    sensor: object
    analysis: object
    gyro_terms: object
    reference: object  # Trajectory sampled for Fig. 9
    f_b: np.ndarray


def ballistic_case(*, quick: bool = False) -> BallisticCase:
    """The boost to burn-out with ``dtg-t100``: covariance and response every 0.25 s
    (0.5 s quick), gyro error by term every 0.05 s (0.25 s quick)."""
    from covana.nav.imu import inverse_mechanization
    from covana.lincov.propagate import analyse
    from covana.sensors.catalogue import load_sensor
    from covana.nav.trajectory import scenario

    path = scenario("ballistic")
    s = load_sensor("dtg-t100")
    a = analyse(path, s, times_s=_grid(path.duration_s, 0.5 if quick else 0.25))
    tt = _grid(path.duration_s, 0.25 if quick else 0.05)
    ref = path.evaluate(tt)
    f_b, _ = inverse_mechanization(ref)
    return BallisticCase(path=path, sensor=s, analysis=a, gyro_terms=gyro_error_terms(path, s, tt, axis="N"),
                         reference=ref, f_b=f_b)


@dataclass
class MonteCarloCheck:
    """Monte Carlo of the flight with fog-910 at full Table 1 scale and scaled down."""

    runs: int
    rate_hz: float
    times_s: tuple
    seed: int
    scales: dict  # label -> dict(factor, result, analysis, compare, nees)
    sensor_name: str = "fog-910"
    info: dict = field(default_factory=dict)


def monte_carlo_check(*, quick: bool = False, runs: int | None = None, rate_hz: float | None = None,
                      factors=(1.0, 0.1), seed: int = 0, progress: bool = False) -> MonteCarloCheck:
    """Run the nonlinear navigator on the flight with fog-910 scaled by each factor.

    The same seed is used for every factor: in the linear regime the
    realisations of a scaled sensor are exactly the full-scale ones scaled,
    so a difference between the factors' ratios is the model's nonlinearity,
    not sampling noise.  Default 100 runs at 50 Hz (20 runs at 25 Hz quick).
    """
    from covana.montecarlo.campaign import Campaign, compare, nees, run_campaign
    from covana.lincov.propagate import analyse
    from covana.sensors.catalogue import load_sensor
    from covana.nav.trajectory import scenario

    n = runs or (20 if quick else 100)
    rate = rate_hz or (25.0 if quick else 50.0)
    times = (150.0, 300.0, 600.0)
    path = scenario("flight")
    base = load_sensor("fog-910")
    scales = {}
    for f in factors:
        s = base if f == 1.0 else base.scaled(f)
        label = "full scale" if f == 1.0 else f"{f:g}x"
        res = run_campaign(Campaign("flight", s, times, rate_hz=rate), n, seed=seed, progress=progress)
        a = analyse(path, s, times_s=list(times))
        scales[label] = {"factor": f, "result": res, "analysis": a, "compare": compare(res, a),
                         "nees": nees(res, a)}
    return MonteCarloCheck(runs=n, rate_hz=rate, times_s=times, seed=seed, scales=scales)
