"""Worked example: the holey-film unit cell meshed in hexahedra by Gmsh, for splitgel.

The cell of docs/model.md section 8 (Fig. 13): a 3 x 3 square with quarter holes of radius 1
at its four corners, 1 thick.  Hexahedra come from a 2-D mesh recombined into quads and
extruded in layers; every face splitgel will refer to is a named physical group, and so
is the volume (once any physical group exists, Gmsh saves only elements that are in one).

Two meshings of the same cell:

* recombined (the default): an unstructured 2-D mesh recombined into quads, extruded; its
  cells around the holes are skewed (38.5 deg) and it is not symmetric about the diagonals;
* ``--structured``: transfinite blocks (each quarter hole's quadrant split along its diagonal
  into two four-sided patches meeting at the cell centre), graded towards the holes.  The mesh
  is mirror-symmetric about both diagonals, so the symmetric (D4) state of the holey film
  stays symmetric unless a stated imperfection breaks it (``studies/holey_film.toml``); and
  it refines by whole numbers of cells (``--arc``, ``--radial``, ``--layers``), for the mesh
  sequences of ``studies/fig13_holey_film.py``.

Run::

    pip install gmsh
    python docs/examples/gmsh_holey_cell.py studies/holey_cell.msh
    splitgel run studies/holey_cell.toml --out runs/holey --set time.end=0.05
    python docs/examples/gmsh_holey_cell.py studies/holey_film.msh --structured --arc 3 --radial 3 --layers 2
"""

from __future__ import annotations

import argparse
import logging
import math

log = logging.getLogger("gmsh_holey_cell")


def holey_cell(path, side=3.0, radius=1.0, thickness=1.0, size=0.35, layers=4):
    """Write the cell's hexahedral mesh to ``path`` (Gmsh .msh).

    Parameters
    ----------
    path : str or Path
    side, radius, thickness : float
        Square side, hole radius (holes centred at the corners), extrusion height.
    size : float
        Largest element size of the 2-D mesh.
    layers : int
        Hexahedra through the thickness.

    Returns
    -------
    dict
        Physical group name -> number of faces Gmsh put in it.
    """
    import gmsh

    gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", 0)  # no console chatter (and it runs headless)
        gmsh.model.add("holey_cell")
        occ = gmsh.model.occ
        square = occ.addRectangle(0, 0, 0, side, side)
        holes = [(2, occ.addDisk(x, y, 0, radius, radius)) for x in (0, side) for y in (0, side)]
        (base,), _ = occ.cut([(2, square)], holes)
        # recombine=True extrudes quads into hexahedra (False would give prisms/tets)
        occ.extrude([base], 0, 0, thickness, numElements=[layers], recombine=True)
        occ.synchronize()
        gmsh.option.setNumber("Mesh.RecombineAll", 1)      # the base triangles -> quads
        gmsh.option.setNumber("Mesh.MeshSizeMax", size)
        groups = _name_faces(gmsh, side, thickness)
        for name, tags in groups.items():
            gmsh.model.addPhysicalGroup(2, tags, name=name)
        gmsh.model.addPhysicalGroup(3, [v for _, v in gmsh.model.getEntities(3)], name="gel")
        gmsh.model.mesh.generate(3)
        gmsh.write(str(path))
        counts = {}
        for name, tags in groups.items():
            counts[name] = sum(len(e) for t in tags for e in gmsh.model.mesh.getElements(2, t)[1])
        return counts
    finally:
        gmsh.finalize()


