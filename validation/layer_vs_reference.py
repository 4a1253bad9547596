"""The laterally constrained layer (methods 1 and 2) against the independent 1-D reference.

The scenes ``studies/layer_method1.toml`` and ``studies/layer_method2.toml`` (a
plane-strain column, one cell wide, symmetry on both sides, bonded at the
bottom, bath on top) are run in-process and their thickness history
(``volume_ratio``: current / initial volume = current / initial thickness) is
compared with :mod:`layer_reference` at 400 cells, run to equilibrium:

* ``err_history``: max |volume_ratio_FEM - thickness_ref| over the reference's
  sample times (FEM history interpolated in log t);
* ``err_t50/t90/t99``: relative errors of the times at which the thickness has
  made 50/90/99 % of its change **to the analytic equilibrium thickness**
  ``J_layer(283 K, mu = 0) / J0 = 1.70103`` (both FEM and reference measured the
  same way; ``LayerHistory.fraction_time`` normalises by the last sample instead,
  which is only the equilibrium if the reference ran long enough).

Refinements: (a) mesh, N = 8 ... 64 cells through the thickness, Q2 and Q1;
(b) time step, ``time.max_change`` (with ``time.dt_max``); (c) one-pass
staggering (``time.iterations = 1``) against converged fixed-stress
(``iterations = 30``, ``tol = 1e-8``); (d) the fipy transport engine (FiPy's own terms)
against the scipy one on the same run.  ``error`` = ``err_t90``.
"""

from __future__ import annotations

import inspect
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

NAME = "layer_vs_reference"
DESCRIPTION = ("constrained layer, methods 1 and 2: FEM thickness history and 50/90/99 % times against the "
               "1-D method-of-lines reference, under mesh, time-step and staggering refinement, and on both "
               "transport engines")

ROOT = Path(__file__).resolve().parent.parent
SCENES = {"method1": ROOT / "studies" / "layer_method1.toml", "method2": ROOT / "studies" / "layer_method2.toml"}
FRACTIONS = (0.5, 0.9, 0.99)
#: reference end times: long enough to be at equilibrium (method 1: t99 ~ 213.5), and
#: powers of ten because layer_reference's t_eval = logspace(..., log10(t_end)) can overshoot
#: t_end by rounding for other values (e.g. 200) and solve_ivp then refuses it
REF_T_END = {"method1": 10000.0, "method2": 10.0}
REF_CELLS = 400
#: the two transport engines solve the same system: their fraction times must agree to this
#: (relative; round-off can flip an adaptive step decision, so not to round-off)
ENGINE_TOL = 1e-4

_ref_cache: dict = {}


def _reference_module():
    here = str(Path(__file__).resolve().parent)
    if here not in sys.path:
        sys.path.insert(0, here)
    import layer_reference

    return layer_reference


def reference(method: str, cells: int = REF_CELLS):
    """``(LayerHistory, final_thickness)`` of the 1-D reference (cached)."""
    key = (method, cells)
    if key not in _ref_cache:
        R = _reference_module()
        from splitgel.material import Gel

        gel = Gel(Nv=0.01)
        fn = R.method1 if method == "method1" else R.method2
        hist, info = fn(gel, cells=cells, t_end=REF_T_END[method])
        J_final = float(R.layer_J(0.0, 283.0, info["l0"], gel, info["J0"] * 1.5))
        _ref_cache[key] = (hist, J_final / info["J0"])
    return _ref_cache[key]


def fraction_time(t, h, frac, h_final, h_initial=1.0):
    """tbar at which ``h`` has made ``frac`` of the change h_initial -> h_final (log-t interpolation)."""
    t, h = np.asarray(t, float), np.asarray(h, float)
    s = (h - h_initial) / (h_final - h_initial)
    if not np.any(s >= frac):
        return float("nan")
    k = int(np.argmax(s >= frac))
    if k == 0:
        return float(t[0])
    lt = np.log(np.maximum(t[k - 1:k + 1], 1e-300))
    if t[k - 1] <= 0:  # first step: interpolate linearly in t from t = 0
        w = (frac - s[k - 1]) / (s[k] - s[k - 1])
        return float(w * t[k])
    w = (frac - s[k - 1]) / (s[k] - s[k - 1])
    return float(np.exp(lt[0] + w * (lt[1] - lt[0])))


def history_error(t_fem, h_fem, ref) -> float:
    """max |h_FEM - h_ref| at the reference's sample times t > 0 (FEM interpolated in log t;
    after the FEM run stopped at equilibrium its last value is used)."""
    t_fem, h_fem = np.asarray(t_fem, float), np.asarray(h_fem, float)
    pos = t_fem > 0
    lt = np.log(t_fem[pos])
    tr = ref.t[ref.t > 0]
    hr = ref.thickness[ref.t > 0]
    lt_r = np.log(tr)
    inside = tr >= t_fem[pos][0]
    h_i = np.interp(lt_r[inside], lt, h_fem[pos])  # beyond the end: the last value
    err = np.abs(h_i - hr[inside])
    # before the first FEM step: linear in t from (0, 1)
    early = ~inside
    if np.any(early):
        h_e = 1.0 + (h_fem[pos][0] - 1.0) * tr[early] / t_fem[pos][0]
        err = np.concatenate([err, np.abs(h_e - hr[early])])
    return float(np.max(err))


