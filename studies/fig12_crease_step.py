"""Fig. 12 of the paper: a crease directed by a step in the substrate (issue 13 item 2).

Maths.  The gel is drawn in its free-swollen state at 303 K (stretch l0 = 2.200703 from
dry, docs/model.md section 5) and bonded there to a substrate with a step; cooled at
mu = 0 it wants to swell to 3.067311 but the bond holds it laterally.  A flat layer bonded
this way is the constrained-layer state: at 283 K its thickness grows by
3.74345 / 2.200703 = 1.70 (relative to the mesh), below the ~2.4 of a crease, so a crease
here comes from the step's concentration.  The lateral log strain relative to the mesh
state, E_xx of ``E = 1/2 ln(F'^T F')`` (fields.xdmf: ``log_strain``), is what concentrates:
the thick gel beside the step swells higher than the thin gel on it, and the free surface
between them is compressed laterally.

Scene: studies/crease_step.toml (unit cell l:h:w:t = 7:4:3:2 read as cell length 7, gel
thickness 4, step width 3, step height 2; step edge at (4, 2)).  Run:
``python studies/fig12_crease_step.py [--small] [--out DIR]``: the run folder
(``splitgel run`` files), ``crease_step.csv`` (one row per load point) and
``figures/fig12_log_strain.png`` (E_xx at the initial state, just before the crease and
at the end).
"""

from __future__ import annotations

import argparse
import csv
import logging
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SCENE = HERE / "crease_step.toml"
STEP_EDGE = (4.0, 2.0)
#: the small (test) version: every other kelvin, no field files
SMALL = ["output.xdmf=false", "output.figures=false", "load.T=[300.0, 296.0, 292.0, 289.0, 287.0]"]

log = logging.getLogger("fig12_crease_step")


def flat_ratio(T, T0=303.0):
    """Thickness growth (relative to the mesh) of a flat layer bonded free-swollen at T0, at T."""
    from splitgel.equilibrium import free_swelling, layer
    from splitgel.material.params import Gel

    gel = Gel(Nv=0.01)
    l0 = [s for s in free_swelling(gel, 0.0).states_at(T0) if s.stable][0].stretch
    st = [s for s in layer(gel, l0, 0.0).states_at(T) if s.stable][0]
    return st.extra["thickness_stretch"] / l0


def snapshot(mech, u):
    """What the maps and the measurements need from one state."""
    from splitgel.analysis.creases import find_creases
    from splitgel.run.frames import log_strain

    E = log_strain(mech, u)
    x = mech.mesh.p + mech.nodal_displacement(u).T
    return {"exx": E[:, 0], "x": x, "creases": find_creases(mech.contact, u)}


