"""The heat-vs-diffusion timescale comparison on the cube (docs/model.md section 8).

A unit cube free-swollen at 303 K is put into a 283 K bath.  Three runs of one
symmetric eighth: method 1 (heat instantaneous, diffusion-driven), method 2
(diffusion instantaneous, heat-driven) and both processes at once.  The total
swelling time of a run is the time at which point D (the cube's centre) has made
``1 - tol`` of its change towards the analytic free-swelling stretch at 283 K
(3.067311 for Nv = 0.01), tol = 1 % by default.  The paper reports method 1 about
three orders of magnitude slower than method 2.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)

RUNS = (("method 1", "cube_method1.toml"), ("method 2", "cube_method2.toml"), ("both", "cube_both.toml"))


def embedded_scene(name: str, overrides=()):
    """The shipped scene ``studies/<name>`` (:mod:`splitgel.shipped`), resolved with ``overrides``."""
    from .scene import load_scene
    from .shipped import scene_path

    return load_scene(scene_path(name), list(overrides))


def swelling_time(tbar, stretch, s0, s_inf, tol=0.01):
    """First tbar (interpolated) with ``|stretch - s_inf| <= tol |s_inf - s0|``; None if never."""
    rem = np.abs(np.asarray(stretch) - s_inf) / abs(s_inf - s0)
    k = np.nonzero(rem <= tol)[0]
    if not len(k):
        return None
    k = int(k[0])
    if k == 0:
        return float(tbar[0])
    w = (rem[k - 1] - tol) / (rem[k - 1] - rem[k])
    return float(tbar[k - 1] + w * (tbar[k] - tbar[k - 1]))


def compare(out, cells=(4, 4, 4), order=1, tol=0.01, extra=(), quiet=True, overwrite=False) -> dict:
    """Run the three cube scenes into ``out/<run>`` and write the comparison.

    The scenes run on ``cells`` uniform cells (their own grading is set back to 1), so
    that the demo's small mesh is the one its documented numbers were measured on.

    ``out`` is locked while the comparison runs; a non-empty ``out`` is refused
    unless ``overwrite`` and it is an earlier comparison's folder (then it is cleared).

    Returns
    -------
    dict
        ``rows`` (one per run: swelling time in tbar and seconds, final stretch at D,
        wall time), ``ratio`` (method 1 / method 2) and ``sentence``.
    """
    from .run.folder import RunFolder

    with RunFolder(out, kind="demo", overwrite=overwrite):
        return _compare(Path(out), cells, order, tol, extra, quiet)


def _compare(out, cells, order, tol, extra, quiet) -> dict:
    from .equilibrium import free_swelling
    from .run import run_scene
    from .run.figures import read_history
    from .run.setup import build_setup

    out = Path(out)
    rows, histories = [], {}
    for label, name in RUNS:
        scene = embedded_scene(name, [f"mesh.cells={list(cells)}", f"mesh.order={order}", "mesh.grading=[1.0]",
                                      *extra])
        setup = build_setup(scene)
        gel = setup.gel
        s0 = free_swelling(gel, setup.initial.mu).state(setup.initial.T).stretch
        s_inf = free_swelling(gel, setup.bath.mu).state(setup.bath.T).stretch
        log.info("timescale: %s", label)
        summary = run_scene(setup, out / name.removesuffix(".toml"), quiet=quiet)
        h = read_history(out / name.removesuffix(".toml") / "history.csv")
        histories[label] = h
        t_sw = swelling_time(h["tbar"], h["D.stretch"], s0, s_inf, tol)
        scale = setup.time_scale_s
        rows.append({"run": label, "status": summary["status"], "t_swell_tbar": t_sw,
                     "t_swell_s": None if t_sw is None else t_sw * scale,
                     "D_final_stretch": float(h["D.stretch"][-1]), "analytic_stretch": s_inf,
                     "steps": summary["steps"], "wall_time_s": summary["wall_time_s"]})
    t1, t2 = rows[0]["t_swell_tbar"], rows[1]["t_swell_tbar"]
    ratio = t1 / t2 if t1 and t2 else None
    both = rows[2]["t_swell_tbar"]
    sentence = (f"Point D reaches {100 * (1 - tol):.0f} % of its swelling at tbar = {t1:.4g} (method 1) and "
                f"{t2:.4g} (method 2): method 1 is {ratio:.3g} times slower, i.e. about "
                f"{np.log10(ratio):.1f} orders of magnitude against the paper's 'about three'. "
                f"With both processes at once it takes tbar = {both:.4g}, "
                f"{both / t1:.3f} of method 1: heat transfer is effectively instantaneous."
                if ratio and both else "a run did not reach the tolerance; see the table")
    result = {"tol": tol, "cells": list(cells), "order": order, "rows": rows, "ratio": ratio,
              "sentence": sentence}
    (out / "timescale.json").write_text(json.dumps(result, indent=1))
    _table(out, result)
    _plots(out, histories, rows)
    _snapshots(out)
    return result


def _snapshots(out):
    """Figs. 7-8: deformed outer faces coloured by |u| at four times, for both methods."""
    from .snapshots import snapshot_figure

    for fig, (label, name) in zip(("fig7", "fig8"), RUNS[:2]):
        xdmf = out / name.removesuffix(".toml") / "fields.xdmf"
        if xdmf.exists():
            snapshot_figure(xdmf, out / "figures" / f"{fig}_{label.replace(' ', '')}_snapshots.png",
                            title=f"{label}: displacement magnitude")


def _table(out, result):
    from .report import markdown_table

    text = ["# Heat vs diffusion on the cube", "", result["sentence"], "",
            f"Tolerance: D within {result['tol']:.0%} of its total change to the analytic 283 K stretch. "
            f"Mesh: {result['cells']} cells of order {result['order']} per eighth.", "",
            markdown_table(result["rows"])]
    (out / "timescale.md").write_text("\n".join(text))


def _plots(out, histories, rows):
    # the object API on an Agg canvas: never pyplot, so the caller's backend is left alone
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=(6.5, 4.2))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    for (label, h), row in zip(histories.items(), rows):
        pos = h["tbar"] > 0
        ax.semilogx(h["tbar"][pos], h["D.stretch"][pos], label=f"{label}")
        if row["t_swell_tbar"]:
            ax.axvline(row["t_swell_tbar"], ls=":", color=ax.lines[-1].get_color())
    ax.axhline(rows[0]["analytic_stretch"], color="k", lw=0.8, ls="--", label="analytic 283 K")
    ax.set_xlabel("tbar = D t / L^2")
    ax.set_ylabel("stretch J^(1/3) at D (centre)")
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(fig_dir / "timescale.png", dpi=120)
    for tag, label in (("a", "method 1"), ("b", "method 2")):
        h = histories[label]
        pos = h["tbar"] > 0
        fig = Figure(figsize=(6, 4))
        FigureCanvasAgg(fig)
        ax = fig.subplots()
        for p in "ABCD":
            ax.semilogx(h["tbar"][pos], h[f"{p}.stretch"][pos], label=p)
        ax.set_xlabel("tbar = D t / L^2")
        ax.set_ylabel("stretch J^(1/3)")
        ax.set_title(f"Fig. 10 ({tag}): {label}")
        ax.legend()
        ax.grid(True, which="both", alpha=0.3)
        fig.tight_layout()
        fig.savefig(fig_dir / f"fig10{tag}_{label.replace(' ', '')}.png", dpi=120)
