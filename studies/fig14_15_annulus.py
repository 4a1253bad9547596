"""Figs. 14-15: the swelling annulus buckles out of plane; its wave modes over time.

The maths (docs/annulus.md).  An annular plate (inner radius 50 mm, outer 75 mm, 5 mm
thick), held at its inner wall, free-swollen at 303 K, is put into a bath at 283 K
(method 1: the temperature follows at once, the solvent diffuses in through the outer wall,
the top and the bottom).  The outer ring wants to grow by 3.0673 / 2.2007 = 1.39 while the
wall holds its inner edge: the hoop direction is compressed and the plate buckles.  Along
the top outer edge (r = R_o, z = top) the vertical displacement is written as

    u_z(theta, t) = a_0(t) + sum_n A_n(t) cos(n (theta - phi_n(t)))

(:mod:`splitgel.analysis.modes`, least squares on the edge's vertices, n = 0 ... 16).  The
dominant mode is the largest A_n of n >= 1 once it exceeds ``ONSET`` (below that: 0, no
wave; n = 0 is the thickening of the plate and its axisymmetric dishing).  A turning
pattern would show as a steady drift of phi_n of the dominant mode.

The paper's sequence (section 7.3): mode changes within the first ~50 tbar, the third mode
held for ~500, the fourth by ~700, rotation from ~1500.  tbar = D t / (1 mm)^2.

The scene is ``studies/annulus.toml`` (seeded random imperfection: ``imperfection.seed``);
each seed runs into ``OUT/seed<k>/``, where this script writes ``modes.csv`` and the
figures; ``OUT/annulus.json`` has the numbers.  The check (exit code 1 if not): every run
buckles, a wave above ``ONSET``.  :func:`critical_modes` gives our own prediction of the
mode, the lowest drained eigenpairs at a checkpoint (the perfect annulus stopped at its first
loss of stability: ``--set imperfection.kind="none" --set stability.monitor=true --set
stability.on_loss="stop"``).

Measured (docs/annulus.md): the critical mode is n = 6 (onset at tbar ~45.5); seeds 1, 2 and 3
buckle into n = 6 at tbar 44.7-50.5 and hold it to tbar 2000 (amplitude 15.0 mm), with 72 cells
around too (onset 53.8); the crest drifts by 0.013-0.048 rad (1-5 % of the spacing, its sign
set by the seed and the mesh): no transition to the paper's third and fourth modes, no
rotation.  (The fixed-stress split, ``time.coupling = "fixed-stress"``, stalls at a fold of
the drained path at tbar 45.6-49.1; the coupled Newton, the default, passes it.)

    python studies/fig14_15_annulus.py --out fig14/                       # seeds 1, 2, 3
    python studies/fig14_15_annulus.py --out fig14/ --seeds 1 --set time.end=100
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SCENE = HERE / "annulus.toml"
NMAX = 16
#: the smallest amplitude (mm) of a wave that counts as one: a tenth of the thickness, 5 x the
#: imperfection (the waves' linear response to the random imperfection reaches 0.1-0.3 mm by
#: tbar 20-40, before anything buckles: a lower threshold would report that response as a mode)
ONSET = 0.5
#: the paper's sequence, section 7.3 (tbar, event)
PAPER = [(50.0, "mode changes within the first ~50"), (500.0, "third mode held for ~500"),
         (700.0, "fourth mode by ~700"), (1500.0, "rotation from ~1500")]


def run_seed(seed: int, out: Path, sets: list[str], execute: bool = True):
    """The run of ``seed`` in ``out`` (resumed from its checkpoint if interrupted; ``execute=False``: as it is)."""
    import splitgel

    s = out / "summary.json"
    if not execute or (s.is_file() and json.loads(s.read_text()).get("status") == "ok"):
        return splitgel.Run(out)
    resume = (out / "checkpoint" / "manifest.json").is_file()
    overrides = [f"imperfection.seed={seed}"] + list(sets)
    try:
        return splitgel.run(SCENE, out=out, overrides=overrides, resume=resume,
                            overwrite=not resume and out.exists())
    except splitgel.NumericalFailure:
        # a run that stops (max_steps, dt_min) has saved what it reached: analyse that
        return splitgel.Run(out)


def rim_history(run, scene: dict):
    """``tbar``, the edge's angles and ``u_z(theta, t)`` (frames x nodes) from fields.xdmf."""
    from splitgel.analysis.modes import edge_nodes

    r_in, r_out, h = scene["mesh"]["size"]
    n_r, n_t, n_z = scene["mesh"]["cells"]
    tol = 0.25 * min((r_out - r_in) / n_r, h / n_z)  # well above the imperfection, below a cell
    t, uz, idx = [], [], None
    for tb, m in run.fields():
        if idx is None:
            idx, theta = edge_nodes(m.points, r_out, h, tol)
        t.append(tb)
        uz.append(np.asarray(m.point_data["displacement"])[idx, 2])
    return np.array(t), theta, np.array(uz)


