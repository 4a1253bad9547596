"""Fig. 13: the holey film -- do circular holes turn into mutually perpendicular slits?

The maths (docs/holey_film.md).  A film of thickness 1 with holes of radius 1 in a square
array of pitch 3 is bonded to a rigid substrate, free-swollen at 303 K and cooled (bath 283 K,
mu = 0, method 1: the temperature drops at once, the solvent diffuses in from the top face and
the hole walls).  At 283 K the gel wants to swell by (3.74345 / 2.200703)^3 = 4.9 in volume;
the substrate holds it laterally, so the film thickens and its in-plane compression closes the
holes.  The unit cell ``[0, 3]^2 x [0, 1]`` with mirror symmetry on its four sides holds a
quarter of each of four holes; mirror symmetry about the planes through the holes' centres
allows exactly the diamond-plate pattern (the slit at the origin along x, its neighbours at
(3, 0) and (0, 3) along y, the one at (3, 3) along x): each slit is symmetric about both
planes through its centre, and the cell's own diagonal symmetry is the one that breaks.  The
symmetric state (all holes shrinking alike) is a solution too, so the pattern needs a loss of
stability of it and a seed (``imperfection.*`` of the scene: random normal offsets of the
hole walls, at most 0.01).

Measured (``splitgel.analysis.holes``): each hole's rim at the top face and at mid-thickness,
completed by its mirror images, gives the equivalent ellipse (area moments): aspect ratio,
orientation, and the opening (smallest width across the major axis over its central half).
"Mutually perpendicular slits": every aspect ratio > 1.5 and neighbours' major axes 90 +- 15
degrees apart.  There is no contact in the model: the run stops at the first contact of a
slit's faces, taken as an opening below ``CONTACT`` x the initial one.

What comes out (docs/holey_film.md): the onset of instability of the symmetric drained state
moves up with the mesh (T_c = 278.6, 281.8, 284.0, 285.5, 286.5 K with 2 ... 6 cells along each
quarter arc and out from each hole; not converged, extrapolated 288.5-307 K), so whether a mesh
forms slits at the paper's 283 K depends on whether its onset lies above 283 K.  On the shipped
mesh (6 x 6 x 2, T_c 286.5 K) it does: the symmetric state loses stability at tbar ~14 and the
holes snap, in cascades, into the diamond-plate slits, which the scene's dashpot
(``time.viscosity = 1e-3``) lets the run follow (a quasi-static mechanics stalls at the first
snap): the top face shows the pattern from tbar 30.5, mid-thickness too from 42.3 (aspect ratios
2.2-2.7 at the top at tbar 60).  On the 5 x 5 x 2 mesh ("fine") the top face shows it over tbar
43.6-75.3, mid-thickness lagging; on the coarse and medium meshes (onsets below 283 K) the holes
close almost uniformly at 283 K, and form the pattern below their onsets (coarse at 275 K by tbar
39.4, the test's case).  Checked here: the solvent's conservation (``mass_error``) and the
initial rims (round to the seed).

    python studies/fig13_holey_film.py --out fig13/                   # the shipped 576-hex mesh, ~1 h
    python studies/fig13_holey_film.py --out fig13/ --mesh coarse --set bath.T=275.0   # 64 hexes, 1 min
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SCENE = HERE / "holey_film.toml"
#: the cell of the scene (docs/holey_film.md)
SIDE, RADIUS, THICKNESS = 3.0, 1.0, 1.0
#: the shipped meshes (docs/examples/gmsh_holey_cell.py --structured --arc A --radial R --layers L)
#: (coarse 2 2 2, medium 3 3 2, fine 5 5 2, shipped 6 6 2: 64, 144, 400 and 576 hexes), coarsest first
MESHES = {"coarse": "holey_film_coarse.msh", "medium": "holey_film_medium.msh", "fine": "holey_film_fine.msh",
          "shipped": "holey_film.msh"}
#: their cells along each quarter arc (= out from each hole): the resolution the onset follows
ARC_CELLS = {"coarse": 2, "medium": 3, "fine": 5, "shipped": 6}
#: a slit's faces are taken to touch when its opening falls below this fraction of the initial one
CONTACT = 0.05
#: the drained path of :func:`drained_onset` (K): 303 K (the mesh state) down to the chi fit's range
#: in steps of 0.5 K where the meshes' onsets lie (283.9-286.5 K on the finer ones; lambda_min
#: falls steeply in the last kelvin before them)
ONSET_PATH = (299.0, 295.0, 291.0, 287.0, 286.5, 286.0, 285.5, 285.0, 284.5, 284.0, 283.5, 283.0, 281.0,
              279.0, 277.0, 275.0)
#: the rim heights measured: the top face and mid-thickness
HEIGHTS = {"top": THICKNESS, "mid": 0.5 * THICKNESS}


def measure(points, u, tol=0.03):
    """The four holes' shapes at the top and mid-thickness: ``{height: [HoleShape, ...]}``.

    ``tol`` is the relative distance from the radius within which a node is on a hole's wall: it
    must exceed the seed's offsets and stay below the first cell out from the wall (0.044 on the
    shipped mesh, the finest of :data:`MESHES`).
    """
    from splitgel.analysis.holes import corner_holes, shapes_at

    centres, _ = corner_holes(SIDE)
    return {k: shapes_at(points, u, centres, RADIUS, z, tol) for k, z in HEIGHTS.items()}


def pattern(shapes, heights=None) -> bool:
    """Mutually perpendicular slits (aspect > 1.5, neighbours 90 +- 15 degrees) at every height
    of ``heights`` (default: all measured)."""
    from splitgel.analysis.holes import corner_holes, perpendicular_pattern

    _, pairs = corner_holes(SIDE)
    return all(perpendicular_pattern(s, pairs) for k, s in shapes.items() if heights is None or k in heights)


def _row(t, shapes):
    row = {"tbar": t}
    for k, ss in shapes.items():
        for i, s in enumerate(ss):
            row.update({f"{k}{i}.aspect": s.aspect, f"{k}{i}.angle": s.angle, f"{k}{i}.opening": s.opening})
    # the top face is what the paper's Fig. 13 and the experiments show; near the bonded bottom
    # the holes cannot deform, so mid-thickness lags: both are kept, and "pattern" asks for both
    for k in shapes:
        row[f"pattern.{k}"] = int(pattern(shapes, (k,)))
    row["pattern"] = int(all(row[f"pattern.{k}"] for k in shapes))
    return row


def run_film(scene, out: Path, contact: float = CONTACT) -> dict:
    """Integrate ``scene`` into ``out``, measuring the holes at every step; stop at first contact.

    Returns
    -------
    dict
        ``t_pattern`` (first tbar with mutually perpendicular slits at both heights, None if
        never), ``t_pattern_top`` (the same at the top face alone),
        ``t_contact`` (first tbar at which a slit's opening fell below ``contact`` x its initial
        value, None if never: the run then went to ``time.end``), the final shapes,
        ``wall_time_s``, ``steps`` and the run's status.
    """
    import splitgel
    from splitgel.run.setup import build_mesh

    points = build_mesh(scene).p.T   # the mesh the run integrates on (imperfection included)
    imp = scene["imperfection"]
    tol = max(0.03, 2.0 * imp["amplitude"] / RADIUS) if imp["kind"] != "none" else 0.03
    rows, first, t_pattern, t_contact, t_top = [], None, None, None, None
    t0 = time.perf_counter()
    gen = splitgel.simulate(scene, out=out, overwrite=out.exists())
    try:
        for t, st in gen:
            shapes = measure(points, st.u, tol)
            row = _row(t, shapes)
            rows.append(row)
            openings = np.array([s.opening for ss in shapes.values() for s in ss])
            first = openings if first is None else first
            if t_pattern is None and row["pattern"]:
                t_pattern = t
            if t_top is None and row["pattern.top"]:
                t_top = t
            if np.any(openings < contact * first):
                t_contact = t
                break
    finally:
        gen.close()   # a loop stopped at contact leaves the run folder "interrupted" (resumable)
    wall = time.perf_counter() - t0
    with open(out / "holes.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    summary = splitgel.Run(out).summary
    last = rows[-1]
    return {"t_pattern": t_pattern, "t_pattern_top": t_top, "t_contact": t_contact, "t_end": last["tbar"],
            "steps": len(rows) - 1,
            "wall_time_s": wall, "status": summary["status"], "message": summary["message"],
            "final": {k: v for k, v in last.items() if k != "tbar" and not k.startswith("pattern")}}


def drained_onset(mesh, out: Path, temps=ONSET_PATH, sets=()) -> dict:
    """The temperature at which the symmetric drained state loses stability, on one mesh.

    The scene's mechanics alone (``scene.physics = ["mechanics"]``, no seed), in equilibrium
    with the bath (mu = 0) at each ``load.T`` of ``temps``, with ``stability.monitor``: the
    lowest eigenvalue of the drained tangent at each point, and ``T_c`` where it crosses zero
    (linear between the two points around the crossing; None if it stays positive).

    Returns
    -------
    dict
        ``mesh``, ``hexes``, ``T_c``, ``T_stop`` (where a failed path ended), ``onset`` (``T_c``,
        else ``T_stop``), ``lambda_min`` by T, ``wall_time_s``, ``status``.
    """
    import splitgel

    overrides = [f'mesh.file="{MESHES.get(mesh, mesh)}"', 'scene.physics=["mechanics"]',
                 f"load.T={list(map(float, temps))}", "stability.monitor=true", "stability.every=1",
                 'imperfection.kind="none"',
                 "output.xdmf=false", "output.figures=false"] + list(sets)
    scene = splitgel.load_scene(SCENE, overrides)
    t0 = time.perf_counter()
    run = splitgel.run(scene, out=out, overwrite=out.exists(), quiet=True)
    wall = time.perf_counter() - t0
    h = run.history.dropna(subset=["stability.lambda_min"])
    T, lam = h["T"].to_numpy(), h["stability.lambda_min"].to_numpy()
    T_c = None
    for k in range(1, len(T)):
        if lam[k - 1] > 0 >= lam[k]:
            T_c = float(T[k - 1] + (T[k] - T[k - 1]) * lam[k - 1] / (lam[k - 1] - lam[k]))
            break
    from splitgel.mesh import load

    # past T_c the unseeded path stays on the symmetric branch until Newton fails near a limit
    # point of it (status "failed"): the crossing before that is what is measured
    # without a crossing the path may still end above the last point: Newton fails where the
    # symmetric state's tangent turns singular (the fine mesh's path ends at 283.56 K that way)
    stopped = run.summary.get("stopped_at") or {}
    T_stop = float(stopped["T"]) if run.status == "failed" and "T" in stopped else None
    return {"mesh": mesh, "hexes": int(load(HERE / MESHES.get(mesh, mesh)).t.shape[1]),
            "T_c": T_c, "T_stop": T_stop, "onset": T_c if T_c is not None else T_stop,
            "lambda_min": {f"{t:g}": float(v) for t, v in zip(T, lam)}, "wall_time_s": wall,
            "status": run.status}


def _top_polygons(frame_points, cells, u, zmax):
    """The top faces of the top layer's hexes, deformed: (ncells_top, 4, 2) and their cell ids."""
    top = np.abs(frame_points[:, 2] - zmax) < 1e-9
    ids = np.flatnonzero(top[cells].sum(axis=1) == 4)
    x = frame_points + u
    polys = []
    for c in ids:
        v = [n for n in cells[c] if top[n]]
        q = x[v, :2]
        m = q.mean(axis=0)
        polys.append(q[np.argsort(np.arctan2(q[:, 1] - m[1], q[:, 0] - m[0]))])
    return np.array(polys), ids


