"""The gel's constitutive law as pure vectorised functions (docs/model.md sections 2, 3, 6, 7b).

Each function names the paper's equation it implements (Ding et al. 2016, "Eq. n");
the ones without a number are derived in docs/model.md.

Every function takes stacked deformation gradients ``F`` of shape ``(3, 3, ...)``
(the trailing axes are anything: elements, quadrature points), the normalised
chemical potential ``mu`` and the temperature ``T`` (scalars or arrays that
broadcast against ``F[0, 0]``), and a :class:`~splitgel.material.params.Gel`.
Nothing here assembles or stores state.  Plane-strain and axisymmetric callers
build the full 3x3 ``F`` (out-of-plane stretch filled in) and use the same functions.

Units: stresses in kT/nu at the local T, mu in kT, the reference state is the
dry network (``J = det F > 1`` always: molecular incompressibility).
"""

from __future__ import annotations

import numpy as np

from .params import Gel


def cofactor(F):
    """Cofactor matrix ``cof F = det(F) F^{-T}`` of stacked 3x3 matrices."""
    c = np.empty_like(F, dtype=float)
    c[0, 0] = F[1, 1] * F[2, 2] - F[1, 2] * F[2, 1]
    c[0, 1] = F[1, 2] * F[2, 0] - F[1, 0] * F[2, 2]
    c[0, 2] = F[1, 0] * F[2, 1] - F[1, 1] * F[2, 0]
    c[1, 0] = F[0, 2] * F[2, 1] - F[0, 1] * F[2, 2]
    c[1, 1] = F[0, 0] * F[2, 2] - F[0, 2] * F[2, 0]
    c[1, 2] = F[0, 1] * F[2, 0] - F[0, 0] * F[2, 1]
    c[2, 0] = F[0, 1] * F[1, 2] - F[0, 2] * F[1, 1]
    c[2, 1] = F[0, 2] * F[1, 0] - F[0, 0] * F[1, 2]
    c[2, 2] = F[0, 0] * F[1, 1] - F[0, 1] * F[1, 0]
    return c


def det(F):
    """Determinant of stacked 3x3 matrices."""
    return (
        F[0, 0] * (F[1, 1] * F[2, 2] - F[1, 2] * F[2, 1])
        - F[0, 1] * (F[1, 0] * F[2, 2] - F[1, 2] * F[2, 0])
        + F[0, 2] * (F[1, 0] * F[2, 1] - F[1, 1] * F[2, 0])
    )


def kinematics(F):
    """``(I, J, H)`` with ``I = F:F``, ``J = det F`` and ``H = F^{-T}``."""
    J = det(F)
    H = cofactor(F) / J
    I = np.einsum("ij...,ij...->...", F, F)
    return I, J, H


def m1(J, T, gel: Gel):
    """Mixing part of the chemical potential, ``d(w_mix)/dJ`` (the bracket of paper Eq. 21).

    ``ln(1 - 1/J) + 1/J + (chi0 - chi1)/J^2 + 2 chi1/J^3``; tends to -inf as J -> 1.
    """
    J = np.asarray(J, dtype=float)
    c0, c1 = gel.chi0(T), gel.chi1(T)
    return np.log1p(-1.0 / J) + 1.0 / J + (c0 - c1) / J**2 + 2.0 * c1 / J**3


def m2(J, T, gel: Gel):
    """``d m1 / dJ = 1/(J^2 (J-1)) - 2 (chi0 - chi1)/J^3 - 6 chi1/J^4`` (docs/model.md section 2)."""
    J = np.asarray(J, dtype=float)
    c0, c1 = gel.chi0(T), gel.chi1(T)
    return 1.0 / (J**2 * (J - 1.0)) - 2.0 * (c0 - c1) / J**3 - 6.0 * c1 / J**4


def dm1_dT(J, gel: Gel):
    """``d m1 / dT`` at fixed J: ``(B0 - B1)/J^2 + 2 B1/J^3`` (docs/model.md section 2)."""
    J = np.asarray(J, dtype=float)
    return (gel.B0 - gel.B1) / J**2 + 2.0 * gel.B1 / J**3


def energy(F, mu, T, gel: Gel):
    """Free energy per dry volume ``w(F, mu, T)`` in kT/nu (network + mixing - mu (J-1)).

    Network part paper Eq. 17, mixing part Eq. 18 with chi of Eq. 19 and ``nu C = J - 1``
    (Eq. 14); docs/model.md section 2:

    .. math::

        w = \\frac{N\\nu}{2}(I - 3 - 2\\ln J) + (J-1)\\ln\\frac{J-1}{J}
            + \\chi_0\\frac{J-1}{J} + \\chi_1\\frac{J-1}{J^2} - \\mu (J-1)
    """
    I, J = np.einsum("ij...,ij...->...", F, F), det(F)
    c0, c1 = gel.chi0(T), gel.chi1(T)
    stretching = 0.5 * gel.Nv * (I - 3.0 - 2.0 * np.log(J))
    mixing = (J - 1.0) * np.log1p(-1.0 / J) + c0 * (J - 1.0) / J + c1 * (J - 1.0) / J**2
    return stretching + mixing - mu * (J - 1.0)


