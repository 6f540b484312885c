"""Van Loan discretization against the continuous ODEs, closed forms, its identities and
scipy's expm of the Van Loan blocks; the unique-step reduction and the scipy fallback."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from covana.lincov import discretize as _dz
from covana.lincov.discretize import _van_loan_scipy, van_loan
from covana.errors import CovanaValueError


def _random_model(rng, n=6, m=3):
    F = rng.normal(scale=0.3, size=(n, n))
    B = rng.normal(size=(n, m))
    L = rng.normal(size=(n, n))
    return F, B, L @ L.T


def test_qd_matches_lyapunov_ode():
    """Qd equals the solution of P-dot = F P + P F^T + Qc from P(0)=0 at t=dt."""
    rng = np.random.default_rng(1)
    F, B, Qc = _random_model(rng)
    dt = 0.7
    d = van_loan(F, dt, B=B, Qc=Qc)
    n = F.shape[0]
    sol = solve_ivp(lambda t, p: (F @ p.reshape(n, n) + p.reshape(n, n) @ F.T + Qc).ravel(),
                    (0, dt), np.zeros(n * n), rtol=1e-12, atol=1e-14, method="DOP853")
    assert np.abs(d.Qd[0] - sol.y[:, -1].reshape(n, n)).max() < 1e-9 * np.abs(Qc).max()
    # Gamma: x-dot = F x + B u with u held, from x(0)=0
    solx = solve_ivp(lambda t, x: (F @ x.reshape(n, -1) + B).ravel(), (0, dt), np.zeros(B.size),
                     rtol=1e-12, atol=1e-14, method="DOP853")
    assert np.abs(d.Gamma[0] - solx.y[:, -1].reshape(B.shape)).max() < 1e-10
    # Phi: the state ODE from the identity
    solp = solve_ivp(lambda t, x: (F @ x.reshape(n, n)).ravel(), (0, dt), np.eye(n).ravel(),
                     rtol=1e-12, atol=1e-14, method="DOP853")
    assert np.abs(d.Phi[0] - solp.y[:, -1].reshape(n, n)).max() < 1e-10


def test_gauss_markov_closed_form():
    """First-order Gauss-Markov x' = -x/tau + w, E[w w] = q: Qd = q tau / 2 (1 - exp(-2 dt / tau))."""
    tau, q, dt = 300.0, 2.0e-3, 10.0
    d = van_loan(np.array([[-1 / tau]]), dt, Qc=np.array([[q]]))
    assert d.Phi[0, 0, 0] == pytest.approx(np.exp(-dt / tau), rel=1e-14)
    assert d.Qd[0, 0, 0] == pytest.approx(q * tau / 2 * (1 - np.exp(-2 * dt / tau)), rel=1e-12)


def test_random_walk_into_integrator_closed_form():
    """White noise q into a double integrator: Qd = q [[dt^3/3, dt^2/2], [dt^2/2, dt]]."""
    q, dt = 0.5, 3.0
    d = van_loan(np.array([[0.0, 1.0], [0.0, 0.0]]), dt, Qc=np.diag([0.0, q]))
    ref = q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    assert np.abs(d.Qd[0] - ref).max() < 1e-13


def test_semigroup_identity():
    """Two half steps compose to one step: Phi = Phi_h^2, Qd = Phi_h Qd_h Phi_h^T + Qd_h."""
    rng = np.random.default_rng(5)
    F, B, Qc = _random_model(rng, n=9)
    full = van_loan(F, 2.0, B=B, Qc=Qc)
    half = van_loan(F, 1.0, B=B, Qc=Qc)
    Ph, Qh, Gh = half.Phi[0], half.Qd[0], half.Gamma[0]
    assert np.abs(full.Phi[0] - Ph @ Ph).max() < 1e-12
    assert np.abs(full.Qd[0] - (Ph @ Qh @ Ph.T + Qh)).max() < 1e-11
    assert np.abs(full.Gamma[0] - (Ph @ Gh + Gh)).max() < 1e-12
    # symmetric and PSD
    assert np.array_equal(full.Qd[0], full.Qd[0].T)
    assert np.linalg.eigvalsh(full.Qd[0]).min() > -1e-12


