"""Meshes made by the gmsh wheel for the reader's tests, with what the gmsh model says.

Each maker writes a ``.msh`` (format 4.1) and returns a :class:`Made`: the file, the
exact volume (area in 2-D) of the geometry, whether its boundary is curved (then a mesh
volume carries a chord error), and the number of facet elements gmsh put in each
physical group (counted from the gmsh model itself, not from the file).
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass
from pathlib import Path

SIDE, RADIUS, THICK = 3.0, 1.0, 1.0
#: holey film unit cell (docs/model.md section 8, Fig. 13): quarter holes at the four corners
HOLEY_AREA = SIDE**2 - math.pi * RADIUS**2
#: the transfinite block's base: a trapezoid (polygonal, so its volume is exact)
TRAPEZOID = [(0.0, 0.0), (3.0, 0.0), (2.4, 1.0), (0.6, 1.2)]


def _shoelace(pts):
    return 0.5 * abs(sum(x0 * y1 - x1 * y0 for (x0, y0), (x1, y1) in zip(pts, pts[1:] + pts[:1])))


@dataclass
class Made:
    path: Path
    exact: float
    curved: bool
    facets: dict          # physical group name -> number of facet elements in the gmsh model
    dim: int


@contextlib.contextmanager
def _session(name):
    import gmsh

    gmsh.initialize(["-noenv"] if False else [])
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add(name)
        yield gmsh
    finally:
        gmsh.finalize()


def _facet_count(gmsh, dim, tags):
    n = 0
    for tag in tags:
        _, elems, _ = gmsh.model.mesh.getElements(dim, tag)
        n += sum(len(e) for e in elems)
    return n


def _physical(gmsh, dim, groups, volume_tags):
    """Name the facet groups (dict name -> entity tags) and the body; count facets per group."""
    for name, tags in groups.items():
        gmsh.model.addPhysicalGroup(dim - 1, tags, name=name)
    gmsh.model.addPhysicalGroup(dim, volume_tags, name="gel")


def _holey_surface_occ(gmsh, lc):
    occ = gmsh.model.occ
    sq = occ.addRectangle(0, 0, 0, SIDE, SIDE)
    disks = [(2, occ.addDisk(x, y, 0, RADIUS, RADIUS)) for x in (0, SIDE) for y in (0, SIDE)]
    occ.cut([(2, sq)], disks)
    occ.synchronize()
    gmsh.option.setNumber("Mesh.MeshSizeMax", lc)


def _classify_2d(gmsh):
    """Boundary curves of the holey square by where they lie."""
    groups = {"xmin": [], "xmax": [], "ymin": [], "ymax": [], "holes": []}
    for _, c in gmsh.model.getEntities(1):
        x0, y0, _, x1, y1, _ = gmsh.model.getBoundingBox(1, c)
        if abs(x1 - x0) < 1e-5:
            groups["xmin" if x0 < 1e-5 else "xmax"].append(c)
        elif abs(y1 - y0) < 1e-5:
            groups["ymin" if y0 < 1e-5 else "ymax"].append(c)
        else:
            groups["holes"].append(c)
    return groups


def _classify_3d(gmsh, other="holes"):
    """Boundary surfaces of the cell: on the planes of its box, or ``other`` (holes, notch)."""
    groups = {"bottom": [], "top": [], "xmin": [], "xmax": [], "ymin": [], "ymax": [], other: []}
    planes = [(2, 0.0, "bottom"), (2, THICK, "top"), (0, 0.0, "xmin"), (0, SIDE, "xmax"),
              (1, 0.0, "ymin"), (1, SIDE, "ymax")]
    for _, s in gmsh.model.getEntities(2):
        box = gmsh.model.getBoundingBox(2, s)
        lo, hi = box[:3], box[3:]
        name = next((nm for k, at, nm in planes if abs(lo[k] - at) < 1e-5 and abs(hi[k] - at) < 1e-5), other)
        groups[name].append(s)
    return groups


def _write(gmsh, path, dim, groups, exact, curved):
    gmsh.write(str(path))
    facets = {name: _facet_count(gmsh, dim - 1, tags) for name, tags in groups.items()}
    return Made(Path(path), exact, curved, facets, dim)


def holey_2d(path, element="quad", variant="recombined", lc=0.35):
    """The holey cell's section (quads or triangles); variant recombined/subdivided/refined."""
    with _session("holey2d") as gmsh:
        _holey_surface_occ(gmsh, lc)
        if element == "quad":
            gmsh.option.setNumber("Mesh.RecombineAll", 1)
            if variant == "subdivided":
                gmsh.option.setNumber("Mesh.SubdivisionAlgorithm", 1)
        groups = _classify_2d(gmsh)
        _physical(gmsh, 2, groups, [s for _, s in gmsh.model.getEntities(2)])
        gmsh.model.mesh.generate(2)
        if variant == "refined":
            gmsh.model.mesh.refine()
        return _write(gmsh, path, 2, groups, HOLEY_AREA, True)


