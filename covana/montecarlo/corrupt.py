"""Corrupt an ideal IMU by the sensor errors of eqs. 22-23, and measure navigation errors.

The nonlinear counterpart of the linear error model: the same parameters that
:class:`covana.sensors.sources.SourceSet` couples into the input u of eq. 21 are
applied to the ideal increments, to the initial navigation state and to the
barometric altitude; the navigator (:func:`covana.nav.strapdown.navigate`) then
integrates the corrupted data, and :func:`navigation_errors` reads its errors
in the quantities of :data:`covana.lincov.propagate.QUANTITIES`.  Every function is
batched over realisations N (the next step is Monte Carlo).

Sensor errors (measured minus true, body axes; the *true* signals
``w = omega_ib_b``, ``f = f_b``)::

    d f_b     = (M_A + S_A) f + B_A + B_v [fy fz, fz fx, fx fy]              (eq. 22)
    d omega_b = (S_G + M_G) w + B_G + B_g f + B_ae [fy fz, fz fx, fx fy]     (eq. 23)

Each term is linear in its parameters p: ``u(t) = B(t) p``, with B built by
:meth:`SourceSet.coupling` from the signals ``w`` (3), ``f`` (3), the products
``[fy fz, fz fx, fx fy]`` (3) and a constant.  The measured increments over
``[t_k, t_k+1]`` are the true ones plus ``int B(t) dt p``:

* ``int w dt = dtheta_b`` and ``int f dt = dv_b`` exactly (the ideal
  increments themselves), so scale factors, misalignments and the
  mass-unbalance term are exact: ``(I + S) dtheta``, ``B_g dv``;
* ``int 1 dt = dt`` (biases exact);
* the products ``int fy fz dt`` need the signal inside the interval.  By
  default (``products="quadratic"``) each component is the quadratic with the
  sample values ``f(t_k)``, ``f(t_k+1)`` and the interval mean ``dv / dt``;
  in shifted Legendre form ``f = m + d (s - 1/2) + e (6 s^2 - 6 s + 1)``,
  ``s = (t - t_k) / dt``, ``d = f(t_k+1) - f(t_k)``, ``e = (f(t_k) + f(t_k+1)) / 2 - m``,
  and the products integrate exactly::

      int fi fj dt = dt (mi mj + di dj / 12 + ei ej / 5)

  exact for quadratic signals, O(dt^3) over a fixed time for smooth ones.
  ``products="average"`` keeps only ``dt mi mj`` (the product of the interval
  averages), low by ``dt (di dj / 12 + ei ej / 5)`` per interval: O(dt^3) per
  interval, O(dt^2) over a fixed time.

Stochastic terms (random drift, random bias, baro noise) are not applied here
unless modelled as random constants (they are then parameters like any other).

Initial errors and the baro altitude
------------------------------------
Initial errors are added to the reference sample: roll, pitch and heading to
its Euler angles (computed minus true Euler angles, as
:class:`covana.sensors.catalogue.InitialErrors` defines them), the velocity error to
``v_n``, and the N/E/D position error in metres through the radii at the true
point: ``dL = dN / (R_N + h)``, ``dlambda = dE / ((R_E + h) cos L)``,
``dh = -dD``.  The barometric altitude is the true height plus the baro bias.
"""

from __future__ import annotations

import numba
import numpy as np

from covana.nav.earth import WGS84, Ellipsoid
from covana.errors import CovanaTypeError, CovanaValueError, choice_error
from covana.nav.frames import attitude_difference, euler_defined
from covana.lincov.propagate import ARCSEC, QUANTITIES
from covana.sensors.sources import SourceSet
from covana.nav.strapdown import NavState

__all__ = [
    "PRODUCT_RULES", "SIGNALS", "baro_altitude", "corrupt_increments", "initial_errors", "initial_state",
    "navigation_errors", "signal_basis",
]

#: Rules for the integral of the products [fy fz, fz fx, fx fy] over an interval.
PRODUCT_RULES = ("quadratic", "average")

#: Signals of the basis of :func:`signal_basis`, in order.
SIGNALS = ("wx", "wy", "wz", "fx", "fy", "fz", "fyfz", "fzfx", "fxfy", "one")

_INITIAL_ROWS = {
    ("initial.attitude", "roll"): 0, ("initial.attitude", "pitch"): 1, ("initial.attitude", "heading"): 2,
    ("initial.velocity", "n"): 3, ("initial.velocity", "e"): 4, ("initial.velocity", "d"): 5,
    ("initial.position", "n"): 6, ("initial.position", "e"): 7, ("initial.position", "d"): 8,
}


