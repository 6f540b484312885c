"""CEP50 against closed forms and an independent 2-D integration.

Truth: for a circular normal error (sigma s per axis) the radius is Rayleigh
distributed, P(r) = 1 - exp(-r^2 / (2 s^2)), so CEP50 = s sqrt(2 ln 2) = 1.17741 s; for
a one-dimensional error (s2 = 0) CEP50 = 0.67449 s1 (the normal's quartile).  For an
ellipse, P(inside r) is integrated here in polar coordinates with scipy's quad over the
angle of the Rayleigh-like radial integral (not covana's Gauss-Legendre rule), and the
radius found by brentq.  Tolerance 1e-6 relative there (the polar reference loses
digits for thin ellipses).

Thin ellipses and other probabilities are held to 1e-9 of s1 (issue 17: covana's own
rule must be that good at every ratio) against references written here:
* the circle, p = 1 - exp(-r^2 / (2 s^2)) (scipy.stats.rayleigh), and the 1-D limit,
  r = s1 Phi^-1((1 + p) / 2);
* any ratio k = s2 / s1 > 1e-3: P(r) = P(|x| < r) - 2 int_0^r phi_1(x) erfc(sqrt(r^2 - x^2) / (sqrt(2) s2)) dx,
  integrated by quad with the erfc's layer of width s2^2 / r at x = r as its own
  sub-interval, and solved by brentq;
* k <= 1e-3 (the layer is too thin for quad), the leading term of that same
  integral: the layer is at x = r - e with sqrt(r^2 - x^2) = sqrt(2 r e), so the deficit
  is 2 phi_1(r) int_0^inf erfc(sqrt(r e) / s2) de = phi_1(r) s2^2 / r, with relative error
  O((s2 / r)^2) (below 1e-5 at k = 1e-3, which moves r by < 1e-11 s1);
* a brute-force sum over a fine polar grid for a few ratios (the Rayleigh-like radial
  integral closed, the angle summed on 20000 points).
"""

import numpy as np
import pytest
from scipy import integrate, optimize, special, stats

from covana.lincov.propagate import analyse
from covana.lincov.stats import cep
from covana.nav.trajectory import scenario
from covana.sensors.catalogue import load_sensor


def p_inside(r, s1, s2):
    """P(x^2 + y^2 <= r^2) for x ~ N(0, s1^2), y ~ N(0, s2^2): for each direction t the
    squared radius scale is q(t) = cos^2 t / s1^2 + sin^2 t / s2^2, and
    int_0^r exp(-rho^2 q / 2) rho drho = (1 - exp(-r^2 q / 2)) / q."""
    def f(t):
        q = np.cos(t) ** 2 / s1**2 + np.sin(t) ** 2 / s2**2
        return (1.0 - np.exp(-0.5 * r * r * q)) / q

    # the integrand has the symmetry of the ellipse: one quadrant, which ends at its peak
    val, _ = integrate.quad(f, 0.0, 0.5 * np.pi, epsabs=0, epsrel=1e-11, limit=500)
    return 4.0 * val / (2.0 * np.pi * s1 * s2)


def cep_truth(s1, s2):
    return optimize.brentq(lambda r: p_inside(r, s1, s2) - 0.5, 1e-9 * s1, 10.0 * s1, xtol=1e-14 * s1)


def test_circular_and_one_dimensional_closed_forms():
    s = 37.0
    assert cep(np.diag([s * s, s * s]))[()] == pytest.approx(s * np.sqrt(2 * np.log(2)), rel=1e-9)
    assert cep(np.diag([s * s, 0.0]))[()] == pytest.approx(s * special.ndtri(0.75), rel=1e-9)
    assert cep_truth(s, s) == pytest.approx(s * np.sqrt(2 * np.log(2)), rel=1e-9)  # the truth's own check


@pytest.mark.parametrize("ratio", [1.0, 0.8, 0.5, 0.2, 0.05])
@pytest.mark.parametrize("angle_deg", [0.0, 30.0])
def test_elliptical_errors(ratio, angle_deg):
    s1, s2 = 120.0, 120.0 * ratio
    a = np.radians(angle_deg)
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    C = R @ np.diag([s1**2, s2**2]) @ R.T
    assert cep(C)[()] == pytest.approx(cep_truth(s1, s2), rel=1e-6)


def test_the_analysis_cep_is_that_of_its_horizontal_covariance():
    a = analyse(scenario("flight"), load_sensor("fog-910"), times_s=[300.0, 600.0])
    P = a.covariance()
    Y = np.einsum("tqn,tnm,trm->tqr", a.H[:, 0:2], P, a.H[:, 0:2])
    s = a.sigma()
    for t in range(2):
        ev = np.linalg.eigvalsh(Y[t])
        assert s.cep50_m.iloc[t] == pytest.approx(cep_truth(np.sqrt(ev[1]), np.sqrt(ev[0])), rel=1e-6)


