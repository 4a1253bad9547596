"""The axisymmetric transient, checked: splitgel's r-z long cylinder against the 1-D radial reference.

The scene is ``studies/dry_disk_B07.toml`` (or its B03 twin's gel) turned into a long cylinder by
overrides: an r-z rectangle ``[0, 1] x [0, 0.1]`` (``mesh.shape = "disk"``, kind
``axisymmetric``; the mesh radius 1 is the L of tbar, as in the reference), ``N x 1`` Q1
cells, rollers on ``bottom`` and ``top`` (u_z = 0, no flux), the bath on ``outer`` only.
Nothing then depends on z, so it is the 1-D radial problem with the axial stretch held at
its initial value that :mod:`cylinder_reference` solves independently.

Compared: t50 and t90 of the volume ratio (V over the mesh-state volume, history.csv's
``volume_ratio``), the times at which it has made 50 / 90 % of its change to the analytic
held-stretch end state (both curves measured the same way, log-t interpolation), against
the reference at 400 cells.  ``error`` = max(|err_t50|, |err_t90|).  Pass: every row's error
below 1 % (the issue's criterion), and the end state reached.

Series: (a) mesh, N = 10, 20, 40 (80 in the full plan) with ``solver.field_transfer =
"constant"`` as in the dry-disk scenes; (b) the default ``"linear"`` transfer; (c) a tighter
time tolerance (``time.rtol``) to separate the time-step error from the mesh error.
"""

from __future__ import annotations

import importlib
import sys
import tempfile
import time
from pathlib import Path

NAME = "cylinder_vs_reference"
DESCRIPTION = ("long cylinder (r-z, rollers top and bottom) swelling from the dry state: splitgel's t50/t90 of "
               "the volume ratio against the independent 1-D radial reference, mesh and time refinement")

ROOT = Path(__file__).resolve().parent.parent
SCENE = ROOT / "studies" / "dry_disk_B07.toml"
FRACTIONS = (0.5, 0.9)
REF_CELLS = 400
T_END = 1e4  # tbar: both gels are at their end state (reference: within 5e-9)

_ref_cache: dict = {}


def _sibling(name: str):
    """A module of this validation folder (the layer case's history tools, the radial reference)."""
    here = str(Path(__file__).resolve().parent)
    if here not in sys.path:
        sys.path.insert(0, here)
    return importlib.import_module(name)


def reference(gel: str, cells: int = REF_CELLS):
    """The 1-D reference history (cached per gel and grid)."""
    key = (gel, cells)
    if key not in _ref_cache:
        _ref_cache[key] = _sibling("cylinder_reference").swell(gel, cells=cells, t_end=T_END, rtol=1e-8)
    return _ref_cache[key]


def fraction_time(t, v, frac, v_final):
    """tbar at which ``v`` has made ``frac`` of its change 1 -> v_final (log-t interpolation); nan if never."""
    return _sibling("layer_vs_reference").fraction_time(t, v, frac, v_final)


def cylinder_overrides(gel: str, N: int, field_transfer: str = "constant", extra=()) -> list[str]:
    """The overrides that turn the dry-disk scene into the long cylinder of ``N x 1`` cells."""
    return [f'material.gel="{gel}"', "mesh.size=[1.0, 0.1]", f"mesh.cells=[{N}, 1]", 'bath.faces=["outer"]',
            'bc.bottom="roller"', 'bc.top="roller"', f'solver.field_transfer="{field_transfer}"',
            f"time.end={T_END}", "output.probes={}", "output.xdmf=false", "output.figures=false",
            "output.checkpoint_every=0"] + list(extra)


