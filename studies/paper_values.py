"""The paper's quoted numbers for the cube example against its own Eq. 54.

The paper (section on the cube, 303 K -> 283 K, Nv = 0.01) quotes a 283 K equilibrium
stretch of 3.137 and an initial chemical-potential jump of -0.017.  Eq. 54,
``mu = Nv/J (J^(2/3) - 1) + m1(J, T) = 0`` with the PNIPAM chi, gives instead

- stretch 3.067311 at 283 K (the paper's 3.137 is the free-swelling stretch at
  T = 279.99 K, found here from the explicit ``T(J) = -a(J)/b(J)`` at J = 3.137^3);
- ``mu(J_303, 283 K) = -0.0160537`` for the unchanged 303 K gel (stretch 2.200703)
  put at 283 K.  mu is affine in T at fixed J, so the T at which the jump would be
  -0.017 is explicit too; it is reported, and it is not 280 K (there the jump is -0.0185),
  so the -0.017 is not explained by the same 280 K slip.

splitgel uses the equations, not the quoted numbers.
"""

from __future__ import annotations

from pathlib import Path

from splitgel.equilibrium import free_swelling
from splitgel.equilibrium.plot import new_figure, save
from splitgel.material import Gel


def table() -> list[dict]:
    """Rows ``quantity, paper, eq54, note`` comparing the paper to Eq. 54."""
    eq = free_swelling(Gel.preset("B03"))
    s303, s283 = eq.state(303.0), eq.state(283.0)
    T_3137 = float(eq.temperature(3.137**3))
    mu_jump = float(eq.mu_at(s303.J, 283.0))
    mu_280 = float(eq.mu_at(s303.J, 280.0))
    # mu(J_303, T) = a + T b is affine in T: solve for the T giving the paper's -0.017.
    slope = float(eq.mu_at(s303.J, 284.0) - eq.mu_at(s303.J, 283.0))
    T_017 = 283.0 + (-0.017 - mu_jump) / slope
    return [
        {"quantity": "free stretch at 303 K", "paper": None, "eq54": s303.stretch, "note": ""},
        {"quantity": "free stretch at 283 K", "paper": 3.137, "eq54": s283.stretch,
         "note": f"3.137 is the stretch at T = {T_3137:.4f} K"},
        {"quantity": "T where free stretch = 3.137 (K)", "paper": 283.0, "eq54": T_3137, "note": ""},
        {"quantity": "mu of the 303 K gel at 283 K", "paper": -0.017, "eq54": mu_jump,
         "note": f"at 280 K it would be {mu_280:.7f}; -0.017 needs T = {T_017:.3f} K"},
    ]


def main(out_dir) -> dict:
    """Write ``paper_values.png`` (the 283 K example on the curve); return the table."""
    rows = table()
    eq = free_swelling(Gel.preset("B03"))
    fig, ax = new_figure()
    for br in eq.branches(276.0, 306.0, 400):
        ax.plot(br.T, br.J ** (1 / 3), "-" if br.stable else "--", color="C0")
    ax.plot([283.0], [rows[1]["eq54"]], "o", color="C0", label=f"Eq. 54 at 283 K: {rows[1]['eq54']:.6f}")
    ax.plot([283.0], [3.137], "s", color="C3", label="paper at '283 K': 3.137")
    ax.plot([rows[2]["eq54"]], [3.137], "^", color="C3", label=f"3.137 on Eq. 54: {rows[2]['eq54']:.2f} K")
    ax.set_xlabel("T (K)")
    ax.set_ylabel("free-swelling stretch J^(1/3)")
    ax.set_title("The paper's 3.137 is the 280 K stretch", fontsize=9)
    ax.legend(fontsize=8)
    png = save(fig, Path(out_dir) / "paper_values.png")
    return {"png": str(png), "rows": rows}


if __name__ == "__main__":
    import sys

    res = main(sys.argv[1] if len(sys.argv) > 1 else "figures")
    print(f"{'quantity':36s} {'paper':>10s} {'Eq. 54':>12s}  note")
    for r in res["rows"]:
        paper = "" if r["paper"] is None else f"{r['paper']:.4g}"
        print(f"{r['quantity']:36s} {paper:>10s} {r['eq54']:12.7g}  {r['note']}")
