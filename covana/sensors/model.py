"""Sensor error models (eqs. 22-23): the values of every error term, SI inside.

A :class:`SensorModel` holds every error term of the paper's accelerometer
(eq. 22) and gyro (eq. 23) models, the initial navigation errors and the
barometric altimeter errors, all in SI inside (rad, rad/s, m/s^2, m, s).
Datasheet units live only at the edges: sensor files
(:mod:`covana.sensors.files`), :data:`~covana.sensors.terms.TERM_UNITS` and
:meth:`SensorModel.to_dict`.  Every model checks its values on construction:
finite, of the right shape, and within the valid ranges of
:mod:`covana.sensors.terms` (so a model built in code, scaled or varied by
:meth:`SensorModel.with_term` is held to the same limits as a sensor file).

Error models (measured minus true, body axes)::

    d f_b     = M_A f_b + S_A f_b + B_A + B_v [fy fz, fz fx, fx fy] + eta_A      (eq. 22)
    d omega_b = S_G w + M_G w + B_G + B_g f_b + B_ae [fy fz, fz fx, fx fy] + eta_G  (eq. 23)

with w = omega_ib_b and f_b in m/s^2.  The g-sensitive coefficients are stored
per (m/s^2) and per (m/s^2)^2: a datasheet's deg/h/g is divided by g0 once and
deg/h/g^2 by g0^2, so the consumer multiplies by f_b in m/s^2 directly.  The
paper prints eq. 22 with M_A^T; ``shared/docs/equations.md`` reads it as M_A,
and ``accel.misalignment`` is that M_A.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from covana.errors import CovanaTypeError, CovanaValueError, choice_error
from covana.sensors.terms import (
    _ATTITUDE, _TERMS, FLICKER_BAND_S, NOISE_MODELS, NOISE_UNITS, STOCHASTIC_UNITS, TERM_UNITS,
    _fmt, _fmt_mat, _fmt_vec, _parse_tau, _parse_vec, _show, _term_paths, check_range,
)

def _close(a, b, rtol: float, atol: float) -> bool:
    if type(a) is not type(b):
        return False
    if dataclasses.is_dataclass(a):
        return all(_close(getattr(a, f.name), getattr(b, f.name), rtol, atol)
                   for f in dataclasses.fields(a))
    if isinstance(a, np.ndarray):
        return a.shape == b.shape and bool(np.all(np.abs(a - b) <= atol + rtol * np.abs(b)))
    if isinstance(a, float):
        return abs(a - b) <= atol + rtol * abs(b)
    if isinstance(a, tuple):  # the Gauss-Markov terms, a flicker band
        return len(a) == len(b) and all(_close(x, y, rtol, atol) for x, y in zip(a, b))
    return a == b


def _hashable(x):
    if dataclasses.is_dataclass(x):
        return tuple(_hashable(getattr(x, f.name)) for f in dataclasses.fields(x))
    if isinstance(x, np.ndarray):
        return (x.shape, x.tobytes())
    return x


class _Value:
    """Equality, hashing and tolerance comparison for the frozen models."""

    def __eq__(self, other):
        if type(other) is not type(self):
            return NotImplemented
        return _close(self, other, 0.0, 0.0)

    def __hash__(self):
        return hash((type(self).__name__, _hashable(self)))

    def isclose(self, other, *, rtol: float = 1e-12, atol: float = 0.0) -> bool:
        """True when every field agrees within ``atol + rtol * |other|``."""
        return _close(self, other, rtol, atol)


def _array(value, shape, name: str) -> np.ndarray:
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise CovanaTypeError(f"{name}: expected an array of shape {shape} in SI, "
                              f"found {_show(value)}") from None
    if a.shape != shape:
        raise CovanaValueError(f"{name}: expected shape {shape}, found shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise CovanaValueError(f"{name}: expected finite values, found {_show(a.tolist())}")
    a = a + 0.0  # no negative zeros: equal models hash equally
    a.setflags(write=False)
    return a


def _set(obj, name: str, value) -> None:
    object.__setattr__(obj, name, value)


def _zeros3():
    return np.zeros(3)


def _zeros33():
    return np.zeros((3, 3))


@dataclass(frozen=True, eq=False)
class NoiseModel(_Value):
    """A stochastic error term, per axis, SI.

    Attributes
    ----------
    sigma : ndarray, shape (3,) (baro: (1,))
        For "gauss-markov" and "random-constant": the 1-sigma value (rad/s,
        m/s^2, m).  For "random-walk": the growth per sqrt(s), i.e. the density
        of the driving white noise (rad/s/sqrt(s), m/s^2/sqrt(s), m/sqrt(s)).
        For "white": the white-noise density (ARW rad/sqrt(s); VRW
        (m/s)/sqrt(s); baro m*sqrt(s)).
    model : str
        One of :data:`NOISE_MODELS`.
    tau_s : float or None
        The Gauss-Markov correlation time (s); ``None`` for the other models.
    """

    sigma: np.ndarray
    model: str
    tau_s: float | None = None

    def __post_init__(self):
        if self.model not in NOISE_MODELS:
            raise choice_error("model", self.model, NOISE_MODELS)
        try:
            sigma = np.atleast_1d(np.array(self.sigma, dtype=float))
        except (TypeError, ValueError):
            raise CovanaTypeError(f"sigma: expected an array of numbers, found {_show(self.sigma)}") from None
        if sigma.ndim != 1 or sigma.size not in (1, 3):
            raise CovanaValueError(f"sigma: expected shape (3,) or (1,), found shape {sigma.shape}")
        sigma = _array(sigma, sigma.shape, "sigma")
        if np.any(sigma < 0):
            raise CovanaValueError(f"sigma: expected values >= 0, found {sigma.tolist()}")
        _set(self, "sigma", sigma)
        if self.model == "gauss-markov":
            if self.tau_s is None or isinstance(self.tau_s, bool):
                raise CovanaValueError("tau_s: the gauss-markov model needs a correlation time, found None")
            try:
                tau = float(self.tau_s)
            except (TypeError, ValueError):
                raise CovanaTypeError(f"tau_s: expected a number (s), found {_show(self.tau_s)}") from None
            check_range(tau, "tau", name="tau_s")
            _set(self, "tau_s", tau)
        elif self.tau_s is not None:
            raise CovanaValueError(f"tau_s: only the gauss-markov model has a correlation time; "
                                   f"model {self.model!r} found tau_s = {self.tau_s!r}")

    @property
    def has_state(self) -> bool:
        """True when the term needs a state of its own (all models but white)."""
        return self.model != "white"

    @property
    def driving_psd(self) -> np.ndarray:
        """Power spectral density of the white noise w driving the term, per axis.

        white: sigma^2 (the term itself is w); random-walk: sigma^2
        (x-dot = w); gauss-markov: 2 sigma^2 / tau (x-dot = -x/tau + w, so the
        stationary variance is sigma^2); random-constant: 0.
        """
        if self.model in ("white", "random-walk"):
            return self.sigma**2
        if self.model == "gauss-markov":
            return 2.0 * self.sigma**2 / self.tau_s
        return np.zeros_like(self.sigma)

    @property
    def initial_variance(self) -> np.ndarray:
        """Variance of the term's state at t = 0, per axis.

        sigma^2 for random-constant and gauss-markov (stationary start), 0 for
        random-walk (starts at zero) and for white noise (no state).
        """
        if self.model in ("random-constant", "gauss-markov"):
            return self.sigma**2
        return np.zeros_like(self.sigma)

    def scaled(self, factor: float) -> "NoiseModel":
        """The same model with sigma multiplied by ``factor`` (>= 0)."""
        return NoiseModel(self.sigma * factor, self.model, self.tau_s)


@dataclass(frozen=True, eq=False)
class FlickerModel(_Value):
    """A bias instability (flicker, 1/f noise), per axis, SI.

    Flicker noise has no finite-dimensional state model; covana approximates it
    by a small sum of first-order Gauss-Markov processes whose Allan deviation
    stays within 3 % of the flicker floor sqrt(2 ln 2 / pi) B = 0.664 B over
    ``band_s`` (2.0 % over the default band; :func:`covana.sensors.allan.flicker_terms`).

    Attributes
    ----------
    value : ndarray, shape (3,)
        The bias instability B (rad/s or m/s^2), the datasheet's number (the
        Allan floor is 0.664 B).
    band_s : tuple of float
        (tau_low, tau_high), the averaging times (s) over which the
        approximation holds; default :data:`~covana.sensors.terms.FLICKER_BAND_S`.
    """

    value: np.ndarray
    band_s: tuple = FLICKER_BAND_S

    def __post_init__(self):
        _set(self, "value", _array(self.value, (3,), "bias_instability.value"))
        if np.any(self.value < 0):
            raise CovanaValueError(f"bias_instability.value: expected values >= 0, found {self.value.tolist()}")
        try:
            lo, hi = (float(x) for x in self.band_s)
        except (TypeError, ValueError):
            raise CovanaValueError(f"bias_instability.band: expected two times (s), found {_show(self.band_s)}") from None
        check_range(lo, "tau", name="bias_instability.band[0]")
        check_range(hi, "tau", name="bias_instability.band[1]")
        if not lo < hi:
            raise CovanaValueError(f"bias_instability.band: expected low < high, found {lo:g} s to {hi:g} s")
        _set(self, "band_s", (lo, hi))

    def gauss_markov(self) -> tuple:
        """The approximating Gauss-Markov terms, a tuple of :class:`NoiseModel`."""
        pairs = _flicker_pairs(self.band_s, "bias_instability")
        return tuple(NoiseModel(self.value * s, "gauss-markov", t) for s, t in pairs)

    def scaled(self, factor: float) -> "FlickerModel":
        """The same band with B multiplied by ``factor`` (>= 0)."""
        return FlickerModel(self.value * factor, self.band_s)


def _flicker_pairs(band_s, name: str):
    """(sigma per unit B, tau_s) pairs of the flicker approximation, from covana.sensors.allan.

    Flicker noise is linear in B, so the approximation of B = 1 scales to any B."""
    try:
        from covana.sensors.allan import flicker_terms
    except ImportError:
        raise CovanaValueError(f"{name}: not available yet: the flicker approximation "
                               f"(covana.sensors.allan.flicker_terms) is not installed; give the term as "
                               f"gauss_markov = [{{ sigma, tau }}, ...] meanwhile") from None
    try:
        pairs = tuple((float(s), float(t)) for s, t in flicker_terms(1.0, band_s=tuple(band_s)))
        for s, t in pairs:
            check_range(t, "tau", name="tau")
    except CovanaValueError as exc:
        raise CovanaValueError(f"{name}.band: {exc}") from None
    return pairs


def _check_stochastic(obj, section: str) -> None:
    """The datasheet stochastic terms of a gyro or accel model: type, model and range."""
    keys = {"gyro": ("arw", "rrw"), "accel": ("vrw", "acc_rw")}[section]
    for key, model in zip(keys, ("white", "random-walk")):
        term = getattr(obj, key)
        path = f"{section}.{key}"
        if term is None:
            continue
        if not isinstance(term, NoiseModel) or term.model != model or term.sigma.shape != (3,):
            raise CovanaTypeError(f"{path}: expected a NoiseModel of model {model!r} and shape (3,) or None, "
                                  f"found {_show(term)}")
        check_range(term.sigma, path)
    bi = obj.bias_instability
    if bi is not None:
        if not isinstance(bi, FlickerModel):
            raise CovanaTypeError(f"{section}.bias_instability: expected a FlickerModel or None, "
                                  f"found {type(bi).__name__}")
        check_range(bi.value, f"{section}.bias_instability")
    gm = tuple(obj.gauss_markov)
    for i, term in enumerate(gm):
        path = f"{section}.gauss_markov[{i}]"
        if not isinstance(term, NoiseModel) or term.model != "gauss-markov" or term.sigma.shape != (3,):
            raise CovanaTypeError(f"{path}: expected a gauss-markov NoiseModel of shape (3,), found {_show(term)}")
        check_range(term.sigma, f"{section}.gauss_markov", name=path)
    _set(obj, "gauss_markov", gm)


def _check_noise(noise, name: str, size: int):
    if noise is None:
        return
    if not isinstance(noise, NoiseModel):
        raise CovanaTypeError(f"{name}: expected a NoiseModel or None, found {type(noise).__name__}")
    if noise.sigma.shape != (size,):
        raise CovanaValueError(f"{name}.sigma: expected shape ({size},), found shape {noise.sigma.shape}")
    check_range(noise.sigma, name, model=noise.model)


def _checked(obj, section: str, names, shape) -> None:
    """Each field as a read-only finite array of ``shape``, within its term's valid range."""
    for name in names:
        path = f"{section}.{name}"
        a = _array(getattr(obj, name), shape, path)
        check_range(a, path)
        _set(obj, name, a)


