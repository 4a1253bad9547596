"""Issue 13 item 1: creasing of a bonded gel layer swollen by raising the bath mu.

Maths.  The flat layer bonded in the dry state (lateral stretch lam0 = 1.0001) is the
laterally constrained state of docs/model.md section 5: at bath mu its thickness swelling
ratio h/H = l3 solves

    mu = Nv / J (l3^2 - 1) + m1(J, T),    J = lam0^2 l3            (T = 297 K, Nv = 0.01).

It is homogeneous up to a surface instability.  Hong, Zhao & Suo (2009) put the crease of
an incompressible neo-Hookean layer at h/H ~ 2.4 and Biot's wrinkle at ~3.4; the drained
gel is compressible, so both are measured here instead.  A crease is a fold of the free
surface in self-contact (splitgel.mechanics.contact): its **onset** is the first load point
with a contact pressure on a segment; with a seeded surface dimple (imperfection.kind =
"surface", amplitude a) the surface snaps shut at a limit point of the smooth path, which
the static sweep passes by pseudo-transient continuation (contact.relax).

A crease is a first-order transition: nucleating it from a smooth surface needs the
barrier to vanish (the wrinkle's subcritical limit point, where the seeded surface
snaps), but it is energetically favourable earlier.  Hong, Zhao & Suo's 2.4 is that
**energetic threshold**: the ratio at which a creased state and the smooth one have the
same energy.  :func:`energetic_threshold` measures it for the drained gel: the path
goes up past the snap and back down, and at each unloading point the grand potential
of the drained gel (``GelMechanics.energy``: network + mixing - mu (J - 1), contact
penalty included) is compared with the smooth state's at the same bath mu on the same
seeded mesh,

    dPi(mu) = Pi_creased(mu) - Pi_smooth(mu):

the threshold is where dPi changes sign.  Below it the crease is metastable and, on a
mesh, survives a little further down before it opens (its size pinned by the surface
cells).

HZS's number bounds this one from above.  Undrained (no solvent moves), every material
point keeps its J, so the gel is the incompressible neo-Hookean network
``Nv/2 (F:F - 3) + const`` with ``det F = J0``; writing ``F = G F_flat`` with the flat
state's stretches (lam0, lam0 h/H, lam0), ``G`` is an isochoric plane-strain deformation of
an incompressible neo-Hookean solid pre-stretched in the ratio h/H, and HZS's crease
condition (a plane-strain compression of 0.35, a stretch ratio 1/0.65^2 = 2.37) is
``h/H = 2.4``.  The drained gel at the same mu minimises the same energy over more
fields (J free), the flat state being common to both: so its creased state is at least
as favourable, and its energetic threshold is at most 2.4.

A rough top (:func:`rough_path`): a strip 16 dry thicknesses wide whose top is a seeded
random cosine series (``imperfection.shortest``: wavelengths down to a stated length,
even about the symmetry sides), the same surface on every mesh.  Its creases nucleate
one by one at the surface's weakest places; the first contact, the number of creases,
their spacing and depth are measured against h/H.

Scene: studies/crease_layer.toml.  Run: ``python studies/crease_layer.py [--small] [--energetic | --rough] [--out DIR]``
writes the run folder (``splitgel run`` files) plus ``crease.csv`` (one row per load point:
h/H, contact pairs, creases, depth, spacing) and ``figures/crease_layer.png``; with
``--energetic``, ``energy.csv`` (one row per unloading point: h/H, dPi, depth, contact
pairs) and ``figures/crease_energy.png`` instead; with ``--rough`` (``--cells``,
``--amplitude``, ``--shortest``, ``--seed``), the rough strip's ``crease.csv`` and
``figures/crease_rough.png`` (creases, spacing, depth and the top surface at three loads).
"""

from __future__ import annotations

import argparse
import csv
import logging
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SCENE = HERE / "crease_layer.toml"
LAM0 = 1.0001
#: the small (test) version: a coarse strip and the load points near the onset only
SMALL = ["mesh.cells=[32, 8]", "output.xdmf=false", "output.figures=false",
         "load.mu=[-0.091888, -0.076612, -0.067459, -0.061514, -0.057499, -0.053495, -0.051509, -0.049537, "
         "-0.047583, -0.045647]"]

log = logging.getLogger("crease_layer")


def layer_mu(ratio, T=297.0, Nv=0.01, lam0=LAM0):
    """Bath mu of the flat bonded layer at thickness swelling ratio ``ratio`` (the maths above)."""
    from splitgel.material import law
    from splitgel.material.params import Gel

    J = lam0**2 * ratio
    return float(Nv / J * (ratio**2 - 1) + law.m1(J, T, Gel(Nv=Nv)))


