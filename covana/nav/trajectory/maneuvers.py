"""Segment compilers: each user segment, from the state it starts in, to smooth pieces and an end state.

One function per kind (``_c_hold``, ``_c_turn``, ...), found through
:data:`_COMPILERS`; :func:`_start_state` turns the :class:`~covana.nav.trajectory.segments.Start`
into the first state.  The laws they fly are in :mod:`covana.nav.trajectory`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.optimize import brentq

from covana.errors import CovanaValueError
from covana.nav.earth import Ellipsoid
from covana.nav.limits import check_height_m, check_latitude_deg, check_speed_mps
from covana.nav.trajectory.pieces import (_CoastPiece, _KinPiece, _Piece, _State, _StaticPiece, _ThrustPiece,
                                          _specific_force_b)
from covana.nav.trajectory.segments import (Accelerate, Boost, Climb, Hold, LevelOff, PitchOver, RoadTurn, Roll, Start,
                                            Stop, Turn, _nonnegative, _positive)
from covana.nav.trajectory.shapes import _blend_rate, _blend_value, _cols, _const, _wrap, smootherstep
from covana.units import DEG, G0_MPS2

#: Largest heading change of one turn segment (deg): ten full turns.  The path is
#: integrated piece by piece, so a turn's cost grows with the turns it makes (1e9 deg at
#: 50 m/s ran for minutes); longer patterns are several segments.
MAX_TURN_DEG = 3600.0


class _Builder:
    def __init__(self, earth):
        self.earth = earth
        self.pieces: list[_Piece] = []
        self.phases: list[tuple[str, float, float]] = []
        self.info: dict = {}

    def add(self, piece: _Piece):
        if piece.T > 0:
            self.pieces.append(piece)
            self.phases.append((piece.label, piece.t0, piece.t0 + piece.T))
            return piece.state_at(piece.T)
        return None


def _path_state(st: _State, where, kind):
    """The state as a path ("path" mode) or an error if the attitude is off the velocity."""
    if st.mode == "path":
        return st
    if st.V > 0:
        dpitch = abs(st.pitch - st.gamma)
        dyaw = abs(_wrap(st.yaw - st.chi))
        if dpitch < 1e-9 and dyaw < 1e-9:
            return dataclasses.replace(st, mode="path", gamma=st.pitch, chi=st.yaw)
        raise CovanaValueError(
            f"{where} ({kind}): path segments need the body x axis along the velocity; here the pitch is "
            f"{st.pitch / DEG:.3f} deg and the flight-path angle {st.gamma / DEG:.3f} deg, the yaw "
            f"{st.yaw / DEG:.3f} deg and the track {st.chi / DEG:.3f} deg (after a boost use hold or boost)"
        )
    return dataclasses.replace(st, mode="path", gamma=st.pitch, chi=st.yaw)


def _need_speed(st, where, kind, what):
    if not st.V > 0:
        raise CovanaValueError(f"{where} ({kind}): {what} needs speed; the vehicle is at rest (speed 0 m/s)")


def _hold_piece(b: _Builder, st: _State, T, label):
    if st.V == 0.0:
        return _StaticPiece(st, T, label=label)
    if st.mode == "path":
        return _KinPiece(st, T, earth=b.earth, label=label)
    return _CoastPiece(st, T, earth=b.earth, label=label)


def _c_hold(b, seg: Hold, st, where):
    if (seg.duration_s is None) == (seg.until_s is None):
        raise CovanaValueError(f"{where}: give exactly one of duration_s and until_s")
    if seg.duration_s is not None:
        _positive(seg.duration_s, f"{where}.duration_s")
        T = seg.duration_s
    else:
        T = seg.until_s - st.t
        if not T > 0:
            raise CovanaValueError(
                f"{where}.until_s: expected an end after the segment's start at {st.t:.6g} s, found {seg.until_s:g}"
            )
    return b.add(_hold_piece(b, st, T, "hold"))


def _c_accelerate(b, seg: Accelerate, st, where):
    st = _path_state(st, where, "accelerate")
    if (seg.accel_g is None) == (seg.accel_mps2 is None):
        raise CovanaValueError(f"{where}: give exactly one of accel_g and accel_mps2")
    a = seg.accel_g * G0_MPS2 if seg.accel_g is not None else seg.accel_mps2
    name = "accel_g" if seg.accel_g is not None else "accel_mps2"
    T, r = seg.duration_s, seg.ramp_s
    _positive(T, f"{where}.duration_s")
    _positive(r, f"{where}.ramp_s")
    if r > T:
        raise CovanaValueError(f"{where}.ramp_s: expected a ramp no longer than duration_s ({T:g} s), found {r:g}")
    if st.V + a * T < -1e-9:
        raise CovanaValueError(
            f"{where}.{name}: the speed would fall below zero ({st.V:.6g} m/s + {a:.6g} m/s^2 x {T:g} s)"
        )
    if st.V == 0.0 and st.roll != 0.0:
        raise CovanaValueError(
            f"{where} (accelerate): cannot leave rest banked at {st.roll / DEG:g} deg; roll level first"
        )
    return _along_track(b, st, a, T, r, "accelerate")


def _along_track(b, st, a, T, r, label):
    """Along-track acceleration a for an equivalent T, ramped in and out over r (lasts T + r)."""
    st = b.add(_KinPiece(st, r, vdot=_blend_value(0.0, a, r), earth=b.earth, label=f"{label}.ramp_up"))
    if T > r:
        st = b.add(_KinPiece(st, T - r, vdot=_const(a), earth=b.earth, label=label))
    return b.add(_KinPiece(st, r, vdot=_blend_value(a, 0.0, r), earth=b.earth, label=f"{label}.ramp_down"))


def _gamma_transition(b, st, target, T, where, kind, label):
    dg = target - st.gamma
    if dg != 0.0:
        _need_speed(st, where, kind, "a pull-up or push-over")
    return b.add(_KinPiece(st, T, gdot=_blend_rate(st.gamma, target, T), earth=b.earth, label=label))


def _c_climb(b, seg: Climb, st, where):
    st = _path_state(st, where, "climb")
    _positive(seg.duration_s, f"{where}.duration_s")
    _positive(seg.pullup_s, f"{where}.pullup_s")
    if not -90.0 <= seg.flight_path_deg <= 90.0:
        raise CovanaValueError(
            f"{where}.flight_path_deg: expected a flight-path angle in [-90, 90] deg, found {seg.flight_path_deg:g}"
        )
    st = _gamma_transition(b, st, seg.flight_path_deg * DEG, seg.pullup_s, where, "climb", "climb.pull_up")
    return b.add(_KinPiece(st, seg.duration_s, earth=b.earth, label="climb"))


def _c_level_off(b, seg: LevelOff, st, where):
    st = _path_state(st, where, "level_off")
    _positive(seg.duration_s, f"{where}.duration_s")
    return _gamma_transition(b, st, 0.0, seg.duration_s, where, "level_off", "level_off")


def _c_roll(b, seg: Roll, st, where):
    st = _path_state(st, where, "roll")
    _positive(seg.duration_s, f"{where}.duration_s")
    limit = 90.0 if st.V > 0 else 180.0
    if not abs(seg.bank_deg) < limit or (st.V == 0 and seg.bank_deg == -180.0):
        raise CovanaValueError(
            f"{where}.bank_deg: expected a bank angle within +-{limit:g} deg "
            f"({'in flight' if st.V > 0 else 'at rest'}), found {seg.bank_deg:g}"
        )
    phi1 = seg.bank_deg * DEG
    if st.V > 0 and phi1 != 0.0 and not abs(st.gamma) < 89.0 * DEG:
        raise CovanaValueError(f"{where} (roll): a banked (turning) path needs |flight-path angle| < 89 deg")
    T = seg.duration_s
    return b.add(_KinPiece(st, T, bank=_blend_value(st.roll, phi1, T), bankdot=_blend_rate(st.roll, phi1, T),
                           earth=b.earth, label="roll"))


def _c_pitch_over(b, seg: PitchOver, st, where):
    st = _path_state(st, where, "pitch_over")
    _positive(seg.duration_s, f"{where}.duration_s")
    _positive(seg.onset_s, f"{where}.onset_s")
    T, o, r = seg.duration_s, seg.onset_s, seg.rate_deg_s * DEG
    if o > T:
        raise CovanaValueError(f"{where}.onset_s: expected an onset no longer than duration_s ({T:g} s), found {o:g}")
    if r != 0.0:
        _need_speed(st, where, "pitch_over", "a pitch-over")
    g_end = st.gamma + r * T
    if not abs(g_end) <= 90.0 * DEG + 1e-12:
        raise CovanaValueError(
            f"{where}.rate_deg_s: the flight-path angle would reach {g_end / DEG:.4g} deg; path segments keep it "
            f"within [-90, 90] deg (a boost flies any attitude)"
        )
    if st.roll != 0.0 and not abs(g_end) < 89.0 * DEG:
        raise CovanaValueError(f"{where} (pitch_over): a banked (turning) path needs |flight-path angle| < 89 deg")
    st = b.add(_KinPiece(st, o, gdot=_blend_value(0.0, r, o), earth=b.earth, label="pitch_over.onset"))
    if T > o:
        st = b.add(_KinPiece(st, T - o, gdot=_const(r), earth=b.earth, label="pitch_over"))
    return b.add(_KinPiece(st, o, gdot=_blend_value(r, 0.0, o), earth=b.earth, label="pitch_over.end"))


def _heading_change(deg, where):
    """A turn's heading change (rad): nonzero, at most MAX_TURN_DEG."""
    if deg == 0.0:
        raise CovanaValueError(f"{where}.heading_change_deg: expected a nonzero heading change, found 0")
    if not abs(deg) <= MAX_TURN_DEG:
        raise CovanaValueError(
            f"{where}.heading_change_deg: expected at most {MAX_TURN_DEG:g} deg (ten full turns) in one turn "
            f"segment, found {deg:g} deg; give a longer pattern as several segments")
    return deg * DEG


