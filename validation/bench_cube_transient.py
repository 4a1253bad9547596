"""What a transient step of the method-1 cube costs as the mesh grows (issue 10, item 4).

The shipped ``cube_method1`` scene on uniform n^3 meshes (an eighth of the cube, Q1 or
Q2 hexahedra, the defaults of ``solver.linear = "auto"`` and ``time.coupling = "auto"``) is run for its
first ``steps`` accepted steps at each size, each run in its own process (so that its
peak memory, ``ru_maxrss``, is its own) under an address-space limit.  Recorded per run:
unknowns, the solver "auto" chose and why, wall time per step and its split into
transport, mechanics assembly, mechanics solve and the rest, linear solves per step,
factorisations, Krylov iterations per linear solve, and the peak memory.

The cost slope is the least-squares slope of log(wall time per step) against
log(unknowns) over the sizes from 8^3 Q2 / 16^3 Q1 (14.7k unknowns) up, per element
order: about 1 for a solver that scales, 2 for a direct factorisation in 3-D.  The
goals of issue 10 (a slope of at most 1.2, 16^3 Q2 at most 6 s per step under 6 GB) are
stated against the measured numbers; the case passes when every run completes its steps.
The first steps are not a run's mean: how many fresh factorisations they need depends on
how each mesh meets the bath's jump (measured with PARDISO: 22 in the first 10 steps of
8^3 Q2, 2 of 12^3), so the per-step figures and their slope are rough.  Whole runs to
equilibrium (8^3 and 16^3 Q2; 3^3 in the quick version) are rows of their own, with their
whole wall time (set-up included), assembly and solve times, and the summary states them
against issue 10's goals (:data:`GOALS`: 8^3 Q2 in 60 s with at most 10 s of assembly and 6
linear solves per step; 16^3 Q2 in 15 min).  They are left out of the slope.  A whole run
that does not reach equilibrium is a failed row.

Each finished size is written to ``bench_cube_transient_rows.jsonl`` at once, and a run
started again on the same folder skips the sizes done: run the module as a script
(``python validation/bench_cube_transient.py``, in the folder to write to) to continue a
stopped run; ``splitgel validate`` starts its report folder afresh.

Wall times depend on the machine (2 cores here) and its load, and on whether pypardiso
is installed (``pip install splitgel[pardiso]``): the report says which solver ran.
"""

from __future__ import annotations

import json
import resource
import sys
import tempfile
from pathlib import Path

import numpy as np

NAME = "bench_cube_transient"
DESCRIPTION = ("cost of a transient method-1 cube step against mesh size (Q1, Q2, up to 273k unknowns): "
               "time per step by phase, linear solves, Krylov iterations, peak memory, log-log slopes")

ROOT = Path(__file__).resolve().parent.parent
#: address-space limit of each run's process (bytes)
MEMORY_LIMIT = 16 * 1024 ** 3
#: (order, cells per edge of the eighth, steps to run; 0: to equilibrium): 44^3 Q1 is the mesh
#: of 273k unknowns; the whole runs of 8^3 and 16^3 Q2 are those of the goals
FULL = [(2, 4, 10), (2, 8, 10), (2, 12, 10), (2, 16, 10), (1, 8, 10), (1, 16, 10), (1, 32, 10), (1, 44, 3),
        (2, 8, 0), (2, 16, 0)]
QUICK = [(2, 2, 4), (2, 4, 4), (1, 4, 4), (1, 8, 4), (2, 3, 0)]
#: issue 10's goals for the whole runs, (order, cells): wall time to equilibrium (s), mechanics
#: assembly in the run (s), linear solves per step; None: not a goal
GOALS = {(2, 8): (60.0, 10.0, 6.0), (2, 16): (900.0, None, None)}
#: the largest cost slope per step of the goals, and why a missed goal is missed (measured,
#: docs/accuracy.md "What it costs"; the report states these beside the numbers)
SLOPE_GOAL = 1.2
WHY_MISSED = {
    "slope": ("the coupled step's direct factorisation grows faster than the unknowns in 3-D (nested "
              "dissection: work about n^2, fill about n^(4/3)), and AMG-Krylov, which would scale, is slower "
              "than a direct solve up to these sizes and has no preconditioner for the coupled (u, mu) matrix"),
    "assembly": ("about 6 residual evaluations per step at about 5 ms each (8^3 Q2), batched numpy kernels near "
                 "memory speed: fewer evaluations, not faster kernels, would close it"),
    "solves": ("SuperLU refreshes its kept factorisation less often (contraction 0.7): a factorisation costs "
               "135-166 back-substitutions, so more solves take less time (at 0.3: 5.3 per step, 17 % slower)"),
}
#: the slope is fitted from this many unknowns on (the shipped 8^3 Q2 mesh)
SLOPE_FROM = 14000