def flat_ratio(mu, T=297.0, Nv=0.01, lam0=LAM0):
    """Thickness ratio of the flat bonded layer at bath ``mu`` (inverse of :func:`layer_mu`)."""
    from scipy.optimize import brentq

    return float(brentq(lambda r: layer_mu(r, T, Nv, lam0) - mu, 1.0 + 1e-6, 50.0, xtol=1e-12))


def measure(mech, u, width):
    """Contact and crease numbers of one converged state."""
    from splitgel.analysis.creases import find_creases, spacing

    slaves, p = mech.contact.pressures(u)
    cr = find_creases(mech.contact, u)
    return {"contact_pairs": int(len(slaves)), "max_pressure": float(p.max()) if len(p) else 0.0,
            "max_penetration": float(mech.contact.last["max_penetration"]), "creases": len(cr),
            "crease_x": ";".join(f"{c['x']:.4f}" for c in cr), "depth_max": max((c["depth"] for c in cr), default=0.0),
            "spacing": spacing([c["X"] for c in cr], 0.0, width) if cr else None}


def crease_path(overrides=(), out=None, profiles=False):
    """Run the scene (a run folder at ``out``, or nothing written) and measure every load point.

    Parameters
    ----------
    overrides : sequence of str
        Scene overrides ``KEY=VALUE``.
    out : path, optional
        A run folder to write (``splitgel run``'s files).
    profiles : bool
        Also keep the free surface's current shape at every load point.

    Returns
    -------
    dict
        ``rows`` (one per converged load point), ``onset`` (the first row in contact, or
        None), ``before`` (the row before it), ``status``/``message`` of the path,
        ``wall_time_s``, ``dofs``; with ``profiles``, ``profiles``: one ``(x, y)`` pair of
        arrays per row, the surface nodes' current positions in order along it.
    """
    from splitgel.analysis.creases import surface_chain
    from splitgel.mechanics import ContinuationStopped
    from splitgel.run.progress import Progress
    from splitgel.run.static import iter_static, static_points
    from splitgel.scene.loader import load_scene

    scene = load_scene(SCENE, list(overrides))
    width = scene["mesh"]["size"][0]
    t0 = time.perf_counter()
    rows, status, message, dofs, shapes, chain = [], "ok", "done", None, [], None
    if out is None:
        points = static_points(scene)
    else:
        points = iter_static(scene, Path(out), Progress(enabled=False))
    try:
        for pt in points:
            mech = pt["mech"]
            dofs = mech.ndofs
            ratio = pt["row"]["volume_ratio"] * LAM0  # the mesh is the 1.0001-stretched dry state
            row = {"mu": pt["mu"], "h_over_H": ratio, "h_over_H_flat": flat_ratio(pt["mu"]),
                   "newton": pt["result"].iterations, **measure(mech, pt["u"], width)}
            rows.append(row)
            if profiles:
                if chain is None:  # the surface's node order is the mesh's: found once
                    chain = surface_chain(mech.contact)
                shapes.append(tuple(mech.contact.positions(pt["u"])[:, chain]))
            log.info("mu %.6f h/H %.4f newton %d: %d pairs, %d creases, depth %.4f", row["mu"], ratio,
                     row["newton"], row["contact_pairs"], row["creases"], row["depth_max"])
    except ContinuationStopped as stop:
        status, message = "failed", str(stop)
    onset = next((i for i, r in enumerate(rows) if r["contact_pairs"] > 0), None)
    res = {"rows": rows, "onset": rows[onset] if onset is not None else None,
           "before": rows[onset - 1] if onset else None, "status": status, "message": message,
           "wall_time_s": time.perf_counter() - t0, "dofs": dofs, "scene": scene}
    if profiles:
        res["profiles"] = shapes
    return res


#: the rough strip: 16 dry thicknesses wide, a random cosine series of the top (imperfection.shortest)
ROUGH_WIDTH = 16.0
#: its load points (flat-layer ratios): every 0.1 to 2.0, then every 0.05
ROUGH_RATIOS = [1.5, 1.6, 1.7, 1.8, 1.9, 2.0] + [round(2.05 + 0.05 * k, 3) for k in range(16)]