def test_batched_equals_one_by_one_and_unique_reduction():
    rng = np.random.default_rng(7)
    Fs = np.stack([_random_model(rng)[0] for _ in range(4)])
    B = rng.normal(size=(6, 2))
    Fstack = Fs[[0, 1, 1, 2, 3, 0, 0]]
    d = van_loan(Fstack, 0.5, B=B, Qc=np.eye(6))
    assert d.n_expm == 2 * 4  # 4 unique steps, each one block for Qd and one for Gamma
    # bit for bit, on this machine: a repeat is a copy of its step's one evaluation, and the
    # batch does each step's arithmetic as a single step would (the design's promise; another
    # machine's numbers are never compared here)
    for k, i in enumerate([0, 1, 1, 2, 3, 0, 0]):
        one = van_loan(Fs[i], 0.5, B=B, Qc=np.eye(6))
        assert np.array_equal(d.Phi[k], one.Phi[0])
        assert np.array_equal(d.Qd[k], one.Qd[0])
    const = van_loan(np.broadcast_to(Fs[0], (1000, 6, 6)), 0.1)
    assert const.n_expm == 1 and const.Phi.shape == (1000, 6, 6)


def test_bad_input():
    with pytest.raises(CovanaValueError, match="dt_s"):
        van_loan(np.eye(2), -1.0)
    with pytest.raises(CovanaValueError, match="F: expected square"):
        van_loan(np.ones((3, 2)), 1.0)
    with pytest.raises(CovanaValueError, match="B: expected 2 rows"):
        van_loan(np.eye(2), 1.0, B=np.ones((3, 1)))


# --------------------------------------------------------------------------------------------
# the batched series against scipy's expm of the Van Loan blocks (the former method)

def _rel(a, b):
    """Largest per-step error relative to the step's largest element."""
    a, b = np.asarray(a), np.asarray(b)
    return float((np.abs(a - b).max(axis=(1, 2)) / np.abs(b).max(axis=(1, 2))).max())


def _random_stack(rng, K, n, m, norms):
    """K random steps with ||F||_1 spread over ``norms`` (dt = 1), PSD Qc, B."""
    F = rng.normal(size=(K, n, n))
    F *= (np.resize(norms, K) / np.abs(F).sum(axis=1).max(axis=1))[:, None, None]
    B = rng.normal(size=(K, n, m))
    L = rng.normal(size=(K, n, n))
    return F, B, L @ np.swapaxes(L, 1, 2)


@pytest.mark.parametrize("n", [1, 4, 10, 13])
def test_series_matches_scipy_van_loan_blocks(n):
    rng = np.random.default_rng(11 + n)
    norms = np.geomspace(1e-6, 5.0, 25)
    F, B, Qc = _random_stack(rng, 100, n, 3, norms)
    for kw in ({}, {"B": B}, {"Qc": Qc}, {"B": B, "Qc": Qc}, {"B": B[0], "Qc": Qc[0]}):
        new, old = van_loan(F, 1.0, **kw), _van_loan_scipy(F, 1.0, **kw)
        assert new.n_expm == old.n_expm
        assert _rel(new.Phi, old.Phi) < 1e-13
        if "B" in kw:
            assert _rel(new.Gamma, old.Gamma) < 1e-13
        if "Qc" in kw:
            assert _rel(new.Qd, old.Qd) < 1e-13
            assert np.array_equal(new.Qd, np.swapaxes(new.Qd, 1, 2))


def test_series_with_identity_input_and_step_lengths():
    """The propagation's call: B = I broadcast (Gamma = Psi), step lengths per step."""
    rng = np.random.default_rng(3)
    F = rng.normal(scale=2.0, size=(50, 10, 10))
    dt = rng.uniform(1e-4, 1.0, size=50)
    I = np.broadcast_to(np.eye(10), F.shape)
    new, old = van_loan(F, dt, B=I), _van_loan_scipy(F, dt, B=I)
    assert _rel(new.Phi, old.Phi) < 1e-13
    assert _rel(new.Gamma, old.Gamma) < 1e-13


def _ins_like(rng, K, dt=0.01):
    """Nearly nilpotent INS-like error dynamics (position, velocity, attitude, baro)."""
    F = np.zeros((K, 13, 13))
    g, R = 9.8, 6.4e6
    F[:, 0:3, 3:6] = np.eye(3)  # position <- velocity
    F[:, 3:6, 0:3] = np.diag([-1, -1, 2]) * g / R  # Schuler, vertical instability
    f = rng.normal(scale=[1.0, 1.0, 0.3], size=(K, 3)) + [0, 0, -g]  # specific force
    F[:, 3, 7], F[:, 3, 8] = -f[:, 2], f[:, 1]
    F[:, 4, 6], F[:, 4, 8] = f[:, 2], -f[:, 0]
    F[:, 5, 6], F[:, 5, 7] = -f[:, 1], f[:, 0]
    F[:, 6:9, 3:6] = rng.normal(scale=1 / R, size=(K, 3, 3))
    F[:, 6:9, 6:9] = rng.normal(scale=7e-5, size=(K, 3, 3))
    F[:, 5, 9], F[:, 9, 2] = -1e-2, 3e-2  # baro loop
    F[:, 3:6, 10:13] = np.eye(3)  # accelerometer Gauss-Markov states
    F[:, 10:13, 10:13] = -np.eye(3) / 300.0
    Qc = np.zeros((K, 13, 13))
    Qc[:, 10:13, 10:13] = np.eye(3) * 2 * (1e-3) ** 2 / 300
    G = rng.normal(scale=1e-4, size=(K, 13, 3))
    Qc[:, 3:9, 3:9] += (G @ np.swapaxes(G, 1, 2))[:, 3:9, 3:9]
    return F, np.full(K, dt), Qc


