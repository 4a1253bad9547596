"""Robustness of the coupled runner on hard inputs (issue 6, items 1-2).

Every case is an ordinary scene (a study scene plus ``--set`` overrides) run through
:func:`splitgel.run.run_scene`, exactly as ``splitgel run`` would.  A case passes when it
ends the way its row says it should:

* ``equilibrium``: the run stops at equilibrium and every probe's stretch J^(1/3) is within
  ``tol`` of the analytic homogeneous state (docs/model.md section 5, computed with
  :func:`splitgel.equilibrium.free_swelling` at the bath T and mu);
* ``end``: the run reaches ``time.end`` (short windows), with mu/T inside the bounds set by
  the initial and bath values (maximum principle);
* ``stop``: a clean diagnosed stop: status "failed" and a message that says where (a time
  or a load value, and a cell or quantity) and why;
* ``either``: equilibrium (checked as above) or a clean diagnosed stop;
* ``near``: (bath T on a turning point) equilibrium or ``time.end`` with every probe within ``tol``
  (the relaxation onto a fold is algebraic, so the stop_tol test may never fire), or a diagnosed stop.

``end`` also checks the maximum principle on every cell of every fields.xdmf frame.

Independently of the outcome, nothing non-finite may reach the run directory:
history.csv, summary.json (where NaN would be written as null) and every frame of
fields.xdmf are read back and checked.
"""

from __future__ import annotations

import csv
import json
import math
import re
import time
from pathlib import Path

import numpy as np

from splitgel.report import Report

NAME = "stability"
DESCRIPTION = "hard inputs (dry start, phase transition, extreme steps and Nv, distorted meshes, turning points)"

ROOT = Path(__file__).resolve().parents[1]
STUDIES = ROOT / "studies"

#: small uniform meshes for every case (the point is robustness, not resolution; the cube
#: scenes' own mesh is graded since 12^3 became their default, the cases keep the uniform
#: cells they were measured on)
CUBE2 = ["mesh.cells=[2, 2, 2]", "mesh.grading=[1.0]", "mesh.order=1", "output.every=1", "output.figures=false",
         "output.checkpoint_every=0"]
CUBE2_Q2 = ["mesh.cells=[2, 2, 2]", "mesh.grading=[1.0]", "mesh.order=2", "output.every=1", "output.figures=false",
            "output.checkpoint_every=0"]
M1 = "cube_method1.toml"
M2 = "cube_method2.toml"
STATIC = "free_swelling.toml"

