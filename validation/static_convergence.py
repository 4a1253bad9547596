"""h-convergence of inhomogeneous static states: a smooth annulus and a singular bonded block.

**Annulus (smooth; the convergence reference).**  Axisymmetric r-z section of a
ring ``R_i = 2 <= R <= R_o = 3`` (the paper's 50/75 mm annulus of Figs. 14-15,
scaled), height 0.5, drawn in the free-swelling state at 303 K (``F0 = l0 1``).
The inner wall is held in r (``u_r = 0``), top and bottom are rollers
(``u_z = 0``), the outer wall is free; the gel is cooled to 283 K (the paper's
cooling) and swells radially outward from the held wall.  The r-z model
excludes the wrinkles of Figs. 14-15 (they break the rotational symmetry);
within it the path is smooth down to 283 K (4 Newton iterations in all).  The exact solution depends on R only:
``u_r(R)``, with stretches (from dry) ``l_r = l0 (1 + u')``, ``l_t = l0 (1 + u/R)``,
``l_z = l0``, and the radial equilibrium

    dS_r/dR + (S_r - S_t)/R = 0,   u(R_i) = 0,   S_r(R_o) = 0,

``S_i = Nv (l_i - 1/l_i) + (J/l_i) (m1(J, T) - mu)`` (docs/model.md section 3 on a
diagonal F; the mesh-state Piola stress is ``S / l0^2``, a constant factor).
The reference solves that two-point problem with ``scipy.integrate.solve_bvp``
at tolerance 1e-10 from 2001 nodes (its self-consistency is reported: the
change of the outer displacement against tolerance 1e-8 from 501 nodes, ~1e-14).  It shares only
``m1``/``m2`` with the FEM; the stresses and their derivatives are written out
here.  The FEM solution on one element through the height is exact in z (the
1-D Galerkin solution solves the full discrete system, the shear stresses
vanishing), so the radial cell count is the only refinement parameter.
Errors: the outer-wall displacement (relative) and the weighted L2 norm of the
u_r error over the section, ``sqrt(int (u_h - u)^2 R dR / int u^2 R dR)``
(5-point Gauss per radial element).

**Bonded block (singular; kept for comparison).**  Plane strain, a 2 x 1
block (half modelled) at 303 K, bottom bonded, cooled to 295 K.  The bonded
free corner is singular: its J drops with refinement and the free side folds
toward the substrate, so its observed rates are only about 0.3-0.6 against a
Richardson reference of order ~0.3.  Its rows are labelled ``singular ...``
and do not enter the acceptance.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import skfem
from scipy.integrate import solve_bvp
from scipy.optimize import brentq

from splitgel.material import law
from splitgel.material.params import Gel
from splitgel.mechanics import GelMechanics, sweep
from splitgel.mesh import box
from splitgel.report import Report

NAME = "static_convergence"
DESCRIPTION = ("annulus swelling from a held inner wall 303 K -> 283 K (axisymmetric, smooth, vs 1-D BVP) "
               "and a bonded block (plane strain, singular): Q1/Q2 h-refinement")

GEL = Gel(Nv=0.01)
T0 = 303.0
RI, RO, HEIGHT, T_ANNULUS = 2.0, 3.0, 0.5, 283.0
T_BLOCK = 295.0
THEORY = {1: 2.0, 2: 4.0}  # outer-wall (nodal) displacement; L2: p + 1
KEYS = ("series", "case", "order", "n", "h", "dofs", "error", "error_L2", "u_outer", "wall_time_s",
        "newton_total")


def free_stretch(T):
    def f(J):
        return GEL.Nv / J * (J ** (2 / 3) - 1) + law.m1(J, T, GEL)
    return brentq(f, 1.0 + 1e-9, 1e3, xtol=1e-15, rtol=1e-15) ** (1 / 3)


# -- 1-D reference --------------------------------------------------------------------
def _stresses(lr, lt, lz, T):
    """Radial and hoop nominal stresses and dS_r/dl_r, dS_r/dl_t (diagonal F, mu = 0)."""
    J = lr * lt * lz
    g1 = law.m1(J, T, GEL)
    m2 = law.m2(J, T, GEL)
    Nv = GEL.Nv
    Sr = Nv * (lr - 1 / lr) + lt * lz * g1
    St = Nv * (lt - 1 / lt) + lr * lz * g1
    dSr_dlr = Nv * (1 + 1 / lr**2) + (lt * lz) ** 2 * m2
    dSr_dlt = lz * g1 + J * lz * m2
    return Sr, St, dSr_dlr, dSr_dlt


def radial_reference(T=T_ANNULUS, tol=1e-9, ri=RI, ro=RO, nodes=2001):
    """Solve the radial BVP; returns ``sol`` with ``sol.sol(R)[0] = u_r(R)`` (mesh coordinates)."""
    l0 = free_stretch(T0)

    def rhs(R, y):
        u, up = y
        lr, lt = l0 * (1 + up), l0 * (1 + u / R)
        Sr, St, a, b = _stresses(lr, lt, l0, T)
        upp = -((Sr - St) / R + b * l0 * (up / R - u / R**2)) / (a * l0)
        return np.vstack([up, upp])

    def bc(ya, yb):
        Sr = _stresses(l0 * (1 + yb[1]), l0 * (1 + yb[0] / ro), l0, T)[0]
        return np.array([ya[0], Sr])

    R = np.linspace(ri, ro, nodes)
    # start from the free swelling at T scaled to vanish at the held wall
    eps = free_stretch(T) / l0 - 1.0
    y = np.vstack([eps * (R - ri), eps * np.ones_like(R)])
    sol = solve_bvp(rhs, bc, R, y, tol=tol, bc_tol=1e-13, max_nodes=200000)
    if not sol.success:
        raise RuntimeError(f"radial reference: solve_bvp failed: {sol.message}")
    return sol


def _check_stresses():
    """The written-out stresses agree with the library's nominal stress (same law)."""
    F = np.diag([2.3, 2.9, 2.2])[:, :, None]
    S = law.nominal_stress(F, 0.0, T_ANNULUS, GEL)[:, :, 0]
    Sr, St, _, _ = _stresses(2.3, 2.9, 2.2, T_ANNULUS)
    return abs(S[0, 0] - Sr) + abs(S[1, 1] - St)