@dataclass(frozen=True, eq=False)
class GyroModel(_Value):
    """Gyro errors of eq. 23, SI (rad/s based).

    Attributes
    ----------
    scale_factor : ndarray (3, 3)
        S_G, dimensionless.
    misalignment : ndarray (3, 3)
        M_G, rad.
    bias : ndarray (3,)
        B_G, rad/s.
    mass_unbalance : ndarray (3, 3)
        B_g, (rad/s) per (m/s^2): multiplies f_b.
    anisoelastic : ndarray (3, 3)
        B_ae, (rad/s) per (m/s^2)^2: multiplies [fy fz, fz fx, fx fy].
    random_drift : NoiseModel or None
        eta_G (Table 1's random drift; any model).
    arw : NoiseModel or None
        Angle random walk: white rate noise, density rad/s/sqrt(Hz) = rad/sqrt(s).
    rrw : NoiseModel or None
        Rate random walk: the rate's growth per sqrt(s), rad/s/sqrt(s).
    bias_instability : FlickerModel or None
        Flicker noise, B in rad/s.
    gauss_markov : tuple of NoiseModel
        Any number of first-order Gauss-Markov terms (sigma rad/s, tau s).

    Each stochastic term is its own error source (``gyro.arw``, ``gyro.rrw``,
    ``gyro.bias_instability``, ``gyro.gauss_markov[i]``).
    """

    scale_factor: np.ndarray = field(default_factory=_zeros33)
    misalignment: np.ndarray = field(default_factory=_zeros33)
    bias: np.ndarray = field(default_factory=_zeros3)
    mass_unbalance: np.ndarray = field(default_factory=_zeros33)
    anisoelastic: np.ndarray = field(default_factory=_zeros33)
    random_drift: NoiseModel | None = None
    arw: NoiseModel | None = None
    rrw: NoiseModel | None = None
    bias_instability: FlickerModel | None = None
    gauss_markov: tuple = ()

    def __post_init__(self):
        _checked(self, "gyro", ("scale_factor", "misalignment", "mass_unbalance", "anisoelastic"), (3, 3))
        _checked(self, "gyro", ("bias",), (3,))
        _check_noise(self.random_drift, "gyro.random_drift", 3)
        _check_stochastic(self, "gyro")