def _c_turn(b, seg: Turn, st, where):
    st = _path_state(st, where, "turn")
    earth = b.earth
    _positive(seg.roll_s, f"{where}.roll_s")
    dchi = _heading_change(seg.heading_change_deg, where)
    if not 0.0 < abs(seg.bank_deg) < 90.0:
        raise CovanaValueError(f"{where}.bank_deg: expected a bank angle with 0 < |bank| < 90 deg, found {seg.bank_deg:g}")
    if seg.bank_deg < 0 < dchi:
        raise CovanaValueError(
            f"{where}.bank_deg: a negative (left) bank, {seg.bank_deg:g} deg, disagrees with the heading change "
            f"of +{seg.heading_change_deg:g} deg (right); give the bank as a magnitude"
        )
    _need_speed(st, where, "turn", "a turn")
    if st.roll != 0.0:
        raise CovanaValueError(f"{where} (turn): a turn starts wings-level; the bank is {st.roll / DEG:g} deg (use roll)")
    if not abs(st.gamma) < 89.0 * DEG:
        raise CovanaValueError(f"{where} (turn): a turn needs |flight-path angle| < 89 deg, found {st.gamma / DEG:g}")
    if seg.duration_s is not None:
        _positive(seg.duration_s, f"{where}.duration_s")
    sign = 1.0 if dchi > 0 else -1.0
    Tr = seg.roll_s
    target = st.chi + dchi

    def roll_in(phi):
        p = _KinPiece(st, Tr, bank=_blend_value(0.0, phi, Tr), bankdot=_blend_rate(0.0, phi, Tr), earth=earth,
                      label="turn.roll_in")
        return p, p.state_at(Tr)

    def rest(s1, phi, Th):
        ps = []
        s2 = s1
        if Th > 0:
            ps.append(_KinPiece(s1, Th, earth=earth, label="turn.hold"))
            s2 = ps[-1].state_at(Th)
        ps.append(_KinPiece(s2, Tr, bank=_blend_value(phi, 0.0, Tr), bankdot=_blend_rate(phi, 0.0, Tr), earth=earth,
                            label="turn.roll_out"))
        return ps, ps[-1].state_at(Tr)

    phi = sign * abs(seg.bank_deg) * DEG
    p_in, s1 = roll_in(phi)
    d_in = s1.chi - st.chi
    omega = earth.gravity(s1.lat, s1.h) * math.tan(phi) / s1.V  # track rate in the hold (eq. of the turn law)
    Th = (dchi - 2.0 * d_in) / omega
    if Th < 0.0:
        # roll-in and roll-out alone overshoot: reduce the bank, no hold
        def miss(mag):
            _, si = roll_in(sign * mag)
            return rest(si, sign * mag, 0.0)[1].chi - target
        mag = brentq(lambda m: miss(m), 1e-9, abs(phi), xtol=1e-15, rtol=1e-15, maxiter=200)
        phi = sign * mag
        p_in, s1 = roll_in(phi)
        Th = 0.0
        ps, s3 = rest(s1, phi, 0.0)
    else:
        for _ in range(12):
            ps, s3 = rest(s1, phi, Th)
            err = s3.chi - target
            if abs(err) < 1e-12:  # 2e-7 arcsec
                break
            Th = max(Th - err / omega, 0.0)
    b.info.setdefault("turns", []).append(
        {"segment": where, "bank_deg": float(phi / DEG), "hold_s": float(Th),
         "heading_change_deg": float((s3.chi - st.chi) / DEG)})
    need = 2.0 * Tr + Th
    if seg.duration_s is not None and need > seg.duration_s + 1e-9:
        raise CovanaValueError(
            f"{where}.duration_s: a {seg.heading_change_deg:g} deg turn at {abs(phi) / DEG:g} deg bank from "
            f"{st.V:.4g} m/s needs {need:.4g} s, found {seg.duration_s:g}"
        )
    b.add(p_in)
    for p in ps:
        end = b.add(p)
    if seg.duration_s is not None and seg.duration_s - need > 1e-9:
        end = b.add(_KinPiece(end, seg.duration_s - need, earth=earth, label="turn.level"))
    return end


