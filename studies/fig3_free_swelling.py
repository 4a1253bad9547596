"""Fig. 3: free swelling J against T (analytic, both stable branches and the unstable one).

Checks Eq. 54 of the paper, ``mu = Nv/J (J^(2/3) - 1) + m1(J, T) = 0`` for the B03 gel
(Nv = 0.01, PNIPAM chi), traced as the explicit curve ``T(J) = (mu - a(J))/b(J)``
(docs/model.md section 5): stable where ``dmu/dJ|_T > 0``, folds where ``dT/dJ = 0``.
Expected: stretch 2.200703 at 303 K, 3.067311 at 283 K; folds (J, T) =
(1.758277, 304.7377 K) and (4.055781, 305.8051 K).  The FEM loading from either end
(the paper's markers) stops at these folds; only the analytic curve is drawn here.
"""

from __future__ import annotations

from pathlib import Path

from splitgel.equilibrium import free_swelling
from splitgel.equilibrium.plot import draw, new_figure, save
from splitgel.material import Gel

T_LO, T_HI = 280.0, 312.0


def main(out_dir) -> dict:
    """Write ``fig3_free_swelling.png`` into ``out_dir``; return the key numbers."""
    eq = free_swelling(Gel.preset("B03"))
    fig, ax = new_figure()
    folds = draw(ax, eq, T_LO, T_HI, y="J", label="Eq. 54, Nv = 0.01")
    for T, J in folds:
        ax.annotate(f"({J:.4f}, {T:.3f} K)", (T, J), textcoords="offset points", xytext=(-95, 0),
                    fontsize=8)
    ax.set_yscale("log")
    ax.set_xlabel("T (K)")
    ax.set_ylabel("swelling ratio J")
    ax.set_title("Fig. 3: free swelling (solid stable, dashed unstable, o turning points)", fontsize=9)
    ax.legend(fontsize=8)
    path = save(fig, Path(out_dir) / "fig3_free_swelling.png")
    return {
        "png": str(path),
        "stretch_303": eq.state(303.0).stretch,
        "stretch_283": eq.state(283.0).stretch,
        "turning_points": [(tp.J, tp.T) for tp in eq.turning_points() if T_LO <= tp.T <= T_HI],
    }


if __name__ == "__main__":
    import sys

    res = main(sys.argv[1] if len(sys.argv) > 1 else "figures")
    for k, v in res.items():
        print(f"{k}: {v}")
