"""Smooth stretches of a path: one ODE each, integrated by DOP853 with dense output.

A piece holds the dense solution on its local time ``tau`` in ``[0, T]`` and
returns position, ``v_n``, its exact derivative ``a_n``, the Euler angles and
their exact rates (see "How the path is made" in :mod:`covana.nav.trajectory`).
Every integration stops at the first time the path leaves the limits of
:mod:`covana.nav.limits` or comes within 0.1 deg of a pole, and says where.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from covana.errors import CovanaValueError
from covana.nav.earth import WGS84, Ellipsoid
from covana.nav.frames import euler_to_dcm, matvec
from covana.nav.limits import H_MAX_M, H_MIN_M, SPEED_MAX_MPS
from covana.nav.trajectory.shapes import _cols, _const
from covana.units import DEG

#: Relative tolerance of every ODE piece (DOP853).
RTOL = 1e-12
#: Absolute tolerances: latitude/longitude (rad; 1e-15 rad = 6 nm), height (m),
#: speed (m/s), angles (rad).
_ATOL_KIN = np.array([1e-15, 1e-15, 1e-9, 1e-11, 1e-15, 1e-15])
_ATOL_THRUST = np.array([1e-15, 1e-15, 1e-9, 1e-11, 1e-11, 1e-11, 1e-15])
_ATOL_POS = np.array([1e-15, 1e-15, 1e-9])


@dataclass(frozen=True)
class _State:
    """The vehicle at a piece boundary (SI).

    ``mode`` is "path" (attitude follows the velocity: roll = bank,
    pitch = gamma, yaw = chi, with V, gamma, chi meaningful even at rest) or
    "free" (after a boost or in a CSV: attitude independent of velocity).
    """

    t: float
    mode: str
    lat: float
    lon: float
    h: float
    v_n: np.ndarray
    a_n: np.ndarray
    roll: float
    pitch: float
    yaw: float
    V: float
    gamma: float
    chi: float


def _specific_force_b(st: _State, earth: Ellipsoid):
    """f_b = C_bn (a_n - g_n + (2 omega_ie_n + omega_en_n) x v_n), eq. 9 solved for f."""
    w = 2.0 * earth.omega_ie_n(st.lat) + earth.omega_en_n(st.lat, st.h, st.v_n)
    f_n = st.a_n - earth.gravity_n(st.lat, st.h) + np.cross(w, st.v_n)
    C = euler_to_dcm(np.array([st.roll, st.pitch, st.yaw]))
    return C.T @ f_n


@dataclass
class _Out:
    """Raw outputs of a piece on an array of local times."""

    lat: np.ndarray
    lon: np.ndarray
    h: np.ndarray
    v_n: np.ndarray
    a_n: np.ndarray
    euler: np.ndarray
    euler_dot: np.ndarray


class _Piece:
    """One smooth stretch of the path, local time tau in [0, T]."""

    label = ""
    t0 = 0.0
    T = 0.0

    def eval(self, tau) -> _Out:  # pragma: no cover - interface
        raise NotImplementedError

    def state_at(self, tau: float) -> _State:  # pragma: no cover - interface
        raise NotImplementedError


#: Paths must stay this far from the poles, where eq. 15's longitude rate is singular.
POLE_LIMIT_RAD = 89.9 * DEG


def _pole(tau, y, *args):
    return POLE_LIMIT_RAD - abs(y[0])


def _below_top(tau, y, *args):
    return H_MAX_M - y[2]


def _above_bottom(tau, y, *args):
    return y[2] - H_MIN_M


for _event in (_pole, _below_top, _above_bottom):
    _event.terminal = True


class _IntegrationError(CovanaValueError):
    """Raised by an ODE piece; the segment compiler prefixes the segment."""


def _integrate(rhs, T, y0, atol, t0=0.0, speed=None):
    """One ODE piece on [0, T] by DOP853 with dense output.

    Every state has latitude, longitude and height first.  The integration
    stops at the pole limit, at the ends of the height range and, when
    ``speed`` (a function of the state) is given, at the orbital speed of
    :mod:`covana.nav.limits`; the error says which and when (path time).
    Terminal events do not change the steps, so a path inside the limits
    is integrated exactly as without them.
    """
    events = [_pole, _below_top, _above_bottom]
    if speed is not None:
        def _orbital(tau, y, *args):
            return SPEED_MAX_MPS - speed(y)
        _orbital.terminal = True
        events.append(_orbital)
    sol = solve_ivp(rhs, (0.0, T), np.asarray(y0, dtype=float), method="DOP853", rtol=RTOL,
                    atol=atol, dense_output=True, events=events)
    if sol.status == 1:
        hit = min((te[0], i) for i, te in enumerate(sol.t_events) if te.size)[1]
        t = t0 + sol.t[-1]
        if hit == 0:
            raise _IntegrationError(
                f"the path reaches latitude {np.sign(sol.y[0, -1]) * POLE_LIMIT_RAD / DEG:g} deg at "
                f"t = {t:.6g} s; paths must stay off the poles (eq. 15 is singular there)"
            )
        if hit in (1, 2):
            raise _IntegrationError(
                f"the path's height reaches {H_MAX_M if hit == 1 else H_MIN_M:g} m at t = {t:.6g} s; expected heights "
                f"within [{H_MIN_M:g}, {H_MAX_M:g}] m (the validity range of the normal gravity formula, "
                f"covana.nav.limits)"
            )
        raise _IntegrationError(
            f"the path's speed reaches {SPEED_MAX_MPS:.6g} m/s at t = {t:.6g} s; expected speeds below the orbital "
            f"speed sqrt(GM/a) = {SPEED_MAX_MPS:.6g} m/s (covana.nav.limits)"
        )
    if not sol.success:
        raise _IntegrationError(f"the path integration failed ({sol.message})")
    return sol


class _KinPiece(_Piece):
    """Path flight: state (L, lambda, h, V, gamma, chi), commanded V-dot, gamma-dot, bank, track rate.

    The track rate is the coordinated-turn rate of the bank plus a commanded
    ``chidot`` (a road vehicle's unbanked turn: bank 0, the track rate
    commanded directly).
    """

    def __init__(self, st: _State, T, *, vdot=None, gdot=None, bank=None, bankdot=None, chidot=None,
                 earth=WGS84, label=""):
        self.t0, self.T, self.label, self.earth = st.t, float(T), label, earth
        self.vdot = vdot or _const(0.0)
        self.gdot = gdot or _const(0.0)
        self.bank = bank or _const(st.roll)
        self.bankdot = bankdot or _const(0.0)
        self.chidot = chidot
        y0 = [st.lat, st.lon, st.h, st.V, st.gamma, st.chi]
        self.sol = _integrate(self.rhs, self.T, y0, _ATOL_KIN, st.t, speed=lambda y: abs(y[3]))
        self.y_end = self.sol.y[:, -1]

    def rhs(self, tau, y):
        """(L, lambda, h, V, gamma, chi)-dot: eq. 15, the coordinated-turn law and the commanded track rate."""
        L, h, V, g, chi = y[0], y[2], y[3], y[4], y[5]
        earth = self.earth
        cg, sg = np.cos(g), np.sin(g)
        v_n = _cols(V * cg * np.cos(chi), V * cg * np.sin(chi), -V * sg)
        Ld, lamd, hd = earth.position_rates(L, h, v_n)
        vd = self.vdot(tau)
        gd = self.gdot(tau)
        phi = self.bank(tau)
        moving = V > 0.0
        Vs = np.where(moving, V, 1.0)
        chid = np.where(moving, np.tan(phi) * (earth.gravity(L, h) * cg + Vs * gd) / (Vs * cg), 0.0)
        if self.chidot is not None:
            chid = chid + self.chidot(tau)
        return np.stack(np.broadcast_arrays(Ld, lamd, hd, vd, gd, chid))

    def _raw(self, tau):
        tau = np.asarray(tau, dtype=float)
        y = self.sol.sol(tau)
        return tau, y, self.rhs(tau, y)

    def eval(self, tau):
        tau, y, d = self._raw(tau)
        V, g, chi = y[3], y[4], y[5]
        Vd, gd, chid = d[3], d[4], d[5]
        cg, sg, cc, sc = np.cos(g), np.sin(g), np.cos(chi), np.sin(chi)
        u = _cols(cg * cc, cg * sc, -sg)
        e_g = _cols(-sg * cc, -sg * sc, -cg)  # du/dgamma
        e_c = _cols(-sc, cc, np.zeros_like(cc))  # horizontal, to the right of the track
        v_n = V[:, None] * u
        a_n = Vd[:, None] * u + (V * gd)[:, None] * e_g + (V * cg * chid)[:, None] * e_c
        euler = _cols(self.bank(tau), g, chi)
        euler_dot = _cols(self.bankdot(tau), gd, chid)
        return _Out(y[0], y[1], y[2], v_n, a_n, euler, euler_dot)

    def state_at(self, tau):
        out = self.eval(np.array([float(tau)]))
        y = self.y_end if tau == self.T else self.sol.sol(float(tau))
        V, v_n = float(y[3]), out.v_n[0]
        if abs(V) < 1e-9:  # a deceleration to rest ends at rest
            V, v_n = 0.0, np.zeros(3)
        return _State(self.t0 + float(tau), "path", float(y[0]), float(y[1]), float(y[2]), v_n, out.a_n[0],
                      float(out.euler[0, 0]), float(y[4]), float(y[5]), V, float(y[4]), float(y[5]))


class _StaticPiece(_Piece):
    """At rest: nothing moves (a 41 h stationary hold costs nothing)."""

    def __init__(self, st: _State, T, label=""):
        self.t0, self.T, self.label, self.st = st.t, float(T), label, st

    def eval(self, tau):
        n = np.size(tau)
        st = self.st
        z = np.zeros((n, 3))
        return _Out(np.full(n, st.lat), np.full(n, st.lon), np.full(n, st.h), z, z.copy(),
                    np.tile([st.roll, st.pitch, st.yaw], (n, 1)), z.copy())

    def state_at(self, tau):
        return dataclasses.replace(self.st, t=self.t0 + float(tau), v_n=np.zeros(3), a_n=np.zeros(3))


class _CoastPiece(_Piece):
    """Constant NED velocity and attitude (the hold after a boost or a CSV)."""

    def __init__(self, st: _State, T, earth=WGS84, label=""):
        self.t0, self.T, self.label, self.st, self.earth = st.t, float(T), label, st, earth
        self.v = np.array(st.v_n, dtype=float)
        self.sol = _integrate(self.rhs, self.T, [st.lat, st.lon, st.h], _ATOL_POS, st.t)

    def rhs(self, tau, y):
        return np.stack(np.broadcast_arrays(*self.earth.position_rates(y[0], y[2], self.v)))

    def eval(self, tau):
        y = self.sol.sol(np.asarray(tau, dtype=float))
        n = y.shape[1]
        z = np.zeros((n, 3))
        st = self.st
        return _Out(y[0], y[1], y[2], np.tile(self.v, (n, 1)), z, np.tile([st.roll, st.pitch, st.yaw], (n, 1)),
                    z.copy())

    def state_at(self, tau):
        y = self.sol.sol(float(tau))
        return dataclasses.replace(self.st, t=self.t0 + float(tau), lat=float(y[0]), lon=float(y[1]),
                                   h=float(y[2]), a_n=np.zeros(3))


def _free_state(t, lat, lon, h, v_n, a_n, euler):
    v_n = np.asarray(v_n, dtype=float)
    V = float(np.linalg.norm(v_n))
    if V > 0:
        gamma = float(np.arctan2(-v_n[2], np.hypot(v_n[0], v_n[1])))
        chi = float(np.arctan2(v_n[1], v_n[0]))
    else:
        gamma, chi = float(euler[1]), float(euler[2])
    return _State(float(t), "free", float(lat), float(lon), float(h), v_n, np.asarray(a_n, dtype=float),
                  float(euler[0]), float(euler[1]), float(euler[2]), V, gamma, chi)


class _ThrustPiece(_Piece):
    """Boost: state (L, lambda, h, vN, vE, vD, pitch), eq. 9 with f_b(tau), pitch rate(tau)."""

    def __init__(self, st: _State, T, *, f_b, pitch_rate, earth=WGS84, label=""):
        self.t0, self.T, self.label, self.earth = st.t, float(T), label, earth
        self.f_b, self.pitch_rate = f_b, pitch_rate
        self.roll, self.yaw = st.roll, st.yaw
        y0 = [st.lat, st.lon, st.h, *st.v_n, st.pitch]
        self.sol = _integrate(self.rhs, self.T, y0, _ATOL_THRUST, st.t,
                              speed=lambda y: np.sqrt(y[3] ** 2 + y[4] ** 2 + y[5] ** 2))

    def _euler(self, pitch):
        return _cols(self.roll, pitch, self.yaw)

    def rhs(self, tau, y):
        """Eq. 15 for position, eq. 9 for velocity, the pitch program for pitch."""
        L, h, pitch = y[0], y[2], y[6]
        v_n = np.moveaxis(y[3:6], 0, -1)
        f_n = matvec(euler_to_dcm(self._euler(pitch)), self.f_b(tau))
        vdot = self.earth.velocity_rate_n(L, h, v_n, f_n)
        Ld, lamd, hd = self.earth.position_rates(L, h, v_n)
        thd = self.pitch_rate(tau)
        return np.concatenate([np.stack(np.broadcast_arrays(Ld, lamd, hd)), np.moveaxis(vdot, -1, 0),
                               np.asarray(thd, dtype=float)[None]])

    def eval(self, tau):
        tau = np.asarray(tau, dtype=float)
        y = self.sol.sol(tau)
        d = self.rhs(tau, y)
        euler = self._euler(y[6])
        euler_dot = _cols(0.0, d[6], 0.0)
        return _Out(y[0], y[1], y[2], y[3:6].T.copy(), d[3:6].T.copy(), euler, euler_dot)

    def state_at(self, tau):
        out = self.eval(np.array([float(tau)]))
        return _free_state(self.t0 + float(tau), out.lat[0], out.lon[0], out.h[0], out.v_n[0], out.a_n[0],
                           out.euler[0])
