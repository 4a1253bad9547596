"""The heat-only cube scene (studies/cube_heat_only.toml) against the product series.

The scene conducts heat through the eighth cube [0, 0.5]^3 held in its 303 K mesh
state (J = 10.658), bath 283 K on the three outer faces.  With constant properties
the centre-cell temperature would be (T - Tb)/(T0 - Tb) = S(x) S(y) S(z) with the
slab series S of half-width 0.5.  The real solvent conductivity k_s(T) varies by
about 4 % over 283-303 K, so the series uses k_m at the mean temperature 293 K and
the comparison measures that modelling difference plus the mesh error.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

NAME = "heat_scene_series"
DESCRIPTION = ("heat-only cube scene (the run directory path) vs the product series: error vs run time, "
               "on the scipy and the fipy engine")


def run(out: Path, quick: bool = False):
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from splitgel.material import WATER_AND_PNIPAM as ph
    from splitgel.report import Report
    from splitgel.run import run_scene
    from splitgel.run.figures import read_history
    from splitgel.scene import load_scene
    from transport_series import slab_series

    root = Path(__file__).resolve().parents[1]
    rows = []
    for engine in ("scipy", "fipy"):
        for n in ([4, 8] if quick else [4, 8, 16]):
            scene = load_scene(root / "studies" / "cube_heat_only.toml",
                               [f"mesh.cells=[{n}, {n}, {n}]", "time.stop_tol=0", "time.end=0.05",
                                "time.dt_max=0.0005", "time.rtol=1e-4", "output.xdmf=false",
                                "output.figures=false", f'solver.transport_engine="{engine}"'])
            t0 = time.perf_counter()
            run_scene(scene, Path(out) / f"{engine}_n{n}", quiet=True)
            wall = time.perf_counter() - t0
            h = read_history(Path(out) / f"{engine}_n{n}" / "history.csv")
            J = 2.2007029478994053 ** 3
            phi = 1.0 / J
            alpha = float(ph.conductivity(phi, 293.0) / ph.volumetric_heat_capacity(phi) / scene["material"]["D"])
            # D.T is the point value at the centre (0, 0, 0) (run/probes.py), so the series is taken there
            s = np.array([slab_series(np.zeros(1), t / 0.25, alpha)[0] ** 3 for t in h["tbar"]])
            theta = (h["D.T"] - 283.0) / 20.0
            err = float(np.max(np.abs(theta[1:] - s[1:])))
            rows.append({"series": f"centre D, {engine} engine", "engine": engine, "cells": n, "error": err,
                         "wall_time_s": wall, "steps": len(h["tbar"]) - 1})
    finest = {r["engine"]: r for r in rows}            # the last (finest) row of each engine
    agree = abs(finest["fipy"]["error"] - finest["scipy"]["error"]) / finest["scipy"]["error"]
    return Report(NAME, rows, passed=finest["scipy"]["error"] < 0.02 and agree < 1e-6,
                  summary=(f"max |theta_FV - theta_series| at the centre D over tbar in (0, 0.05]: "
                           f"{finest['scipy']['error']:.3g} on {finest['scipy']['cells']}^3 cells (series with "
                           "k_m at 293 K; the residual includes the k_s(T) variation the series leaves out). "
                           f"The fipy engine (FiPy's own terms): {finest['fipy']['error']:.3g}, relative "
                           f"difference {agree:.1e} (pass: < 1e-6), wall {finest['fipy']['wall_time_s']:.1f} s "
                           f"against {finest['scipy']['wall_time_s']:.1f} s."))
