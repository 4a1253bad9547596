"""h-convergence of an inhomogeneous static state: a block bonded to a rigid base.

Plane strain, a 2 x 1 block (half of it modelled: symmetry at x = 0) drawn in the
free-swelling state at 303 K, bottom bonded (fixed), free elsewhere, cooled to
295 K (it swells; the bond holds the base).  Cooling to 283 K, as first planned,
is past a bifurcation of the plane-strain problem (F_33 held at 2.2 while the
gel wants 3.07): on 16 x 32 Q2 elements the path stops at a limit point near
285.6 K, so that state is not a sound convergence reference.  Scalars: the lateral displacement of
the free top corner and the volume ratio.  The reference is a Richardson
extrapolation of the three finest Q2 levels; errors of both orders are measured
against it and the observed rates are fitted from consecutive levels.  The
bonded corner is a stress singularity, so rates below the smooth-solution ones
(2 for Q1, 3-4 for Q2 in a point displacement) are expected; the measured
ones are lower still (about 0.3-0.6, falling with h).  The corner is more than
a linear-elastic singularity here: the J of the element at the bonded corner
drops with refinement (13.4 on 16 x 8 Q2, 11.7 on 32 x 16 Q2, 9.5 on 64 x 32 Q1)
while the free side folds toward the substrate, so the point value and the
volume converge slowly.  A smooth inhomogeneous case is still to be added.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from splitgel.material import law
from splitgel.material.params import Gel
from splitgel.mechanics import GelMechanics, sweep
from splitgel.mesh import box
from splitgel.report import Report

NAME = "static_convergence"
DESCRIPTION = "bonded block swelling 303 K -> 283 K (plane strain): Q1/Q2 h-refinement vs Richardson reference"

GEL = Gel(Nv=0.01)
T0, T1 = 303.0, 295.0


def _free_stretch(T):
    f = lambda J: GEL.Nv / J * (J ** (2 / 3) - 1) + law.m1(J, T, GEL)
    return brentq(f, 1.0 + 1e-9, 1e3, xtol=1e-15, rtol=1e-15) ** (1 / 3)


def _solve(n, order):
    t0 = time.perf_counter()
    mesh = box([1.0, 0.5], [2 * n, n])
    mech = GelMechanics(mesh, GEL, F0=_free_stretch(T0), kind="plane_strain", order=order,
                        bcs={"xmin": "symmetry", "ymin": "fixed"}, T_ref=T0)
    iters = 0
    for _, res in sweep(mech, [T1], start=T0, dT0=5.0, dT_max=20.0, dT_min=1e-3):
        iters += res.iterations
    wall = time.perf_counter() - t0
    corner = mech.probes([[1.0, 0.5]])(res.u)[0]
    return {"n": n, "h": 1.0 / (2 * n), "dofs": int(mech.ndofs), "ux_corner": float(corner[0]),
            "uy_corner": float(corner[1]), "volume_ratio": mech.volume_ratio(res.u),
            "newton_last": res.iterations, "wall_time_s": wall}


def _richardson(q):
    """Extrapolated limit and order from three levels with ratio 2."""
    d1, d2 = q[-2] - q[-3], q[-1] - q[-2]
    p = math.log2(abs(d1 / d2))
    return q[-1] + d2 / (2.0**p - 1.0), p


def run(out: Path, quick: bool = False) -> Report:
    levels = {1: [2, 4, 8, 16] if quick else [4, 8, 16, 32, 64],
              2: [1, 2, 4, 8] if quick else [2, 4, 8, 16, 32]}
    runs = {o: [_solve(n, o) for n in ns] for o, ns in levels.items()}
    rows, rates = [], {}
    refs = {}
    for qty in ("ux_corner", "volume_ratio"):
        refs[qty], p_ref = _richardson([r[qty] for r in runs[2]])
        refs[qty + "_p"] = p_ref
    for o, rs in runs.items():
        for r in rs:
            err = abs(r["ux_corner"] - refs["ux_corner"]) / abs(refs["ux_corner"])
            err_v = abs(r["volume_ratio"] - refs["volume_ratio"]) / refs["volume_ratio"]
            rows.append({"series": f"Q{o}", **r, "error": err, "error_volume": err_v})
        e = [row["error"] for row in rows if row["series"] == f"Q{o}"]
        ev = [row["error_volume"] for row in rows if row["series"] == f"Q{o}"]
        rates[o] = ([math.log2(e[k] / e[k + 1]) for k in range(len(e) - 2)],
                    [math.log2(ev[k] / ev[k + 1]) for k in range(len(ev) - 2)])
    fmt = lambda xs: ", ".join(f"{x:.2f}" for x in xs)
    summary = (f"Reference (Richardson on the finest three Q2 levels): u_x(top corner) = {refs['ux_corner']:.10g} "
               f"(observed order {refs['ux_corner_p']:.2f}), volume ratio = {refs['volume_ratio']:.10g} "
               f"(order {refs['volume_ratio_p']:.2f}). Observed rates of the corner displacement, Q1: "
               f"{fmt(rates[1][0])}; Q2: {fmt(rates[2][0])}. Volume ratio, Q1: {fmt(rates[1][1])}; "
               f"Q2: {fmt(rates[2][1])} (the finest level of each series is left out of the rates: "
               "it is too close to the reference). The bonded free corner is singular, which caps the rates.")
    # Acceptance: errors fall monotonically with h for both orders, and Q2 is
    # more accurate than Q1 at the finest common number of dofs.
    ok = all(r > 0 for o in rates for r in rates[o][0] + rates[o][1])
    q1 = {r["dofs"]: r["error"] for r in rows if r["series"] == "Q1"}
    common = max(r["dofs"] for r in rows if r["series"] == "Q2" and r["dofs"] in q1)
    ok = ok and next(r["error"] for r in rows if r["series"] == "Q2" and r["dofs"] == common) < q1[common]
    return Report(NAME, rows, summary, ok)
