"""The material law against finite differences of itself and exact identities."""

import numpy as np
import pytest

from splitgel.material import Gel, law

GEL = Gel(Nv=0.01)
rng = np.random.default_rng(12345)


def random_F(n):
    """Random deformation gradients well away from the dry state (J between ~2 and ~30)."""
    base = rng.uniform(1.3, 3.0, size=(n, 3))
    F = np.zeros((3, 3, n))
    for k in range(3):
        F[k, k] = base[:, k]
    F += rng.uniform(-0.3, 0.3, size=(3, 3, n))
    assert np.all(law.det(F) > 1.5)
    return F


@pytest.mark.parametrize("T,mu", [(283.0, 0.0), (303.0, -0.02), (310.0, 0.01)])
def test_nominal_stress_is_energy_gradient(T, mu):
    F = random_F(20)
    S = law.nominal_stress(F, mu, T, GEL)
    h = 1e-6
    for j in range(3):
        for L in range(3):
            dF = np.zeros_like(F)
            dF[j, L] = h
            fd = (law.energy(F + dF, mu, T, GEL) - law.energy(F - dF, mu, T, GEL)) / (2 * h)
            np.testing.assert_allclose(S[j, L], fd, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("T,mu", [(283.0, 0.0), (303.0, -0.02)])
def test_tangent_is_stress_gradient(T, mu):
    F = random_F(20)
    A = law.tangent(F, mu, T, GEL)
    h = 1e-6
    for j in range(3):
        for L in range(3):
            dF = np.zeros_like(F)
            dF[j, L] = h
            fd = (law.nominal_stress(F + dF, mu, T, GEL) - law.nominal_stress(F - dF, mu, T, GEL)) / (2 * h)
            np.testing.assert_allclose(A[:, :, j, L], fd, rtol=1e-6, atol=1e-9)


def test_tangent_has_major_symmetry():
    F = random_F(10)
    A = law.tangent(F, -0.01, 300.0, GEL)
    np.testing.assert_allclose(A, np.transpose(A, (2, 3, 0, 1, 4)), atol=1e-14)


def test_cauchy_is_push_forward_of_nominal():
    F = random_F(30)
    S = law.nominal_stress(F, -0.01, 295.0, GEL)
    sigma = np.einsum("iK...,jK...->ij...", S, F) / law.det(F)
    np.testing.assert_allclose(law.cauchy_stress(F, -0.01, 295.0, GEL), sigma, rtol=1e-12, atol=1e-14)


def test_mean_stress_and_local_mu_are_inverse():
    F = random_F(30)
    mu, T = -0.013, 301.0
    sm = law.mean_stress(F, mu, T, GEL)
    sigma = law.cauchy_stress(F, mu, T, GEL)
    np.testing.assert_allclose(sm, np.trace(sigma) / 3.0, rtol=1e-12, atol=1e-15)
    J, Ibar = law.det(F), law.isochoric_invariant(F)
    np.testing.assert_allclose(law.local_mu(J, Ibar, sm, T, GEL), mu, atol=1e-13)


def test_m2_is_derivative_of_m1():
    J = np.linspace(1.05, 40.0, 200)
    h = 1e-6 * J
    fd = (law.m1(J + h, 300.0, GEL) - law.m1(J - h, 300.0, GEL)) / (2 * h)
    np.testing.assert_allclose(law.m2(J, 300.0, GEL), fd, rtol=1e-6)


def test_capacity_closed_forms_agree():
    """docs/model.md (section 6) gives dJ/dmu twice: as a polynomial ratio and as 1/(m2 + ...)."""
    J = np.linspace(1.1, 30, 50)[:, None]
    Ibar = np.array([3.0, 3.2, 4.5])[None, :]
    T = 297.0
    c0, c1, Nv = GEL.chi0(T), GEL.chi1(T), GEL.Nv
    den = (Nv * Ibar * (1 - J) * J ** (8 / 3) + 9 * Nv * J**3 + 9 * ((1 - Nv) + 2 * (c1 - c0)) * J**2
           + 18 * (c0 - 4 * c1) * J + 54 * c1)
    poly = 9 * J**4 * (J - 1) / den
    np.testing.assert_allclose(law.capacity(J, Ibar, T, GEL), poly, rtol=1e-9)


@pytest.mark.parametrize("T", [283.0, 300.0, 308.0])
def test_capacity_and_couplings_against_finite_differences_of_local_relation(T):
    J0 = np.array([1.6, 3.0, 8.0, 25.0])
    Ibar0 = np.array([3.0, 3.1, 3.6, 5.0])
    sm0 = np.array([0.0, 0.002, -0.01, 0.004])
    mu0 = law.local_mu(J0, Ibar0, sm0, T, GEL)

    from scipy.optimize import brentq

    def J_of(mu, Ibar, sm, TT):
        return np.array([
            brentq(lambda j, Ib=Ib, s=s, TT=TT, m=m: law.local_mu(j, Ib, s, TT, GEL) - m, Jk * 0.99, Jk * 1.01,
                   xtol=1e-14, rtol=1e-15)
            for m, Ib, s, TT, Jk in zip(mu, Ibar, sm, np.broadcast_to(TT, J0.shape), J0)
        ])

    # steps that move J by ~1e-6 relative, whatever the local stiffness
    h = 1e-6 * J0 * np.abs(law.dmu_dJ(J0, Ibar0, T, GEL))
    fd_mu = (J_of(mu0 + h, Ibar0, sm0, T) - J_of(mu0 - h, Ibar0, sm0, T)) / (2 * h)
    np.testing.assert_allclose(law.capacity(J0, Ibar0, T, GEL), fd_mu, rtol=1e-5)
    fd_I = (J_of(mu0, Ibar0 + h, sm0, T) - J_of(mu0, Ibar0 - h, sm0, T)) / (2 * h)
    np.testing.assert_allclose(law.dJ_dIbar(J0, Ibar0, T, GEL), fd_I, rtol=1e-5)
    fd_s = (J_of(mu0, Ibar0, sm0 + h, T) - J_of(mu0, Ibar0, sm0 - h, T)) / (2 * h)
    np.testing.assert_allclose(law.dJ_dsigma_m(J0, Ibar0, T, GEL), fd_s, rtol=1e-5)
    hT = h / np.abs(law.dm1_dT(J0, GEL))
    fd_T = (J_of(mu0, Ibar0, sm0, T + hT) - J_of(mu0, Ibar0, sm0, T - hT)) / (2 * hT)
    np.testing.assert_allclose(law.dJ_dT(J0, Ibar0, T, GEL), fd_T, rtol=1e-5)


def test_stress_free_at_free_swelling_equilibrium():
    """At the free-swelling state of docs/model.md section 5 (303 K, mu = 0) S vanishes."""
    lam = 2.200703
    F = lam * np.eye(3)[:, :, None]
    S = law.nominal_stress(F, 0.0, 303.0, GEL)
    assert np.max(np.abs(S)) < 1e-7


def test_presets_and_validation():
    assert Gel.preset("B03").Nv == 0.01 and Gel.preset("B07").D == 7e-8
    with pytest.raises(ValueError, match="unknown gel preset"):
        Gel.preset("B99")
    with pytest.raises(ValueError, match="Nv must be"):
        Gel(Nv=0.0)
    with pytest.raises(ValueError, match="D must be"):
        Gel(D=-1.0)


def test_thermal_mixture():
    from splitgel.material import WATER_AND_PNIPAM as ph
    assert ph.conductivity(1.0, 300.0) == pytest.approx(2.0)
    # water at 300 K: about 0.61 W/(m K)
    assert ph.conductivity(0.0, 300.0) == pytest.approx(-1.05e-5 * 9e4 + 7.98e-3 * 300 - 0.838)
    assert ph.volumetric_heat_capacity(0.0) == pytest.approx(4.2e6)
