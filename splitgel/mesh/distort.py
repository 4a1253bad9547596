"""Random node perturbation for patch tests."""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .imperfection import moved, smallest_edge


def distort(mesh, amount=0.2, seed=0):
    """Move nodes randomly, keeping boundary nodes on their faces.

    Each node moves by up to ``amount`` times the smallest edge length in each
    direction.  Components normal to a bounding-box plane the node lies on are
    not perturbed (face nodes slide in their face, edge nodes along their edge,
    corners stay); boundary nodes that are not on a bounding-box plane do not
    move at all, so curved boundaries keep their shape.  Element order and
    boundary tags are unchanged.

    Parameters
    ----------
    mesh : skfem.Mesh
    amount : float
        Relative perturbation, in [0, 0.4) to keep elements valid.
    seed : int
        Seed of the random generator (reproducible meshes).

    Returns
    -------
    skfem.Mesh
        A new mesh of the same type with the same ``t`` and ``boundaries``.
    """
    if not 0.0 <= amount < 0.4:
        raise InputError(f"distort amount must be in [0, 0.4), got {amount}")
    p = mesh.p.copy()
    h = smallest_edge(mesh)
    rng = np.random.default_rng(seed)
    delta = rng.uniform(-amount * h, amount * h, size=p.shape)
    lo, hi = p.min(axis=1, keepdims=True), p.max(axis=1, keepdims=True)
    tol = 1e-9 * (hi - lo)
    delta[(np.abs(p - lo) < tol) | (np.abs(p - hi) < tol)] = 0.0
    on_plane = np.zeros(p.shape[1], bool)
    on_plane[np.unique(mesh.facets[:, mesh.boundary_facets()])] = True
    planar = np.any((np.abs(p - lo) < tol) | (np.abs(p - hi) < tol), axis=0)
    delta[:, on_plane & ~planar] = 0.0
    return moved(mesh, delta)
