"""Point values of a cell-centred field: a least-squares linear reconstruction.

A finite-volume field is one value per cell, a second-order approximation of the field
at the cell's centroid.  Its value at a point ``x`` is ``v_c + g_c . (x - x_c)`` with the
gradient ``g_c`` fitted by weighted least squares (weights ``1/|d|^2``) to the
neighbours across the cell's facets:

* an interior facet: the neighbour cell, ``(x_n - x_c, v_n - v_c)``;
* a facet on a fixed-value boundary (the bath): its centroid and the boundary value,
  ``(x_f - x_c, v_b - v_c)``;
* any other boundary facet (closed, no flux): the cell mirrored through the facet,
  ``(2 (x_f - x_c), 0)``, i.e. zero normal gradient.

The fit is exact for linear fields away from closed boundaries.  A point on an element
boundary gets the mean over the cells whose closure holds it, and a point on a
fixed-value facet the boundary value itself.  The linear part is precomputed once as
``P @ v + c * v_b``; the result is then limited to the range of the values it was fitted
to (the cells, their neighbours and the boundary value where a bath facet is among
them), so a point value never overshoots: extrapolating to a symmetry corner would
otherwise put a cooling gel's centre above its initial temperature.
"""

from __future__ import annotations

import numpy as np

from .locate import elements_holding


class PointReconstruction:
    """``values(v, v_b)``: the reconstruction of cell values ``v`` at fixed points.

    Parameters
    ----------
    mesh : skfem.Mesh
    points : array_like (npoints, dim)
    fixed_facets : array_like of int
        Boundary facets held at the boundary value (the bath faces).
    """

    def __init__(self, mesh, points, fixed_facets=()):
        pts = np.asarray(points, dtype=float).reshape(-1, mesh.p.shape[0])
        ncells = mesh.t.shape[1]
        fixed = np.zeros(mesh.facets.shape[1], bool)
        fixed[np.asarray(fixed_facets, dtype=np.int64)] = True
        xc = mesh.p[:, mesh.t].mean(axis=1)
        xf = mesh.p[:, mesh.facets].mean(axis=1)
        self.P = np.zeros((len(pts), ncells))
        self.c = np.zeros(len(pts))
        #: per point: the cells whose values bound it, and whether the boundary value does
        self.stencil: list[np.ndarray] = []
        self.bounded_by_bath = np.zeros(len(pts), bool)
        size = float(np.ptp(mesh.p, axis=1).max())
        for i, x in enumerate(pts):
            held = [e for e, _ in elements_holding(mesh, x)]
            if not held:
                raise ValueError(f"point {x.tolist()} lies in no cell")
            on_fixed = [f for e in held for f in mesh.t2f[:, e]
                        if fixed[f] and _on_facet(mesh, f, x, 1e-9 * size)]
            if on_fixed:
                self.c[i] = 1.0
                self.stencil.append(np.zeros(0, dtype=np.int64))
                self.bounded_by_bath[i] = True
                continue
            for e in held:
                row, cb = _cell_row(mesh, e, x, xc, xf, fixed, ncells)
                self.P[i] += row / len(held)
                self.c[i] += cb / len(held)
            self.stencil.append(np.flatnonzero(self.P[i]))
            self.bounded_by_bath[i] = self.c[i] != 0.0 or any(fixed[f] for e in held for f in mesh.t2f[:, e])

    def values(self, v, v_b=0.0) -> np.ndarray:
        """Point values of the cell field ``v`` (ncells,) with boundary value ``v_b``."""
        v = np.asarray(v, float)
        out = self.P @ v + self.c * float(v_b)
        for i, cells in enumerate(self.stencil):
            if cells.size == 0:
                continue
            lo, hi = float(v[cells].min()), float(v[cells].max())
            if self.bounded_by_bath[i]:
                lo, hi = min(lo, float(v_b)), max(hi, float(v_b))
            out[i] = min(max(out[i], lo), hi)
        return out


def _on_facet(mesh, f, x, tol) -> bool:
    """Whether ``x`` lies in the (flat) facet ``f``: on its plane, within its bounding box."""
    verts = mesh.p[:, mesh.facets[:, f]]
    lo, hi = verts.min(axis=1) - tol, verts.max(axis=1) + tol
    if np.any(x < lo) or np.any(x > hi):
        return False
    dim = mesh.p.shape[0]
    if dim == 2:
        t = verts[:, 1] - verts[:, 0]
        n = np.array([-t[1], t[0]])
    else:
        n = np.cross(verts[:, 1] - verts[:, 0], verts[:, -1] - verts[:, 0])
    n = n / np.linalg.norm(n)
    return abs(float(n @ (x - verts[:, 0]))) <= tol


def _cell_row(mesh, e, x, xc, xf, fixed, ncells):
    """Coefficients (on the cell values, on the boundary value) of ``v_e + g_e . (x - x_e)``."""
    dim = mesh.p.shape[0]
    d_list, coef_list, cb_list = [], [], []
    for f in mesh.t2f[:, e]:
        a, b = mesh.f2t[:, f]
        other = b if a == e else a
        coef = np.zeros(ncells)
        if other >= 0:
            d = xc[:, other] - xc[:, e]
            coef[other], coef[e], cb = 1.0, -1.0, 0.0
        elif fixed[f]:
            d = xf[:, f] - xc[:, e]
            coef[e], cb = -1.0, 1.0
        else:
            d = 2.0 * (xf[:, f] - xc[:, e])
            cb = 0.0
        d_list.append(d)
        coef_list.append(coef)
        cb_list.append(cb)
    D = np.array(d_list)  # (nf, dim)
    w = 1.0 / np.sum(D * D, axis=1)
    A = (D * w[:, None]).T @ D  # (dim, dim)
    # g = A^-1 sum_f w_f d_f dv_f; value = v_e + (x - x_e) . g
    s = np.linalg.solve(A, x - xc[:, e])  # A symmetric
    k = w * (D @ s)  # weight of each facet's difference
    row = np.zeros(ncells)
    row[e] = 1.0
    row += k @ np.array(coef_list)
    cb = float(k @ np.array(cb_list))
    return row, cb