def rough_overrides(cells=(128, 8), amplitude=0.002, shortest=1.0, seed=1, ratios=None):
    """Scene overrides of the rough strip: the top a seeded random cosine series.

    The series (``imperfection.kind = "surface"``, ``wavelength = 0``, ``shortest``) has
    wavelengths from twice the strip down to ``shortest`` and largest offset ``amplitude``
    (dry thicknesses), decaying to zero 0.2 below the top: the same surface on every
    mesh, so that the onset can be refined in the mesh at a fixed defect.
    """
    ratios = ROUGH_RATIOS if ratios is None else ratios
    mu = "[" + ", ".join(f"{layer_mu(r):.10f}" for r in ratios) + "]"
    return [f"mesh.size=[{ROUGH_WIDTH}, 1.0]", f"mesh.cells=[{cells[0]}, {cells[1]}]",
            'imperfection.kind="surface"', "imperfection.wavelength=0", f"imperfection.shortest={shortest}",
            f"imperfection.amplitude={amplitude}", f"imperfection.seed={seed}", f"load.mu={mu}",
            "output.xdmf=false", "output.figures=false"]


def rough_path(cells=(128, 8), amplitude=0.002, shortest=1.0, seed=1, ratios=None, overrides=()):
    """The rough strip swollen through its creases: :func:`crease_path` of :func:`rough_overrides`.

    Every row gains ``spacing_current``: the mean crease spacing in current thicknesses of
    the flat layer (mesh x over h/H; the strip is held laterally, so its x is the current
    one to 1e-4).

    Returns
    -------
    dict
        As :func:`crease_path` with ``profiles``.
    """
    res = crease_path(rough_overrides(cells, amplitude, shortest, seed, ratios) + list(overrides), profiles=True)
    for r in res["rows"]:
        r["spacing_current"] = r["spacing"] / r["h_over_H_flat"] if r["spacing"] else None
    return res


#: the energetic threshold's path (flat-layer ratios): up past the snap, then down in steps of 0.05
ENERGY_UP = [1.5, 2.0, 2.3, 2.5] + [round(2.55 + 0.01 * k, 3) for k in range(21)] + [2.8, 2.9]
ENERGY_DOWN = [round(2.85 - 0.05 * k, 3) for k in range(21)]
#: the small (test) version of that path
ENERGY_UP_SMALL = [2.0, 2.5, 2.6, 2.65, 2.67, 2.68, 2.69, 2.7, 2.75, 2.8]
ENERGY_DOWN_SMALL = [round(2.75 - 0.05 * k, 3) for k in range(17)]


def _energy_path(ratios, overrides):
    """Converged static states of the scene at the flat-layer ``ratios`` (in this order):
    flat ratio, grand potential, contact and crease numbers; stops where the path stops."""
    from splitgel.mechanics import ContinuationStopped
    from splitgel.run.static import static_points
    from splitgel.scene.loader import load_scene

    mu = "[" + ", ".join(f"{layer_mu(r):.10f}" for r in ratios) + "]"
    scene = load_scene(SCENE, list(overrides) + [f"load.mu={mu}", "output.xdmf=false", "output.figures=false"])
    width = scene["mesh"]["size"][0]
    rows, message = [], "done"
    try:
        for pt, ratio in zip(static_points(scene), ratios):
            mech = pt["mech"]
            rows.append({"flat": ratio, "mu": pt["mu"], "energy": mech.energy(pt["u"], pt["mu"], pt["T"]),
                         **measure(mech, pt["u"], width)})
    except ContinuationStopped as stop:
        message = str(stop)
    return rows, message


