"""The FiPy (finite-volume) view of the project's one scikit-fem mesh.

FiPy's general mesh classes accept scikit-fem's own arrays, so the view needs no
renumbering: FiPy cell ``k`` is scikit-fem element ``k`` and FiPy face ``f`` is
scikit-fem facet ``f``.  Boundary tags in ``skmesh.boundaries`` (facet indices)
therefore become face masks directly.

Only quadrilateral and hexahedral meshes are accepted: FiPy's two-point diffusion
is consistent only where the line between neighbouring cell centres is normal to
the shared face, which holds on (near-)rectangular quads/hexes but not on
triangles/tetrahedra (see STACK.md: no convergence on triangles, divergence on tets).

Axisymmetric (r-z) meshes are ordinary 2-D meshes with coordinate 0 = r >= 0.
Transport there is weighted by ``2 pi r``: :class:`MeshView` provides the cell
weight (at the cell centre, used for transient and source terms) and the face
weight (at the face centre, used for diffusion coefficients).  For straight faces
and the vertex-mean centre this is the second-order midpoint rule.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ._fipy import fipy, mesh_classes

_log = logging.getLogger(__name__)


def _check_supported(skmesh):
    import skfem

    if isinstance(skmesh, (skfem.MeshQuad2, skfem.MeshHex2)):
        raise InputError(
            "transport needs a linear quad/hex mesh; quadratic geometry "
            f"({type(skmesh).__name__}) is not supported by the FiPy view")
    if isinstance(skmesh, skfem.MeshQuad1):
        return 2
    if isinstance(skmesh, skfem.MeshHex1):
        return 3
    raise InputError(
        f"transport (diffusion/heat) needs a quadrilateral or hexahedral mesh, got "
        f"{type(skmesh).__name__}: FiPy's finite-volume diffusion does not converge on "
        "triangles and diverges on tetrahedra; use triangles/tets only for mechanics-only scenes")


def fipy_mesh(skmesh):
    """Build the FiPy mesh whose cells and faces are ``skmesh``'s elements and facets.

    Parameters
    ----------
    skmesh : skfem.MeshQuad1 or skfem.MeshHex1
        The project's mesh (in its initial, undeformed state).

    Returns
    -------
    fipy.meshes.mesh2D.Mesh2D or fipy.meshes.mesh.Mesh
        Cell ``k`` = element ``k``; face ``f`` = facet ``f``.

    Raises
    ------
    InputError
        For triangle, tetrahedron or quadratic-geometry meshes.
    """
    dim = _check_supported(skmesh)
    Mesh2D, Mesh = mesh_classes()
    cls = Mesh2D if dim == 2 else Mesh
    p = np.ascontiguousarray(skmesh.p, dtype=float)
    return cls(vertexCoords=p, faceVertexIDs=np.asarray(skmesh.facets),
               cellFaceIDs=np.asarray(skmesh.t2f))


def facet_indices(skmesh, names) -> np.ndarray:
    """Union of the facet index sets of the named boundaries of ``skmesh``.

    Parameters
    ----------
    skmesh : skfem.Mesh
    names : str or iterable of str
        Keys of ``skmesh.boundaries``.

    Returns
    -------
    ndarray of int
    """
    if isinstance(names, str):
        names = [names]
    names = list(names)
    bnds = getattr(skmesh, "boundaries", None) or {}
    missing = [n for n in names if n not in bnds]
    if missing:
        raise InputError(f"unknown boundary {missing[0]!r}; the mesh has: "
                         f"{', '.join(sorted(bnds)) or '(no named boundaries)'}")
    if not names:
        return np.zeros(0, dtype=int)
    return np.unique(np.concatenate([np.asarray(bnds[n], dtype=int) for n in names]))


def face_mask(fvmesh, skmesh, names):
    """Boolean FiPy ``FaceVariable`` that selects the facets of ``skmesh.boundaries[name]``.

    Parameters
    ----------
    fvmesh : fipy mesh
        Built by :func:`fipy_mesh` from ``skmesh``.
    skmesh : skfem.Mesh
    names : str or iterable of str
        One boundary name or several (their union).

    Returns
    -------
    fipy.FaceVariable
        ``True`` on the selected faces; ``numpy.asarray(mask)`` gives the array.
    """
    mask = np.zeros(fvmesh.numberOfFaces, dtype=bool)
    mask[facet_indices(skmesh, names)] = True
    return fipy().FaceVariable(mesh=fvmesh, value=mask)


@dataclass
class MeshView:
    """The FiPy view of one scikit-fem mesh plus the geometric weights transport needs.

    Parameters
    ----------
    skmesh : skfem.MeshQuad1 or skfem.MeshHex1
    axisymmetric : bool
        2-D only: coordinate 0 is the radius r (>= 0) and everything is weighted by 2 pi r.

    Attributes
    ----------
    fv : fipy mesh
    dim : int
    cell_weight : ndarray (ncells,)
        1, or ``2 pi r`` at the cell centre.
    face_weight : ndarray (nfaces,)
        1, or ``2 pi r`` at the face centre.
    cell_measure : ndarray (ncells,)
        Cell volume (3-D), area per unit thickness (plane 2-D) or swept volume (axisymmetric).
    """

    skmesh: object
    axisymmetric: bool = False
    fv: object = field(init=False)
    dim: int = field(init=False)
    cell_weight: np.ndarray = field(init=False)
    face_weight: np.ndarray = field(init=False)
    cell_measure: np.ndarray = field(init=False)
    cell_volumes: np.ndarray = field(init=False)

    def __post_init__(self):
        self.fv = fipy_mesh(self.skmesh)
        self.dim = self.skmesh.p.shape[0]
        nc, nf = self.fv.numberOfCells, self.fv.numberOfFaces
        if self.axisymmetric:
            if self.dim != 2:
                raise InputError("axisymmetric transport needs a 2-D (r, z) mesh")
            if np.min(self.skmesh.p[0]) < -1e-12 * max(1.0, np.ptp(self.skmesh.p[0])):
                raise InputError("axisymmetric mesh has negative radius (coordinate 0 is r)")
            self.cell_weight = 2.0 * np.pi * np.asarray(self.fv.cellCenters)[0]
            self.face_weight = 2.0 * np.pi * np.asarray(self.fv.faceCenters)[0]
        else:
            self.cell_weight = np.ones(nc)
            self.face_weight = np.ones(nf)
        # FiPy's cellVolumes come from face centres and normals, which is wrong for hexes
        # with non-planar faces (a distorted 3^3 mesh gave a negative volume, the heat solve
        # lost its maximum principle and reached 669 K): use the exact element volumes
        self.cell_volumes = _element_volumes(self.skmesh)
        self.cell_measure = self.cell_volumes * self.cell_weight
        fc = np.asarray(self.fv.faceCellIDs.filled(-1) if hasattr(self.fv.faceCellIDs, "filled")
                        else self.fv.faceCellIDs)
        #: (2, nfaces) adjacent cells; -1 marks the missing neighbour of a boundary face
        self.face_cells = fc

    @property
    def ncells(self) -> int:
        return self.fv.numberOfCells

    @property
    def nfaces(self) -> int:
        return self.fv.numberOfFaces

    def mask(self, names):
        """Boolean FaceVariable of the named boundaries (see :func:`face_mask`)."""
        return face_mask(self.fv, self.skmesh, names)

    def cell_values(self, value, name="value") -> np.ndarray:
        """``value`` (scalar or (ncells,)) as a float array of shape (ncells,), checked."""
        a = np.asarray(value, dtype=float)
        if a.ndim == 0:
            return np.full(self.ncells, float(a))
        if a.shape != (self.ncells,):
            raise InputError(f"{name} must have shape ({self.ncells},), got {a.shape}")
        return a

    def cell_tensor(self, value, name="tensor") -> np.ndarray:
        """``value`` as (dim, dim, ncells): scalar, (ncells,), or (dim, dim, ncells)."""
        a = np.asarray(value, dtype=float)
        d, n = self.dim, self.ncells
        if a.ndim == 0 or a.shape == (n,):
            return np.eye(d)[:, :, None] * self.cell_values(a, name)[None, None, :]
        if a.shape == (d, d):
            return np.broadcast_to(a[:, :, None], (d, d, n)).copy()
        if a.shape != (d, d, n):
            raise InputError(f"{name} must have shape ({d}, {d}, {n}), got {a.shape}")
        return a

    def faces_from_cells(self, K, average="harmonic") -> np.ndarray:
        """Interpolate a cell tensor field (dim, dim, ncells) to faces (dim, dim, nfaces).

        Parameters
        ----------
        K : ndarray (dim, dim, ncells)
            Symmetric positive (semi-)definite per cell.
        average : {"harmonic", "arithmetic"}
            Harmonic = ``((K_a^{-1} + K_b^{-1}) / 2)^{-1}``, the series-conductor mean that
            keeps the flux continuous across a coefficient jump (and makes a face with a
            nearly non-conducting neighbour nearly closed).  Boundary faces take the
            adjacent cell's value.

        Returns
        -------
        ndarray (dim, dim, nfaces)
        """
        memo = getattr(self, "_faces_memo", None)
        if memo is not None and memo[0] == average and memo[1].shape == K.shape and np.array_equal(memo[1], K):
            return memo[2].copy()
        a, b = self.face_cells
        b = np.where(b < 0, a, b)
        Ka = np.moveaxis(K[:, :, a], -1, 0)
        Kb = np.moveaxis(K[:, :, b], -1, 0)
        if average == "arithmetic":
            Kf = 0.5 * (Ka + Kb)
        elif average == "harmonic":
            Kf = _harmonic(Ka, Kb)
        else:
            raise InputError(f"unknown face average {average!r}; use 'harmonic' or 'arithmetic'")
        Kf = np.ascontiguousarray(np.moveaxis(Kf, 0, -1))
        # the solvent solve asks for the same faces three times (divergence, matrix, inflow)
        self._faces_memo = (average, np.array(K, float), Kf.copy())
        return Kf


def _adjugate(S):
    """Adjugate and determinant of stacked 2x2 or 3x3 matrices (n, d, d), in closed form.

    The harmonic face mean needs one per face at every residual of a coupled step; on 2000
    faces it takes 1.1 ms this way against 2.2 ms with batched LAPACK solves."""
    if S.shape[1] == 2:
        adj = np.empty_like(S)
        adj[:, 0, 0], adj[:, 1, 1] = S[:, 1, 1], S[:, 0, 0]
        adj[:, 0, 1], adj[:, 1, 0] = -S[:, 0, 1], -S[:, 1, 0]
        return adj, S[:, 0, 0] * S[:, 1, 1] - S[:, 0, 1] * S[:, 1, 0]
    a = [[S[:, i, j] for j in range(3)] for i in range(3)]
    adj = np.empty_like(S)
    for i in range(3):
        for j in range(3):
            # adj[i, j] = cofactor of S[j, i]
            r0, r1 = [k for k in range(3) if k != j]
            c0, c1 = [k for k in range(3) if k != i]
            adj[:, i, j] = (-1) ** (i + j) * (a[r0][c0] * a[r1][c1] - a[r0][c1] * a[r1][c0])
    return adj, np.einsum("nj,nj->n", S[:, 0, :], adj[:, :, 0])


def _harmonic(Ka, Kb):
    """Matrix harmonic mean of stacked SPD matrices, exact where they are equal.

    ``((Ka^-1 + Kb^-1) / 2)^-1 = 2 Ka (Ka + Kb)^-1 Kb``: one small inverse per face
    instead of three, and a zero (dry, non-conducting) cell gives a closed face without a
    guard on its inverse.
    """
    same = np.all(Ka == Kb, axis=(1, 2))
    out = Ka.copy()
    idx = ~same
    if np.any(idx):
        A, B = Ka[idx], Kb[idx]
        adj, det = _adjugate(A + B)
        ok = np.abs(det) > 0
        sub = np.zeros_like(A)
        if np.any(ok):
            sub[ok] = (2.0 / det[ok])[:, None, None] * (A[ok] @ adj[ok] @ B[ok])
            # symmetric in exact arithmetic: keep it so to round-off
            sub[ok] = 0.5 * (sub[ok] + np.swapaxes(sub[ok], 1, 2))
        out[idx] = sub
    return out


def _element_volumes(skmesh) -> np.ndarray:
    """Exact volumes (areas in 2-D) of linear quads / hexes: Gauss rule exact for det of the map."""
    import skfem

    elem = skfem.ElementHex1() if skmesh.p.shape[0] == 3 else skfem.ElementQuad1()
    return skfem.CellBasis(skmesh, elem, intorder=3).dx.sum(axis=1)