def _c_boost(b, seg: Boost, st, where):
    earth = b.earth
    F, m0, mp, tb = seg.thrust_N, seg.mass_kg, seg.propellant_kg, seg.burn_time_s
    _positive(F, f"{where}.thrust_N", "a positive thrust")
    _positive(m0, f"{where}.mass_kg", "a positive mass")
    _positive(mp, f"{where}.propellant_kg", "a positive propellant mass")
    if not mp < m0:
        raise CovanaValueError(f"{where}.propellant_kg: expected less than mass_kg ({m0:g} kg), found {mp:g}")
    _positive(tb, f"{where}.burn_time_s")
    T = tb if seg.duration_s is None else seg.duration_s
    _positive(T, f"{where}.duration_s")
    if T > tb * (1 + 1e-12):
        raise CovanaValueError(
            f"{where}.duration_s: a boost cannot outlast the burn (burn_time_s = {tb:g}), found {T:g}; "
            f"add a hold to coast"
        )
    ign, on, tpo, rate = seg.ignition_s, seg.pitch_onset_s, seg.pitch_over_at_s, seg.pitch_rate_deg_s * DEG
    _nonnegative(ign, f"{where}.ignition_s")
    _positive(on, f"{where}.pitch_onset_s")
    if rate != 0.0 and tpo - on / 2 < 0.0:
        raise CovanaValueError(
            f"{where}.pitch_over_at_s: the pitch onset ({on:g} s) centred on {tpo:g} s would start before the boost"
        )
    f_prev = _specific_force_b(st, earth)
    mdot = mp / tb

    def f_b_at(t):
        t = np.asarray(t, dtype=float)
        thrust = F / (m0 - mdot * t)
        w = smootherstep(t / ign) if ign > 0 else np.ones_like(t)
        return (1.0 - w)[..., None] * f_prev + w[..., None] * _cols(thrust, 0.0, 0.0)

    def rate_at(t):
        t = np.asarray(t, dtype=float)
        if rate == 0.0:
            return np.zeros_like(t)
        return rate * smootherstep((t - (tpo - on / 2)) / on)

    knots = {0.0, T}
    knots |= {x for x in (ign, tpo - on / 2, tpo + on / 2) if 0.0 < x < T}
    if rate == 0.0:
        knots -= {tpo - on / 2, tpo + on / 2}
    knots = sorted(knots)
    st = dataclasses.replace(st, mode="free")
    for k0, k1 in zip(knots[:-1], knots[1:]):
        if k1 - k0 < 1e-12:
            continue
        label = "boost.ignition" if k1 <= ign else ("boost.pitch_onset" if tpo - on / 2 <= k0 < tpo + on / 2 and rate
                                                    else "boost")
        p = _ThrustPiece(st, k1 - k0, f_b=(lambda tau, k0=k0: f_b_at(k0 + tau)),
                         pitch_rate=(lambda tau, k0=k0: rate_at(k0 + tau)), earth=earth, label=label)
        st = b.add(p)
    end = st
    b.info.setdefault("boosts", []).append({
        "segment": where, "burnout_speed_mps": end.V, "burnout_pitch_deg": end.pitch / DEG,
        "burnout_flight_path_deg": end.gamma / DEG, "burnout_h_m": end.h,
        "burnout_axial_g": F / (m0 - mdot * T) / G0_MPS2,
    })
    return end