def trapezoid_2d(path, element="quad", clockwise=False, n=(6, 4)):
    """A transfinite trapezoid (structured quads, or triangles); optionally drawn clockwise."""
    with _session("trap2d") as gmsh:
        geo = gmsh.model.geo
        pts = TRAPEZOID[::-1] if clockwise else TRAPEZOID
        ids = [geo.addPoint(x, y, 0) for x, y in pts]
        lines = [geo.addLine(ids[i], ids[(i + 1) % 4]) for i in range(4)]
        loop = geo.addCurveLoop(lines)
        s = geo.addPlaneSurface([loop])
        for k, ln in enumerate(lines):
            geo.mesh.setTransfiniteCurve(ln, n[k % 2] + 1)
        geo.mesh.setTransfiniteSurface(s)
        if element == "quad":
            geo.mesh.setRecombine(2, s)
        geo.synchronize()
        # name each side by its place in the trapezoid, whichever way it was drawn
        order = ["ymin", "xmax", "ymax", "xmin"]
        names = order if not clockwise else [order[(2 - k) % 4] for k in range(4)]
        groups = {name: [ln] for name, ln in zip(names, lines)}
        _physical(gmsh, 2, groups, [s])
        gmsh.model.mesh.generate(2)
        return _write(gmsh, path, 2, groups, _shoelace(TRAPEZOID), False)


def holey_3d(path, element="hex", variant="extruded", lc=0.35, layers=4):
    """The holey cell: extruded (hex: recombined quads), or OCC volume (hex: subdivided)."""
    with _session("holey3d") as gmsh:
        occ = gmsh.model.occ
        if variant == "extruded":
            sq = occ.addRectangle(0, 0, 0, SIDE, SIDE)
            disks = [(2, occ.addDisk(x, y, 0, RADIUS, RADIUS)) for x in (0, SIDE) for y in (0, SIDE)]
            (base,), _ = occ.cut([(2, sq)], disks)
            occ.extrude([base], 0, 0, THICK, numElements=[layers], recombine=element == "hex")
            occ.synchronize()
            if element == "hex":
                gmsh.option.setNumber("Mesh.RecombineAll", 1)
        else:
            box = occ.addBox(0, 0, 0, SIDE, SIDE, THICK)
            cyl = [(3, occ.addCylinder(x, y, 0, 0, 0, THICK, RADIUS)) for x in (0, SIDE) for y in (0, SIDE)]
            occ.cut([(3, box)], cyl)
            occ.synchronize()
            if element == "hex":
                gmsh.option.setNumber("Mesh.RecombineAll", 1)
                gmsh.option.setNumber("Mesh.SubdivisionAlgorithm", 2)
        gmsh.option.setNumber("Mesh.MeshSizeMax", lc)
        groups = _classify_3d(gmsh)
        _physical(gmsh, 3, groups, [v for _, v in gmsh.model.getEntities(3)])
        gmsh.model.mesh.generate(3)
        if variant == "refined":
            gmsh.model.mesh.refine()
        return _write(gmsh, path, 3, groups, HOLEY_AREA * THICK, True)


def notched_3d(path, element="hex", lc=0.5):
    """A 3 x 3 x 1 block minus a 1 x 1 corner notch, meshed as a volume (hex: subdivided)."""
    with _session("notch3d") as gmsh:
        occ = gmsh.model.occ
        occ.cut([(3, occ.addBox(0, 0, 0, SIDE, SIDE, THICK))], [(3, occ.addBox(2, 2, 0, 1, 1, THICK))])
        occ.synchronize()
        if element == "hex":
            gmsh.option.setNumber("Mesh.RecombineAll", 1)
            gmsh.option.setNumber("Mesh.SubdivisionAlgorithm", 2)
        gmsh.option.setNumber("Mesh.MeshSizeMax", lc)
        gmsh.model.mesh.setSize(gmsh.model.getEntities(0), lc)
        groups = _classify_3d(gmsh, "notch")
        _physical(gmsh, 3, groups, [v for _, v in gmsh.model.getEntities(3)])
        gmsh.model.mesh.generate(3)
        return _write(gmsh, path, 3, groups, (SIDE**2 - 1.0) * THICK, False)


def trapezoid_3d(path, element="hex", n=(5, 3, 2), height=0.8):
    """The trapezoid extruded as a transfinite block (structured hexes, or tets)."""
    with _session("trap3d") as gmsh:
        geo = gmsh.model.geo
        ids = [geo.addPoint(x, y, 0) for x, y in TRAPEZOID]
        lines = [geo.addLine(ids[i], ids[(i + 1) % 4]) for i in range(4)]
        s = geo.addPlaneSurface([geo.addCurveLoop(lines)])
        for k, ln in enumerate(lines):
            geo.mesh.setTransfiniteCurve(ln, n[k % 2] + 1)
        geo.mesh.setTransfiniteSurface(s)
        hexes = element == "hex"
        if hexes:
            geo.mesh.setRecombine(2, s)
        out = geo.extrude([(2, s)], 0, 0, height, numElements=[n[2]], recombine=hexes)
        geo.synchronize()
        top, vol, sides = out[0][1], out[1][1], [e[1] for e in out[2:]]
        names = ["ymin", "xmax", "ymax", "xmin"]
        groups = {"bottom": [s], "top": [top], **{nm: [t] for nm, t in zip(names, sides)}}
        _physical(gmsh, 3, groups, [vol])
        gmsh.model.mesh.generate(3)
        return _write(gmsh, path, 3, groups, _shoelace(TRAPEZOID) * height, False)
