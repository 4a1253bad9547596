"""Cost of the coupled method-1 cube (fixed-stress operator split) to equilibrium.

``studies/cube_method1.toml`` with Q1 mechanics (``mesh.order = 1``) on n^3 hexes per
eighth cube, run in-process to ``time.stop_tol`` (equilibrium) with no field output.
Recorded per size: wall and CPU time, steps, fixed-stress and Newton iterations (and per
step), the driver's timings by phase (``totals`` of summary.json: transport, mechanics
assembly, mechanics solve), peak RSS of this process (``resource.getrusage``; a maximum
over the whole process, so over all sizes run so far), the solvent ledger's mass_error
and the final stretch of point D (cube centre) against the analytic free-swelling stretch
at 283 K, 3.067311 (docs/model.md section 5).  ``error`` = |D - 3.067311| / 3.067311.

The machine is shared: CPU time (``time.process_time``) is the steadier measure.
"""

from __future__ import annotations

import resource
import tempfile
import time
from pathlib import Path

NAME = "bench_coupling"
DESCRIPTION = ("cube method 1 (Q1, n^3 hexes per eighth) to equilibrium: wall/CPU time, steps, fixed-stress "
               "and Newton iterations, time by phase, peak RSS, mass error, D stretch vs 3.067311")

ROOT = Path(__file__).resolve().parent.parent
SCENE = ROOT / "studies" / "cube_method1.toml"
D_EXACT = 3.067311


def run_one(n: int, overrides=()) -> dict:
    from splitgel.run import run_scene
    from splitgel.scene import load_scene

    sets = ["mesh.order=1", f"mesh.cells=[{n},{n},{n}]", "mesh.grading=[1.0]", "output.xdmf=false",
            "output.figures=false", *overrides]
    scene = load_scene(SCENE, sets)
    with tempfile.TemporaryDirectory() as tmp:
        t0, c0 = time.perf_counter(), time.process_time()
        s = run_scene(scene, Path(tmp) / "run", quiet=True)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    tot = s.get("totals", {})
    steps = max(int(s.get("steps", 0) or 0), 1)
    D = float(s["probes"]["D"]["stretch"])
    return {"series": "cube method 1 Q1", "cells": n, "status": s.get("status"),
            "tbar_end": float(s["final"]["tbar"]), "wall_time_s": wall, "cpu_time_s": cpu, "steps": steps,
            "fs_iterations": tot.get("fs_iterations"), "fs_per_step": tot.get("fs_iterations", 0) / steps,
            "newton_iterations": tot.get("newton_iterations"),
            "newton_per_fs": tot.get("newton_iterations", 0) / max(tot.get("fs_iterations", 0), 1),
            "cutbacks": tot.get("cutbacks"),
            "transport_s": tot.get("transport"), "mech_assembly_s": tot.get("mechanics assembly"),
            "mech_solve_s": tot.get("mechanics solve"),
            "peak_rss_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "mass_error": s.get("mass_error"), "D_stretch": D, "error": abs(D - D_EXACT) / D_EXACT}


def run(out: Path, quick: bool = False):
    from splitgel.report import Report

    sizes = (4,) if quick else (4, 8, 16)
    rows = [run_one(n) for n in sizes]
    ok = all(r["status"] == "ok" and r["mass_error"] < 1e-6 and r["error"] < 1e-3 for r in rows)
    summary = ("Cube method 1, Q1, to equilibrium (time.stop_tol): "
               + "; ".join(f"{r['cells']}^3: {r['wall_time_s']:.1f} s wall ({r['cpu_time_s']:.1f} s CPU), "
                           f"{r['steps']} steps, {r['fs_per_step']:.1f} fixed-stress iterations/step, "
                           f"{r['newton_per_fs']:.2f} Newton/fs, transport {r['transport_s']:.1f} s, "
                           f"mechanics {r['mech_assembly_s'] + r['mech_solve_s']:.1f} s, "
                           f"peak RSS {r['peak_rss_MB']:.0f} MB, mass error {r['mass_error']:.1e}, "
                           f"D {r['D_stretch']:.6f} (rel. err {r['error']:.1e})" for r in rows)
               + ". Passed = every run reached equilibrium with mass error < 1e-6 and D within 1e-3 of 3.067311.")
    return Report(NAME, rows, summary, ok)


if __name__ == "__main__":
    import sys

    rep = run(Path("."), quick="--quick" in sys.argv)
    print(rep.summary)
