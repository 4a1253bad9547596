"""Meshes: plain scikit-fem meshes with named boundaries.

The one mesh object of splitgel is a scikit-fem mesh (``MeshHex``, ``MeshQuad``,
``MeshTet``, ``MeshTri``) whose ``boundaries`` map names to facet indices.  The
transport view (FiPy) is built from ``mesh.p``, ``mesh.facets`` and ``mesh.t2f``, so
element k is FiPy cell k: nothing here reorders a mesh after it has been tagged.
"""

from .builders import annulus, axisym_disk, box, layer
from .distort import distort
from .info import MeshInfo, info
from .io import load

__all__ = ["box", "layer", "axisym_disk", "annulus", "load", "distort", "MeshInfo", "info"]
