"""Fig. 6: the swelling ratio of the dry B07 and B03 disks in water at 297 K, against time.

Runs ``studies/dry_disk_B07.toml`` and ``studies/dry_disk_B03.toml`` (or reads their run
folders if they are finished) and draws ``volume_ratio_dry`` (V / V_dry) against t in hours,
with the analytic end states (J = 35.9569 and 17.6363) as dotted lines.

The paper's measured points (Zhuang et al. 2000) are not available here, and none are
invented.  Give your own measured curve of either gel (``--data-B07 CURVE.csv``, header
``time_s`` and one of ``volume_ratio``, ``volume_ratio_dry``, ``mass_ratio_dry``): Nv and D
are then fitted to it first (``splitgel fit``), the points are drawn, and the curve drawn
for that gel is the fitted scene's.  ``studies/data/README.md`` describes the format.

    python studies/fig6_dry_disks.py --out fig6/                        # the model, both gels
    python studies/fig6_dry_disks.py --out fig6/ --data-B07 my_b07.csv  # fit B07 to your data
    python studies/fig6_dry_disks.py --out fig6/ --set 'mesh.cells=[10,4]'   # a quick look
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
GELS = ("B07", "B03")
#: the analytic free-swelling J at 297 K, mu = 0, of the presets (docs/fig6.md)
J_END = {"B07": 35.9569, "B03": 17.6363}


def analytic_end(scene: dict) -> float:
    """J of the analytic free swelling at the scene's bath (docs/model.md section 5)."""
    from splitgel.equilibrium import free_swelling
    from splitgel.scene import gel_of

    (state,) = [s for s in free_swelling(gel_of(scene), scene["bath"]["mu"]).states_at(scene["bath"]["T"])
                if s.stable]
    return float(state.J)


def _run(scene, out: Path, sets: list[str]):
    """The finished run in ``out`` (made if missing or interrupted)."""
    import splitgel

    s = out / "summary.json"
    if s.is_file() and json.loads(s.read_text()).get("status") == "ok":
        return splitgel.Run(out)
    resume = (out / "checkpoint" / "manifest.json").is_file()
    return splitgel.run(scene, out=out, overrides=sets, resume=resume, overwrite=not resume and out.exists())


def main(out_dir, data: dict | None = None, sets: list[str] | None = None) -> dict:
    """Draw ``fig6_dry_disks.png`` into ``out_dir``; return the end states and where they came from.

    Parameters
    ----------
    out_dir : path
    data : dict, optional
        Gel -> measured curve CSV: that gel is fitted first (Nv, D) and drawn from the fit.
    sets : list of str, optional
        Overrides for every run (e.g. a coarser mesh).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from splitgel.fit import fit, read_data

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    data, sets = data or {}, list(sets or [])
    fig = Figure(figsize=(6.5, 4.2))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    result = {}
    for gel, color in zip(GELS, ("C0", "C3")):
        scene = HERE / f"dry_disk_{gel}.toml"
        label = f"{gel} (model, {gel} preset)"
        entry = {}
        if gel in data:
            f = fit(scene, data[gel], ["material.Nv", "material.D"], out / f"fit_{gel}", common=sets)
            scene = out / f"fit_{gel}" / "fitted.toml"
            entry["fit"] = {k: v for k, v in f["params"].items()}
            label = f"{gel} (fitted: Nv = {f['params']['material.Nv']['value']:.4g}, " \
                    f"D = {f['params']['material.D']['value']:.3g} m^2/s)"
            t, y, col = read_data(data[gel])
            ax.plot(t / 3600.0, y, "o", ms=4, color=color, mfc="none", label=f"{gel} data ({col})")
        run = _run(scene, out / f"run_{gel}", [] if gel in data else sets)
        h = run.history
        pos = h["t_s"] > 0
        ax.semilogx(h["t_s"][pos] / 3600.0, h["volume_ratio_dry"][pos], "-", color=color, label=label)
        end = analytic_end(run.summary["resolved"])  # the fitted gel's, where fitted
        ax.axhline(end, color=color, ls=":", lw=0.8)
        fin = run.summary["final"]
        entry.update({"volume_ratio_dry": fin["volume_ratio_dry"], "analytic": end,
                      "t_s": fin["t_s"], "status": run.status, "message": run.summary["message"],
                      "steps": run.summary["steps"], "wall_time_s": run.summary["wall_time_s"]})
        result[gel] = entry
    ax.set_xlim(left=1e-3)  # from 3.6 s: before that the disks have barely begun
    ax.set_xlabel("t (h)")
    ax.set_ylabel("swelling ratio V / V_dry")
    ax.set_title("Fig. 6: dry disks (1 cm x 2 mm) in water at 297 K; dotted: analytic end states", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "fig6_dry_disks.png", dpi=130)
    (out / "fig6.json").write_text(json.dumps(result, indent=1))
    return result


def _cli(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="fig6", help="output folder")
    for g in GELS:
        p.add_argument(f"--data-{g}", default=None, metavar="CURVE.csv", help=f"your measured curve of {g}: fit it")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE")
    args = p.parse_args(argv)
    from splitgel.errors import InputError, NumericalFailure

    data = {g: getattr(args, f"data_{g}") for g in GELS if getattr(args, f"data_{g}")}
    try:
        res = main(args.out, data, args.sets)
    except InputError as exc:
        sys.stderr.write(f"fig6_dry_disks: error: {exc}\n")
        return 2
    except NumericalFailure as exc:
        sys.stderr.write(f"fig6_dry_disks: numerical failure: {exc}\n")
        return 1
    print(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(_cli())