def mises_maps(run_dir, png, n=4):
    """von Mises stress on the deformed top face at ``n`` times, the cell mirrored to 2 x 2 cells."""
    import meshio
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import PolyCollection
    from matplotlib.figure import Figure

    path = Path(run_dir) / "fields.xdmf"
    with meshio.xdmf.TimeSeriesReader(str(path)) as reader:
        points, cells = reader.read_points_cells()
        cells = np.asarray(cells[0].data)
        steps = reader.num_steps
        picks = sorted(set(np.linspace(0, steps - 1, n + 1).round().astype(int)[1:]))
        frames = [reader.read_data(k) for k in picks]
    vmax = max(float(np.max(cd["von_mises"][0])) for _, _, cd in frames)
    fig = Figure(figsize=(3.2 * len(frames), 3.4))
    FigureCanvasAgg(fig)
    for k, (t, pd, cd) in enumerate(frames):
        ax = fig.add_subplot(1, len(frames), k + 1)
        polys, ids = _top_polygons(points, cells, pd["displacement"], points[:, 2].max())
        vals = np.asarray(cd["von_mises"][0])[ids]
        for sx in (1, -1):
            for sy in (1, -1):
                # mirror images across the cell's sides x = 3 and y = 3 (its symmetry planes)
                q = polys.copy()
                if sx < 0:
                    q[..., 0] = 2 * SIDE - q[..., 0]
                if sy < 0:
                    q[..., 1] = 2 * SIDE - q[..., 1]
                pc = PolyCollection(q, array=vals, cmap="viridis", edgecolors="none")
                pc.set_clim(0.0, vmax)
                ax.add_collection(pc)
        ax.set_xlim(0, 2 * SIDE)
        ax.set_ylim(0, 2 * SIDE)
        ax.set_aspect("equal")
        ax.set_title(f"tbar = {t:.3g}", fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.colorbar(pc, ax=fig.axes, shrink=0.8, label="von Mises (kT/nu), top face")
    fig.suptitle("holey film: von Mises on the deformed top face (one cell and its mirror images)", fontsize=9)
    fig.savefig(png, dpi=100, bbox_inches="tight")
    return [float(t) for t, _, _ in frames]


def shape_figure(holes_csv, png, t_pattern=None, t_pattern_top=None):
    """Aspect ratios and orientations of the four holes (top face) against time (linear: the
    slits form late, past tbar 15), with the pattern's times (dashed: at the top face; solid:
    at both heights)."""
    import pandas as pd
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    h = pd.read_csv(holes_csv)
    h = h[h["tbar"] > 0]
    fig = Figure(figsize=(9, 3.6))
    FigureCanvasAgg(fig)
    a1, a2 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    names = ["(0,0)", "(3,0)", "(0,3)", "(3,3)"]
    for i, nm in enumerate(names):
        a1.plot(h["tbar"], h[f"top{i}.aspect"], label=f"hole {nm} top")
        a1.plot(h["tbar"], h[f"mid{i}.aspect"], ":", color=f"C{i}")
        a2.plot(h["tbar"], h[f"top{i}.angle"], label=f"hole {nm}")
    a1.axhline(1.5, color="k", lw=0.8, ls="--")
    for ax in (a1, a2):
        if t_pattern_top:
            ax.axvline(t_pattern_top, color="k", lw=0.8, ls="--")
        if t_pattern:
            ax.axvline(t_pattern, color="k", lw=0.8)
        ax.set_xlabel("tbar = D t / L^2 (L = thickness)")
        ax.grid(True, which="both", alpha=0.3)
    a1.set_ylabel("aspect ratio (solid: top, dotted: mid-thickness)")
    a2.set_ylabel("major axis angle (deg)")
    a1.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(png, dpi=120)


def main(out_dir, mesh="shipped", sets=None) -> dict:
    """Run the scene on one of :data:`MESHES`, measure, draw; return the numbers (``fig13.json``)."""
    import splitgel

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scene = splitgel.load_scene(SCENE, [f'mesh.file="{MESHES[mesh]}"'] + list(sets or []))
    res = run_film(scene, out / f"run_{mesh}")
    res["mesh"] = mesh
    # checks against what is known without the run's mechanics: the solvent is conserved (the
    # flux through the bath faces is the mass gained), and at t = 0 the rims are the mesh's
    # circles, out of round by the stated seed alone (a wall offset e changes a semi-axis by e)
    import pandas as pd

    summary = splitgel.Run(out / f"run_{mesh}").summary
    res["mass_error"] = summary.get("mass_error")
    assert res["mass_error"] is not None and abs(res["mass_error"]) < 1e-6, res["mass_error"]
    h0 = pd.read_csv(out / f"run_{mesh}" / "holes.csv").iloc[0]
    seed = scene["imperfection"]["amplitude"] if scene["imperfection"]["kind"] != "none" else 0.0
    res["initial_aspect_max"] = float(max(h0[c] for c in h0.index if c.endswith(".aspect")))
    assert res["initial_aspect_max"] <= (RADIUS + seed) / (RADIUS - seed) + 1e-9, res["initial_aspect_max"]
    res["maps_tbar"] = mises_maps(out / f"run_{mesh}", out / f"fig13_mises_{mesh}.png")
    shape_figure(out / f"run_{mesh}" / "holes.csv", out / f"fig13_holes_{mesh}.png", res["t_pattern"],
                 res["t_pattern_top"])
    (out / f"fig13_{mesh}.json").write_text(json.dumps(res, indent=1))
    return res


def _cli(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="fig13", help="output folder")
    p.add_argument("--mesh", choices=sorted(MESHES), default="shipped")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE")
    args = p.parse_args(argv)
    from splitgel.errors import InputError, NumericalFailure

    try:
        res = main(args.out, args.mesh, args.sets)
    except InputError as exc:
        sys.stderr.write(f"fig13_holey_film: error: {exc}\n")
        return 2
    except NumericalFailure as exc:
        sys.stderr.write(f"fig13_holey_film: numerical failure: {exc}\n")
        return 1
    print(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(_cli())
