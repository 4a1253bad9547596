"""The dry disks at their shipped mesh against a Richardson extrapolation in the mesh.

The scenes ``studies/dry_disk_B03.toml`` and ``studies/dry_disk_B07.toml`` swell a disk
from the dry state (isotropic stretch 1.0001, mu about -8 kT) in water.  Their front
moves through the whole disk, and the harmonic face mean of the mobility (about 3e-4 D
on the dry side against D on the swollen side) slows it on coarse meshes, so the times
fall as the mesh is refined.  With ``t_p`` the time at which a quantity has made the
fraction p of its change, the limit of ``t_p`` in the mesh is extrapolated from the r x z
cells ``(n, n 2/5)`` for n = 20, 40, 80 (fixed ratio 2) with the observed order,

    t_lim = t_80 - (t_40 - t_80) / (r - 1),    r = (t_20 - t_40) / (t_40 - t_80),

and the shipped mesh's error is ``t_shipped / t_lim - 1``, for the volume ratio and the
centre stretch (the probe at the disk's centre).  Pass: every one within 1 % (the issue's
goal for a shipped scene at its defaults), with an observed order above 1.

The probe ``face`` (the top face at the axis) sits on a bath face and converges at order
about 1 only (its t90 +10 % at 80 x 32): it is reported, not judged.  It has no smooth
limit: from 120 x 48 cells on, the smooth state loses stability at the top face (the skin,
held by the dry core, creases at the mesh's scale; docs/fig6.md).  ``rim`` and ``edge``
are bath points whose t50 tends to 0.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

NAME = "dry_disk_convergence"
DESCRIPTION = ("dry disks (B03, B07) at their shipped mesh against the mesh limit (Richardson from "
               "20x8, 40x16, 80x32): t50/t90/t99 of the volume and the centre stretch within 1 %")

ROOT = Path(__file__).resolve().parent.parent
LADDER = (20, 40, 80)
QUANTITIES = ("volume", "centre", "face")
JUDGED = ("volume", "centre")


def _times(gel, cells, out):
    """t50/t90/t99 of each quantity on ``cells``, the run's summary and its wall time."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from time_order import _run, fraction_times

    h, summary, wall = _run(f"dry_disk_{gel}", [f"mesh.cells=[{cells[0]}, {cells[1]}]"], out)
    # the runs end at equilibrium (the stop test), so each quantity's last value is its end value
    columns = {"volume": "volume_ratio_dry", "centre": "centre.stretch", "face": "face.stretch"}
    times = {q: fraction_times(h["tbar"], h[c], float(h[c][-1])) for q, c in columns.items()}
    return times, summary, wall


def richardson(coarse, medium, fine):
    """``(limit, order)`` from three values on meshes refined by 2 each time (nan where not monotone)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from cube_convergence import richardson as through_three

    return through_three((1.0, 0.5, 0.25), (coarse, medium, fine))


def run(out: Path, quick: bool = False):
    from splitgel.report import Report
    from splitgel.scene import load_scene

    out = Path(out)
    rows, ok, worst = [], True, 0.0
    for gel in (("B03",) if quick else ("B03", "B07")):
        shipped = tuple(load_scene(ROOT / "studies" / f"dry_disk_{gel}.toml")["mesh"]["cells"])
        ladder = [(n, 2 * n // 5) for n in LADDER]
        runs = {}
        for cells in dict.fromkeys(ladder + [shipped]):
            runs[cells] = _times(gel, cells, out / f"{gel}_{cells[0]}x{cells[1]}")
        for q in QUANTITIES:
            for i, frac in enumerate((50, 90, 99)):
                lim, order = richardson(*(runs[c][0][q][i] for c in ladder))
                err = runs[shipped][0][q][i] / lim - 1.0
                judged = q in JUDGED
                if judged:
                    good = np.isfinite(err) and abs(err) <= 0.01 and order > 1.0
                    ok &= bool(good)
                    worst = max(worst, abs(err)) if np.isfinite(err) else np.inf
                rows.append({"series": f"{gel} {q} t{frac}", "gel": gel, "quantity": f"{q} t{frac}",
                             "limit_tbar": lim, "order": order, "shipped": f"{shipped[0]}x{shipped[1]}",
                             "error": err, "judged": judged,
                             "wall_time_s": runs[shipped][2], "steps": runs[shipped][1]["steps"],
                             **{f"err_{c[0]}x{c[1]}": runs[c][0][q][i] / lim - 1.0 for c in ladder}})
    return Report(NAME, rows, passed=ok,
                  summary=(f"shipped dry-disk meshes against the mesh limit: the largest error of the volume's "
                           f"and the centre's t50/t90/t99 is {100 * worst:.2f} % (pass: <= 1 %, observed order "
                           "> 1); the face probe (on a bath face, order about 1) is listed, not judged."))