def _road_level(st, where, kind):
    if st.roll != 0.0:
        raise CovanaValueError(
            f"{where} ({kind}): expected an unbanked road vehicle, found a bank of {st.roll / DEG:g} deg "
            f"(roll level first)")
    if not abs(st.gamma) < 89.0 * DEG:
        raise CovanaValueError(
            f"{where} ({kind}): expected |flight-path angle| < 89 deg, found {st.gamma / DEG:g} deg")


def _c_road_turn(b, seg: RoadTurn, st, where):
    """Unbanked turn: the track rate commanded (smootherstep ramps), roll 0, the hold solved for the heading."""
    st = _path_state(st, where, "road_turn")
    dchi = _heading_change(seg.heading_change_deg, where)
    if (seg.radius_m is None) == (seg.rate_deg_s is None):
        raise CovanaValueError(f"{where}: expected exactly one of radius_m and rate_deg_s, found "
                               f"{'neither' if seg.radius_m is None else 'both'}")
    name, x = ("radius_m", seg.radius_m) if seg.radius_m is not None else ("rate_deg_s", seg.rate_deg_s)
    if not x > 0:
        raise CovanaValueError(
            f"{where}.{name}: expected a positive {'radius' if name == 'radius_m' else 'rate'} (a magnitude; the "
            f"side is the sign of heading_change_deg), found {x:g}")
    _positive(seg.ramp_s, f"{where}.ramp_s")
    if not st.V > 0:
        raise CovanaValueError(f"{where} (road_turn): expected a moving vehicle (a road turn keeps the speed), found "
                               f"it at rest (speed 0 m/s); accelerate first")
    _road_level(st, where, "road_turn")
    sign = 1.0 if dchi > 0 else -1.0
    v_h = st.V * math.cos(st.gamma)  # the horizontal speed: the radius is on the ground
    omega = v_h / seg.radius_m if name == "radius_m" else seg.rate_deg_s * DEG
    r = seg.ramp_s
    Th = abs(dchi) / omega - r  # the ramps keep the area: the heading changes by omega (Th + r)
    reduced = Th < 0.0
    if reduced:  # the ramps alone would overshoot: a lower rate, no hold
        omega, Th = abs(dchi) / r, 0.0
    target = st.chi + dchi

    def pieces(w, hold):
        ps = [_KinPiece(st, r, chidot=_blend_value(0.0, sign * w, r), earth=b.earth, label="road_turn.ramp_in")]
        s = ps[-1].state_at(r)
        if hold > 0.0:
            ps.append(_KinPiece(s, hold, chidot=_const(sign * w), earth=b.earth, label="road_turn.hold"))
            s = ps[-1].state_at(hold)
        ps.append(_KinPiece(s, r, chidot=_blend_value(sign * w, 0.0, r), earth=b.earth, label="road_turn.ramp_out"))
        return ps, ps[-1].state_at(r)

    for _ in range(12):
        ps, end = pieces(omega, Th)
        err = end.chi - target
        if abs(err) < 1e-13:  # 2e-8 arcsec; DOP853 integrates the quintic rate exactly, so rounding only
            break
        if Th > 0.0:
            Th = max(Th - sign * err / omega, 0.0)
        else:
            omega -= sign * err / r
    b.info.setdefault("road_turns", []).append(
        {"segment": where, "rate_deg_s": float(omega / DEG), "radius_m": float(v_h / omega), "hold_s": float(Th),
         "lateral_mps2": float(v_h * omega), "heading_change_deg": float((end.chi - st.chi) / DEG),
         "rate_reduced": bool(reduced)})
    for p in ps:
        end = b.add(p)
    return end


