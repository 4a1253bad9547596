"""Figs. 3-5 with the finite-element paths drawn over the analytic curves, and the UHYPER contrast.

Maths checked (docs/model.md sections 5 and 8, Nv = 0.01, PNIPAM chi, mu = 0):

- Free swelling, ``F = l 1``: ``mu = Nv/J (J^(2/3) - 1) + m1(J, T) = 0`` (Eq. 54).  A
  homogeneous FEM block (one symmetric eighth) drawn in the analytic free state at the
  start temperature must follow the analytic branch, and a continuation in T must stop
  at its turning point: heating from 283 K at (J, T) = (4.055781, 305.8051 K), cooling
  from 310 K at (1.758277, 304.7377 K).
- Uniaxial constraint, ``l3 = lam0`` held, ``s11 = s22 = 0``:
  ``mu = Nv/J (l^2 - 1) + m1(J, T) = 0``, ``J = l^2 lam0`` (Eq. 56), with the axial Cauchy
  stress ``s33 = Nv/(lam0 l^2) (lam0^2 - l^2)`` (Eq. 60).  The FEM mesh is drawn in the
  anisotropic analytic state ``F0 = (l, l, lam0)`` at the start T (the UMAT route), roller
  at zmin, held stretch at zmax, symmetry at xmin/ymin.  FEM lateral stretch (mean F11)
  and s33 (mean sigma_33 of ``cauchy_stress`` at the quadrature points) must equal the
  analytic values; Fig. 5 plots s33 in kT0/nu, T0 = 300 K (``s33 * T / 300``).
- The UHYPER contrast.  UHYPER's reference state must be isotropic and stress free,
  i.e. ``F0 = l_f(T) 1`` with ``l_f`` the free-swelling stretch at the start T; the held
  stretch must then be *imposed* as a deformation from that reference,
  ``l3' = lam0 / l_f``.  Two questions are answered, concretely:

  1. Does a stress-free isotropic reference coinciding with the constrained state exist
     (``l_f(T) = lam0`` for some T, the way UHYPER starts a constrained gel)?  For
     lam0 = 1 never: ``l_f = 1`` means J = 1, the dry network, where m1 -> -inf (every
     free state has J > 1, l_f > 1).  For lam0 = 2 only on the swollen branch, at the one
     T where J = 8 (about 304 K, below the transition); above the transition
     (T > 305.8051 K) the only free state is collapsed, l_f < 1.2 < 2, so no isotropic
     reference at stretch 2 exists there.
  2. What does the mechanics do if one nevertheless starts from ``l_f(T) 1`` and ramps
     the held stretch from l_f to lam0 at fixed T (:func:`uhyper_start`)?  It is solved
     with Newton in stretch increments.  The outcome is measured and reported as it is
     (the returned dict and ``uhyper_contrast.md``).  Measured: it converges to the
     analytic uniaxial state in every case tried (lam0 = 1 and 2, at 283 K and 310 K) --
     a homogeneous block can be squeezed from l_f to lam0 at fixed mu.  So in this FEM the
     UHYPER limitation is one of the *reference state* (no stress-free isotropic state
     equals the constrained one: lam0 = 1 never, lam0 = 2 only at 304.5930 K, from where
     heating stops at the swollen fold 306.088 K and the collapsed branch above the
     transition cannot be started), not a Newton failure in reaching the final state.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from splitgel.equilibrium import free_swelling, uniaxial
from splitgel.equilibrium.plot import draw, new_figure, save
from splitgel.material import Gel, law
from splitgel.mechanics import ContinuationStopped, GelMechanics, sweep
from splitgel.mesh import box

T0 = 300.0
T_LO, T_HI = 283.0, 310.0
LAM0S = (1.0, 2.0)


def _grid(a, b, step):
    n = int(round(abs(b - a) / step))
    return [a + (b - a) * k / n for k in range(1, n + 1)]


def free_state(gel, T):
    """Stable analytic free-swelling state at T (the swollen one if two are stable)."""
    st = [s for s in free_swelling(gel).states_at(T) if s.stable]
    return max(st, key=lambda s: s.J)


def uniaxial_state(gel, lam0, T, swollen=True):
    st = [s for s in uniaxial(gel, lam0).states_at(T) if s.stable]
    return (max if swollen else min)(st, key=lambda s: s.J)


def _measure(mech, u, T, gel):
    F = mech.quadrature_F(u)
    sig = law.cauchy_stress(F, 0.0, T, gel)
    return {"J": float(mech._mean(law.det(F)).mean()),
            "lateral": float(mech._mean(F[0, 0]).mean()),
            "l3": float(mech._mean(F[2, 2]).mean()),
            "s33": float(mech._mean(sig[2, 2]).mean())}


def fem_path(gel, case, start, targets, cells=2, lam0=None, F0=None):
    """Continuation from ``start`` through ``targets``: (points, stop_T or None, message).

    ``F0`` overrides the (analytic, stress-free) initial stretch of the uniaxial case.
    """
    mesh = box((1.0, 1.0, 1.0), (cells,) * 3)
    if case == "free":
        l = free_state(gel, start).stretch
        F0, bcs = (l, l, l), {"xmin": "symmetry", "ymin": "symmetry", "zmin": "symmetry"}
    else:
        l = uniaxial_state(gel, lam0, start).extra["lateral_stretch"]
        F0 = (l, l, lam0) if F0 is None else F0
        bcs = {"xmin": "symmetry", "ymin": "symmetry", "zmin": "roller", "zmax": ("stretch", 2, lam0)}
    mech = GelMechanics(mesh, gel, F0=F0, kind="3d", order=1, bcs=bcs, T_ref=start)
    pts, stop, msg = [], None, "reached the end of the path"
    try:
        for T, r in sweep(mech, targets, param="T", mu=0.0, T=start, start=start):
            pts.append({"T": T, **_measure(mech, r.u, T, gel)})
    except ContinuationStopped as e:
        if e.last is not None:
            T, r = e.last
            stop = float(T)
            pts.append({"T": stop, **_measure(mech, r.u, stop, gel), "stop": True})
        msg = str(e)
    return pts, stop, msg


def fem_arclength(gel, case, start=300.0, end=310.0, lam0=None, cells=1):
    """The whole S-curve by pseudo-arc-length continuation (load.continuation = "arclength").

    ``case`` is ``"free"``, ``"uniaxial"`` (l3 = lam0 held) or ``"layer"`` (l1 = l2 = lam0
    held, thickness free).  The block is drawn in the swollen analytic state at ``start``
    and followed through both folds to ``end``.  Returns a dict: ``points`` (``T``, ``J``,
    ``lateral``, ``l3``, ``s33``, ``kind``, ``s``), ``folds`` [(J, T)], ``max_abs_T_err``
    (max over the path of ``|T - T(J)|`` against the explicit analytic curve, K),
    ``steps`` (points) and ``seconds``.
    """
    import time

    from splitgel.equilibrium import layer
    from splitgel.mechanics import arclength_path

    mesh = box((1.0, 1.0, 1.0), (cells,) * 3)
    sym = {"xmin": "symmetry", "ymin": "symmetry", "zmin": "symmetry"}
    if case == "free":
        eq = free_swelling(gel)
        l = free_state(gel, start).stretch
        F0, bcs = (l, l, l), sym
    elif case == "uniaxial":
        eq = uniaxial(gel, lam0)
        l = uniaxial_state(gel, lam0, start).extra["lateral_stretch"]
        F0, bcs = (l, l, lam0), {**sym, "zmax": ("stretch", 2, lam0)}
    else:
        eq = layer(gel, lam0)
        st = max((s for s in eq.states_at(start) if s.stable), key=lambda s: s.J)
        F0 = (lam0, lam0, st.extra["thickness_stretch"])
        bcs = {**sym, "xmax": ("stretch", 0, lam0), "ymax": ("stretch", 1, lam0)}
    mech = GelMechanics(mesh, gel, F0=F0, kind="3d", order=1, bcs=bcs, T_ref=start, rtol=1e-12)
    t0 = time.perf_counter()
    pts = [{"T": p.value, **_measure(mech, p.result.u, p.value, gel), "kind": p.kind, "s": p.arclength}
           for p in arclength_path(mech, start, end, param="T", mu=0.0)]
    seconds = time.perf_counter() - t0
    err = max(abs(p["T"] - float(eq.temperature(p["J"]))) for p in pts)
    return {"points": pts, "folds": [(p["J"], p["T"]) for p in pts if p["kind"] == "fold"],
            "max_abs_T_err": err, "steps": len(pts), "seconds": seconds}


def draw_arclength(ax, arc, y="J", scale=None, label="FEM arc length", **kw):
    """The FEM S-curve as a thin line with dots, its folds as open diamonds."""
    T = np.array([p["T"] for p in arc["points"]])
    v = np.array([p[y] for p in arc["points"]])
    if scale is not None:
        v = scale(T, v)
    (ln,) = ax.plot(T, v, ".-", ms=3, lw=0.7, label=label, **kw)
    fold = np.array([p["kind"] == "fold" for p in arc["points"]])
    ax.plot(T[fold], v[fold], "D", ms=6, mfc="none", color=ln.get_color())
    return ln


def _errors(pts, eq, uni):
    """Max relative FEM-vs-analytic error of the lateral stretch (and s33) over the points."""
    e_l = e_s = 0.0
    for p in pts:
        s = min(eq.states_at(p["T"]), key=lambda s: abs(s.J - p["J"]))
        if uni:
            l_a, s33 = s.extra["lateral_stretch"], s.extra["s33"]
            e_s = max(e_s, abs(p["s33"] - s33) / max(abs(s33), eq.gel.Nv))
        else:
            l_a = s.stretch
        e_l = max(e_l, abs(p["lateral"] / l_a - 1.0))
    return e_l, e_s


def _fold(eq, heating):
    tps = [tp for tp in eq.turning_points() if T_LO <= tp.T <= T_HI]
    return (max if heating else min)(tps, key=lambda tp: tp.T)


def uhyper_start(lam0, T, gel, steps=20):
    """The UHYPER route: isotropic free reference ``l_f(T) 1`` at T, then impose l3 = lam0.

    Returns a dict: ``l_iso`` (the isotropic reference stretch), ``reference_ok`` (an
    isotropic stress-free reference equal to the constrained state, ``l_f = lam0``, exists
    at this T), ``ramp_converged`` (Newton reached l3 = lam0 by ramping the held stretch at
    fixed T), ``J``/``lateral``/``s33`` of the end state if reached, and ``message``.
    Never raises for a numerical failure.
    """
    fs = free_swelling(gel)
    st = [s for s in fs.states_at(T) if s.stable]
    l_iso = max(st, key=lambda s: s.J).stretch
    out = {"lam0": lam0, "T": T, "l_iso": l_iso,
           "reference_ok": bool(any(abs(s.stretch - lam0) < 1e-9 for s in st))}
    mesh = box((1.0, 1.0, 1.0), (1, 1, 1))
    u, reached = None, l_iso
    for lam in np.linspace(l_iso, lam0, steps + 1)[1:]:
        bcs = {"xmin": "symmetry", "ymin": "symmetry", "zmin": "roller", "zmax": ("stretch", 2, float(lam))}
        mech = GelMechanics(mesh, gel, F0=l_iso, kind="3d", bcs=bcs, T_ref=T)
        r = mech.solve(mu=0.0, T=T, u0=u)
        if not r.converged:
            out.update(ramp_converged=False,
                       message=f"Newton failed imposing l3 = {lam:.4g} (last reached {reached:.4g}) "
                               f"from the isotropic reference l = {l_iso:.4g} at {T:g} K: {r.message}")
            return out
        u, reached = r.u, float(lam)
    m = _measure(mech, u, T, gel)
    out.update(ramp_converged=True, **{k: m[k] for k in ("J", "lateral", "s33")})
    ok = "exists" if out["reference_ok"] else f"does not exist (l_f = {l_iso:.4g} != {lam0:g})"
    out["message"] = (f"isotropic stress-free reference at l3 = {lam0:g} {ok}; ramping l3 from "
                      f"{l_iso:.4g} to {lam0:g} at {T:g} K converged (J = {m['J']:.6g}), "
                      "the element's reference is then a stressed state, not UHYPER's stress-free one")
    return out


def uhyper_reference_T(lam0, gel):
    """The T at which the isotropic free state has stretch lam0 (UHYPER's only stress-free start), or None.

    ``J = lam0^3``; for ``J <= 1`` (lam0 <= 1) there is none: J = 1 is the dry network.
    """
    J = lam0**3
    if J <= 1.0:
        return None
    T = float(free_swelling(gel).temperature(J))
    return T if np.isfinite(T) else None


def uhyper_sweeps(gel, lam0, cells=1, step=2.5):
    """From UHYPER's stress-free isotropic reference ``F0 = lam0 1`` at ``uhyper_reference_T``
    (held stretch lam0 = no imposed deformation), sweep to 310 K and to 283 K.

    Returns None when no such reference exists (lam0 <= 1), else a dict with the stop
    temperatures (None if the end was reached) and the max relative error of the lateral
    stretch against the analytic uniaxial curve.
    """
    Ts = uhyper_reference_T(lam0, gel)
    if Ts is None:
        return None
    out = {"T_ref": Ts}
    eq = uniaxial(gel, lam0)
    for name, end in (("heating", T_HI), ("cooling", T_LO)):
        tg = [t for t in _grid(Ts, end, step)]
        pts, stop, msg = fem_path(gel, "uniaxial", Ts, tg, cells, lam0=lam0, F0=(lam0,) * 3)
        out[name] = {"stop_T": stop, "reached": pts[-1]["T"], "max_rel_err_lateral": _errors(pts, eq, True)[0],
                     "message": msg}
    return out


def uhyper_table(gel, cases=((1.0, 283.0), (1.0, 310.0), (2.0, 283.0), (2.0, 310.0))):
    rows = []
    for lam0, T in cases:
        uh = uhyper_start(lam0, T, gel)
        ua = uniaxial_state(gel, lam0, T)
        uh_ok = uh["ramp_converged"] and abs(uh["J"] / ua.J - 1.0) < 1e-6
        rows.append({
            "case": f"lam0={lam0:g}, T={T:g} K",
            "uhyper_reference": (f"isotropic l_f = {uh['l_iso']:.4f}: "
                                 + ("matches lam0" if uh["reference_ok"]
                                    else "no stress-free isotropic reference at lam0")),
            "uhyper_ramp": ("converged to the analytic state" if uh_ok else
                            ("converged to another state" if uh["ramp_converged"] else "Newton failed")),
            "umat": f"F0 = ({ua.extra['lateral_stretch']:.4f}, {ua.extra['lateral_stretch']:.4f}, {lam0:g}): "
                    "stress-free anisotropic start",
            "uhyper": uh,
        })
    return rows


def main(out_dir, cells=2, step=2.5) -> dict:
    """Write ``fem_fig3.png``, ``fem_fig4.png``, ``fem_fig5.png``, ``uhyper_contrast.md``; return numbers."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    gel = Gel.preset("B03")
    res = {}
    heat, cool = _grid(T_LO, T_HI, step), _grid(T_HI, T_LO, step)

    # Fig. 3: free swelling
    eq = free_swelling(gel)
    fig, ax = new_figure()
    draw(ax, eq, T_LO - 2, T_HI + 2, y="J", label="analytic", color="k")
    for name, start, tg, heating, mk in (("heating", T_LO, heat, True, "s"), ("cooling", T_HI, cool, False, "^")):
        pts, stop, msg = fem_path(gel, "free", start, tg, cells)
        tp = _fold(eq, heating)
        e_l, _ = _errors(pts, eq, False)
        ax.plot([p["T"] for p in pts], [p["J"] for p in pts], mk, label=f"FEM {name}, stops {stop:.4f} K")
        if stop is not None:
            ax.axvline(stop, ls=":", lw=0.8, color="0.5")
        res[f"free_{name}"] = {"stop_T": stop, "turning_T": tp.T, "stop_minus_turning": (stop or np.nan) - tp.T,
                               "max_rel_err_stretch": e_l, "points": len(pts), "message": msg}
    arc = fem_arclength(gel, "free", 300.0, T_HI)
    draw_arclength(ax, arc, label=f"FEM arc length, max |T - T(J)| = {arc['max_abs_T_err']:.1e} K")
    res["free_arclength"] = {k: v for k, v in arc.items() if k != "points"}
    ax.set_yscale("log")
    ax.set_xlabel("T (K)")
    ax.set_ylabel("J")
    ax.legend(fontsize=7)
    ax.set_title("Fig. 3: free swelling, FEM over analytic (o turning points, diamonds FEM folds)", fontsize=9)
    res["fig3_png"] = str(save(fig, out_dir / "fem_fig3.png"))

    # Figs. 4, 5: uniaxial
    fig4, (axJ, axl) = new_figure(figsize=(10.0, 4.2), ncols=2)
    fig5, ax5 = new_figure()
    for lam0 in LAM0S:
        eq = uniaxial(gel, lam0)
        draw(axJ, eq, T_LO - 2, T_HI + 2, y="J", label=f"lam0 = {lam0:g}")
        draw(axl, eq, T_LO - 2, T_HI + 2, y="lateral_stretch", label=f"lam0 = {lam0:g}")
        draw(ax5, eq, T_LO - 2, T_HI + 2, y="s33", label=f"lam0 = {lam0:g}", scale=lambda T, s: s * T / T0)
        arc = fem_arclength(gel, "uniaxial", 300.0, T_HI, lam0=lam0)
        lab = f"FEM arc length lam0={lam0:g}"
        draw_arclength(axJ, arc, label=lab)
        draw_arclength(axl, arc, y="lateral", label=lab)
        draw_arclength(ax5, arc, y="s33", scale=lambda T, s: s * T / T0, label=lab)
        res[f"uniaxial_lam0={lam0:g}_arclength"] = {k: v for k, v in arc.items() if k != "points"}
        for name, start, tg, heating, mk in (("heating", T_LO, heat, True, "s"),
                                             ("cooling", T_HI, cool, False, "^")):
            pts, stop, msg = fem_path(gel, "uniaxial", start, tg, cells, lam0=lam0)
            tp = _fold(eq, heating)
            e_l, e_s = _errors(pts, eq, True)
            Ts = [p["T"] for p in pts]
            lab = f"FEM lam0={lam0:g} {name}"
            axJ.plot(Ts, [p["J"] for p in pts], mk, ms=4, label=lab)
            axl.plot(Ts, [p["lateral"] for p in pts], mk, ms=4, label=lab)
            ax5.plot(Ts, [p["s33"] * p["T"] / T0 for p in pts], mk, ms=4, label=lab)
            res[f"uniaxial_lam0={lam0:g}_{name}"] = {
                "stop_T": stop, "turning_T": tp.T, "stop_minus_turning": (stop or np.nan) - tp.T,
                "max_rel_err_lateral": e_l, "max_rel_err_s33": e_s, "points": len(pts), "message": msg}
    axJ.set_yscale("log")
    for a, lab in ((axJ, "J"), (axl, "lateral stretch"), (ax5, "s33 (kT0/nu), T0 = 300 K")):
        a.set_xlabel("T (K)")
        a.set_ylabel(lab)
        a.legend(fontsize=6)
    fig4.suptitle("Fig. 4: uniaxial l3 = lam0, FEM (UMAT-style anisotropic start) over analytic", fontsize=9)
    ax5.set_title("Fig. 5: s33, FEM over analytic", fontsize=9)
    res["fig4_png"] = str(save(fig4, out_dir / "fem_fig4.png"))
    res["fig5_png"] = str(save(fig5, out_dir / "fem_fig5.png"))

    # the layer bonded at 303 K (lateral stretch = the free stretch there): numbers only
    arc = fem_arclength(gel, "layer", 303.0, T_HI, lam0=free_swelling(gel).state(303.0).stretch)
    res["layer_303K_arclength"] = {k: v for k, v in arc.items() if k != "points"}

    # UHYPER contrast
    rows = uhyper_table(gel)
    lines = ["# UHYPER (isotropic reference) vs UMAT (anisotropic start)", "",
             "| case | UHYPER: stress-free isotropic reference | UHYPER: ramp l3 at fixed T | UMAT route |",
             "|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['case']} | {r['uhyper_reference']} | {r['uhyper_ramp']} | {r['umat']} |")
    lines += [""] + [f"- {r['case']}: {r['uhyper']['message']}" for r in rows]
    (out_dir / "uhyper_contrast.md").write_text("\n".join(lines) + "\n")
    lines += ["", "UHYPER's own start (stress-free isotropic reference equal to the constrained state, "
              "F0 = lam0 1, J = lam0^3):"]
    res["uhyper_reference"] = {}
    for lam0 in LAM0S:
        sw = uhyper_sweeps(gel, lam0, cells=1)
        res["uhyper_reference"][f"lam0={lam0:g}"] = sw
        if sw is None:
            lines.append(f"- lam0 = {lam0:g}: impossible at every T: J = lam0^3 = {lam0**3:g} is the dry "
                         "network (m1 -> -inf), no free-swelling state has it.")
        else:
            h, c = sw["heating"], sw["cooling"]
            lines.append(
                f"- lam0 = {lam0:g}: reference exists only at T = {sw['T_ref']:.4f} K (swollen branch). "
                f"Heating from it stops at {h['reached']:.4f} K (the swollen-branch fold, analytic 306.0883 K); "
                f"cooling reaches {c['reached']:g} K. Above the transition (T > 305.8051 K) the only "
                "isotropic free state is collapsed (l_f = 1.0999 at 310 K), so no reference at stretch 2 "
                "exists there and the collapsed branch cannot be started.")
    (out_dir / "uhyper_contrast.md").write_text("\n".join(lines) + "\n")
    res["uhyper_table"] = [{k: v for k, v in r.items() if k != "uhyper"} for r in rows]
    res["uhyper_md"] = str(out_dir / "uhyper_contrast.md")
    return res


if __name__ == "__main__":
    import sys

    for k, v in main(sys.argv[1] if len(sys.argv) > 1 else "figures").items():
        print(f"{k}: {v}")
