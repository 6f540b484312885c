"""The error terms of a sensor file: names, datasheet units, valid ranges, value parsing.

Every term has a dotted name (``gyro.bias``), a datasheet unit
(:data:`TERM_UNITS`; a noise term's sigma has one per stochastic model,
:data:`NOISE_UNITS`) and a valid range (:data:`TERM_LIMITS`,
:data:`NOISE_LIMITS`, :data:`TAU_RANGE_S`).  The helpers here turn one
datasheet value (a number in the term's unit, a string with its own unit, a
scalar, 3-vector or 3x3 matrix of them) into SI and back; the models that hold
the values are in :mod:`covana.sensors.model`.

Valid ranges
------------
The ceilings are physically absurd for any inertial sensor, so no real
datasheet is refused, yet small enough that every variance (sigma^2), every
driving noise density (2 sigma^2 / tau) and every product with a trajectory
(specific force up to ~1e3 m/s^2, rates up to ~1e2 rad/s, durations up to a
year, 3.2e7 s) stays below ~1e100, far from the float maximum 1.8e308.  Before
them, a "1e308 deg/h" gyro bias gave sigmas of 1e154 and percentages of inf.

* rate terms of the gyro (bias, noise, g-sensitive terms per g and per g^2):
  1e7 deg/h = 48 rad/s = 2800 deg/s, above the full-scale range of any gyro;
* acceleration terms of the accelerometer: 1e10 ug = 1e4 g, above the range
  of any navigation accelerometer;
* scale factors: 1e6 ppm (a 100 % error: the output doubled or nulled);
* misalignments and initial attitude: 648000 arcsec = 180 deg, beyond which an
  angle repeats (the small-angle error model is long invalid before that);
* initial velocity 1e4 m/s (above orbital speed), initial position 1e7 m
  (more than the Earth's radius), baro bias and noise 1e5 m (the height of the
  atmosphere);
* correlation times: :data:`TAU_RANGE_S`.
"""

from __future__ import annotations

from types import MappingProxyType

import math

import numpy as np

from covana.errors import CovanaValueError
from covana.units import si_factor, to_si

#: The stochastic models of a noise term.
NOISE_MODELS = ("white", "random-constant", "random-walk", "gauss-markov")

#: The model assumed when a sensor file gives a noise term without ``model``.
DEFAULT_NOISE_MODEL = "gauss-markov"

#: The correlation time assumed with :data:`DEFAULT_NOISE_MODEL` when neither
#: ``model`` nor ``tau`` is given (s): 1 h.
DEFAULT_TAU_S = 3600.0

#: The datasheet unit of every term: bare numbers in sensor files take it, and
#: :meth:`SensorModel.to_dict` writes it.  For the noise terms the entry is the
#: unit of sigma for the Gauss-Markov and random-constant models; see
#: :data:`NOISE_UNITS` for the others.  ``<noise>.tau`` is the correlation time.
TERM_UNITS = {
    "gyro.scale_factor": "ppm",
    "gyro.misalignment": "arcsec",
    "gyro.bias": "deg/h",
    "gyro.mass_unbalance": "deg/h/g",
    "gyro.anisoelastic": "deg/h/g^2",
    "gyro.random_drift": "deg/h",
    "gyro.random_drift.tau": "s",
    "accel.scale_factor": "ppm",
    "accel.misalignment": "arcsec",
    "accel.bias": "ug",
    "accel.vibro_pendulous": "ug/g^2",
    "accel.random_bias": "ug",
    "accel.random_bias.tau": "s",
    "initial.roll": "deg",
    "initial.pitch": "deg",
    "initial.heading": "deg",
    "initial.velocity": "m/s",
    "initial.position": "m",
    "baro.bias": "m",
    "baro.noise": "m",
    "baro.noise.tau": "s",
}

#: The unit of a noise term's sigma, by model.
NOISE_UNITS = {
    "gyro.random_drift": {
        "white": "deg/sqrt(h)",
        "random-constant": "deg/h",
        "random-walk": "deg/h/sqrt(h)",
        "gauss-markov": "deg/h",
    },
    "accel.random_bias": {
        "white": "ug/sqrt(Hz)",
        "random-constant": "ug",
        "random-walk": "ug/sqrt(h)",
        "gauss-markov": "ug",
    },
    "baro.noise": {
        "white": "m/sqrt(Hz)",
        "random-constant": "m",
        "random-walk": "m/sqrt(h)",
        "gauss-markov": "m",
    },
}

#: The noise terms (one stochastic model each), by dotted name.
NOISE_TERMS = tuple(NOISE_UNITS)

