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
        # a DiscreteField is an ndarray (scikit-fem >= 8); its .value is deprecated
        R = np.asarray(sbasis.global_coordinates())[0]
        if np.any(R <= 0):
            raise ValueError("axisymmetric mesh must lie in x = r > 0")
        for a in range(nb):
            B[:, :, len(pl) - 1, a * dim] = np.asarray(sbasis.basis[a][0]) / R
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


class DenseOperator:
    """Gradient operator stored as the dense ``B`` (used for the 2-D kinds).

    Parameters
    ----------
    B : ndarray, (nel, nqp, npairs, nvec)
    """

    def __init__(self, B):
        self.B = B
        self.nel, self.nqp, self.npairs, self.nvec = B.shape

    def grad(self, ue):
        """``(nel, nqp, npairs)`` gradient entries of element dofs ``ue`` (nel, nvec)."""
        return (self.B.reshape(self.nel, -1, self.nvec) @ ue[:, :, None]).reshape(self.nel, self.nqp, -1)

    def divergence(self, P):
        """Element vectors ``B^T P`` for weighted stresses ``P`` (nel, nqp, npairs)."""
        Bf = self.B.reshape(self.nel, -1, self.nvec)
        return (Bf.transpose(0, 2, 1) @ P.reshape(self.nel, -1, 1))[:, :, 0]

    def divergence_points(self, P):
        """``B^T P`` at each quadrature point, not summed: (nel, nqp, nvec)."""
        return np.einsum("eqpa,eqp->eqa", self.B, P)

    def stiffness(self, D):
        """Element matrices ``B^T D B`` for weighted moduli ``D`` (nel, nqp, npairs, npairs)."""
        DB = D @ self.B
        Bf = self.B.reshape(self.nel, -1, self.nvec)
        return np.matmul(Bf.transpose(0, 2, 1), DB.reshape(self.nel, -1, self.nvec))

    def abs_divergence(self, dx):
        """``|B|^T`` applied to a unit stress in every pair (the force scale)."""
        return np.einsum("eqpa,eq->ea", np.abs(self.B), dx)


class SolidOperator:
    """Gradient operator of 3-D solids from the scalar basis gradients only.

    ``B`` is block-structured in 3-D (component i of the test function only
    sees row i of ``grad v``), so storing the scalar gradients ``G`` and
    assembling the nine 3x3 component blocks separately costs about a quarter
    of the dense product and a ninth of the memory.

    Parameters
    ----------
    sbasis : skfem.CellBasis
        Scalar basis on a 3-D mesh.
    """

    def __init__(self, sbasis):
        nb = sbasis.Nbfun
        self.nel, self.nqp = sbasis.dx.shape
        self.nb, self.nvec, self.npairs = nb, 3 * nb, 9
        G = np.empty((self.nel, self.nqp, 3, nb))
        for a in range(nb):
            G[:, :, :, a] = sbasis.basis[a][0].grad.transpose(1, 2, 0)
        self.G = G
        self.GT = np.ascontiguousarray(G.transpose(0, 3, 1, 2).reshape(self.nel, nb, -1))
        #: G with the quadrature points and derivatives as rows: one (nqp 3) x nb product per
        #: element instead of nqp products of 3 x nb (8^3 Q2: 2.3 against 3.5 ms per gradient)
        self.Grows = np.ascontiguousarray(G.reshape(self.nel, -1, nb))

    def grad(self, ue):
        g = self.Grows @ ue.reshape(self.nel, self.nb, 3)  # (nel, nqp K, i)
        return g.reshape(self.nel, self.nqp, 3, 3).transpose(0, 1, 3, 2).reshape(self.nel, self.nqp, 9)

    def divergence(self, P):
        Pk = P.reshape(self.nel, self.nqp, 3, 3).transpose(0, 1, 3, 2).reshape(self.nel, -1, 3)
        return (self.GT @ Pk).reshape(self.nel, -1)

    def divergence_points(self, P):
        """``B^T P`` at each quadrature point, not summed: (nel, nqp, nvec), local dofs ``3 a + i``."""
        Pk = P.reshape(self.nel, self.nqp, 3, 3)  # (i, K)
        return np.einsum("eqKa,eqiK->eqai", self.G, Pk).reshape(self.nel, self.nqp, -1)

    def stiffness(self, D):
        D6 = D.reshape(self.nel, self.nqp, 3, 3, 3, 3)  # (i, K, j, L)
        nb = self.nb
        Ke = np.empty((self.nel, nb, 3, nb, 3))
        for i in range(3):
            for j in range(i, 3):
                # M_KB = sum_L D_iKjL G_LB with elementwise products: numpy's
                # stacked matmul is slow for 3x3 blocks.
                M = sum(D6[:, :, i, :, j, L, None] * self.G[:, :, None, L, :] for L in range(3))
                blk = self.GT @ M.reshape(self.nel, -1, nb)
                Ke[:, :, i, :, j] = blk
                if j != i:
                    Ke[:, :, j, :, i] = blk.transpose(0, 2, 1)
        return Ke.reshape(self.nel, self.nvec, self.nvec)

    def abs_divergence(self, dx):
        s = np.einsum("eqka,eq->ea", np.abs(self.G), dx)
        return np.repeat(s, 3, axis=1)


