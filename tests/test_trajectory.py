"""Reference trajectories (covana.nav.trajectory) against independent truths.

Tolerances are physical, each with its reason.  The truths are closed forms
(speed gain a T, the climb's height integral, F / m(t)), eq. 9 and eq. 15 of
the paper evaluated here from covana.nav.earth, finite differences of the path's
own outputs, and an independent continuous re-navigation.
"""

import io

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from covana.nav.earth import WGS84
from covana.errors import CovanaError, CovanaTypeError, CovanaValueError
from covana.nav.frames import (attitude_difference, dcm_to_quat, matvec, quat_rate, quat_to_dcm, transpose,
                           unskew)
from covana.nav.trajectory import (SCENARIOS, Accelerate, Boost, Climb, Hold, LevelOff, Path, PitchOver, Roll,
                               Start, Trajectory, Turn, build_path, load_path, path_from_csv, scenario)
from covana.units import ARCSEC, DEG, G0_MPS2

EXAMPLES = __import__("pathlib").Path(__file__).resolve().parent.parent / "examples"
START = dict(lat_deg=36.0, lon_deg=126.0)
MM = 1e-3  # metre


def smootherstep(x):  # written out again: the test's own truth
    return 10 * x**3 - 15 * x**4 + 6 * x**5


def specific_force_b(tr, with_earth_rate=True):
    """f_b = C_bn (a_n - g_n + (2 w_ie + w_en) x v_n): eq. 9 solved for f."""
    f_n = tr.a_n - WGS84.gravity_n(tr.lat_rad, tr.h_m)
    if with_earth_rate:
        w = 2 * WGS84.omega_ie_n(tr.lat_rad) + WGS84.omega_en_n(tr.lat_rad, tr.h_m, tr.v_n)
        f_n = f_n + np.cross(w, tr.v_n)
    return matvec(transpose(tr.C_nb), f_n)


def phase(path, label, which=0):
    found = [(a, b) for k, a, b in path.phase_times if k == label]
    return found[which]


@pytest.fixture(scope="module")
def flight():
    return scenario("flight")


@pytest.fixture(scope="module")
def ballistic():
    return scenario("ballistic")


@pytest.fixture(scope="module")
def mixed():
    """A moving start, a nose-up pitch-over, a banked climbing turn, rolls, a slow-down to rest."""
    return build_path(Start(**START, h_m=500.0, speed_mps=120.0, heading_deg=-30.0), [
        PitchOver(rate_deg_s=1.5, duration_s=4.0, onset_s=1.0),
        Roll(bank_deg=-30.0, duration_s=3.0),
        Hold(duration_s=10.0),
        Roll(bank_deg=0.0, duration_s=3.0),
        LevelOff(duration_s=4.0),
        Accelerate(accel_mps2=-3.0, duration_s=40.0, ramp_s=2.0),
        Hold(duration_s=5.0),
    ], name="mixed")


# ---------------------------------------------------------------------------
# the paper's flight
# ---------------------------------------------------------------------------
def test_flight_timeline(flight):
    assert flight.duration_s == 600.0
    assert [k for k, _, _ in flight.segment_times] == ["accelerate", "climb", "level_off", "hold", "turn", "hold"]
    assert flight.segment_times[-1][2] == 600.0
    # the named pieces of the paper add to 594 s; the transitions fill the rest
    turn = flight.segment_times[4]
    assert 30.0 < turn[2] - turn[1] < 34.0  # about 30.2 s of full-bank turn, plus the roll transitions


def test_flight_speed_after_acceleration(flight):
    # the ramps keep the area: exactly 0.4 g0 x 48 s = 188.29 m/s
    t_end = flight.segment_times[0][2]
    tr = flight.evaluate([t_end])
    speed = np.linalg.norm(tr.v_n[0])
    assert speed == pytest.approx(0.4 * G0_MPS2 * 48.0, abs=0.05)
    assert speed == pytest.approx(188.2877, abs=1e-4)  # and the ODE is far better than 0.05 m/s
    assert tr.v_n[0, 1] == 0.0 and abs(tr.v_n[0, 2]) < 1e-12  # due north, level


