"""The cube scenes at their shipped mesh against a Richardson extrapolation in the mesh.

``studies/cube_method1.toml`` and ``cube_method2.toml`` ship 12^3 Q2 cells per eighth
cube, graded 3:1 toward the bath faces.  With ``t_p`` the time at which a quantity has
made the fraction p of its change (to its value at equilibrium, where the runs end), the
limit of ``t_p`` in the mesh is extrapolated from uniform meshes of ``n`` = 6, 8, 12 cells
(h = 1/n, not a constant ratio) at the observed order p,

    t_n = t_lim + c h^p     (three equations for t_lim, c, p),

and the shipped mesh's error is ``t_shipped / t_lim - 1``.  Judged: t50/t90/t99 of the
volume ratio, t90/t99 of C (the face centre) and t50/t90/t99 of D (the centre), each within
1 % with an observed order above 1 (issue 9, item 3).  Method 2's D t50 does not settle in
the mesh (its uniform values go up and down by 0.1 %) and is listed, not judged.

Listed, not judged: B's t99.  B sits on a bath edge, makes 87 % of its change by tbar 0.2
and then creeps, so its 99 % crossing amplifies a stretch error about 50 times (measured:
-2.2 % in time is 0.05 % of B's change); it converges at order about 1.8, and its limit is
known to about 0.4 % (the graded 12^3 / 16^3 pair puts it near 22.99 against the uniform
ladder's 23.08).  On the shipped mesh it is -0.69 % (method 1) and -1.01 % (method 2) off
(graded 2:1 it was -1.48 and -1.40 %); method 2's is +0.47 % against a uniform 8/12/16 ladder,
which puts its limit 1.5 % lower (docs/accuracy.md, "The cubes' mesh").  B's t50 and t90,
C's t50 and A's tend to 0 (bath points) and are not relative measures.

``--quick``: method 1 only, on the ladder 3, 4, 6 against a 6^3 graded as the scene, judged at 5 %
(the structure of the full case in about a minute, not its accuracy: the graded 6^3 is
1-3 % off; the ladder's limits are within 0.1 % of the full ones for the volume and D and
0.9 % for C's t90).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

NAME = "cube_convergence"
DESCRIPTION = ("method-1 and method-2 cubes at their shipped graded 12^3 mesh against the mesh limit "
               "(Richardson from uniform 6^3, 8^3, 12^3): volume, C and D t50/t90/t99 within 1 %")

FULL = {"ladder": (6, 8, 12), "shipped": None, "tol": 0.01, "scenes": ("cube_method1", "cube_method2")}
QUICK = {"ladder": (3, 4, 6), "shipped": 6, "tol": 0.05, "scenes": ("cube_method1",)}
COLUMNS = {"volume": "volume_ratio", "B": "B.stretch", "C": "C.stretch", "D": "D.stretch"}
#: (quantity, fraction index) judged; the rest of the table is listed
JUDGED = {("volume", 0), ("volume", 1), ("volume", 2), ("C", 1), ("C", 2), ("D", 0), ("D", 1), ("D", 2)}
LISTED = {("B", 2)}
UNSETTLED = {("cube_method2", "D", 0)}


def richardson(hs, ts):
    """``(limit, order)`` of ``t = limit + c h^order`` through three points (nan if not monotone).

    Parameters
    ----------
    hs : three mesh sizes, decreasing
    ts : the quantity on them
    """
    (h1, h2, h3), (t1, t2, t3) = hs, ts
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.float64(t1 - t2) / (t2 - t3)
    if not np.isfinite(r) or r <= 0:
        return float("nan"), float("nan")

    def gap(p):
        return (h1**p - h2**p) / (h2**p - h3**p) - r

    try:
        p = brentq(gap, 1e-3, 20.0, xtol=1e-12)
    except ValueError:
        return float("nan"), float("nan")
    c = (t2 - t3) / (h2**p - h3**p)
    return float(t3 - c * h3**p), float(p)


def _times(scene, n, grading, out):
    """Fraction times of the volume and B, C, D on ``n``^3 cells, the run's summary and wall time."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from time_order import _run, fraction_times

    sets = [f"mesh.cells=[{n}, {n}, {n}]", f"mesh.grading=[{grading}]", "output.xdmf=false", "output.figures=false"]
    h, summary, wall = _run(scene, sets, out)
    times = {q: fraction_times(h["tbar"], h[c], float(h[c][-1])) for q, c in COLUMNS.items()}
    return times, summary, wall


def _shipped(scene):
    from splitgel.scene import load_scene

    root = Path(__file__).resolve().parent.parent
    mesh = load_scene(root / "studies" / f"{scene}.toml")["mesh"]
    return int(mesh["cells"][0]), float(mesh["grading"][0])


def run(out: Path, quick: bool = False):
    from splitgel.report import Report

    out, plan = Path(out), (QUICK if quick else FULL)
    rows, ok, worst = [], True, 0.0
    hs = [1.0 / n for n in plan["ladder"]]
    for scene in plan["scenes"]:
        n_s, g_s = _shipped(scene)
        n_s = plan["shipped"] or n_s
        ladder = {n: _times(scene, n, 1.0, out / f"{scene}_{n}") for n in plan["ladder"]}
        shipped = _times(scene, n_s, g_s, out / f"{scene}_{n_s}_graded{g_s:g}")
        for q in COLUMNS:
            for i, frac in enumerate((50, 90, 99)):
                unsettled = (scene, q, i) in UNSETTLED
                judged = (q, i) in JUDGED and not unsettled
                if not (judged or unsettled or (q, i) in LISTED):
                    continue
                lim, order = richardson(hs, [ladder[n][0][q][i] for n in plan["ladder"]])
                err = shipped[0][q][i] / lim - 1.0
                if judged:
                    good = bool(np.isfinite(err) and abs(err) <= plan["tol"] and order > 1.0)
                    ok &= good
                    worst = max(worst, abs(err)) if np.isfinite(err) else np.inf
                rows.append({"series": f"{scene} {q} t{frac}", "quantity": f"{q} t{frac}", "limit_tbar": lim,
                             "order": order, "shipped": f"{n_s}^3 graded {g_s:g}", "error": err, "judged": judged,
                             "wall_time_s": shipped[2], "steps": shipped[1]["steps"],
                             "mass_error": shipped[1].get("mass_error"),  # none without solvent transport (method 2)
                             **{f"err_{n}^3": ladder[n][0][q][i] / lim - 1.0 for n in plan["ladder"]}})
    listed = ", ".join(f"{r['series']} {100 * r['error']:+.2f} %" for r in rows if not r["judged"])
    return Report(NAME, rows, passed=ok,
                  summary=(f"shipped cube meshes against the mesh limit (uniform {plan['ladder']}): the largest "
                           f"error of the judged t50/t90/t99 is {100 * worst:.2f} % (pass: <= "
                           f"{100 * plan['tol']:g} %, observed order > 1); listed, not judged: {listed}."))
