"""The fast Monte Carlo path against the reference code paths it replaced (issue 11 item 9).

* The compiled navigator (:mod:`covana.nav.strapdown_kernel`, the loop over time
  in numba) against the reference path of :func:`covana.nav.strapdown.navigate`
  (``strapdown._COMPILED = False``: the loop over time in Python on numpy arrays
  of the N runs, or on Python floats for N = 1, with the numpy body terms).
* :func:`covana.montecarlo.noise.noise_terms` (additive contributions, the
  stationary Gauss-Markov start drawn once) against :func:`noise_blocks`.
* :func:`covana.montecarlo.corrupt.corrupt_increments` (compiled) against the
  einsum of the signal integrals and the signal basis.
* A whole chunk of the campaign against the same chunk through the reference
  paths (the numbers of the previous code).

Tolerances, and why: both sides do the same float64 arithmetic in the same
order; they may differ only by the last bits of ``sin``/``cos``/``sqrt`` (numpy's
SIMD loops against libm) and, for the Gauss-Markov start, ``phi^k`` against k
repeated products (relative 1e-16 k).  A one-ulp difference of the latitude is
1e-16 rad = 0.6 nm; summed over 10^4 steps as a random walk, 1e-7 m.  The bounds
below are 10-100 times that (1e-6 m, 1e-8 m/s, 1e-6 arcsec over 20-60 s), far
below any physical effect (a 1 micro-g accelerometer bias moves the position
2 mm in 20 s), so a change of an equation (a missing term, a wrong sign) fails.
"""

from __future__ import annotations

import numpy as np
import pytest

from covana.lincov.propagate import ARCSEC
from covana.montecarlo import campaign as cm
from covana.montecarlo import noise
from covana.montecarlo.corrupt import (
    _signal_integrals,
    corrupt_increments,
    initial_state,
    signal_basis,
)
from covana.nav import strapdown
from covana.nav.earth import WGS84
from covana.nav.strapdown import NavState, navigate
from covana.sensors.catalogue import load_sensor

POS_M = 1e-6  # metres (see the module docstring)
VEL_MPS = 1e-8
ATT_ARCSEC = 1e-6


def _reference(monkeypatch, *args, **kw):
    with monkeypatch.context() as m:
        m.setattr(strapdown, "_COMPILED", False)
        return navigate(*args, **kw)


def _assert_same_history(a, b):
    R = WGS84.a
    assert np.array_equal(a.time_s, b.time_s)
    dpos = max(np.abs(a.lat_rad - b.lat_rad).max() * R,
               np.abs((a.lon_rad - b.lon_rad) * np.cos(b.lat_rad)).max() * R, np.abs(a.h_m - b.h_m).max())
    assert dpos < POS_M
    assert np.abs(a.v_n - b.v_n).max() < VEL_MPS
    # quaternion components to an angle: |dq| ~ half the rotation angle
    assert 2.0 * np.abs(a.q_nb - b.q_nb).max() / ARCSEC < ATT_ARCSEC
    assert np.abs(a.a_c - b.a_c).max() < VEL_MPS


@pytest.fixture(scope="module")
def chunk():
    """A short campaign's corrupted increments, baro altitudes and initial states (5 runs)."""
    c = cm.Campaign("flight", load_sensor("dtg-t100"), (20.0, 40.0), rate_hz=100.0)
    st = cm._setup(c)
    K, n = st.imu.dtheta_b.shape[0], 5
    dth, dv, hb = np.empty((K, n, 3)), np.empty((K, n, 3)), np.empty((K + 1, n))
    values = cm._sample_chunk(c, np.random.SeedSequence(7).spawn(1)[0], n, dth, dv, hb)
    init = initial_state(st.path.evaluate(np.array([0.0])), st.sources, values)
    return st, dth, dv, hb, init


def test_compiled_navigator_is_the_reference_batched(chunk, monkeypatch):
    st, dth, dv, hb, init = chunk
    kw = {"baro": st.baro, "h_baro_m": hb, "output_stride": 50}
    _assert_same_history(navigate(init, dth, dv, st.imu.dt_s, **kw),
                         _reference(monkeypatch, init, dth, dv, st.imu.dt_s, **kw))


def test_compiled_navigator_is_the_reference_one_run_and_shared(chunk, monkeypatch):
    st, dth, dv, hb, init = chunk
    one = NavState(init.lat_rad[:1], init.lon_rad[:1], init.h_m[:1], init.v_n[:1], init.q_nb[:1], init.a_c[:1])
    # N = 1: the reference runs on Python floats; the shared (K, 3) increments and a (K+1,) baro
    kw = {"baro": st.baro, "h_baro_m": hb[:, 0], "output_stride": 7}
    _assert_same_history(navigate(one, dth[:, 0], dv[:, 0], st.imu.dt_s, **kw),
                         _reference(monkeypatch, one, dth[:, 0], dv[:, 0], st.imu.dt_s, **kw))
    # shared increments for 5 initial states, without a baro loop
    _assert_same_history(navigate(init, dth[:, 0], dv[:, 0], st.imu.dt_s),
                         _reference(monkeypatch, init, dth[:, 0], dv[:, 0], st.imu.dt_s))