def run_case(gel: str, N: int, field_transfer: str = "constant", extra=(), workdir=None, series: str = "",
             ref_cells: int = REF_CELLS) -> dict:
    """Run one cylinder in-process and compare it with the reference; one report row."""
    import splitgel

    scene = splitgel.load_scene(SCENE, cylinder_overrides(gel, N, field_transfer, extra))
    tmp = None
    if workdir is None:
        tmp = tempfile.TemporaryDirectory()
        workdir = tmp.name
    out = Path(workdir) / f"cyl_{gel}_N{N}_{field_transfer}_{len(extra)}_{abs(hash(tuple(extra))) % 10**6}"
    t0 = time.perf_counter()
    result = splitgel.run(scene, out=out, quiet=True, overwrite=True)
    wall = time.perf_counter() - t0
    s, h = result.summary, result.history
    if tmp is not None:
        tmp.cleanup()
    ref = reference(gel, ref_cells)
    v_final = ref.final_ratio
    t, v = h["tbar"].to_numpy(), h["volume_ratio"].to_numpy()
    t_fem = [fraction_time(t, v, f, v_final) for f in FRACTIONS]
    t_ref = [ref.fraction_time(f) for f in FRACTIONS]
    errs = [a / b - 1.0 for a, b in zip(t_fem, t_ref)]
    row = {"series": series or f"{gel} {field_transfer}", "gel": gel, "N": N, "field_transfer": field_transfer,
           "settings": " ".join(extra), "t50": t_fem[0], "t90": t_fem[1], "t50_ref": t_ref[0], "t90_ref": t_ref[1],
           "err_t50": errs[0], "err_t90": errs[1], "error": max(abs(e) for e in errs),
           "final_volume_ratio": float(v[-1]), "err_final": float(v[-1] / v_final - 1.0),
           "steps": s["steps"], "cutbacks": s["totals"]["cutbacks"], "fs_iterations": s["totals"]["fs_iterations"],
           "mass_error": float(s.get("mass_error", float("nan"))), "wall_time_s": wall, "status": s["status"]}
    row["_history"] = (t, v)
    return row


def _plan(quick: bool):
    """(gel, series, kwargs) of every run."""
    if quick:
        return [("B07", "B07 mesh (constant)", dict(N=10)), ("B07", "B07 mesh (constant)", dict(N=20)),
                ("B07", "B07 linear transfer", dict(N=20, field_transfer="linear"))]
    plan = []
    for gel in ("B07", "B03"):
        for N in (10, 20, 40) if gel == "B03" else (10, 20, 40, 80):
            plan.append((gel, f"{gel} mesh (constant)", dict(N=N)))
        plan.append((gel, f"{gel} linear transfer", dict(N=20, field_transfer="linear")))
        plan.append((gel, f"{gel} time.rtol 3e-5", dict(N=40, extra=("time.rtol=3e-5",))))
    return plan


def _figure(rows, out: Path) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    gels = sorted({r["gel"] for r in rows})
    fig, axes = plt.subplots(1, len(gels), figsize=(5.5 * len(gels), 4.2), squeeze=False)
    for ax, gel in zip(axes[0], gels):
        ref = reference(gel)
        p = ref.t > 0
        ax.semilogx(ref.t[p], ref.volume_ratio[p], "k-", lw=2.5, alpha=0.5, label=f"1-D reference ({REF_CELLS})")
        for r in (r for r in rows if r["gel"] == gel):
            t, v = r["_history"]
            q = t > 0
            ax.semilogx(t[q], v[q], lw=1, label=f"N={r['N']} {r['field_transfer']} {r['settings']}")
        ax.axhline(ref.final_ratio, color="grey", ls=":", lw=1)
        ax.set_xlabel("tbar = D t / R0^2")
        ax.set_ylabel("V / V0")
        ax.set_title(f"long cylinder, {gel}")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=6)
    fig.tight_layout()
    name = f"{NAME}_history.png"
    fig.savefig(Path(out) / name, dpi=130)
    plt.close(fig)
    return name


def run(out, quick: bool = False):
    from splitgel.report import Report

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as work:
        rows = [run_case(gel, workdir=work, series=series, **kw) for gel, series, kw in _plan(quick)]
    fig = _figure(rows, out)
    passed = all(r["status"] == "ok" and r["error"] < 0.01 and abs(r["err_final"]) < 1e-5 for r in rows)
    worst = max(rows, key=lambda r: r["error"])
    refs = {g: reference(g) for g in sorted({r["gel"] for r in rows})}
    summary = ("Reference (" + str(REF_CELLS) + " cells): "
               + "; ".join(f"{g} t50/t90 = {h.fraction_time(0.5):.6g}/{h.fraction_time(0.9):.6g}"
                           for g, h in refs.items())
               + f" (tbar = D t / R0^2). Worst row: {worst['series']} N = {worst['N']}: err_t50 = "
               f"{worst['err_t50']:.2e}, err_t90 = {worst['err_t90']:.2e}. Pass: every row within 1 % in t50 and "
               "t90, and at the end state to 1e-5.")
    for r in rows:
        r.pop("_history", None)
    return Report(NAME, rows, summary=summary, passed=passed, extra_figures=[fig])