@dataclass(frozen=True, eq=False)
class AccelModel(_Value):
    """Accelerometer errors of eq. 22, SI (m/s^2 based).

    Attributes
    ----------
    misalignment : ndarray (3, 3)
        M_A, rad.
    scale_factor : ndarray (3, 3)
        S_A, dimensionless.
    bias : ndarray (3,)
        B_A, m/s^2.
    vibro_pendulous : ndarray (3, 3)
        B_v, (m/s^2) per (m/s^2)^2: multiplies [fy fz, fz fx, fx fy].
    random_bias : NoiseModel or None
        eta_A (Table 1's random bias; any model).
    vrw : NoiseModel or None
        Velocity random walk: white specific-force noise, m/s^2/sqrt(Hz) = m/s/sqrt(s).
    acc_rw : NoiseModel or None
        Acceleration random walk: growth per sqrt(s), m/s^2/sqrt(s).
    bias_instability : FlickerModel or None
        Flicker noise, B in m/s^2.
    gauss_markov : tuple of NoiseModel
        Any number of first-order Gauss-Markov terms (sigma m/s^2, tau s).
    """

    misalignment: np.ndarray = field(default_factory=_zeros33)
    scale_factor: np.ndarray = field(default_factory=_zeros33)
    bias: np.ndarray = field(default_factory=_zeros3)
    vibro_pendulous: np.ndarray = field(default_factory=_zeros33)
    random_bias: NoiseModel | None = None
    vrw: NoiseModel | None = None
    acc_rw: NoiseModel | None = None
    bias_instability: FlickerModel | None = None
    gauss_markov: tuple = ()

    def __post_init__(self):
        _checked(self, "accel", ("misalignment", "scale_factor", "vibro_pendulous"), (3, 3))
        _checked(self, "accel", ("bias",), (3,))
        _check_noise(self.random_bias, "accel.random_bias", 3)
        _check_stochastic(self, "accel")


