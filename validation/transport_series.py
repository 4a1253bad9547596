"""Heat operator against the analytic series: slab (1-D) and cube (product of three 1-D).

A slab 0 < x < 1 insulated at x = 0 and held at T_b at x = 1 from a uniform T_0 has
(T - T_b)/(T_0 - T_b) = S(x, t) = sum_n 2 (-1)^n / l_n cos(l_n x) exp(-alpha l_n^2 t),
l_n = (n + 1/2) pi.  The eighth of a cube with symmetry planes at x, y, z = 0 and the
bath on the three max faces has S(x) S(y) S(z).  Constant properties (k_s constant,
J = 2, J' = 1, C'^{-1} = 1) make the operator linear; alpha = k_m / (rho_m c_m D).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

NAME = "transport_series"
DESCRIPTION = "heat operator vs 1-D series (slab) and product series (cube): error vs run time, mesh and dt refinement"

T0, TB = 303.0, 283.0
GEL_D = 1.2e-8
J_CONST = 2.0
T_END = 0.02


def phases():
    """Water-and-PNIPAM with a temperature-independent solvent conductivity (0.6 W/m/K)."""
    from splitgel.material.thermal import ThermalPhases

    return ThermalPhases(ks2=0.0, ks1=0.0, ks0=0.6)


def alpha_bar():
    """Nondimensional thermal diffusivity k_m / (rho_m c_m D) of the constant-property gel."""
    ph = phases()
    phi = 1.0 / J_CONST
    return float(ph.conductivity(phi, 300.0) / ph.volumetric_heat_capacity(phi) / GEL_D)


def slab_series(x, t, alpha, terms=400):
    """(T - T_b)/(T_0 - T_b) in the slab, insulated at 0, bath at 1."""
    x = np.asarray(x, dtype=float)
    n = np.arange(terms)
    lam = (n + 0.5) * np.pi
    coef = 2.0 * (-1.0) ** n / lam * np.exp(-alpha * lam**2 * t)
    return np.cos(np.multiply.outer(x, lam)) @ coef


def _mesh(n, dim):
    import skfem

    if dim == 1:
        m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, n + 1), np.array([0.0, 1.0 / n]))
        return m.with_boundaries({"xmax": lambda x: np.isclose(x[0], 1)})
    m = skfem.MeshHex.init_tensor(*[np.linspace(0, 1, n + 1)] * 3)
    return m.with_boundaries({f"{c}max": lambda x, d=d: np.isclose(x[d], 1)
                              for d, c in enumerate("xyz")})


def run_case(n, nt, dim=1, solver="lu", t_end=T_END, engine="scipy"):
    """March the heat operator ``nt`` equal steps to ``t_end``; return (max error K, wall s).

    ``dim=1``: slab (one row of quads); ``dim=3``: eighth cube of n^3 hexes; ``engine``
    the transport engine.
    """
    from splitgel.transport import HeatTransport

    m = _mesh(n, dim)
    bath = ["xmax"] if dim == 1 else ["xmax", "ymax", "zmax"]
    t0 = time.perf_counter()
    h = HeatTransport(m, GEL_D, phases(), bath, TB, solver=solver, engine=engine)
    nc = h.view.ncells
    J, Jp = np.full(nc, J_CONST), np.ones(nc)
    dt = t_end / nt
    T = np.full(nc, T0)
    for _ in range(nt):
        T, _ = h.solve(dt, T, J, Jp, 1.0)
    wall = time.perf_counter() - t0
    c = np.asarray(h.view.fv.cellCenters)
    a = alpha_bar()
    S = slab_series(c[0], t_end, a)
    if dim == 3:
        S = S * slab_series(c[1], t_end, a) * slab_series(c[2], t_end, a)
    exact = TB + (T0 - TB) * S
    return float(np.max(np.abs(T - exact))), wall


def run(out: Path, quick: bool = False):
    from splitgel.report import Report

    rows = []
    slab_ns = (10, 20, 40) if quick else (10, 20, 40, 80)
    cube_ns = (4, 8) if quick else (4, 8, 16)
    for dim, ns, label in ((1, slab_ns, "slab"), (3, cube_ns, "cube")):
        for n in ns:
            nt = max(2, n * n // 8)  # dt ~ h^2: both error sources shrink at second order
            e, w = run_case(n, nt, dim)
            rows.append({"series": f"{label} h,dt^1/2 refined", "n": n, "steps": nt,
                         "error": e, "wall_time_s": w})
        n_fine = ns[-1]
        for nt in ((4, 8, 16) if quick else (4, 8, 16, 32)):
            e, w = run_case(n_fine, nt, dim)
            rows.append({"series": f"{label} dt refined (n={n_fine})", "n": n_fine, "steps": nt,
                         "error": e, "wall_time_s": w})
    rates = {}
    for s in {r["series"] for r in rows}:
        rs = [r for r in rows if r["series"] == s]
        key = "n" if "h," in s else "steps"
        e = np.array([r["error"] for r in rs])
        k = np.array([r[key] for r in rs], dtype=float)
        rates[s] = np.log(e[:-1] / e[1:]) / np.log(k[1:] / k[:-1])
    ok = all(np.all(np.diff([r["error"] for r in rows if r["series"] == s]) < 0) for s in rates)
    ok = ok and all(abs(rates[s][-1] - 2.0) < 0.3 for s in rates if "h," in s)
    summary = (f"Implicit-Euler two-point-flux heat vs series (alpha_bar = {alpha_bar():.3f}, t = {T_END:g}, "
               "303 -> 283 K). "
               + "Observed rates: " + "; ".join(f"{s}: {np.round(r, 2).tolist()}" for s, r in sorted(rates.items()))
               + ". Mesh+dt (dt ~ h^2) refinement should give 2, dt alone tends to 1 until the "
               "spatial error floor.")
    return Report(NAME, rows, summary, bool(ok))


if __name__ == "__main__":
    import sys

    print(run(Path("."), quick="--quick" in sys.argv).summary)
