"""Negative eigenvalues of the drained tangent on the free-swelling middle branch, per mesh.

On the free-swelling curve (Nv = 0.01, PNIPAM chi, mu = 0) the homogeneous state is
unstable between the folds, where the drained bulk modulus K < 0 (the spinodal of
docs/model.md): one negative eigenvalue, the homogeneous mode, whatever the mesh.  Short
waves in the bulk need the longitudinal modulus K + 4G/3 < 0 as well; then the number
of negative eigenvalues of ``K phi = lambda M phi`` grows as the mesh is refined and
lambda_min falls like 1/h^2.

The moduli come from the analytic curves, up to one positive factor: ``K ~ dmu/dJ`` of
free swelling, ``K + 4G/3 ~ dmu/dJ`` of the layer held at ``lam0 = J^(1/3)`` (uniaxial
strain from the free state), hence ``K + G/3 ~ (3 K' + L')/4``.  The FEM block is the
symmetric eighth of a free cube (three free faces, their edges and corner), Q1 hexes,
drawn in the free state at each J.  Measured (``main``): the count grows with the mesh
inside K + 4G/3 < 0 (J = 1.83-2.95), and also on a cube with free faces outside it, up to
J of about 3.9: free surfaces are unstable earlier than the bulk (the Rayleigh speed of a
half-space vanishes at K + G/3 = 0, here at J = 1.773 and 3.677, and edges earlier still).
Only near the folds (J = 4.0 and 1.76) is the homogeneous mode the only negative one.
"""

from __future__ import annotations

from pathlib import Path

from scipy.optimize import brentq

from splitgel.equilibrium import free_swelling, layer
from splitgel.material import Gel
from splitgel.mechanics import GelMechanics
from splitgel.mechanics.stability import lowest_eigenvalues, mass_matrix
from splitgel.mesh import box

JS = (4.0, 3.9, 3.6, 3.2, 2.9, 2.5, 2.0, 1.85, 1.78)
CELLS = (1, 2, 3, 4)


def moduli(gel, J):
    """``(K, K + 4G/3, K + G/3)`` up to one positive factor, on the free-swelling curve at J."""
    eq = free_swelling(gel)
    T = float(eq.temperature(J))
    k = float(eq.dmu_dJ(J, T))
    lng = float(layer(gel, J ** (1.0 / 3.0)).dmu_dJ(J, T))
    return k, lng, (3.0 * k + lng) / 4.0


def edges(gel):
    """J where K + 4G/3 and K + G/3 change sign on the middle branch."""
    tp = sorted(t.J for t in free_swelling(gel).turning_points() if t.T > 250.0)
    lo, hi = tp[0] + 1e-6, tp[1] - 1e-6
    mid = 2.5
    out = {}
    for name, i in (("K+4G/3", 1), ("K+G/3", 2)):
        def f(J, i=i):
            return moduli(gel, J)[i]
        out[name] = (brentq(f, lo, mid), brentq(f, mid, hi))
    return out


def table(gel=None, Js=JS, cells=CELLS):
    """Rows ``J, T, K, K+4G/3, K+G/3, {cells: (negative count, lambda_min)}``."""
    gel = gel or Gel.preset("B03")
    eq = free_swelling(gel)
    rows = []
    for J in Js:
        T = float(eq.temperature(J))
        per = {}
        for n in cells:
            mech = GelMechanics(box((1.0, 1.0, 1.0), (n,) * 3), gel, F0=J ** (1.0 / 3.0), T_ref=T,
                                bcs={"xmin": "symmetry", "ymin": "symmetry", "zmin": "symmetry"})
            r = mech.solve(mu=0.0, T=T)
            w, _, neg = lowest_eigenvalues(mech.tangent(r.u, 0.0, T), mass_matrix(mech), mech.free, 1)
            per[n] = (neg, float(w[0]))
        rows.append({"J": J, "T": T, "moduli": moduli(gel, J), "fem": per})
    return rows


def main(out_dir) -> dict:
    """Write ``stability_band.md`` into ``out_dir``; return the rows and the band edges."""
    gel = Gel.preset("B03")
    rows, ed = table(gel), edges(gel)
    lines = ["# Negative eigenvalues on the free-swelling middle branch (Nv = 0.01, Q1, free cube eighth)", "",
             f"K + 4G/3 < 0 for J in ({ed['K+4G/3'][0]:.4f}, {ed['K+4G/3'][1]:.4f}); "
             f"K + G/3 < 0 for J in ({ed['K+G/3'][0]:.4f}, {ed['K+G/3'][1]:.4f}).", "",
             "| J | T (K) | sign K, K+4G/3, K+G/3 | " + " | ".join(f"{n}^3: negative, lambda_min" for n in CELLS)
             + " |", "|---|---|---|" + "---|" * len(CELLS)]
    for r in rows:
        sg = ", ".join("-" if m < 0 else "+" for m in r["moduli"])
        cells = " | ".join(f"{r['fem'][n][0]}, {r['fem'][n][1]:.3g}" for n in CELLS)
        lines.append(f"| {r['J']:g} | {r['T']:.4f} | {sg} | {cells} |")
    path = Path(out_dir) / "stability_band.md"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return {"md": str(path), "edges": ed, "rows": rows}


if __name__ == "__main__":
    import sys

    res = main(sys.argv[1] if len(sys.argv) > 1 else "figures")
    print(Path(res["md"]).read_text())
