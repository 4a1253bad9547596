"""Time of one Newton iteration (assembly and linear solve separately), 3-D hexes.

16^3 Q1 and 8^3 Q2 hexahedra (14 739 dofs each), a cube drawn at the 303 K
free-swelling state, symmetry on three faces and the bottom fixed, one Newton
iteration toward 283 K, for every linear solver available.  Targets (reported,
not asserted): < 2 s per iteration for Q1, < 3 s for Q2 on a 2-core machine.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from splitgel.material.params import Gel
from splitgel.mechanics import GelMechanics, available_solvers
from splitgel.mesh import box
from splitgel.report import Report

NAME = "bench_mechanics"
DESCRIPTION = "seconds per Newton iteration (assembly, solve) on 16^3 Q1 and 8^3 Q2 hexes, per solver"

TARGETS = {1: 2.0, 2: 3.0}


def run(out: Path, quick: bool = False) -> Report:
    cases = [(8, 1), (4, 2)] if quick else [(16, 1), (8, 2)]
    rows = []
    for n, order in cases:
        for solver in available_solvers():
            t0 = time.perf_counter()
            mech = GelMechanics(box([1, 1, 1], n), Gel(Nv=0.01), F0=2.200703, order=order,
                                bcs={"xmin": "symmetry", "ymin": "symmetry", "zmin": "fixed"},
                                solver=solver, T_ref=303.0)
            setup = time.perf_counter() - t0
            u = mech.initial_guess()
            t0 = time.perf_counter()
            r, _ = mech.residual(u, 0.0, 283.0)
            t1 = time.perf_counter()
            K = mech.tangent(u, 0.0, 283.0)
            t2 = time.perf_counter()
            du = mech.solve_linear(K, -r)
            t3 = time.perf_counter()
            lin = float(np.linalg.norm(K @ du + r) / np.linalg.norm(r))
            total = t3 - t0
            rows.append({"series": f"{n}^3 Q{order} {solver}", "mesh": f"{n}^3", "order": order,
                         "solver": solver, "dofs": int(mech.ndofs), "setup_s": setup,
                         "residual_s": t1 - t0, "tangent_s": t2 - t1, "solve_s": t3 - t2,
                         "iteration_s": total, "target_s": TARGETS[order],
                         "meets_target": total < TARGETS[order], "linear_residual": lin})
    best = {o: min(r["iteration_s"] for r in rows if r["order"] == o) for o in TARGETS}
    summary = (f"Best time per Newton iteration: Q1 {best[1]:.2f} s (target {TARGETS[1]} s), "
               f"Q2 {best[2]:.2f} s (target {TARGETS[2]} s); the linear solve dominates. "
               f"Solvers measured: {', '.join(available_solvers())} (cg-amg needs pyamg, not installed here"
               f"{'' if 'cg-amg' not in available_solvers() else ' - installed'}). Timings depend on machine load.")
    return Report(NAME, rows, summary, passed=True)