def step_path(overrides=(), out=None):
    """Run the scene (a run folder at ``out``, or nothing written); measure every load point.

    Returns
    -------
    dict
        ``rows``, ``snaps`` (initial, last before contact, end), ``onset`` (the first row
        in contact or None), ``status``, ``message``, ``wall_time_s``, ``dofs``.
    """
    from splitgel.mechanics import ContinuationStopped
    from splitgel.run.progress import Progress
    from splitgel.run.static import build_static, iter_static, static_points
    from splitgel.scene.loader import load_scene

    scene = load_scene(SCENE, list(overrides))
    built = build_static(scene) if out is None else None
    t0 = time.perf_counter()
    rows, snaps, status, message = [], {}, "ok", "done"
    points = static_points(scene, built) if out is None else iter_static(scene, Path(out), Progress(enabled=False))
    mech = None
    left_top = None
    try:
        for pt in points:
            mech, u = pt["mech"], pt["u"]
            if "initial" not in snaps:
                snaps["initial"] = snapshot(mech, np.zeros_like(u))
                snaps["initial"]["T"] = scene["initial"]["T"]
                left_top = int(np.argmin(np.hypot(mech.mesh.p[0], mech.mesh.p[1] - 4.0)))
            s = snapshot(mech, u)
            s["T"] = pt["T"]
            cr = s["creases"]
            xs = mech.contact.positions(u)[:, mech.contact.nodes]
            h_left = (mech.mesh.p[1, left_top] + mech.nodal_displacement(u)[left_top, 1]) / 4.0
            row = {"T": pt["T"], "newton": pt["result"].iterations, "exx_min": float(s["exx"].min()),
                   "exx_min_x": float(mech._centroids[0, np.argmin(s["exx"])]),
                   "exx_min_y": float(mech._centroids[1, np.argmin(s["exx"])]),
                   "exx_max": float(s["exx"].max()), "top_min": float(xs[1].min()), "top_max": float(xs[1].max()),
                   "h_left_ratio": float(h_left), "flat_ratio": flat_ratio(pt["T"]), "creases": len(cr),
                   "crease_x": cr[0]["x"] if cr else None,
                   "crease_from_edge": cr[0]["x"] - STEP_EDGE[0] if cr else None,
                   "crease_depth": cr[0]["depth"] if cr else 0.0,
                   "max_pressure": max((c["pressure"] for c in cr), default=0.0)}
            rows.append(row)
            if not cr:
                snaps["before"] = s
            snaps["end"] = s
            log.info("T %.3f: E_xx %.4f..%.4f (min at %.2f, %.2f), %d creases%s", row["T"], row["exx_min"],
                     row["exx_max"], row["exx_min_x"], row["exx_min_y"], row["creases"],
                     f" at {row['crease_from_edge']:.3f} from the edge, depth {row['crease_depth']:.3f}" if cr else "")
    except ContinuationStopped as stop:
        status, message = "failed", str(stop)
    onset = next((r for r in rows if r["creases"]), None)
    return {"rows": rows, "snaps": snaps, "onset": onset, "status": status, "message": message,
            "wall_time_s": time.perf_counter() - t0, "dofs": mech.ndofs if mech else None,
            "cells": mech.nel if mech else None, "mesh": mech.mesh if mech else None}


def figure(result, path):
    """E_xx on the deformed cell at the initial state, just before the crease and at the end."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    mesh, snaps = result["mesh"], result["snaps"]
    keys = [k for k in ("initial", "before", "end") if k in snaps]
    vals = np.concatenate([snaps[k]["exx"] for k in keys])
    lim = max(abs(vals.min()), abs(vals.max()), 1e-6)
    fig, axes = plt.subplots(1, len(keys), figsize=(4.2 * len(keys), 3.6), squeeze=False)
    for ax, k in zip(axes[0], keys):
        s = snaps[k]
        polys = s["x"][:, mesh.t].transpose(2, 1, 0)  # (nel, 4, 2)
        pc = PolyCollection(polys, array=s["exx"], cmap="RdBu_r", edgecolors="none")
        pc.set_clim(-lim, lim)
        ax.add_collection(pc)
        ax.autoscale()
        ax.set_aspect("equal")
        label = {"initial": "initial (303 K)", "before": "before the crease", "end": "end"}[k]
        ax.set_title(f"{label}: T = {s['T']:.2f} K", fontsize=9)
        for c in s["creases"]:
            ax.plot(c["x"], c["y"] + c["depth"] + 0.3, "kv", ms=5)  # above the fold's mouth
        ax.plot(*STEP_EDGE, "k^", ms=5)
    fig.colorbar(pc, ax=axes[0].tolist(), label="lateral log strain E_xx (from the mesh state)", shrink=0.8)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_csv(rows, path):
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/crease_step")
    ap.add_argument("--small", action="store_true", help="the coarse test version")
    ap.add_argument("--set", action="append", default=[], help="scene overrides KEY=VALUE")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    res = step_path((SMALL if args.small else []) + args.set, out=args.out)
    out = Path(args.out)
    write_csv(res["rows"], out / "crease_step.csv")
    figure(res, out / "figures" / "fig12_log_strain.png")
    on = res["onset"]
    if on is None:
        log.info("no crease down to T = %.3f K (%s)", res["rows"][-1]["T"], res["message"])
    else:
        log.info("crease at T = %.3f K, %.3f from the step edge, %d dofs, %.1f s", on["T"], on["crease_from_edge"],
                 res["dofs"], res["wall_time_s"])
    # the check: far from the step (x = 0, four thicknesses of thick gel away from the step
    # wall... one thickness from it) the top is near the flat bonded layer's analytic height
    first = res["rows"][0]
    assert abs(first["h_left_ratio"] / first["flat_ratio"] - 1.0) < 0.05, first


if __name__ == "__main__":
    main()
