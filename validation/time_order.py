"""Work-precision of the time integrators: implicit Euler against variable-step BDF2.

Both schemes run with their local error control (``time.rtol`` swept, ``time.scheme``
``"euler"`` or ``"bdf2"``) on

* the constrained layer, methods 1 and 2 (``studies/layer_method1/2.toml``), against
  the independent 1-D reference (:mod:`layer_reference`, 400 cells): the times t50,
  t90, t99 of the thickness;
* the heat-only cube (``studies/cube_heat_only.toml``) with a constant conductivity
  (k_m at 293 K, so that the product series is exact for the PDE): T at the centre D
  against the series, at every accepted step;
* the method-1 cube (``studies/cube_method1.toml``, 4^3 Q1; quick: 2^3) against its
  own run at the tightest tolerance: t50, t90, t99 of the volume and of the stretch
  at probes B, C and D;
* the dry disk (``studies/dry_disk_B03.toml``, 10 x 4 cells; quick: 5 x 2), from the dry
  state to the analytic free swelling, against its own run at the tightest tolerance:
  t50, t90, t99 of the volume.  mu jumps by about 6 kT where the capacity is 3e-4, and
  the last percent of the swelling comes while mu is within 1e-5 of its jump: the
  error control's hardest start.

Each row's ``error`` is the total error against the reference (mesh and time); its
``time_error`` is against the same mesh at the tightest BDF2 tolerance, so the mesh's
floor (the tightest run's ``error``) is shown apart from the time error.  The observed
order is the slope of log(time error) against log(accepted steps), fitted over the
runs whose time error is above 10 x the floor of the tightest one: first order for
implicit Euler, second for BDF2.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

NAME = "time_order"
DESCRIPTION = ("work-precision of implicit Euler vs BDF2 (error against wall time and steps, observed orders): "
               "layer methods 1/2 vs the 1-D reference, heat-only cube vs the series, method-1 cube vs its "
               "converged run")

ROOT = Path(__file__).resolve().parent.parent
HERE = Path(__file__).resolve().parent
FRACTIONS = (0.5, 0.9, 0.99)
LAM_283, LAM_303 = 3.067311, 2.2007029478994053


def _scene(name, sets):
    from splitgel.scene import load_scene

    return load_scene(ROOT / "studies" / f"{name}.toml",
                      list(sets) + ["output.xdmf=false", "output.figures=false", "output.checkpoint_every=0"])


def _run(name, sets, out):
    from splitgel.run import run_scene
    from splitgel.run.figures import read_history

    t0 = time.perf_counter()
    summary = run_scene(_scene(name, sets), out, quiet=True, overwrite=True)
    return read_history(Path(out) / "history.csv"), summary, time.perf_counter() - t0


def fraction_times(t, y, y_final):
    """Times at which ``y`` has made 50/90/99 % of its change from ``y[0]`` to ``y_final``."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    s = (y - y[0]) / (y_final - y[0])
    out = []
    for f in FRACTIONS:
        k = int(np.argmax(s >= f))
        if s[k] < f or k == 0:
            out.append(float("nan"))
            continue
        w = (f - s[k - 1]) / (s[k] - s[k - 1])
        out.append(float(t[k - 1] + w * (t[k] - t[k - 1])))
    return np.array(out)


def _rel(a, b):
    return float(np.nanmax(np.abs(np.asarray(a) / np.asarray(b) - 1.0)))


def _layer_rows(method, rtols, workdir):
    sys.path.insert(0, str(HERE))
    from layer_vs_reference import reference

    ref, h_final = reference(method)
    t_ref = fraction_times(ref.t, ref.thickness, h_final)
    rows, runs = [], {}
    for scheme, tols in (("euler", rtols[:-1]), ("bdf2", rtols)):
        for rtol in tols:
            h, s, wall = _run(f"layer_{method}", [f'time.scheme="{scheme}"', f"time.rtol={rtol}",
                                                  "time.max_change=1.0"], workdir / f"layer_{method}_{scheme}_{rtol}")
            tx = fraction_times(h["tbar"], h["volume_ratio"], h_final)
            runs[(scheme, rtol)] = tx
            rows.append({"series": f"layer {method} {scheme}", "case": f"layer {method}", "scheme": scheme,
                         "rtol": rtol, "steps": s["steps"], "wall_time_s": wall, "error": _rel(tx, t_ref),
                         "mass_error": s.get("mass_error")})
    return rows, runs