def nominal_stress(F, mu, T, gel: Gel):
    """First Piola stress ``S = Nv (F - H) + J (m1 - mu) H`` (paper Eqs. 21-22)."""
    _, J, H = kinematics(F)
    g1 = m1(J, T, gel) - mu
    return gel.Nv * (F - H) + (J * g1) * H


def cauchy_stress(F, mu, T, gel: Gel):
    """True stress ``sigma = (Nv/J)(F F^T - 1) + (m1 - mu) 1`` (paper Eq. 25)."""
    J = det(F)
    B = np.einsum("iK...,jK...->ij...", F, F)
    eye = np.eye(3).reshape((3, 3) + (1,) * (F.ndim - 2))
    g1 = m1(J, T, gel) - mu
    return (gel.Nv / J) * (B - eye) + g1 * eye


def tangent(F, mu, T, gel: Gel):
    """``A_iKjL = dS_iK / dF_jL``, shape ``(3, 3, 3, 3, ...)`` (not in the paper; docs/model.md section 3).

    ``Nv d_ij d_KL + (Nv - J g1) H_iL H_jK + J (g1 + J m2) H_iK H_jL``, ``g1 = m1 - mu``.
    """
    _, J, H = kinematics(F)
    g1 = m1(J, T, gel) - mu
    eye = np.eye(3)
    extra = (1,) * (F.ndim - 2)
    A = gel.Nv * np.einsum("ij,KL->iKjL", eye, eye).reshape((3, 3, 3, 3) + extra)
    A = A + (gel.Nv - J * g1) * np.einsum("iL...,jK...->iKjL...", H, H)
    A = A + (J * (g1 + J * m2(J, T, gel))) * np.einsum("iK...,jL...->iKjL...", H, H)
    return A


def mean_stress(F, mu, T, gel: Gel):
    """``sigma_m = tr(sigma)/3 = Nv/(3J) (I - 3) + m1 - mu`` (paper Eq. 26 solved for sigma_m)."""
    I, J = np.einsum("ij...,ij...->...", F, F), det(F)
    return gel.Nv / (3.0 * J) * (I - 3.0) + m1(J, T, gel) - mu


def von_mises(F, mu, T, gel: Gel):
    """Von Mises equivalent of the true stress of paper Eq. 25 (kT/nu)."""
    s = cauchy_stress(F, mu, T, gel)
    tr = s[0, 0] + s[1, 1] + s[2, 2]
    dev = s - tr / 3.0 * np.eye(3).reshape((3, 3) + (1,) * (F.ndim - 2))
    return np.sqrt(1.5 * np.einsum("ij...,ij...->...", dev, dev))


def isochoric_invariant(F):
    """``Ibar = I J^(-2/3)`` (defined with paper Eq. 42)."""
    I, J = np.einsum("ij...,ij...->...", F, F), det(F)
    return I * J ** (-2.0 / 3.0)


def local_mu(J, Ibar, sigma_m, T, gel: Gel):
    """Chemical potential implied by (J, Ibar, sigma_m) (paper Eq. 42).

    ``mu = Nv/(3J) (Ibar J^(2/3) - 3) + m1(J, T) - sigma_m``.
    """
    J = np.asarray(J, dtype=float)
    return gel.Nv / (3.0 * J) * (Ibar * J ** (2.0 / 3.0) - 3.0) + m1(J, T, gel) - sigma_m


def dmu_dJ(J, Ibar, T, gel: Gel):
    """``d mu/dJ`` at fixed (Ibar, sigma_m): ``m2 + Nv/J^2 - Nv Ibar / (9 J^(4/3))`` (from paper Eq. 42)."""
    J = np.asarray(J, dtype=float)
    return m2(J, T, gel) + gel.Nv / J**2 - gel.Nv * Ibar / (9.0 * J ** (4.0 / 3.0))


def capacity(J, Ibar, T, gel: Gel):
    """Fixed-stress capacity ``dJ/dmu`` at fixed (Ibar, sigma_m) (paper Eq. 52; docs/model.md section 6).

    Negative where the local relation is unstable (inside the spinodal).
    """
    return 1.0 / dmu_dJ(J, Ibar, T, gel)


def dJ_dIbar(J, Ibar, T, gel: Gel):
    """``dJ/dIbar = -(Nv / (3 J^(1/3))) dJ/dmu`` at fixed (mu, sigma_m) (paper Eq. 53)."""
    J = np.asarray(J, dtype=float)
    return -(gel.Nv / (3.0 * J ** (1.0 / 3.0))) * capacity(J, Ibar, T, gel)


def dJ_dsigma_m(J, Ibar, T, gel: Gel):
    """``dJ/dsigma_m = dJ/dmu`` at fixed (mu, Ibar) (paper Eq. 52)."""
    return capacity(J, Ibar, T, gel)


def dJ_dT(J, Ibar, T, gel: Gel):
    """``dJ/dT`` at fixed (mu, Ibar, sigma_m) (not in the paper; docs/model.md section 7b)."""
    return -dm1_dT(J, gel) * capacity(J, Ibar, T, gel)