def energetic_threshold(overrides=(), up=None, down=None):
    """The ratio at which a closed crease and the smooth surface have the same energy.

    Parameters
    ----------
    overrides : sequence of str
        Scene overrides (mesh, amplitude).
    up, down : list of float, optional
        Flat-layer ratios of the loading path (past the snap) and of the unloading one
        (default :data:`ENERGY_UP`, :data:`ENERGY_DOWN`).

    Returns
    -------
    dict
        ``rows`` (one per unloading point: ``flat``, ``dPi``, ``depth_max``,
        ``contact_pairs``), ``threshold`` (the first sign change of dPi going down,
        linear between the two points, or, where the crease shrinks away while dPi is
        still negative, the midpoint of the last ratio in contact and the first without;
        None if neither happens) and its ``bracket`` (lo, hi), ``opens_below`` (the
        last unloading ratio still in contact), ``smooth_mismatch`` (largest relative
        energy difference where the unloaded surface reopened: zero if the crease leaves
        nothing behind), ``snap`` (the first loading ratio in contact), ``message``,
        ``wall_time_s``.
    """
    up = ENERGY_UP if up is None else up
    down = ENERGY_DOWN if down is None else down
    t0 = time.perf_counter()
    loaded, message = _energy_path(list(up) + list(down), overrides)
    first = next((i for i, r in enumerate(loaded) if r["contact_pairs"] > 0), None)
    snap = loaded[first]["flat"] if first is not None else None
    unloading = loaded[len(up):]
    # the smooth branch at the unloading points below the snap (the loading path's own where it has them)
    below = sorted({r["flat"] for r in unloading if snap is None or r["flat"] < snap})
    smooth, _ = _energy_path(below, overrides)
    ref = {r["flat"]: r["energy"] for r in smooth}
    rows, threshold, opens, mismatch = [], None, None, 0.0
    for r in unloading:
        if r["flat"] not in ref:
            continue
        d = r["energy"] - ref[r["flat"]]
        rows.append({"flat": r["flat"], "dPi": d, "depth_max": r["depth_max"], "contact_pairs": r["contact_pairs"]})
        if r["contact_pairs"] > 0:
            opens = r["flat"]
        else:
            mismatch = max(mismatch, abs(d / ref[r["flat"]]))
    bracket = None
    for a, b in zip(rows, rows[1:]):
        if a["dPi"] < 0 <= b["dPi"] and b["contact_pairs"] > 0:
            threshold = a["flat"] + (b["flat"] - a["flat"]) * a["dPi"] / (a["dPi"] - b["dPi"])
            bracket = (b["flat"], a["flat"])
            break
        if a["dPi"] < 0 and a["contact_pairs"] > 0 and b["contact_pairs"] == 0:
            # the crease shrank away while still favourable: the threshold is where it vanished
            threshold, bracket = 0.5 * (a["flat"] + b["flat"]), (b["flat"], a["flat"])
            break
    return {"rows": rows, "threshold": threshold, "bracket": bracket, "opens_below": opens,
            "smooth_mismatch": mismatch, "snap": snap, "message": message, "wall_time_s": time.perf_counter() - t0}


def write_csv(rows, path):
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def _two_panels():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(1, 2, figsize=(9, 3.6))


def _save(fig, path):
    import matplotlib.pyplot as plt

    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def figure(result, path):
    rows = result["rows"]
    r = np.array([x["h_over_H"] for x in rows])
    fig, ax = _two_panels()
    ax[0].plot(r, [x["depth_max"] for x in rows], "o-", ms=3)
    ax[0].set_xlabel("thickness swelling ratio h/H")
    ax[0].set_ylabel("crease depth (mesh units)")
    ax[0].axvline(2.4, color="0.6", ls=":", label="HZS 2009 crease (incompressible)")
    ax[0].axvline(3.4, color="0.6", ls="--", label="Biot wrinkle (incompressible)")
    ax[0].legend(fontsize=7)
    ax[1].semilogy(r, [max(x["max_pressure"], 1e-8) for x in rows], "o-", ms=3)
    ax[1].set_xlabel("thickness swelling ratio h/H")
    ax[1].set_ylabel("largest contact pressure (kT/nu)")
    _save(fig, path)


