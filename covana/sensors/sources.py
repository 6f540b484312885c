"""Error sources: each sensor and initial-condition term as parameters with couplings.

Every term of eqs. 22-23 is linear in its parameters, so each scalar parameter
p couples into the input u = [d omega_ib_b, d f_b, d h_baro] of eq. 21 through
a known time series b_p(t): u(t) = sum_p b_p(t) p.  For the gyro (eq. 23)::

    d omega_i = sum_j (S_G + M_G)_ij omega_j + B_G,i + sum_j B_g,ij f_j
                + sum_j B_ae,ij [fy fz, fz fx, fx fy]_j + eta_G,i

and for the accelerometer (eq. 22, M_A^T read as M_A)::

    d f_i = sum_j (M_A + S_A)_ij f_j + B_A,i + sum_j B_v,ij [fy fz, fz fx, fx fy]_j + eta_A,i

with omega = omega_ib_b and f = f_b the *true* rates (SI; the per-g terms are
stored per m/s^2).  Parameter (i, j) of a 3x3 term has b_p = e_i s_j(t), with
s the term's signal.  Initial errors enter the initial state instead of the
input, the baro bias enters the d h_baro channel.  Stochastic terms (random
drift, random bias, baro noise) are :class:`NoiseSource` objects.

A source is identified by a dotted name (``gyro.bias``, ``accel.scale_factor``,
``initial.attitude``) and each of its parameters by an axis label (``x``,
``xy`` for row x column y, ``roll``/``pitch``/``heading``, ``n``/``e``/``d``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from covana.nav.frames import body_rate_matrix, euler_rate_matrix, transpose

AXES = "xyz"
GYRO, ACCEL, BARO_CH = slice(0, 3), slice(3, 6), 6

#: Datasheet units of the parameters, for tables (value_si / factor).
DISPLAY_UNITS = {
    "gyro.scale_factor": ("ppm", 1e-6),
    "gyro.misalignment": ("arcsec", np.pi / 180 / 3600),
    "gyro.bias": ("deg/h", np.pi / 180 / 3600),
    "gyro.mass_unbalance": ("deg/h/g", np.pi / 180 / 3600 / 9.80665),
    "gyro.anisoelastic": ("deg/h/g^2", np.pi / 180 / 3600 / 9.80665**2),
    "accel.misalignment": ("arcsec", np.pi / 180 / 3600),
    "accel.scale_factor": ("ppm", 1e-6),
    "accel.bias": ("ug", 9.80665e-6),
    "accel.vibro_pendulous": ("ug/g^2", 9.80665e-6 / 9.80665**2),
    "initial.attitude": ("arcsec", np.pi / 180 / 3600),
    "initial.velocity": ("m/s", 1.0),
    "initial.position": ("m", 1.0),
    "baro.bias": ("m", 1.0),
}

# (source name, attribute path, channel, signal)
_MATRIX_TERMS = (
    ("gyro.scale_factor", ("gyro", "scale_factor"), GYRO, "omega"),
    ("gyro.misalignment", ("gyro", "misalignment"), GYRO, "omega"),
    ("gyro.mass_unbalance", ("gyro", "mass_unbalance"), GYRO, "f"),
    ("gyro.anisoelastic", ("gyro", "anisoelastic"), GYRO, "ff"),
    ("accel.misalignment", ("accel", "misalignment"), ACCEL, "f"),
    ("accel.scale_factor", ("accel", "scale_factor"), ACCEL, "f"),
    ("accel.vibro_pendulous", ("accel", "vibro_pendulous"), ACCEL, "ff"),
)
_VECTOR_TERMS = (
    ("gyro.bias", ("gyro", "bias"), GYRO),
    ("accel.bias", ("accel", "bias"), ACCEL),
)
_INITIAL_TERMS = (
    ("initial.attitude", "attitude", ("roll", "pitch", "heading")),
    ("initial.velocity", "velocity", ("n", "e", "d")),
    ("initial.position", "position", ("n", "e", "d")),
)


@dataclass(frozen=True)
class Parameter:
    """One scalar random-constant parameter of an error source.

    Attributes
    ----------
    source : str
        Dotted source name, e.g. ``"gyro.bias"``.
    axis : str
        Axis label within the source (``"x"``, ``"xy"``, ``"heading"``).
    value : float
        Its signed value (SI), used by the deterministic response.
    sigma : float
        Its 1-sigma (SI), used by the covariance; ``|value|`` for datasheet terms.
    kind : str
        ``"input"`` (couples through u) or ``"initial"`` (an initial error).
    """

    source: str
    axis: str
    value: float
    sigma: float
    kind: str

    @property
    def label(self) -> str:
        return f"{self.source}.{self.axis}" if self.axis else self.source


@dataclass(frozen=True)
class NoiseSource:
    """A stochastic input: white noise, random walk or first-order Gauss-Markov.

    Attributes
    ----------
    source : str
        e.g. ``"gyro.random_drift"``.
    channels : tuple of int
        Indices into u (0-2 gyro, 3-5 accel, 6 baro).
    model : str
        ``"white"``, ``"random-walk"`` or ``"gauss-markov"``.
    sigma : ndarray
        Per channel: white-noise density (SI per sqrt(s)) for ``white`` and
        ``random-walk`` (its driving noise), steady-state 1-sigma for
        ``gauss-markov``.
    tau_s : float or None
    """

    source: str
    channels: tuple
    model: str
    sigma: np.ndarray
    tau_s: float | None

    @property
    def n_states(self) -> int:
        """Extra shaping-filter states this source adds (0 for white noise)."""
        return 0 if self.model == "white" else len(self.channels)

    @property
    def q(self) -> np.ndarray:
        """Power spectral density of the driving white noise, per channel."""
        if self.model == "gauss-markov":
            return 2.0 * self.sigma**2 / self.tau_s
        return self.sigma**2


def _noise_terms(sensor):
    """(source name, NoiseModel, channel slice) of every stochastic term, in a fixed order.

    Table 1's terms first (random drift, random bias, baro noise: the order of
    every existing sensor), then the datasheet terms per sensor type: white
    (``arw`` / ``vrw``), random walk (``rrw`` / ``acc_rw``), bias instability
    (several Gauss-Markov terms sharing the name ``<type>.bias_instability``,
    which the budget sums into one row) and ``gauss_markov[i]``."""
    out = [("gyro.random_drift", sensor.gyro.random_drift, GYRO),
           ("accel.random_bias", sensor.accel.random_bias, ACCEL),
           ("baro.noise", sensor.baro.noise, slice(6, 7))]
    for section, ch, white, walk in (("gyro", GYRO, "arw", "rrw"), ("accel", ACCEL, "vrw", "acc_rw")):
        obj = getattr(sensor, section)
        out += [(f"{section}.{white}", getattr(obj, white), ch), (f"{section}.{walk}", getattr(obj, walk), ch)]
        if obj.bias_instability is not None:
            out += [(f"{section}.bias_instability", g, ch) for g in obj.bias_instability.gauss_markov()]
        out += [(f"{section}.gauss_markov[{i}]", g, ch) for i, g in enumerate(obj.gauss_markov)]
    return out


def _structural_zero(name: str, i: int, j: int) -> bool:
    """Entries that are zero by the term's structure (kept out of sweeps):
    the diagonal of a misalignment, the off-diagonal of a scale factor."""
    if name.endswith("misalignment"):
        return i == j
    if name.endswith("scale_factor"):
        return i != j
    return False


def _getattr_path(obj, path):
    for p in path:
        obj = getattr(obj, p)
    return obj


class SourceSet:
    """The parameters and noise sources of one sensor model.

    Parameters
    ----------
    sensor : SensorModel
        From :mod:`covana.sensors.catalogue`.
    include_zero : bool
        Keep parameters whose value is zero (their sensitivities serve sweeps
        and allocations); they contribute nothing to the budget.
    """

    def __init__(self, sensor, *, include_zero: bool = True):
        self.sensor = sensor
        params: list[Parameter] = []
        self._input_specs = []  # (param index, channel row, signal, column j)
        for name, path, ch, signal in _MATRIX_TERMS:
            M = np.asarray(_getattr_path(sensor, path), dtype=float).reshape(3, 3)
            for i in range(3):
                for j in range(3):
                    if M[i, j] == 0.0 and (not include_zero or _structural_zero(name, i, j)):
                        continue
                    self._input_specs.append((len(params), ch.start + i, signal, j))
                    params.append(Parameter(name, AXES[i] + AXES[j], M[i, j], abs(M[i, j]), "input"))
        for name, path, ch in _VECTOR_TERMS:
            v = np.asarray(_getattr_path(sensor, path), dtype=float).reshape(3)
            for i in range(3):
                if v[i] == 0.0 and not include_zero:
                    continue
                self._input_specs.append((len(params), ch.start + i, "one", 0))
                params.append(Parameter(name, AXES[i], v[i], abs(v[i]), "input"))
        b = float(sensor.baro.bias)
        if b != 0.0 or include_zero:
            self._input_specs.append((len(params), BARO_CH, "one", 0))
            params.append(Parameter("baro.bias", "h", b, abs(b), "input"))
        self._initial_specs = []  # (param index, term, component)
        for name, attr, labels in _INITIAL_TERMS:
            v = np.asarray(getattr(sensor.initial, attr), dtype=float).reshape(3)
            for i in range(3):
                if v[i] == 0.0 and not include_zero:
                    continue
                self._initial_specs.append((len(params), attr, i))
                params.append(Parameter(name, labels[i], v[i], abs(v[i]), "initial"))
        noise = []
        for src, term, ch in _noise_terms(sensor):
            if term is None or not np.any(np.asarray(term.sigma) > 0):
                continue
            channels = tuple(range(ch.start, ch.stop))
            sig = np.broadcast_to(np.asarray(term.sigma, dtype=float), (len(channels),)).copy()
            if term.model == "random-constant":
                # a random constant is a parameter with no signed value
                for c, s in zip(channels, sig):
                    axis = "h" if c == 6 else AXES[c % 3]
                    self._input_specs.append((len(params), c, "one", 0))
                    params.append(Parameter(src, axis, 0.0, float(s), "input"))
                continue
            noise.append(NoiseSource(src, channels, term.model, sig, term.tau_s))
        self.parameters = tuple(params)
        self.noise = tuple(noise)

    @property
    def n_params(self) -> int:
        return len(self.parameters)

    @property
    def sigma(self) -> np.ndarray:
        """1-sigma of every parameter (SI), shape (P,)."""
        return np.array([p.sigma for p in self.parameters])

    @property
    def value(self) -> np.ndarray:
        """Signed value of every parameter (SI), shape (P,)."""
        return np.array([p.value for p in self.parameters])

    def coupling_columns(self, omega_ib_b, f_b):
        """The coupling in sparse form: each input parameter drives one channel.

        Returns
        -------
        params : ndarray of int, shape (Q,)
            Indices of the input parameters.
        rows : ndarray of int, shape (Q,)
            Their channel in u (0-2 gyro, 3-5 accelerometer, 6 baro).
        signal : ndarray, shape (..., Q)
            The signal each multiplies: a component of omega_ib_b, of f_b, of
            [fy fz, fz fx, fx fy], or 1.
        """
        omega_ib_b = np.asarray(omega_ib_b, dtype=float)
        f_b = np.asarray(f_b, dtype=float)
        fx, fy, fz = f_b[..., 0], f_b[..., 1], f_b[..., 2]
        signals = {
            "omega": omega_ib_b,
            "f": f_b,
            "ff": np.stack([fy * fz, fz * fx, fx * fy], axis=-1),
            "one": np.ones(f_b.shape[:-1] + (1,)),
        }
        params = np.array([p for p, _, _, _ in self._input_specs], dtype=int)
        rows = np.array([r for _, r, _, _ in self._input_specs], dtype=int)
        signal = np.zeros(f_b.shape[:-1] + (len(params),))
        for q, (_, _, name, j) in enumerate(self._input_specs):
            signal[..., q] = signals[name][..., j]
        return params, rows, signal

    def coupling_of(self, params, omega_ib_b, f_b):
        """The coupling of a few input parameters only: (channels (k,), signals (..., k)),
        parameter ``params[i]`` driving channel ``channels[i]`` of u with ``signals[..., i]``
        (what :meth:`coupling` holds in its columns ``params``, without the full array)."""
        omega_ib_b = np.asarray(omega_ib_b, dtype=float)
        f_b = np.asarray(f_b, dtype=float)
        spec = {p: (r, name, j) for p, r, name, j in self._input_specs}
        channels = np.array([spec[int(p)][0] for p in params], dtype=int)
        out = np.ones(f_b.shape[:-1] + (len(params),))
        for i, p in enumerate(params):
            _, name, j = spec[int(p)]
            if name == "omega":
                out[..., i] = omega_ib_b[..., j]
            elif name == "f":
                out[..., i] = f_b[..., j]
            elif name == "ff":
                a, b = ((1, 2), (2, 0), (0, 1))[j]
                out[..., i] = f_b[..., a] * f_b[..., b]
        return channels, out

    def channel_order(self):
        """Parameter indices ordered by the input channel they drive (stably), those that
        drive none (the initial errors) last: each channel's parameters form one block."""
        channel = np.full(self.n_params, np.iinfo(int).max)
        for p, row, _, _ in self._input_specs:
            channel[p] = row
        return np.argsort(channel, kind="stable")

    def coupling(self, omega_ib_b, f_b):
        """Input per unit parameter, b_p(t), at a stack of times.

        Parameters
        ----------
        omega_ib_b, f_b : ndarray, shape (..., 3)
            True body rate and specific force.

        Returns
        -------
        ndarray, shape (..., 7, P)
            Column p is d u / d p.  Initial-error parameters have zero columns.
        """
        params, rows, signal = self.coupling_columns(omega_ib_b, f_b)
        B = np.zeros(signal.shape[:-1] + (7, self.n_params))
        B[..., rows, params] = signal
        return B

    def initial_state(self, lat_rad, h_m, C_nb, euler_rad, n_states, *, earth):
        """d x(0) per unit initial-error parameter, shape (n_states, P).

        Attitude errors (roll, pitch, heading) become phi through
        phi = -C_nb W(euler) d euler (W: Euler rates to body rates); position
        errors in metres become dL = dN / (R_N + h), dlambda = dE / ((R_E + h)
        cos L), dh = -dD.
        """
        X0 = np.zeros((n_states, self.n_params))
        R_N, R_E = earth.radii(lat_rad)
        to_phi = -np.asarray(C_nb) @ body_rate_matrix(euler_rad)
        pos = np.array([1.0 / (R_N + h_m), 1.0 / ((R_E + h_m) * np.cos(lat_rad)), -1.0])
        for p, term, i in self._initial_specs:
            if term == "attitude":
                X0[0:3, p] = to_phi[:, i]
            elif term == "velocity":
                X0[3 + i, p] = 1.0
            else:
                X0[6 + i, p] = pos[i]
        return X0

    def groups(self, by: str = "group"):
        """Map of budget row name -> parameter indices (``by`` = group or axis)."""
        out: dict[str, list[int]] = {}
        for k, p in enumerate(self.parameters):
            key = p.source if by == "group" else p.label
            out.setdefault(key, []).append(k)
        return out


def euler_error_matrix(C_nb, euler_rad):
    """d(roll, pitch, yaw) = M @ phi, with M = -E(euler) C_bn (eq. 3's E).

    Undefined at pitch +-90 deg (the rows of roll and yaw blow up there).
    """
    return -euler_rate_matrix(euler_rad) @ transpose(C_nb)

