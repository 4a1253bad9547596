"""The swelling annulus of Figs. 14-15, coarse: does it buckle out of plane, and how.

``studies/annulus.toml`` on a coarse mesh (``COARSE``: Q2 on 2 x 24 x 2 hexes, 4 waves of 6
cells around) run to ``END`` tbar: the rim's vertical displacement u_z(theta) is analysed
as in ``studies/fig14_15_annulus.py`` (modes.csv in the run folder).  Checked:

- it buckles: a wave (n >= 1) on the top outer edge grows beyond ``WAVE`` x the imperfection
  (0.5 mm, a tenth of the thickness);
- out of proportion with the plate's thickening: the largest wave over the n = 0 part grows
  by more than ``GROWTH`` times from the first ``EARLY`` tbar (where the waves are the linear
  response to the random imperfection, of the order of the thickening itself) to the end;
- solvent is conserved: ``mass_error`` of the run below 1e-6.

The mode numbers and times are reported, not checked: they need the fine mesh.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

NAME = "annulus"
DESCRIPTION = "Figs. 14-15 annulus on a coarse Q2 mesh: axisymmetric at first, then buckled out of plane"

ROOT = Path(__file__).resolve().parent.parent
COARSE = ["mesh.cells=[2, 24, 2]", "output.checkpoint_every=0", "output.figures=false"]
#: the coarse plate buckles at tbar ~ 45-55 (measured: the largest wave 0.42 mm at tbar 45.6, 1.35 mm
#: at 56.2; past 57.4 its steps fall below 0.03)
END = 55.0
WAVE = 5.0
EARLY = 5.0
#: an unbuckled plate's waves are the linear response to the imperfection, in proportion to the
#: thickening (the ratio stays put); measured 1.62 early -> 5.33 at tbar 55 (3.3 x)
GROWTH = 2.0


def run(out, quick: bool = False):
    import numpy as np

    import splitgel
    from splitgel.report import Report

    studies = str(ROOT / "studies")
    if studies not in sys.path:
        sys.path.insert(0, studies)
    import fig14_15_annulus as study  # noqa: PLC0415  (the study's own analysis)

    end = END  # quick or not: the case is the buckling, which needs the whole window
    with tempfile.TemporaryDirectory() as work:
        folder = Path(work) / "annulus"
        t0 = time.perf_counter()
        try:
            r = splitgel.run(study.SCENE, out=folder, overrides=COARSE + [f"time.end={end}"], quiet=True)
        except splitgel.NumericalFailure:
            r = splitgel.Run(folder)
        wall = time.perf_counter() - t0
        res = study.analyse(r, folder)
        tbar = res.pop("_tbar")
        res.pop("_n")
        amp = np.loadtxt(folder / "modes.csv", delimiter=",", skiprows=1)[:, 2:-1]
        early = (tbar > 0) & (tbar <= EARLY)
        ratio = amp[:, 1:].max(1) / np.maximum(amp[:, 0], 1e-300)
        axisym = float(ratio[early].max()) if early.any() else np.nan
        a0 = r.summary["resolved"]["imperfection"]["amplitude"]
        mass = r.summary.get("mass_error")
        row = {"cells": "2 x 24 x 2 Q2", "tbar_end": res["tbar_end"], "status": r.status,
               "steps": r.summary.get("steps"), "early_wave_over_n0": axisym, "final_wave_over_n0": float(ratio[-1]),
               "max_wave_mm": res["max_wave_amplitude"], "final_mode": res["final_mode"],
               "transitions": "; ".join(f"{x['from']}->{x['to']} at {x['tbar']:.4g}" for x in res["transitions"]),
               "mass_error": mass, "wall_time_s": wall}
    passed = bool(ratio[-1] > GROWTH * axisym and res["max_wave_amplitude"] > max(study.ONSET, WAVE * a0)
                  and mass is not None and abs(mass) < 1e-6)
    summary = (f"Coarse annulus (2 x 24 x 2 Q2) to tbar {row['tbar_end']:.4g} ({row['status']}, {row['steps']} steps, "
               f"{wall:.0f} s): wave/n0 {axisym:.2g} early, {ratio[-1]:.3g} at the end (> {GROWTH:g} x), "
               f"largest wave {row['max_wave_mm']:.3g} mm "
               f"(> {max(study.ONSET, WAVE * a0):g}), final mode {row['final_mode']}, transitions "
               f"[{row['transitions']}], mass error {mass}.")
    return Report(NAME, [row], summary=summary, passed=passed)