# kind of every term, by section: vec3, mat3, misalign, scalar, noise
_TERMS = {
    "gyro": {
        "scale_factor": "mat3",
        "misalignment": "misalign",
        "bias": "vec3",
        "mass_unbalance": "mat3",
        "anisoelastic": "mat3",
        "random_drift": "noise",
    },
    "accel": {
        "scale_factor": "mat3",
        "misalignment": "misalign",
        "bias": "vec3",
        "vibro_pendulous": "mat3",
        "random_bias": "noise",
    },
    "initial": {
        "roll": "scalar",
        "pitch": "scalar",
        "heading": "scalar",
        "velocity": "vec3",
        "position": "vec3",
    },
    "baro": {"bias": "scalar", "noise": "noise"},
}
# the datasheet stochastic terms (any number per sensor type, each its own error source)
_TERMS["gyro"].update(arw="white", rrw="random-walk", bias_instability="flicker", gauss_markov="gm-list")
_TERMS["accel"].update(vrw="white", acc_rw="random-walk", bias_instability="flicker", gauss_markov="gm-list")

#: The kind of every term of a sensor file, by section and key (read-only): "vec3",
#: "mat3", "misalign", "scalar", "noise", or a datasheet term's kind
#: (:data:`STOCHASTIC_KINDS`), for tools that lay out a sensor's terms (the GUI's editor).
TERM_KINDS = MappingProxyType({section: MappingProxyType(keys) for section, keys in _TERMS.items()})

#: The kinds of the datasheet stochastic terms (``gyro.arw``, ...) of :data:`STOCHASTIC_UNITS`.
STOCHASTIC_KINDS = ("white", "random-walk", "flicker", "gm-list")

#: The datasheet unit of every datasheet stochastic term (bare numbers take it,
#: :meth:`SensorModel.to_dict` writes it).  A string in any unit of the same
#: dimension is accepted (deg/s/sqrt(Hz), rad/sqrt(s) for ``gyro.arw``); a unit
#: of another dimension (deg/h for an ARW) is refused naming the key.
STOCHASTIC_UNITS = {
    "gyro.arw": "deg/sqrt(h)",
    "gyro.rrw": "deg/h/sqrt(h)",
    "gyro.bias_instability": "deg/h",
    "gyro.gauss_markov": "deg/h",
    "accel.vrw": "ug/sqrt(Hz)",
    "accel.acc_rw": "ug/sqrt(h)",
    "accel.bias_instability": "ug",
    "accel.gauss_markov": "ug",
}

#: The default band of a bias instability's Gauss-Markov approximation (s).
FLICKER_BAND_S = (1.0, 1e4)
_NOISE_KEYS = ("sigma", "model", "tau")
_ATTITUDE = ("roll", "pitch", "heading")

_GYRO_MAX = 1e7       # deg/h and its per-g, per-g^2, per-sqrt(h) relatives
_ACCEL_MAX = 1e10     # ug and relatives: 1e4 g
_SCALE_MAX = 1e6      # ppm: 100 %
_ANGLE_MAX = 648000.0  # arcsec: 180 deg
_BARO_MAX = 1e5       # m: the height of the atmosphere

#: The largest valid |value| of every non-noise term, in its datasheet unit
#: (:data:`TERM_UNITS`); see the module docstring for why.
TERM_LIMITS = {
    "gyro.scale_factor": _SCALE_MAX,
    "gyro.misalignment": _ANGLE_MAX,
    "gyro.bias": _GYRO_MAX,
    "gyro.mass_unbalance": _GYRO_MAX,
    "gyro.anisoelastic": _GYRO_MAX,
    "accel.scale_factor": _SCALE_MAX,
    "accel.misalignment": _ANGLE_MAX,
    "accel.bias": _ACCEL_MAX,
    "accel.vibro_pendulous": _ACCEL_MAX,
    "initial.roll": 180.0,
    "initial.pitch": 180.0,
    "initial.heading": 180.0,
    "initial.velocity": 1e4,
    "initial.position": 1e7,
    "baro.bias": _BARO_MAX,
}

#: The largest valid value of every datasheet stochastic term, in its unit (:data:`STOCHASTIC_UNITS`);
#: the smallest is 0.
STOCHASTIC_LIMITS = {k: (_GYRO_MAX if k.startswith("gyro") else _ACCEL_MAX) for k in STOCHASTIC_UNITS}

#: The largest valid sigma of every noise term, by model, in its unit (:data:`NOISE_UNITS`).
NOISE_LIMITS = {
    "gyro.random_drift": dict.fromkeys(NOISE_MODELS, _GYRO_MAX),
    "accel.random_bias": dict.fromkeys(NOISE_MODELS, _ACCEL_MAX),
    "baro.noise": dict.fromkeys(NOISE_MODELS, _BARO_MAX),
}