def operator(sbasis, kind):
    """The gradient operator and integration weights for a kind (see :func:`gradient_operator`)."""
    # 3-D tangents come from StructuredTangent, so the operator serves F and the
    # residual only: the block form is 2x faster there than the dense B on 16^3 Q1
    # hexes (0.009 vs 0.018 s per residual) and stores 9x less (6 vs 57 MB; 450 MB
    # at 32^3).
    if kind == "3d":
        return SolidOperator(sbasis), sbasis.dx.copy()
    B, dx = gradient_operator(sbasis, kind)
    return DenseOperator(B), dx


class StructuredTangent:
    """Element tangents of the gel law in 3-D from its structure, without ``dS/dF``.

    The law's tangent is ``A_iKjL = c0 d_ij d_KL + ca H_iL H_jK + cb H_iK H_jL``
    (:func:`splitgel.material.law.tangent`, ``H = F^{-T}``).  With the scaled
    scalar gradients ``g_a = F0 grad N_a`` (``F0`` diagonal, folded in once) and
    ``h_a = H g_a`` the element matrix is

        K[a i, b j] = sum_q c0 (g_a . g_b) d_ij + ca h_bi h_aj + cb h_ai h_bj,

    i.e. three batched products over the quadrature points instead of
    contracting the 81-entry ``A`` with ``B`` on both legs: on 8^3 Q2 and
    16^3 Q1 hexes this is what makes assembly several times cheaper (see
    ``validation/bench_scaling.py``), and it never forms the (3,3,3,3,nel,nqp)
    array.

    Parameters
    ----------
    sbasis : skfem.CellBasis
        Scalar basis on a 3-D mesh.
    f0 : ndarray, (3, nel, 1)
        Diagonal of the initial stretch per element.
    """

    def __init__(self, sbasis, f0):
        nb = sbasis.Nbfun
        self.nel, self.nqp = sbasis.dx.shape
        self.nb = nb
        Gt = np.empty((self.nel, self.nqp, 3, nb))
        for a in range(nb):
            Gt[:, :, :, a] = sbasis.basis[a][0].grad.transpose(1, 2, 0)
        Gt *= np.asarray(f0, dtype=float)[:, :, 0].T[:, None, :, None]
        # (nel, nb, 3, nqp): h is written straight into the layout of the products below
        self._Gq = np.ascontiguousarray(Gt.transpose(0, 3, 2, 1))
        # (nel, nb, 3 nqp): the scalar (Laplacian-like) term is one product over (q, K)
        self._Gz = np.ascontiguousarray(Gt.transpose(0, 3, 1, 2).reshape(self.nel, nb, -1))

    def element_matrices(self, H, c0, ca, cb):
        """Element tangents (nel, 3 nb, 3 nb), local dofs ``3 a + i``.

        Parameters
        ----------
        H : ndarray, (3, 3, nel, nqp)
            ``F^{-T}`` at the quadrature points.
        c0, ca, cb : ndarray, (nel, nqp)
            The three coefficients of the law's tangent times the integration weight.
        """
        nel, nqp, nb = self.nel, self.nqp, self.nb
        Gq = self._Gq
        # X[e, (a, i), q] = h_ai = H_iL g_La, rows ordered as the local dofs; nine
        # elementwise products (numpy's stacked matmul is slow for 3x3 blocks)
        X = np.empty((nel, nb, 3, nqp))
        for i in range(3):
            np.multiply(H[i, 0][:, None, :], Gq[:, :, 0, :], out=X[:, :, i, :])
            X[:, :, i, :] += H[i, 1][:, None, :] * Gq[:, :, 1, :]
            X[:, :, i, :] += H[i, 2][:, None, :] * Gq[:, :, 2, :]
        X = X.reshape(nel, 3 * nb, nqp)
        XT = X.transpose(0, 2, 1)
        Ke = (X * cb[:, None, :]) @ XT
        Y = ((X * ca[:, None, :]) @ XT).reshape(nel, nb, 3, nb, 3)
        Ke = Ke.reshape(nel, nb, 3, nb, 3)
        Ke += Y.transpose(0, 1, 4, 3, 2)  # ca term: K[a i, b j] = Y[a j, b i]
        Z = (self._Gz * np.repeat(c0, 3, axis=1)[:, None, :]) @ self._Gz.transpose(0, 2, 1)
        for i in range(3):
            Ke[:, :, i, :, i] += Z
        return Ke.reshape(nel, 3 * nb, 3 * nb)