def run_case(method: str, N: int, order: int = 2, max_change: float = 0.05, iterations: int = 30,
             dt_max: float | None = None, tol: float = 1e-8, extra=(), workdir=None, series: str = "",
             engine: str = "scipy") -> dict:
    """Run one scene variant in-process and compare it with the reference; one report row."""
    from splitgel.run import run_scene
    from splitgel.run.figures import read_history
    from splitgel.scene import load_scene

    over = [f"mesh.cells=[1, {N}]", f"mesh.order={order}", f"time.max_change={max_change}",
            f"time.iterations={iterations}", f"time.tol={tol}", "output.xdmf=false", "output.figures=false",
            "output.checkpoint_every=0", f'solver.transport_engine="{engine}"']
    if dt_max is not None:
        over.append(f"time.dt_max={dt_max}")
    over += list(extra)
    scene = load_scene(SCENES[method], over)
    tmp = None
    if workdir is None:
        tmp = tempfile.TemporaryDirectory()
        workdir = tmp.name
    out = Path(workdir) / f"{method}_N{N}_Q{order}_c{max_change}_i{iterations}_d{dt_max}_{engine}"
    t0 = time.perf_counter()
    summary = run_scene(scene, out, quiet=True)
    wall = time.perf_counter() - t0
    h = read_history(out / "history.csv")
    if tmp is not None:
        tmp.cleanup()
    ref, h_final = reference(method)
    t_ref = [fraction_time(ref.t, ref.thickness, f, h_final) for f in FRACTIONS]
    t_fem = [fraction_time(h["tbar"], h["volume_ratio"], f, h_final) for f in FRACTIONS]
    errs = [tf / tr - 1.0 for tf, tr in zip(t_fem, t_ref)]
    row = {"series": series or f"{method} Q{order}", "method": method, "engine": engine, "N": N, "order": order,
           "max_change": max_change, "dt_max": scene["time"]["dt_max"], "iterations": iterations,
           "t50": t_fem[0], "t90": t_fem[1], "t99": t_fem[2],
           "err_t50": errs[0], "err_t90": errs[1], "err_t99": errs[2],
           "err_history": history_error(h["tbar"], h["volume_ratio"], ref),
           "final_thickness": float(h["volume_ratio"][-1]), "err_final": float(h["volume_ratio"][-1] - h_final),
           "error": abs(errs[1]), "wall_time_s": wall, "steps": summary["steps"],
           "mass_error": float(summary.get("mass_error", float("nan"))),
           "status": summary["status"]}
    row["_history"] = (h["tbar"], h["volume_ratio"])
    return row


#: run_case's arguments with their defaults filled in: two plan entries that differ only in
#: naming a default are the same run
_SIGNATURE = inspect.signature(run_case)


def _plan(quick: bool):
    """(method, series, kwargs) of every run."""
    if quick:  # coarse, loose: ~1 min on 2 cores (FiPy's per-solve overhead dominates)
        q1 = dict(tol=1e-7, dt_max=10.0)
        q2 = dict(tol=1e-5)
        return [("method1", "method1 Q2 h-refinement", dict(N=2, **q1)),
                ("method1", "method1 Q2 h-refinement", dict(N=4, **q1)),
                ("method1", "method1 one-pass", dict(N=4, iterations=1, **q1)),
                ("method2", "method2 Q2 h-refinement", dict(N=2, max_change=0.02, **q2)),
                ("method2", "method2 Q2 h-refinement", dict(N=4, max_change=0.02, **q2)),
                ("method2", "method2 one-pass", dict(N=4, max_change=0.02, iterations=1)),
                ("method1", "method1 fipy engine", dict(N=4, engine="fipy", **q1)),
                ("method2", "method2 fipy engine", dict(N=4, max_change=0.02, engine="fipy", **q2))]
    # full plan: ~30 min on 2 cores.  Measured: the time-step error dominates (first-order
    # backward Euler): method 1, N = 8 Q2: err_t90 5.75 % (max_change 0.05, dt_max 5),
    # 2.63 % (0.01, 5), 1.36 % (0.01, 1), 1.01 % (0.004, 1); N = 16, (0.004, 1): 0.81 %.
    fine = dict(dt_max=1.0)
    plan = []
    for m in ("method1", "method2"):
        for order, levels in ((2, (8, 16, 32)), (1, (8, 16))):
            for N in levels:
                plan.append((m, f"{m} Q{order} h-refinement", dict(N=N, order=order, max_change=0.01, **fine)))
        for c in (0.05, 0.02, 0.01, 0.004):
            plan.append((m, f"{m} fixed-stress dt-refinement", dict(N=16, max_change=c, **fine)))
        for c in (0.05, 0.02, 0.01):
            plan.append((m, f"{m} one-pass dt-refinement", dict(N=16, max_change=c, iterations=1, **fine)))
        plan.append((m, f"{m} finest", dict(N=32, max_change=0.004, **fine)))
        plan.append((m, f"{m} fipy engine", dict(N=16, max_change=0.01, engine="fipy", **fine)))
    return plan