# Case table: name, scene, overrides, expected outcome, tolerance on the probe stretch,
# in the quick subset, what it probes.
CASES = [
    dict(name="dry start 297 K (B07)", scene=M1,
         sets=CUBE2 + ["material.gel='B07'", "initial.T=297.0", "initial.stretch=1.0001", "bath.T=297.0",
                       "time.end=0.5", "time.dt_max=1.0"],
         expect="end", tol=None, quick=False, timeout=240,
         note="J0 = 1.0003: mobility D(J-1)/J and capacity dJ/dmu nearly vanish; mu jump ~8 kT"),
    dict(name="heating 297->310 K, method 1", scene=M1,
         sets=CUBE2 + ["initial.T=297.0", "bath.T=310.0", "time.end=100.0", "time.max_steps=1500"],
         expect="either", tol=1e-3, quick=False,
         note="collapse across the transition; a dense skin forms at the bath faces"),
    dict(name="cooling 310->297 K, method 1", scene=M1,
         sets=CUBE2 + ["initial.T=310.0", "bath.T=297.0", "time.end=800.0"],
         expect="either", tol=1e-3, quick=False,
         note="re-swelling from the collapsed state"),
    dict(name="heating 297->310 K, method 2", scene=M2,
         sets=CUBE2 + ["initial.T=297.0", "bath.T=310.0"],
         expect="either", tol=1e-3, quick=True,
         note="local T crosses both turning points; the drained mechanics loses convexity"),
    dict(name="cooling 310->297 K, method 2", scene=M2,
         sets=CUBE2 + ["initial.T=310.0", "bath.T=297.0"],
         expect="either", tol=1e-3, quick=False,
         note="swelling from the collapsed state, T crosses the collapsed branch's fold"),
    dict(name="dt = 10 (>> diffusion time)", scene=M1,
         sets=CUBE2 + ["time.dt0=10.0", "time.dt_max=10.0", "time.end=200.0"],
         expect="equilibrium", tol=1e-4, quick=True,
         note="backward Euler + fixed-stress must be stable for huge steps"),
    # the linear transfer: with the quadratic one the cell means leave the initial range in these
    # ten steps by the smooth limiter's floor (-0.0160538 against -0.0160537, 6e-6 of the jump;
    # the check's slack is 1e-8), which no bound forbids (the Mandel-Cryer dip), so the
    # case keeps its strict check on the transfer it was made for
    dict(name="dt = 1e-9 (tiny), method 1", scene=M1,
         sets=CUBE2 + ["time.dt0=1e-9", "time.dt_max=1e-9", "time.end=1e-8", "time.stop_tol=0",
                       'solver.field_transfer="linear"'],
         expect="end", tol=None, quick=True,
         note="ten steps of 1e-9: no oscillation / mu within [mu0, mu_bath] (Q1, cell-constant mu)"),
    dict(name="dt = 1e-9 (tiny), method 1, Q2", scene=M1,  # quadratic: -0.0160538 (as above)
         sets=CUBE2_Q2 + ["time.dt0=1e-9", "time.dt_max=1e-9", "time.end=1e-8", "time.stop_tol=0",
                          'solver.field_transfer="linear"'],
         expect="end", tol=None, quick=False,
         note="as above with the inf-sup stable Q2 / cell-constant mu pair"),
    dict(name="Nv = 0.001", scene=M1,
         sets=CUBE2 + ["material.Nv=0.001", "time.end=3000.0", "time.dt_max=10.0"],
         expect="equilibrium", tol=1e-3, quick=False,
         note="very soft network: huge swelling 3.496 -> 4.828"),
    dict(name="Nv = 0.1", scene=M1,
         sets=CUBE2 + ["material.Nv=0.1", "time.end=200.0"],
         expect="equilibrium", tol=1e-4, quick=False,
         note="stiff network: 303 K already near collapse (1.1836 -> 1.9541)"),
    dict(name="bath mu jump -0.16 at 303 K", scene=M1,
         sets=CUBE2 + ["bath.T=303.0", "bath.mu=-0.16", "time.end=200.0", "time.max_steps=1500"],
         expect="either", tol=1e-3, quick=False,
         note="osmotic bath (polymer solution) ten times the cube's jump, opposite sign: deswelling"),
    dict(name="bath mu jump +0.16 at 283 K", scene=M1,
         sets=CUBE2 + ["initial.T=283.0", "initial.mu=-0.16", "bath.T=283.0", "bath.mu=0.0",
                       "time.end=400.0"],
         expect="either", tol=1e-3, quick=False,
         note="gel equilibrated in an osmotic bath (mu = -0.16, collapsed) moved into pure water"),
    dict(name="distorted mesh 0.3 (3^3), method 1", scene=M1,
         sets=["mesh.cells=[3, 3, 3]", "mesh.grading=[1.0]", "mesh.order=1", "mesh.distort=0.3", "output.every=1",
               "output.figures=false", "output.checkpoint_every=0", "time.end=200.0"],
         expect="equilibrium", tol=1e-3, quick=False,
         note="non-orthogonal cells: TPFA is inconsistent, but the end state is homogeneous"),
    dict(name="distorted mesh 0.3 (3^3), method 2", scene=M2,
         sets=["mesh.cells=[3, 3, 3]", "mesh.grading=[1.0]", "mesh.order=1", "mesh.distort=0.3", "output.every=1",
               "output.figures=false", "output.checkpoint_every=0"],
         expect="equilibrium", tol=1e-4, quick=True,
         note="as above, heat-driven"),
    dict(name="distorted mesh 0.3 (3^3), heat only", scene="cube_heat_only.toml",
         sets=["mesh.cells=[3, 3, 3]", "mesh.distort=0.3", "output.every=1", "output.figures=false",
               "output.checkpoint_every=0", "time.end=5e-4"],
         expect="end", tol=None, quick=False, timeout=90,
         note="the heat transport alone on the distorted mesh: T must stay in [283, 303] K"),
    dict(name="coarse mesh 1^3, method 1", scene=M1,
         sets=["mesh.cells=[1, 1, 1]", "mesh.grading=[1.0]", "mesh.order=1", "output.every=1", "output.figures=false",
               "output.checkpoint_every=0", "time.end=200.0"],
         expect="equilibrium", tol=1e-4, quick=True,
         note="one cell, one transport unknown"),
    dict(name="static: load.T ends on the swollen fold 305.8050635 K", scene=STATIC,
         sets=["output.figures=false", "load.T=[290.0, 300.0, 305.0, 305.8050635]"],
         expect="either", tol=1e-3, quick=True, fold_T=305.8050635,
         note="dmu/dJ = 0 at the end point: Newton's tangent is singular there"),
    dict(name="transient: bath.T on the collapsed fold 304.7376824 K", scene=M2,
         sets=CUBE2 + ["initial.T=310.0", "bath.T=304.7376824"],
         expect="near", tol=2e-3, quick=False,
         note="cooling from 310 K onto the collapsed branch's turning point (J = 1.758); 'near': at a fold the "
              "approach is algebraic, not exponential, so time.end within tol also counts"),
    dict(name="transient: bath.T on the collapsed fold, method 1", scene=M1,
         sets=CUBE2 + ["initial.T=310.0", "bath.T=304.7376824", "time.end=200.0"],
         expect="near", tol=2e-3, quick=False,
         note="the capacity dJ/dmu is infinite at the fold; 'near' as above"),
]


