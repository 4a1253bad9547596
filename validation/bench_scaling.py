"""How the mechanics cost grows with the mesh: direct (SuperLU) against AMG-preconditioned GMRES.

Cubes of n^3 hexahedra (Q1, and Q2 in the full run) drawn at the 303 K free-swelling
state, symmetry on three faces and the bottom fixed (as ``bench_mechanics``); one full
Newton solve of the 3 K step 303 -> 300 K per (mesh, solver), each in its own process
so that its peak memory (``ru_maxrss``) is its own, under an address-space limit (a
direct solve that does not fit fails cleanly instead of taking the machine down).

Recorded per run: unknowns, Newton iterations, linear solves, factorisations, Krylov
iterations (total and per solve), AMG set-ups and direct fallbacks (the mechanics
object's ``counters``), assembly seconds per Newton iteration (tangent + residuals),
solve seconds per linear solve, the whole Newton solve, peak RSS, and the final
residual.  The cost slope is the least-squares slope of log(Newton solve seconds)
and of log(peak RSS) against log(unknowns) for each solver: about 1 for a solver
that scales, about 2 (time) and 4/3 (memory) for a nested-dissection direct
solver in 3-D.  ``jump`` rows: the same at the smallest mesh for 303 -> 283 K, whose
first tangents are indefinite (GMRES must converge or fall back).

Wall times depend on the machine's load (2 shared cores): compare the solvers run
side by side, and the slopes rather than the single figures.  Passed = every run
converged with the same Newton iteration count as SuperLU where both ran.
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np

NAME = "bench_scaling"
DESCRIPTION = ("cost growth with mesh size: SuperLU vs gmres-amg Newton solves (time per solve, Krylov "
               "iterations, peak memory, log-log slopes) on Q1/Q2 cubes")

#: direct solves are skipped above this many unknowns (time and memory on a shared 2-core machine)
DIRECT_MAX_DOFS = 50000
#: address-space limit of each run's process (bytes)
MEMORY_LIMIT = 10 * 1024 ** 3

QUICK = {1: (6, 10)}
FULL = {1: (8, 12, 16, 20, 24, 32), 2: (4, 6, 8, 10)}


def one(n: int, order: int, solver: str, T: float = 300.0) -> dict:
    """One Newton solve 303 K -> ``T`` (this process): the row of the report."""
    import time

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_mechanics import cube_mechanics

    t0 = time.perf_counter()
    mech = cube_mechanics(n, order, solver)
    setup = time.perf_counter() - t0
    c0 = time.process_time()
    res = mech.solve(0.0, T)
    cpu = time.process_time() - c0
    c = mech.counters
    its = max(res.iterations, 1)
    solves = max(c["linear_solves"], 1)
    return {"dofs": int(mech.ndofs), "setup_s": setup, "converged": bool(res.converged),
            "newton_iterations": int(res.iterations), "linear_solves": int(c["linear_solves"]),
            "factorizations": int(c["factorizations"]), "krylov_iterations": int(c["krylov_iterations"]),
            "krylov_per_solve": c["krylov_iterations"] / solves, "amg_setups": int(c["amg_setups"]),
            "direct_fallbacks": int(c["direct_fallbacks"]),
            "assembly_per_iteration_s": res.time_assembly / its, "solve_per_solve_s": res.time_solve / solves,
            "newton_s": res.time_assembly + res.time_solve, "newton_cpu_s": cpu,
            "final_residual": float(res.residual_norms[-1]),
            "peak_rss_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def run_isolated(script, args, limit=MEMORY_LIMIT) -> dict:
    """``script --one json(args)`` in its own process under an address-space limit of ``limit``
    bytes: the JSON row it prints last, or ``{"failed": why}``."""
    def limit_memory():
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    cmd = [sys.executable, str(Path(script).resolve()), "--one", json.dumps(list(args))]
    p = subprocess.run(cmd, capture_output=True, text=True, preexec_fn=limit_memory)
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("{")]
    if p.returncode != 0 or not lines:
        tail = (p.stderr.strip().splitlines() or ["no output"])[-1]
        return {"failed": f"exit {p.returncode}: {tail}"[:200]}
    return json.loads(lines[-1])


def _slope(rows, key):
    x = np.log([r["dofs"] for r in rows])
    y = np.log([r[key] for r in rows])
    return float(np.polyfit(x, y, 1)[0]) if len(rows) >= 2 else float("nan")


def run(out: Path, quick: bool = False):
    from splitgel.report import Report

    sizes = QUICK if quick else FULL
    solvers = ["superlu", "gmres-amg"]
    rows = []
    for order, ns in sizes.items():
        for n in ns:
            for solver in solvers:
                dofs = 3 * (order * n + 1) ** 3
                if solver == "superlu" and dofs > DIRECT_MAX_DOFS:
                    continue
                rows.append({"series": f"Q{order} {solver}", "case": "303->300 K", "order": order, "cells": n,
                             "solver": solver, "failed": "", **run_isolated(__file__, [n, order, solver, 300.0])})
    n0 = min(sizes[1])
    for solver in solvers:
        rows.append({"series": f"Q1 {solver} jump", "case": "303->283 K", "order": 1, "cells": n0,
                     "solver": solver, "failed": "", **run_isolated(__file__, [n0, 1, solver, 283.0])})
    keys = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    for r in rows:  # the same keys in every row (a failed run has no figures)
        for k in keys:
            r.setdefault(k, "")
    ok_rows = [r for r in rows if r["failed"] == "" and r["converged"] is True]
    passed = len(ok_rows) == len(rows)
    parts = []
    for order in sizes:
        for solver in solvers:
            series = [r for r in ok_rows if r["order"] == order and r["solver"] == solver and r["case"] == "303->300 K"]
            if not series:
                continue
            parts.append(
                f"Q{order} {solver}: Newton-solve time slope {_slope(series, 'newton_s'):.2f}, "
                f"peak-memory slope {_slope(series, 'peak_rss_MB'):.2f} in log(unknowns); "
                + ", ".join(f"{r['dofs']} dofs {r['newton_s']:.2f} s ({r['newton_iterations']} it, "
                            f"{r['solve_per_solve_s']:.2f} s/solve, {r['krylov_per_solve']:.0f} Krylov/solve, "
                            f"{r['peak_rss_MB']:.0f} MB)" for r in series))
    # Newton iterations must not depend on the linear solver
    by = {}
    for r in ok_rows:
        by.setdefault((r["case"], r["order"], r["cells"]), {})[r["solver"]] = r["newton_iterations"]
    same = all(len(set(v.values())) == 1 for v in by.values())
    passed = passed and same
    jump = "; ".join(f"{r['solver']}: {r['newton_iterations']} it, {r['linear_solves']} solves, "
                     f"{r['factorizations']} factorisations, {r['direct_fallbacks']} direct fallbacks, "
                     f"{r['newton_s']:.2f} s" for r in ok_rows if r["case"] == "303->283 K")
    failed = "; ".join(f"{r['series']} {r['cells']}^3: {r['failed']}" for r in rows if r["failed"])
    summary = (" | ".join(parts) + f". Jump 303->283 K at {n0}^3 Q1: {jump}. "
               + ("Newton iterations are the same for every solver. " if same else
                  "Newton iteration counts differ between solvers. ")
               + (f"Failed: {failed}. " if failed else "")
               + f"SuperLU runs only up to {DIRECT_MAX_DOFS} unknowns. Wall times on a shared machine.")
    return Report(NAME, rows, summary, passed)


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--one":
        n, order, solver, T = json.loads(sys.argv[2])
        print(json.dumps(one(int(n), int(order), solver, float(T))))
    else:
        rep = run(Path("."), quick="--quick" in sys.argv)
        print(rep.summary)
