"""Patch test: homogeneous equilibria on distorted meshes, every kind and order.

A linear displacement field is in every element space used, so the finite-element
solution of a homogeneous state must be exact up to the Newton tolerance, however
distorted the mesh.  References solve docs/model.md section 5 with brentq.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from splitgel.material import law
from splitgel.material.params import Gel
from splitgel.mechanics import GelMechanics
from splitgel.mesh import axisym_disk, box, distort
from splitgel.report import Report

NAME = "static_patch"
DESCRIPTION = "homogeneous states on distorted meshes (3d, plane strain, axisymmetric; Q1, Q2) vs analytic"

GEL = Gel(Nv=0.01)
T = 288.0


def _free(T):
    def f(J):
        return GEL.Nv / J * (J ** (2 / 3) - 1) + law.m1(J, T, GEL)
    return brentq(f, 1.0 + 1e-9, 1e3, xtol=1e-15, rtol=1e-15) ** (1 / 3)


def _uniaxial(T, lam0):
    def f(l):
        return GEL.Nv / (l * l * lam0) * (l * l - 1) + law.m1(l * l * lam0, T, GEL)
    return brentq(f, np.sqrt((1.0 + 1e-9) / lam0), 1e3, xtol=1e-15, rtol=1e-15)


def _cases(quick):
    sizes3 = [2, 4] if quick else [2, 4, 6]
    sizes2 = [3, 6] if quick else [3, 6, 12]
    sym3 = {"xmin": "symmetry", "ymin": "symmetry", "zmin": "symmetry"}
    for n in sizes3:
        yield "3d free", "3d", distort(box([1, 1, 1], n), 0.25, n), sym3, (2.1, 2.3, 2.5), ("free",)
        yield "3d uniaxial lam0=2", "3d", distort(box([1, 1, 1], n), 0.25, n), \
            {**sym3, "zmax": ("stretch", 2, 2.0)}, (2.3, 2.3, 2.0), ("uniaxial", 2.0)
        yield "3d tet free", "3d", box([1, 1, 1], n, kind="tet"), sym3, (2.1, 2.3, 2.5), ("free",)
    for n in sizes2:
        yield "plane strain", "plane_strain", distort(box([1, 1], n), 0.25, n), \
            {"xmin": "symmetry", "ymin": "symmetry"}, (2.1, 2.3, 2.5), ("uniaxial", 2.5)
        yield "axisymmetric", "axisymmetric", distort(axisym_disk(1.0, 0.5, [n, n]), 0.25, n), \
            {"bottom": "symmetry"}, (2.1, 2.3, 2.1), ("free",)


def run(out: Path, quick: bool = False) -> Report:
    rows = []
    for label, kind, mesh, bcs, F0, ref in _cases(quick):
        for order in (1, 2):
            t0 = time.perf_counter()
            mech = GelMechanics(mesh, GEL, F0=F0, kind=kind, order=order, bcs=bcs)
            res = mech.solve(mu=0.0, T=T)
            wall = time.perf_counter() - t0
            F = mech.quadrature_F(res.u)
            if ref[0] == "free":
                exact = np.full(3, _free(T))
            else:
                l = _uniaxial(T, ref[1])
                exact = np.array([l, l, ref[1]])
            err = max(float(np.max(np.abs(F[k, k] / exact[k] - 1.0))) for k in range(3))
            err = max(err, float(np.max(np.abs(F[0, 1]))))
            rows.append({"series": f"{label} Q{order}", "kind": kind, "order": order,
                         "elements": mesh.t.shape[1], "dofs": int(mech.ndofs), "converged": res.converged,
                         "iterations": res.iterations, "error": err, "wall_time_s": wall})
    worst = max(r["error"] for r in rows)
    ok = all(r["converged"] for r in rows) and worst < 1e-8
    summary = (f"{len(rows)} homogeneous solves on distorted meshes (node jitter 25% of h), all kinds "
               f"and orders; worst relative stretch error {worst:.2e} (criterion 1e-8), "
               f"Newton iterations {min(r['iterations'] for r in rows)}-{max(r['iterations'] for r in rows)}.")
    return Report(NAME, rows, summary, ok)
