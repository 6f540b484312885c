"""Nonlinear strapdown navigation with a baro-damped vertical channel.

The navigator integrates IMU increments (delta-theta, delta-v over each step of
a uniform time grid) from an initial state, for many realisations at once along
a batch axis N.  It is the independent truth for the linear error model (finite
differences of :func:`nav_rates`) and the engine of the Monte Carlo runs, so it
is written to be exact to second order in the step, batched and fast.

Equations (Hong, Kwon & Kwon 2000, section II, with the corrections of
``shared/docs/equations.md``)
-----------------------------------------------------------------------------
* Attitude, eq. 1 / eqs. 5-6: ``C_nb-dot = C_nb [omega_nb_b x]`` with
  ``omega_nb_b = omega_ib_b - C_bn (omega_ie_n + omega_en_n)``, integrated as a
  quaternion (never as Euler rates).
* Velocity, eq. 9: ``v_n-dot = C_nb f_b - (2 omega_ie_n + omega_en_n) x v_n + g_n``
  with normal gravity ``g_n = [0, 0, gamma(L, h)]`` (it already contains the
  centripetal term) and the transport rate of eq. 12 corrected.
* Position, eq. 15: ``L-dot = vN / (R_N + h)``,
  ``lambda-dot = vE / ((R_E + h) cos L)``, ``h-dot = -vD``.
* Baro-inertial loop (paper Fig. 2; third-order loop of equations.md; its
  equations and gains are in :mod:`covana.nav.baro`): with the height error
  ``e = h - h_baro``, ``- k1 e`` in h-dot, ``+ k2 e + a_c`` in vD-dot and
  ``a_c-dot = k3 e``.

:func:`nav_rates` evaluates these continuous equations in one place;
:func:`navigate` is their discrete solution.

Algorithm of one step t_k -> t_k+1 (after Savage, *Strapdown Analytics*, and
Titterton & Weston, 2nd ed., ch. 11; written for covana)
-----------------------------------------------------------------------------
1. Body frame, from the increments only (so it is done for a block of steps
   at once, vectorised):

   * coning: ``alpha = dtheta_k + (1/12) dtheta_k-1 x dtheta_k`` (two-sample);
     ``C_b(k)b(k+1) = exp([alpha x])`` exactly, as a quaternion;
   * velocity: ``u = dv_k + a dtheta_k x dv_k + b dtheta_k x (dtheta_k x dv_k)
     + 1/12 (dtheta_k-1 x dv_k + dv_k-1 x dtheta_k)`` with
     ``a = (1 - cos t) / t^2 ~ 1/2``, ``b = (t - sin t) / t^3 ~ 1/6``,
     ``t = |dtheta_k|``: the rotation compensation ``(exp(Theta) - I) / Theta``,
     exact for a constant rate and a constant f_b, and two-sample sculling.
     For a constant rate and a specific force fixed in n the sum errs by
     O(h^5) per step (without the b term and the sculling it would be
     O(h^3): 1.6e-4 m/s^2 for a 2 rad/s spin at 100 Hz).  The increment
     before step 0 is the linear back-extrapolation ``2 x_0 - x_1``, which
     makes the two-sample terms of step 0 those of the pair (x_0, x_1).

2. Navigation frame, an explicit midpoint (RK2) step: an Euler predictor to
   t_k+1 gives the midpoint state (L, h, v_n, a_c at t_k+1/2); at that
   midpoint the earth rate, transport rate, radii, gravity, Coriolis and the
   baro terms are evaluated once more and

   * ``xi = (omega_ie_n + omega_en_n) dt``, ``C_n(k+1)n(k) = exp(-[xi x])``;
   * ``dv_sf_n = (I - 1/2 [xi x]) C_nb(k) u`` (the predictor uses xi at t_k);
     its O(xi^2) remainder is the only error left for a vehicle at rest with
     exact increments, about 2e-9 m/s^2 (1 mm through the Schuler loop);
   * ``v_k+1 = v_k + dv_sf_n + (g_n - (2 omega_ie_n + omega_en_n) x v_n
     + baro) dt``, all at the midpoint;
   * position by the trapezoid rule with the midpoint radii,
     ``L_k+1 = L_k + (vN_k + vN_k+1) dt / (2 (R_N + h))`` (and lambda alike),
     ``h_k+1 = h_k - (vD_k + vD_k+1) dt / 2 - k1 e dt``,
     ``a_c,k+1 = a_c,k + k3 e dt`` with ``e`` at the midpoint;
   * ``q_nb(k+1) = q(-xi) * q_nb(k) * q(alpha)``, then normalised.

The rotation ``q(-xi)`` uses the series of cos(x/2) and sin(x/2)/x to x^6,
exact in double precision for ``|xi| < 0.1 rad`` per step (``omega_in_n`` is
below 1e-3 rad/s except within a few kilometres of a pole).

Speed: the loop over time runs in compiled code (numba,
:func:`covana.nav.strapdown_kernel.run_block`), the body-frame terms and the
step computed per realisation inside it, so nothing of size K x N is made
besides the increments given: about 10 ms a run for the 600 s flight at
100 Hz (60 000 steps; 0.2 us a step and realisation).  The step itself,
:func:`covana.nav.strapdown_kernel.nav_step`, is written once; the reference
path (``_COMPILED = False``, for the tests) runs it uncompiled with the loop
over time in Python, on Python floats for N = 1 and on numpy arrays of length
N otherwise, with the body-frame terms precomputed by ``_body_terms`` in blocks
of at most :data:`BLOCK_STEPS` steps.  Both paths give the same numbers to
round-off (tests/test_montecarlo_speed_equivalence.py).  Blocks of steps (also
the interval of ``progress`` and of the finiteness checks) keep memory bounded
for per-realisation increments, which are neither copied nor converted as a
whole.

Modules: the state containers :class:`NavState` and :class:`NavHistory` are
in :mod:`covana.nav.state`, the loop :class:`BaroLoop` in :mod:`covana.nav.baro`;
both are importable from here as before.

Time grid (``docs/design.md``): sample k is at ``t0_s + k dt_s``; increment k
integrates over [t_k, t_k+1]; the baro altitude is given at the samples.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import numpy as np

from covana.errors import CovanaTypeError, CovanaValueError
from covana.nav import frames
from covana.nav.baro import BaroLoop, _check_baro
from covana.nav.earth import WGS84, Ellipsoid, check_ellipsoid
from covana.nav.limits import as_float, as_float_array
from covana.nav.state import NavHistory, NavState
from covana.nav.strapdown_kernel import earth_constants, nav_step, run_block

__all__ = ["BLOCK_STEPS", "BaroLoop", "NavHistory", "NavRates", "NavState", "nav_rates", "navigate"]

#: Steps whose body-frame terms are precomputed together (and the interval at
#: which ``progress`` is called); fewer with per-realisation increments, so
#: that a block holds at most ``_BLOCK_VALUES`` steps x realisations.
BLOCK_STEPS = 2048
_BLOCK_VALUES = 1 << 18
#: Integrate in compiled code (:mod:`covana.nav.strapdown_kernel`); False takes the reference
#: path, the loop over time in Python (tests compare the two).
_COMPILED = True

# the checks of every argument (one definition each, shared with covana.nav.baro and covana.nav.state)
_float_array = as_float_array
_float_scalar = as_float
_check_earth = check_ellipsoid


# -- continuous-time equations ------------------------------------------------------
class NavRates(NamedTuple):
    """Time derivatives of the navigation state (each shaped like its state)."""

    lat_dot: np.ndarray
    lon_dot: np.ndarray
    h_dot: np.ndarray
    v_n_dot: np.ndarray
    C_nb_dot: np.ndarray
    a_c_dot: np.ndarray


def nav_rates(lat_rad, lon_rad, h_m, v_n, C_nb, f_b, omega_ib_b, *, earth: Ellipsoid = WGS84,
              baro: BaroLoop | None = None, h_baro_m=None, a_c=None) -> NavRates:
    """The continuous nonlinear navigation equations (the one definition).

    Broadcasts over leading axes.  ``lon_rad`` does not enter the rates (it is
    taken for the symmetry of the state).

    Returns
    -------
    NavRates
        ``lat_dot, lon_dot, h_dot`` (eq. 15, with ``- k1 (h - h_baro)`` in
        h_dot when ``baro`` is given), ``v_n_dot`` (eq. 9 with
        ``f_n = C_nb f_b``, plus ``k2 (h - h_baro) + a_c`` in the down
        component), ``C_nb_dot = C_nb [omega_nb_b x]`` (eq. 1,
        ``omega_nb_b = omega_ib_b - C_bn (omega_ie_n + omega_en_n)``) and
        ``a_c_dot = k3 (h - h_baro)`` (0 without a loop).
    """
    earth = _check_earth(earth)
    baro = _check_baro(baro)
    lat = np.asarray(lat_rad, dtype=float)
    h = np.asarray(h_m, dtype=float)
    v_n = np.asarray(v_n, dtype=float)
    C_nb = np.asarray(C_nb, dtype=float)
    f_b = np.asarray(f_b, dtype=float)
    omega_ib_b = np.asarray(omega_ib_b, dtype=float)
    for name, arr, tail in (("v_n", v_n, (3,)), ("C_nb", C_nb, (3, 3)), ("f_b", f_b, (3,)),
                            ("omega_ib_b", omega_ib_b, (3,))):
        if arr.shape[arr.ndim - len(tail):] != tail:
            raise CovanaValueError(f"{name}: expected shape (..., {', '.join(map(str, tail))}), found {arr.shape}")

    f_n = frames.matvec(C_nb, f_b)
    lat_dot, lon_dot, h_dot = earth.position_rates(lat, h, v_n)
    v_dot = earth.velocity_rate_n(lat, h, v_n, f_n)
    omega_in_n = earth.omega_ie_n(lat) + earth.omega_en_n(lat, h, v_n)
    omega_nb_b = omega_ib_b - frames.matvec(frames.transpose(C_nb), omega_in_n)
    C_dot = frames.dcm_rate(C_nb, omega_nb_b)
    if baro is None:
        if h_baro_m is not None:
            raise CovanaValueError("h_baro_m: given without a baro loop; pass baro=BaroLoop(...) or drop h_baro_m")
        a_c_dot = np.zeros(np.shape(h_dot))
    else:
        if h_baro_m is None:
            raise CovanaValueError("h_baro_m: required when baro is given (the baro altitude, m)")
        e = h - np.asarray(h_baro_m, dtype=float)
        ac = 0.0 if a_c is None else np.asarray(a_c, dtype=float)
        h_dot = h_dot - baro.k1 * e
        v_dot = np.array(v_dot, copy=True)
        v_dot[..., 2] = v_dot[..., 2] + baro.k2 * e + ac
        a_c_dot = baro.k3 * e * np.ones(np.shape(h_dot))
    return NavRates(lat_dot, lon_dot, h_dot, v_dot, C_dot, a_c_dot)


# -- the discrete navigator ------------------------------------------------------------
def _increments(value, name: str, n: int) -> np.ndarray:
    # no copy and no whole-array finiteness check: (K, N, 3) may be large; the
    # blocks are checked as they are used
    arr = _float_array(value, name, copy=False, check_finite=False)
    if not ((arr.ndim == 2 and arr.shape[1] == 3) or (arr.ndim == 3 and arr.shape[1:] == (n, 3))):
        raise CovanaValueError(f"{name}: expected shape (K, 3) or (K, N, 3) with N = {n}, found {arr.shape}")
    return arr


def _body_terms(dth, dv, dth_prev, dv_prev, coning: bool, sculling: bool) -> np.ndarray:
    """Quaternion q(alpha) and compensated velocity increment u for a block.

    dth, dv : (B, ..., 3), dth_prev, dv_prev : (..., 3) the increments before
    the block.  Returns (B, ..., 7): [q(alpha) (4), u (3)].
    """
    cross = np.cross
    # rotation compensation, exact for a constant rate and a constant f_b:
    # u = (exp(Theta) - I) Theta^-1 dv = dv + a Theta dv + b Theta^2 dv,
    # a = (1 - cos t) / t^2, b = (t - sin t) / t^3, series below t = 0.01
    th2 = np.einsum("...i,...i->...", dth, dth)
    small = th2 < 1e-4
    t = np.sqrt(np.where(small, 1.0, th2))
    a = np.where(small, 0.5 - th2 * (1.0 / 24.0 - th2 / 720.0), (1.0 - np.cos(t)) / (t * t))
    b = np.where(small, 1.0 / 6.0 - th2 * (1.0 / 120.0 - th2 / 5040.0), (t - np.sin(t)) / (t * t * t))
    rot = cross(dth, dv)
    u = dv + a[..., None] * rot + b[..., None] * cross(dth, rot)
    if coning or sculling:
        dth_p = np.concatenate([dth_prev[None], dth[:-1]], axis=0)
    alpha = dth + cross(dth_p, dth) / 12.0 if coning else dth
    if sculling:
        dv_p = np.concatenate([dv_prev[None], dv[:-1]], axis=0)
        u = u + (cross(dth_p, dv) + cross(dv_p, dth)) / 12.0
    return np.concatenate([frames.rotvec_to_quat(alpha), u], axis=-1)


def _make_step(dt: float, earth: Ellipsoid, baro: BaroLoop | None):
    """The navigation-frame step of the reference path: :func:`covana.nav.strapdown_kernel.nav_step`
    uncompiled, as a closure over the constants (on Python floats for N = 1, else on numpy
    arrays of shape (N,))."""
    ec = earth_constants(earth)
    use_baro = baro is not None
    k1, k2, k3 = (baro.k1, baro.k2, baro.k3) if use_baro else (0.0, 0.0, 0.0)

    def step(*args):
        return nav_step(*args, dt, ec, use_baro, k1, k2, k3)

    return step


def _check_block(dth, dvb, b0, b1):
    for name, arr in (("dtheta_b", dth), ("dv_b", dvb)):
        if not np.all(np.isfinite(arr[b0:b1])):
            bad = b0 + int(np.argmin(np.isfinite(arr[b0:b1]).reshape(b1 - b0, -1).all(axis=1)))
            raise CovanaValueError(f"{name}: expected finite values, found NaN or inf at step {bad}")


def _prev_increments(dth, dvb, n_steps):
    # The two-sample terms of step 0 need the increment before it: the linear
    # back-extrapolation 2 x_0 - x_1 makes them equal to the same terms
    # formed from the pair (x_0, x_1), which is as accurate for a rate that
    # is linear over [t_0, t_2] (with K = 1 they vanish).
    if n_steps >= 2:
        return 2.0 * dth[0] - dth[1], 2.0 * dvb[0] - dvb[1]
    return (dth[0], dvb[0]) if n_steps else (None, None)


def _block_steps(shared: bool, n: int) -> int:
    return max(1, min(BLOCK_STEPS, _BLOCK_VALUES // (1 if shared else n)))


def _integrate_compiled(initial, dth, dvb, hb, n_steps, stride, dt, earth, baro, coning, sculling, progress):
    """The loop over time in compiled code (:func:`covana.nav.strapdown_kernel.run_block`),
    block by block; returns the output fields (lat, lon, h, v, q, a_c)."""
    n = initial.n
    dth = dth.reshape(n_steps, -1, 3)
    dvb = dvb.reshape(n_steps, -1, 3)
    shared = dth.shape[1] == dvb.shape[1] == 1
    mixed = dth.shape[1] != dvb.shape[1]  # one shared, one per realisation: broadcast block by block
    hb2 = np.zeros((n_steps + 1, 1)) if hb is None else hb.reshape(n_steps + 1, -1)
    n_out = n_steps // stride + 1
    lat_o, lon_o, h_o, ac_o = (np.empty((n_out, n)) for _ in range(4))
    v_o = np.empty((n_out, n, 3))
    q_o = np.empty((n_out, n, 4))
    state = np.empty((n, 11))
    state[:, 0], state[:, 1], state[:, 2] = initial.lat_rad, initial.lon_rad, initial.h_m
    state[:, 3:6] = initial.v_n
    state[:, 6:10] = initial.q_nb
    state[:, 10] = initial.a_c
    lat_o[0], lon_o[0], h_o[0], v_o[0], q_o[0], ac_o[0] = (state[:, 0], state[:, 1], state[:, 2], state[:, 3:6],
                                                           state[:, 6:10], state[:, 10])
    outs = (lat_o, lon_o, h_o, ac_o, v_o, q_o)
    ec = earth_constants(earth)
    use_baro = baro is not None
    k1, k2, k3 = (baro.k1, baro.k2, baro.k3) if use_baro else (0.0, 0.0, 0.0)
    dth_prev, dv_prev = _prev_increments(dth, dvb, n_steps)
    block = _block_steps(shared, n)
    for b0 in range(0, n_steps, block):
        b1 = min(n_steps, b0 + block)
        _check_block(dth, dvb, b0, b1)
        th, v = dth[b0:b1], dvb[b0:b1]
        if mixed:
            th, v = (np.ascontiguousarray(x) for x in np.broadcast_arrays(th, v))
            dth_prev, dv_prev = (np.ascontiguousarray(x) for x in np.broadcast_arrays(dth_prev, dv_prev))
        run_block(state, th, v, dth_prev, dv_prev, hb2[b0:b1 + 1] if use_baro else hb2[:1],
                  use_baro, b0, stride, outs, dt, ec, k1, k2, k3, coning, sculling)
        dth_prev, dv_prev = dth[b1 - 1], dvb[b1 - 1]
        if progress is not None:
            progress(b1, n_steps)
    if progress is not None and n_steps == 0:
        progress(0, 0)
    return lat_o, lon_o, h_o, v_o, q_o, ac_o


def _integrate_python(initial, dth, dvb, hb, n_steps, stride, dt, earth, baro, coning, sculling, progress):
    """The reference path: the loop over time in Python, its body on the N realisations at
    once (numpy arrays; Python floats for N = 1); returns the output fields."""
    n = initial.n
    scalar = n == 1
    if scalar:
        dth = dth.reshape(n_steps, 3)
        dvb = dvb.reshape(n_steps, 3)
    shared = dth.ndim == 2 and dvb.ndim == 2
    if not shared:
        dth, dvb = np.broadcast_arrays(dth.reshape(n_steps, -1, 3), dvb.reshape(n_steps, -1, 3))
    if hb is None:
        hb_rows = None
    elif scalar or hb.ndim == 1:
        hb_rows = hb.reshape(n_steps + 1, -1)[:, 0].tolist()
    else:
        hb_rows = hb

    n_out = n_steps // stride + 1
    init = (initial.lat_rad, initial.lon_rad, initial.h_m, *initial.v_n.T, *initial.q_nb.T, initial.a_c)
    if scalar:
        # rows of Python floats, split into the fields at the end (small)
        buf = np.empty((n_out, 11))
        state = tuple(float(x[0]) for x in init)
        store = buf.__setitem__
    else:
        # written straight into the final layout (no copy of a large buffer)
        lat_o, lon_o, h_o, ac_o = (np.empty((n_out, n)) for _ in range(4))
        v_o = np.empty((n_out, n, 3))
        q_o = np.empty((n_out, n, 4))
        state = tuple(np.array(x, dtype=float) for x in init)

        def store(j, s):
            lat_o[j], lon_o[j], h_o[j] = s[0], s[1], s[2]
            v = v_o[j]
            v[:, 0], v[:, 1], v[:, 2] = s[3], s[4], s[5]
            q = q_o[j]
            q[:, 0], q[:, 1], q[:, 2], q[:, 3] = s[6], s[7], s[8], s[9]
            ac_o[j] = s[10]
    store(0, state)
    step = _make_step(dt, earth, baro)

    dth_prev, dv_prev = _prev_increments(dth, dvb, n_steps)
    block = _block_steps(shared, n)
    for b0 in range(0, n_steps, block):
        b1 = min(n_steps, b0 + block)
        _check_block(dth, dvb, b0, b1)
        P = _body_terms(dth[b0:b1], dvb[b0:b1], dth_prev, dv_prev, coning, sculling)
        dth_prev = dth[b1 - 1]
        dv_prev = dvb[b1 - 1]
        rows = P.tolist() if shared else np.ascontiguousarray(np.moveaxis(P, -1, 1))
        k = b0
        for r in rows:
            if hb_rows is None:
                state = step(*state, *r, 0.0, 0.0)
            else:
                state = step(*state, *r, hb_rows[k], hb_rows[k + 1])
            k += 1
            if k % stride == 0:
                store(k // stride, state)
        if progress is not None:
            progress(b1, n_steps)
    if progress is not None and n_steps == 0:
        progress(0, 0)

    if scalar:
        lat_o, lon_o, h_o, ac_o = (buf[:, i, None].copy() for i in (0, 1, 2, 10))
        v_o = buf[:, None, 3:6].copy()
        q_o = buf[:, None, 6:10].copy()
    return lat_o, lon_o, h_o, v_o, q_o, ac_o


def navigate(
    initial: NavState,
    dtheta_b,
    dv_b,
    dt_s: float,
    *,
    t0_s: float = 0.0,
    earth: Ellipsoid = WGS84,
    baro: BaroLoop | None = None,
    h_baro_m=None,
    output_stride: int = 1,
    coning: bool = True,
    sculling: bool = True,
    progress: Callable[[int, int], object] | None = None,
) -> NavHistory:
    """Integrate IMU increments from ``initial`` for N realisations at once.

    Parameters
    ----------
    initial : NavState
        State at ``t0_s`` of the N realisations.
    dtheta_b, dv_b : array (K, 3) or (K, N, 3)
        Increments over [t_k, t_k+1] of omega_ib_b (rad) and f_b (m/s), as
        integrating gyros and accelerometers deliver them; (K, 3) is shared
        by all realisations.
    dt_s : float
        Step (s) of the uniform time grid.
    t0_s : float
        Time of ``initial`` (s).
    earth : Ellipsoid
        Earth model.
    baro : BaroLoop or None
        Baro-inertial loop; None leaves the vertical channel free (unstable).
    h_baro_m : array (K+1,) or (K+1, N)
        Baro altitude at the K+1 sample times (m); required with ``baro``.
    output_stride : int
        Keep samples 0, s, 2s, ... (the initial state is always kept); a last
        sample that is not a multiple of s is not kept.
    coning, sculling : bool
        Apply the two-sample coning / sculling corrections (for tests of the
        algorithm; the rotation compensation is always applied).
    progress : callable(k, K) or None
        Called with the number of steps done after every block of (at most)
        :data:`BLOCK_STEPS` steps; the last call is ``progress(K, K)``.

    Returns
    -------
    NavHistory
        ``n_out = K // output_stride + 1`` samples.
    """
    if not isinstance(initial, NavState):
        raise CovanaTypeError(f"initial: expected a NavState, found {type(initial).__name__}")
    earth = _check_earth(earth)
    baro = _check_baro(baro)
    n = initial.n
    dt = _float_scalar(dt_s, "dt_s")
    if dt <= 0.0:
        raise CovanaValueError(f"dt_s: expected a step > 0 s, found {dt!r}")
    t0 = _float_scalar(t0_s, "t0_s")
    dth = _increments(dtheta_b, "dtheta_b", n)
    dvb = _increments(dv_b, "dv_b", n)
    if dth.shape[0] != dvb.shape[0]:
        raise CovanaValueError(
            f"dv_b: expected as many steps as dtheta_b (K = {dth.shape[0]}), found shape {dvb.shape}"
        )
    n_steps = dth.shape[0]
    if isinstance(output_stride, bool) or not isinstance(output_stride, (int, np.integer)) or output_stride < 1:
        raise CovanaValueError(f"output_stride: expected an integer >= 1, found {output_stride!r}")
    stride = int(output_stride)
    for name, flag in (("coning", coning), ("sculling", sculling)):
        if not isinstance(flag, (bool, np.bool_)):
            raise CovanaTypeError(f"{name}: expected a bool, found {type(flag).__name__}")
    if progress is not None and not callable(progress):
        raise CovanaTypeError(f"progress: expected a callable(k, K) or None, found {type(progress).__name__}")
    if baro is None:
        if h_baro_m is not None:
            raise CovanaValueError("h_baro_m: given without a baro loop; pass baro=BaroLoop(...) or drop h_baro_m")
        hb = None
    else:
        if h_baro_m is None:
            raise CovanaValueError("h_baro_m: required when baro is given (baro altitude at the K+1 samples, m)")
        hb = _float_array(h_baro_m, "h_baro_m", copy=False)
        if not ((hb.ndim == 1 and hb.shape[0] == n_steps + 1) or hb.shape == (n_steps + 1, n)):
            raise CovanaValueError(
                f"h_baro_m: expected shape ({n_steps + 1},) or ({n_steps + 1}, {n}) (K+1 samples, N), found {hb.shape}"
            )

    args = (initial, dth, dvb, hb, n_steps, stride, dt, earth, baro, bool(coning), bool(sculling), progress)
    if _COMPILED and type(earth) is Ellipsoid:
        lat_o, lon_o, h_o, v_o, q_o, ac_o = _integrate_compiled(*args)
    else:
        lat_o, lon_o, h_o, v_o, q_o, ac_o = _integrate_python(*args)
    n_out = n_steps // stride + 1
    time_s = t0 + dt * (stride * np.arange(n_out))  # sample index times dt, for any stride
    return NavHistory(time_s=time_s, lat_rad=lat_o, lon_rad=lon_o, h_m=h_o, v_n=v_o, q_nb=q_o, a_c=ac_o)