# -- validation ------------------------------------------------------------------------
def _check_sources(sources) -> SourceSet:
    if not isinstance(sources, SourceSet):
        raise CovanaTypeError(f"sources: expected a covana.sensors.sources.SourceSet, found {type(sources).__name__}")
    return sources


def _values(values, sources: SourceSet) -> tuple[np.ndarray, bool]:
    """Values as (N, P) and whether they came batched."""
    if isinstance(values, (str, bytes)) or values is None:
        raise CovanaTypeError(f"values: expected an array of parameter values, found {type(values).__name__}")
    try:
        v = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise CovanaTypeError(f"values: expected an array of parameter values, found {type(values).__name__}") from exc
    P = sources.n_params
    if not ((v.ndim == 1 and v.shape[0] == P) or (v.ndim == 2 and v.shape[1] == P and v.shape[0] >= 1)):
        raise CovanaValueError(f"values: expected shape ({P},) or (N, {P}) (P = sources.n_params), found {v.shape}")
    if not np.all(np.isfinite(v)):
        raise CovanaValueError("values: expected finite values, found NaN or inf")
    return (v, True) if v.ndim == 2 else (v[None, :], False)


def _field(obj, name: str, owner: str, shape: tuple) -> np.ndarray:
    """``obj.name`` as a float array of ``shape`` (None in shape matches any length)."""
    if not hasattr(obj, name):
        raise CovanaTypeError(f"{owner}: expected an object with {name}, found {type(obj).__name__}")
    arr = np.asarray(getattr(obj, name), dtype=float)
    if arr.ndim != len(shape) or any(s is not None and a != s for a, s in zip(arr.shape, shape)):
        want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
        raise CovanaValueError(f"{owner}.{name}: expected shape {want}, found {arr.shape}")
    return arr


# -- the coupling as a basis of signals ----------------------------------------------------
def signal_basis(sources) -> np.ndarray:
    """The coupling ``B(t)`` of eqs. 22-23 split over its signals: ``B = sum_s sig_s A_s``.

    Parameters
    ----------
    sources : SourceSet

    Returns
    -------
    ndarray, shape (10, 7, P)
        ``A_s`` for the signals of :data:`SIGNALS`: ``omega_ib_b`` (3), ``f_b``
        (3), ``[fy fz, fz fx, fx fy]`` (3) and the constant 1.  Rows are the
        input channels of :meth:`SourceSet.coupling` (d omega_ib_b, d f_b,
        d h_baro).

    Notes
    -----
    Obtained by probing :meth:`SourceSet.coupling` with unit signals, then
    checked against it at a random signal, so that a new kind of term in the
    coupling cannot be silently mis-integrated.
    """
    sources = _check_sources(sources)
    e = np.eye(3)
    z = np.zeros(3)
    B0 = sources.coupling(z, z)
    A = np.empty((len(SIGNALS),) + B0.shape)
    A[9] = B0
    for j in range(3):
        A[j] = sources.coupling(e[j], z) - B0
        A[3 + j] = sources.coupling(z, e[j]) - B0
    for s, (a, b) in enumerate(((1, 2), (2, 0), (0, 1))):
        A[6 + s] = sources.coupling(z, e[a] + e[b]) - B0 - A[3 + a] - A[3 + b]
    rng = np.random.default_rng(20000)
    w, f = rng.normal(size=3), rng.normal(size=3) * 10.0
    sig = np.concatenate([w, f, [f[1] * f[2], f[2] * f[0], f[0] * f[1]], [1.0]])
    B = sources.coupling(w, f)
    if not np.allclose(np.einsum("s,scp->cp", sig, A), B, rtol=1e-12, atol=1e-12 * np.abs(B).max()):
        raise RuntimeError("SourceSet.coupling is not of the form of eqs. 22-23 (linear in omega_ib_b and f_b "
                           "plus the products [fy fz, fz fx, fx fy]); covana.montecarlo.corrupt must be extended")
    return A