def test_flight_climb_height_closed_form(flight):
    V = 0.4 * G0_MPS2 * 48.0
    g12 = 12 * DEG
    # height gained in a transition of T seconds: V T int_0^1 sin(12 deg s(x)) dx (level-off is the mirror)
    I, _ = quad(lambda x: np.sin(g12 * smootherstep(x)), 0.0, 1.0, epsabs=1e-14)
    expected = V * (50.0 * np.sin(g12) + 3.0 * I + 3.0 * I)
    a, b = flight.segment_times[1][1], flight.segment_times[2][2]
    tr = flight.evaluate([a, b, 600.0])
    assert tr.h_m[0] == 0.0
    assert tr.h_m[1] == pytest.approx(expected, abs=MM)  # 1 mm of 2075 m: the ODE, not the model
    assert 2040 < tr.h_m[1] < 2080  # V sin 12 deg x (50 .. 53 s)
    assert tr.h_m[2] == pytest.approx(tr.h_m[1], abs=MM)  # level afterwards
    assert np.linalg.norm(tr.v_n[1]) == pytest.approx(V, abs=1e-9)  # constant-speed climb


def test_flight_turn_heading_and_coordination(flight):
    t0, t1 = flight.segment_times[4][1:]
    tr = flight.evaluate([t0, t1, 600.0])
    assert (tr.euler_rad[1, 2] - tr.euler_rad[0, 2]) == pytest.approx(np.pi / 2, abs=ARCSEC * 1e-3)
    assert tr.euler_rad[2, 2] == pytest.approx(np.pi / 2, abs=ARCSEC * 1e-3)
    assert np.allclose(tr.v_n[2, [0, 2]], 0.0, atol=1e-9)  # flying east, level
    assert abs(tr.euler_rad[1, 0]) < 1e-12  # wings level again
    assert max(i["bank_deg"] for i in flight.info["turns"]) == pytest.approx(45.0, abs=1e-12)

    t = np.linspace(t0, t1, 2001)
    tr = flight.evaluate(t)
    f_b = specific_force_b(tr)
    # the flat-earth part of the lateral specific force is zero: the turn is coordinated
    assert np.abs(specific_force_b(tr, with_earth_rate=False)[:, 1]).max() < 1e-9
    # what is left is the Coriolis and transport term, |(2 w_ie + w_en) x v| <= 2 Omega V + V^2 / R (3.5 mg)
    V = np.linalg.norm(tr.v_n, axis=1)
    bound = 2 * WGS84.omega_ie * V + V**2 / 6.35e6
    assert np.all(np.abs(f_b[:, 1]) <= bound + 1e-9)
    assert np.abs(f_b[:, 1]).max() < 3.5e-3 * G0_MPS2
    # at full bank the flat-earth normal load is exactly g / cos 45 deg (the Eotvos and transport
    # terms add 2 Omega cos L vE + V^2 / R = 0.028 m/s^2 to the full one)
    mid = flight.evaluate([0.5 * (t0 + t1)])
    g = WGS84.gravity(mid.lat_rad[0], mid.h_m[0])
    assert -specific_force_b(mid, with_earth_rate=False)[0, 2] == pytest.approx(g / np.cos(45 * DEG), abs=1e-9)
    assert -specific_force_b(mid)[0, 2] == pytest.approx(g / np.cos(45 * DEG), abs=0.04)


# ---------------------------------------------------------------------------
# the ballistic boost
# ---------------------------------------------------------------------------
def test_ballistic_pitch_program_and_specific_force(ballistic):
    assert ballistic.duration_s == 63.0
    tr = ballistic.evaluate([0.0, 5.0, 63.0])
    assert tr.euler_rad[0, 1] == pytest.approx(np.pi / 2, abs=1e-15)  # body x up
    assert tr.euler_rad[1, 1] == pytest.approx(np.pi / 2, abs=1e-12)  # still vertical before the onset
    assert tr.euler_rad[2, 1] / DEG == pytest.approx(10.2, abs=0.5)
    assert tr.euler_rad[2, 1] / DEG == pytest.approx(90 - 1.4 * 57, abs=1e-9)  # the onset keeps the area
    assert np.all(tr.v_n[0] == 0) and np.abs(tr.a_n[0]).max() < 1e-12  # at rest on the pad at t = 0

    # after ignition the axial specific force is thrust / mass, constant mass flow; nothing lateral
    t = np.linspace(1.0, 63.0, 311)
    tr = ballistic.evaluate(t)
    f_b = specific_force_b(tr)
    m = 5900.0 - 3700.0 / 63.0 * t
    assert np.allclose(f_b[:, 0], 130e3 / m, rtol=0, atol=1e-7)  # eq. 9 integrated to 1e-7 m/s^2
    assert np.abs(f_b[:, 1:]).max() < 1e-7
    assert f_b[0, 0] / G0_MPS2 == pytest.approx(2.27, abs=0.02)  # ~2.2 g after ignition
    assert f_b[-1, 0] / G0_MPS2 == pytest.approx(6.03, abs=0.01)  # ~6 g at burn-out
    # during ignition the specific force rises smoothly from the pad's 1 g
    f0 = specific_force_b(ballistic.evaluate([0.0]))[0]
    assert f0[0] == pytest.approx(WGS84.gravity(36 * DEG, 0.0), abs=1e-12)
    info = ballistic.info["boosts"][0]
    assert 1400 < info["burnout_speed_mps"] < 1800  # Scud-class burn-out speed (no drag)