def test_ins_like_low_degrees_and_accuracy():
    rng = np.random.default_rng(17)
    F, dt, Qc = _ins_like(rng, 300)
    A = F * dt[:, None, None]
    A2 = A @ A
    s, q, m2, fb = _dz._plan(13, *(np.sqrt(np.einsum("kij,kij->k", X, X)) for X in (A, A2, A2 @ A)),
                             False, True)
    assert not fb.any() and not s.any()
    # degrees 5 and 7 here, against about 10 and 11 from bounds by ||X||^k alone
    assert q.max() <= 1 and m2.max() <= 8
    new, old = van_loan(F, dt, Qc=Qc), _van_loan_scipy(F, dt, Qc=Qc)
    assert _rel(new.Phi, old.Phi) < 1e-14
    assert _rel(new.Qd, old.Qd) < 1e-13


def test_truncation_below_tolerance(monkeypatch):
    """The degrees chosen change the result by round-off only against the highest degrees."""
    rng = np.random.default_rng(23)
    F, B, Qc = _random_stack(rng, 60, 8, 2, np.geomspace(1e-4, 3.0, 60))
    F[:20] = _ins_like(rng, 20)[0][:, :8, :8] * 0.05
    chosen = van_loan(F, 1.0, B=B, Qc=Qc)
    plan = _dz._plan

    def highest(*args):
        s, q, m2, fb = plan(*args)
        return s, np.full_like(q, _dz._QMAX), np.full_like(m2, _dz._MMAX), fb

    monkeypatch.setattr(_dz, "_plan", highest)
    full = van_loan(F, 1.0, B=B, Qc=Qc)
    assert _rel(chosen.Phi, full.Phi) < 4e-16 * 8
    assert _rel(chosen.Gamma, full.Gamma) < 4e-16 * 8
    assert _rel(chosen.Qd, full.Qd) < 4e-16 * 8


def test_doubling_identities():
    """Two half steps compose to one, over norms that take several scalings."""
    rng = np.random.default_rng(29)
    F, B, Qc = _random_stack(rng, 40, 7, 2, np.geomspace(1e-3, 8.0, 40))
    full, half = van_loan(F, 2.0, B=B, Qc=Qc), van_loan(F, 1.0, B=B, Qc=Qc)
    Ph, Gh, Qh = half.Phi, half.Gamma, half.Qd
    assert _rel(full.Phi, Ph @ Ph) < 1e-13
    assert _rel(full.Gamma, Gh + Ph @ Gh) < 1e-13
    assert _rel(full.Qd, Ph @ Qh @ np.swapaxes(Ph, 1, 2) + Qh) < 1e-13


def test_runs_and_repeats_mixed():
    """Runs of identical steps, repeats far apart and distinct steps: one evaluation per
    distinct step, each step bit for bit its own evaluation."""
    rng = np.random.default_rng(31)
    base, Bb, Qb = _random_stack(rng, 5, 6, 2, [0.01, 0.1, 0.5, 1.0, 3.0])
    pattern = [0, 0, 0, 1, 2, 2, 0, 3, 1, 1, 4, 0, 4, 4, 2]
    dt = np.array([0.5, 0.5, 0.5, 0.5, 0.5, 0.7, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5])
    F, B, Qc = base[pattern], Bb[pattern], Qb[pattern]
    d = van_loan(F, dt, B=B, Qc=Qc)
    distinct = {(p, t) for p, t in zip(pattern, dt)}
    assert d.n_expm == 2 * len(distinct)
    for k in range(len(pattern)):  # bit for bit on this machine, as in the test above
        one = van_loan(F[k], dt[k], B=B[k], Qc=Qc[k])
        assert np.array_equal(d.Phi[k], one.Phi[0])
        assert np.array_equal(d.Gamma[k], one.Gamma[0])
        assert np.array_equal(d.Qd[k], one.Qd[0])
    ref = _van_loan_scipy(F, dt, B=B, Qc=Qc)
    assert ref.n_expm == d.n_expm
    assert _rel(d.Phi, ref.Phi) < 1e-13 and _rel(d.Qd, ref.Qd) < 1e-13
    # shared Qc: steps differ by F and dt only
    assert van_loan(F, dt, Qc=Qb[0]).n_expm == len(distinct)


