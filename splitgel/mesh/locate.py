"""Which elements hold a point: every element whose closure contains it, with its reference coordinates."""

from __future__ import annotations

import numpy as np

#: slack of the reference-cell test (a point on a shared face belongs to both elements)
INSIDE = 1e-9


def elements_holding(mesh, x) -> list[tuple[int, np.ndarray]]:
    """``(element, reference coordinates)`` of every element of ``mesh`` whose closure holds ``x``.

    Parameters
    ----------
    mesh : skfem.Mesh
    x : array_like (dim,)
        A point in mesh coordinates.

    Returns
    -------
    list of (int, ndarray (dim,))
        Empty when the point lies outside the mesh.
    """
    x = np.asarray(x, dtype=float)
    corners = mesh.p[:, mesh.t]
    lo, hi = corners.min(axis=1), corners.max(axis=1)
    slack = 1e-9 * float(np.max(hi - lo) if hi.size else 1.0)
    cand = np.flatnonzero(np.all((lo <= x[:, None] + slack) & (x[:, None] <= hi + slack), axis=0))
    if cand.size == 0:
        return []
    X = mesh._mapping().invF(np.repeat(x[:, None, None], cand.size, axis=1), tind=cand)[:, :, 0]
    simplex = type(mesh).__name__.startswith(("MeshTri", "MeshTet"))
    out = []
    for e, Xe in zip(cand, X.T):
        inside = np.sum(Xe) <= 1 + INSIDE if simplex else np.all(Xe <= 1 + INSIDE)
        if inside and np.all(Xe >= -INSIDE):
            out.append((int(e), np.clip(Xe, 0.0, 1.0)))
    return out