# ---------------------------------------------------------------------------
# consistency: a_n, omega_nb_b and the position rates are the path's own derivatives
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["flight", "ballistic", "mixed"])
def test_derivatives_against_finite_differences(name, flight, ballistic, mixed):
    path = {"flight": flight, "ballistic": ballistic, "mixed": mixed}[name]
    h = 1e-3
    rng = np.random.default_rng(1)
    edges = [a for _, a, _ in path.phase_times[1:]]
    t = np.concatenate([rng.uniform(2 * h, path.duration_s - 2 * h, 400), edges])
    tr, tp, tm = path.evaluate(t), path.evaluate(t + h), path.evaluate(t - h)
    # central differences err by h^2/6 |x'''|: <= 4e-5 m/s^2 for the 235 m/s^4 of the 1 s acceleration ramp
    assert np.abs((tp.v_n - tm.v_n) / (2 * h) - tr.a_n).max() < 1e-4
    # body rate: the skew part of C_bn dC_nb/dt; h^2/6 x (|omega''| <= 10 rad/s^3)
    w_fd = unskew(transpose(tr.C_nb) @ ((tp.C_nb - tm.C_nb) / (2 * h)))
    assert np.abs(w_fd - tr.omega_nb_b).max() < 1e-5
    # eq. 15: (L, lambda, h)-dot from v_n; compared in m/s (1e-5 m/s: h^2/6 x jerk)
    Ld, ld, hd = WGS84.position_rates(tr.lat_rad, tr.h_m, tr.v_n)
    R_N, R_E = WGS84.radii(tr.lat_rad)
    assert np.abs(((tp.lat_rad - tm.lat_rad) / (2 * h) - Ld) * R_N).max() < 1e-5
    assert np.abs(((tp.lon_rad - tm.lon_rad) / (2 * h) - ld) * R_E * np.cos(tr.lat_rad)).max() < 1e-5
    assert np.abs((tp.h_m - tm.h_m) / (2 * h) - hd).max() < 1e-5
    # the DCM is the Euler angles' z-y-x DCM, orthonormal
    assert np.abs(tr.C_nb @ transpose(tr.C_nb) - np.eye(3)).max() < 1e-14