@pytest.mark.parametrize("coning, sculling", [(True, True), (False, True), (True, False), (False, False)])
def test_compiled_navigator_is_the_reference_fast_spin(coning, sculling, monkeypatch):
    """A tumbling body (|dtheta| up to 0.03 rad a step: the closed-form branch of the
    rotation compensation, not its series) with a changing specific force."""
    rng = np.random.default_rng(3)
    K, n, dt = 3000, 3, 0.01
    t = np.arange(K)[:, None, None] * dt
    rate = np.array([2.0, -1.0, 1.5]) + 0.5 * np.sin(t * np.array([1.0, 2.0, 3.0]))
    dth = rate * dt + 1e-4 * rng.standard_normal((K, n, 3))
    dv = np.array([0.3, -0.2, -9.8]) * dt + 1e-3 * rng.standard_normal((K, n, 3))
    init = NavState.from_euler(np.full(n, 0.7), np.full(n, 0.1), np.full(n, 100.0), np.zeros((n, 3)),
                               np.array([[0.1, 0.2, 0.3]] * n))
    assert np.einsum("...i,...i->...", dth, dth).max() > 1e-4
    kw = {"coning": coning, "sculling": sculling, "output_stride": 10}
    _assert_same_history(navigate(init, dth, dv, dt, **kw), _reference(monkeypatch, init, dth, dv, dt, **kw))


@pytest.mark.parametrize("model, tau_s, initial", [("gauss-markov", 50.0, True), ("gauss-markov", 50.0, False),
                                                   ("random-walk", None, False), ("white", None, False)])
def test_noise_terms_sum_to_noise_blocks(model, tau_s, initial):
    """The additive contributions add up to the blocks' values, from the same draws
    (the generator ends in the same state); relative 1e-12 of the process sigma:
    phi^k against k products, k <= 4000, is 1e-16 k."""
    from covana.sensors.sources import NoiseSource

    sigma = np.array([1e-6, 2e-6, 3e-6])
    src = NoiseSource(source="gyro.x", channels=(0, 1, 2), model=model, sigma=sigma, tau_s=tau_s)
    K, N, dt = 4000, 7, 0.01
    sums = {"I": np.zeros((K, N, 3)), "b": np.zeros((K + 1, N, 3))}
    rng1 = np.random.default_rng(11)
    for kind, k0, x in noise.noise_terms(rng1, src, K, N, dt, initial=initial):
        sums[kind][k0:k0 + len(x)] += x
    rng2 = np.random.default_rng(11)
    b, I = noise.sample_process(rng2, src, K, N, dt, initial=initial)
    assert rng1.bit_generator.state == rng2.bit_generator.state
    scale_b, scale_I = np.abs(b).max(), np.abs(I).max()
    assert scale_b > 0 and scale_I > 0
    assert np.abs(sums["b"] - b).max() <= 1e-12 * scale_b
    assert np.abs(sums["I"] - I).max() <= 1e-12 * scale_I


def test_corrupt_increments_is_the_einsum():
    c = cm.Campaign("flight", load_sensor("dtg-t100"), (5.0,), rate_hz=100.0)
    st = cm._setup(c)
    V = np.random.default_rng(5).standard_normal((4, st.sources.n_params)) * st.sources.sigma
    dth, dv = corrupt_increments(st.imu, st.sources, V)
    A = signal_basis(st.sources)
    AV = np.einsum("scp,np->snc", A[:, 0:6, :], V)
    I = _signal_integrals(st.imu, "quadratic")
    ref_th = np.einsum("ks,snc->knc", I, AV[..., 0:3]) + st.imu.dtheta_b[:, None, :]
    ref_v = np.einsum("ks,snc->knc", I, AV[..., 3:6]) + st.imu.dv_b[:, None, :]
    # same products summed in the same order: equal to the last bit of the increments
    assert np.abs(dth - ref_th).max() <= 4 * np.finfo(float).eps * np.abs(ref_th).max()
    assert np.abs(dv - ref_v).max() <= 4 * np.finfo(float).eps * np.abs(ref_v).max()
    one = corrupt_increments(st.imu, st.sources, V[1])
    assert np.array_equal(one[0], dth[:, 1]) and np.array_equal(one[1], dv[:, 1])


def test_chunk_is_the_reference_chunk(monkeypatch):
    """A chunk of the campaign against the same chunk with the previous sampling
    (noise_blocks) and the reference navigator: the errors agree to round-off."""
    c = cm.Campaign("flight", load_sensor("dtg-t100"), (10.0, 30.0), rate_hz=100.0)
    seeds = np.random.SeedSequence(2).spawn(2)
    fast = cm.run_chunks(c, seeds, [3, 2])

    def blocks(rng, src, K, N, dt, *, initial, want_b=True):
        yield from noise.noise_blocks(rng, src, K, N, dt, initial=initial)

    with monkeypatch.context() as m:
        m.setattr(cm, "noise_terms", blocks)
        m.setattr(strapdown, "_COMPILED", False)
        ref = cm.run_chunks(c, seeds, [3, 2])
    tol = {"m": POS_M, "mps": VEL_MPS, "arcsec": ATT_ARCSEC}
    for f, r in zip(fast, ref):
        for q in r:
            if q == "time_s":
                continue
            assert np.nanmax(np.abs(f[q] - r[q])) < tol[q.rsplit("_", 1)[1]], q
        assert np.abs(r["pos_n_m"]).max() > 100 * POS_M  # the errors are not trivially zero