# --------------------------------------------------------------------------- checks

def analytic_stretch(scene: dict, T: float | None = None):
    """Free-swelling stretches at the bath T and mu (stable states only)."""
    from splitgel.equilibrium import free_swelling
    from splitgel.scene import gel_of

    gel = gel_of(scene)
    T = scene["bath"]["T"] if T is None else T
    mu = scene["bath"]["mu"] if scene["scene"]["physics"] != ["mechanics"] else scene["initial"]["mu"]
    states = [s for s in free_swelling(gel, mu).states_at(T) if s.stable]
    return [s.stretch for s in states]


#: probe quantities of the element map at a point, left empty by design where the point's J <= 1
#: (a vertex of an element folding at an instability, where they are not defined; a warning says so)
UNDEFINED_AT_A_FOLD = (".stretch", ".mises")


def nonfinite_in_outputs(out: Path) -> list[str]:
    """Where a NaN/inf (or a null standing for one) reached the run directory."""
    bad = []
    hist = out / "history.csv"
    if hist.exists():
        with open(hist) as fh:
            for i, row in enumerate(csv.DictReader(fh)):
                for k, v in row.items():
                    if v == "" and k.endswith(UNDEFINED_AT_A_FOLD):
                        continue
                    try:
                        x = float(v)
                    except (TypeError, ValueError):
                        bad.append(f"history.csv row {i} {k}={v!r}")
                        continue
                    if not math.isfinite(x):
                        bad.append(f"history.csv row {i} {k}={v}")
    else:
        bad.append("history.csv missing")
    summ = out / "summary.json"
    if summ.exists():
        s = json.loads(summ.read_text())

        def walk(obj, path):
            if isinstance(obj, dict):
                for k, v in obj.items():
                    walk(v, f"{path}.{k}")
            elif isinstance(obj, list):
                for i, v in enumerate(obj):
                    walk(v, f"{path}[{i}]")
            elif obj is None and path.startswith("probes.") and path.endswith(UNDEFINED_AT_A_FOLD):
                return
            elif obj is None or (isinstance(obj, float) and not math.isfinite(obj)):
                bad.append(f"summary.json {path}={obj}")

        for key in ("final", "probes", "totals", "mass_error", "steps", "wall_time_s"):
            if key in s:
                walk(s[key], key)
    else:
        bad.append("summary.json missing")
    xdmf = out / "fields.xdmf"
    if xdmf.exists():
        import meshio

        with meshio.xdmf.TimeSeriesReader(str(xdmf)) as reader:
            points, _ = reader.read_points_cells()
            if not np.all(np.isfinite(points)):
                bad.append("fields.xdmf points")
            for k in range(reader.num_steps):
                t, pd, cd = reader.read_data(k)
                for name, arr in list(pd.items()) + [(n, a) for n, v in cd.items() for a in v]:
                    if not np.all(np.isfinite(np.asarray(arr, dtype=float))):
                        bad.append(f"fields.xdmf frame {k} (t={t}) {name}")
    return bad


def field_ranges(out: Path) -> dict:
    """Smallest and largest cell value of mu and T over every fields.xdmf frame."""
    xdmf = out / "fields.xdmf"
    ranges = {}
    if not xdmf.exists():
        return ranges
    import meshio

    with meshio.xdmf.TimeSeriesReader(str(xdmf)) as reader:
        reader.read_points_cells()
        for k in range(reader.num_steps):
            _, _, cd = reader.read_data(k)
            for name in ("mu", "T"):
                if name in cd:
                    v = np.concatenate([np.ravel(a) for a in cd[name]])
                    lo, hi = ranges.get(name, (np.inf, -np.inf))
                    ranges[name] = (min(lo, float(v.min())), max(hi, float(v.max())))
    return ranges


def read_history(out: Path) -> dict:
    with open(out / "history.csv") as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) for r in rows]) for k in (rows[0] if rows else {})}