@pytest.mark.parametrize("name", ["flight", "ballistic"])
def test_continuous_renavigation(name, flight, ballistic):
    """Integrate eq. 5-6, 9 and 15 driven by the ideal inverse-mechanized IMU; land on the path."""
    path = {"flight": flight, "ballistic": ballistic}[name]

    def imu(t):
        tr = path.evaluate([t])
        w_in = WGS84.omega_ie_n(tr.lat_rad) + WGS84.omega_en_n(tr.lat_rad, tr.h_m, tr.v_n)
        C_bn = transpose(tr.C_nb)
        f_b = matvec(C_bn, tr.a_n - WGS84.gravity_n(tr.lat_rad, tr.h_m) + np.cross(2 * WGS84.omega_ie_n(tr.lat_rad)
                                                                                     + WGS84.omega_en_n(tr.lat_rad, tr.h_m, tr.v_n), tr.v_n))
        return f_b[0], (tr.omega_nb_b + matvec(C_bn, w_in))[0]

    def rhs(t, y):
        q = y[:4] / np.linalg.norm(y[:4])
        v, (L, lam, h) = y[4:7], y[7:]
        f_b, w_ib = imu(t)
        C = quat_to_dcm(q)
        w_nb = w_ib - C.T @ (WGS84.omega_ie_n(L) + WGS84.omega_en_n(L, h, v))
        return np.concatenate([quat_rate(q, w_nb), WGS84.velocity_rate_n(L, h, v, C @ f_b),
                               WGS84.position_rates(L, h, v)])

    tr0 = path.evaluate([0.0])
    y = np.concatenate([dcm_to_quat(tr0.C_nb[0]), tr0.v_n[0], [tr0.lat_rad[0], tr0.lon_rad[0], tr0.h_m[0]]])
    knots = sorted({0.0, *[b for _, _, b in path.phase_times]})
    for a, b in zip(knots[:-1], knots[1:]):
        y = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=1e-11, atol=1e-12).y[:, -1]
    end = path.evaluate([path.duration_s])
    R_N, R_E = WGS84.radii(end.lat_rad[0])
    horizontal = np.hypot((y[7] - end.lat_rad[0]) * R_N, (y[8] - end.lon_rad[0]) * R_E * np.cos(end.lat_rad[0]))
    phi = attitude_difference(quat_to_dcm(y[:4] / np.linalg.norm(y[:4])), end.C_nb[0])
    # a discrete navigator must reach 1 m and 1 arcsec; the continuous one has no excuse above 1 cm / 0.01"
    assert horizontal < 0.01
    assert abs(y[9] - end.h_m[0]) < 0.01
    assert np.abs(phi).max() < 0.01 * ARCSEC
    assert np.abs(y[4:7] - end.v_n[0]).max() < 1e-4


@pytest.mark.parametrize("name", ["flight", "ballistic", "mixed"])
def test_no_jumps_at_boundaries(name, flight, ballistic, mixed):
    path = {"flight": flight, "ballistic": ballistic, "mixed": mixed}[name]
    dt = 1e-3
    for label, a, _ in path.phase_times[1:]:
        t = a + dt * np.arange(-5, 6)
        tr = path.evaluate(t[(t >= 0) & (t <= path.duration_s)])
        # jerk stays below 50 m/s^3 (the 3.8 g pull-up peaks at 25): a step would be metres per second squared
        assert np.abs(np.diff(tr.a_n, axis=0)).max() < 50 * dt, label
        # angular acceleration below 2 rad/s^2 (the 45 deg roll-in peaks at 1.1)
        assert np.abs(np.diff(tr.omega_nb_b, axis=0)).max() < 2 * dt, label


def test_mixed_turning_climb_is_coordinated(mixed):
    # a banked turn while the flight-path angle changes: the turn law keeps the flat-earth lateral force zero
    a, b = mixed.segment_times[0][1], mixed.segment_times[4][2]
    tr = mixed.evaluate(np.linspace(a, b, 500))
    assert np.abs(specific_force_b(tr, with_earth_rate=False)[:, 1]).max() < 1e-9
    assert np.abs(tr.euler_rad[:, 0]).max() == pytest.approx(30 * DEG, abs=1e-12)
    end = mixed.evaluate([mixed.duration_s])
    assert np.abs(end.v_n).max() < 1e-6 and np.abs(end.omega_nb_b).max() == 0  # slowed to rest
    # +1.5 deg/s x 4 s of pitch-over, all taken back by the level-off
    assert mixed.evaluate([mixed.segment_times[0][2]]).euler_rad[0, 1] == pytest.approx(6 * DEG, abs=1e-12)


def test_left_turn_and_short_turn():
    s = Start(**START, speed_mps=150.0, heading_deg=10.0)
    left = build_path(s, [Turn(bank_deg=30, heading_change_deg=-135)])
    tr = left.evaluate([left.duration_s])
    assert tr.euler_rad[0, 2] == pytest.approx(-125 * DEG, abs=1e-3 * ARCSEC)
    assert left.info["turns"][0]["bank_deg"] == pytest.approx(-30.0)
    # roll-in and roll-out at 45 deg would overshoot 3 deg: the bank is reduced, still exact
    short = build_path(s, [Turn(bank_deg=45, heading_change_deg=3)])
    assert short.evaluate([short.duration_s]).euler_rad[0, 2] == pytest.approx(13 * DEG, abs=1e-3 * ARCSEC)
    assert 0 < short.info["turns"][0]["bank_deg"] < 45
    # a given duration: turn first, then wings level
    timed = build_path(s, [Turn(bank_deg=45, heading_change_deg=90, duration_s=60)])
    assert timed.duration_s == 60.0 and timed.phase_times[-1][0] == "turn.level"
    assert timed.evaluate([60.0]).euler_rad[0, 2] == pytest.approx(100 * DEG, abs=1e-3 * ARCSEC)


