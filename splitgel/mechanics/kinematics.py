"""The discrete gradient operator of each kinematic kind.

For total-Lagrangian mechanics everything that depends on the mesh only is
computed once: the operator ``B`` maps an element's displacement dofs to the
entries of ``grad u`` (extended to 3x3) at every quadrature point.  Only the
entries that can be non-zero are kept, as a list of index pairs ``(i, K)``:

- ``"3d"``: all nine ``du_i/dX_K``;
- ``"plane_strain"``: the four in-plane ones, ``F'_33 = 1`` (so ``F_33 = l3``);
- ``"axisymmetric"``: the four in-plane ones (x = r, y = z) and the hoop entry
  ``F'_tt - 1 = u_r / R``.

``B`` has shape ``(nel, nqp, npairs, nvec)`` with local vector dofs ordered
``a * dim + c`` (scalar basis function a, component c), the ordering of
``skfem.ElementVector``, so that ``K_e = B^T D B`` is a batched matrix product.
"""

from __future__ import annotations

import numpy as np

KINDS = ("3d", "plane_strain", "axisymmetric")


def pairs(kind: str, dim: int):
    """Index pairs ``(i, K)`` of the 3x3 displacement gradient that vary."""
    plane = [(i, K) for i in range(dim) for K in range(dim)]
    return plane + [(2, 2)] if kind == "axisymmetric" else plane


def gradient_operator(sbasis, kind: str):
    """``B`` of shape ``(nel, nqp, npairs, nvec)`` and the integration weights.

    Parameters
    ----------
    sbasis : skfem.CellBasis
        Scalar basis (one component); vector dofs are ``dim * s + c``.
    kind : str
        One of :data:`KINDS`.

    Returns
    -------
    B : ndarray
    dx : ndarray, (nel, nqp)
        Weights of the mesh-volume integral; axisymmetric weights carry the
        radius R (the common factor 2 pi is left out everywhere).
    """
    dim = sbasis.mesh.dim()
    nb = sbasis.Nbfun
    nel, nqp = sbasis.dx.shape
    pl = pairs(kind, dim)
    B = np.zeros((nel, nqp, len(pl), nb * dim))
    for a in range(nb):
        field = sbasis.basis[a][0]
        for p, (i, K) in enumerate(pl):
            if (i, K) == (2, 2) and kind == "axisymmetric":
                continue
            B[:, :, p, a * dim + i] = field.grad[K]
    dx = sbasis.dx.copy()
    if kind == "axisymmetric":
        R = sbasis.global_coordinates().value[0]
        if np.any(R <= 0):
            raise ValueError("axisymmetric mesh must lie in x = r > 0")
        for a in range(nb):
            B[:, :, len(pl) - 1, a * dim] = sbasis.basis[a][0].value / R
        dx = dx * R
    return B, dx


def deformation_gradient(Gu, pl, f0):
    """Full 3x3 ``F = F' F0`` at quadrature points.

    Parameters
    ----------
    Gu : ndarray, (nel, nqp, npairs)
        Displacement-gradient entries (``B u``).
    pl : list of (i, K)
    f0 : ndarray, (3, nel, 1) or (3, 1, 1)
        Diagonal of the initial stretch ``F0``.

    Returns
    -------
    F : ndarray, (3, 3, nel, nqp)
    Fp : ndarray, (3, 3, nel, nqp)
        ``F' = I + grad u``.
    """
    nel, nqp, _ = Gu.shape
    Fp = np.zeros((3, 3, nel, nqp))
    for k in range(3):
        Fp[k, k] = 1.0
    for p, (i, K) in enumerate(pl):
        Fp[i, K] += Gu[:, :, p]
    # F0 is diagonal, so column K of F' is scaled by f0_K.
    F = Fp * f0[None, :, :, :]
    return F, Fp