#: The valid Gauss-Markov correlation times (s), both ends included.  The floor
#: is fixed here because the sensor layer does not know the model step: 1 ms
#: is shorter than any inertial sensor's bandwidth (a process that fast is
#: white noise, model = "white", sigma = sigma_gm sqrt(2 tau)).  The model step
#: sets a stricter limit, checked by the analysis: the Van Loan
#: discretization of covana.lincov gives NaN once dt / tau exceeds ~1e3.
#: The ceiling, 1e12 s (31,700 years), is a random constant
#: (model = "random-constant") for any analysis.
TAU_RANGE_S = (1e-3, 1e12)

def _show(value, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _term_paths():
    paths = []
    for section, keys in _TERMS.items():
        for key, kind in keys.items():
            paths.append(f"{section}.{key}")
            if kind == "noise":
                paths += [f"{section}.{key}.sigma", f"{section}.{key}.tau"]
    return paths


def _num(value, unit: str, name: str) -> float:
    """One quantity to SI: a number in ``unit`` or a string with its own unit."""
    if isinstance(value, str):
        try:  # a bare number in a string ("5") takes the unit too
            value = float(value.strip())
        except ValueError:
            pass
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    x = to_si(value, unit, name=name)
    if not math.isfinite(x):
        raise CovanaValueError(f"{name}: expected a finite value in {unit}, found {_show(value)}")
    return x


def _shape_of(value, name: str):
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, (list, tuple)):
        return (), value
    if all(not isinstance(e, (list, tuple, np.ndarray)) for e in value):
        return (len(value),), value
    rows = [e.tolist() if isinstance(e, np.ndarray) else e for e in value]
    if all(isinstance(e, (list, tuple)) for e in rows):
        if any(isinstance(x, (list, tuple)) for e in rows for x in e):
            raise CovanaValueError(f"{name}: expected at most a 3x3 matrix, found an array nested "
                                   f"more than two deep: {_show(value)}")
        lengths = {len(e) for e in rows}
        if len(lengths) == 1:
            return (len(rows), lengths.pop()), rows
    raise CovanaValueError(f"{name}: expected a scalar, a 3-vector or a 3x3 matrix, "
                           f"found a ragged array {_show(value)}")


def _shape_text(shape) -> str:
    if shape == ():
        return "a scalar"
    if len(shape) == 1:
        return f"a {shape[0]}-vector"
    return f"a {shape[0]}x{shape[1]} matrix"


def _parse_scalar(value, unit: str, name: str) -> float:
    shape, _ = _shape_of(value, name)
    if shape != ():
        raise CovanaValueError(f"{name}: expected a scalar in {unit}, found {_shape_text(shape)} {_show(value)}")
    return _num(value, unit, name)


def _parse_vec(value, unit: str, name: str, size: int = 3) -> np.ndarray:
    shape, value = _shape_of(value, name)
    if shape == ():
        return np.full(size, _num(value, unit, name))
    if shape == (size,):
        return np.array([_num(x, unit, f"{name}[{i}]") for i, x in enumerate(value)])
    want = "a scalar" if size == 1 else f"a scalar (all {size} axes) or a {size}-vector"
    raise CovanaValueError(f"{name}: expected {want} in {unit}, found {_shape_text(shape)} {_show(value)}")


def _parse_mat(value, unit: str, name: str, *, allow_diag: bool) -> np.ndarray:
    shape, value = _shape_of(value, name)
    if shape == (3, 3):
        return np.array([[_num(x, unit, f"{name}[{i}][{j}]") for j, x in enumerate(row)]
                         for i, row in enumerate(value)])
    if shape in ((), (3,)):
        d = _parse_vec(value, unit, name)
        if not allow_diag and np.any(d):
            raise CovanaValueError(
                f"{name}: expected a 3x3 matrix in {unit} (a scalar or 3-vector would be a diagonal "
                f"misalignment, i.e. a scale-factor error), found {_show(value)}")
        return np.diag(d)
    want = "a 3x3 matrix (or 0)" if not allow_diag else "a scalar or a 3-vector (the diagonal) or a 3x3 matrix"
    raise CovanaValueError(f"{name}: expected {want} in {unit}, found {_shape_text(shape)} {_show(value)}")


def _parse_tau(value, name: str) -> float:
    tau = _parse_scalar(value, "s", name)
    check_range(tau, "tau", name=name, raw=value)
    return tau


_REASON = {
    "tau": "a faster process is white noise (model = 'white', sigma = sigma_gm sqrt(2 tau)), "
           "a slower one a random constant",
    "sigma": "beyond any real sensor; keeps variances finite",
    "term": "beyond any real sensor; keeps variances finite",
    "angle": "an angle repeats beyond 180 deg",
}