# ---------------------------------------------------------------------------
# stationary, grids, durations
# ---------------------------------------------------------------------------
def test_stationary_cheap_and_still():
    s = scenario("stationary")
    assert s.duration_s == 41 * 3600.0
    tr = s.sample(0.1)
    assert len(tr) == 41 * 360 + 1 and tr.time_s[-1] == 41 * 3600.0
    assert np.all(tr.lat_rad == 36 * DEG) and np.all(tr.lon_rad == 126 * DEG) and np.all(tr.h_m == 0)
    assert np.all(tr.v_n == 0) and np.all(tr.a_n == 0) and np.all(tr.omega_nb_b == 0)
    assert np.allclose(tr.C_nb[-1], np.eye(3), atol=0)


def test_with_duration_stationary_extend():
    s = scenario("stationary", duration_s=3600)
    longer = s.with_duration(7200)
    assert longer.duration_s == 7200.0 and s.duration_s == 3600.0
    tr = longer.evaluate([0.0, 3600.0, 7200.0])
    assert np.all(tr.lat_rad == 36 * DEG) and np.all(tr.v_n == 0)
    assert longer.with_duration("30 min").duration_s == 1800.0


def test_with_duration_flight(flight):
    t = np.linspace(0, 300, 301)
    short = flight.with_duration(300)
    assert short.duration_s == 300 and short.segment_times[-1][2] == 300
    a, b = short.evaluate(t), flight.evaluate(t)
    assert np.array_equal(a.lat_rad, b.lat_rad) and np.array_equal(a.a_n, b.a_n)
    with pytest.raises(CovanaValueError, match="time_s"):
        short.evaluate([301.0])
    long = flight.with_duration(700)
    assert long.segment_times[-1] == ("hold", 600.0, 700.0)
    tr = long.evaluate([600.0, 650.0, 700.0])
    assert np.allclose(tr.v_n, tr.v_n[0], atol=1e-12) and np.abs(tr.a_n).max() < 1e-9  # straight, level
    assert tr.euler_rad[-1, 2] == pytest.approx(np.pi / 2, abs=1e-3 * ARCSEC)
    # eastward distance of the extension: V x 100 s
    R_E = WGS84.radii(tr.lat_rad[0])[1]
    dist = (tr.lon_rad[2] - tr.lon_rad[0]) * (R_E + tr.h_m[0]) * np.cos(tr.lat_rad[0])
    assert dist == pytest.approx(188.2877 * 100, rel=1e-6)
    # truncated mid-manoeuvre, then extended: continues at the speed reached
    v = flight.with_duration(30).with_duration(40).evaluate([35.0]).v_n[0, 0]
    assert v == pytest.approx(flight.evaluate([30.0]).v_n[0, 0], abs=1e-12)


def test_ballistic_coast_after_burnout(ballistic):
    coast = ballistic.with_duration(73)
    tr = coast.evaluate([63.0, 73.0])
    assert np.allclose(tr.v_n[1], tr.v_n[0]) and np.allclose(tr.euler_rad[1], tr.euler_rad[0])
    assert scenario("ballistic", duration_s=73).segment_times[-1][0] == "hold"


def test_sample_grid(flight):
    tr = flight.sample(100.0)
    assert len(tr) == 60001 and tr.time_s[-1] == 600.0
    assert np.array_equal(tr.time_s, np.arange(60001) / 100.0)
    assert len(flight.sample(3.0, duration_s=1.0)) == 4
    assert flight.sample(7.0, duration_s=1.0).time_s[-1] <= 1.0
    with pytest.raises(CovanaValueError, match="duration_s"):
        flight.sample(10.0, duration_s=601)
    with pytest.raises(CovanaValueError, match="rate_hz"):
        flight.sample(0.0)


