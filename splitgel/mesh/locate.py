"""Which elements hold a point: every element whose closure contains it, with its reference coordinates."""

from __future__ import annotations

import numpy as np

#: slack of the reference-cell test (a point on a shared face belongs to both elements)
INSIDE = 1e-9


def elements_holding(mesh, x, nearest: bool = False) -> list[tuple[int, np.ndarray]]:
    """``(element, reference coordinates)`` of every element of ``mesh`` whose closure holds ``x``.

    Parameters
    ----------
    mesh : skfem.Mesh
    x : array_like (dim,)
        A point in mesh coordinates.
    nearest : bool
        For a point outside every element (on a curved boundary, the polygonal mesh's
        chord can leave it just outside): the element with the nearest centroid, at the
        reference point clipped into its cell.

    Returns
    -------
    list of (int, ndarray (dim,))
        Empty when the point lies outside the mesh (and not ``nearest``).
    """
    x = np.asarray(x, dtype=float)
    corners = mesh.p[:, mesh.t]
    lo, hi = corners.min(axis=1), corners.max(axis=1)
    slack = 1e-9 * float(np.max(hi - lo) if hi.size else 1.0)
    cand = np.flatnonzero(np.all((lo <= x[:, None] + slack) & (x[:, None] <= hi + slack), axis=0))
    simplex = type(mesh).__name__.startswith(("MeshTri", "MeshTet"))
    if cand.size == 0 and not nearest:
        return []
    X = _reference_coordinates(mesh, x, cand)
    out = []
    for e, Xe in zip(cand, X.T):
        inside = np.sum(Xe) <= 1 + INSIDE if simplex else np.all(Xe <= 1 + INSIDE)
        if inside and np.all(Xe >= -INSIDE):
            out.append((int(e), np.clip(Xe, 0.0, 1.0)))
    if not out and nearest:
        e = int(np.argmin(np.sum((corners.mean(axis=1) - x[:, None]) ** 2, axis=0)))
        Xe = _reference_coordinates(mesh, x, np.array([e]))[:, 0]
        if not np.all(np.isfinite(Xe)):
            # the inverse map does not converge outside the cell: its vertex nearest to x
            v = mesh.t[np.argmin(np.sum((mesh.p[:, mesh.t[:, e]] - x[:, None]) ** 2, axis=0)), e]
            Xe = _reference_coordinates(mesh, mesh.p[:, v], np.array([e]))[:, 0]
        Xe = np.clip(Xe, 0.0, 1.0)
        if simplex and Xe.sum() > 1.0:
            Xe = Xe / Xe.sum()
        out.append((e, Xe))
    return out


def _reference_coordinates(mesh, x, elements) -> np.ndarray:
    """Reference coordinates (dim, n) of ``x`` in each element; NaN where the inverse map fails."""
    X = np.full((x.size, elements.size), np.nan)
    if elements.size == 0:
        return X
    mapping = mesh._mapping()
    try:
        return mapping.invF(np.repeat(x[:, None, None], elements.size, axis=1), tind=elements)[:, :, 0]
    except Exception:  # scikit-fem raises a bare Exception when its Newton does not converge
        for i, e in enumerate(elements):
            try:
                X[:, i] = mapping.invF(x[:, None, None], tind=np.array([e]))[:, 0, 0]
            except Exception:
                pass
    return X
