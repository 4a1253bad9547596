"""Fig. 4: swelling under a uniaxial constraint, lam0 = 1 and lam0 = 2 (all branches).

Checks Eq. 56, ``mu = Nv/J (l^2 - 1) + m1(J, T) = 0`` with ``J = l^2 lam0`` (l3 = lam0
held, lateral faces free), for Nv = 0.01.  Expected (docs/model.md section 5): lam0 = 1 at
283 K lateral stretch 3.972486; lam0 = 2 at 310 K lateral stretch 0.817915 (the network
is held stretched along 3 and contracts laterally below its dry size).  Both curves have
an unstable branch between two folds: UHYPER-style isotropic references cannot follow
them; the analytic curve can, and so does splitgel's FEM with pseudo-arc-length
continuation (``fem_overlays.fem_arclength``: a 1^3 block, from 300 K on the swollen
branch through both folds to 310 K), drawn over it.
"""

from __future__ import annotations

from pathlib import Path

from splitgel.equilibrium import uniaxial
from splitgel.equilibrium.plot import draw, new_figure, save
from splitgel.material import Gel

T_LO, T_HI = 280.0, 312.0
LAM0S = (1.0, 2.0)


def main(out_dir, fem=True) -> dict:
    """Write ``fig4_uniaxial.png`` (J and lateral stretch against T); return key numbers.

    With ``fem`` the FEM arc-length S-curves are drawn too and each case's entry gets
    ``fem_arclength`` (folds, ``max_abs_T_err`` in K, ``steps``, ``seconds``).
    """
    gel = Gel.preset("B03")
    fig, (axJ, axl) = new_figure(figsize=(10.0, 4.2), ncols=2)
    res = {}
    for lam0, T_check in zip(LAM0S, (283.0, 310.0)):
        eq = uniaxial(gel, lam0)
        draw(axJ, eq, T_LO, T_HI, y="J", label=f"lam0 = {lam0:g}")
        draw(axl, eq, T_LO, T_HI, y="lateral_stretch", label=f"lam0 = {lam0:g}")
        s = eq.state(T_check)
        res[f"lam0={lam0:g}"] = {
            "T": T_check, "lateral_stretch": s.extra["lateral_stretch"], "s33": s.extra["s33"],
            "turning_points": [(tp.J, tp.T) for tp in eq.turning_points() if T_LO <= tp.T <= T_HI],
        }
        if fem:
            from fem_overlays import draw_arclength, fem_arclength

            arc = fem_arclength(gel, "uniaxial", 300.0, 310.0, lam0=lam0)
            lab = f"FEM lam0 = {lam0:g} (max |T - T(J)| = {arc['max_abs_T_err']:.0e} K)"
            draw_arclength(axJ, arc, label=lab, color="k")
            draw_arclength(axl, arc, y="lateral", label=lab, color="k")
            res[f"lam0={lam0:g}"]["fem_arclength"] = {k: v for k, v in arc.items() if k != "points"}
    axJ.set_yscale("log")
    for ax, lab in ((axJ, "swelling ratio J"), (axl, "lateral stretch l1 = l2")):
        ax.set_xlabel("T (K)")
        ax.set_ylabel(lab)
        ax.legend(fontsize=8)
    fig.suptitle("Fig. 4: uniaxial constraint l3 = lam0 (solid stable, dashed unstable, o folds; "
                 "dots FEM arc length, diamonds its folds)",
                 fontsize=9)
    res["png"] = str(save(fig, Path(out_dir) / "fig4_uniaxial.png"))
    return res


if __name__ == "__main__":
    import sys

    for k, v in main(sys.argv[1] if len(sys.argv) > 1 else "figures").items():
        print(f"{k}: {v}")
