"""Manufactured-solution convergence of the solvent operator on quads and hexes.

Steady ``Div(Mbar Grad mu) = f`` with ``mu = prod sin(pi x_i)`` (zero on the whole
boundary = bath), ``Mbar = (1 + x0/2) K``, ``K = 1`` (scalar) or a full SPD tensor with
off-diagonals (tangential flux swept to convergence).  Mbar is fed through the public
``SolventTransport.solve`` exactly as the coupling driver would: J = 2 and
``C'^{-1} = 2 Mbar / J'``, cap = 0, so the step's J' change balances the divergence.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

NAME = "transport_mms"
DESCRIPTION = ("solvent operator manufactured solutions: L2 error rate and error vs run time (quad/hex, "
               "scalar/tensor), on the scipy and the fipy engine")

K0 = np.array([[2.0, 0.5, 0.3], [0.5, 1.0, 0.2], [0.3, 0.2, 1.5]])


def box(n, dim):
    """Unit square/cube of n^dim quads/hexes with xmin..zmax boundaries."""
    import skfem

    m = (skfem.MeshQuad if dim == 2 else skfem.MeshHex).init_tensor(*[np.linspace(0, 1, n + 1)] * dim)
    bnd = {}
    for d, c in enumerate("xyz"[:dim]):
        bnd[f"{c}min"] = lambda x, d=d: np.isclose(x[d], 0)
        bnd[f"{c}max"] = lambda x, d=d: np.isclose(x[d], 1)
    return m.with_boundaries(bnd)


def skewed(level, dim, h=0.2):
    """Unit square/cube of unstructured Gmsh quads (3-D: extruded to hexes), refined ``level`` times.

    Recombined Delaunay quads of size ``h`` are not orthogonal (about 25 degrees at most
    between a face's normal and its cell-centre line), unlike :func:`box`.  Each uniform
    refinement splits every cell in 2^dim, which keeps those angles: the family tests
    consistency on skewed cells, not only on meshes that become orthogonal as they are
    refined.  The whole boundary is "all".  Needs the gmsh wheel.
    """
    import tempfile

    import gmsh

    from splitgel.mesh import load

    with tempfile.TemporaryDirectory() as tmp:
        path = f"{tmp}/skewed.msh"
        gmsh.initialize()
        try:
            gmsh.option.setNumber("General.Terminal", 0)
            gmsh.model.add("skewed")
            occ = gmsh.model.occ
            s = occ.addRectangle(0, 0, 0, 1, 1)
            if dim == 3:
                occ.extrude([(2, s)], 0, 0, 1, numElements=[max(1, round(1 / h))], recombine=True)
            occ.synchronize()
            gmsh.option.setNumber("Mesh.RecombineAll", 1)
            gmsh.option.setNumber("Mesh.MeshSizeMax", h)
            gmsh.model.addPhysicalGroup(dim, [e for _, e in gmsh.model.getEntities(dim)], name="body")
            gmsh.model.mesh.generate(dim)
            for _ in range(level):
                gmsh.model.mesh.refine()
            gmsh.write(path)
        finally:
            gmsh.finalize()
        m = load(path)
    return m.with_boundaries({"all": m.boundary_facets()})


def mms_error(n, dim, tensor, solver="lu", mesh=None, nonorthogonal=False, engine="scipy"):
    """L2 (volume-weighted, cell-centre) error of the manufactured solution; and the info.

    ``mesh`` (any unit square/cube quad/hex mesh whose boundaries cover its boundary)
    replaces the n^dim :func:`box`; ``nonorthogonal`` switches the transport's
    non-orthogonal correction on; ``engine`` is the transport engine.
    """
    from splitgel.transport import SolventTransport

    m = box(n, dim) if mesh is None else mesh
    st = SolventTransport(m, list(m.boundaries), 0.0, J0=1.0, solver=solver, nonorthogonal=nonorthogonal,
                          engine=engine)
    x = np.asarray(st.view.fv.cellCenters)
    K = K0[:dim, :dim] if tensor else np.eye(dim)
    s, c = np.sin(np.pi * x), np.cos(np.pi * x)
    u = np.prod(s, axis=0)
    g = np.array([np.pi * c[i] * np.prod(np.delete(s, i, 0), axis=0) for i in range(dim)])
    H = np.empty((dim, dim) + u.shape)
    for i in range(dim):
        for j in range(dim):
            H[i, j] = (-np.pi**2 * u) if i == j else (np.pi**2 * c[i] * c[j] *
                                                      np.prod(np.delete(s, [i, j], 0), axis=0))
    w = 1 + 0.5 * x[0]
    div = w * np.einsum("ij,ij...->...", K, H) + 0.5 * (K[0] @ g)
    nc = st.view.ncells
    dt = 1e-3
    Jp = 1.0 + dt * div
    Cinv = 2.0 * K[:, :, None] * (w / Jp)[None, None, :]
    mu, info = st.solve(dt, mu_iter=np.zeros(nc), Jp_iter=Jp, Jp_old=np.ones(nc), J=np.full(nc, 2.0),
                        Cinv_p=Cinv, cap=np.zeros(nc))
    V = st.cell_measure
    return float(np.sqrt(np.sum(V * (mu - u) ** 2) / V.sum())), info


def run(out: Path, quick: bool = False):
    from splitgel.report import Report

    sizes = {2: (8, 16, 32) if quick else (8, 16, 32, 64, 128),
             3: (4, 8, 16) if quick else (4, 8, 16, 32)}
    rows, rates = [], {}
    for dim, ns in sizes.items():
        for tensor in (False, True):
            label = f"{'quad' if dim == 2 else 'hex'} {'tensor' if tensor else 'scalar'}"
            errs = []
            for n in ns:
                t0 = time.perf_counter()
                e, info = mms_error(n, dim, tensor)
                wall = time.perf_counter() - t0
                errs.append(e)
                rate = float(np.log2(errs[-2] / e)) if len(errs) > 1 else float("nan")
                rows.append({"series": label, "cells": n**dim, "error": e, "rate": rate,
                             "sweeps": info.sweeps, "wall_time_s": wall})
            rates[label] = np.log2(np.array(errs[:-1]) / errs[1:])
    ok = all(abs(r[-1] - 2.0) < 0.1 for r in rates.values())
    agree = _engine_series(rows, sizes)
    ok = ok and agree < 1e-8
    skew = _skewed_series(rows, 3 if quick else 5)
    summary = ("L2 error of the cell-centred solvent operator against manufactured solutions; "
               "observed rates (last refinement should be within 0.1 of 2): "
               + "; ".join(f"{k}: {np.round(v, 3).tolist()}" for k, v in rates.items())
               + ". The scipy engine solves the tensor case's tangential flux implicitly; the fipy engine "
               "(FiPy's own terms) sweeps it to 1e-12 as an explicit source: largest relative difference of "
               f"their errors {agree:.1e} (pass: < 1e-8). " + skew)
    return Report(NAME, rows, summary, bool(ok))


def _engine_series(rows, sizes) -> float:
    """Rows of the fipy engine on the three coarser sizes of each series; largest relative error difference."""
    worst = 0.0
    for dim, ns in sizes.items():
        for tensor in (False, True):
            label = f"{'quad' if dim == 2 else 'hex'} {'tensor' if tensor else 'scalar'} fipy engine"
            for n in ns[:3]:
                t0 = time.perf_counter()
                e, info = mms_error(n, dim, tensor, engine="fipy")
                ref = next(r["error"] for r in rows if r["cells"] == n**dim
                           and r["series"] == label.replace(" fipy engine", ""))
                worst = max(worst, abs(e - ref) / ref)
                rows.append({"series": label, "cells": n**dim, "error": e, "rate": float("nan"),
                             "sweeps": info.sweeps, "wall_time_s": time.perf_counter() - t0})
    return worst


def _skewed_series(rows, levels):
    """Rows and a sentence for the skewed Gmsh family, plain and corrected (report only)."""
    try:
        import gmsh  # noqa: F401
    except ImportError:
        return "Skewed meshes: skipped (no gmsh)."
    from splitgel.mesh.quality import nonorthogonality

    meshes = [skewed(level, 2) for level in range(levels)]
    angle = max(nonorthogonality(m).max() for m in meshes)
    out = []
    for corrected in (False, True):
        label = f"quad skewed {'corrected' if corrected else 'two-point'}"
        errs = []
        for m in meshes:
            t0 = time.perf_counter()
            e, info = mms_error(0, 2, False, mesh=m, nonorthogonal=corrected)
            errs.append(e)
            rows.append({"series": label, "cells": m.t.shape[1], "error": e,
                         "rate": float(np.log2(errs[-2] / e)) if len(errs) > 1 else float("nan"),
                         "sweeps": info.sweeps, "wall_time_s": time.perf_counter() - t0})
        out.append(f"{label}: errors {np.round(errs, 5).tolist()}")
    return f"Skewed Gmsh quads (up to {angle:.0f} deg, not part of the verdict): " + "; ".join(out) + "."


if __name__ == "__main__":
    import sys

    print(run(Path("."), quick="--quick" in sys.argv).summary)