def analyse(run, out: Path) -> dict:
    """modes.csv, the mode and phase plots of one run; the numbers as a dict."""
    from splitgel.analysis import modes

    scene = run.summary["resolved"]
    tbar, theta, uz = rim_history(run, scene)
    # a coarse mesh resolves fewer modes (2 n + 1 samples for n): modes.csv then stops below 16
    amp, phase = modes.fourier(theta, uz, min(NMAX, (theta.size - 1) // 2))
    n = modes.dominant(amp, ONSET)
    L, D = scene["scene"]["length_m"], scene["material"]["D"]
    t_s = tbar * L**2 / D
    modes.write_csv(out / "modes.csv", t_s, tbar, amp, n)
    trans = modes.transitions(tbar, n, hold=2)
    # the phase of the mode held longest at the end of the run
    drift = None
    if n[-1] > 0:
        k = n.size - 1
        while k > 0 and n[k - 1] == n[-1]:
            k -= 1
        angle, rate = modes.phase_drift(tbar[k:], phase[k:, n[-1]], int(n[-1]))
        drift = {"mode": int(n[-1]), "from_tbar": float(tbar[k]), "to_tbar": float(tbar[-1]),
                 "angle_rad": float(angle[-1]), "rate_rad_per_tbar": rate,
                 "crest_spacing_rad": float(2 * np.pi / n[-1])}
    _plot_modes(out / "figures", tbar, amp, n, phase, trans, run.path.name)
    return {"tbar_end": float(tbar[-1]), "frames": int(tbar.size), "edge_nodes": int(theta.size),
            "transitions": [{"tbar": x.t, "from": x.before, "to": x.after} for x in trans],
            "final_mode": int(n[-1]), "final_amplitudes": {str(k): float(a) for k, a in enumerate(amp[-1])},
            "max_wave_amplitude": float(amp[:, 1:].max()), "drift": drift, "_tbar": tbar, "_n": n}


def critical_modes(folder: Path, modes: int = 6) -> dict:
    """Our own prediction of the onset mode: the lowest eigenpairs of the drained tangent.

    At the state checkpointed in ``folder`` (the perfect annulus stopped by the stability
    monitor at its first loss, ``stability.on_loss = "stop"``), ``K phi = lambda M phi`` as in
    :mod:`splitgel.mechanics.stability`; each mode's u_z on the top outer edge is Fourier
    analysed, and its wave number is that of its largest amplitude (n = 0 included).  A
    rotationally symmetric mesh gives the n >= 1 modes in pairs (cos and sin).
    """
    import splitgel
    from splitgel.analysis.modes import edge_nodes, fourier
    from splitgel.mechanics.stability import lowest_eigenvalues, mass_matrix
    from splitgel.run import checkpoint
    from splitgel.run.transient import TransientRun

    run = splitgel.Run(folder)
    scene = run.summary["resolved"]
    arrays, meta = checkpoint.read(Path(folder) / "checkpoint")
    tr = TransientRun(scene)
    state = tr.state_from_checkpoint(arrays, meta["meta"])
    w, vec, neg = lowest_eigenvalues(tr.mech.tangent(state.u, state.mu, state.T), mass_matrix(tr.mech),
                                     tr.mech.free, modes)
    r_in, r_out, h = scene["mesh"]["size"]
    idx, theta = edge_nodes(tr.mesh.p.T, r_out, h, 0.25 * h / scene["mesh"]["cells"][2])
    out = []
    for k in range(len(w)):
        phi = tr.mech.nodal_displacement(vec[:, k])
        amp, _ = fourier(theta, phi[idx, 2], min(NMAX, (theta.size - 1) // 2))
        # out of plane: the rim's u_z against the largest displacement anywhere
        share = float(np.abs(phi[idx, 2]).max() / np.abs(phi).max())
        out.append({"lambda": float(w[k]), "n": int(np.argmax(amp)), "rim_uz_share": share})
    return {"tbar": float(state.t), "step": int(state.step), "negative": neg, "modes": out,
            "losses": run.summary.get("stability", {}).get("losses", [])}


def _figure(size):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size)
    FigureCanvasAgg(fig)
    return fig


#: the paper's modes as bars (tbar from, to, n): "mode changes within the first ~50, the third
#: mode held for ~500, the fourth by ~700" (its text; the figure's axes are not available)
PAPER_BARS = [(50.0, 550.0, 3), (700.0, 1500.0, 4)]


def _plot_modes(folder: Path, tbar, amp, n, phase, trans, label):
    folder.mkdir(parents=True, exist_ok=True)
    fig = _figure((7.0, 8.0))
    ax1, ax2, ax3 = fig.subplots(3, 1, sharex=True)
    pos = tbar >= 1.0  # nothing moves before tbar ~ 1 (the first cells take up solvent)
    for k in range(1, min(9, amp.shape[1])):
        ax1.loglog(tbar[pos], amp[pos, k], label=f"n = {k}")
    ax1.loglog(tbar[pos], amp[pos, 0], "k:", label="n = 0")
    ax1.axhline(ONSET, color="0.5", lw=0.7, ls="--")
    ax1.set_ylabel("A_n on the top outer edge (mm)")
    ax1.legend(fontsize=7, ncol=3)
    ax2.semilogx(tbar[pos], n[pos], "o-", ms=2, label="splitgel: dominant n")
    for k, (a, b, m) in enumerate(PAPER_BARS):
        ax2.plot([a, b], [m, m], "s-", color="C3", ms=3, lw=2, alpha=0.7,
                 label="paper (its text): 3 held ~500, 4 by ~700" if k == 0 else None)
    for tb, what in PAPER:
        ax2.axvline(tb, color="C3", lw=0.6, ls=":")
        ax2.text(tb, 0.3, what, rotation=90, fontsize=6, color="C3", va="bottom")
    ax2.set_ylabel("dominant mode")
    ax2.legend(fontsize=7, loc="upper left")
    for x in trans:
        ax2.axvline(x.t, color="0.6", lw=0.5)
    for k in sorted(set(n[n > 0])):
        sel = pos & (n == k)
        ax3.semilogx(tbar[sel], np.degrees(phase[sel, k]), ".", ms=3, label=f"phi_{k} while n = {k}")
    ax3.set_ylabel("crest angle phi_n (deg)")
    ax3.set_xlabel("tbar = D t / (1 mm)^2")
    if (n > 0).any():
        ax3.legend(fontsize=7)
    ax3.set_xlim(1.0, max(2000.0, float(tbar[-1])))
    fig.suptitle(f"annulus {label}: rim modes (dashed: onset {ONSET} mm)", fontsize=9)
    fig.tight_layout()
    fig.savefig(folder / "modes.png", dpi=130)


def snapshots(run, times, folder: Path) -> list[float]:
    """Fig. 14: u_z on the deformed top surface at the frames nearest ``times``."""
    from matplotlib.collections import PolyCollection

    scene = run.summary["resolved"]
    h = scene["mesh"]["size"][2]
    frames = list(run.fields())
    tb = np.array([f[0] for f in frames])
    picks = sorted({int(np.argmin(np.abs(tb - t))) for t in times})
    cols = min(3, len(picks))
    rows = -(-len(picks) // cols)
    fig = _figure((4.0 * cols, 3.8 * rows))
    for k, i in enumerate(picks):
        t, m = frames[i]
        ax = fig.add_subplot(rows, cols, k + 1)
        hexes = m.cells[0].data
        p = m.points + np.asarray(m.point_data["displacement"])
        uz = np.asarray(m.point_data["displacement"])[:, 2]
        # the top face of each hex: the 4 vertices at z = h in the mesh state
        top = [c[np.abs(m.points[c, 2] - h) < 0.25 * h / scene["mesh"]["cells"][2]] for c in hexes]
        top = [c for c in top if c.size == 4]
        polys = [p[_ring(c, m.points), :2] for c in top]
        vals = [uz[c].mean() for c in top]
        pc = PolyCollection(polys, array=np.array(vals), cmap="RdBu_r", edgecolors="none")
        vmax = max(np.abs(vals).max(), 1e-12)
        pc.set_clim(-vmax, vmax)
        ax.add_collection(pc)
        ax.set_aspect("equal")
        ax.autoscale_view()
        ax.set_title(f"tbar = {t:.4g}", fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])
        fig.colorbar(pc, ax=ax, shrink=0.7, label="u_z (mm)")
    fig.suptitle("Fig. 14: u_z on the deformed annulus, top view (full history: fields.xdmf)", fontsize=9)
    fig.tight_layout()
    folder.mkdir(parents=True, exist_ok=True)
    fig.savefig(folder / "fig14_uz_snapshots.png", dpi=130)
    return [float(tb[i]) for i in picks]


def _ring(c, points):
    """The 4 vertices of a top face in order round it (by angle about their centre)."""
    q = points[c, :2]
    a = np.arctan2(q[:, 1] - q[:, 1].mean(), q[:, 0] - q[:, 0].mean())
    return c[np.argsort(a)]


def probes_figure(run, folder: Path) -> list[str]:
    """Fig. 15: von Mises stress and u_z against time at the scene's probes."""
    h = run.history
    names = sorted({c.split(".")[0] for c in h.columns if c.endswith(".uz")})
    fig = _figure((7.0, 6.0))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    pos = h["tbar"] > 0
    pts = run.summary["resolved"]["output"]["probes"]
    for name in names:
        lab = f"{name} {pts[name]}"
        ax1.semilogx(h["tbar"][pos], h[f"{name}.mises"][pos], label=lab)
        ax2.semilogx(h["tbar"][pos], h[f"{name}.uz"][pos], label=lab)
    ax1.set_xlim(left=1e-2)  # nothing moves before
    ax1.set_ylabel("von Mises (kT/nu)")
    ax2.set_ylabel("u_z (mm)")
    ax2.set_xlabel("tbar = D t / (1 mm)^2")
    ax1.legend(fontsize=7)
    ax1.set_title("Fig. 15: probes (mesh coordinates, mm)", fontsize=9)
    fig.tight_layout()
    fig.savefig(folder / "fig15_probes.png", dpi=130)
    return names


def main(out_dir, seeds=(1, 2, 3), sets=None, execute: bool = True) -> dict:
    """Run (or read) one annulus per seed; write modes.csv and Figs. 14-15 per run, a summary figure.

    ``execute=False`` analyses the run folders as they are (e.g. a long run stopped part-way).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    result = {}
    fig = _figure((7.0, 3.6))
    ax = fig.add_subplot()
    for seed in seeds:
        folder = out / f"seed{seed}"
        run = run_seed(seed, folder, list(sets or []), execute)
        res = analyse(run, folder)
        tbar, n = res.pop("_tbar"), res.pop("_n")
        # the check: the plate buckled out of plane, a wave of a tenth of the thickness and 5 x its imperfection
        amp0 = run.summary["resolved"]["imperfection"]["amplitude"]
        res["buckled"] = bool(res["max_wave_amplitude"] > max(ONSET, 5 * amp0))
        times = [x["tbar"] for x in res["transitions"]] + [float(tbar[-1])]
        res["snapshots_tbar"] = snapshots(run, times, folder / "figures")
        res["probes"] = probes_figure(run, folder / "figures")
        res.update(status=run.status, message=run.summary.get("message", ""), steps=run.summary.get("steps"),
                   wall_time_s=run.summary.get("wall_time_s"))
        pos = tbar >= 1.0
        ax.semilogx(tbar[pos], n[pos] + 0.05 * (seed - 1), "-", lw=1, label=f"seed {seed}")
        result[f"seed{seed}"] = res
    for k, (a, b, m) in enumerate(PAPER_BARS):
        ax.plot([a, b], [m, m], "s-", color="k", ms=3, label="paper (its text)" if k == 0 else None)
    ax.axvline(50, color="k", ls=":", lw=0.7)
    ax.axvline(1500, color="k", ls="--", lw=0.7)
    ax.set_xlim(1.0, 2000.0)
    ax.set_xlabel("tbar = D t / (1 mm)^2")
    ax.set_ylabel("dominant mode n")
    ax.set_title("annulus: dominant rim mode by seed; dotted: paper's early changes, dashed: its rotation", fontsize=8)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "modes_by_seed.png", dpi=130)
    (out / "annulus.json").write_text(json.dumps(result, indent=1))
    return result


def _cli(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="fig14_15", help="output folder")
    p.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3], help="imperfection seeds")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--no-run", action="store_true", help="analyse the run folders as they are")
    args = p.parse_args(argv)
    from splitgel.errors import InputError

    try:
        res = main(args.out, args.seeds, args.sets, not args.no_run)
    except InputError as exc:
        sys.stderr.write(f"fig14_15_annulus: error: {exc}\n")
        return 2
    print(json.dumps(res, indent=1))
    if not all(r["buckled"] for r in res.values()):
        sys.stderr.write("fig14_15_annulus: check failed: a run did not buckle out of plane\n")
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(_cli())
