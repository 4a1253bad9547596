"""Fig. 5: axial stress s33 of the uniaxially constrained gel, normalised by kT0/nu.

Checks Eq. 60, ``s33 = Nv/(lam0 l^2) (lam0^2 - l^2)`` in units of kT/nu at the state's
T, on the Eq. 56 equilibrium (Nv = 0.01).  The paper plots it in units of kT0/nu with
T0 = 300 K, i.e. ``s33 * T / T0``.  Expected (kT/nu): lam0 = 1 at 283 K, -0.009366
(compressive: the swelling gel pushes on the clamps); lam0 = 2 at 310 K, +0.024896
(tensile: the collapsed gel pulls).  All branches drawn; s33 jumps at the transition.
"""

from __future__ import annotations

from pathlib import Path

from splitgel.equilibrium import uniaxial
from splitgel.equilibrium.plot import draw, new_figure, save
from splitgel.material import Gel

T0 = 300.0
T_LO, T_HI = 280.0, 312.0


def to_kT0(T, s):
    """Convert a stress in kT/nu at temperature T to kT0/nu."""
    return s * T / T0


def main(out_dir) -> dict:
    """Write ``fig5_s33.png``; return s33 in kT0/nu at the checked states."""
    gel = Gel.preset("B03")
    fig, ax = new_figure()
    res = {}
    for lam0, T_check in ((1.0, 283.0), (2.0, 310.0)):
        eq = uniaxial(gel, lam0)
        draw(ax, eq, T_LO, T_HI, y="s33", label=f"lam0 = {lam0:g}", scale=to_kT0)
        s = eq.state(T_check)
        res[f"lam0={lam0:g}"] = {"T": T_check, "s33_kT_nu": s.extra["s33"],
                                 "s33_kT0_nu": float(to_kT0(T_check, s.extra["s33"]))}
    ax.axhline(0.0, color="0.7", lw=0.8)
    ax.set_xlabel("T (K)")
    ax.set_ylabel("s33 (kT0/nu), T0 = 300 K")
    ax.set_title("Fig. 5: s33 under uniaxial constraint (solid stable, dashed unstable)", fontsize=9)
    ax.legend(fontsize=8)
    res["png"] = str(save(fig, Path(out_dir) / "fig5_s33.png"))
    return res


if __name__ == "__main__":
    import sys

    for k, v in main(sys.argv[1] if len(sys.argv) > 1 else "figures").items():
        print(f"{k}: {v}")