def _heat_rows(n, rtols, workdir):
    from splitgel.material.thermal import WATER_AND_PNIPAM, ThermalPhases
    from splitgel.run.transient import TransientRun
    from transport_series import slab_series

    J = LAM_303 ** 3
    k293 = float(WATER_AND_PNIPAM.k_solvent(293.0))
    phases = ThermalPhases(ks2=0.0, ks1=0.0, ks0=k293)
    rows, runs = [], {}
    for scheme, tols in (("euler", rtols[:-1]), ("bdf2", rtols)):
        for rtol in tols:
            scene = _scene("cube_heat_only", [f"mesh.cells=[{n}, {n}, {n}]", f'time.scheme="{scheme}"',
                                              f"time.rtol={rtol}", "time.end=0.1", "time.stop_tol=0",
                                              "time.max_change=1.0"])
            tr = TransientRun(scene)
            tr.heat.phases = phases
            alpha = float(phases.diffusivity(1.0 / J, 293.0) / scene["material"]["D"])
            t0 = time.perf_counter()
            ts, TD = [], []
            for _, st in tr.split.run(tr.initial_state()):
                ts.append(st.t)
                TD.append(tr.probe_values(st)["D"]["T"])
            wall = time.perf_counter() - t0
            ts, TD = np.array(ts), np.array(TD)
            theta = (TD - 283.0) / 20.0
            series = np.array([slab_series(np.zeros(1), t / 0.25, alpha)[0] ** 3 for t in ts])
            keep = ts > 0.002  # the centre has not moved before; the series needs many terms there
            runs[(scheme, rtol)] = (ts, theta)
            rows.append({"series": f"heat cube {n}^3 {scheme}", "case": f"heat cube {n}^3", "scheme": scheme,
                         "rtol": rtol, "steps": len(ts) - 1, "wall_time_s": wall,
                         "error": float(np.max(np.abs(theta[keep] - series[keep]))), "mass_error": None})
    return rows, runs


def _cube_rows(n, order, rtols, workdir):
    rows, runs = [], {}
    vol_final = (LAM_283 / LAM_303) ** 3
    for scheme, tols in (("euler", rtols[:-1]), ("bdf2", rtols)):
        for rtol in tols:
            h, s, wall = _run("cube_method1", [f"mesh.cells=[{n}, {n}, {n}]", f"mesh.order={order}",
                                               "mesh.grading=[1.0]", f'time.scheme="{scheme}"',
                                               f"time.rtol={rtol}", "time.max_change=1.0"],
                              workdir / f"cube_{scheme}_{rtol}")
            tx = np.concatenate([fraction_times(h["tbar"], h["volume_ratio"], vol_final)] +
                                [fraction_times(h["tbar"], h[f"{p}.stretch"], LAM_283) for p in "BCD"])
            runs[(scheme, rtol)] = tx
            rows.append({"series": f"cube m1 {n}^3 Q{order} {scheme}", "case": f"cube m1 {n}^3 Q{order}",
                         "scheme": scheme, "rtol": rtol, "steps": s["steps"], "wall_time_s": wall,
                         "mass_error": s.get("mass_error")})
    return rows, runs


def _disk_rows(cells, rtols, workdir):
    from splitgel.equilibrium import free_swelling
    from splitgel.scene import gel_of

    J0 = 1.0001 ** 3
    (eq,) = [q for q in free_swelling(gel_of(_scene("dry_disk_B03", [])), 0.0).states_at(297.0) if q.stable]
    v_final = eq.J / J0
    rows, runs = [], {}
    for scheme, tols in (("euler", rtols[:-1]), ("bdf2", rtols)):
        for rtol in tols:
            sets = [f"mesh.cells=[{cells[0]}, {cells[1]}]", f'time.scheme="{scheme}"', f"time.rtol={rtol}",
                    "time.max_change=1.0"]
            h, s, wall = _run("dry_disk_B03", sets, workdir / f"disk_{scheme}_{rtol}")
            runs[(scheme, rtol)] = fraction_times(h["tbar"], h["volume_ratio"], v_final)
            rows.append({"series": f"dry disk {cells[0]}x{cells[1]} {scheme}", "case": "dry disk",
                         "scheme": scheme, "rtol": rtol, "steps": s["steps"], "wall_time_s": wall,
                         "mass_error": s.get("mass_error")})
    return rows, runs


