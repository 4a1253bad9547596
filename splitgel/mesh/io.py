"""Reading meshes from files (Gmsh .msh, VTK, XDMF... anything meshio reads)."""

from __future__ import annotations

import contextlib
import io
import logging
from pathlib import Path

import numpy as np

from ..errors import InputError
from .quality import classify, corner_jacobians, nonorthogonality

log = logging.getLogger(__name__)

#: meshio volume cell type -> (scikit-fem class, number of corner vertices, facet cell types).
#: Higher-order cells are read by their corners (meshio lists corners first), so the
#: geometry is linear: transport needs linear cells, and curved faces then have the chord
#: error of their corners.
_VOLUME_TYPES = {
    "hexahedron": ("MeshHex1", 8, ("quad", "quad8", "quad9")),
    "hexahedron20": ("MeshHex1", 8, ("quad", "quad8", "quad9")),
    "hexahedron27": ("MeshHex1", 8, ("quad", "quad8", "quad9")),
    "tetra": ("MeshTet1", 4, ("triangle", "triangle6")),
    "tetra10": ("MeshTet1", 4, ("triangle", "triangle6")),
    "quad": ("MeshQuad1", 4, ("line", "line3")),
    "quad8": ("MeshQuad1", 4, ("line", "line3")),
    "quad9": ("MeshQuad1", 4, ("line", "line3")),
    "triangle": ("MeshTri1", 3, ("line", "line3")),
    "triangle6": ("MeshTri1", 3, ("line", "line3")),
}
_3D = ("hexahedron", "hexahedron20", "hexahedron27", "tetra", "tetra10")
#: vertices of a facet of each scikit-fem class (corners of the facet cells)
_FACET_CORNERS = {"MeshHex1": 4, "MeshTet1": 3, "MeshQuad1": 2, "MeshTri1": 2}
#: reversal of a 2-D cell's vertex cycle (clockwise -> counter-clockwise)
_FLIP_2D = {"MeshQuad1": [0, 3, 2, 1], "MeshTri1": [0, 2, 1]}


def _hex_order():
    """meshio (VTK/Gmsh) -> scikit-fem vertex order of a hexahedron's corners.

    Taken from scikit-fem's own meshio reader so that the two never disagree.
    """
    from skfem.io.meshio import INV_HEX_MAPPING

    return list(INV_HEX_MAPPING[:8])


def load(path, boundaries=None, dim=None):
    """Read a mesh file into a scikit-fem mesh with named boundaries.

    Lower-dimensional cells carrying a physical group (``gmsh:physical`` with the
    names in ``field_data``) become boundaries under their names; physical groups of
    volume (2-D: surface) cells become subdomains.  The mesh has one cell type (the
    highest-dimensional one present).  Hexahedra are renumbered from the meshio
    (VTK, Gmsh) vertex order to scikit-fem's.  Every corner of every cell is checked:
    2-D cells drawn clockwise (a Gmsh surface whose normal is -z) are reversed,
    degenerate, tangled or inverted 3-D cells are refused.

    Parameters
    ----------
    path : str or Path
    boundaries : dict, optional
        Extra name -> callable(x) -> bool on facet midpoints (boundary facets only),
        added to the tags found in the file: the way to name faces of files that carry
        no physical groups (VTK).
    dim : {2, 3}, optional
        Force the dimension; by default 3 when the file has hexahedra or tetrahedra.

    Returns
    -------
    skfem.Mesh

    Raises
    ------
    InputError
        Missing or unreadable file, no supported cells, several volume cell types,
        2-D cells off a z = const plane, degenerate, tangled or inverted cells,
        facets of a physical group that are not faces of the cells.
    """
    import skfem

    path = Path(path)
    m = _read(path)
    types = [c.type for c in m.cells]
    present = [t for t in _VOLUME_TYPES if t in types]
    if not present:
        # the usual cause: Gmsh saves only elements in physical groups once any is defined
        raise InputError(f"{path}: no hexahedron, tetra, quad or triangle cells (found {sorted(set(types))}); "
                         "with Gmsh, put the volume (2-D: surface) in a physical group too")
    if dim is None:
        dim = 3 if any(t in _3D for t in present) else 2
    volume = [t for t in present if (t in _3D) == (dim == 3)]
    if len(volume) != 1:
        raise InputError(f"{path}: expected one {dim}-D cell type, found {volume or 'none'}")
    vtype = volume[0]
    kind, ncorner, facet_types = _VOLUME_TYPES[vtype]
    if ncorner != m.cells_dict[vtype].shape[1]:
        log.warning("%s: %s cells read by their %d corners (straight edges)", path, vtype, ncorner)
    points = np.asarray(m.points, dtype=float)
    if dim == 2 and points.shape[1] > 2 and np.ptp(points[:, 2]) > 1e-12 * max(np.ptp(points[:, :2]), 1e-300):
        raise InputError(f"{path}: 2-D cells must lie in a plane z = const (z spans {np.ptp(points[:, 2]):g})")
    p = points[:, :dim]
    blocks = [i for i, c in enumerate(m.cells) if c.type == vtype]
    t = np.vstack([m.cells[i].data[:, :ncorner] for i in blocks]).T
    _check_points_and_cells(path, p, t.T, vtype)
    if kind == "MeshHex1":
        t = t[_hex_order()]
    used = np.unique(t)
    # Orphan points (e.g. geometry points of a .msh) would become FiPy vertices
    # without cells; renumber to the used ones only.
    remap = -np.ones(len(p), dtype=np.int64)
    remap[used] = np.arange(len(used))
    p, t = np.ascontiguousarray(p[used].T), remap[t]
    t = _oriented(path, p, t, kind, dim)
    try:
        mesh = getattr(skfem, kind)(p, t)
    except Exception as exc:
        raise InputError(f"{path}: malformed {vtype} cells: {exc}") from None

    tags = _physical_facets(path, m, mesh, facet_types, remap)
    for name, test in (boundaries or {}).items():
        tags[name] = mesh.facets_satisfying(test, boundaries_only=True)
    if tags:
        mesh = mesh.with_boundaries(tags)
    subdomains = _physical_cells(m, blocks)
    if subdomains:
        mesh = mesh.with_subdomains(subdomains)
    angle = nonorthogonality(mesh)
    log.info("read %s: %s, %d elements, boundaries %s; largest non-orthogonality %.1f deg (facet %d)",
             path, kind, mesh.t.shape[1], {k: len(v) for k, v in tags.items()}, angle.max(), angle.argmax())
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


