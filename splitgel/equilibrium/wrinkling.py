"""Surface (wrinkling) instability of a swollen gel layer bonded to a rigid substrate.

The derivation is in docs/wrinkling.md; equation numbers below refer to it.  The layer
is bonded in the dry state with lateral stretches ``lam0`` (axes 1 and 3) and swells in
thickness only (axis 2, stretch ``lam``): the laterally constrained homogeneous state of
docs/model.md section 5.  At fixed bath mu and T the drained free energy
``W(F) = w(F, mu, T)`` governs static equilibria; linearising it about that state gives
the current incremental moduli (Eq. 3)

    a_ijkl = (Nv/J) d_ik b_jl + (Nv/J - g1) d_il d_jk + (g1 + J m2) d_ij d_kl,

``b = F F^T``, ``g1 = m1 - mu = -(Nv/J)(lam^2 - 1)`` (the free top face, Eq. 2).  A
plane-strain surface mode ``u = U exp(i k x1 + k s x2)`` of the half-space ``x2 < 0``
exists when the 2x2 traction determinant of its two decaying partial waves vanishes:
:func:`surface_determinant` (Eq. 9), real after division by ``s_b - s_a``.  Its first
root along the swelling path is the drained threshold (:func:`drained_threshold`).

The same code gives the incompressible (undrained) limit when the volumetric modulus
``J m2`` is replaced by a large ``bulk`` (Eq. 10): Biot's plane-strain value
``lam/lam0 = 1/z``, ``z^3 + z^2 + 3 z - 1 = 0``, 3.3830 (Eq. 11, :func:`biot_ratio`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ..material import law
from ..material.params import Gel

#: dry bonding stretch of the paper's dry samples (docs/model.md section 8)
DRY_STRETCH = 1.0001


@dataclass(frozen=True)
class Moduli:
    """The six in-plane current incremental moduli of an orthotropic pre-stretched state (Eq. 4).

    Indices: 1 lateral (along the substrate), 2 through the thickness (normal to the free face).
    """

    a1111: float
    a2222: float
    a1122: float
    a1212: float
    a2121: float
    a1221: float

    def tensor(self) -> np.ndarray:
        """The moduli as a (2, 2, 2, 2) array ``a[i, j, k, l]`` (0-based; zero where not listed)."""
        a = np.zeros((2, 2, 2, 2))
        a[0, 0, 0, 0], a[1, 1, 1, 1] = self.a1111, self.a2222
        a[0, 0, 1, 1] = a[1, 1, 0, 0] = self.a1122
        a[0, 1, 0, 1], a[1, 0, 1, 0] = self.a1212, self.a2121
        a[0, 1, 1, 0] = a[1, 0, 0, 1] = self.a1221
        return a


def layer_mu(gel: Gel, lam, T, lam0=DRY_STRETCH):
    """Bath mu of the bonded layer at thickness stretch ``lam`` (docs/model.md section 5; Eq. 2)."""
    J = lam0**2 * lam
    return gel.Nv / J * (lam**2 - 1.0) + law.m1(J, T, gel)


def incremental_moduli(gel: Gel, lam, T, lam0=DRY_STRETCH, bulk=None) -> Moduli:
    """Current incremental moduli of the drained gel in the bonded layer state (Eq. 3-4).

    Parameters
    ----------
    gel : Gel
    lam : float
        Thickness stretch from the dry state.
    T : float
        Temperature (K); moduli in kT/nu at this T.
    lam0 : float
        Lateral (bonding) stretch, in plane and out of plane.
    bulk : float, optional
        Replace the drained volumetric modulus ``J m2`` by this value (the incompressible
        limit for ``bulk -> inf``, Eq. 10); default: the drained gel.

    Returns
    -------
    Moduli
    """
    J = lam0**2 * lam
    G = gel.Nv / J
    g1 = -G * (lam**2 - 1.0)  # sigma_22 = 0 on the free face fixes mu - m1 (Eq. 2)
    Kv = J * float(law.m2(J, T, gel)) if bulk is None else float(bulk)
    return Moduli(a1111=G * (lam0**2 + 1.0) + Kv, a2222=G * (lam**2 + 1.0) + Kv, a1122=g1 + Kv,
                  a1212=G * lam**2, a2121=G * lam0**2, a1221=G - g1)


def characteristic_roots(a: Moduli) -> np.ndarray:
    """The two decay exponents ``s`` (Re s > 0) of the partial waves (Eq. 6), as complex numbers.

    ``a1212 a2222 s^4 + (delta^2 - a1212 a2121 - a1111 a2222) s^2 + a1111 a2121 = 0``,
    ``delta = a1122 + a1221``.
    """
    delta = a.a1122 + a.a1221
    x = np.roots([a.a1212 * a.a2222, delta**2 - a.a1212 * a.a2121 - a.a1111 * a.a2222, a.a1111 * a.a2121])
    s = np.sqrt(x.astype(complex))
    return np.where(s.real < 0, -s, s)


def surface_determinant(a: Moduli) -> float:
    """Real surface (secular) function of Eq. 9, made dimensionless; zero where a surface mode exists.

    The traction determinant of the two partial waves, divided by ``s_b - s_a`` and
    written with the symmetric functions ``s_a^2 + s_b^2`` and ``s_a s_b`` of the
    roots of Eq. 6, which are real: so the function is real whether the roots are
    real or complex conjugates.  Divided by ``a1111 a2222 a1212^2`` (positive in a
    strongly elliptic state), which changes no sign.
    """
    al, ga, b1, b2 = a.a1212, a.a2121, a.a1111, a.a2222
    c, d = a.a1122, a.a1221
    delta = c + d
    prod = b1 * ga / (al * b2)                              # s_a^2 s_b^2
    summ = (al * ga + b1 * b2 - delta**2) / (al * b2)       # s_a^2 + s_b^2
    r = math.sqrt(prod)                                     # s_a s_b (Re s > 0 for both)
    p0, p1 = -d * b1, -al * c
    q0, q1 = c * delta - b1 * b2, al * b2
    f = p0 * q0 + p1 * q1 * prod + p0 * q1 * (summ + r) - p1 * q0 * r
    return f / (b1 * b2 * al * al)


def strongly_elliptic(a: Moduli) -> bool:
    """Whether both partial waves decay (no root ``s^2`` on the closed negative real axis, Eq. 7)."""
    s = characteristic_roots(a)
    return bool(np.all(s.real > 1e-12))


@dataclass(frozen=True)
class Threshold:
    """The first surface instability on the swelling path of the bonded layer.

    Attributes
    ----------
    thickness_ratio : float
        Critical thickness over the bonded (mesh) thickness, ``lam / lam0``.
    lam : float
        Critical thickness stretch from the dry state.
    mu : float
        Bath chemical potential (kT) at it.
    J : float
        Swelling ratio at it.
    poisson : float
        Small-strain drained Poisson ratio ``l / (2 (l + G))`` at it, ``l = g1 + J m2``,
        ``G = Nv lam^2 / J`` (Eq. 12).
    """

    thickness_ratio: float
    lam: float
    mu: float
    J: float
    poisson: float

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def drained_poisson(gel: Gel, lam, T, lam0=DRY_STRETCH, bulk=None) -> float:
    """Small-strain Poisson ratio of Eq. 12 at the layer state (``l / (2 (l + G))``); ``bulk`` as in
    :func:`incremental_moduli`."""
    a = incremental_moduli(gel, lam, T, lam0, bulk=bulk)
    G = a.a1212
    lame = a.a1122
    return lame / (2.0 * (lame + G))


def _first_root(f, lo, hi, points):
    xs = np.geomspace(lo, hi, points)
    vals = np.array([f(x) for x in xs])
    idx = np.flatnonzero(np.sign(vals[:-1]) != np.sign(vals[1:]))
    if idx.size == 0:
        return None
    i = int(idx[0])
    return brentq(f, xs[i], xs[i + 1], xtol=1e-14, rtol=1e-15)


def drained_threshold(gel: Gel, T=297.0, lam0=DRY_STRETCH, lam_max=None, points=400, bulk=None) -> Threshold | None:
    """Thickness swelling ratio at which the drained half-space first admits a surface mode.

    Scans the swelling path ``lam`` from just above ``lam0`` (the dry bonded state) to
    ``lam_max`` (default: the state at mu = 0) for the first sign change of
    :func:`surface_determinant` and refines it with Brent's method.

    Parameters
    ----------
    gel : Gel
    T : float
        Temperature (K).
    lam0 : float
        Bonding (lateral) stretch from the dry state.
    lam_max : float, optional
        Largest thickness stretch scanned (default: the layer's state in pure water).
    points : int
        Scan points (geometric in ``lam``).
    bulk : float, optional
        Volumetric modulus in units of the current shear modulus ``Nv/J`` (the
        incompressible limit for large values); default: the drained gel.

    Returns
    -------
    Threshold or None
        None if no surface mode appears on the path.
    """
    if lam_max is None:
        # the layer state at mu = 0: layer_mu increases along the swelling path at this T
        lam_max = brentq(lambda x: layer_mu(gel, x, T, lam0), lam0 * (1 + 1e-9), 50.0, xtol=1e-14)

    def vol(lam):
        return None if bulk is None else bulk * gel.Nv / (lam0**2 * lam)

    def det(lam):
        return surface_determinant(incremental_moduli(gel, lam, T, lam0, bulk=vol(lam)))

    lam = _first_root(det, lam0 * (1 + 1e-6), lam_max, points)
    if lam is None:
        return None
    return Threshold(thickness_ratio=lam / lam0, lam=lam, mu=float(layer_mu(gel, lam, T, lam0)),
                     J=lam0**2 * lam, poisson=drained_poisson(gel, lam, T, lam0, bulk=vol(lam)))


def biot_ratio() -> float:
    """Biot's plane-strain surface-instability stretch ratio of the incompressible neo-Hookean half-space.

    ``lam2 / lam1 = 1/z`` with ``z`` the real root of ``z^3 + z^2 + 3 z - 1 = 0`` (Eq. 11): 3.3830.
    """
    return 1.0 / brentq(lambda z: z**3 + z**2 + 3 * z - 1, 0.1, 0.5, xtol=1e-15)