def p_inside_layer(r, s1, s2):
    """P(x^2 + y^2 <= r^2) as P(|x| < r) minus the erfc deficit (module docstring)."""
    phi = lambda x: np.exp(-0.5 * (x / s1) ** 2) / (np.sqrt(2 * np.pi) * s1)  # noqa: E731
    g = lambda x: phi(x) * special.erfc(np.sqrt(max(r * r - x * x, 0.0)) / (np.sqrt(2) * s2))  # noqa: E731
    w = min(r, 60.0 * s2 * s2 / r + 8.0 * s2)  # the layer where erfc is not negligible
    a = integrate.quad(g, 0.0, r - w, epsabs=0, epsrel=1e-12, limit=200)[0] if r > w else 0.0
    b = integrate.quad(g, r - w, r, epsabs=0, epsrel=1e-12, limit=200)[0]
    return special.erf(r / (np.sqrt(2) * s1)) - 2.0 * (a + b)


def radius_truth(s1, s2, p):
    if s2 / s1 <= 1e-3:
        phi = lambda x: np.exp(-0.5 * (x / s1) ** 2) / (np.sqrt(2 * np.pi) * s1)  # noqa: E731
        f = lambda r: special.erf(r / (np.sqrt(2) * s1)) - phi(r) * s2 * s2 / r - p  # noqa: E731
    else:
        f = lambda r: p_inside_layer(r, s1, s2) - p  # noqa: E731
    return optimize.brentq(f, 1e-6 * s1, 12.0 * s1, xtol=1e-15 * s1, rtol=1e-15)


@pytest.mark.parametrize("p", [0.01, 0.5, 0.95, 0.999])
def test_circle_and_line_to_1e_9(p):
    s = 37.0
    assert abs(cep(np.diag([s * s, s * s]), p)[()] - s * stats.rayleigh.ppf(p)) < 1e-9 * s
    assert abs(cep(np.diag([s * s, 0.0]), p)[()] - s * special.ndtri(0.5 * (1 + p))) < 1e-9 * s


@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")  # quad's round-off notes at k = 3e-3
@pytest.mark.parametrize("p", [0.1, 0.5, 0.95, 0.999])
@pytest.mark.parametrize("ratio", [0.7, 0.3, 0.1, 0.03, 0.01, 3e-3, 1e-3, 3e-4, 1e-4, 1e-6])
def test_every_axis_ratio_to_1e_9(ratio, p):
    """Thin ellipses too: the 128-node rule this replaced erred by up to 9e-8 s1 at
    k = 1e-3, p = 0.999 (and 1e-8 at p = 0.5, k = 3e-4)."""
    s1 = 250.0
    if ratio >= 0.01 or ratio * s1 < 0.1 * radius_truth(s1, 0.0, p):  # the references' ranges
        truth = radius_truth(s1, ratio * s1, p)
        C = np.diag([ratio**2 * s1**2, s1**2])  # the major axis east
        assert abs(cep(C, p)[()] - truth) < 1e-9 * s1


@pytest.mark.parametrize("ratio", [0.6, 0.15, 0.02])
def test_brute_force_polar_grid(ratio):
    """A fine grid sum of the closed radial integral over the angle (independent of
    quad): P(r) = (1 / (2 pi s1 s2)) sum_t (1 - exp(-r^2 q(t) / 2)) / q(t) dt on 20000
    angles (the periodic trapezoid rule, exact to round-off for this smooth integrand)."""
    s1, s2 = 3.0, 3.0 * ratio
    t = np.linspace(0.0, 2 * np.pi, 20000, endpoint=False)
    q = np.cos(t) ** 2 / s1**2 + np.sin(t) ** 2 / s2**2

    def prob(r):
        return np.mean((1.0 - np.exp(-0.5 * r * r * q)) / q) / (s1 * s2)

    for p in (0.5, 0.95):
        truth = optimize.brentq(lambda r: prob(r) - p, 1e-6, 40.0, xtol=1e-15, rtol=1e-15)
        assert abs(cep(np.diag([s1**2, s2**2]), p)[()] - truth) < 1e-9 * s1


def test_a_batch_is_its_elements_and_keeps_its_shape():
    rng = np.random.default_rng(17)
    L = rng.normal(size=(4, 3, 2, 2)) * np.array([1.0, 1e-3])[None, None, None, :]
    C = L @ np.swapaxes(L, -1, -2) * 1e4
    C[0, 0] = 0.0  # no error: radius 0
    got = cep(C, 0.95)
    assert got.shape == (4, 3)
    assert got[0, 0] == 0.0
    for i in range(4):
        for j in range(3):
            assert got[i, j] == pytest.approx(cep(C[i, j], 0.95)[()], rel=1e-12)  # same rule elementwise