# -- FEM --------------------------------------------------------------------------------
def annulus_mesh(n, nz=1):
    m = skfem.MeshQuad.init_tensor(np.linspace(RI, RO, n + 1), np.linspace(0.0, HEIGHT, nz + 1))
    tol = 1e-9
    tags = {"inner": m.facets_satisfying(lambda x: np.abs(x[0] - RI) < tol, boundaries_only=True),
            "outer": m.facets_satisfying(lambda x: np.abs(x[0] - RO) < tol, boundaries_only=True),
            "bottom": m.facets_satisfying(lambda x: np.abs(x[1]) < tol, boundaries_only=True),
            "top": m.facets_satisfying(lambda x: np.abs(x[1] - HEIGHT) < tol, boundaries_only=True)}
    return m.with_boundaries(tags)


def solve_annulus(n, order, ref=None, solver="superlu"):
    """One level: FEM on n radial cells; errors against ``ref`` (a solve_bvp solution) if given."""
    t0 = time.perf_counter()
    mech = GelMechanics(annulus_mesh(n), GEL, F0=free_stretch(T0), kind="axisymmetric", order=order,
                        bcs={"inner": ("component", 0, 0.0), "bottom": "roller", "top": "roller"},
                        T_ref=T0, solver=solver)
    iters, res = 0, None
    for _, res in sweep(mech, [T_ANNULUS], start=T0, dT0=5.0, dT_max=20.0, dT_min=1e-3):
        iters += res.iterations
    wall = time.perf_counter() - t0
    # Gauss points of each radial element, at mid-height
    g, w = np.polynomial.legendre.leggauss(5)
    edges = np.linspace(RI, RO, n + 1)
    R = (0.5 * (edges[:-1, None] + edges[1:, None]) + 0.5 * np.diff(edges)[:, None] * g).ravel()
    W = (0.5 * np.diff(edges)[:, None] * w).ravel()
    pts = np.column_stack([np.append(R, RO), np.full(R.size + 1, 0.5 * HEIGHT)])
    uh = mech.probes(pts)(res.u)
    row = {"n": n, "h": (RO - RI) / n, "dofs": int(mech.ndofs), "u_outer": float(uh[-1, 0]),
           "uz_max": float(np.max(np.abs(uh[:, 1]))), "wall_time_s": wall, "newton_total": iters,
           "error": float("nan"), "error_L2": float("nan")}
    if ref is not None:
        u = ref.sol(R)[0]
        uo = float(ref.sol(RO)[0])
        row["error"] = abs(row["u_outer"] - uo) / abs(uo)
        row["error_L2"] = float(np.sqrt(np.sum(W * R * (uh[:-1, 0] - u) ** 2) / np.sum(W * R * u**2)))
    return row


def solve_block(n, order):
    t0 = time.perf_counter()
    mech = GelMechanics(box([1.0, 0.5], [2 * n, n]), GEL, F0=free_stretch(T0), kind="plane_strain",
                        order=order, bcs={"xmin": "symmetry", "ymin": "fixed"}, T_ref=T0)
    iters = 0
    for _, res in sweep(mech, [T_BLOCK], start=T0, dT0=5.0, dT_max=20.0, dT_min=1e-3):
        iters += res.iterations
    wall = time.perf_counter() - t0
    corner = mech.probes([[1.0, 0.5]])(res.u)[0]
    return {"n": n, "h": 1.0 / (2 * n), "dofs": int(mech.ndofs), "u_outer": float(corner[0]),
            "wall_time_s": wall, "newton_total": iters, "volume_ratio": mech.volume_ratio(res.u)}


def _richardson(q):
    """Extrapolated limit and order from three levels with ratio 2."""
    d1, d2 = q[-2] - q[-3], q[-1] - q[-2]
    p = math.log2(abs(d1 / d2))
    return q[-1] + d2 / (2.0**p - 1.0), p


