"""Fig. 3: free swelling J against T (analytic, both stable branches and the unstable one).

Checks Eq. 54 of the paper, ``mu = Nv/J (J^(2/3) - 1) + m1(J, T) = 0`` for the B03 gel
(Nv = 0.01, PNIPAM chi), traced as the explicit curve ``T(J) = (mu - a(J))/b(J)``
(docs/model.md section 5): stable where ``dmu/dJ|_T > 0``, folds where ``dT/dJ = 0``.
Expected: stretch 2.200703 at 303 K, 3.067311 at 283 K; folds (J, T) =
(1.758277, 304.7377 K) and (4.055781, 305.8051 K).  The paper's FEM (and splitgel's
parameter stepping) stops at these folds; drawn over the analytic curve is the whole
S-curve traced by splitgel's FEM with pseudo-arc-length continuation (a 1^3 symmetric
block, exact for the homogeneous state) from 300 K on the swollen branch, through both
folds and back along the unstable branch, to 310 K on the collapsed one
(``fem_overlays.fem_arclength``); ``|T - T(J)|`` along it is reported.
"""

from __future__ import annotations

from pathlib import Path

from splitgel.equilibrium import free_swelling
from splitgel.equilibrium.plot import draw, new_figure, save
from splitgel.material import Gel

T_LO, T_HI = 280.0, 312.0


def main(out_dir, fem=True) -> dict:
    """Write ``fig3_free_swelling.png`` into ``out_dir``; return the key numbers.

    With ``fem`` the FEM arc-length path is drawn too, and ``fem_arclength`` (its folds,
    ``max_abs_T_err`` in K, ``steps``, ``seconds``) is returned.
    """
    gel = Gel.preset("B03")
    eq = free_swelling(gel)
    fig, ax = new_figure()
    folds = draw(ax, eq, T_LO, T_HI, y="J", label="Eq. 54, Nv = 0.01")
    arc = None
    if fem:
        from fem_overlays import draw_arclength, fem_arclength

        arc = fem_arclength(gel, "free", 300.0, 310.0)
        draw_arclength(ax, arc, label=f"FEM, arc length (max |T - T(J)| = {arc['max_abs_T_err']:.0e} K)",
                       color="k")
    for T, J in folds:
        ax.annotate(f"({J:.4f}, {T:.3f} K)", (T, J), textcoords="offset points", xytext=(-95, 0),
                    fontsize=8)
    ax.set_yscale("log")
    ax.set_xlabel("T (K)")
    ax.set_ylabel("swelling ratio J")
    ax.set_title("Fig. 3: free swelling (solid stable, dashed unstable, o turning points, "
                 "dots FEM)", fontsize=9)
    ax.legend(fontsize=8)
    path = save(fig, Path(out_dir) / "fig3_free_swelling.png")
    out = {
        "png": str(path),
        "stretch_303": eq.state(303.0).stretch,
        "stretch_283": eq.state(283.0).stretch,
        "turning_points": [(tp.J, tp.T) for tp in eq.turning_points() if T_LO <= tp.T <= T_HI],
    }
    if arc is not None:
        out["fem_arclength"] = {k: v for k, v in arc.items() if k != "points"}
    return out


if __name__ == "__main__":
    import sys

    res = main(sys.argv[1] if len(sys.argv) > 1 else "figures")
    for k, v in res.items():
        print(f"{k}: {v}")