def test_trajectory_container(flight):
    tr = flight.evaluate(5.0)
    assert isinstance(tr, Trajectory) and len(tr) == 1 and tr.C_nb.shape == (1, 3, 3)
    df = flight.sample(1.0).to_pandas()
    assert list(df.columns) == ["time_s", "lat_deg", "lon_deg", "h_m", "vn_mps", "ve_mps", "vd_mps",
                                "roll_deg", "pitch_deg", "yaw_deg"]
    assert df["lat_deg"].iloc[0] == pytest.approx(36.0) and df["yaw_deg"].iloc[-1] == pytest.approx(90.0)
    with pytest.raises(CovanaValueError, match="v_n"):
        Trajectory(time_s=np.zeros(2), lat_rad=np.zeros(2), lon_rad=np.zeros(2), h_m=np.zeros(2),
                   v_n=np.zeros(3), a_n=np.zeros((2, 3)), C_nb=np.zeros((2, 3, 3)), euler_rad=np.zeros((2, 3)),
                   omega_nb_b=np.zeros((2, 3)))


def test_scenario_overrides():
    assert set(SCENARIOS) == {"stationary", "flight", "ballistic", "drive"}
    p = scenario("flight", accel_g="0.3 g", duration_s=500)
    assert p.duration_s == 500
    assert np.linalg.norm(p.evaluate([49.0]).v_n) == pytest.approx(0.3 * G0_MPS2 * 48, abs=1e-6)
    b = scenario("ballistic", heading_deg=90)
    assert b.evaluate([63.0]).v_n[0, 1] > 1000  # pitched over to the east
    with pytest.raises(CovanaValueError, match="accel_gg.*valid choices"):
        scenario("flight", accel_gg=0.3)
    with pytest.raises(CovanaValueError, match="name.*ballistic, drive, flight, stationary"):
        scenario("fligth")


# ---------------------------------------------------------------------------
# files
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["flight", "ballistic", "stationary"])
def test_toml_examples_equal_builtins(name):
    a = load_path(EXAMPLES / f"{name}.toml")
    b = scenario(name)
    assert a.name == name and a.duration_s == b.duration_s
    assert a.segments == b.segments and a.start == b.start
    t = np.linspace(0, b.duration_s, 301)
    x, y = a.evaluate(t), b.evaluate(t)
    for f in ("lat_rad", "lon_rad", "h_m", "v_n", "a_n", "euler_rad", "omega_nb_b"):
        assert np.allclose(getattr(x, f), getattr(y, f), rtol=0, atol=1e-12), f
    assert load_path(name).segment_times == b.segment_times  # a built-in by name


def test_csv_round_trip(flight, tmp_path):
    file = tmp_path / "flight.csv"
    flight.sample(20.0).to_pandas().to_csv(file, index=False)
    c = load_path(file)
    assert isinstance(c, Path) and c.duration_s == pytest.approx(600.0)
    t = np.arange(0.013, 600.0, 0.0731)
    x, y = c.evaluate(t), flight.evaluate(t)
    R = 6.37e6
    # quintic splines through 20 Hz samples of a C2-smooth path: position (integral of the
    # velocity spline) to a few mm, velocity to 0.1 mm/s, attitude to 1 arcsec
    assert np.abs(x.lat_rad - y.lat_rad).max() * R < 0.01
    assert np.abs(x.lon_rad - y.lon_rad).max() * R < 0.01
    assert np.abs(x.h_m - y.h_m).max() < 0.01
    assert np.abs(x.v_n - y.v_n).max() < 1e-4
    assert np.abs(x.euler_rad - y.euler_rad).max() < 1 * ARCSEC
    # derivatives come from the splines: near the 3rd-derivative kinks of the ramps they err
    # by ~ h^2 x jump (5 mm/s^2, 0.5 mrad/s); elsewhere far less
    assert np.abs(x.a_n - y.a_n).max() < 5e-3
    assert np.abs(x.omega_nb_b - y.omega_nb_b).max() < 5e-4
    assert c.info["csv_position_residual_m"] < 0.01
    # the same file through a TOML csv segment
    toml = tmp_path / "mine.toml"
    toml.write_text('name = "mine"\n[[segment]]\nkind = "csv"\nfile = "flight.csv"\n')
    m = load_path(toml)
    assert m.name == "mine" and np.array_equal(m.evaluate(t).v_n, x.v_n)


