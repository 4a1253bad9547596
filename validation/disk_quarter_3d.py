"""The Fig. 6 dry disk in 3-D (a quarter of its upper half, gmsh hexes) against its r-z section.

``studies/dry_disk_B07.toml`` is run twice: as shipped in kind (the axisymmetric r-z section,
``[0, 5] x [0, 1]`` mm) and as a 3-D quarter of the same upper half, read from a gmsh
``.msh`` of structured hexahedra (an O-grid: a square core and two curved blocks, extruded
through the half thickness).  The quarter has symmetry on ``xmin``, ``ymin`` and ``bottom``
(the mid-plane), the bath on ``outer`` and ``top``.  Both use Q1 displacements and
``solver.field_transfer = "constant"`` (as the shipped scene).  Compared: t50 and t90 of
V/V_dry (history.csv's ``volume_ratio_dry``: the dry volume is the same for both), each
the time at which V/V_dry has made that fraction of its change to the analytic
free-swelling end state.  Two pairs: 10 x 4 r-z against 256 hexes, run to equilibrium, and
(not with ``--quick``) 15 x 6 against 864 hexes, run to tbar 5000 (past t90).  The chords of
the curved face make the 3-D mesh's dry volume smaller than the disk's by a known amount,
which does not enter the ratio.

Gmsh is an optional extra: without it this case reports itself SKIPPED (and compares nothing).
"""

from __future__ import annotations

import math
import sys
import tempfile
import time
from pathlib import Path

NAME = "disk_quarter_3d"
DESCRIPTION = ("Fig. 6 dry disk (B07): a 3-D quarter from gmsh hexes against the r-z run, t50/t90 of V/V_dry "
               "(needs gmsh)")

ROOT = Path(__file__).resolve().parent.parent
SCENE = ROOT / "studies" / "dry_disk_B07.toml"
RADIUS, HALF = 5.0, 1.0
FRACTIONS = (0.5, 0.9)


def quarter_disk_hexes(path, core=4, ring=6, layers=4, core_fraction=0.45, radius=RADIUS, height=HALF):
    """Write a quarter disk ``x, y >= 0, x^2 + y^2 <= radius^2, 0 <= z <= height`` of hexahedra.

    Parameters
    ----------
    path : path-like
        The ``.msh`` file to write.
    core : int
        Cells along each side of the square core (and along each arc of the outer face).
    ring : int
        Cells from the core to the outer face.
    layers : int
        Cells through the height.
    core_fraction : float
        The core's side as a fraction of the radius.

    Returns
    -------
    int
        The number of hexahedra.
    """
    import gmsh

    gmsh.initialize([])
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("quarter_disk")
        geo = gmsh.model.geo
        a = core_fraction * radius
        c45 = radius / math.sqrt(2.0)
        O = geo.addPoint(0, 0, 0)
        A, C, B = geo.addPoint(a, 0, 0), geo.addPoint(a, a, 0), geo.addPoint(0, a, 0)
        P1, P2, P3 = geo.addPoint(radius, 0, 0), geo.addPoint(c45, c45, 0), geo.addPoint(0, radius, 0)
        OA, AC, CB, BO = geo.addLine(O, A), geo.addLine(A, C), geo.addLine(C, B), geo.addLine(B, O)
        AP1, P1P2, P2C = geo.addLine(A, P1), geo.addCircleArc(P1, O, P2), geo.addLine(P2, C)
        P2P3, P3B = geo.addCircleArc(P2, O, P3), geo.addLine(P3, B)
        loops = [[OA, AC, CB, BO], [AP1, P1P2, P2C, -AC], [-P2C, P2P3, P3B, -CB]]
        surfaces = [geo.addPlaneSurface([geo.addCurveLoop(lp)]) for lp in loops]
        for ln in (OA, AC, CB, BO, P1P2, P2P3):
            geo.mesh.setTransfiniteCurve(ln, core + 1)
        for ln in (AP1, P2C, P3B):
            geo.mesh.setTransfiniteCurve(ln, ring + 1)
        for s in surfaces:
            geo.mesh.setTransfiniteSurface(s)
            geo.mesh.setRecombine(2, s)
        out = geo.extrude([(2, s) for s in surfaces], 0, 0, height, numElements=[layers], recombine=True)
        geo.synchronize()
        vols = [t for d, t in out if d == 3]
        groups = {"bottom": list(surfaces), "top": [], "xmin": [], "ymin": [], "outer": []}
        for _, s in gmsh.model.getEntities(2):
            if s in surfaces:
                continue
            # classify by a point inside the surface (a bounding box cannot tell the outer arc's face
            # from the interface (a, a)-(R/sqrt2, R/sqrt2) between the curved blocks)
            lo, hi = gmsh.model.getParametrizationBounds(2, s)
            x, y, z = gmsh.model.getValue(2, s, list(0.5 * (lo + hi)))
            if abs(z - height) < 1e-9:
                groups["top"].append(s)
            elif abs(x) < 1e-9:
                groups["xmin"].append(s)
            elif abs(y) < 1e-9:
                groups["ymin"].append(s)
            elif abs(math.hypot(x, y) - radius) < 1e-6 * radius:
                groups["outer"].append(s)
            # the rest are the blocks' inner interfaces, in no group
        for name, tags in groups.items():
            gmsh.model.addPhysicalGroup(2, tags, name=name)
        gmsh.model.addPhysicalGroup(3, vols, name="gel")
        gmsh.model.mesh.generate(3)
        gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
        gmsh.write(str(path))
        types, tags, _ = gmsh.model.mesh.getElements(3)
        return int(sum(len(t) for t in tags))
    finally:
        gmsh.finalize()


