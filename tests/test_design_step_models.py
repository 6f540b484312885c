"""The filter's discrete design model: `FilterDesign.structured_step_model` (the engine's,
built from the truth's step terms and the structured noise series) and
`FilterDesign.step_model` (the Monte Carlo EKF's, one general Van Loan of the
design's continuous F_f, Qc_f) against an independent scipy ``expm`` of the Van Loan
block matrix of the same continuous model, step by step.

The design here carries every kind of filter state: estimated random constants
(gyro and accel biases), an estimated random walk (the accelerometer's acc_rw) and an
estimated Gauss-Markov term (the gyro's random drift), plus assumed white noise (ARW,
VRW), on the paper's flight with the baro loop, so F varies along the steps.
"""

from __future__ import annotations

import numpy as np
import pytest

from aided_reference import expm_van_loan

from covana.aided.design import FilterDesign
from covana.lincov.discretize import van_loan
from covana.lincov.propagate import _step_averages
from covana.nav.earth import WGS84
from covana.nav.strapdown import BaroLoop
from covana.nav.trajectory import load_path
from covana.sensors.files import sensor_from_dict
from covana.sensors.sources import SourceSet

SENSOR = {"name": "every-state", "gyro": {"bias": "10 deg/h", "scale_factor": "300 ppm", "arw": "0.1 deg/sqrt(h)",
                                           "random_drift": {"sigma": "0.5 deg/h", "model": "gauss-markov",
                                                            "tau": "300 s"}},
          "accel": {"bias": "200 ug", "vrw": "50 ug/sqrt(Hz)", "acc_rw": "20 ug/sqrt(h)"},
          "initial": {"roll": "60 arcsec", "pitch": "60 arcsec", "heading": "600 arcsec",
                      "velocity": "0.1 m/s", "position": "5 m"}}
ESTIMATE = ["gyro.bias", "accel.bias", "gyro.random_drift", "accel.acc_rw"]


def _continuous(design, F, GB, Gm):
    """F_f and Qc_f of one step, written out from the design's meaning (not from its code):
    the nav block F, a constant's column G b_p, a noise state's input columns G_c and its
    own -1/tau (Gauss-Markov) or 0 (random walk), and the intensities."""
    nn, nf = design.n_nav, design.n
    Ff = np.zeros((nf, nf))
    Qc = np.zeros((nf, nf))
    Ff[:nn, :nn] = F
    for s in design.white:
        G = Gm[:, list(s.channels)]
        Qc[:nn, :nn] += G @ np.diag(s.q) @ G.T
    for t in design.terms:
        r = list(t.rows)
        if t.kind == "constant":
            Ff[:nn, r] = GB[:, list(t.params)]
        else:
            Ff[:nn, r] = Gm[:, list(t.channels)]
            if t.model == "gauss-markov":
                Ff[r, r] = -1.0 / t.tau_s
                Qc[r, r] = 2.0 * t.assumed_sigma ** 2 / t.tau_s
            else:
                Qc[r, r] = t.assumed_sigma ** 2
    return Ff, Qc


@pytest.fixture(scope="module")
def steps():
    path = load_path("flight")
    baro = BaroLoop.at_path_start(path, 100.0)
    src = SourceSet(sensor_from_dict(SENSOR), include_zero=True)
    design = FilterDesign(src, src, ESTIMATE, 10)
    kinds = {t.name: (t.kind, t.model) for t in design.terms}
    assert kinds["gyro.random_drift"] == ("noise", "gauss-markov")  # the test covers every state kind
    assert kinds["accel.acc_rw"] == ("noise", "random-walk")
    assert kinds["gyro.bias"][0] == "constant" and design.white
    # steps in the turn and the climb of the paper's flight (F changes), 0.1 s and 1 s long
    t0 = np.array([10.0, 150.0, 300.0, 305.0, 420.0, 500.0, 590.0])
    dt = np.array([0.1, 1.0, 0.1, 1.0, 0.1, 1.0, 0.1])
    F, GB, Gm = _step_averages(path, t0, t0 + dt, src, baro, WGS84)
    return design, F, GB, Gm, dt


def _reference(design, F, GB, Gm, dt):
    Phi, Qd = [], []
    for k in range(len(dt)):
        A, Qc = _continuous(design, F[k], GB[k], Gm[k])
        p, q = expm_van_loan(A, Qc, dt[k])
        Phi.append(p)
        Qd.append(q)
    return np.array(Phi), np.array(Qd)


def _assert_close(Phi, Qd, Phi_ref, Qd_ref, what):
    # scipy's expm and the series agree to round-off of each entry's scale, the largest
    # entry of its row or column (the states' units span 1e-9 to 1e3, and the baro state's
    # own noise, 1e-25, is far below its coupling to the others): 1e-11 of it
    for k in range(Phi.shape[0]):
        np.testing.assert_allclose(Phi[k], Phi_ref[k], rtol=1e-11, atol=1e-13, err_msg=f"{what} Phi, step {k}")
        row = np.max(np.abs(Qd_ref[k]), axis=1)
        scale = np.maximum(row[:, None], row[None, :])
        bad = np.abs(Qd[k] - Qd_ref[k]) > 1e-11 * scale
        assert not bad.any(), f"{what} Qd, step {k}: {np.argwhere(bad)[:5]}"


def test_structured_step_model_equals_expm_of_the_van_loan_block(steps):
    design, F, GB, Gm, dt = steps
    d = van_loan(F, dt, B=np.broadcast_to(np.eye(F.shape[1]), F.shape))
    Phif, Qf = design.structured_step_model(F, d.Phi, d.Gamma, GB, Gm, dt)
    _assert_close(Phif, Qf, *_reference(design, F, GB, Gm, dt), "structured")


def test_step_model_equals_expm_of_the_van_loan_block(steps):
    design, F, GB, Gm, dt = steps
    Phif, Qf = design.step_model(F, GB, Gm, dt)
    _assert_close(Phif, Qf, *_reference(design, F, GB, Gm, dt), "general")


def test_the_two_models_agree_and_a_missing_term_is_seen(steps):
    """The engine's and the EKF's design models are the same to round-off; dropping the
    Gauss-Markov drift's coupling from one of them is far outside that tolerance (the
    comparison can fail)."""
    design, F, GB, Gm, dt = steps
    d = van_loan(F, dt, B=np.broadcast_to(np.eye(F.shape[1]), F.shape))
    Pa, Qa = design.structured_step_model(F, d.Phi, d.Gamma, GB, Gm, dt)
    Pb, Qb = design.step_model(F, GB, Gm, dt)
    np.testing.assert_allclose(Pa, Pb, rtol=1e-11, atol=1e-13)
    t = next(t for t in design.terms if t.name == "gyro.random_drift")
    Pc = Pa.copy()
    Pc[:, :design.n_nav, list(t.rows)] = 0.0
    assert np.max(np.abs(Pc - Pb)) > 1e3 * np.max(np.abs(Pa - Pb))
