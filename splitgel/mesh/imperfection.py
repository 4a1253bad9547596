"""Geometric imperfections: small, stated offsets of the mesh nodes that break a symmetry.

A perfect mesh of a symmetric body follows the symmetric (fundamental) branch past a
bifurcation: Newton has no reason to leave it.  A small geometric imperfection of the
reference configuration makes the bifurcated branch the one that is followed, smoothly.
Unlike ``mesh.distort`` (a robustness test of the discretisation), an imperfection is part
of the problem posed, so it is stated in the scene (``imperfection.*``) and recorded with
the run.

Every function returns the node offsets (shape of ``mesh.p``); :func:`moved` applies them.
Components listed in ``keep`` (a boolean mask of that shape) are not moved: nodes on a
symmetry plane keep that plane, so the roller condition still holds on it.
"""

from __future__ import annotations

import numpy as np
import skfem

from ..errors import InputError


def facet_normals(mesh, facets) -> np.ndarray:
    """Outward unit normals ``(dim, len(facets))`` of boundary ``facets`` (straight facets, first vertices)."""
    p = mesh.p
    f = mesh.facets[:, facets]
    if mesh.dim() == 2:
        t = p[:, f[1]] - p[:, f[0]]
        n = np.array([t[1], -t[0]])
    else:
        # any three vertices of a planar facet span it, whatever order a quad's go round in
        n = np.cross((p[:, f[1]] - p[:, f[0]]).T, (p[:, f[2]] - p[:, f[0]]).T).T
    n = n / np.linalg.norm(n, axis=0)
    # outward: away from the centroid of the element behind the facet
    elem = mesh.f2t[0, facets]
    cf = p[:, f].mean(axis=1)
    ce = p[:, mesh.t[:, elem]].mean(axis=1)
    sign = np.sign(np.sum(n * (cf - ce), axis=0))
    sign[sign == 0] = 1.0
    return n * sign


def node_normals(mesh, facets) -> tuple[np.ndarray, np.ndarray]:
    """Nodes of ``facets`` and their unit normals (the mean of the adjacent facets' normals)."""
    n = facet_normals(mesh, facets)
    f = mesh.facets[:, facets]
    nodes = np.unique(f)
    acc = np.zeros((mesh.dim(), mesh.p.shape[1]))
    for row in f:
        np.add.at(acc.T, row, n.T)
    nn = acc[:, nodes]
    return nodes, nn / np.maximum(np.linalg.norm(nn, axis=0), 1e-300)


def plane_mask(mesh, names) -> np.ndarray:
    """Components normal to the named boundaries where those are planes normal to an axis.

    Returns a boolean ``(dim, nnodes)`` mask: True where a node lies on one of the named
    boundaries and the boundary's normal there is a coordinate axis.  Curved or oblique
    boundaries mask nothing.
    """
    keep = np.zeros(mesh.p.shape, bool)
    for name in names:
        facets = np.asarray((mesh.boundaries or {}).get(name, []), dtype=np.int64)
        if not len(facets):
            continue
        n = facet_normals(mesh, facets)
        for k in range(mesh.dim()):
            axial = np.abs(np.abs(n[k]) - 1.0) < 1e-9
            keep[k, np.unique(mesh.facets[:, facets[axial]])] = True
    return keep


def random_offsets(mesh, amplitude: float, seed: int = 0, keep=None) -> np.ndarray:
    """A seeded uniform random offset of at most ``amplitude`` per component of every node."""
    rng = np.random.default_rng(int(seed))
    d = rng.uniform(-amplitude, amplitude, size=mesh.p.shape)
    if keep is not None:
        d[keep] = 0.0
    return d


def surface_offsets(mesh, facets, amplitude: float, wavelength: float = 0.0, axis: int = 0, depth: float = 0.0,
                    seed: int = 0, keep=None, shortest: float = 0.0) -> np.ndarray:
    """Offsets of the nodes on (and, with ``depth``, below) a surface, along its outward normal.

    The offset of a surface node at coordinate ``s = x[axis]`` is
    ``amplitude cos(2 pi s / wavelength)``.  With ``wavelength = 0`` it is random: a seeded
    uniform value in [-amplitude, amplitude] per node, or, with ``shortest > 0``, a seeded
    random cosine series of ``s`` (:func:`random_cosine_series`), the same surface on every
    mesh (per-node offsets are a defect whose slope grows as the mesh is refined).  With
    ``depth > 0`` a node at distance ``d < depth`` from the nearest surface node moves with
    it, by the factor ``1 - d/depth``, so that the cells under the surface are not sheared
    by a full offset in their top row.

    Parameters
    ----------
    mesh : skfem.Mesh
    facets : ndarray of int
        Boundary facets of the surface.
    amplitude, wavelength, depth : float
        Mesh length units.
    axis : int
        The coordinate along which the cosine runs.
    seed : int
    keep : ndarray of bool, optional
        Components not to move (see :func:`plane_mask`).
    shortest : float
        ``wavelength = 0``: the shortest wavelength of the random series (0: per node).
    """
    nodes, nrm = node_normals(mesh, np.asarray(facets, dtype=np.int64))
    x = mesh.p
    if wavelength > 0:
        f = amplitude * np.cos(2.0 * np.pi * x[axis, nodes] / wavelength)
    elif shortest > 0:
        f = random_cosine_series(x[axis, nodes], (x[axis].min(), x[axis].max()), amplitude, shortest, seed)
    else:
        f = np.random.default_rng(int(seed)).uniform(-amplitude, amplitude, size=len(nodes))
    d = np.zeros_like(x)
    if depth > 0:
        from scipy.spatial import cKDTree

        dist, near = cKDTree(x[:, nodes].T).query(x.T)
        w = np.clip(1.0 - dist / depth, 0.0, 1.0)
        d = (f[near] * w) * nrm[:, near]
    else:
        d[:, nodes] = f * nrm
    if keep is not None:
        d[keep] = 0.0
    return d