def _times(h, J_end):
    from cylinder_vs_reference import fraction_time  # noqa: PLC0415  (the same measure as the cylinder)

    J0 = h["volume_ratio_dry"].to_numpy()[0]
    v = h["volume_ratio_dry"].to_numpy() / J0  # fraction_time measures the change from 1
    return [fraction_time(h["tbar"].to_numpy(), v, f, J_end / J0) for f in FRACTIONS]


def run_pair(workdir, rz_cells=(10, 4), core=4, ring=6, layers=4, extra=()):
    """Run the r-z section and the 3-D quarter; return one report row."""
    here = str(Path(__file__).resolve().parent)
    if here not in sys.path:
        sys.path.insert(0, here)
    import splitgel
    from splitgel.equilibrium import free_swelling
    from splitgel.scene import gel_of

    common = ["output.xdmf=false", "output.figures=false", "output.checkpoint_every=0", "output.probes={}"]
    common += list(extra)
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    rz_scene = splitgel.load_scene(SCENE, [f"mesh.cells=[{rz_cells[0]}, {rz_cells[1]}]"] + common)
    (state,) = [s for s in free_swelling(gel_of(rz_scene), 0.0).states_at(297.0) if s.stable]
    t0 = time.perf_counter()
    rz = splitgel.run(rz_scene, out=workdir / "rz", quiet=True, overwrite=True)
    rz_wall = time.perf_counter() - t0
    msh = workdir / "quarter.msh"
    hexes = quarter_disk_hexes(msh, core=core, ring=ring, layers=layers)
    q_sets = ['scene.kind="3d"', 'mesh.shape="file"', f'mesh.file="{msh}"', 'mesh.element="hex"',
              'bath.faces=["outer", "top"]', 'bc.bottom="symmetry"', 'bc.xmin="symmetry"', 'bc.ymin="symmetry"']
    q_scene = splitgel.load_scene(SCENE, q_sets + common)
    t0 = time.perf_counter()
    q = splitgel.run(q_scene, out=workdir / "quarter", quiet=True, overwrite=True)
    q_wall = time.perf_counter() - t0
    t_rz, t_q = _times(rz.history, state.J), _times(q.history, state.J)
    errs = [b / a - 1.0 for a, b in zip(t_rz, t_q)]
    return {"rz_cells": f"{rz_cells[0]} x {rz_cells[1]}", "hexes": hexes, "core": core, "ring": ring,
            "layers": layers, "t50_rz": t_rz[0], "t90_rz": t_rz[1], "t50_3d": t_q[0], "t90_3d": t_q[1],
            "err_t50": errs[0], "err_t90": errs[1], "error": max(abs(e) for e in errs),
            "end_rz": rz.summary["final"]["volume_ratio_dry"], "end_3d": q.summary["final"]["volume_ratio_dry"],
            "J_analytic": state.J, "steps_rz": rz.summary["steps"], "steps_3d": q.summary["steps"],
            "cutbacks_3d": q.summary["totals"]["cutbacks"], "status_rz": rz.summary["status"],
            "status_3d": q.summary["status"], "message_3d": q.summary["message"],
            "mass_error_3d": q.summary.get("mass_error"), "wall_rz_s": rz_wall, "wall_3d_s": q_wall}


#: the margin of agreement between the coarse 3-D quarter and the r-z run (t50 and t90)
MARGIN = 0.05


def run(out, quick: bool = False):
    from splitgel.report import Report

    try:
        import gmsh  # noqa: F401
    except ImportError:
        return Report(NAME, [], passed=True,
                      summary="SKIPPED: gmsh is not installed (an optional extra); nothing was compared")
    # time.iterations = 60: the 3-D loop takes 25-30 fixed-stress iterations per step early on, and
    # above half of time.iterations the driver does not grow the step (with the default 30 the run
    # froze at dt = 9e-4, tbar 2.9); the converged steps are the same fixed point
    fix = ("time.iterations=60",)
    plan = [dict(rz_cells=(10, 4), core=4, ring=6, layers=4, extra=fix)]
    if not quick:
        # the finer pair stops at tbar 5000 (t90 ~ 2900): late on, the 864-hex quarter's steps shrank
        # from tbar ~70 to ~8 at 13-23 fixed-stress iterations each (tbar 1.1e4, V/V_dry 0.3 % short),
        # and it would take far longer than the rest to reach equilibrium
        plan.append(dict(rz_cells=(15, 6), core=6, ring=9, layers=6, extra=fix + ("time.end=5000",)))
    with tempfile.TemporaryDirectory() as work:
        rows = [run_pair(Path(work) / f"pair{k}", **kw) for k, kw in enumerate(plan)]
    coarse = rows[0]
    passed = (all(r["status_3d"] == "ok" and r["status_rz"] == "ok" and r["error"] < MARGIN for r in rows)
              and "equilibrium" in coarse["message_3d"] and abs(coarse["end_3d"] / coarse["J_analytic"] - 1) < 1e-5)
    summary = " ".join(
        f"B07 disk: r-z {r['rz_cells']} Q1 against a 3-D quarter of {r['hexes']} gmsh hexes: t50 "
        f"{r['t50_rz']:.4g} / {r['t50_3d']:.4g}, t90 {r['t90_rz']:.4g} / {r['t90_3d']:.4g} (tbar): "
        f"{r['err_t50']:+.2%}, {r['err_t90']:+.2%}." for r in rows)
    summary += (f" Pass: every pair within {MARGIN:.0%} in t50 and t90, and the coarse 3-D run at the analytic "
                f"end state J = {coarse['J_analytic']:.6f} to 1e-5.")
    return Report(NAME, rows, summary=summary, passed=passed)