def _signal_integrals(imu, products: str) -> np.ndarray:
    """Integral of every signal of :data:`SIGNALS` over each interval, shape (K, 10)."""
    time_s = _field(imu, "time_s", "imu", (None,))
    K = time_s.shape[0] - 1
    if K < 1:
        raise CovanaValueError(f"imu.time_s: expected at least 2 samples, found {K + 1}")
    dtheta = _field(imu, "dtheta_b", "imu", (K, 3))
    dv = _field(imu, "dv_b", "imu", (K, 3))
    dt = np.diff(time_s)
    if not np.all(dt > 0):
        raise CovanaValueError("imu.time_s: expected strictly increasing sample times")
    m = dv / dt[:, None]
    prod = np.stack([m[:, 1] * m[:, 2], m[:, 2] * m[:, 0], m[:, 0] * m[:, 1]], axis=-1)
    if products == "quadratic":
        f_b = _field(imu, "f_b", "imu", (K + 1, 3))
        d = f_b[1:] - f_b[:-1]
        e = 0.5 * (f_b[1:] + f_b[:-1]) - m
        for s, (a, b) in enumerate(((1, 2), (2, 0), (0, 1))):
            prod[:, s] += d[:, a] * d[:, b] / 12.0 + e[:, a] * e[:, b] / 5.0
    elif products != "average":
        raise choice_error("products", products, PRODUCT_RULES)
    I = np.empty((K, len(SIGNALS)))
    I[:, 0:3] = dtheta
    I[:, 3:6] = dv
    I[:, 6:9] = prod * dt[:, None]
    I[:, 9] = dt
    return I


@numba.njit(cache=True, nogil=True)
def _apply_errors(I, AV, dtheta0, dv0, dtheta, dv):
    """dtheta[k, n, c] = sum_s I[k, s] AV[s, n, c] + dtheta0[k, c] (and dv with AV[..., 3 + c]),
    summed over s in order (the arithmetic of ``einsum("ks,snc->knc")`` plus the ideal);
    AV (S, N, 6) contiguous."""
    K, S = I.shape
    N = AV.shape[1]
    M = AV.reshape(S, N * 6)
    acc = np.empty(N * 6)
    for k in range(K):
        acc[:] = 0.0
        for s in range(S):
            Iks = I[k, s]
            for j in range(N * 6):
                acc[j] += Iks * M[s, j]
        for n in range(N):
            for c in range(3):
                dtheta[k, n, c] = acc[6 * n + c] + dtheta0[k, c]
                dv[k, n, c] = acc[6 * n + 3 + c] + dv0[k, c]


