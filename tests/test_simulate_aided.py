"""One realisation of the aided navigator (issue 11): :func:`covana.montecarlo.aided_simulate.simulate_aided`.

Its draws are the aided campaign's: its errors equal run r of chunk 0 of
:func:`run_aided_campaign` with the same seed (computed there by a batch of
another size, so to the round-off of batched operations); its columns agree with
each other (error = true - estimate, nav - true = the navigation errors) and its
design 1-sigma with the filter's design covariance of
:func:`covana.aided.closed_loop.analyse_aided` (another code path: the covariance
propagated along the true trajectory, not the navigator's).
"""

from __future__ import annotations

import numpy as np
import pytest

from covana.aided.aiding import aiding_from_dict
from covana.errors import CovanaTypeError, CovanaValueError
from covana.lincov.propagate import QUANTITIES
from covana.montecarlo.aided_campaign import aided_analysis, run_aided_campaign
from covana.montecarlo.aided_simulate import simulate_aided

ZUPT = aiding_from_dict({"measurement": [{"type": "zupt", "sigma": "0.01 m/s", "rate": "1 Hz"}],
                         "filter": {"estimate": ["gyro.bias", "accel.bias"]}})
CASE = dict(rate_hz=10, duration_s=30.0)
SEED = 3
TERMS = [f"{t}.{a}_{u}" for t, u in (("gyro.bias", "deg_per_h"), ("accel.bias", "ug")) for a in "xyz"]


@pytest.fixture(scope="module")
def table():
    return simulate_aided("stationary", "dtg-t100", ZUPT, seed=SEED, every_s=5.0, **CASE)


@pytest.fixture(scope="module")
def campaign(table):
    # 30 runs: chunk 0 (25) and chunk 1 (5) navigated as one batch of 30
    return run_aided_campaign("stationary", "dtg-t100", ZUPT, table.time_s.to_numpy(), 30, seed=SEED, workers=1,
                              **CASE)


def test_columns(table):
    assert list(table.time_s) == [0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0]
    for q in list(QUANTITIES) + TERMS:
        assert {q, f"sigma_{q}"} <= set(table.columns)
    for q in TERMS:
        assert {f"true_{q}", f"est_{q}"} <= set(table.columns)
    assert {"true_lat_deg", "nav_yaw_deg"} <= set(table.columns)
    assert table.attrs["updates"] == 30


@pytest.mark.parametrize("run", [0, 7])
def test_errors_are_the_campaigns_run(table, campaign, run):
    t = table if run == 0 else simulate_aided("stationary", "dtg-t100", ZUPT, seed=SEED, every_s=5.0, run=run,
                                              **CASE)
    for q in campaign.errors:
        # round-off of the batched linear algebra (a batch of 30 there, 25 here); scale: the errors
        scale = np.max(np.abs(campaign.errors[q][:, run])) + 1e-300
        np.testing.assert_allclose(t[q].to_numpy(), campaign.errors[q][:, run], rtol=0, atol=1e-9 * scale,
                                   err_msg=q)
    assert not np.allclose(campaign.errors["phi_n_arcsec"][-1, 0], campaign.errors["phi_n_arcsec"][-1, 7])


def test_estimates_and_trajectories_are_consistent(table):
    for q in TERMS:
        true, est, err = table[f"true_{q}"], table[f"est_{q}"], table[q]
        np.testing.assert_allclose(err, true - est, rtol=0, atol=1e-12 * np.max(np.abs(true) + np.abs(est)))
        assert est.iloc[0] == 0.0 and np.all(true == true.iloc[0])  # no estimate before an update; a constant
        assert np.all(np.abs(est.iloc[1:]) > 0)
    # nav - true is the error: height (pos_d = -dh), velocity; exact up to the round-off of h and v (1e-9)
    np.testing.assert_allclose(table.nav_h_m - table.true_h_m, -table.pos_d_m, rtol=0, atol=1e-9)
    for c, q in (("vn_mps", "vel_n_mps"), ("ve_mps", "vel_e_mps"), ("vd_mps", "vel_d_mps")):
        np.testing.assert_allclose(table[f"nav_{c}"] - table[f"true_{c}"], table[q], rtol=0, atol=1e-12)


def test_design_sigma_is_the_filters_design_covariance(table, campaign):
    """At rest the computed and the true trajectory differ by the navigation errors (tilts
    of 1e-3 rad, velocities of mm/s): the filter's own covariance, propagated along the
    computed one, and the design covariance along the truth agree to a few 1e-4 relative."""
    design = aided_analysis(campaign).design_sigma()
    for q in list(QUANTITIES) + TERMS:
        np.testing.assert_allclose(table[f"sigma_{q}"].iloc[1:], design[q].iloc[1:], rtol=2e-3, err_msg=q)
    assert np.all(table["sigma_accel.bias.z_ug"].iloc[1:].diff().iloc[1:] < 0)  # the updates shrink it


@pytest.mark.parametrize("kw, match", [
    (dict(every_s=0.25), r"every_s: expected a multiple of the IMU interval 1 / rate_hz = 0.1 s, found 0.25"),
    (dict(every_s=0.0), r"every_s: expected an interval within \(0, 30\] s"),
    (dict(every_s=31.0), r"every_s: expected an interval within \(0, 30\] s"),
    (dict(every_s=float("nan")), r"every_s: expected an interval"),
    (dict(rate_hz=0.0), r"rate_hz: expected a positive rate"),
    (dict(aiding=aiding_from_dict({"measurement": [{"type": "zupt", "sigma": "0.01 m/s", "rate": "3 Hz"}]})),
     r"measurement\[0\] \(zupt\): its time [0-9.]+ s is not on the 10 Hz IMU grid \(--rate-hz\)"),
    (dict(seed=-1), r"seed: expected a non-negative integer, found -1"),
    (dict(run=25), r"run: expected a run of chunk 0, 0 to 24, found 25"),
    (dict(dt_filter_s=0.0), r"dt_filter_s: expected a step > 0 s, found 0.0"),
    (dict(max_memory_gb=1e-6), r"--rate-hz"),
])
def test_bad_arguments_are_refused(kw, match):
    args = dict(seed=SEED, every_s=5.0, **CASE)
    args.update(kw)
    aiding = args.pop("aiding", ZUPT)
    with pytest.raises(CovanaValueError, match=match):
        simulate_aided("stationary", "dtg-t100", aiding, **args)


def test_seed_must_be_an_integer():
    with pytest.raises(CovanaTypeError, match="seed: expected an integer"):
        simulate_aided("stationary", "dtg-t100", ZUPT, seed=1.5, every_s=5.0, **CASE)