def rough_figure(result, path):
    """The rough strip: creases and their spacing, their depth, and the surface at three loads."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = result["rows"]
    r = np.array([x["h_over_H_flat"] for x in rows])
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    ax[0].plot(r, [x["creases"] for x in rows], "o-", ms=3)
    ax[0].set_xlabel("flat-layer thickness ratio h/H")
    ax[0].set_ylabel("creases")
    sp = ax[0].twinx()
    sp.plot(r, [x["spacing_current"] if x["spacing_current"] else np.nan for x in rows], "s--", ms=3, color="C1")
    sp.set_ylabel("mean spacing / current thickness", color="C1")
    ax[1].plot(r, [x["depth_max"] for x in rows], "o-", ms=3)
    ax[1].axvline(2.4, color="0.6", ls=":", label="HZS 2009 crease (incompressible)")
    ax[1].set_xlabel("flat-layer thickness ratio h/H")
    ax[1].set_ylabel("deepest crease (mesh units)")
    ax[1].legend(fontsize=7)
    hot = [i for i, x in enumerate(rows) if x["creases"] > 0]
    pick = sorted({hot[0], hot[len(hot) // 2], hot[-1]}) if hot else [len(rows) - 1]
    for i in pick:
        x, y = result["profiles"][i]
        ax[2].plot(x, y, lw=0.8, label=f"h/H {rows[i]['h_over_H_flat']:.2f}: {rows[i]['creases']} creases")
    ax[2].set_xlabel("x (current, mesh units)")
    ax[2].set_ylabel("top surface y")
    ax[2].legend(fontsize=7)
    _save(fig, path)


def energy_figure(result, path):
    """dPi and the crease depth against the flat ratio along the unloading path."""
    rows = result["rows"]
    r = np.array([x["flat"] for x in rows])
    fig, ax = _two_panels()
    ax[0].plot(r, [x["dPi"] for x in rows], "o-", ms=3)
    ax[0].axhline(0.0, color="0.6", lw=0.8)
    if result["threshold"] is not None:
        ax[0].axvline(result["threshold"], color="C3", ls="--", label=f"threshold {result['threshold']:.3f}")
    if result["snap"] is not None:
        ax[0].axvline(result["snap"], color="C2", ls=":", label=f"snap on loading {result['snap']:.2f}")
    ax[0].axvline(2.4, color="0.6", ls=":", label="HZS 2009 (incompressible) 2.4")
    ax[0].set_xlabel("flat-layer thickness ratio h/H (unloading)")
    ax[0].set_ylabel("Pi_creased - Pi_smooth")
    ax[0].legend(fontsize=7)
    ax[1].plot(r, [x["depth_max"] for x in rows], "o-", ms=3)
    ax[1].set_xlabel("flat-layer thickness ratio h/H (unloading)")
    ax[1].set_ylabel("crease depth (mesh units)")
    _save(fig, path)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/crease_layer")
    ap.add_argument("--small", action="store_true", help="the coarse test version")
    ap.add_argument("--energetic", action="store_true",
                    help="the energetic threshold instead (up past the snap and back): energy.csv and a figure")
    ap.add_argument("--rough", action="store_true",
                    help="the 16-wide strip with a random cosine-series top instead: onset, spacing, depth")
    ap.add_argument("--cells", type=int, nargs=2, default=[128, 8], help="--rough: the mesh")
    ap.add_argument("--amplitude", type=float, default=0.002, help="--rough: largest offset of the top")
    ap.add_argument("--shortest", type=float, default=1.0, help="--rough: shortest wavelength of the series")
    ap.add_argument("--seed", type=int, default=1, help="--rough: seed of the series")
    ap.add_argument("--set", action="append", default=[], help="scene overrides KEY=VALUE")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if args.rough:
        res = rough_path(args.cells, args.amplitude, args.shortest, args.seed, overrides=args.set)
        out = Path(args.out)
        write_csv(res["rows"], out / "crease.csv")
        rough_figure(res, out / "figures" / "crease_rough.png")
        on, before = res["onset"], res["before"]
        log.info("first contact between h/H = %s and %s (flat-layer ratios); %s; %d dofs, %.1f s",
                 before["h_over_H_flat"] if before else None, on["h_over_H_flat"] if on else None,
                 res["message"], res["dofs"], res["wall_time_s"])
        return
    if args.energetic:
        path = (ENERGY_UP_SMALL, ENERGY_DOWN_SMALL) if args.small else (None, None)
        res = energetic_threshold((["mesh.cells=[32, 8]"] if args.small else []) + args.set, *path)
        out = Path(args.out)
        write_csv(res["rows"], out / "energy.csv")
        energy_figure(res, out / "figures" / "crease_energy.png")
        log.info("energetic threshold %s (bracket %s), snap on loading at %s, reopens below %s; %.1f s",
                 res["threshold"], res["bracket"], res["snap"], res["opens_below"], res["wall_time_s"])
        return
    res = crease_path((SMALL if args.small else []) + args.set, out=args.out)
    out = Path(args.out)
    write_csv(res["rows"], out / "crease.csv")
    figure(res, out / "figures" / "crease_layer.png")
    on, before = res["onset"], res["before"]
    if on is None:
        log.info("no contact up to h/H = %.4f (%s)", res["rows"][-1]["h_over_H"], res["message"])
    else:
        log.info("onset: contact between h/H = %.4f and %.4f; %d dofs, %.1f s", before["h_over_H"] if before else 0.0,
                 on["h_over_H"], res["dofs"], res["wall_time_s"])
    # the check: the layer is the analytic flat layer until the surface folds (the first load
    # point is h/H = 1.25 in the scene, 1.5 in --small)
    first = res["rows"][0]
    flat, want = first["h_over_H"], first["h_over_H_flat"]
    if first["creases"] or abs(flat / want - 1.0) > 2e-3:
        raise SystemExit(f"check failed: the first load point's h/H is {flat:.6f}, the flat layer's {want:.6f}")
    log.info("check: the first load point's h/H %.6f is the flat layer's %.6f", flat, want)


if __name__ == "__main__":
    main()