# -- public API ----------------------------------------------------------------------
def corrupt_increments(imu, sources, values, *, products: str = "quadratic",
                       out: tuple | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Measured angle and velocity increments: the true ones plus the errors of eqs. 22-23.

    Parameters
    ----------
    imu : ImuSignals
        The ideal IMU (:func:`covana.nav.imu.ideal_imu`): ``time_s`` (K+1,),
        ``f_b`` (K+1, 3) at the samples, ``dtheta_b`` and ``dv_b`` (K, 3)
        over the intervals.
    sources : SourceSet
        The parameters and their coupling.
    values : array_like, shape (P,) or (N, P)
        Parameter values (SI), one row per realisation.  Only parameters of
        kind ``"input"`` act on the increments (the baro bias acts through
        :func:`baro_altitude`, initial errors through :func:`initial_state`).
    products : {"quadratic", "average"}
        How ``int [fy fz, fz fx, fx fy] dt`` is formed over an interval: the
        quadratic through the two sample values and the mean (exact for
        quadratic signals; default), or the product of the interval means
        (O(dt^2) over a fixed time).  See the module docstring.
    out : (dtheta_b, dv_b) arrays of shape (K, N, 3), optional
        Written in place (views of a larger batch may be given) and returned;
        values must then be (N, P).

    Returns
    -------
    dtheta_b, dv_b : ndarray
        Shape (K, 3) for values (P,), (K, N, 3) for values (N, P):
        ``dtheta_b + int d omega_ib_b dt`` and ``dv_b + int d f_b dt`` with
        ``d omega = B_G(t) p`` (eq. 23) and ``d f = B_A(t) p`` (eq. 22) at the
        true signals.

    Raises
    ------
    CovanaValueError
        For shapes that do not fit (the message names the argument, the
        expected and the found shape).
    """
    sources = _check_sources(sources)
    V, batched = _values(values, sources)
    I = _signal_integrals(imu, products)
    A = signal_basis(sources)
    K, N = I.shape[0], V.shape[0]
    if out is None:
        out = (np.empty((K, N, 3)), np.empty((K, N, 3)))
    elif not batched or any(np.shape(o) != (K, N, 3) for o in out):
        raise CovanaValueError(f"out: expected two arrays of shape ({K}, {N}, 3) with values (N, P), "
                               f"found {[np.shape(o) for o in out]} with values {np.shape(values)}")
    AV = np.einsum("scp,np->snc", A[:, 0:6, :], V)  # (10, N, 6): per-signal error of each realisation
    _apply_errors(I, np.ascontiguousarray(AV), np.asarray(imu.dtheta_b, dtype=float), np.asarray(imu.dv_b, dtype=float), out[0], out[1])
    if not batched:
        return out[0][:, 0, :], out[1][:, 0, :]
    return out


def initial_errors(sources, values) -> np.ndarray:
    """The initial-error parameters as (N, 9) rows [d roll, d pitch, d heading, dvN, dvE, dvD, dN, dE, dD].

    Angles in rad, velocity in m/s, position in m (D positive down); shape (9,)
    for values (P,).
    """
    sources = _check_sources(sources)
    V, batched = _values(values, sources)
    M = np.zeros((9, sources.n_params))
    for p, par in enumerate(sources.parameters):
        if par.kind == "initial":
            key = (par.source, par.axis)
            if key not in _INITIAL_ROWS:
                raise RuntimeError(f"initial parameter {par.label!r} is not known to covana.montecarlo.corrupt")
            M[_INITIAL_ROWS[key], p] = 1.0
    d = V @ M.T
    return d if batched else d[0]


def initial_state(ref, sources, values, *, index: int = 0, earth: Ellipsoid = WGS84) -> NavState:
    """The reference sample ``index`` perturbed by the initial-error parameters.

    Parameters
    ----------
    ref : Trajectory
        Reference samples (``lat_rad, lon_rad, h_m, v_n, euler_rad``).
    sources : SourceSet
    values : array_like, shape (P,) or (N, P)
        Parameter values (SI); only kind ``"initial"`` parameters act.
    index : int
        The sample of ``ref`` to start from.
    earth : Ellipsoid
        For the radii R_N, R_E.

    Returns
    -------
    NavState
        N = 1 for values (P,), else N.  Computed Euler angles = true + (d roll,
        d pitch, d heading); ``v_n`` + (dvN, dvE, dvD); ``lat + dN / (R_N + h)``,
        ``lon + dE / ((R_E + h) cos L)``, ``h - dD``, with the radii at the
        true point (so :func:`navigation_errors` returns exactly these errors
        at the start); baro-loop state a_c = 0.

    Notes
    -----
    To first order the attitude error is the phi-angle
    ``phi = -C_nb W(euler) d euler`` of :meth:`SourceSet.initial_state`, which
    the linear model starts from.
    """
    sources = _check_sources(sources)
    V, batched = _values(values, sources)
    if not isinstance(earth, Ellipsoid):
        raise CovanaTypeError(f"earth: expected a covana.nav.earth.Ellipsoid, found {type(earth).__name__}")
    lat = _field(ref, "lat_rad", "ref", (None,))
    n_t = lat.shape[0]
    lon = _field(ref, "lon_rad", "ref", (n_t,))
    h = _field(ref, "h_m", "ref", (n_t,))
    v_n = _field(ref, "v_n", "ref", (n_t, 3))
    euler = _field(ref, "euler_rad", "ref", (n_t, 3))
    if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or not -n_t <= index < n_t:
        raise CovanaValueError(f"index: expected an integer sample index in [{-n_t}, {n_t}), found {index!r}")
    d = initial_errors(sources, V)  # (N, 9)
    L, lam, hh = lat[index], lon[index], h[index]
    R_N, R_E = earth.radii(L)
    state = NavState.from_euler(
        L + d[:, 6] / (R_N + hh),
        lam + d[:, 7] / ((R_E + hh) * np.cos(L)),
        hh - d[:, 8],
        v_n[index][None, :] + d[:, 3:6],
        euler[index][None, :] + d[:, 0:3],
    )
    return state


def baro_altitude(ref_h_m, sources, values) -> np.ndarray:
    """Barometric altitude: the true height plus the baro bias.

    Parameters
    ----------
    ref_h_m : array_like, shape (K+1,)
        True height at the samples (m).
    sources : SourceSet
    values : array_like, shape (P,) or (N, P)

    Returns
    -------
    ndarray, shape (K+1,) for values (P,), (K+1, N) for values (N, P)
        ``h_baro = h + baro bias`` (measured minus true, the d h_baro input of
        the linear model), for :func:`covana.nav.strapdown.navigate`'s ``h_baro_m``.
    """
    sources = _check_sources(sources)
    V, batched = _values(values, sources)
    h = np.asarray(ref_h_m, dtype=float)
    if h.ndim != 1 or h.shape[0] < 1:
        raise CovanaValueError(f"ref_h_m: expected shape (K+1,), found {h.shape}")
    if not np.all(np.isfinite(h)):
        raise CovanaValueError("ref_h_m: expected finite values, found NaN or inf")
    A = signal_basis(sources)
    if np.any(A[:9, 6, :] != 0.0):
        raise RuntimeError("the d h_baro input depends on the IMU signals; covana.montecarlo.corrupt must be extended")
    bias = V @ A[9, 6, :]  # (N,)
    out = h[:, None] + bias[None, :]
    return out if batched else out[:, 0]


def _wrap(x):
    return (x + np.pi) % (2.0 * np.pi) - np.pi


def navigation_errors(nav_history, ref, *, earth: Ellipsoid = WGS84) -> dict:
    """Computed minus true navigation errors in the quantities of :data:`covana.lincov.propagate.QUANTITIES`.

    Parameters
    ----------
    nav_history : NavHistory
        Navigator output (n_out samples, N realisations).
    ref : Trajectory
        The reference at the same n_out times (``path.evaluate(nav.time_s)``).
    earth : Ellipsoid

    Returns
    -------
    dict
        ``"time_s"`` (n_out,) and one array (n_out, N) per quantity:
        ``pos_n_m = (R_N + h) dL``, ``pos_e_m = (R_E + h) cos L dlambda``,
        ``pos_d_m = -dh`` (radii and h at the true point), ``vel_*_mps``,
        ``phi_*_arcsec`` the phi-angle of
        ``C_nb_computed = (I - [phi x]) C_nb_true`` (exact rotation vector,
        :func:`covana.nav.frames.attitude_difference`), and ``roll/pitch/heading_arcsec``
        the Euler-angle differences wrapped to +-180 deg (NaN where the true
        pitch is within 1e-6 of +-90 deg, as in the linear output map).
    """
    if not isinstance(earth, Ellipsoid):
        raise CovanaTypeError(f"earth: expected a covana.nav.earth.Ellipsoid, found {type(earth).__name__}")
    t_nav = _field(nav_history, "time_s", "nav_history", (None,))
    n_out = t_nav.shape[0]
    lat_c = _field(nav_history, "lat_rad", "nav_history", (n_out, None))
    N = lat_c.shape[1]
    lon_c = _field(nav_history, "lon_rad", "nav_history", (n_out, N))
    h_c = _field(nav_history, "h_m", "nav_history", (n_out, N))
    v_c = _field(nav_history, "v_n", "nav_history", (n_out, N, 3))
    t_ref = _field(ref, "time_s", "ref", (None,))
    if t_ref.shape != (n_out,):
        raise CovanaValueError(f"ref: expected the {n_out} output times of nav_history, "
                               f"found shape {t_ref.shape} (evaluate the path at nav_history.time_s)")
    if np.any(np.abs(t_ref - t_nav) > 1e-6):
        k = int(np.argmax(np.abs(t_ref - t_nav)))
        raise CovanaValueError(f"ref.time_s: expected the times of nav_history, found {t_ref[k]!r} s "
                               f"at sample {k} instead of {t_nav[k]!r} s")
    lat = _field(ref, "lat_rad", "ref", (n_out,))[:, None]
    lon = _field(ref, "lon_rad", "ref", (n_out,))[:, None]
    h = _field(ref, "h_m", "ref", (n_out,))[:, None]
    v_n = _field(ref, "v_n", "ref", (n_out, 3))[:, None, :]
    C_nb = _field(ref, "C_nb", "ref", (n_out, 3, 3))[:, None]
    euler = _field(ref, "euler_rad", "ref", (n_out, 3))[:, None, :]
    R_N, R_E = earth.radii(lat)
    out = {"time_s": t_nav.copy()}
    pos = np.stack([(R_N + h) * (lat_c - lat), (R_E + h) * np.cos(lat) * _wrap(lon_c - lon), -(h_c - h)], axis=-1)
    dv = v_c - v_n
    phi = attitude_difference(nav_history.C_nb, C_nb) / ARCSEC
    de = _wrap(np.asarray(nav_history.euler_rad) - euler) / ARCSEC
    de = np.where(~euler_defined(euler[..., 1:2]), np.nan, de)
    for k, name in enumerate(QUANTITIES):
        block, i = divmod(k, 3)
        out[name] = (pos, dv, phi, de)[block][..., i]
    return out