_WHERE = re.compile(r"\b(tbar|T|mu|t)\s*=\s*[-+0-9.eE]+")
_CELL = re.compile(r"element=|cell=|quantity=|limit point")


def diagnosed(message: str) -> bool:
    """The stop message says where (a time or load value, and a cell, quantity or limit point) and why."""
    return bool(_WHERE.search(message)) and bool(_CELL.search(message)) and "\n" not in message


def run_case(case: dict, out: Path, timeout: float = 600.0) -> dict:
    """``splitgel run`` in a subprocess (a hung case cannot stall the report): SIGINT at ``timeout``."""
    import signal
    import subprocess
    import sys

    from splitgel.scene import load_scene

    scene = load_scene(STUDIES / case["scene"], case["sets"])
    # SIGINT at the default disposition in the child (a parent started in the background by a
    # shell ignores it, and the child would inherit that and never write its summary), set by
    # the child's first statement: a preexec_fn would run Python in the forked child of this
    # threaded parent (the cases run from a thread pool), which Python does not support (it
    # printed "Exception ignored in: _after_fork ... SystemError" for every case)
    child = ("import runpy, signal; signal.signal(signal.SIGINT, signal.SIG_DFL); "
             "runpy.run_module('splitgel', run_name='__main__', alter_sys=True)")
    args = [sys.executable, "-c", child, "run", str(STUDIES / case["scene"]), "--out", str(out), "--quiet"]
    for s in case["sets"]:
        args += ["--set", s]
    t0 = time.perf_counter()
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    timed_out = False
    try:
        stdout, stderr = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        timed_out = True
        proc.send_signal(signal.SIGINT)
        try:
            stdout, stderr = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            stdout, stderr = proc.communicate()
    wall = time.perf_counter() - t0
    row = {"case": case["name"]}
    summ = out / "summary.json"
    if not summ.exists() or "Traceback" in stderr:
        last = [ln for ln in stderr.strip().splitlines() if ln.strip()][-1:] or ["(no stderr)"]
        row.update(expected=case["expect"], outcome=f"CRASH exit {proc.returncode}: {last[0]}", passed=False,
                   wall_time_s=round(wall, 2))
        return row
    summary = json.loads(summ.read_text())
    if timed_out:
        summary["message"] = f"no end within {timeout:g} s wall time (interrupted): {summary.get('message', '')}"
    tot = summary.get("totals", {}) or {}
    static = scene["scene"]["physics"] == ["mechanics"]
    status, msg = summary.get("status"), summary.get("message", "")
    reached_eq = status == "ok" and ("equilibrium" in msg or (static and msg == "done"))
    if reached_eq:
        outcome = "reached equilibrium" + ("" if static else f" ({msg})")
    elif status == "ok":
        outcome = msg
    elif timed_out:
        outcome = summary["message"]
    else:
        outcome = f"stopped: {msg}"
    # final probe stretch against the analytic state
    probes = summary.get("probes", {}) or {}
    stretches = [p.get("stretch") for p in probes.values() if isinstance(p, dict)]
    stretches = [s for s in stretches if isinstance(s, (int, float))]
    # static runs: compare at the last converged load point (the stop is at a limit point)
    T_cmp = summary.get("final", {}).get("T") if static else None
    ana = analytic_stretch(scene, T_cmp)
    err = None
    if stretches and ana:
        # several stable states (inside the transition window): the nearest is the branch followed
        ref = min(ana, key=lambda a: abs(a - np.mean(stretches)))
        err = max(abs(s - ref) for s in stretches)
    bad = nonfinite_in_outputs(out)
    expect = case["expect"]
    ok_eq = reached_eq and err is not None and err <= case["tol"]
    ok_stop = status == "failed" and diagnosed(msg)
    if ok_stop and case.get("fold_T") is not None:
        # the stop must be at the analytic fold: the last value tried within 0.01 K of it
        m = re.search(r"from T=([-+0-9.eE]+)", msg)
        at = (summary.get("stopped_at") or {}).get("T", float(m.group(1)) if m else None)
        ok_stop = at is not None and abs(at - case["fold_T"]) < 1e-2
    mass = summary.get("mass_error")
    if isinstance(mass, (int, float)) and mass > 1e-5 and status == "ok":
        bad.append(f"mass error {mass:.3g}")
    ok_end = False
    bounds_note = ""
    if expect == "end" and status == "ok" and "time.end" in msg:
        # maximum principle: every cell's mu and T between its initial and bath values (all frames)
        ranges = field_ranges(out)
        ok_end = True
        if "diffusion" in scene["scene"]["physics"] and "mu" in ranges:
            from splitgel.run.setup import bath_jump_mu, free_axis, initial_stretches
            from splitgel.scene import gel_of

            mu0 = bath_jump_mu(initial_stretches(scene, gel_of(scene)), scene["bath"]["T"], gel_of(scene),
                               free_axis(scene))
            lo, hi = min(mu0, scene["bath"]["mu"]), max(mu0, scene["bath"]["mu"])
            vlo, vhi = ranges["mu"]
            # the coupled residual tolerance (time.tol = 1e-8 on J') is the noise floor: each step
            # stores the last one's unbooked J' change (the ledger's carry), which moves mu by
            # ~ tol / capacity (measured 3.8e-11 kT = 2.4e-9 of the jump over ten 1e-9 steps)
            slack = 1e-8 * (hi - lo)
            ok_end &= vlo >= lo - slack and vhi <= hi + slack
            bounds_note = f"cell mu in [{vlo:.6g}, {vhi:.6g}] vs bounds [{lo:.6g}, {hi:.6g}]"
        if "heat" in scene["scene"]["physics"] and "T" in ranges:
            lo, hi = sorted((scene["initial"]["T"], scene["bath"]["T"]))
            vlo, vhi = ranges["T"]
            ok_end &= vlo >= lo - 1e-6 and vhi <= hi + 1e-6
            bounds_note += f"cell T in [{vlo:.6g}, {vhi:.6g}] K vs bounds [{lo:g}, {hi:g}]"
    ok_near = status == "ok" and err is not None and err <= (case["tol"] or 0)
    passed = {"equilibrium": ok_eq, "stop": ok_stop, "either": ok_eq or ok_stop, "end": ok_end,
              "near": ok_near or ok_stop}[expect]
    passed = passed and not bad and not timed_out
    expected_code = 0 if status == "ok" else 1
    if not timed_out and proc.returncode != expected_code:
        passed = False
        bad.append(f"exit code {proc.returncode} for status {status}")
    row.update(
        expected=expect,
        outcome=outcome,
        passed=passed,
        steps=summary.get("steps"),
        cutbacks=tot.get("cutbacks", ""),
        dt_min_used=tot.get("dt_min_used", ""),
        dt_max_used=tot.get("dt_max_used", ""),
        newton_iterations=(tot.get("newton_iterations") if tot else
                           sum(summary.get("newton_iterations", []) or [])),
        fs_iterations=tot.get("fs_iterations", ""),
        mass_error=summary.get("mass_error", ""),
        final_stretch=(f"{min(stretches):.6g}..{max(stretches):.6g}" if stretches else ""),
        analytic_stretch=", ".join(f"{a:.6g}" for a in ana) if ana else "none",
        stretch_error=err if err is not None else "",
        tol=case["tol"] if case["tol"] is not None else "",
        nonfinite="; ".join(bad[:3]) if bad else "none",
        note=case["note"] + (f"; {bounds_note}" if bounds_note else ""),
        wall_time_s=round(wall, 2),
    )
    return row


