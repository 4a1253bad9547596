"""A short description of a mesh, for logs and run summaries."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MeshInfo:
    """Sizes of a mesh.

    Attributes
    ----------
    kind : str
        scikit-fem class name (``MeshHex``...).
    dim, nvertices, nelements, nfacets : int
    h : float
        Largest edge length.
    bbox : tuple of (min, max) per axis
    boundaries : dict
        Name -> number of facets.
    """

    kind: str
    dim: int
    nvertices: int
    nelements: int
    nfacets: int
    h: float
    bbox: tuple
    boundaries: dict


def info(mesh) -> MeshInfo:
    """:class:`MeshInfo` of a scikit-fem mesh."""
    edges = mesh.facets if mesh.dim() == 2 else mesh.edges
    h = float(np.max(np.linalg.norm(mesh.p[:, edges[0]] - mesh.p[:, edges[1]], axis=0)))
    bbox = tuple((float(a), float(b)) for a, b in zip(mesh.p.min(1), mesh.p.max(1)))
    bnd = {k: int(len(v)) for k, v in (mesh.boundaries or {}).items()}
    return MeshInfo(type(mesh).__name__, mesh.dim(), mesh.p.shape[1], mesh.t.shape[1],
                    mesh.facets.shape[1], h, bbox, bnd)
