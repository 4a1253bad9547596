"""Values of a cell-centred field away from the centroids: a least-squares linear reconstruction.

A finite-volume field is one value per cell, a second-order approximation of the field
at the cell's centroid.  Its value at a point ``x`` of cell ``c`` is
``v_c + g_c . (x - x_c)`` with the gradient ``g_c`` fitted by weighted least squares
(weights ``1/|d|^2``) to the neighbours across the cell's facets:

* an interior facet: the neighbour cell, ``(x_n - x_c, v_n - v_c)``;
* a facet on a fixed-value boundary (the bath): its centroid and the boundary value,
  ``(x_f - x_c, v_b - v_c)``;
* any other boundary facet (closed, no flux): the cell mirrored through the facet,
  ``(2 (x_f - x_c), 0)``, i.e. zero normal gradient.

The fit is exact for linear fields away from closed boundaries, and linear in the cell
values and the boundary value (:func:`gradient_operator`).  The variation along the
cell's own facets and toward the bath is then limited to the range of the values it was
fitted to (the cell, its neighbours, and the boundary value where the cell touches the
bath), so that a point value does not overshoot at a front.

The variation normal to a closed facet (a symmetry plane, a substrate, a sealed face) is
held to a wider range.  The field has zero normal slope there, so a cell on a closed
facet is a smooth extremum of the field along its normal, whose value at the facet lies
beyond the cell's mean; a range limiter flattens it (Barth-Jespersen zeroes the whole
gradient of the cell at a symmetry corner, the centre of a symmetric body), which made the
stretch at the method-1 cube's centre reach half its change 1.2 % early on the shipped
8^3 mesh and converge at order 1.7.  The range of the normal part is widened where the
cells along the normal look like such an extremum: with ``a`` the difference to the cell
across from the closed facet and ``b`` the next one (from that cell to the one beyond), a
parabola symmetric about the facet has ``b = 2 a``, and its value at the facet lies
``a / 6`` beyond the cell (its linear reconstruction's at the nearest Gauss point about
``a / 5``).  The widening is ``min(|a|, |b - a|) / 4`` where ``a`` and ``b - a`` have the
same sign (the profile bends away from the facet as a symmetric extremum's does), else
nothing.  A front reaching the facet (the cell beside it lagging, ``b`` smaller than
``a``) or still beyond it (``a`` about zero) is limited as before, and so is a region two
cells thick or less.  Where the field obeys a maximum principle (temperature) the caller
also passes its physical range (``bounds``): a cooling gel's centre never rises above its
initial temperature.  The chemical potential gets no such bound: the exact solution
leaves its initial range (the Mandel-Cryer dip).

Two uses: point values at probes (:class:`PointReconstruction`, where a point on a
bath facet gets the bath value itself and a point on an element boundary the mean over
the cells holding it; no widening toward closed facets, since a probe there may be a
vertex, to which the linear reconstruction extrapolates too far), and values at the
mechanics' quadrature points
(:class:`QuadratureReconstruction`, which keeps each cell's quadrature mean equal to
its cell value), so that a gel element beside the bath sees the bath's chemical
potential at its face rather than its own lagging mean.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from .locate import elements_holding


def neighbours(mesh) -> np.ndarray:
    """``(nfacets per cell, ncells)``: the cell across each facet of each cell, -1 on the boundary."""
    t2f = mesh.t2f
    a, b = mesh.f2t[0, t2f], mesh.f2t[1, t2f]
    return np.where(a == np.arange(t2f.shape[1])[None, :], b, a)


class LeastSquaresFit(NamedTuple):
    """What :func:`gradient_operator` builds; see there."""

    G: list
    gb: np.ndarray
    touches: np.ndarray
    normal: np.ndarray
    across: np.ndarray


def gradient_operator(mesh, xc, fixed, other=None) -> LeastSquaresFit:
    """The least-squares cell gradients as linear maps of the cell values and the boundary value.

    Parameters
    ----------
    mesh : skfem.Mesh
    xc : ndarray (dim, ncells)
        Cell centres.
    fixed : ndarray (nfacets,) of bool
        Facets held at the boundary value.
    other : ndarray, optional
        :func:`neighbours` of the mesh, if already at hand.

    Returns
    -------
    G : list of scipy.sparse.csr_matrix (ncells, ncells)
        ``g[k] = G[k] @ v + gb[k] * v_b``.
    gb : ndarray (dim, ncells)
    touches : ndarray (ncells,) of bool
        Cells with a fixed-value facet (their range includes the boundary value).
    normal : ndarray (ncells, dim, dim)
        The orthogonal projector onto the span of each cell's closed facets' mirror
        directions (zero for a cell with no closed facet).
    across : ndarray (2, nfacets per cell, ncells) of int
        For each closed facet of a cell, the neighbour across the cell's opposite facet
        (the one facing most nearly away), and the cell beyond that one in the same
        direction; -1 where there is none (a boundary there, or a facet that is not
        closed).
    """
    dim, ncells = xc.shape
    xf = mesh.p[:, mesh.facets].mean(axis=1)
    t2f = mesh.t2f  # (nf, ncells)
    cells = np.broadcast_to(np.arange(ncells), t2f.shape)
    other = neighbours(mesh) if other is None else other
    interior = other >= 0
    bath = ~interior & fixed[t2f]
    d = np.where(interior[None], xc[:, np.maximum(other, 0)], xf[:, t2f]) - xc[:, None, :]
    d = np.where((~interior & ~bath)[None], 2.0 * d, d)  # mirror through closed facets
    w = 1.0 / np.sum(d * d, axis=0)  # (nf, ncells)
    A = np.einsum("fc,ifc,jfc->cij", w, d, d)
    k = np.einsum("cij,jfc->ifc", np.linalg.inv(A), d * w[None])  # weight of each facet's difference
    closed = ~interior & ~bath
    unit = np.where(closed[None], d, 0.0) * np.sqrt(w)[None]
    lam, V = np.linalg.eigh(np.einsum("ifc,jfc->cij", unit, unit))
    # a direction the closed facets barely span (two normals within 60 degrees) stays limited
    V = np.where((lam > 0.5)[:, None, :], V, 0.0)
    normal = np.einsum("cik,cjk->cij", V, V)
    facing = np.einsum("ifc,igc->fgc", unit, d * np.sqrt(w)[None])  # closed facet f . facet g
    opposite = np.argmin(facing, axis=1)  # (nf, ncells)
    first = np.where(closed, np.take_along_axis(other, opposite, axis=0), -1)
    # the cell beyond: across the facet of `first` that faces most nearly along c -> first
    n = np.maximum(first, 0)
    step = xc[:, n] - xc[:, None, :]  # (dim, nf, ncells)
    facing_on = np.einsum("igfc,ifc->gfc", d[:, :, n], step)  # d of cell `first`, facet g
    beyond = np.take_along_axis(other[:, n], np.argmax(facing_on, axis=0)[None], axis=0)[0]
    across = np.stack([first, np.where(first >= 0, beyond, -1)])
    G, gb = [], np.zeros((dim, ncells))
    for i in range(dim):
        rows, cols, vals = [], [], []
        live = interior | bath
        rows.append(cells[live])
        cols.append(cells[live])
        vals.append(-k[i][live])
        rows.append(cells[interior])
        cols.append(other[interior])
        vals.append(k[i][interior])
        G.append(sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                               shape=(ncells, ncells)))
        gb[i] = np.sum(np.where(bath, k[i], 0.0), axis=0)
    return LeastSquaresFit(G, gb, bath.any(axis=0), normal, across)


def _neighbour_range(other, v, v_b, touches):
    """Per cell: min and max over the cell, its facet neighbours and (where it touches the bath) v_b."""
    nb = np.where(other >= 0, v[np.maximum(other, 0)], v[None, :])
    lo, hi = np.minimum(v, nb.min(axis=0)), np.maximum(v, nb.max(axis=0))
    lo = np.where(touches, np.minimum(lo, v_b), lo)
    hi = np.where(touches, np.maximum(hi, v_b), hi)
    return lo, hi


def _limit(v, delta, lo, hi):
    """Barth-Jespersen factor per cell: ``v + phi delta`` stays in ``[lo, hi]`` (delta (ncells, npts);
    ``v`` per cell, or per point)."""
    v = v if np.ndim(v) == 2 else np.asarray(v)[:, None]
    lo, hi = np.asarray(lo), np.asarray(hi)
    lo, hi = (lo[:, None], hi[:, None]) if lo.ndim == 1 else (lo, hi)
    with np.errstate(divide="ignore", invalid="ignore"):
        up = np.where(delta > 0, (hi - v) / delta, np.inf)
        down = np.where(delta < 0, (lo - v) / delta, np.inf)
    return np.clip(np.minimum(up, down).min(axis=1), 0.0, 1.0)


def _parabola_allowance(across, v):
    """Per cell, summed over its closed facets: ``min(|a|, |b - a|) / 4`` where the differences
    ``a`` (to the cell across) and ``b - a`` (``b`` from it to the one beyond) share a sign."""
    first, beyond = across
    ok = (first >= 0) & (beyond >= 0)
    vf = v[np.maximum(first, 0)]
    a = vf - v[None, :]
    bend = (v[np.maximum(beyond, 0)] - vf) - a
    wide = np.where(ok & (a * bend > 0), np.minimum(np.abs(a), np.abs(bend)), 0.0)
    return 0.25 * wide.sum(axis=0)


def _limited(v, along, normal, lo, hi, wide, bounds):
    """``v + phi along + psi normal`` per point: ``along`` limited to the local range ``[lo, hi]``,
    ``normal`` (the variation toward closed facets) to that range widened by ``wide``, and to
    ``bounds`` where given."""
    out = v[:, None] + _limit(v, along, lo, hi)[:, None] * along
    nlo, nhi = lo - wide, hi + wide
    if bounds is not None:
        blo, bhi = float(bounds[0]), float(bounds[1])
        if not blo <= bhi:
            raise ValueError(f"bounds must be (lo, hi) with lo <= hi, got {bounds!r}")
        nlo, nhi = np.maximum(nlo, blo), np.minimum(nhi, bhi)
    base = np.clip(out, nlo[:, None], nhi[:, None])  # v itself may sit a round-off outside bounds
    return out + _limit(base, normal, nlo, nhi)[:, None] * normal


class QuadratureReconstruction:
    """Cell values at the mechanics' quadrature points, limited, with each cell's mean kept.

    Parameters
    ----------
    mesh : skfem.Mesh
    xq : ndarray (dim, ncells, nqp)
        Quadrature points (mesh coordinates).
    dx : ndarray (ncells, nqp)
        Integration weights (r-weighted on r-z meshes): the cell centre is their
        weighted mean, so the quadrature mean of the reconstruction is the cell value.
    fixed_facets : array_like of int
        Bath facets.
    """

    def __init__(self, mesh, xq, dx, fixed_facets=()):
        #: the cell across each facet, kept: the limiter needs it at every evaluation
        self.other = neighbours(mesh)
        #: the bath facets as a mask, and the cell centres (the weighted means of the points)
        self.fixed = np.zeros(mesh.facets.shape[1], bool)
        self.fixed[np.asarray(fixed_facets, dtype=np.int64)] = True
        self.xc = np.einsum("icq,cq->ic", xq, dx) / dx.sum(axis=1)
        self.G, self.gb, self.touches, self.normal, self.across = gradient_operator(mesh, self.xc, self.fixed,
                                                                                    self.other)
        self.offset = xq - self.xc[:, :, None]
        #: the colouring of the cells for :meth:`jacobian`, made on its first call
        self._colours = None

    def values(self, v, v_b=0.0, bounds=None) -> np.ndarray:
        """The field at the quadrature points, shape (ncells, nqp).

        ``bounds = (lo, hi)``: the field's physical range (a temperature's), to which the
        variation toward closed facets is also limited; None (mu): only the widened local
        range.
        """
        v = np.asarray(v, float)
        g = np.array([G @ v + gb * float(v_b) for G, gb in zip(self.G, self.gb)])
        gn = np.einsum("cij,jc->ic", self.normal, g)
        normal = np.einsum("icq,ic->cq", self.offset, gn)
        along = np.einsum("icq,ic->cq", self.offset, g - gn)
        lo, hi = _neighbour_range(self.other, v, float(v_b), self.touches)
        return _limited(v, along, normal, lo, hi, _parabola_allowance(self.across, v), bounds)

    def dependence(self) -> sp.csr_matrix:
        """``(ncells, ncells)`` pattern: the cells each cell's values depend on (itself, its facet
        neighbours for the fit and the range, and the two cells along each closed facet's normal
        for the widening)."""
        nf, nc = self.other.shape
        cells = np.broadcast_to(np.arange(nc), self.other.shape)
        links = [self.other, self.across[0], self.across[1]]
        rows = np.concatenate([np.arange(nc)] + [cells[k >= 0] for k in links])
        cols = np.concatenate([np.arange(nc)] + [k[k >= 0] for k in links])
        A = sp.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(nc, nc))
        A.data[:] = 1.0
        return A

    def jacobian(self, v, v_b=0.0):
        """``d values / d v``: sparse ((ncells nqp) x ncells), rows ``c nqp + q``.

        A cell's values depend on the few cells of :meth:`dependence`, so central
        differences over a colouring in which no two cells of a colour are depended on by
        one cell give every column in one pair of evaluations per colour.  The limiter is
        not smooth where a field is uniform; elsewhere this is its exact derivative to the
        differences' accuracy (about 1e-9 relative).
        """
        v = np.asarray(v, float)
        if self._colours is None:
            dep = self.dependence().tocoo()
            self._colours, self._ring = _colouring(dep.tocsr()), (dep.row, dep.col)
        rows, cols = self._ring
        nc, nq = v.size, self.offset.shape[2]
        h = 1e-7 * max(1.0, float(np.max(np.abs(v))), abs(float(v_b)))
        vals = np.empty((rows.size, nq))
        for k in range(int(self._colours.max()) + 1):
            e = np.where(self._colours == k, h, 0.0)
            d = (self.values(v + e, v_b) - self.values(v - e, v_b)) / (2.0 * h)
            mine = self._colours[cols] == k
            vals[mine] = d[rows[mine]]
        r = (rows[:, None] * nq + np.arange(nq)[None, :]).ravel()
        c = np.repeat(cols, nq)
        return sp.csr_matrix((vals.ravel(), (r, c)), shape=(nc * nq, nc))


def cell_to_points(ncells: int, npoints: int):
    """The map of cell values to their ``npoints`` points each: sparse ((ncells npoints) x ncells),
    rows ``c npoints + q``, a one in column ``c`` (a field constant over each cell)."""
    n = ncells * npoints
    return sp.csr_matrix((np.ones(n), (np.arange(n), np.repeat(np.arange(ncells), npoints))), shape=(n, ncells))


def _colouring(dependence):
    """Greedy colours of the cells such that no two cells of a colour are both in one row of
    ``dependence`` (so one perturbation per colour separates their columns)."""
    conflict = (dependence.T @ dependence).tocsr()
    colours = np.full(conflict.shape[0], -1)
    for c in range(conflict.shape[0]):
        taken = colours[conflict.indices[conflict.indptr[c]:conflict.indptr[c + 1]]]
        free = np.setdiff1d(np.arange(taken.size + 1), taken[taken >= 0])
        colours[c] = free[0]
    return colours


class PointReconstruction:
    """``values(v, v_b)``: the reconstruction of cell values ``v`` at fixed points.

    Unlike :class:`QuadratureReconstruction` it holds the variation toward closed facets to
    the local range too (no widening): a point there may be a vertex, to which a linear
    reconstruction extrapolates too far.

    Parameters
    ----------
    mesh : skfem.Mesh
    points : array_like (npoints, dim)
    fixed_facets : array_like of int
        Boundary facets held at the boundary value (the bath faces).
    """

    def __init__(self, mesh, points, fixed_facets=()):
        pts = np.asarray(points, dtype=float).reshape(-1, mesh.p.shape[0])
        fixed = np.zeros(mesh.facets.shape[1], bool)
        fixed[np.asarray(fixed_facets, dtype=np.int64)] = True
        #: the cell across each facet, kept: the limiter needs it at every evaluation
        self.other = neighbours(mesh)
        xc = mesh.p[:, mesh.t].mean(axis=1)
        # no `across`: point values get no widening toward closed facets (see values)
        self.G, self.gb, self.touches, self.normal, _ = gradient_operator(mesh, xc, fixed, self.other)
        size = float(np.ptp(mesh.p, axis=1).max())
        #: per point: (cells holding it, their offsets x - x_c) or None on a bath facet
        self.holders: list = []
        for x in pts:
            held = [e for e, _ in elements_holding(mesh, x, nearest=True)]
            if not held:
                raise ValueError(f"point {x.tolist()} lies in no cell")
            if any(fixed[f] and _on_facet(mesh, f, x, 1e-9 * size) for e in held for f in mesh.t2f[:, e]):
                self.holders.append(None)
            else:
                held = np.array(held)
                self.holders.append((held, x[:, None] - xc[:, held]))

    def values(self, v, v_b=0.0, bounds=None) -> np.ndarray:
        """Point values of the cell field ``v`` (ncells,) with boundary value ``v_b``
        (``bounds`` as in :meth:`QuadratureReconstruction.values`)."""
        v = np.asarray(v, float)
        g = np.array([G @ v + gb * float(v_b) for G, gb in zip(self.G, self.gb)])
        lo, hi = _neighbour_range(self.other, v, float(v_b), self.touches)
        # no widening toward closed facets here: a probe at a symmetry corner is a vertex, 0.87 h
        # from the centroid in 3-D, and the linear extrapolation there overshoots a smooth
        # extremum by more than flattening it errs (the heat-only cube's centre on 8^3 at tbar
        # 0.005: +0.17 K against -0.06 K from the limit of 8^3 and 16^3)
        out = np.empty(len(self.holders))
        for i, h in enumerate(self.holders):
            if h is None:
                out[i] = v_b
                continue
            cells, off = h
            normal = np.einsum("ic,cij,jc->c", off, self.normal[cells], g[:, cells])
            along = np.einsum("ic,ic->c", off, g[:, cells]) - normal
            vals = _limited(v[cells], along[:, None], normal[:, None], lo[cells], hi[cells], 0.0, bounds)
            out[i] = float(np.mean(vals))
        return out


def _on_facet(mesh, f, x, tol) -> bool:
    """Whether ``x`` lies in the (flat) facet ``f``: on its plane, within its bounding box."""
    verts = mesh.p[:, mesh.facets[:, f]]
    lo, hi = verts.min(axis=1) - tol, verts.max(axis=1) + tol
    if np.any(x < lo) or np.any(x > hi):
        return False
    if mesh.p.shape[0] == 2:
        t = verts[:, 1] - verts[:, 0]
        n = np.array([-t[1], t[0]])
    else:
        n = np.cross(verts[:, 1] - verts[:, 0], verts[:, -1] - verts[:, 0])
    n = n / np.linalg.norm(n)
    return abs(float(n @ (x - verts[:, 0]))) <= tol