def run(out: Path, quick: bool = False) -> Report:
    out = Path(out)
    cases = [c for c in CASES if c["quick"]] if quick else CASES
    # each case is its own process: run two at a time (wall times are then under that load)
    import os
    from concurrent.futures import ThreadPoolExecutor

    workers = max(1, min(2, os.cpu_count() or 1))
    with ThreadPoolExecutor(workers) as pool:
        futures = [pool.submit(run_case, case, out / f"case{i:02d}", case.get("timeout", 60 if quick else 180))
                   for i, case in enumerate(cases)]
        rows = [f.result() for f in futures]
    failed = [r["case"] for r in rows if not r["passed"]]
    stops = [r["case"] for r in rows if str(r["outcome"]).startswith("stopped")]
    summary = (
        f"{len(rows)} hard-input cases on 1^3-3^3 cubes (Q1 unless named) and the static free-swelling block. "
        "Outcome 'reached equilibrium' is checked against the analytic free-swelling stretch at the bath T, mu "
        "(every probe within tol); 'stopped' must be a status 'failed' with a one-line message giving the time or "
        "load value and the cell or quantity; tiny-step windows must keep probe mu inside [mu0, mu_bath]. "
        "history.csv, summary.json and every fields.xdmf frame were read back for non-finite values. "
        f"Cases ran as `splitgel run` subprocesses, {workers} at a time (wall times are under that load), "
        "interrupted (SIGINT) at a per-case wall-time budget. "
        f"Diagnosed stops: {', '.join(stops) if stops else 'none'}. "
        f"Failed: {', '.join(failed) if failed else 'none'}."
    )
    return Report(NAME, rows, summary, passed=not failed)