@dataclass(frozen=True, eq=False)
class InitialErrors(_Value):
    """Initial navigation errors: 1-sigma, or signed values for deterministic runs.

    Attributes
    ----------
    attitude : ndarray (3,)
        Roll, pitch and heading errors (rad), computed minus true Euler angles
        (converting them to the phi-angle is the consumer's job).
    velocity : ndarray (3,)
        North, east, down velocity errors (m/s).
    position : ndarray (3,)
        North, east, down position errors (m).
    """

    attitude: np.ndarray = field(default_factory=_zeros3)
    velocity: np.ndarray = field(default_factory=_zeros3)
    position: np.ndarray = field(default_factory=_zeros3)

    def __post_init__(self):
        att = _array(self.attitude, (3,), "initial.attitude")
        for i, key in enumerate(_ATTITUDE):
            check_range(att[i], f"initial.{key}")
        _set(self, "attitude", att)
        _checked(self, "initial", ("velocity", "position"), (3,))


@dataclass(frozen=True, eq=False)
class BaroModel(_Value):
    """Barometric altimeter errors (measured minus true height).

    Attributes
    ----------
    bias : float
        Height bias (m).
    noise : NoiseModel or None
        Height noise, sigma of shape (1,) (m for gauss-markov / random-constant).
    """

    bias: float = 0.0
    noise: NoiseModel | None = None

    def __post_init__(self):
        if isinstance(self.bias, bool):
            raise CovanaTypeError(f"baro.bias: expected a number (m), found {self.bias!r}")
        try:
            bias = float(self.bias)
        except (TypeError, ValueError):
            raise CovanaTypeError(f"baro.bias: expected a number (m), found {_show(self.bias)}") from None
        if not math.isfinite(bias):
            raise CovanaValueError(f"baro.bias: expected a finite value, found {self.bias!r}")
        check_range(bias, "baro.bias")
        _set(self, "bias", bias + 0.0)
        _check_noise(self.noise, "baro.noise", 1)