def _read(path: Path):
    """meshio's mesh of ``path``, or an InputError of one line."""
    import meshio

    if not path.is_file():
        raise InputError(f"mesh file not found: {path}")
    said = io.StringIO()
    try:
        # meshio prints its own complaint to stderr and calls sys.exit() when no reader
        # recognises the file: keep that off the user's terminal, report it as one line
        with contextlib.redirect_stderr(said), contextlib.redirect_stdout(said):
            return meshio.read(path)
    except (Exception, SystemExit) as exc:
        text = " ".join(said.getvalue().split())
        why = " ".join(str(exc).split()) if not isinstance(exc, SystemExit) else ""
        raise InputError(f"cannot read mesh file {path}: {why or text or 'unknown or malformed format'}") from None


def _oriented(path, p, t, kind, dim):
    """``t`` with clockwise 2-D cells reversed; InputError naming the first bad cell."""
    detj = corner_jacobians(p, t, kind)
    if kind == "MeshTet1":
        # a tetrahedron cannot fold, and scikit-fem takes either vertex order (its own
        # unit mesh is negative in this sense): only flat ones are wrong
        detj = np.abs(detj)
    _, negative, bad = classify(detj, p, t)
    if bad.any():
        k = int(np.argmax(bad))
        word = "tangled" if detj[:, k].min() < 0 < detj[:, k].max() else "degenerate"
        raise InputError(f"{path}: cell {k} (of {t.shape[1]}, from 0) is {word}: corner Jacobians "
                         f"{detj[:, k].min():.3g} to {detj[:, k].max():.3g} ({int(bad.sum())} such cells)")
    if negative.any():
        if dim == 3:
            k = int(np.argmax(negative))
            raise InputError(f"{path}: cell {k} (of {t.shape[1]}, from 0) is inverted (negative Jacobian at every "
                             f"corner; {int(negative.sum())} such cells): check the file's vertex order")
        # a Gmsh surface meshed with its normal along -z lists vertices clockwise: the
        # same cells, only the cycle reversed
        t = t.copy()
        t[:, negative] = t[_FLIP_2D[kind]][:, negative]
        log.info("%s: %d of %d clockwise cells reversed", path, int(negative.sum()), t.shape[1])
    return t


def _names(m) -> dict:
    return {int(data[0]): name for name, data in (m.field_data or {}).items()}


def _physical_facets(path, m, mesh, facet_types, remap):
    """Facet indices of each named physical group of facet cells."""
    phys = m.cell_data.get("gmsh:physical")
    if phys is None:
        return {}
    names = _names(m)
    nv = _FACET_CORNERS[type(mesh).__name__]
    # Facets are matched by their sorted vertex sets.
    key_of = {tuple(k): i for i, k in enumerate(np.sort(mesh.facets, axis=0).T)}
    tags: dict[str, list] = {}
    missing: dict[str, int] = {}
    for block, ids in zip(m.cells, phys):
        if block.type not in facet_types:
            continue
        verts = remap[block.data[:, :nv]]
        for row, tag in zip(np.sort(verts, axis=1), ids):
            name = names.get(int(tag), str(int(tag)))
            f = key_of.get(tuple(row)) if np.all(row >= 0) else None
            if f is None:
                missing[name] = missing.get(name, 0) + 1
            else:
                tags.setdefault(name, []).append(f)
    if missing:
        name, count = next(iter(missing.items()))
        raise InputError(f"{path}: {count} facets of physical group {name!r} are not faces of the mesh's cells "
                         "(a non-conforming or inconsistent file)")
    return {k: np.unique(np.asarray(v, dtype=np.int64)) for k, v in tags.items()}


def _physical_cells(m, blocks):
    """Cell indices of each named physical group of the volume cells."""
    phys = m.cell_data.get("gmsh:physical")
    if phys is None:
        return {}
    names = _names(m)
    ids = np.concatenate([np.asarray(phys[i]) for i in blocks])
    return {names.get(int(tag), str(int(tag))): np.nonzero(ids == tag)[0] for tag in np.unique(ids)}
