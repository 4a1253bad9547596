"""Reading meshes from files (Gmsh .msh, VTK, XDMF... anything meshio reads)."""

from __future__ import annotations

import logging
import contextlib
import io
from pathlib import Path

import numpy as np

from ..errors import InputError

log = logging.getLogger(__name__)

#: meshio cell type -> (scikit-fem mesh class name, facet cell types)
_VOLUME_TYPES = {
    "hexahedron": ("MeshHex", ("quad",)),
    "tetra": ("MeshTet", ("triangle",)),
    "quad": ("MeshQuad", ("line",)),
    "triangle": ("MeshTri", ("line",)),
}
_ORDER = ["hexahedron", "tetra", "quad", "triangle"]


def load(path, boundaries=None, dim=None):
    """Read a mesh file into a scikit-fem mesh with named boundaries.

    Lower-dimensional cells carrying a physical group (``gmsh:physical`` with the
    names in ``field_data``) become boundaries under their names.  The mesh has
    one cell type (the highest-dimensional one present).

    Parameters
    ----------
    path : str or Path
    boundaries : dict, optional
        Extra name -> callable(x) -> bool on facet midpoints, added to the tags
        found in the file (e.g. for files without physical groups).
    dim : {2, 3}, optional
        Force the dimension; by default 2 when all z coordinates are equal.

    Returns
    -------
    skfem.Mesh

    Raises
    ------
    InputError
        Missing or unreadable file, no supported cells, several volume cell types.
    """
    import meshio
    import skfem

    path = Path(path)
    if not path.is_file():
        raise InputError(f"mesh file not found: {path}")
    said = io.StringIO()
    try:
        # meshio prints its own complaint to stderr and calls sys.exit() when no reader
        # recognises the file: keep that off the user's terminal, report it as one line
        with contextlib.redirect_stderr(said), contextlib.redirect_stdout(said):
            m = meshio.read(path)
    except (Exception, SystemExit) as exc:
        text = " ".join(said.getvalue().split())
        why = str(exc) if not isinstance(exc, SystemExit) else ""
        raise InputError(f"cannot read mesh file {path}: {why or text or 'unknown or malformed format'}") from None

    types = [c.type for c in m.cells]
    present = [t for t in _ORDER if t in types]
    if not present:
        raise InputError(f"{path}: no hexahedron, tetra, quad or triangle cells (found {sorted(set(types))})")
    if dim is None:
        dim = 3 if present[0] in ("hexahedron", "tetra") else 2
    volume = [t for t in present if (t in ("hexahedron", "tetra")) == (dim == 3)]
    if len(volume) != 1:
        raise InputError(f"{path}: expected one {dim}-D cell type, found {volume or 'none'}")
    vtype = volume[0]
    cls_name, facet_types = _VOLUME_TYPES[vtype]
    p = np.asarray(m.points, dtype=float)[:, :dim]
    t = np.vstack([c.data for c in m.cells if c.type == vtype])
    _check_points_and_cells(path, p, t, vtype)
    used = np.unique(t)
    # Orphan points (e.g. geometry points of a .msh) would become FiPy vertices
    # without cells; renumber to the used ones only.
    remap = -np.ones(len(p), dtype=np.int64)
    remap[used] = np.arange(len(used))
    try:
        mesh = getattr(skfem, cls_name)(p[used].T, remap[t].T)
    except Exception as exc:
        raise InputError(f"{path}: malformed {vtype} cells: {exc}") from None

    _check_cell_volumes(path, mesh, vtype)
    tags = _physical_facets(m, mesh, facet_types, remap)
    for name, test in (boundaries or {}).items():
        tags[name] = mesh.facets_satisfying(test, boundaries_only=True)
    if tags:
        mesh = mesh.with_boundaries(tags)
    log.info("read %s: %s, %d elements, boundaries %s", path, cls_name, mesh.t.shape[1], sorted(tags))
    return mesh


def _check_points_and_cells(path, p, t, vtype) -> None:
    """Refuse non-finite coordinates, out-of-range connectivity and cells with a repeated vertex."""
    bad = np.flatnonzero(~np.all(np.isfinite(p), axis=1))
    if bad.size:
        raise InputError(f"{path}: {bad.size} point coordinates are not finite (first: point {int(bad[0])})")
    out = np.flatnonzero(np.any((t < 0) | (t >= len(p)), axis=1))
    if out.size:
        k = int(out[0])
        idx = int(t[k][(t[k] < 0) | (t[k] >= len(p))][0])
        raise InputError(f"{path}: {vtype} cell {k} refers to point {idx}, but the file has {len(p)} points "
                         "(numbered from 0)")
    srt = np.sort(t, axis=1)
    rep = np.flatnonzero(np.any(srt[:, 1:] == srt[:, :-1], axis=1))
    if rep.size:
        raise InputError(f"{path}: {rep.size} {vtype} cells are degenerate (a vertex repeated; first: "
                         f"cell {int(rep[0])})")


#: the centre of each reference cell, where the Jacobian of a degenerate cell vanishes
_REF_CENTRE = {"hexahedron": 0.5, "quad": 0.5, "tetra": 0.25, "triangle": 1 / 3}


def _check_cell_volumes(path, mesh, vtype) -> None:
    """Refuse cells of (numerically) zero volume: their Jacobian at the centre vanishes."""
    dim = mesh.p.shape[0]
    centre = np.full((dim, 1), _REF_CENTRE[vtype])
    mapping = mesh.mapping()
    # the determinant by hand: skfem's detDF raises (without saying where) on a zero one
    J = np.array([[mapping.J(i, j, centre)[:, 0] for j in range(dim)] for i in range(dim)])
    det = np.abs(np.linalg.det(np.moveaxis(J, -1, 0)))
    extent = float(np.max(np.ptp(mesh.p, axis=1))) if mesh.p.shape[1] > 1 else 0.0
    # relative to the size a cell of the bounding box would have; 1e-12 leaves real slivers alone
    scale = (extent ** dim) / max(1, mesh.t.shape[1])
    flat = np.flatnonzero(~(det > 1e-12 * scale)) if scale > 0 else np.arange(mesh.t.shape[1])
    if flat.size:
        raise InputError(f"{path}: {flat.size} {vtype} cells are degenerate (zero volume; first: cell "
                         f"{int(flat[0])})")


def _physical_facets(m, mesh, facet_types, remap):
    """Facet indices of each named physical group of facet cells."""
    phys = m.cell_data.get("gmsh:physical")
    if phys is None:
        return {}
    names = {}
    for name, data in (m.field_data or {}).items():
        names[int(data[0])] = name
    # Facets are matched by their sorted vertex sets.
    nf = mesh.facets.shape[0]
    key_of = {tuple(k): i for i, k in enumerate(np.sort(mesh.facets, axis=0).T)}
    tags: dict[str, list] = {}
    for block, ids in zip(m.cells, phys):
        if block.type not in facet_types:
            continue
        verts = remap[block.data]
        for row, tag in zip(np.sort(verts, axis=1), ids):
            if row.shape[0] != nf or np.any(row < 0):
                continue
            f = key_of.get(tuple(row))
            if f is not None:
                tags.setdefault(names.get(int(tag), str(int(tag))), []).append(f)
    return {k: np.unique(np.asarray(v, dtype=np.int64)) for k, v in tags.items()}