@dataclass(frozen=True, eq=False)
class SensorModel(_Value):
    """Every error term of an IMU (plus initial and baro errors), SI inside.

    Build one with :func:`load_sensor` (a catalogue name or a TOML file) or
    :func:`sensor_from_dict`; vary one with :meth:`with_term` or :meth:`scaled`.
    """

    name: str
    description: str = ""
    gyro: GyroModel = field(default_factory=GyroModel)
    accel: AccelModel = field(default_factory=AccelModel)
    initial: InitialErrors = field(default_factory=InitialErrors)
    baro: BaroModel = field(default_factory=BaroModel)

    def __post_init__(self):
        for key, cls in (("gyro", GyroModel), ("accel", AccelModel),
                         ("initial", InitialErrors), ("baro", BaroModel)):
            if not isinstance(getattr(self, key), cls):
                raise CovanaTypeError(f"{key}: expected a {cls.__name__}, "
                                      f"found {type(getattr(self, key)).__name__}")
        for key in ("name", "description"):
            if not isinstance(getattr(self, key), str):
                raise CovanaTypeError(f"{key}: expected a string, found {_show(getattr(self, key))}")

    # -- reports -----------------------------------------------------------

    def to_dict(self) -> dict:
        """The model in datasheet units (:data:`TERM_UNITS`), as a sensor file would hold it.

        Every term is present, quantities are strings with units ("25 deg/h");
        vectors with equal components and diagonal matrices with equal entries
        are written as one scalar, other diagonal matrices as their diagonal.
        Absent noise terms are left out.  ``sensor_from_dict(m.to_dict())``
        gives ``m`` back (to ~1e-15 relative).
        """
        out = {"name": self.name, "description": self.description}
        for section in ("gyro", "accel"):
            obj = getattr(self, section)
            d = {}
            for key, kind in _TERMS[section].items():
                path = f"{section}.{key}"
                value = getattr(obj, key)
                if kind == "noise":
                    if value is not None:
                        d[key] = _noise_to_dict(value, path)
                elif kind in ("white", "random-walk"):
                    if value is not None:
                        d[key] = _fmt_vec(value.sigma, STOCHASTIC_UNITS[path])
                elif kind == "flicker":
                    if value is not None:
                        d[key] = {"value": _fmt_vec(value.value, STOCHASTIC_UNITS[path]),
                                  "band": [_fmt(t, "s") for t in value.band_s]}
                elif kind == "gm-list":
                    if value:
                        d[key] = [{"sigma": _fmt_vec(g.sigma, STOCHASTIC_UNITS[path]), "tau": _fmt(g.tau_s, "s")}
                                  for g in value]
                elif kind == "vec3":
                    d[key] = _fmt_vec(value, TERM_UNITS[path])
                else:
                    d[key] = _fmt_mat(value, TERM_UNITS[path], allow_diag=(kind == "mat3"))
            out[section] = d
        ini = {}
        for i, key in enumerate(_ATTITUDE):
            ini[key] = _fmt(self.initial.attitude[i], TERM_UNITS[f"initial.{key}"])
        ini["velocity"] = _fmt_vec(self.initial.velocity, TERM_UNITS["initial.velocity"])
        ini["position"] = _fmt_vec(self.initial.position, TERM_UNITS["initial.position"])
        out["initial"] = ini
        baro = {"bias": _fmt(self.baro.bias, TERM_UNITS["baro.bias"])}
        if self.baro.noise is not None:
            baro["noise"] = _noise_to_dict(self.baro.noise, "baro.noise")
        out["baro"] = baro
        return out

    # -- trade studies -----------------------------------------------------

    def replace(self, **changes) -> "SensorModel":
        """``dataclasses.replace`` on the top-level fields (name, gyro, ...)."""
        return dataclasses.replace(self, **changes)

    def with_term(self, path: str, value) -> "SensorModel":
        """A copy with one term set from a datasheet value, as a sensor file would give it.

        Parameters
        ----------
        path : str
            A key of :data:`TERM_UNITS` without ``.tau`` ("gyro.bias",
            "accel.random_bias", "initial.heading", "baro.noise", ...), or a
            noise term's part: "gyro.random_drift.sigma", "gyro.random_drift.tau".
        value
            As in a sensor file: "0.1 deg/h", a bare number in the term's
            datasheet unit, a 3-vector, a 3x3 matrix, a noise table, or
            ``None`` / "none" for a noise term.

        Examples
        --------
        >>> m = load_sensor("dtg-t100").with_term("gyro.bias", "0.1 deg/h")
        >>> m = m.with_term("gyro.random_drift.sigma", "0.05 deg/h")   # keeps model and tau
        """
        if not isinstance(path, str):
            raise CovanaTypeError(f"path: expected a string such as 'gyro.bias', found {_show(path)}")
        parts = path.split(".")
        section = parts[0]
        if section not in _TERMS:
            raise choice_error("path", path, _term_paths())
        key = parts[1] if len(parts) > 1 else None
        if key not in _TERMS[section] or len(parts) > 3:
            raise choice_error("path", path, _term_paths())
        kind = _TERMS[section][key]
        term = f"{section}.{key}"
        if len(parts) == 3:
            if kind != "noise" or parts[2] not in ("sigma", "tau"):
                raise choice_error("path", path, _term_paths())
            noise = self._get(section, key)
            if noise is None:
                raise CovanaValueError(f"{path}: {term} is not set in {self.name!r}; "
                                       f"set the whole term first, e.g. with_term({term!r}, {{...}})")
            if parts[2] == "sigma":
                unit = NOISE_UNITS[term][noise.model]
                sigma = _parse_vec(value, unit, f"{path} (model {noise.model!r})", size=noise.sigma.size)
                check_range(sigma, term, model=noise.model, name=path, raw=value)
                new = NoiseModel(sigma, noise.model, noise.tau_s)
            else:
                if noise.model != "gauss-markov":
                    raise CovanaValueError(f"{path}: only the gauss-markov model has tau; "
                                           f"{term} is {noise.model!r}")
                new = NoiseModel(noise.sigma, noise.model, _parse_tau(value, path))
            return self._put(section, key, new)
        from covana.sensors.files import _parse_term  # sensor-file values are read there

        return self._put(section, key, _parse_term(section, key, value, term))

    def scaled(self, factor: float, terms=("gyro", "accel")) -> "SensorModel":
        """A copy with error terms multiplied by ``factor`` (>= 0).

        Parameters
        ----------
        factor : float
            The multiplier; noise sigmas scale too (their variances by
            factor^2), correlation times do not.
        terms : iterable of str
            Sections ("gyro", "accel", "initial", "baro") and/or term paths
            ("gyro.bias", "initial.heading").  Default: every gyro and
            accelerometer term, the usual "better or worse sensor" sweep.
        """
        if isinstance(factor, bool) or not isinstance(factor, (int, float, np.integer, np.floating)):
            raise CovanaTypeError(f"factor: expected a number, found {_show(factor)}")
        factor = float(factor)
        if not math.isfinite(factor) or factor < 0:
            raise CovanaValueError(f"factor: expected a finite number >= 0, found {factor!r}")
        if isinstance(terms, str):
            terms = (terms,)
        paths = []
        for t in terms:
            if t in _TERMS:
                paths += [f"{t}.{k}" for k in _TERMS[t]]
            elif isinstance(t, str) and t.count(".") == 1 and t.split(".")[1] in _TERMS.get(t.split(".")[0], {}):
                paths.append(t)
            else:
                raise choice_error("terms", t, list(_TERMS) + _term_paths())
        out = self
        for p in dict.fromkeys(paths):
            section, key = p.split(".")
            value = out._get(section, key)
            if value is None:
                continue
            if isinstance(value, (NoiseModel, FlickerModel)):
                value = value.scaled(factor)
            elif isinstance(value, tuple):
                value = tuple(g.scaled(factor) for g in value)
            else:
                value = value * factor
            out = out._put(section, key, value)
        return out

    # -- term access (SI) --------------------------------------------------

    def _get(self, section: str, key: str):
        obj = getattr(self, section)
        if section == "initial" and key in _ATTITUDE:
            return float(obj.attitude[_ATTITUDE.index(key)])
        return getattr(obj, key)

    def _put(self, section: str, key: str, value) -> "SensorModel":
        obj = getattr(self, section)
        if section == "initial" and key in _ATTITUDE:
            att = obj.attitude.copy()
            att[_ATTITUDE.index(key)] = value
            new = dataclasses.replace(obj, attitude=att)
        else:
            new = dataclasses.replace(obj, **{key: value})
        return dataclasses.replace(self, **{section: new})

# --------------------------------------------------------------------------
# one term from a sensor-file value
# --------------------------------------------------------------------------

def _noise_to_dict(noise: NoiseModel, path: str) -> dict:
    unit = NOISE_UNITS[path][noise.model]
    d = {"sigma": _fmt_vec(noise.sigma, unit), "model": noise.model}
    if noise.tau_s is not None:
        d["tau"] = _fmt(noise.tau_s, TERM_UNITS[f"{path}.tau"])
    return d
