"""Surface wrinkling of a bonded gel layer: the FEM's first bifurcation against the derived threshold.

The scene is ``studies/wrinkling_layer.toml``: a layer bonded to a rigid substrate in the
dry state (stretch 1.0001) at 297 K, plane strain, four dry thicknesses wide with
symmetry sides, bottom fixed, Q2, swollen statically by raising the bath mu to 0 with
``stability.monitor = true``.  The homogeneous state is exact on every mesh, so the path
stays homogeneous and the monitor finds where it stops being stable.

* **Threshold** (independent of the FEM): the drained half-space surface instability of
  this free energy, :func:`splitgel.equilibrium.wrinkling.drained_threshold`
  (docs/wrinkling.md), at Nv = 0.01 and 0.003; its incompressible limit against Biot's
  plane-strain value (the root of z^3 + z^2 + 3z - 1 = 0).
* **FEM bifurcation per mesh**: the first loss of stability on the scene's path, located
  by Brent's method on lambda_min(mu) between the two monitored points around it
  (:func:`splitgel.mechanics.branch.locate_crossing`), as a thickness ratio; error =
  (FEM - threshold) / threshold, against the run time (path + location).  The critical
  modes are short waves that a mesh resolves only down to a few cells: the FEM's
  crossing must lie above the threshold and fall towards it with refinement.
* **The branch**: near the located bifurcation the branch along the critical mode is
  solved at fixed mode amplitudes a with mu free
  (:func:`splitgel.mechanics.branch.amplitude_branch`): ``mu_a - mu_c = c a^2``,
  ``c < 0`` = subcritical (the wrinkled branch exists only below the threshold).
* **Branch switching** (``stability.on_loss = "perturb"``): with and without it, the
  top surface's vertical displacement u_y(x) as a cosine series (symmetry sides):
  its largest coefficient, and the one at the critical mode's wavenumber.
* **Imperfection sensitivity**: with a cosine imperfection of the top face at the
  critical wavelength (``imperfection.kind = "surface"``), the path's limit point below
  the bifurcation against the imperfection amplitude (Koiter: a drop ~ eps^(2/3) for a
  symmetric subcritical bifurcation), and the wrinkle's cosine coefficient there.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from splitgel.report import Report

NAME = "wrinkling"
DESCRIPTION = ("surface wrinkling of a bonded gel layer swollen by the bath mu (297 K): the FEM's first "
               "bifurcation per mesh against the derived drained threshold (Nv 0.01 and 0.003), branch switching")

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "studies" / "wrinkling_layer.toml"
T = 297.0
LAM0 = 1.0001
#: thickness ratios of the scene's load.mu points (their mu is layer_mu there), then mu = 0
RATIOS = [1.05, 1.1, 1.2, 1.35, 1.5, 1.75, 2.0, 2.25, 2.5, 2.6, 2.7, 2.8, 2.9, 3.0, 3.2, 3.4, 3.6, 3.8, 4.0, 4.2]
#: the threshold's neighbourhood is sampled more finely for the softer gel
RATIOS_B07 = [1.05, 1.1, 1.2, 1.35, 1.5, 1.75, 2.0, 2.25, 2.5, 2.75, 3.0, 3.1, 3.2, 3.3, 3.4, 3.6, 3.8, 4.0]


def scene_for(gel_name="B03", cells=(32, 8), on_loss="report", ratios=None, amplitude=0.0, extra=()):
    """The resolved wrinkling scene for a gel preset and mesh; load.mu and initial.mu computed for that gel.

    ``ratios`` (thickness ratios) set the load points (then mu = 0); the default is the
    scene file's for B03 and :data:`RATIOS_B07` for B07.
    """
    from splitgel.equilibrium.wrinkling import layer_mu
    from splitgel.material import Gel
    from splitgel.scene import load_scene

    gel = Gel.preset(gel_name)
    ratios = ratios or (RATIOS if gel_name == "B03" else RATIOS_B07)
    mus = [float(layer_mu(gel, r * LAM0, T, LAM0)) for r in ratios] + [0.0]
    sets = [f'material.gel="{gel_name}"', f"initial.mu={float(layer_mu(gel, LAM0, T, LAM0))!r}",
            f"load.mu={mus!r}", f"mesh.cells=[{cells[0]}, {cells[1]}]", f'stability.on_loss="{on_loss}"',
            f"stability.perturb_amplitude={amplitude!r}", "output.xdmf=false", "output.figures=false", *extra]
    return load_scene(SCENE, sets)


def top_nodes(mech):
    """Indices of the (scalar) basis nodes on the boundary ``top``, ordered by x."""
    top = np.unique(mech.sbasis.get_dofs(mech.mesh.boundaries["top"]).all())
    return top[np.argsort(mech.sbasis.doflocs[0][top])]


def cosine_series(mech, u, nmax):
    """Coefficients a_n of u_y(x) = sum a_n cos(n pi x / W) on the top face (n = 0..nmax)."""
    x = mech.sbasis.doflocs[0]
    top = top_nodes(mech)
    xs, uy = x[top], u[2 * top + 1]
    W = float(xs.max() - xs.min())
    return np.array([np.trapezoid(uy * np.cos(n * np.pi * (xs - xs.min()) / W), xs) * (1 if n == 0 else 2) / W
                     for n in range(nmax + 1)])


def first_bifurcation(scene):
    """Follow the scene's path until the first loss of stability and locate it.

    Returns
    -------
    dict
        ``ratio`` (thickness ratio at the located crossing), ``mu``, ``bracket`` (the
        two monitored points), ``mode`` and ``u`` there, ``evaluations``, ``mech``,
        ``wall_time_s`` (path up to the loss + location), ``dofs``.
    """
    from splitgel.mechanics.branch import locate_crossing
    from splitgel.run.static import build_static, static_points

    t0 = time.perf_counter()
    built = build_static(scene)
    mech = built["mech"]
    prev = None
    for p in static_points(scene, built):
        mon = built["stability"]
        losses = [e for e in mon.losses if e["event"] == "loss"]
        if losses:
            loss = losses[0]
            break
        prev = p
    else:
        return None
    loc = locate_crossing(mech, "mu", loss["from"], loss["to"], prev["u"], mu=scene["initial"]["mu"], T=T,
                          M=mon.M, xtol=1e-11)
    ratio = mech.volume_ratio(loc["u"])
    return {"ratio": float(ratio), "mu": loc["value"], "bracket": (loss["from"], loss["to"]), "mode": loc["mode"],
            "u": loc["u"], "evaluations": loc["evaluations"], "mech": mech, "M": mon.M,
            "wall_time_s": time.perf_counter() - t0, "dofs": int(mech.ndofs)}


def branch_curvature(b, amplitudes=(0.005, 0.01, 0.02)):
    """``c`` of ``mu_a - mu_c = c a^2`` along the critical mode from the located bifurcation ``b``."""
    from splitgel.mechanics.branch import amplitude_branch

    pts = amplitude_branch(b["mech"], "mu", b["mu"], b["u"], b["mode"], amplitudes, T=T, M=b["M"])
    return [(p["amplitude"], (p["value"] - b["mu"]) / p["amplitude"] ** 2) for p in pts]


def perturbed_path(cells, on_loss, out):
    """Run the scene (B03) on ``cells`` into ``out``; per point: mu, volume ratio, Fourier coefficients."""
    from splitgel.run.progress import Progress
    from splitgel.run.static import iter_static

    scene = scene_for("B03", cells, on_loss)
    rows = []
    t0 = time.perf_counter()
    gen = iter_static(scene, out, Progress(enabled=False))
    summary = None
    while True:
        try:
            p = next(gen)
        except StopIteration as done:
            summary = done.value
            break
        c = cosine_series(p["mech"], p["u"], cells[0])
        rows.append({"mu": p["mu"], "volume_ratio": p["row"]["volume_ratio"],
                     "perturbed": p["row"].get("stability.perturbed", 0), "coef": c})
    return rows, summary, time.perf_counter() - t0


def imperfect_path(cells, amplitude, wavelength):
    """The B03 path with a cosine imperfection of the top face (``imperfection.kind = "surface"``).

    With a subcritical bifurcation the imperfect path has a limit point below it (the
    sweep stops there).  Returns the thickness ratio and mu of the last converged state
    and its top-face cosine coefficient at the imperfection's wavenumber, and the same
    coefficient at each listed load point.
    """
    from splitgel.mechanics import ContinuationStopped
    from splitgel.run.static import build_static, static_points

    sets = ('imperfection.kind="surface"', 'imperfection.faces=["top"]', f"imperfection.wavelength={wavelength!r}",
            f"imperfection.amplitude={amplitude!r}", "stability.monitor=false")
    scene = scene_for("B03", cells, extra=sets)
    built = build_static(scene)
    mech = built["mech"]
    n = int(round(2 * 4.0 / wavelength))
    t0 = time.perf_counter()
    points = []
    last = None
    try:
        for p in static_points(scene, built):
            points.append((p["value"], mech.volume_ratio(p["u"]), float(cosine_series(mech, p["u"], n)[n])))
    except ContinuationStopped as stop:
        last = stop.last
    out = {"amplitude": amplitude, "points": points, "wall_time_s": time.perf_counter() - t0, "limit": None}
    if last is not None:
        value, res = last
        out["limit"] = {"mu": float(value), "ratio": float(mech.volume_ratio(res.u)),
                        "coef": float(cosine_series(mech, res.u, n)[n])}
    return out


def run(out: Path, quick: bool = False) -> Report:
    from splitgel.equilibrium.wrinkling import biot_ratio, drained_threshold
    from splitgel.material import Gel

    out = Path(out)
    rows = []
    th = {g: drained_threshold(Gel.preset(g), T=T, lam0=LAM0) for g in ("B03", "B07")}
    biot = biot_ratio()
    incomp = drained_threshold(Gel.preset("B03"), T=T, lam0=LAM0, bulk=1e9).thickness_ratio
    for g, t in th.items():
        rows.append({"series": "threshold (half-space)", "gel": g, "Nv": Gel.preset(g).Nv, "cells": "-",
                     "dofs": 0, "ratio": t.thickness_ratio, "mu": t.mu, "error": None, "wall_time_s": None,
                     "note": f"drained Poisson ratio {t.poisson:.3f} there"})
    rows.append({"series": "threshold (half-space)", "gel": "incompressible limit", "Nv": 0.01, "cells": "-",
                 "dofs": 0, "ratio": incomp, "mu": None, "error": abs(incomp - biot) / biot, "wall_time_s": None,
                 "note": f"bulk = 1e9 x shear; Biot {biot:.6f}"})

    meshes = {"B03": [(16, 4), (32, 8), (64, 16)] if quick else [(16, 4), (32, 8), (64, 16), (128, 32)],
              "B07": [(16, 4), (32, 8)] if quick else [(16, 4), (32, 8), (64, 16)]}
    fem = {}
    for g, levels in meshes.items():
        for cells in levels:
            b = first_bifurcation(scene_for(g, cells))
            ref = th[g].thickness_ratio
            fem[g, cells] = b
            rows.append({"series": f"FEM Q2 {g}", "gel": g, "Nv": Gel.preset(g).Nv, "cells": f"{cells[0]}x{cells[1]}",
                         "dofs": b["dofs"], "ratio": b["ratio"], "mu": b["mu"], "error": (b["ratio"] - ref) / ref,
                         "wall_time_s": b["wall_time_s"],
                         "note": f"bracket mu {b['bracket'][0]:.6g}..{b['bracket'][1]:.6g}, "
                                 f"{b['evaluations']} solves"})

    # the branch along the critical mode, and the critical mode's wavenumber on the top face
    curv, waves = {}, {}
    for cells in [(16, 4), (32, 8)]:
        b = fem["B03", cells]
        curv[cells] = branch_curvature(b)
        c = cosine_series(b["mech"], b["mode"], cells[0])
        waves[cells] = int(np.argmax(np.abs(c[1:])) + 1)

    # branch switching against the plain path, on the coarse mesh (and the scene's mesh in full runs)
    switch = {}
    for cells in [(16, 4)] if quick else [(16, 4), (32, 8)]:
        n = waves.get(cells)
        plain, s_plain, t_plain = perturbed_path(cells, "report", out / f"plain_{cells[0]}x{cells[1]}")
        pert, s_pert, t_pert = perturbed_path(cells, "perturb", out / f"perturb_{cells[0]}x{cells[1]}")
        rec = (s_pert.get("stability", {}).get("perturbations") or [{}])[0]
        hom = max(float(np.max(np.abs(r["coef"][1:]))) for r in plain)
        after = [r for r in pert if r["mu"] >= rec.get("mu", np.inf)]
        switch[cells] = {"plain_max_coef": hom, "status": s_pert["status"], "message": s_pert["message"],
                         "switched": rec.get("switched", False), "mu": rec.get("mu"),
                         "iterations": rec.get("descent_iterations"), "max_change": rec.get("max_change"),
                         "coef_n": [float(r["coef"][n]) for r in after], "coef_max": [float(np.max(np.abs(
                             r["coef"][1:]))) for r in after],
                         "n_dominant": [int(np.argmax(np.abs(r["coef"][1:])) + 1) for r in after],
                         "volume_ratio": [r["volume_ratio"] for r in after], "t": (t_plain, t_pert)}
        rows.append({"series": "branch switching", "gel": "B03", "Nv": 0.01, "cells": f"{cells[0]}x{cells[1]}",
                     "dofs": fem["B03", cells]["dofs"], "ratio": switch[cells]["volume_ratio"][0] if after else None,
                     "mu": rec.get("mu"), "error": None, "wall_time_s": t_pert,
                     "note": f"plain path: largest top cosine coefficient {hom:.1e}; perturbed: "
                             f"{switch[cells]['coef_max'][0] if after else float('nan'):.3g} (n = "
                             f"{switch[cells]['n_dominant'][0] if after else '-'}; critical n = {n}), "
                             f"{rec.get('descent_iterations')} descent iterations, run {s_pert['status']}"})

    # imperfection sensitivity on the coarse mesh: a cosine of the critical wavelength on the top face
    imp = {}
    fc = fem["B03", (16, 4)]["ratio"]
    wl = 2 * 4.0 / waves[16, 4]
    for eps in (1e-3, 3e-3, 1e-2):
        r = imperfect_path((16, 4), eps, wl)
        imp[eps] = r
        lim = r["limit"] or {}
        rows.append({"series": "imperfect path (limit point)", "gel": "B03", "Nv": 0.01, "cells": "16x4",
                     "dofs": fem["B03", (16, 4)]["dofs"], "ratio": lim.get("ratio"), "mu": lim.get("mu"),
                     "error": None, "wall_time_s": r["wall_time_s"],
                     "note": f"top cosine imperfection {eps:g} (wavelength {wl:g}): coefficient at the limit "
                             f"{lim.get('coef', float('nan')):.3g}; FEM bifurcation {fc:.5f}"})
    drops = {e: 1 - r["limit"]["ratio"] / fc for e, r in imp.items() if r["limit"]}
    koiter = (float(np.polyfit(np.log(list(drops)), np.log(list(drops.values())), 1)[0])
              if len(drops) == len(imp) else float("nan"))

    # acceptance
    ok = abs(incomp - biot) < 1e-5 * biot
    ok = ok and len(drops) == len(imp) and all(0 < d < 0.5 for d in drops.values())
    # the wrinkle at the limit point is the imperfection amplified (measured: 50, 25 and 8.8 x), and the
    # drop follows Koiter's 2/3 power (measured 0.667)
    ok = ok and all(abs(r["limit"]["coef"]) > 3 * e for e, r in imp.items()) and abs(koiter - 2 / 3) < 0.15
    for g, levels in meshes.items():
        r = [fem[g, c]["ratio"] for c in levels]
        ok = ok and all(x > th[g].thickness_ratio for x in r) and all(a > b for a, b in zip(r, r[1:]))
        ok = ok and (r[-1] - th[g].thickness_ratio) / th[g].thickness_ratio < (0.01 if g == "B03" else 0.03)
    ok = ok and all(c < 0 for v in curv.values() for _, c in v)
    ok = ok and all(s["plain_max_coef"] < 1e-8 and s["switched"] and s["coef_max"] and s["coef_max"][0] > 1e-2
                    for s in switch.values())

    def fem_list(g):
        return ", ".join(f"{c[0]}x{c[1]} {fem[g, c]['ratio']:.5f} ({fem[g, c]['wall_time_s']:.1f} s)"
                         for c in meshes[g])
    sw = "; ".join(
        f"{c[0]}x{c[1]}: switched at mu = {s['mu']:.6g} after {s['iterations']} descent iterations, largest top "
        f"cosine coefficient {s['coef_max'][0]:.3g} (dominant n = {s['n_dominant'][0]}, critical n = "
        f"{waves.get(c)}; coefficient at the critical n {s['coef_n'][0]:.3g}), thickness ratio "
        f"{s['volume_ratio'][0]:.4f}, then {len(s['coef_n']) - 1} further points, run {s['status']}"
        f" ({s['message'][:120]}); without perturbation largest coefficient {s['plain_max_coef']:.1e}"
        for c, s in switch.items() if s["coef_max"])
    summary = (
        f"Derived drained threshold (half-space surface mode, 297 K, bonded at {LAM0}): thickness ratio "
        f"{th['B03'].thickness_ratio:.6f} at Nv = 0.01 (mu = {th['B03'].mu:.6g} kT, drained Poisson ratio "
        f"{th['B03'].poisson:.3f}), {th['B07'].thickness_ratio:.6f} at Nv = 0.003 (mu = {th['B07'].mu:.6g}); the "
        f"same code with the bulk modulus at 1e9 x shear gives {incomp:.6f} against Biot's {biot:.6f}, so the "
        f"drained thresholds lie {100 * (1 - th['B03'].thickness_ratio / biot):.1f} % (Nv 0.01) and "
        f"{100 * (1 - th['B07'].thickness_ratio / biot):.1f} % (Nv 0.003) below the incompressible value. "
        f"FEM (Q2, first loss of stability located by Brent on lambda_min(mu)): Nv 0.01 {fem_list('B03')}; "
        f"Nv 0.003 {fem_list('B07')}: above the threshold and falling towards it. Branch along the critical mode "
        f"(mu_a - mu_c = c a^2): " + "; ".join(f"{c[0]}x{c[1]} c = " + ", ".join(f"{x:.3g}" for _, x in v)
                                             for c, v in curv.items())
        + " (c < 0: subcritical, the wrinkled branch exists only below the threshold and is unstable). "
        f"Branch switching (on_loss = perturb, amplitude 1e-3 x the shortest edge): {sw}. "
        f"Imperfection sensitivity (16x4, a cosine of wavelength {wl:g} on the top face, amplitude eps): the "
        f"imperfect path has a limit point below the bifurcation {fc:.5f}: "
        + ", ".join(f"eps {e:g}: {r['limit']['ratio']:.4f} (mu {r['limit']['mu']:.6g}; drop {drops[e]:.3g}, "
                    f"wrinkle coefficient {r['limit']['coef']:.3g})" for e, r in imp.items() if r["limit"])
        + f"; log-log slope of the drop against eps {koiter:.3f} (Koiter's symmetric subcritical law: 2/3).")
    return Report(NAME, rows, summary, bool(ok))