def engine_agreement(rows) -> float:
    """Largest relative difference of t50/t90/t99 between a fipy-engine row and its scipy twin."""
    keys = ("method", "N", "order", "max_change", "dt_max", "iterations")
    worst = 0.0
    for r in rows:
        if r["engine"] != "fipy":
            continue
        twin = next(q for q in rows if q["engine"] == "scipy" and all(q[k] == r[k] for k in keys))
        worst = max(worst, max(abs(r[t] / twin[t] - 1.0) for t in ("t50", "t90", "t99")))
    return worst


def _figure(rows, out: Path) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, m in zip(axes, ("method1", "method2")):
        ref, h_final = reference(m)
        pos = ref.t > 0
        ax.semilogx(ref.t[pos], ref.thickness[pos], "k-", lw=2.5, alpha=0.5, label=f"1-D reference ({REF_CELLS})")
        for r in [r for r in rows if r["method"] == m]:
            t, h = r["_history"]
            p = t > 0
            ax.semilogx(t[p], h[p], lw=1, label=f"{r['series'].split(' ', 1)[1]} N={r['N']} c={r['max_change']}"
                        f" it={r['iterations']}")
        ax.axhline(h_final, color="grey", ls=":", lw=1)
        ax.set_xlabel("tbar = D t / L^2")
        ax.set_ylabel("thickness / initial thickness")
        ax.set_title(m)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=5, ncol=1)
    fig.tight_layout()
    name = f"{NAME}_history.png"
    fig.savefig(Path(out) / name, dpi=130)
    plt.close(fig)
    return name


def run(out, quick: bool = False):
    from splitgel.report import Report

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    done = {}
    with tempfile.TemporaryDirectory() as work:
        for method, series, kw in _plan(quick):
            # a run in two series (the full plan's N = 16 at max_change 0.01) is run once: its folder
            # would be the same, and a second run_scene refused it
            args = _SIGNATURE.bind(method, **kw)
            args.apply_defaults()
            key = tuple(sorted(args.arguments.items()))
            if key in done:
                rows.append({**done[key], "series": series})
                continue
            done[key] = run_case(method, workdir=work, series=series, **kw)
            rows.append(done[key])
    fig = _figure(rows, out)
    finest = {}
    for m in ("method1", "method2"):
        fs = [r for r in rows if r["method"] == m and r["series"].endswith("finest")]
        if not fs:  # the quick plan has no finest row: its finest Q2 fixed-stress run (scipy engine)
            fs = [max((r for r in rows if r["method"] == m and r["iterations"] > 1 and r["order"] == 2
                       and r["engine"] == "scipy"),
                      key=lambda r: (r["N"], -r["max_change"]))]
        finest[m] = fs[0]
    agree = engine_agreement(rows)
    passed = all(abs(finest[m]["err_t90"]) < 0.01 and finest[m]["status"] == "ok" for m in finest)
    passed = passed and agree < ENGINE_TOL
    ref1, hf = reference("method1")
    ref2, _ = reference("method2")
    t90_1 = fraction_time(ref1.t, ref1.thickness, 0.9, hf)
    t90_2 = fraction_time(ref2.t, ref2.thickness, 0.9, hf)
    summary = (
        f"Reference ({REF_CELLS} cells, to equilibrium, fractions of the change to the analytic thickness "
        f"{hf:.6f}): method 1 t50/t90/t99 = "
        + "/".join(f"{fraction_time(ref1.t, ref1.thickness, f, hf):.5g}" for f in FRACTIONS)
        + ", method 2 = " + "/".join(f"{fraction_time(ref2.t, ref2.thickness, f, hf):.5g}" for f in FRACTIONS)
        + f"; t90 ratio method 1 / method 2 = {t90_1 / t90_2:.4g}. "
        + " ".join(f"Finest {m} (N = {r['N']}, Q{r['order']}, max_change = {r['max_change']}): err_t90 = "
                   f"{r['err_t90']:.2e}, err_t99 = {r['err_t99']:.2e}, err_history = {r['err_history']:.2e}."
                   for m, r in finest.items())
        + f" The fipy engine (FiPy's own terms) against the scipy engine on the same runs: t50/t90/t99 within "
        f"{agree:.1e} (relative). Pass: both finest err_t90 < 1 % and the engines within {ENGINE_TOL:g}.")
    for r in rows:
        r.pop("_history", None)
    return Report(NAME, rows, summary=summary, passed=passed, extra_figures=[fig])