def _c_stop(b, seg: Stop, st, where):
    """Brake to rest (the braking time solved from the speed), then stand for hold_s."""
    st = _path_state(st, where, "stop")
    if (seg.decel_g is None) == (seg.decel_mps2 is None):
        raise CovanaValueError(f"{where}: expected exactly one of decel_mps2 and decel_g, found "
                               f"{'neither' if seg.decel_g is None else 'both'}")
    name, x = ("decel_mps2", seg.decel_mps2) if seg.decel_mps2 is not None else ("decel_g", seg.decel_g)
    if not x > 0:
        raise CovanaValueError(f"{where}.{name}: expected a positive deceleration (a magnitude), found {x:g}")
    a = x if name == "decel_mps2" else x * G0_MPS2
    _positive(seg.ramp_s, f"{where}.ramp_s")
    _nonnegative(seg.hold_s, f"{where}.hold_s")
    if not st.V > 0:
        raise CovanaValueError(f"{where} (stop): expected a moving vehicle, found it at rest (speed 0 m/s); "
                               f"use hold to stand")
    _road_level(st, where, "stop")
    T = st.V / a
    r = min(seg.ramp_s, T)
    v0 = st.V
    st = _along_track(b, st, -a, T, r, "stop")
    if st.V != 0.0:  # pragma: no cover - the speed integral is exact to rounding (state_at snaps below 1e-9 m/s)
        raise CovanaValueError(f"{where} (stop): the braking ended at {st.V:.3g} m/s, not at rest")
    rest = st.t
    if seg.hold_s > 0:
        st = b.add(_StaticPiece(st, seg.hold_s, label="stop.hold"))
    b.info.setdefault("stops", []).append(
        {"segment": where, "from_mps": float(v0), "decel_mps2": float(a), "brake_s": float(T + r),
         "rest_s": (float(rest), float(st.t))})
    return st


