"""Consider states (issue 18 item 6): the Schmidt-Kalman filter's identities.

- The update with a consider state is the textbook Schmidt-Kalman update, coded here apart
  from covana (Brown & Hwang 2012, sec. 9.3: the estimated block's gain and covariance, the
  cross-covariance, the consider block untouched).
- With design == truth a consider filter's design covariance is its true covariance.
- The full filter (every term estimated) is then optimal: no consider choice gives a
  smaller true sigma, in any quantity at any time.
- Ignoring a term leaves the design optimistic (true / design > 1); considering it keeps
  the design honest (1).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from covana.aided.aiding import aiding_from_dict
from covana.aided.closed_loop import analyse_aided
from covana.aided.consider import choice_costs, installation_terms, with_choice
from covana.aided.riccati import joseph_update
from covana.nav.trajectory import build_path
from covana.nav.trajectory.segments import Hold, RoadTurn, Start
from covana.sensors.files import sensor_from_dict

PLACE = {"lat_deg": 45.0, "lon_deg": 7.0, "h_m": 200.0}
TERMS = ("odometer.scale_factor", "vehicle.mount_misalignment", "gnss_position.lever_arm")
TIMES = [20.0, 60.0, 110.0]  # GNSS, the middle of a 40 s outage, after it


def test_the_masked_joseph_update_is_the_textbook_schmidt_kalman_update():
    rng = np.random.default_rng(7)
    n, c, d = 6, 3, 2  # estimated states, consider states, measurement rows
    A = rng.standard_normal((n + c, n + c))
    P = A @ A.T + 0.5 * np.eye(n + c)
    H = rng.standard_normal((d, n + c))
    R = np.diag([0.3, 0.7])
    mask = np.r_[np.ones(n), np.zeros(c)]
    K, _, Pp = joseph_update(P, H, R, mask=mask)
    # Brown & Hwang 2012, eqs. 9.3.x: x estimated, y considered
    Pxx, Pxy, Pyy = P[:n, :n], P[:n, n:], P[n:, n:]
    Hx, Hy = H[:, :n], H[:, n:]
    S = Hx @ Pxx @ Hx.T + Hx @ Pxy @ Hy.T + Hy @ Pxy.T @ Hx.T + Hy @ Pyy @ Hy.T + R
    Kx = (Pxx @ Hx.T + Pxy @ Hy.T) @ np.linalg.inv(S)
    Pxx_p = Pxx - Kx @ S @ Kx.T
    Pxy_p = Pxy - Kx @ (Hx @ Pxy + Hy @ Pyy)
    assert np.allclose(K[:n], Kx, rtol=1e-12, atol=1e-14) and not K[n:].any()
    assert np.allclose(Pp[:n, :n], Pxx_p, rtol=1e-10, atol=1e-12)
    assert np.allclose(Pp[:n, n:], Pxy_p, rtol=1e-10, atol=1e-12)
    assert np.allclose(Pp[n:, n:], Pyy, rtol=1e-12, atol=1e-14)  # a consider state is never updated


def _sensor():
    """Biases (random constants) and white noise only: a filter that estimates or considers
    the biases models every term of the truth (design == truth)."""
    return sensor_from_dict({
        "name": "modelled-imu",
        "gyro": {"bias": "2 deg/h", "arw": "0.1 deg/sqrt(h)"},
        "accel": {"bias": "300 ug", "vrw": "80 ug/sqrt(Hz)"},
        "initial": {"roll": "0.05 deg", "pitch": "0.05 deg", "heading": "0.5 deg", "velocity": "0.2 m/s",
                    "position": "3 m"}})


@pytest.fixture(scope="module")
def town():
    """120 s at 10 m/s with a right and a left road turn (R 20 m)."""
    return build_path(Start(**PLACE, speed_mps=10.0), [
        Hold(duration_s=15.0), RoadTurn(heading_change_deg=90.0, radius_m=20.0), Hold(duration_s=20.0),
        RoadTurn(heading_change_deg=-90.0, radius_m=20.0), Hold(until_s=120.0)])


def _aiding(estimate, consider=()):
    return aiding_from_dict({
        "measurement": [
            {"type": "gnss_position", "sigma": "1 m", "rate": "1 Hz", "lever_arm": ["0.8 m", "0.2 m", "-1.3 m"],
             "lever_arm_sigma": "0.3 m", "outages": [[40, 80]]},
            {"type": "odometer", "sigma": "0.05 m/s", "rate": "10 Hz", "scale_factor": "0.5 %"},
            {"type": "nhc", "sigma": "0.1 m/s", "rate": "10 Hz"}],
        "vehicle": {"mount_misalignment": ["0.5 deg", "0.5 deg", "1 deg"]},
        "filter": {"estimate": list(estimate), "consider": list(consider)}})


def _run(path, estimate, consider=()):
    return analyse_aided(path, _sensor(), _aiding(estimate, consider), times_s=TIMES, baro=None)


NAV = ["pos_n_m", "pos_e_m", "pos_d_m", "vel_n_mps", "vel_e_mps", "vel_d_mps", "phi_n_arcsec", "phi_e_arcsec",
       "phi_d_arcsec", "horiz_m"]


@pytest.mark.parametrize("considered", [("accel.bias",), ("gyro.bias", "accel.bias") + TERMS],
                         ids=["accel-bias", "everything"])
def test_a_consider_filters_design_is_its_truth_when_the_design_is_the_truth(town, considered):
    estimate = [t for t in ("gyro.bias", "accel.bias") + TERMS if t not in considered]
    a = _run(town, estimate, considered)
    true, design = a.sigma(), a.design_sigma()
    cols = [c for c in true.columns if c != "time_s"]
    # round-off of the error-form recursion against the filter's own Riccati recursion
    assert np.allclose(true[cols].to_numpy(), design[cols].to_numpy(), rtol=1e-8, atol=0.0)
    # and the considered states' sigma is their prior: never corrected
    for name in considered:
        if name == "vehicle.mount_misalignment":
            assert np.allclose(true["vehicle.mount_misalignment.z_arcsec"], 3600.0, rtol=1e-12)


def test_no_consider_choice_beats_the_full_filter(town):
    """Every subset of the three installation terms considered instead of estimated (8
    filters): the full filter's true sigma is the smallest, in every quantity at every time
    (design == truth: the Kalman filter is the minimum-variance linear estimator)."""
    base = ["gyro.bias", "accel.bias"]
    full = _run(town, base + list(TERMS)).sigma()[NAV].to_numpy()
    worse = []
    for k in range(1, len(TERMS) + 1):
        for cons in itertools.combinations(TERMS, k):
            s = _run(town, base + [t for t in TERMS if t not in cons], cons).sigma()[NAV].to_numpy()
            assert np.all(full <= s * (1 + 1e-9)), cons
            worse.append((s / full).max())
    assert max(worse) > 1.05  # a choice that costs something: the check can fail


def test_ignoring_a_term_makes_the_design_optimistic_and_considering_it_does_not(town):
    base = ["gyro.bias", "accel.bias", "gnss_position.lever_arm", "vehicle.mount_misalignment"]
    ignored = _run(town, base)  # the scale factor ignored
    considered = _run(town, base, ["odometer.scale_factor"])
    r_ign = ignored.sigma_ratio()["horiz_m"].to_numpy()
    r_con = considered.sigma_ratio()["horiz_m"].to_numpy()
    assert r_ign[1] > 1.2, r_ign  # in the outage the 0.5 % wheel error is the drift the design misses
    assert np.allclose(r_con, 1.0, rtol=1e-8), r_con
    # with design == truth the consider filter is the best that leaves the term uncorrected,
    # and ignoring it is one such filter
    assert np.all(considered.sigma()["horiz_m"] <= ignored.sigma()["horiz_m"] * (1 + 1e-9))
    assert "aiding.odometer.scale_factor" in ignored.design.unmodelled_note()
    assert considered.design.unmodelled_note() is None


def test_the_choice_table_has_a_row_per_term_and_choice(town):
    aiding = _aiding(["gyro.bias", "accel.bias", "gnss_position.lever_arm", "vehicle.mount_misalignment"])
    assert installation_terms(aiding) == ("gnss_position.lever_arm", "odometer.scale_factor",
                                          "vehicle.mount_misalignment")
    t = choice_costs(town, _sensor(), aiding, time_s=60.0, terms=["odometer.scale_factor"], baro=None)
    assert list(t.choice) == ["estimate", "consider", "ignore"] and set(t.term) == {"odometer.scale_factor"}
    est, con, ign = t.itertuples()
    assert est.excess_percent == 0.0 and con.excess_percent >= 0.0 and ign.excess_percent >= 0.0
    assert con.ratio == pytest.approx(1.0, rel=1e-8) and ign.ratio > 1.0
    # the table's numbers are the analyses' own
    a = analyse_aided(town, _sensor(), with_choice(aiding, "odometer.scale_factor", "consider"), times_s=[60.0],
                      baro=None)
    assert con.true == pytest.approx(float(a.sigma()["horiz_m"].iloc[-1]), rel=1e-12)


def test_budget_choices_on_the_command_line(capsys, monkeypatch):
    """``covana budget --choices``: the table (12 rows: four terms, three choices) fits 100
    columns; csv has the same numbers; without --aiding it is refused in one line, exit 2."""
    from covana.app.cli import main
    from conftest import EXAMPLES

    monkeypatch.setenv("COLUMNS", "100")
    car = str(EXAMPLES / "aiding-car.toml")
    argv = ["budget", "drive", "--imu", "tactical-mems", "--times", "20", "--aiding", car, "--choices"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert max(len(line) for line in out.splitlines()) <= 100
    for term in ("gnss_position.lever_arm", "odometer.lever_arm", "odometer.scale_factor",
                 "vehicle.mount_misalignment"):
        assert sum(line.startswith(term + " ") for line in out.splitlines()) == 3, term
    assert main(argv + ["--format", "csv"]) == 0
    import io

    import pandas as pd

    df = pd.read_csv(io.StringIO(capsys.readouterr().out))
    assert len(df) == 12 and set(df.choice) == {"estimate", "consider", "ignore"}
    assert (df[df.choice == "estimate"].excess_percent == 0).all()
    assert main(["budget", "drive", "--imu", "tactical-mems", "--times", "20", "--choices"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--choices" in err and "--aiding" in err and "\n" not in err


def test_the_study_report_gets_the_choice_table(town):
    """An aided scenario with installation terms gets the table in the study report (the
    study's first sensor, horizontal DRMS at its last time); one without gets none."""
    from covana.report.document import ReportDocument
    from covana.report.study_report import _installation_choices

    doc = ReportDocument("t")
    aiding = _aiding(["gyro.bias", "accel.bias", "gnss_position.lever_arm"])
    _installation_choices(doc, "town", town, ("modelled", _sensor()), aiding, 60.0, None, None, lambda what: None)
    (table,) = doc.tables
    assert table.header == ["term", "choice", "true_m", "design_m", "ratio", "excess_percent"]
    assert len(table.rows) == 9 and {r[0] for r in table.rows} == set(installation_terms(aiding))
    plain = aiding_from_dict({"measurement": [{"type": "gnss_position", "sigma": "1 m", "rate": "1 Hz"}]})
    doc2 = ReportDocument("t")
    _installation_choices(doc2, "town", town, ("modelled", _sensor()), plain, 60.0, None, None, lambda what: None)
    assert not doc2.tables
