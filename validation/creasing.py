"""Creasing of a bonded gel layer swollen by the bath mu: onset against imperfection and mesh.

The scene is studies/crease_layer.toml (Nv = 0.01 at 297 K, bonded dry, plane strain,
a strip 4 dry thicknesses wide with symmetry sides, Q2, frictionless self-contact of the
top, a cosine dimple of amplitude a seeded in the middle).  Independent reference
numbers:

* before the surface folds the layer is the analytic flat bonded layer
  (docs/model.md section 5, solved in ``studies/crease_layer.layer_mu``): the first
  load point's thickness ratio must be the one its mu was computed for;
* the crease threshold of an incompressible neo-Hookean layer is h/H ~ 2.4 (Hong, Zhao &
  Suo 2009), an energetic one (a crease and the flat surface have the same energy), and
  Biot's wrinkle 3.4: the drained gel is compressible, so these bracket, not fix, the
  measured values.  Both are measured: the nucleation onset from a seed (first contact
  pressure on a segment, on loading) and the energetic threshold
  (``crease_layer.energetic_threshold``: the sign change of the creased state's grand
  potential minus the smooth one's, on unloading).

Rows: one per (mesh, amplitude) with the bracket of the onset (the last load point
without contact and the first with), the crease depth at the end, and the run time.
The onset is extrapolated linearly in the amplitude to a = 0 from the two smallest
amplitudes.  Rows 'rough': a strip 16 dry thicknesses wide whose top is a seeded random
cosine series with wavelengths down to 1 (``imperfection.shortest``), the same defect on
every mesh, so its onset can be refined: amplitudes 0.001-0.008 on 128x8 and 0.002 on
256x16, the onsets fitted to Koiter's law ``r0 - C a^(2/3)``.  Acceptance: the flat-layer
check to 0.2 %, every run creases with an onset inside 2.0 < h/H < 3.6, and the
energetic threshold exists below the snap with the reopened surface back on the smooth
state (its energy to 1e-9); every rough strip creases below the smooth seed's onset
(2.68), earlier for a larger defect, with the two meshes within one load step (0.05).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from splitgel.report import Report

NAME = "creasing"
DESCRIPTION = "bonded layer swollen by mu: crease onset (self-contact) vs imperfection amplitude and mesh, Q2"

ROOT = Path(__file__).resolve().parents[1]

#: (cells, amplitude) of the full case; quick: the coarse test strip only
FULL = [([64, 16], 0.004), ([64, 16], 0.002), ([64, 16], 0.001), ([32, 8], 0.002)]
QUICK = [([32, 8], 0.002)]
#: (cells, amplitude) of the energetic threshold (load past the snap and back)
ENERGY_FULL = [([32, 8], 0.004), ([32, 8], 0.002), ([32, 8], 0.001), ([64, 16], 0.002)]
ENERGY_QUICK = [([32, 8], 0.002)]
#: (cells, amplitude) of the rough strip (16 wide, a random cosine series of the top with shortest
#: wavelength ROUGH_SHORTEST, seed 1): the onset at a defect that is the same on every mesh
ROUGH_FULL = [([128, 8], 0.001), ([128, 8], 0.002), ([256, 16], 0.002), ([128, 8], 0.004), ([128, 8], 0.008)]
ROUGH_QUICK = [([64, 8], 0.004)]
ROUGH_SHORTEST = 1.0
#: the quick rough strip's load points (flat-layer ratios)
ROUGH_QUICK_RATIOS = [1.5, 2.0, 2.4, 2.5, 2.6]
#: load points: thickness ratios of the flat layer, every 0.005 near the onset
RATIOS = [1.5, 2.0, 2.3, 2.4, 2.5] + [round(2.55 + 0.005 * k, 3) for k in range(44)] + [2.8, 2.9, 3.0]


def _study():
    sys.path.insert(0, str(ROOT / "studies"))
    import crease_layer

    return crease_layer


def _num(x):
    return float("nan") if x is None else x


def extrapolate(amplitudes, onsets, power):
    """Onset at zero amplitude from two amplitudes, assuming ``onset = r0 - C a^power``."""
    (a1, o1), (a2, o2) = zip(amplitudes, onsets)
    w1, w2 = a1**power, a2**power
    return (o1 * w2 - o2 * w1) / (w2 - w1)


def _path_row(series, cells, a, res, status):
    """One report row of a loading path: the onset bracket in the load's own measure (the flat
    layer's ratio at the load point's mu; NaN if nothing creased) and the end state."""
    on, before, last = res["onset"], res["before"], res["rows"][-1]
    return {"series": series, "cells": f"{cells[0]}x{cells[1]}", "amplitude": a, "dofs": res["dofs"],
            "flat_check_error": abs(res["rows"][0]["h_over_H"] / 1.5 - 1.0),
            "onset_below": before["h_over_H_flat"] if before else float("nan"),
            "onset_at": on["h_over_H_flat"] if on else float("nan"),
            "onset_volume_ratio": on["h_over_H"] if on else float("nan"),
            "onset_depth": on["depth_max"] if on else float("nan"),
            "end_ratio": last["h_over_H"], "end_depth": last["depth_max"], "end_creases": last["creases"],
            "status": status, "wall_time_s": res["wall_time_s"]}


def run(out: Path, quick: bool = False) -> Report:
    cl = _study()
    mu = "[" + ", ".join(f"{cl.layer_mu(r):.8f}" for r in RATIOS) + "]"
    rows, ok = [], True
    for cells, a in (QUICK if quick else FULL):
        sets = [f"mesh.cells={cells}", f"imperfection.amplitude={a}", "output.xdmf=false", "output.figures=false"]
        sets = (cl.SMALL + sets[1:]) if quick else sets + [f"load.mu={mu}"]
        res = cl.crease_path(sets)
        row = _path_row(f"{cells[0]}x{cells[1]} Q2", cells, a, res, res["status"])
        rows.append(row)
        ok = ok and row["flat_check_error"] < 2e-3 and 2.0 < row["onset_at"] < 3.6
    ext = ""
    same = sorted([r for r in rows if r["cells"] == "64x16" and r["onset_at"] == r["onset_at"]
                   and not r["series"].endswith("energetic")],
                  key=lambda r: r["amplitude"])[:2]
    if len(same) == 2:
        amps = [r["amplitude"] for r in same]
        mids = [0.5 * (r["onset_below"] + r["onset_at"]) for r in same]
        ext = (f" Onset extrapolated to a = 0 from a = {amps[0]:g}, {amps[1]:g} (bracket midpoints): "
               f"{extrapolate(amps, mids, 2 / 3):.3f} (Koiter's a^(2/3) law of a subcritical pitchfork), "
               f"{extrapolate(amps, mids, 1.0):.3f} (linear).")
    nucleation, energetic = list(rows), []
    for cells, a in ENERGY_QUICK if quick else ENERGY_FULL:
        path = (cl.ENERGY_UP_SMALL, cl.ENERGY_DOWN_SMALL) if quick else (None, None)
        e = cl.energetic_threshold([f"mesh.cells={cells}", f"imperfection.amplitude={a}"], *path)
        th = e["threshold"]
        rows.append({"series": f"{cells[0]}x{cells[1]} Q2 energetic", "cells": f"{cells[0]}x{cells[1]}",
                     "amplitude": a, "dofs": None, "flat_check_error": None,
                     "onset_below": e["bracket"][0] if e["bracket"] else float("nan"),
                     "onset_at": th if th is not None else float("nan"),
                     "onset_volume_ratio": None, "onset_depth": None, "end_ratio": None, "end_depth": None,
                     "end_creases": None, "status": e["message"], "wall_time_s": e["wall_time_s"]})
        energetic.append(((cells, a), e))
        # the creased state is favourable below the snap, and the reopened surface is the smooth state again
        ok = ok and th is not None and e["snap"] is not None and th < e["snap"] and e["smooth_mismatch"] < 1e-9
    rough = []
    for cells, a in ROUGH_QUICK if quick else ROUGH_FULL:
        res = cl.rough_path(cells, a, ROUGH_SHORTEST, 1, ROUGH_QUICK_RATIOS if quick else None)
        rows.append(_path_row(f"{cells[0]}x{cells[1]} Q2 rough", cells, a, res, res["message"]))
        rough.append(rows[-1])
        ok = ok and rows[-1]["flat_check_error"] < 2e-3 and 2.0 < rows[-1]["onset_at"] < 2.68
    # a larger defect nucleates earlier; the two meshes of the same defect agree to one load step (0.05)
    by_amp = sorted((r for r in rough if r["cells"] == "128x8"), key=lambda r: r["amplitude"])
    ok = ok and all(a["onset_at"] >= b["onset_at"] for a, b in zip(by_amp, by_amp[1:]))
    same = [r["onset_at"] for r in rough if r["amplitude"] == 0.002]
    ok = ok and (len(same) < 2 or abs(same[0] - same[1]) <= 0.05 + 1e-9)
    koiter = ""
    if len(by_amp) >= 3:
        # Koiter's law of an imperfect subcritical bifurcation: onset = r0 - C a^(2/3)
        w = np.array([r["amplitude"] for r in by_amp]) ** (2.0 / 3.0)
        mid = np.array([0.5 * (r["onset_below"] + r["onset_at"]) for r in by_amp])
        C, r0 = np.polyfit(-w, mid, 1)
        koiter = (f" Fitted to Koiter's onset = r0 - C a^(2/3) (128x8, bracket midpoints): r0 = {r0:.3f}, C = {C:.1f},"
                  f" largest misfit {np.max(np.abs(r0 - C * w - mid)):.3f}; h/H = 2.4 at a = "
                  f"{((r0 - 2.4) / C) ** 1.5:.4f}.")
    from splitgel.equilibrium.wrinkling import drained_threshold
    from splitgel.material.params import Gel

    wr = drained_threshold(Gel(Nv=0.01), 297.0, cl.LAM0).thickness_ratio
    summary = ("Crease onset (first contact pressure on a segment), as the flat layer's thickness ratio at the "
               "load point's mu: " +
               "; ".join(f"{r['cells']} a = {r['amplitude']:g}: between {r['onset_below']:.3f} and "
                         f"{r['onset_at']:.3f} ({r['wall_time_s']:.0f} s, {r['dofs']} dofs)"
                         for r in nucleation) + "." +
               ext + f" Drained wrinkling threshold (splitgel.equilibrium.wrinkling.drained_threshold): {wr:.4f}. "
               "Energetic crease threshold (a closed crease and the smooth surface have the same grand potential "
               "at the same bath mu, from the unloading path; rows 'energetic': onset_at, with onset_below the "
               "lower end of its bracket): " +
               "; ".join(f"{c[0]}x{c[1]} a = {a:g}: {_num(e['threshold']):.3f}"
                         f" (snap at {e['snap']}, reopens below {e['opens_below']}, {e['wall_time_s']:.0f} s)"
                         for (c, a), e in energetic) + ". "
               "Rough strip (16 wide, a random cosine series of the top, shortest wavelength "
               f"{ROUGH_SHORTEST:g}, seed 1; rows 'rough'), first contact between: " +
               "; ".join(f"{r['cells']} a = {r['amplitude']:g}: {r['onset_below']:.2f} - {r['onset_at']:.2f} "
                         f"({r['end_creases']} creases at {r['end_ratio']:.3f}, {r['wall_time_s']:.0f} s)"
                         for r in rough) + "." + koiter + " "
               "Hong, Zhao & Suo 2009 (incompressible): crease 2.4 (energetic), wrinkle 3.4; the undrained gel is "
               "that incompressible solid, so 2.4 bounds the drained energetic threshold from above.")
    return Report(NAME, rows, summary, bool(ok))