def test_csv_round_trip_ballistic_vertical(ballistic):
    buf = io.StringIO()
    ballistic.sample(50.0).to_pandas().to_csv(buf, index=False)
    buf.seek(0)
    c = path_from_csv(buf)
    t = np.linspace(0.0, 63.0, 500)
    x, y = c.evaluate(t), ballistic.evaluate(t)
    assert np.abs(x.euler_rad - y.euler_rad).max() < 1 * ARCSEC  # through pitch 90 deg
    assert np.abs(x.h_m - y.h_m).max() < 0.01


def test_csv_errors(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s,lat_deg\n0,36\n1,36\n")
    with pytest.raises(CovanaValueError, match="missing columns lon_deg"):
        path_from_csv(bad)
    df = scenario("flight").sample(1.0, duration_s=10).to_pandas()
    df.loc[5, "time_s"] = df.loc[4, "time_s"]
    df.to_csv(bad, index=False)
    with pytest.raises(CovanaValueError, match="time_s: expected strictly increasing"):
        path_from_csv(bad)
    df = scenario("flight").sample(1.0, duration_s=10).to_pandas()
    df["vn_mps"] *= 3.6  # km/h by mistake
    df.to_csv(bad, index=False)
    with pytest.raises(CovanaValueError, match="departs from the file's positions"):
        path_from_csv(bad, max_position_residual_m=1.0)


# ---------------------------------------------------------------------------
# bad input: one line naming the field
# ---------------------------------------------------------------------------
def _err(segments, start=None, cls=CovanaValueError):
    with pytest.raises(cls) as info:
        build_path(start or Start(**START), segments)
    msg = str(info.value)
    assert "\n" not in msg
    return msg


def test_bad_segments_name_the_field():
    msg = _err([{"kind": "fly"}])
    assert msg.startswith("segment[0].kind") and "accelerate, boost, climb, hold, level_off" in msg
    assert _err([Hold(duration_s=1), Hold(duration_s=-5)]) == \
        "segment[1].duration_s: expected a positive duration, found -5.0"
    assert _err([], start=Start(lat_deg=95, lon_deg=0)).startswith("start.lat_deg")
    assert _err([Hold(duration_s=1)], start=Start(lat_deg=95, lon_deg=0)).startswith("start.lat_deg")
    # a turn too long for the duration given
    msg = _err([Accelerate(accel_g=0.4, duration_s=48), Turn(bank_deg=45, heading_change_deg=90, duration_s=20)])
    assert msg.startswith("segment[1].duration_s") and "needs" in msg
    # speed zero where a turn or a pull-up needs speed
    assert "turn" in _err([Turn(bank_deg=45, heading_change_deg=90)]) and "at rest" in \
        _err([Turn(bank_deg=45, heading_change_deg=90)])
    assert _err([Climb(flight_path_deg=12, duration_s=50)]).startswith("segment[0] (climb)")
    assert _err([PitchOver(rate_deg_s=1, duration_s=5)]).startswith("segment[0] (pitch_over)")
    # others
    assert _err([{"kind": "hold", "duration_s": 3, "speed": 2}]).startswith("segment[0]: unknown key 'speed'")
    assert _err([{"kind": "accelerate", "accel": 0.4, "duration_s": 3}], cls=CovanaTypeError).startswith(
        "segment[0].accel")
    assert _err([Accelerate(accel_g="0.4 kg", duration_s=3)]).startswith("segment[0].accel_g")
    assert _err([Accelerate(accel_g=0.4, accel_mps2=3, duration_s=3)]).startswith("segment[0]")
    assert _err([Accelerate(accel_g=-0.4, duration_s=3)]).startswith("segment[0].accel_g")
    assert _err([Hold(duration_s=5), Hold(until_s=4)]).startswith("segment[1].until_s")
    assert _err([Boost(duration_s=70)], start=Start(**START, pitch_deg=90)).startswith("segment[0].duration_s")
    assert _err([Boost(), Climb(flight_path_deg=5, duration_s=5)], start=Start(**START, pitch_deg=90)).startswith(
        "segment[1] (climb)")
    assert _err([Turn(bank_deg=95, heading_change_deg=90)], start=Start(**START, speed_mps=100)).startswith(
        "segment[0].bank_deg")
    assert _err([Turn(bank_deg=45, heading_change_deg=0)], start=Start(**START, speed_mps=100)).startswith(
        "segment[0].heading_change_deg")
    assert _err([("hold", 5)], cls=CovanaTypeError).startswith("segment[0]")
    assert _err([{"kind": "hold"}]).startswith("segment[0]: give exactly one")
    assert _err([Accelerate(duration_s=float("nan"), accel_g=0.1)]).startswith("segment[0].duration_s")
    assert _err([Hold(duration_s=1)], start={"lat_deg": 36}).startswith("start.lon_deg: missing")


def test_bad_paths_name_the_segment():
    # a rhumb line to the north-east reaches the pole, where eq. 15 is singular
    msg = _err([Hold(duration_s=36000)], start=Start(**START, speed_mps=250, heading_deg=45))
    assert msg.startswith("segment[0] (hold): the path reaches latitude 89.9 deg")
    assert _err([Roll(bank_deg=20), Accelerate(accel_g=0.1, duration_s=5)]).startswith("segment[1] (accelerate)")
    assert _err([Turn(bank_deg=-30, heading_change_deg=90)], start=Start(**START, speed_mps=100)).startswith(
        "segment[0].bank_deg")
    assert _err([Accelerate(accel_g=0.1, duration_s=5, ramp_s=6)]).startswith("segment[0].ramp_s")


def test_long_turn_is_exact():
    p = build_path(Start(**START, h_m=10000, speed_mps=250, heading_deg=80), [Turn(bank_deg=25, heading_change_deg=-720)])
    assert p.evaluate([p.duration_s]).euler_rad[0, 2] == pytest.approx(80 * DEG, abs=1e-3 * ARCSEC)
    assert p.info["turns"][0]["heading_change_deg"] == pytest.approx(-720.0, abs=1e-3 / 3600)


def test_bad_toml_names_the_key(tmp_path):
    f = tmp_path / "x.toml"
    f.write_text('[start]\nlat_deg = 36\nlon_deg = 126\n[[segment]]\nkind = "hold"\nduratoin_s = 5\n')
    with pytest.raises(CovanaValueError, match=r"segment\[0\]: unknown key 'duratoin_s'; valid keys: duration"):
        load_path(f)
    f.write_text('[start]\nlat_deg = 36\nlon_deg = 126\nlatitude = 3\n[[segment]]\nkind = "hold"\nduration_s = 5\n')
    with pytest.raises(CovanaValueError, match="start: unknown key 'latitude'"):
        load_path(f)
    f.write_text('speed = 3\n[start]\nlat_deg = 36\nlon_deg = 126\n[[segment]]\nkind = "hold"\nduration_s = 5\n')
    with pytest.raises(CovanaValueError, match="unknown key 'speed'"):
        load_path(f)
    f.write_text('[start]\nlat = "91 deg"\nlon_deg = 126\n[[segment]]\nkind = "hold"\nduration = "5 min"\n')
    with pytest.raises(CovanaValueError, match="start.lat_deg"):
        load_path(f)
    f.write_text('[start]\nlat_deg = 36\nlon_deg = 126\n[[segment]]\nkind = "turn"\nbank = "45 deg"\n')
    with pytest.raises(CovanaValueError, match=r"segment\[0\].heading_change_deg: missing"):
        load_path(f)
    with pytest.raises(CovanaValueError, match="neither a built-in scenario"):
        load_path(tmp_path / "nope.toml")
    with pytest.raises(CovanaError):
        load_path(EXAMPLES / "flight.toml").evaluate([-1.0])


def test_units_in_toml(tmp_path):
    f = tmp_path / "u.toml"
    f.write_text('[start]\nlat = "0.6283185307179586 rad"\nlon_deg = 126\nspeed = "360 km/h"\n'
                 '[[segment]]\nkind = "hold"\nduration = "2 min"\n')
    p = load_path(f)
    assert p.duration_s == pytest.approx(120.0)
    assert p.evaluate([0.0]).v_n[0, 0] == pytest.approx(100.0)
    assert p.evaluate([0.0]).lat_rad[0] == pytest.approx(36 * DEG, abs=1e-15)