def _time_errors(rows, runs, metric):
    """``time_error`` of every row against the tightest BDF2 run of its case (returned)."""
    best = min((k for k in runs if k[0] == "bdf2"), key=lambda k: k[1])
    for r in rows:
        r["time_error"] = metric(runs[(r["scheme"], r["rtol"])], runs[best])
        # without an independent reference (the cube) the total error is the time error
        r.setdefault("error", r["time_error"])
    return next(r for r in rows if (r["scheme"], r["rtol"]) == best)


def _order(rows, scheme):
    """Slope of log(time error) against log(accepted steps), negated."""
    pts = [(r["steps"], r["time_error"]) for r in rows if r["scheme"] == scheme and r["time_error"] > 0]
    if len(pts) < 2:
        return float("nan")
    n, e = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(-np.polyfit(n, e, 1)[0])


def run(out: Path, quick: bool = False):
    import tempfile

    from splitgel.report import Report

    sys.path.insert(0, str(HERE))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rtols = [1e-2, 3e-3, 1e-3, 3e-4, 1e-4] if not quick else [1e-2, 1e-3, 1e-4]
    tight = 1e-6 if not quick else 1e-5
    rows, orders = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        cases = [("layer method1", lambda: _layer_rows("method1", rtols + [tight], work), _rel),
                 ("layer method2", lambda: _layer_rows("method2", rtols + [tight], work), _rel),
                 ("heat cube", lambda: _heat_rows(4 if quick else 8, rtols + [tight], work),
                  lambda a, b: float(np.max(np.abs(np.interp(b[0], a[0], a[1]) - b[1])))),
                 ("cube m1", lambda: _cube_rows(2 if quick else 4, 1, rtols + [tight], work), _rel),
                 ("dry disk", lambda: _disk_rows((5, 2) if quick else (10, 4), rtols + [tight], work), _rel)]
        for name, make, metric in cases:
            case_rows, runs = make()
            floor = _time_errors(case_rows, runs, metric)
            case_rows = [r for r in case_rows if r is not floor]
            for r in case_rows:
                r["mesh_floor"] = floor["error"] if name not in ("cube m1", "dry disk") else float("nan")
            for scheme in ("euler", "bdf2"):
                orders[(name, scheme)] = _order(case_rows, scheme)
            rows += case_rows
    figure = _figure(rows, out / "work_precision.png")
    text = "; ".join(f"{case} {scheme} {orders[(case, scheme)]:.2f}" for case, scheme in orders)
    ok = all(orders[(c, "bdf2")] > 1.6 for c, _ in orders)
    summary = (f"observed orders (slope of time error against accepted steps): {text}. 'error' is against the "
               "reference (layers: the 1-D reference, t50/t90/t99; heat cube: the product series at D; cube and "
               "dry disk: their tightest runs), 'time_error' against the same mesh at the tightest BDF2 tolerance, "
               "'mesh_floor' the tightest run's own error.")
    return Report(NAME, rows, summary=summary, passed=ok, extra_figures=[figure])


def _figure(rows, path):
    from matplotlib.figure import Figure

    cases = sorted({r["case"] for r in rows})
    fig = Figure(figsize=(4.0 * len(cases), 7.0))
    axes = fig.subplots(2, len(cases), squeeze=False)
    for j, case in enumerate(cases):
        for scheme, mk in (("euler", "s-"), ("bdf2", "o-")):
            rr = sorted((r for r in rows if r["case"] == case and r["scheme"] == scheme), key=lambda r: r["steps"])
            if not rr:
                continue
            axes[0, j].loglog([r["steps"] for r in rr], [max(r["time_error"], 1e-16) for r in rr], mk, label=scheme)
            axes[1, j].loglog([r["wall_time_s"] for r in rr], [max(r.get("error", np.nan), 1e-16) for r in rr], mk,
                              label=scheme)
        floor = next((r["mesh_floor"] for r in rows if r["case"] == case), None)
        if floor:
            axes[1, j].axhline(floor, color="0.5", ls=":", label="mesh floor")
        axes[0, j].set_title(case)
        axes[0, j].set_xlabel("accepted steps")
        axes[0, j].set_ylabel("time error")
        axes[1, j].set_xlabel("wall time (s)")
        axes[1, j].set_ylabel("total error")
        axes[0, j].legend(fontsize=8)
        axes[1, j].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path.name  # the report's markdown sits beside it
