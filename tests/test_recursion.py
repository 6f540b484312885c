"""The compiled step recursions against their definitions, written as plain numpy loops."""

import numpy as np
import pytest

from covana.lincov.recursion import affine_recursion, shaped_covariance_recursion

K, N, R, P = 300, 10, 3, 7


@pytest.fixture(scope="module")
def steps():
    rng = np.random.default_rng(20261212)
    Phi = np.eye(N) + 0.05 * rng.standard_normal((K, N, N))
    D = rng.standard_normal((K, N, P))
    A = rng.standard_normal((K, N, N))
    Qd = 0.01 * A @ np.swapaxes(A, 1, 2)
    record = np.full(K, -1)
    at = np.array([0, 57, 123, K - 1])
    record[at] = np.arange(at.size)
    return rng, Phi, D, Qd, record, at


def test_affine_recursion(steps):
    """S <- Phi S + Psi <G b> with <G b> non-zero only in the rows ``gb_rows``."""
    rng, Phi, _, _, record, at = steps
    Psi = 0.1 * rng.standard_normal((K, N, N))
    gb_rows = np.array([0, 1, 2, 3, 4, 5, 8, 9])
    GB = np.zeros((K, N, P))
    GB[:, gb_rows] = rng.standard_normal((K, gb_rows.size, P))
    x0 = rng.standard_normal((N, P))
    x = x0.copy()
    out = np.zeros((at.size, N, P))
    affine_recursion(Phi, Psi, GB, gb_rows, x, record, out)
    ref, y = [], x0.copy()
    for k in range(K):
        y = Phi[k] @ y + Psi[k] @ GB[k]
        ref.append(y)
    assert np.allclose(out, np.array(ref)[at], rtol=1e-12, atol=1e-12 * np.abs(y).max())
    assert np.allclose(x, y, rtol=1e-12, atol=1e-12 * np.abs(y).max())


def test_input_rows_cover_every_input():
    """The rows the sensitivity kernel reads of <G b> hold every non-zero of G."""
    from covana.lincov.error_model import G_matrix
    from covana.nav.frames import euler_to_dcm
    from covana.lincov.propagate import _input_rows
    from covana.nav.strapdown import BaroLoop

    rng = np.random.default_rng(7)
    for baro in (None, BaroLoop.from_time_constant(100.0, lat_rad=0.6)):
        rows = _input_rows(baro)
        G = G_matrix(euler_to_dcm(rng.uniform(-3, 3, (50, 3))), baro=baro)
        others = np.setdiff1d(np.arange(G.shape[1]), rows)
        assert np.all(G[:, others] == 0.0)
        assert np.all(np.any(G[:, rows] != 0.0, axis=(0, 2)))


def test_white_covariance_recursion(steps):
    _, Phi, _, Qd, record, at = steps
    Pxx = np.eye(N)
    out = np.zeros((at.size, N, N))
    # white noise: the block recursion with no filter states (r = 0)
    shaped_covariance_recursion(Phi, np.empty((K, N, 0)), np.ones(K), Qd, np.empty((K, N, 0)), np.empty((K, 0)),
                                Pxx, np.empty((N, 0)), np.empty(0), record, out)
    ref, Pr = [], np.eye(N)
    for k in range(K):
        Pr = Phi[k] @ Pr @ Phi[k].T + Qd[k]
        ref.append(Pr)
    scale = np.abs(Pr).max()
    assert np.allclose(out, np.array(ref)[at], rtol=1e-12, atol=1e-12 * scale)
    assert np.array_equal(out, np.swapaxes(out, 1, 2))  # formed on one triangle


def test_shaped_covariance_recursion_is_the_augmented_congruence(steps):
    """The block recursion equals P_a <- Phi_a P_a Phi_a^T + Qd_a with the augmented
    Phi_a = [[Phi, Gamma], [0, alpha I]] written out in full."""
    rng, Phi, _, Qd, record, at = steps
    Gamma = 0.1 * rng.standard_normal((K, N, R))
    alpha = np.exp(-rng.uniform(0.0, 0.1, K))
    # an augmented noise covariance with a diagonal filter block: a Gram matrix, made so
    B = rng.standard_normal((K, N + R, N + R))
    Qa = 0.01 * B @ np.swapaxes(B, 1, 2)
    Qee = np.einsum("kii->ki", Qa[:, N:, N:]).copy()
    Qa[:, N:, N:] = 0.0
    Qa[:, N + np.arange(R), N + np.arange(R)] = Qee
    Pa = np.zeros((N + R, N + R))
    Pa[N + np.arange(R), N + np.arange(R)] = [1.0, 2.0, 3.0]
    Pxx, Pxe, Pee = Pa[:N, :N].copy(), Pa[:N, N:].copy(), np.diagonal(Pa[N:, N:]).copy()
    out = np.zeros((at.size, N, N))
    shaped_covariance_recursion(Phi, Gamma, alpha, np.ascontiguousarray(Qa[:, :N, :N]),
                                np.ascontiguousarray(Qa[:, :N, N:]), Qee, Pxx, Pxe, Pee, record, out)
    ref = []
    for k in range(K):
        Ph = np.zeros((N + R, N + R))
        Ph[:N, :N] = Phi[k]
        Ph[:N, N:] = Gamma[k]
        Ph[N:, N:] = alpha[k] * np.eye(R)
        Pa = Ph @ Pa @ Ph.T + Qa[k]
        ref.append(Pa[:N, :N])
    scale = np.abs(Pa).max()
    assert np.allclose(out, np.array(ref)[at], rtol=1e-12, atol=1e-12 * scale)
    assert np.allclose(Pxe, Pa[:N, N:], rtol=1e-12, atol=1e-12 * scale)
    assert np.allclose(Pee, np.diagonal(Pa[N:, N:]), rtol=1e-12)
    assert np.array_equal(out, np.swapaxes(out, 1, 2))


def test_affine_history():
    """out[k + 1] = A out[k] + b, one constant map (the sensitivities of a history at rest)."""
    from covana.lincov.recursion import affine_history

    rng = np.random.default_rng(17)
    A = np.eye(N) + 0.05 * rng.standard_normal((N, N))
    b = rng.standard_normal((N, P))
    out = np.empty((K + 1, N, P))
    out[0] = rng.standard_normal((N, P))
    want = [out[0].copy()]
    for _ in range(K):
        want.append(A @ want[-1] + b)
    affine_history(A, b, out)
    np.testing.assert_allclose(out, np.array(want), rtol=1e-12, atol=1e-12 * np.abs(want).max())  # same sums


def test_congruence_history():
    """out[k + 1] = Phi out[k] Phi^T + Phi E[k] + (Phi E[k])^T + D[k], exactly symmetric."""
    from covana.lincov.recursion import congruence_history

    rng = np.random.default_rng(18)
    Phi = np.eye(N) + 0.05 * rng.standard_normal((N, N))
    E = rng.standard_normal((K, N, N))
    A = rng.standard_normal((K, N, N))
    D = A @ np.swapaxes(A, 1, 2)
    out = np.empty((K + 1, N, N))
    out[0] = D[0]
    want = [D[0]]
    for k in range(K):
        X = Phi @ E[k]
        want.append(Phi @ want[-1] @ Phi.T + X + X.T + D[k])
    congruence_history(Phi, E, D, out)
    want = np.array(want)
    np.testing.assert_allclose(out, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())  # same sums, other order
    assert np.array_equal(out, np.swapaxes(out, 1, 2))
