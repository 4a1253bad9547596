"""Worked example: the holey-film unit cell meshed in hexahedra by Gmsh, for splitgel.

The cell of docs/model.md section 8 (Fig. 13): a 3 x 3 square with quarter holes of radius 1
at its four corners, 1 thick.  Hexahedra come from a 2-D mesh recombined into quads and
extruded in layers; every face splitgel will refer to is a named physical group, and so
is the volume (once any physical group exists, Gmsh saves only elements that are in one).

Run::

    pip install gmsh
    python docs/examples/gmsh_holey_cell.py studies/holey_cell.msh
    splitgel run studies/holey_cell.toml --out runs/holey --set time.end=0.05
"""

from __future__ import annotations

import argparse
import logging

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
    parser.add_argument("--layers", type=int, default=4)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    counts = holey_cell(args.out, size=args.size, layers=args.layers)
    log.info("wrote %s; faces per physical group: %s", args.out, counts)


if __name__ == "__main__":
    main()