def random_cosine_series(s, interval, amplitude: float, shortest: float, seed: int = 0) -> np.ndarray:
    """A seeded random surface ``f(s) = A sum_k c_k cos(k pi (s - s0) / W)``, ``max |f| = amplitude``.

    ``W = s1 - s0`` is the extent of ``interval = (s0, s1)``; the modes are those with
    wavelengths ``2 W / k`` from ``2 W`` down to ``shortest``, and the ``c_k`` are uniform
    in [-1, 1].  Every term is even about both ends, as symmetry sides there need (the
    mirrored surface stays smooth).  ``A`` scales the largest offset on a fixed sampling of
    the interval (64 points per mode, at least 4096) to ``amplitude``, so the surface is the
    same whatever mesh samples it.
    """
    s0, s1 = float(interval[0]), float(interval[1])
    W = s1 - s0
    kmax = int(np.floor(2.0 * W / shortest + 1e-9))
    if kmax < 1:
        raise InputError(f"imperfection.shortest = {shortest:g} is longer than twice the surface ({W:g}): no mode fits")
    k = np.arange(1, kmax + 1)
    c = np.random.default_rng(int(seed)).uniform(-1.0, 1.0, size=kmax)

    def series(t):
        return np.cos(np.pi * np.outer(np.asarray(t, dtype=float) - s0, k) / W) @ c

    fine = np.linspace(s0, s1, max(4096, 64 * kmax))
    return amplitude * series(s) / np.max(np.abs(series(fine)))


def mode_offsets(mesh, basis, mode: np.ndarray, amplitude: float, keep=None) -> np.ndarray:
    """Offsets of the vertices along a displacement field of ``basis`` scaled to a largest component ``amplitude``.

    ``mode`` is a dof vector of the (vector) displacement ``basis``; only its values at the
    mesh vertices are used (a Q2 mode's mid-side values follow from the straight-sided
    geometry).
    """
    nd = mesh.dim()
    d = np.zeros_like(mesh.p)
    dofs = basis.nodal_dofs  # (dim, nvertices)
    for k in range(nd):
        d[k] = mode[dofs[k]]
    if keep is not None:
        d[keep] = 0.0
    k = int(np.argmax(np.abs(d)))
    big = float(d.flat[k])
    if big == 0.0:
        raise InputError("imperfection.kind = \"mode\": the critical mode does not move the mesh vertices")
    # an eigenvector's sign is arbitrary (Lanczos starts from a random vector) and +phi, -phi may
    # lead to different branches: the largest offset is made positive, so that a run repeats
    return d * (amplitude / big)


def moved(mesh, offsets: np.ndarray):
    """A mesh of the same type, topology and named boundaries with its nodes moved by ``offsets``."""
    out = type(mesh)(mesh.p + offsets, mesh.t.copy())
    if mesh.boundaries:
        out = out.with_boundaries(dict(mesh.boundaries))
    if out.subdomains is None and mesh.subdomains:
        out = out.with_subdomains(dict(mesh.subdomains))
    return out


def smallest_edge(mesh) -> float:
    """The shortest element edge (2-D: facet) of ``mesh``."""
    edges = mesh.facets if mesh.dim() == 2 else mesh.edges
    p = mesh.p
    return float(np.min(np.linalg.norm(p[:, edges[0]] - p[:, edges[1]], axis=0)))


def check_valid(before, after, name: str = "imperfection") -> None:
    """Refuse ``after`` (``before`` with moved nodes) if the move inverted an element.

    The Jacobian determinant of the element map at the element's vertices must keep the
    sign it has on ``before`` (scikit-fem's reference elements are not all positively
    oriented).
    """
    e = {2: skfem.ElementQuad1() if before.t.shape[0] == 4 else skfem.ElementTriP1(),
         3: skfem.ElementHex1() if before.t.shape[0] == 8 else skfem.ElementTetP1()}[before.dim()]
    pts = np.array(e.doflocs).T
    j0 = before._mapping().detDF(pts)
    j1 = after._mapping().detDF(pts)
    bad = np.any(j0 * j1 <= 0, axis=1)
    if np.any(bad):
        raise InputError(f"{name}: the moved nodes invert {int(np.sum(bad))} element(s); use a smaller amplitude")