def holey_cell_structured(path, side=3.0, radius=1.0, thickness=1.0, arc=3, radial=3, layers=2,
                          progression=1.25):
    """Write the cell as structured (transfinite) hexahedra to ``path``; return the hex count.

    Each corner's quadrant ``side/2`` square holds a quarter hole; its diagonal splits it into
    two four-sided patches (arc, diagonal, the quadrant's side on the cell's edge, the
    symmetry side), meshed ``arc`` x ``radial`` quads and extruded in ``layers``.  All eight
    patches meet at the cell centre.

    Parameters
    ----------
    path : str or Path
    side, radius, thickness : float
        Square side, hole radius (holes centred at the corners), extrusion height.
    arc : int
        Cells along each 45-degree arc of a hole (and along the half sides opposite).
    radial : int
        Cells from a hole to the cell's centre lines.
    layers : int
        Hexahedra through the thickness.
    progression : float
        Growth of the radial cells away from the hole (> 1: finer at the hole walls, where the
        slits' tips concentrate the stress and the bath's front starts).

    Returns
    -------
    int
        The number of hexahedra.
    """
    import gmsh

    gmsh.initialize([])
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("holey_cell_structured")
        geo = gmsh.model.geo
        h = 0.5 * side
        centre = geo.addPoint(h, h, 0)
        surfaces = []
        for cx, cy in ((0.0, 0.0), (side, 0.0), (0.0, side), (side, side)):
            sx, sy = (1.0 if cx == 0.0 else -1.0), (1.0 if cy == 0.0 else -1.0)
            c = geo.addPoint(cx, cy, 0)
            d = radius / math.sqrt(2.0)
            p0 = geo.addPoint(cx + sx * radius, cy, 0)          # on the hole, on the y = cy side
            p45 = geo.addPoint(cx + sx * d, cy + sy * d, 0)     # on the hole, on the diagonal
            p90 = geo.addPoint(cx, cy + sy * radius, 0)         # on the hole, on the x = cx side
            e = geo.addPoint(cx + sx * h, cy, 0)                # mid-side of the cell's y = cy edge
            f = geo.addPoint(cx, cy + sy * h, 0)                # mid-side of the cell's x = cx edge
            a1, a2 = geo.addCircleArc(p0, c, p45), geo.addCircleArc(p45, c, p90)
            diag, e_in, f_in = geo.addLine(p45, centre), geo.addLine(p0, e), geo.addLine(p90, f)
            e_c, f_c = geo.addLine(e, centre), geo.addLine(f, centre)
            for ln in (a1, a2, e_c, f_c):
                geo.mesh.setTransfiniteCurve(ln, arc + 1)
            for ln in (diag, e_in, f_in):   # all drawn from the hole outwards
                geo.mesh.setTransfiniteCurve(ln, radial + 1, "Progression", progression)
            for loop in ([a1, diag, -e_c, -e_in], [a2, f_in, f_c, -diag]):
                s = geo.addPlaneSurface([geo.addCurveLoop(loop)])
                geo.mesh.setTransfiniteSurface(s)
                geo.mesh.setRecombine(2, s)
                surfaces.append(s)
        out = geo.extrude([(2, s) for s in surfaces], 0, 0, thickness, numElements=[layers], recombine=True)
        geo.synchronize()
        vols = [t for dim, t in out if dim == 3]
        groups = _classify(gmsh, surfaces, side, radius, thickness)
        for name, tags in groups.items():
            gmsh.model.addPhysicalGroup(2, tags, name=name)
        gmsh.model.addPhysicalGroup(3, vols, name="gel")
        gmsh.model.mesh.generate(3)
        gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
        gmsh.write(str(path))
        _, tags, _ = gmsh.model.mesh.getElements(3)
        return int(sum(len(t) for t in tags))
    finally:
        gmsh.finalize()


def _classify(gmsh, bottom, side, radius, thickness, tol=1e-9):
    """Surfaces of the extruded blocks by a point inside each (a box cannot tell an arc's face from
    a diagonal interface); the blocks' inner interfaces go in no group."""
    groups = {"bottom": list(bottom), "top": [], "xmin": [], "xmax": [], "ymin": [], "ymax": [], "holes": []}
    corners = [(0.0, 0.0), (side, 0.0), (0.0, side), (side, side)]
    for _, s in gmsh.model.getEntities(2):
        if s in bottom:
            continue
        lo, hi = gmsh.model.getParametrizationBounds(2, s)
        x, y, z = gmsh.model.getValue(2, s, list(0.5 * (lo + hi)))
        if abs(z - thickness) < tol:
            groups["top"].append(s)
        elif abs(x) < tol:
            groups["xmin"].append(s)
        elif abs(x - side) < tol:
            groups["xmax"].append(s)
        elif abs(y) < tol:
            groups["ymin"].append(s)
        elif abs(y - side) < tol:
            groups["ymax"].append(s)
        elif min(abs(math.hypot(x - cx, y - cy) - radius) for cx, cy in corners) < 1e-6 * radius:
            groups["holes"].append(s)
    return groups


def _name_faces(gmsh, side, thickness, tol=1e-5):
    """Surfaces by where they lie: the six planes of the box, the rest are the holes."""
    planes = [(2, 0.0, "bottom"), (2, thickness, "top"), (0, 0.0, "xmin"), (0, side, "xmax"),
              (1, 0.0, "ymin"), (1, side, "ymax")]
    groups = {name: [] for _, _, name in planes} | {"holes": []}
    for _, s in gmsh.model.getEntities(2):
        box = gmsh.model.getBoundingBox(2, s)   # OCC pads boxes by ~1e-7: compare with a tolerance
        name = next((nm for k, at, nm in planes if abs(box[k] - at) < tol and abs(box[k + 3] - at) < tol),
                    "holes")
        groups[name].append(s)
    return groups


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", default="holey_cell.msh")
    parser.add_argument("--size", type=float, default=0.35)
    parser.add_argument("--layers", type=int, default=None, help="hexes through the thickness "
                        "(default 4, structured 2)")
    parser.add_argument("--structured", action="store_true", help="transfinite blocks (symmetric, graded)")
    parser.add_argument("--arc", type=int, default=3, help="structured: cells per 45-degree arc")
    parser.add_argument("--radial", type=int, default=3, help="structured: cells from a hole to the centre lines")
    parser.add_argument("--progression", type=float, default=1.25, help="structured: radial growth")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if args.structured:
        n = holey_cell_structured(args.out, arc=args.arc, radial=args.radial, layers=args.layers or 2,
                                  progression=args.progression)
        log.info("wrote %s; %d hexahedra", args.out, n)
        return
    counts = holey_cell(args.out, size=args.size, layers=args.layers or 4)
    log.info("wrote %s; faces per physical group: %s", args.out, counts)


if __name__ == "__main__":
    main()
