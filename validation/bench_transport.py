"""Time per transport step (solvent fixed-stress solve and heat step) on hex cubes.

Fields are those of the paper's cube right after the 303 -> 283 K jump: J of the 303 K
free-swelling state, mu = -0.0160537, bath on three faces.  "solvent" is one fixed-stress
solve with isotropic C'^{-1} (no tangential sweeps); "solvent sheared" adds a 10 % shear
to C'^{-1} (tangential sweeps); "heat" is one implicit-Euler step with its k_s(T) Picard loop.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

NAME = "bench_transport"
DESCRIPTION = "wall time per transport step, 16^3 and 32^3 hexes, engines scipy / fipy, solvers lu / gmres-lu"

SOLVERS = ("lu", "gmres-lu")
ENGINES = ("scipy", "fipy")


def _cube(n):
    import skfem

    m = skfem.MeshHex.init_tensor(*[np.linspace(0, 1, n + 1)] * 3)
    return m.with_boundaries({f"{c}max": lambda x, d=d: np.isclose(x[d], 1)
                              for d, c in enumerate("xyz")})


def _state():
    from splitgel.material import law
    from splitgel.material.params import Gel

    gel = Gel()
    J = 2.200703**3
    for _ in range(50):
        J = J - law.local_mu(J, 3.0, 0.0, 303.0, gel) * law.capacity(J, 3.0, 303.0, gel)
    mu = float(law.local_mu(J, 3.0, 0.0, 283.0, gel))
    return gel, float(J), mu


def time_solvent(n, solver, sheared=False, repeats=3, engine="scipy"):
    from splitgel.material import law
    from splitgel.transport import SolventTransport

    gel, J0, mu0 = _state()
    m = _cube(n)
    st = SolventTransport(m, ["xmax", "ymax", "zmax"], 0.0, J0=J0, solver=solver, tol=1e-10, engine=engine)
    nc = st.view.ncells
    J = np.full(nc, J0)
    Cinv = np.eye(3)[:, :, None] * np.ones(nc)
    if sheared:
        Cinv[0, 1] = Cinv[1, 0] = 0.1
    cap = law.capacity(J, 3.0, 283.0, gel)
    times, info = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        _, info = st.solve(1e-3, np.full(nc, mu0), np.ones(nc), np.ones(nc), J, Cinv, cap)
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), info


def time_heat(n, solver, repeats=3, engine="scipy"):
    from splitgel.material.thermal import WATER_AND_PNIPAM
    from splitgel.transport import HeatTransport

    _, J0, _ = _state()
    m = _cube(n)
    h = HeatTransport(m, 1.2e-8, WATER_AND_PNIPAM, ["xmax", "ymax", "zmax"], 283.0,
                      solver=solver, tol=1e-10, engine=engine)
    nc = h.view.ncells
    times, info = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        _, info = h.solve(1e-3, np.full(nc, 303.0), np.full(nc, J0), np.ones(nc), 1.0)
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), info


def run(out: Path, quick: bool = False):
    from splitgel.report import Report

    sizes = (16,) if quick else (16, 32)
    rows = []
    for n in sizes:
        for engine in ENGINES:
            for solver in SOLVERS:
                for op in ("solvent", "solvent sheared", "heat"):
                    if op == "heat":
                        t, info = time_heat(n, solver, repeats=1 if n > 16 else 3, engine=engine)
                    else:
                        t, info = time_solvent(n, solver, sheared=(op == "solvent sheared"),
                                               repeats=1 if n > 16 else 3, engine=engine)
                    rows.append({"cells": n**3, "operator": op, "engine": engine, "solver": solver,
                                 "time_per_step_s": t, "sweeps": info.sweeps,
                                 "picard": getattr(info, "picard", 1),
                                 "linear_iterations": info.linear_iterations})
    best = {}
    for r in rows:
        k = (r["cells"], r["operator"])
        if k not in best or r["time_per_step_s"] < best[k]["time_per_step_s"]:
            best[k] = r
    summary = ("Median wall time of one transport step (tolerance 1e-10 on the RHS norm; gmres-lu keeps "
               "the LU of the first repeat, as it does between solves). Fastest: "
               + "; ".join(f"{c} cells {op}: {r['engine']} {r['solver']} {r['time_per_step_s']:.3f} s"
                           for (c, op), r in sorted(best.items())) + ".")
    return Report(NAME, rows, summary, True)


if __name__ == "__main__":
    import sys

    rep = run(Path("."), quick="--quick" in sys.argv)
    print(rep.summary)
    for r in rep.rows:
        print(r)
