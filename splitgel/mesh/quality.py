"""Cell validity and face non-orthogonality of a scikit-fem mesh.

Validity is judged from the Jacobian determinant at every corner of every cell: for a
bilinear quad or trilinear hex the sign at the corners decides whether the map is
one-to-one (a cell positive at its centre can still fold at a corner), for simplices
it is one constant.  Non-orthogonality is the angle between a face's normal and the
line joining the centres of the two cells that share it (for a boundary face, the cell
centre and the face centre): the angle the two-point flux of the transport neglects.
"""

from __future__ import annotations

import numpy as np


def _reference(kind):
    """Reference vertex positions (nverts, dim) of a cell of scikit-fem class ``kind``.

    Taken from the class's own unit mesh (its first cell), whose orientation is the one
    scikit-fem's hexes and quads are drawn in.  (The element's ``doflocs`` are the
    mirror image, ``1 - x``, and would flip every sign in 3-D.)
    """
    import skfem

    unit = getattr(skfem, kind)()
    return unit.p[:, unit.t[:, 0]].T


def _corner_frames(ref):
    """For each corner i, its ``dim`` neighbours along the reference axes and their signs.

    Returns ``[(i, [j_0..j_{d-1}], [s_0..s_{d-1}])]``: the column k of the Jacobian at
    corner i is ``s_k (x_{j_k} - x_i)``.  Corners of a simplex other than the origin
    have fewer axis neighbours and are skipped (the map is affine).
    """
    dim = ref.shape[1]
    frames = []
    for i in range(ref.shape[0]):
        nbr, sgn = [None] * dim, [0.0] * dim
        for j in range(ref.shape[0]):
            diff = ref[j] - ref[i]
            moved = np.nonzero(np.abs(diff) > 0.5)[0]
            if moved.size == 1:
                k = int(moved[0])
                nbr[k], sgn[k] = j, float(np.sign(diff[k]))
        if all(n is not None for n in nbr):
            frames.append((i, nbr, sgn))
    return frames


def corner_jacobians(p, t, kind):
    """Jacobian determinants at the cell corners.

    Parameters
    ----------
    p : ndarray (dim, npoints)
    t : ndarray (nverts, ncells)
        Connectivity in scikit-fem's vertex order for ``kind``.
    kind : str
        scikit-fem class name (``"MeshHex1"``, ``"MeshQuad1"``, ``"MeshTet1"``, ``"MeshTri1"``).

    Returns
    -------
    ndarray (ncorners, ncells)
        Determinants (simplices: one row).
    """
    ref = _reference(kind)
    x = p[:, t]                                            # (dim, nverts, ncells)
    rows = []
    for i, nbr, sgn in _corner_frames(ref):
        cols = np.stack([s * (x[:, j] - x[:, i]) for j, s in zip(nbr, sgn)], axis=1)
        rows.append(np.linalg.det(np.moveaxis(cols, -1, 0)))  # (ncells,)
    return np.array(rows)


def classify(detj, p, t):
    """Split cells by the signs of their corner Jacobians.

    A corner counts as degenerate when ``|det J|`` is below ``1e-10 h^dim``, ``h`` the
    cell's largest vertex spread, so the test does not depend on the mesh's units.

    Returns
    -------
    positive, negative, bad : ndarray of bool (ncells,)
        All corners positive; all negative (inverted, or a clockwise 2-D cell); the rest
        (degenerate or tangled).
    """
    x = p[:, t]
    h = np.max(x.max(axis=1) - x.min(axis=1), axis=0)
    tol = 1e-10 * h ** p.shape[0]
    positive = np.all(detj > tol, axis=0)
    negative = np.all(detj < -tol, axis=0)
    return positive, negative, ~(positive | negative)


def nonorthogonality(mesh) -> np.ndarray:
    """Angle (degrees) between each facet's normal and its cell-centre line.

    Interior facets: the line joining the vertex-mean centres of the two cells.  Boundary
    facets: the line from the cell's centre to the facet's centre.  0 on a rectangular
    grid.

    Parameters
    ----------
    mesh : skfem.Mesh
        Linear quad, hex, triangle or tet mesh.

    Returns
    -------
    ndarray (nfacets,)
    """
    p, f = mesh.p, mesh.facets
    centre = p[:, mesh.t].mean(axis=1)
    fc = p[:, f].mean(axis=1)
    if mesh.dim() == 2:
        e = p[:, f[1]] - p[:, f[0]]
        n = np.array([e[1], -e[0]])
    elif f.shape[0] == 4:  # scikit-fem keeps hex faces in cyclic order: the diagonals span them
        n = np.cross((p[:, f[2]] - p[:, f[0]]).T, (p[:, f[3]] - p[:, f[1]]).T).T
    else:
        n = np.cross((p[:, f[1]] - p[:, f[0]]).T, (p[:, f[2]] - p[:, f[0]]).T).T
    a, b = mesh.f2t
    d = np.where(b >= 0, centre[:, np.maximum(b, 0)], fc) - centre[:, a]
    cos = np.abs(np.sum(n * d, axis=0)) / (np.linalg.norm(n, axis=0) * np.linalg.norm(d, axis=0))
    return np.degrees(np.arccos(np.clip(cos, 0.0, 1.0)))