_COMPILERS = {Hold: _c_hold, Accelerate: _c_accelerate, Climb: _c_climb, LevelOff: _c_level_off,
              Turn: _c_turn, Roll: _c_roll, PitchOver: _c_pitch_over, Boost: _c_boost, RoadTurn: _c_road_turn,
              Stop: _c_stop}


def _start_state(start: Start, earth: Ellipsoid) -> _State:
    check_latitude_deg(start.lat_deg, "start.lat_deg")
    if not -360.0 <= start.lon_deg <= 360.0:
        raise CovanaValueError(f"start.lon_deg: expected a longitude within [-360, 360] deg, found {start.lon_deg:g}")
    check_height_m(start.h_m, "start.h_m")
    check_speed_mps(start.speed_mps, "start.speed_mps")
    if not -90.0 <= start.pitch_deg <= 90.0:
        raise CovanaValueError(f"start.pitch_deg: expected a pitch in [-90, 90] deg, found {start.pitch_deg:g}")
    if start.speed_mps > 0 and not abs(start.roll_deg) < 90.0:
        raise CovanaValueError(f"start.roll_deg: expected a bank within +-90 deg in flight, found {start.roll_deg:g}")
    L, lam, h = start.lat_deg * DEG, start.lon_deg * DEG, start.h_m
    V, g, chi, phi = start.speed_mps, start.pitch_deg * DEG, start.heading_deg * DEG, start.roll_deg * DEG
    cg, sg = math.cos(g), math.sin(g)
    v_n = V * np.array([cg * math.cos(chi), cg * math.sin(chi), -sg])
    a_n = np.zeros(3)
    if V > 0 and phi != 0.0:  # a banked start is already turning
        chid = earth.gravity(L, h) * math.tan(phi) / V
        a_n = V * cg * chid * np.array([-math.sin(chi), math.cos(chi), 0.0])
    return _State(0.0, "path", L, lam, h, v_n, a_n, phi, g, chi, V, g, chi)
