"""A quadratic reconstruction of a cell-centred field at the mechanics' quadrature points.

The linear reconstruction (:mod:`splitgel.mesh.reconstruct`) represents the transport's
field in each element by its mean and a limited gradient.  On the method-1 and method-2
cubes most of the error of the stretch at the face centre (probe C) comes from that
representation, not from the finite-volume means: with a quadratic one on the same mesh
and the same means, C's t90 error falls from +17.7 to +9.9 % (4^3 Q2), +8.1 to +4.7 %
(6^3) and +4.6 to +2.8 % (8^3, the shipped mesh); in method 2 from +11.7 to +5.1 % (4^3)
and +2.4 to +1.3 % (8^3).

The fit.  For cell ``c`` with centroid ``x_c`` and quadrature second moments
``M_c = <(x - x_c)(x - x_c)^T>``, the field is

    v(x) = v_c + g . d + (d^T H d - tr(H M_c)) / 2,     d = x - x_c,

whose quadrature mean over the cell is ``v_c`` for any ``g`` and symmetric ``H``.  ``g`` and
``H`` are fitted by weighted least squares (weights ``1 / |d|^2``) to

* the mean of every cell sharing a vertex with ``c``: ``v_n - v_c = g . d_n +
  (d_n^T H d_n + tr(H (M_n - M_c))) / 2`` (exact for the mean of a quadratic);
* the images of those cells mirrored through the cell's own closed boundary facets
  (symmetry planes, substrates: zero normal gradient), with the mirrored moments;
* the bath value at the centroid of every bath facet of the stencil (a point value).

The fit is exact for quadratic fields (a test checks it) and linear in the cell values and
the bath value: one sparse matrix, built once per mesh.

The limiter.  The quadratic part is added to the limited linear reconstruction ``L`` as
``L + theta (Q - L)`` with one factor per cell,

    theta = (1 + sum_q (|Q_q - L_q| / room_q)^4)^(-1/4),

where ``room_q`` is the distance from ``L_q`` to the edge of the range of the stencil's
values (and of the bath value where the stencil touches the bath, and of ``bounds`` where
given) in the direction of the correction, plus a floor of 1e-4 of that range (and 1e-14
of the value).  ``theta`` is a smooth function of the values (a Barth-Jespersen factor
here, a ``min`` over the points, stalled the coupled Newton of the method-1 cube at tbar
11 with steps of 3e-8), close to 1 where the quadratic stays well inside the range and
about ``room / |Q - L|`` where it would leave it, so a front is represented by the
limited linear part alone.  The values may pass the range by about the floor (below
1e-3 kT at a dry start's 6 kT front); ``bounds`` (a temperature's) are kept exactly, by
clipping.  The mean of every cell is kept, except where a bound clips.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .reconstruct import QuadratureReconstruction

#: the exponent of the smooth limiter's p-norm, and its floor as a fraction of the range
LIMITER_P = 4.0
LIMITER_FLOOR = 1e-4


def vertex_stencils(mesh) -> sp.csr_matrix:
    """``(ncells, ncells)`` pattern: cells sharing at least one vertex (the diagonal included)."""
    t = mesh.t
    ncells = t.shape[1]
    rows = np.repeat(np.arange(ncells), t.shape[0])
    inc = sp.csr_matrix((np.ones(rows.size), (rows, t.T.ravel())), shape=(ncells, mesh.p.shape[1]))
    A = (inc @ inc.T).tocsr()
    A.data[:] = 1.0
    return A


def _moments(off, dx):
    """Per cell, the second moments of its points about its centre (``off``: the offsets)."""
    return np.einsum("icq,jcq,cq->cij", off, off, dx) / dx.sum(axis=1)[:, None, None]


def _mirror_planes(mesh, fixed):
    """Per closed boundary facet: its owner cell, centroid and unit normal."""
    closed = np.flatnonzero((mesh.f2t[1] < 0) & ~fixed)
    xf = mesh.p[:, mesh.facets[:, closed]].mean(axis=1)
    dim = mesh.p.shape[0]
    if dim == 2:
        e = mesh.p[:, mesh.facets[1, closed]] - mesh.p[:, mesh.facets[0, closed]]
        n = np.array([e[1], -e[0]])
    else:
        if mesh.facets.shape[0] < 3:
            raise ValueError("the quadratic reconstruction needs facets of three nodes or more in 3-D")
        a = mesh.p[:, mesh.facets[1, closed]] - mesh.p[:, mesh.facets[0, closed]]
        b = mesh.p[:, mesh.facets[2, closed]] - mesh.p[:, mesh.facets[0, closed]]
        n = np.cross(a.T, b.T).T
    n = n / np.linalg.norm(n, axis=0)
    return mesh.f2t[0, closed], xf, n


def _basis(d, dM):
    """Rows of the fit: ``[d, (d d^T + dM)_ab / 2 per upper-triangle pair (doubled off the diagonal)]``."""
    dim = d.shape[0]
    iu = np.triu_indices(dim)
    quad = [(1.0 if a == b else 2.0) * 0.5 * (d[a] * d[b] + dM[a, b]) for a, b in zip(*iu)]
    return np.concatenate([d, np.array(quad)], axis=0)


class QuadraticReconstruction(QuadratureReconstruction):
    """Cell values at the mechanics' quadrature points, quadratic where smooth, with each cell's mean kept.

    The interface of :class:`splitgel.mesh.reconstruct.QuadratureReconstruction`, whose
    limited linear values it starts from (see the module's docstring).

    Parameters
    ----------
    mesh : skfem.Mesh
        Quadrilaterals or hexahedra.
    xq : ndarray (dim, ncells, nqp)
        Quadrature points.
    dx : ndarray (ncells, nqp)
        Integration weights (r-weighted on r-z meshes).
    fixed_facets : array_like of int
        Bath facets.
    """

    def __init__(self, mesh, xq, dx, fixed_facets=()):
        super().__init__(mesh, xq, dx, fixed_facets)
        self.stencil = vertex_stencils(mesh)
        self._Q, self._Qb = _fit(mesh, self.offset, dx, self.xc, self.fixed, self.stencil)
        #: cells whose stencil holds a bath facet: their range includes the bath value
        self.near_bath = (self.stencil @ self.touches.astype(float)) > 0
        self._shape = dx.shape

    def _range(self, v, v_b, bounds):
        s = self.stencil
        vv = v[s.indices]
        lo, hi = np.minimum.reduceat(vv, s.indptr[:-1]), np.maximum.reduceat(vv, s.indptr[:-1])
        lo = np.where(self.near_bath, np.minimum(lo, v_b), lo)
        hi = np.where(self.near_bath, np.maximum(hi, v_b), hi)
        if bounds is not None:
            lo, hi = np.maximum(lo, float(bounds[0])), np.minimum(hi, float(bounds[1]))
        return lo, hi

    def quadratic(self, v, v_b=0.0) -> np.ndarray:
        """The unlimited quadratic values at the quadrature points, (ncells, nqp)."""
        return (self._Q @ np.asarray(v, float)).reshape(self._shape) + self._Qb * float(v_b)

    def values(self, v, v_b=0.0, bounds=None) -> np.ndarray:
        """The field at the quadrature points, shape (ncells, nqp); ``bounds`` as for the linear one."""
        v = np.asarray(v, float)
        L = super().values(v, v_b, bounds)
        D = self.quadratic(v, v_b) - L
        lo, hi = self._range(v, float(v_b), bounds)
        # a uniform neighbourhood has no range: its round-off correction is held by the absolute floor
        floor = (LIMITER_FLOOR * (hi - lo) + 1e-14 * (1.0 + np.abs(v)))[:, None]
        room = np.where(D > 0, np.maximum(hi[:, None] - L, 0.0), np.maximum(L - lo[:, None], 0.0)) + floor
        theta = (1.0 + np.sum((np.abs(D) / room) ** LIMITER_P, axis=1)) ** (-1.0 / LIMITER_P)
        out = L + theta[:, None] * D
        if bounds is not None:  # the smooth factor may pass the range by its floor; a bound is kept exactly
            out = np.clip(out, float(bounds[0]), float(bounds[1]))
        return out

    def dependence(self) -> sp.csr_matrix:
        """The linear part's dependence and the vertex stencil (the fit and the range)."""
        A = (super().dependence() + self.stencil).tocsr()
        A.data[:] = 1.0
        return A


def _fit(mesh, off, dx, xc, fixed, stencil):
    """The sparse map (cell values, bath value) -> quadratic values at the quadrature points
    (``off``: the points' offsets from their cell centres ``xc``)."""
    dim, nc = xc.shape
    nq = dx.shape[1]
    M = _moments(off, dx)
    owner, xf_closed, normal = _mirror_planes(mesh, fixed)
    bath = np.flatnonzero(fixed)
    xf_bath = mesh.p[:, mesh.facets[:, bath]].mean(axis=1)
    bath_owner = mesh.f2t[0, bath]
    planes_of = [[] for _ in range(nc)]
    for k, c in enumerate(owner):
        planes_of[c].append(k)
    baths_of = [[] for _ in range(nc)]
    for k, c in enumerate(bath_owner):
        baths_of[c].append(k)
    rows, cols, vals = [], [], []
    Qb = np.zeros((nc, nq))
    eye = np.eye(dim)
    for c in range(nc):
        cells = stencil.indices[stencil.indptr[c]:stencil.indptr[c + 1]]
        pts, mom, src = [xc[:, cells]], [M[cells]], [cells]
        # only the cell's own closed facets: a neighbour's plane is farther than the stencil
        # reaches on a flat boundary, and on a curved one (a sealed inner wall) it is another
        # plane, whose images would make the cells near a symmetry side unlike the others
        for k in planes_of[c]:
            n = normal[:, k]
            R = eye - 2.0 * np.outer(n, n)
            pts.append(xc[:, cells] - 2.0 * np.outer(n, n @ (xc[:, cells] - xf_closed[:, [k]])))
            mom.append(np.einsum("ij,cjk,lk->cil", R, M[cells], R))
            src.append(cells)
        P, Mn, S = np.concatenate(pts, axis=1), np.concatenate(mom), np.concatenate(src)
        d = P - xc[:, [c]]
        dist2 = np.sum(d * d, axis=0)
        scale = np.sqrt(np.trace(M[c]))
        keep = dist2 > (1e-6 * scale) ** 2  # the cell itself (and an image of it on its own plane)
        # images keep the stencil's reach: within the farthest real neighbour
        reach = 1.01 * np.max(dist2[: cells.size])
        keep &= dist2 <= reach
        d, Mn, S, dist2 = d[:, keep], Mn[keep], S[keep], dist2[keep]
        A = [_basis(d, np.transpose(Mn - M[c], (1, 2, 0)))]
        w = [1.0 / dist2]
        fb = [k for j in cells for k in baths_of[j]]
        if fb:
            db = xf_bath[:, fb] - xc[:, [c]]
            A.append(_basis(db, np.broadcast_to(-M[c][:, :, None], (dim, dim, len(fb)))))
            w.append(1.0 / np.sum(db * db, axis=0))
        A, w = np.concatenate(A, axis=1).T, np.concatenate(w)  # (m, npar)
        coef = np.linalg.lstsq(A.T @ (w[:, None] * A), A.T * w[None], rcond=None)[0]  # (npar, m)
        phi = _basis(off[:, c, :], np.broadcast_to(-M[c][:, :, None], (dim, dim, nq))).T  # (nq, npar)
        W = phi @ coef  # (nq, m): weight of each difference at each point
        ncell = S.size
        wc = W[:, :ncell]
        # v_c + sum_m W_qm (v_m - v_c) over the cell rows, + sum_b W_qb (v_b - v_c) over the bath rows
        r = c * nq + np.arange(nq)
        rows.append(np.repeat(r, ncell))
        cols.append(np.tile(S, nq))
        vals.append(wc.ravel())
        rows.append(r)
        cols.append(np.full(nq, c))
        vals.append(1.0 - W.sum(axis=1))
        Qb[c] = W[:, ncell:].sum(axis=1)
    Q = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(nc * nq, nc))
    return Q, Qb


__all__ = ["QuadraticReconstruction", "vertex_stencils"]
