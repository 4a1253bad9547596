"""Time of one Newton iteration (assembly and linear solve separately), 3-D hexes.

16^3 Q1 and 8^3 Q2 hexahedra (14 739 dofs each), a cube drawn at the 303 K
free-swelling state, symmetry on three faces and the bottom fixed, one Newton
iteration toward 283 K (whose tangent is indefinite: the gel at the 303 K state
is compressed at 283 K), for every linear solver available; then a full Newton
solve of a 3 K step (303 -> 300 K) with its iteration count and residual
history (the same for every solver when each linear solve is exact enough for
Newton's quadratic convergence) and its mean time per linear solve (pardiso
reuses its ordering from the second solve on a pattern, so the first
iteration above is its slowest).  Targets
(reported, not asserted): < 2 s per iteration for Q1, < 3 s for Q2 on a 2-core
machine (wall time; the CPU time of the solve is reported too, a load-independent
figure for the single-threaded solvers).  Solvers: ``superlu`` (scipy), ``pardiso`` (optional pypardiso/MKL),
``gmres-amg`` and ``cg-amg`` (pyamg; growth with the mesh size: ``bench_scaling``);
``superlu-colamd`` only in the quick run (it is known to be 2-4x slower).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from splitgel.material.params import Gel
from splitgel.mechanics import GelMechanics, available_solvers
from splitgel.mechanics.solvers import get_solver
from splitgel.mesh import box
from splitgel.report import Report

NAME = "bench_mechanics"
DESCRIPTION = "seconds per Newton iteration (assembly, solve) on 16^3 Q1 and 8^3 Q2 hexes, per solver"

TARGETS = {1: 2.0, 2: 3.0}


def cube_mechanics(n: int, order: int, solver: str) -> GelMechanics:
    """The benchmark body: a unit cube of n^3 hexes, free-swollen at 303 K, two rollers and a fixed face."""
    return GelMechanics(box([1, 1, 1], n), Gel(Nv=0.01), F0=2.200703, order=order,
                        bcs={"xmin": "symmetry", "ymin": "symmetry", "zmin": "fixed"},
                        solver=solver, T_ref=303.0)


def _newton_row(mech, T):
    res = mech.solve(0.0, T)
    r = res.residual_norms
    return {"newton_converged": bool(res.converged), "newton_iterations": int(res.iterations),
            "newton_s": res.time_assembly + res.time_solve, "newton_solve_s": res.time_solve,
            "newton_solve_per_it_s": res.time_solve / max(res.iterations, 1),
            "newton_residuals": " ".join(f"{v:.1e}" for v in r)}


def run(out: Path, quick: bool = False) -> Report:
    cases = [(8, 1), (4, 2)] if quick else [(16, 1), (8, 2)]
    solvers = [s for s in available_solvers() if quick or s != "superlu-colamd"]
    rows = []
    for s in solvers:  # one-off per-process set-up (pardiso: ~0.4 s to find MKL) outside the timings
        get_solver(s)(sp.identity(3, format="csr"), np.ones(3))
    for n, order in cases:
        for solver in solvers:
            t0 = time.perf_counter()
            mech = cube_mechanics(n, order, solver)
            setup = time.perf_counter() - t0
            u = mech.initial_guess()
            t0 = time.perf_counter()
            r, _ = mech.residual(u, 0.0, 283.0)
            t1 = time.perf_counter()
            K = mech.tangent(u, 0.0, 283.0)
            t2, c2 = time.perf_counter(), time.process_time()
            du = mech.solve_linear(K, -r)
            t3, c3 = time.perf_counter(), time.process_time()
            lin = float(np.linalg.norm(K @ du + r) / np.linalg.norm(r))
            total = t3 - t0
            rows.append({"series": f"{n}^3 Q{order} {solver}", "mesh": f"{n}^3", "order": order,
                         "solver": solver, "dofs": int(mech.ndofs), "setup_s": setup,
                         "residual_s": t1 - t0, "tangent_s": t2 - t1, "solve_s": t3 - t2, "solve_cpu_s": c3 - c2,
                         "iteration_s": total, "target_s": TARGETS[order],
                         "meets_target": total < TARGETS[order], "linear_residual": lin,
                         **_newton_row(mech, 300.0)})
    best = {o: min((r["iteration_s"], r["solver"]) for r in rows if r["order"] == o) for o in TARGETS}
    per = "; ".join(f"{r['mesh']} Q{r['order']} {r['solver']}: {r['iteration_s']:.2f} s "
                    f"(solve {r['solve_s']:.2f} s wall, {r['solve_cpu_s']:.2f} s CPU), "
                    f"Newton 303->300 K {r['newton_iterations']} it "
                    f"{r['newton_s']:.1f} s ({r['newton_solve_per_it_s']:.2f} s per solve)" for r in rows)
    missing = [s for s in ("pardiso", "gmres-amg") if s not in available_solvers()]
    summary = (f"Best time per Newton iteration: Q1 {best[1][0]:.2f} s with {best[1][1]} (target {TARGETS[1]} s), "
               f"Q2 {best[2][0]:.2f} s with {best[2][1]} (target {TARGETS[2]} s); the linear solve dominates. "
               f"{per}. " + (f"Not installed here: {', '.join(missing)}. " if missing else "")
               + "Wall times depend on machine load; CPU time sums the threads (pardiso uses all cores).")
    return Report(NAME, rows, summary, passed=True)