def _element(raw, idx):
    """The element of the user's value ``raw`` behind index ``idx`` of the parsed array, or None.

    A scalar stands for every element (all axes, the diagonal); a 3-vector of a
    matrix term for its diagonal."""
    if raw is None or isinstance(raw, (str, int, float)):
        return raw
    if isinstance(raw, np.ndarray):
        raw = raw.tolist()
    if isinstance(raw, (list, tuple)) and len(idx) >= 1:
        if len(idx) == 2 and all(not isinstance(e, (list, tuple)) for e in raw):
            return raw[idx[0]] if idx[0] == idx[1] and idx[0] < len(raw) else None
        try:
            out = raw
            for i in idx:
                out = out[i]
            return out
        except (IndexError, TypeError):
            return None
    return None


def term_range(path: str, model: str | None = None) -> tuple[float, float, str]:
    """The valid range of a term: (low, high, unit), in the term's datasheet unit.

    Parameters
    ----------
    path : str
        A key of :data:`TERM_LIMITS` ("gyro.bias"), a noise term of
        :data:`NOISE_LIMITS` with its ``model``, or "tau" (a correlation time).
    model : str, optional
        The noise model, for a noise term's sigma.
    """
    if path == "tau" or path.endswith(".tau"):
        return TAU_RANGE_S[0], TAU_RANGE_S[1], "s"
    if path in STOCHASTIC_LIMITS:
        return 0.0, STOCHASTIC_LIMITS[path], STOCHASTIC_UNITS[path]
    if model is not None:
        return 0.0, NOISE_LIMITS[path][model], NOISE_UNITS[path][model]
    hi = TERM_LIMITS[path]
    return -hi, hi, TERM_UNITS[path]


def check_range(values_si, path: str, *, model: str | None = None, name: str | None = None, raw=None) -> None:
    """Raise unless every element of ``values_si`` is within :func:`term_range`.

    Parameters
    ----------
    values_si : float or array_like
        The term's value(s) in SI.
    path, model
        As for :func:`term_range`.
    name : str, optional
        The key named in the message; default ``path`` (``path.sigma`` for a
        noise term).  An element of a non-uniform array gets its index
        (``gyro.bias[1]``).
    raw : optional
        The value as the user wrote it, shown instead of the SI value
        converted back to the datasheet unit.

    Raises
    ------
    CovanaValueError
        "gyro.bias: found 1e+308 deg/h, out of range; valid range: -1e+07 to
        1e+07 deg/h (...)": the key, the value found with its unit, the range.
    """
    lo, hi, unit = term_range(path, model)
    factor = si_factor(unit)
    a = np.asarray(values_si, dtype=float)
    with np.errstate(invalid="ignore"):
        bad = ~((a >= lo * factor) & (a <= hi * factor))  # NaN is out of range too
    if not bad.any():
        return
    idx = np.unravel_index(int(np.flatnonzero(bad)[0]), a.shape) if a.ndim else ()
    key = name or (path + (".sigma" if model is not None else ""))
    if a.size > 1 and not np.all(a == a.flat[0]):
        key += "".join(f"[{i}]" for i in idx)
    x = f"{float(a[idx]) / factor:.6g} {unit}"
    raw = _element(raw, idx)
    if isinstance(raw, str):
        written = raw.strip()
        found = repr(written) if written.endswith(unit) else f"{written!r} = {x}"
    else:
        found = x
    if path == "tau" or path.endswith(".tau"):
        kind = "tau"
    elif model is not None:
        kind = "sigma"
    else:
        kind = "angle" if unit in ("deg", "arcsec") else "term"
    what = f" for model {model!r}" if model is not None else ""
    raise CovanaValueError(f"{key}: found {found}, out of range; valid range{what}: {lo:g} to {hi:g} {unit} "
                           f"({_REASON[kind]})")


def _fmt(x_si: float, unit: str) -> str:
    x = float(x_si) / si_factor(unit) + 0.0
    return f"{x:.15g} {unit}"


def _fmt_vec(v: np.ndarray, unit: str):
    if np.all(v == v[0]):
        return _fmt(v[0], unit)
    return [_fmt(x, unit) for x in v]


def _fmt_mat(m: np.ndarray, unit: str, *, allow_diag: bool):
    if not np.any(m):
        return _fmt(0.0, unit)
    d = np.diag(m)
    if allow_diag and np.array_equal(m, np.diag(d)):
        return _fmt_vec(d, unit)
    return [[_fmt(x, unit) for x in row] for row in m]