def dofs(order: int, n: int) -> int:
    """Displacement unknowns of the n^3 eighth (before the symmetry constraints)."""
    return 3 * (order * n + 1) ** 3


def one(order: int, n: int, steps: int) -> dict:
    """Run the first ``steps`` steps in this process (0: to equilibrium): the row of the report."""
    import time

    import splitgel

    sets = {"mesh.cells": [n, n, n], "mesh.order": order, "mesh.grading": [1.0], "output.xdmf": False,
            "output.figures": False, "output.checkpoint_every": 0, "output.every": 10 ** 6, "time.end": 1e6}
    scene = splitgel.load_scene(ROOT / "studies" / "cube_method1.toml", sets)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        t0 = time.perf_counter()
        first = None
        gen = splitgel.simulate(scene, out)
        for _, state in gen:
            if first is None:
                first = time.perf_counter()  # set-up done: the initial state is out
            if steps and state.step >= steps:
                break
        gen.close()
        wall = time.perf_counter() - first
        setup = first - t0
        summary = json.loads((out / "summary.json").read_text())
    if not steps and summary.get("status") != "ok":
        raise RuntimeError(f"the run to equilibrium did not finish: {summary.get('message')}")
    t = summary["totals"]
    k = max(int(state.step), 1)
    solves = max(int(t.get("linear_solves", 0)), 1)
    phases = {p: float(t.get(p, 0.0)) / k for p in ("transport", "mechanics assembly", "mechanics solve")}
    choice = summary.get("linear_solver") or {}
    return {"order": order, "cells": n, "dofs": int(choice.get("dofs", dofs(order, n))), "steps": k,
            "solver": choice.get("solver", ""), "reason": choice.get("reason", ""),
            "coupled_steps": int(t.get("coupled_steps", 0)), "coupled_fallbacks": int(t.get("coupled_fallbacks", 0)),
            "setup_s": setup, "wall_s": setup + wall,
            "assembly_s": float(t.get("mechanics assembly", 0.0)), "solve_s": float(t.get("mechanics solve", 0.0)),
            "wall_per_step_s": wall / k, "transport_per_step_s": phases["transport"],
            "assembly_per_step_s": phases["mechanics assembly"], "solve_per_step_s": phases["mechanics solve"],
            "other_per_step_s": wall / k - sum(phases.values()),
            "linear_solves_per_step": int(t.get("linear_solves", 0)) / k,
            "factorizations": int(t.get("factorizations", 0)),
            "krylov_per_solve": int(t.get("krylov_iterations", 0)) / solves,
            "peak_rss_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def _run_isolated(order, n, steps):
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_scaling import run_isolated

    return run_isolated(__file__, [order, n, steps], MEMORY_LIMIT)


def whole_run(row) -> str:
    """One sentence on a run to equilibrium, against its goals (:data:`GOALS`) where it has them."""
    wall, assembly, solves = GOALS.get((row["order"], row["cells"]), (None, None, None))

    def vs(value, goal, unit=""):
        if goal is None:
            return f"{value:.1f}{unit}"
        return f"{value:.1f}{unit} (goal {goal:g}{unit}: {'met' if value <= goal else 'not met'})"
    why = [WHY_MISSED[k] for k, value, goal in (("assembly", row["assembly_s"], assembly),
                                                  ("solves", row["linear_solves_per_step"], solves))
           if goal is not None and value > goal and (k != "solves" or row["solver"] == "superlu")]
    return (f"Q{row['order']} {row['cells']}^3 to equilibrium with {row['solver']}: {row['steps']} steps, "
            f"wall {vs(row['wall_s'], wall, ' s')}, assembly {vs(row['assembly_s'], assembly, ' s')}, "
            f"{vs(row['linear_solves_per_step'], solves)} linear solves per step, "
            f"{row['factorizations']} factorisations, {row['peak_rss_MB']:.0f} MB."
            + "".join(f" Why: {w}." for w in why))


def slope(rows) -> float:
    """Least-squares slope of log(wall per step) against log(unknowns) (nan below two rows)."""
    if len(rows) < 2:
        return float("nan")
    x = np.log([r["dofs"] for r in rows])
    y = np.log([r["wall_per_step_s"] for r in rows])
    return float(np.polyfit(x, y, 1)[0])


def _figure(rows, path):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.4))
    ax = fig.add_subplot()
    for order, marker in ((1, "s"), (2, "o")):
        series = sorted((r for r in rows if r["order"] == order and r["planned_steps"]), key=lambda r: r["dofs"])
        whole = [r for r in rows if r["order"] == order and not r["planned_steps"]]
        if whole:
            ax.loglog([r["dofs"] for r in whole], [r["wall_per_step_s"] for r in whole], marker=marker,
                      ls="none", mfc="none", label=f"Q{order} to equilibrium")
        if not series:
            continue
        big = [r for r in series if r["dofs"] >= SLOPE_FROM]
        ax.loglog([r["dofs"] for r in series], [r["wall_per_step_s"] for r in series], marker=marker,
                  label=f"Q{order} (slope {slope(big):.2f} from {SLOPE_FROM // 1000}k)")
        for r in series:
            ax.annotate(r["solver"], (r["dofs"], r["wall_per_step_s"]), fontsize=7, xytext=(3, -8),
                        textcoords="offset points")
    ax.set_xlabel("displacement unknowns")
    ax.set_ylabel("wall time per step (s)")
    ax.set_title("method-1 cube, first steps (whole runs open)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return str(path)


def run(out: Path, quick: bool = False):
    from splitgel.report import Report

    plan = QUICK if quick else FULL
    # each finished size is written at once and kept: a run stopped part-way (the big meshes take
    # many minutes) continues where it stopped when started again on the same folder.  `splitgel
    # validate` starts its report folder afresh; `python bench_cube_transient.py` in a folder of
    # one's own continues there
    done_file = Path(out) / f"{NAME}_rows.jsonl"
    done = {}
    if done_file.exists():
        for line in done_file.read_text().splitlines():
            r = json.loads(line)
            if r.get("failed") == "":  # a failed size is tried again
                done[(r["order"], r["cells"], r.get("planned_steps"))] = r
    rows = []
    for order, n, steps in plan:
        row = done.get((order, n, steps))
        if row is None:
            row = {"order": order, "cells": n, "planned_steps": steps, "failed": "", **_run_isolated(order, n, steps)}
            Path(out).mkdir(parents=True, exist_ok=True)
            with done_file.open("a") as f:
                f.write(json.dumps(row) + "\n")
        rows.append(row)
    keys = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    for r in rows:
        for k in keys:
            r.setdefault(k, "")
    ok = [r for r in rows if r["failed"] == ""]
    parts = []
    for order in (1, 2):
        series = sorted((r for r in ok if r["order"] == order and r["planned_steps"]), key=lambda r: r["dofs"])
        if not series:
            continue
        big = [r for r in series if r["dofs"] >= SLOPE_FROM]
        k = slope(big)
        verdict = "" if not np.isfinite(k) else (f" (goal {SLOPE_GOAL:g}: met)" if k <= SLOPE_GOAL else
                                                  f" (goal {SLOPE_GOAL:g}: not met; why: {WHY_MISSED['slope']})")
        parts.append(f"Q{order}: slope {k:.2f} from {SLOPE_FROM} unknowns{verdict}; " + ", ".join(
            f"{r['cells']}^3 {r['dofs']} dofs {r['solver']} {r['wall_per_step_s']:.2f} s/step "
            f"(solve {r['solve_per_step_s']:.2f}, assembly {r['assembly_per_step_s']:.2f}, "
            f"{r['linear_solves_per_step']:.1f} solves, {r['krylov_per_solve']:.1f} Krylov/solve, "
            f"{r['peak_rss_MB']:.0f} MB)" for r in series))
    goal = [r for r in ok if r["order"] == 2 and r["cells"] == 16 and r["planned_steps"]]
    goals = ""
    if goal:
        g = goal[0]
        goals = (f" 16^3 Q2: {g['wall_per_step_s']:.2f} s per step (goal 6), {g['peak_rss_MB'] / 1024:.1f} GB "
                 f"(goal 6).")
    goals += "".join(" " + whole_run(r) for r in ok if not r["planned_steps"])
    failed = "; ".join(f"Q{r['order']} {r['cells']}^3: {r['failed']}" for r in rows if r["failed"])
    summary = ("cube_method1 at the defaults (uniform meshes), first steps (10; 3 at 44^3 Q1). " + " | ".join(parts)
               + "." + goals
               + (f" Failed: {failed}." if failed else ""))
    figure = _figure(ok, Path(out) / "cost_per_step.png") if ok else None
    return Report(NAME, rows, summary, passed=not failed, extra_figures=[figure] if figure else [])


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--one":
        order, n, steps = json.loads(sys.argv[2])
        print(json.dumps(one(int(order), int(n), int(steps))))
    else:
        rep = run(Path("."), quick="--quick" in sys.argv)
        print(rep.summary)