def rates(errors):
    """Observed orders between consecutive levels (refinement ratio 2)."""
    return [math.log2(errors[k] / errors[k + 1]) for k in range(len(errors) - 1)]


def annulus_rows(levels, ref):
    rows = []
    for order, ns in levels.items():
        for n in ns:
            r = solve_annulus(n, order, ref)
            rows.append({k: r.get(k) for k in KEYS} | {"series": f"Q{order}", "case": "annulus (smooth)",
                                                        "order": order, "uz_max": r["uz_max"]})
    return rows


def q2_beats_q1(rows, key="error_L2"):
    """Each Q2 level is more accurate than the coarsest Q1 level with at least as many dofs."""
    q1 = sorted((r for r in rows if r["series"] == "Q1"), key=lambda q: q["dofs"])
    checks = [r[key] < next(q[key] for q in q1 if q["dofs"] >= r["dofs"])
              for r in rows if r["series"] == "Q2" and q1 and q1[-1]["dofs"] >= r["dofs"]]
    return bool(checks) and all(checks)


def run(out: Path, quick: bool = False) -> Report:
    t0 = time.perf_counter()
    ref = radial_reference(tol=1e-10, nodes=2001)
    ref_t = time.perf_counter() - t0
    coarse = radial_reference(tol=1e-8, nodes=501)
    ref_self = abs(float(coarse.sol(RO)[0] - ref.sol(RO)[0]))
    uo = float(ref.sol(RO)[0])
    levels = {1: [4, 8, 16, 32] if quick else [4, 8, 16, 32, 64, 128],
              2: [2, 4, 8, 16] if quick else [2, 4, 8, 16, 32, 64]}
    rows = annulus_rows(levels, ref)
    obs = {}
    for o in levels:
        e = [r["error"] for r in rows if r["series"] == f"Q{o}"]
        e2 = [r["error_L2"] for r in rows if r["series"] == f"Q{o}"]
        obs[o] = (rates(e), rates(e2))
    for r in rows:
        r.pop("uz_max")

    # singular bonded block, against its own Richardson reference
    blevels = {1: [2, 4, 8, 16] if quick else [4, 8, 16, 32, 64], 2: [1, 2, 4, 8] if quick else [2, 4, 8, 16, 32]}
    bruns = {o: [solve_block(n, o) for n in ns] for o, ns in blevels.items()}
    bref, bp = _richardson([r["u_outer"] for r in bruns[2]])
    brates = {}
    for o, rs in bruns.items():
        e = [abs(r["u_outer"] - bref) / abs(bref) for r in rs]
        brates[o] = rates(e[:-1])
        for r, err in zip(rs, e):
            rows.append({"series": f"singular block Q{o}", "case": "bonded block (singular corner)",
                         "order": o, "n": r["n"], "h": r["h"], "dofs": r["dofs"], "error": err,
                         "error_L2": float("nan"), "u_outer": r["u_outer"], "wall_time_s": r["wall_time_s"],
                         "newton_total": r["newton_total"]})

    def fmt(xs):
        return ", ".join(f"{x:.2f}" for x in xs)
    stress_check = _check_stresses()
    summary = (
        f"Annulus R = {RI}..{RO} (axisymmetric, inner wall held in r, rollers top/bottom), 303 K -> {T_ANNULUS} K. "
        f"Reference: 1-D radial BVP (solve_bvp, tol 1e-10, {ref.x.size} nodes, {ref_t:.2f} s), "
        f"u_r(R_o) = {uo:.14g} (vs tol 1e-8 on 501 initial nodes: {ref_self:.1e}; "
        f"written-out stresses vs the library's: "
        f"{stress_check:.1e}). Observed rates, outer displacement: Q1 {fmt(obs[1][0])} (theory 2), "
        f"Q2 {fmt(obs[2][0])} (theory 4, nodal superconvergence); L2 of u_r: Q1 {fmt(obs[1][1])} (theory 2), "
        f"Q2 {fmt(obs[2][1])} (theory 3). "
        f"Singular bonded block (plane strain, 303 -> {T_BLOCK} K, Richardson reference of order {bp:.2f}): "
        f"corner-displacement rates Q1 {fmt(brates[1])}, Q2 {fmt(brates[2])} (finest level left out) - capped by "
        "the corner, not a convergence reference" + (" (quick: levels too coarse to show the cap)." if quick else "."))
    # Acceptance (annulus only): the coarse Q1 rates within 0.3 of 2 in both norms, Q2 L2 rates
    # above 2.5 while above the reference floor, and Q2 more accurate than Q1 at equal dofs.
    ok = all(abs(r - 2.0) < 0.3 for r in obs[1][0][:3] + obs[1][1][:3])
    ok = ok and all(r > 2.5 for r in obs[2][1][:3])
    ok = ok and q2_beats_q1(rows)
    ok = ok and stress_check < 1e-12
    return Report(NAME, rows, summary, bool(ok))
