"""Worked example: the Fig. 12 cell (a gel layer on a substrate with a step) meshed in quads by Gmsh.

The paper's unit cell l:h:w:t = 7:4:3:2 (its letters are not defined; the reading used
here, from its Fig. 11): cell length 7, gel thickness 4, step width 3, step height 2, in
mesh length units (the mesh is the gel's 303 K free-swollen state).  The substrate's
surface is ``y = 0`` for ``0 <= x <= 4`` and ``y = 2`` on the step ``4 <= x <= 7``, with the
step wall at ``x = 4`` (the **step edge** is the corner ``(4, 2)``); the gel fills the cell up
to its flat top ``y = 4``, so it is 4 thick beside the step and 2 thick on it.

The L-shaped gel is three transfinite rectangles, ``[0,4]x[0,2]``, ``[0,4]x[2,4]`` and
``[4,7]x[2,4]``, recombined into quads; the upper two are graded towards the free top
(where creases form) with a geometric progression.  Physical groups (curves):
``bottom``, ``step_wall``, ``step_top`` (the bonded substrate), ``left`` (``x = 0``),
``right`` (``x = 7``) and ``top`` (free surface); the surface is ``gel``.

Run::

    pip install gmsh
    python docs/examples/gmsh_crease_step.py studies/crease_step.msh
    splitgel run studies/crease_step.toml --out runs/crease_step
"""

from __future__ import annotations

import argparse
import logging

log = logging.getLogger("gmsh_crease_step")


def crease_step(path, length=7.0, thickness=4.0, width=3.0, height=2.0, size=0.1, top_ratio=0.25,
                upper_cells=16, lower_cells=8):
    """Write the step cell's quadrilateral mesh to ``path`` (Gmsh .msh).

    Parameters
    ----------
    path : str or Path
    length, thickness, width, height : float
        Cell length, gel thickness (beside the step), step width and step height.
    size : float
        Cell width along x (uniform).
    top_ratio : float
        Height of the top cell over the height of the lowest cell of the upper band
        (``y`` from ``height`` to ``thickness``); < 1 refines towards the free top.
    upper_cells : int
        Cells through the upper band ``height <= y <= thickness``.
    lower_cells : int
        Cells through the lower band ``0 <= y <= height`` beside the step.

    Returns
    -------
    dict
        Physical group name -> number of facets Gmsh put in it.
    """
    import gmsh

    x_edge = length - width
    nx_low, nx_step = round(x_edge / size), round(width / size)
    band = thickness - height
    ny = int(upper_cells)
    q = top_ratio ** (1.0 / max(ny - 1, 1))  # Gmsh progression: size ratio of successive cells
    gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("crease_step")
        occ = gmsh.model.occ
        rects = [occ.addRectangle(0, 0, 0, x_edge, height), occ.addRectangle(0, height, 0, x_edge, band),
                 occ.addRectangle(x_edge, height, 0, width, band)]
        occ.fragment([(2, rects[0])], [(2, r) for r in rects[1:]])
        occ.synchronize()
        for _, c in gmsh.model.getEntities(1):
            box = gmsh.model.getBoundingBox(1, c)
            if box[4] - box[1] < 1e-5:  # horizontal (OCC pads boxes by ~1e-7)
                n = nx_low if box[3] <= x_edge + 1e-6 else nx_step
                gmsh.model.mesh.setTransfiniteCurve(c, n + 1)
            elif box[1] >= height - 1e-6:  # vertical, upper band: graded towards the top
                # the progression runs along the curve's parametrisation: shrink towards the top
                lo, _ = gmsh.model.getParametrizationBounds(1, c)
                ya = gmsh.model.getValue(1, c, [lo[0]])[1]
                gmsh.model.mesh.setTransfiniteCurve(c, ny + 1, "Progression", q if ya < height + 1e-6 else 1.0 / q)
            else:
                gmsh.model.mesh.setTransfiniteCurve(c, lower_cells + 1)
        for _, s in gmsh.model.getEntities(2):
            gmsh.model.mesh.setTransfiniteSurface(s)
            gmsh.model.mesh.setRecombine(2, s)
        groups = _name_curves(gmsh, length, thickness, x_edge, height)
        for name, tags in groups.items():
            gmsh.model.addPhysicalGroup(1, tags, name=name)
        gmsh.model.addPhysicalGroup(2, [s for _, s in gmsh.model.getEntities(2)], name="gel")
        gmsh.model.mesh.generate(2)
        gmsh.write(str(path))
        counts = {}
        for name, tags in groups.items():
            counts[name] = sum(len(e) for t in tags for e in gmsh.model.mesh.getElements(1, t)[1])
        return counts
    finally:
        gmsh.finalize()


def _name_curves(gmsh, length, thickness, x_edge, height, tol=1e-5):
    """Boundary curves by where they lie; interior curves (between the rectangles) are left out."""
    groups = {"bottom": [], "step_wall": [], "step_top": [], "left": [], "right": [], "top": []}
    for _, c in gmsh.model.getEntities(1):
        x0, y0, _, x1, y1, _ = gmsh.model.getBoundingBox(1, c)

        def on(a, b, v):
            return abs(a - v) < tol and abs(b - v) < tol
        if on(y0, y1, 0.0):
            groups["bottom"].append(c)
        elif on(y0, y1, thickness):
            groups["top"].append(c)
        elif on(x0, x1, 0.0):
            groups["left"].append(c)
        elif on(x0, x1, length):
            groups["right"].append(c)
        elif on(x0, x1, x_edge) and y1 <= height + tol:
            groups["step_wall"].append(c)
        elif on(y0, y1, height) and x0 >= x_edge - tol:
            groups["step_top"].append(c)
    return groups


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", help="the .msh file to write")
    ap.add_argument("--size", type=float, default=0.1, help="cell width along x")
    ap.add_argument("--top-ratio", type=float, default=0.25, help="top cell height / lowest upper-band cell height")
    ap.add_argument("--upper-cells", type=int, default=16, help="cells through the upper band")
    args = ap.parse_args(argv)
    counts = crease_step(args.out, size=args.size, top_ratio=args.top_ratio, upper_cells=args.upper_cells)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    log.info("wrote %s: %s", args.out, ", ".join(f"{k} {v}" for k, v in counts.items()))


if __name__ == "__main__":
    main()