def test_unique_steps_survives_hash_collisions(monkeypatch):
    """With a hash that maps everything to one value the reduction stays exact."""
    monkeypatch.setattr(_dz, "_hash_coeffs", lambda width, which: np.zeros(width, dtype=np.uint64))
    rng = np.random.default_rng(37)
    rows = rng.normal(size=(6, 3, 3))
    pattern = [0, 1, 0, 2, 3, 1, 4, 5, 5, 2]
    X = rows[pattern]
    first, inverse = _dz._unique_steps(X, np.ones(len(pattern)))
    assert len(first) == 6
    assert np.array_equal(X[first][inverse], X)
    assert np.array_equal(first, np.sort(first))


def test_unique_steps_order_and_inverse():
    rng = np.random.default_rng(41)
    rows = rng.normal(size=(50, 4, 4))
    pattern = rng.integers(0, 50, size=2000)
    pattern[100:400] = 7  # a long run
    first, inverse = _dz._unique_steps(rows[pattern], np.ones(2000))
    assert len(first) == len(np.unique(pattern))
    assert np.array_equal(first, np.sort(first))  # numbered by first occurrence
    assert np.array_equal(rows[pattern][first][inverse], rows[pattern])


def test_large_norm_falls_back_to_scipy():
    rng = np.random.default_rng(43)
    F, B, Qc = _random_stack(rng, 6, 5, 2, [1.0, 1.0, 0.1, 1.0, 0.5, 1.0])
    F[1] = -2e3 * np.eye(5)  # stiff and stable: Phi underflows
    S = rng.normal(size=(5, 5))
    F[3] = 800.0 * (S - S.T)  # a fast rotation: Phi orthogonal
    F[5] += -3e3 * np.eye(5)
    big = np.linalg.norm(F, axis=(1, 2)) > _dz._FALLBACK_NORM
    assert np.array_equal(np.flatnonzero(big), [1, 3, 5])
    for kw in ({}, {"B": B}):
        new, old = van_loan(F, 1.0, **kw), _van_loan_scipy(F, 1.0, **kw)
        assert np.array_equal(new.Phi[big], old.Phi[big])  # scipy's own result
        assert _rel(new.Phi[~big], old.Phi[~big]) < 1e-13
        if kw:
            assert np.array_equal(new.Gamma[big], old.Gamma[big])
            assert _rel(new.Gamma[~big], old.Gamma[~big]) < 1e-13
        for k in range(6):  # the batch does not change any step
            one = van_loan(F[k], 1.0, **({"B": B[k]} if kw else {}))
            assert np.array_equal(new.Phi[k], one.Phi[0])
    np.testing.assert_allclose(van_loan(F[1], 1.0, B=np.eye(5)).Gamma[0], np.eye(5) / 2e3, rtol=1e-13)


def test_threads_do_not_change_results(monkeypatch):
    rng = np.random.default_rng(47)
    F, dt, Qc = _ins_like(rng, 3 * _dz._CHUNK + 17)
    one = []
    for threads in (1, 2):
        monkeypatch.setattr(_dz, "_THREADS", threads)
        one.append(van_loan(F, dt, Qc=Qc))
    assert np.array_equal(one[0].Phi, one[1].Phi) and np.array_equal(one[0].Qd, one[1].Qd)


def test_empty_stack():
    d = van_loan(np.zeros((0, 3, 3)), np.zeros(0), B=np.zeros((0, 3, 2)), Qc=np.eye(3))
    assert d.Phi.shape == (0, 3, 3) and d.Gamma.shape == (0, 3, 2) and d.Qd.shape == (0, 3, 3)
    assert d.n_expm == 0


def test_threads_change_nothing_but_are_checked():
    rng = np.random.default_rng(3)
    F = 0.3 * rng.standard_normal((2000, 6, 6))
    Qc = np.eye(6)
    one, two = van_loan(F, 0.5, Qc=Qc, threads=1), van_loan(F, 0.5, Qc=Qc, threads=2)
    assert np.array_equal(one.Phi, two.Phi) and np.array_equal(one.Qd, two.Qd)
    for bad in (0, -1, 1.5, True):
        with pytest.raises(CovanaValueError, match="threads"):
            van_loan(F, 0.5, threads=bad)
