"""Static scenes: FEM equilibria along ``load.T`` (or ``load.mu``), no transport built."""

from __future__ import annotations

import logging

import numpy as np

from ..errors import InputError
from .directory import RunDirectory
from .frames import FieldWriter
from .probes import Probes
from .setup import as_setup, build_mechanics, build_mesh, probe_points

log = logging.getLogger(__name__)


def build_static(scene) -> dict:
    """What a static scene builds: ``mesh``, ``F0``, probe ``points``, ``mech``, ``probes``.

    ``scene``: a :class:`~splitgel.run.model.RunSetup` or a resolved scene.
    """
    setup = as_setup(scene)
    mesh = build_mesh(setup)
    points = probe_points(setup, mesh)
    mech = build_mechanics(setup, mesh)
    return {"mesh": mesh, "F0": setup.F0, "points": points, "mech": mech,
            "probes": Probes(points, mesh, mech, (), setup.scene.kind)}


def static_points(scene, built: dict | None = None):
    """Build a static scene and follow its load path; yield one point per converged load value.

    Each point is a dict: ``value`` (the load value), ``param`` (``"T"`` or ``"mu"``),
    ``u``, ``fields`` (the mechanics' cell fields), ``mu``, ``T``, ``probes``
    (``{probe: {quantity: value}}``), ``row`` (the history row), ``result`` (the
    Newton result), ``mech`` (the mechanics); arc-length paths (``load.continuation =
    "arclength"``) add ``arclength``, ``dparam_ds`` and ``kind`` (``"start"``, ``"point"``,
    ``"fold"``, ``"end"``), and the row gets ``arclength``, ``dparam_ds`` and ``fold``.
    With ``stability.monitor`` the row gets ``stability.lambda_min`` and
    ``stability.negative`` (None where not computed).  With ``stability.on_loss =
    "perturb"`` the first point past a loss of stability that is not a limit point is
    replaced by the branch switch of :func:`_switch_branch` (the row gets
    ``stability.perturbed`` = 1 there, 0 elsewhere, and ``built["perturbations"]`` the
    record), and the path goes on from the state found.  Nothing is written.  ``built`` is :func:`build_static`'s result
    (built here if not given).

    Raises
    ------
    ContinuationStopped
        The path could not be continued; its ``stopped_at`` holds the load value and mean J
        of the last converged point (None if there was none).
    """
    from ..mechanics import ContinuationStopped

    setup = as_setup(scene)
    built = built or build_static(setup)
    mech, probe_at, points = built["mech"], built["probes"], built["points"]
    param = setup.load_param
    T0, mu0 = setup.initial.T, setup.initial.mu
    arc = setup.arclength
    path = setup.load_path
    direction = 1.0 if not path or path[-1] >= (T0 if param == "T" else mu0) else -1.0
    monitor = built.get("stability")
    st = setup.stability
    if monitor is None and st.monitor:
        from ..mechanics.stability import StabilityMonitor

        monitor = built["stability"] = StabilityMonitor(mech, every=st.every, modes=st.modes)
    stop_on_loss = monitor is not None and st.on_loss == "stop"
    perturb = monitor is not None and st.on_loss == "perturb"
    switches = built.setdefault("perturbations", [])
    restart = []  # (value, u) of a switched state: the path generator goes on from there
    try:
        for value, res, extra in (_arclength_path if arc else _parameter_path)(setup, mech, param, restart):
            T = value if param == "T" else T0
            mu = value if param == "mu" else mu0
            fields = mech.cell_fields(res.u, mu, T)
            row = {"t_s": 0.0, "tbar": 0.0, "dt": 0.0, "T": T, "mu": mu,
                   "volume_ratio": mech.volume_ratio(res.u), "J_mean": float(np.mean(fields["J"])),
                   "newton_iterations": res.iterations}
            if arc:
                # fold = 1 on the located limit points (dparam_ds = 0 there), 0 elsewhere
                row.update({"arclength": extra["arclength"], "dparam_ds": extra["dparam_ds"],
                            "fold": 1 if extra["kind"] == "fold" else 0})
            if monitor is not None:
                # None (an empty cell, never NaN) on the points not monitored; a parameter path is a
                # graph over the parameter (a fold stops it), so its dparam/ds keeps the sign of the
                # path's direction and a crossing between two of its points is a bifurcation
                n_losses = len(monitor.losses)
                lam = monitor(res.u, mu, T, value, extra.get("dparam_ds", direction))
                row.update({"stability.lambda_min": lam,
                            "stability.negative": monitor.negative if lam is not None else None})
                if perturb:
                    new = [e for e in monitor.losses[n_losses:] if e["event"] == "loss"]
                    row["stability.perturbed"] = 0
                    if new and not switches and not new[0]["kind"].startswith("limit point"):
                        res, rec = _switch_branch(setup, built, res, mu, T, value, new[0])
                        switches.append(rec)
                        if rec["switched"]:
                            fields = mech.cell_fields(res.u, mu, T)
                            row.update({"volume_ratio": mech.volume_ratio(res.u),
                                        "J_mean": float(np.mean(fields["J"])),
                                        "stability.lambda_min": rec["lambda_min_after"],
                                        "stability.negative": rec["negative_after"], "stability.perturbed": 1})
                            restart.append((value, res.u, extra))
            probes = probe_at.values(res.u, mu, T, with_mu=False, with_T=False) if points else {}
            row.update(Probes.columns(probes))
            yield {"value": value, "param": param, "u": res.u, "fields": fields, "mu": mu, "T": T,
                   "probes": probes, "row": row, "result": res, "mech": mech, **extra}
            lost = [e for e in monitor.losses if e["event"] == "loss"] if stop_on_loss else []
            if lost:
                # stability.on_loss = "stop": the path ends at the first point past the loss
                built["stopped_on_loss"] = lost[0]
                log.info("stability.on_loss = stop: the path ends at %s = %s", param, value)
                return
    except ContinuationStopped as stop:
        stop.stopped_at = None
        if stop.last is not None:
            value, res = stop.last
            T = value if param == "T" else T0
            mu = value if param == "mu" else mu0
            stop.stopped_at = {param: float(value), "J_mean": float(np.mean(mech.cell_fields(res.u, mu, T)["J"]))}
        raise


def _parameter_path(setup, mech, param, restart=None):
    """Today's stepping through the listed load values: ``(value, NewtonResult, {})``.

    ``restart``: a list the consumer may fill with ``(value, u, extra)`` after a point (a
    branch switch there); the stepping then goes on through the remaining values from
    ``u`` at ``value``.
    """
    from ..mechanics import sweep

    T0, mu0 = setup.initial.T, setup.initial.mu
    targets = list(setup.load_path)
    start, u0, done = (T0 if param == "T" else mu0), None, 0
    while done < len(targets):
        for value, res in sweep(mech, targets[done:], param=param, mu=mu0, T=T0, start=start, u0=u0):
            done += 1
            yield value, res, {}
            if restart:
                start, u0, _ = restart.pop()
                break
        else:
            return


def _arclength_path(setup, mech, param, restart=None):
    """Pseudo-arc-length from ``load.<param>[0]`` to ``load.<param>[1]``: ``(value, NewtonResult, extra)``.

    ``extra`` holds ``arclength``, ``dparam_ds`` and ``kind`` (``"start"``, ``"point"``,
    ``"fold"``, ``"end"``).  A start away from the mesh state's value is first reached by
    parameter stepping (the mesh state is an equilibrium only at ``initial``).
    ``restart`` as in :func:`_parameter_path`: the path is then continued by arc length
    from the switched state (its arc length counted on from the switch point).
    """
    from ..mechanics import sweep
    from ..mechanics.arclength import arclength_path

    ld = setup.load
    T0, mu0 = setup.initial.T, setup.initial.mu
    start, end = setup.load_path
    here = T0 if param == "T" else mu0
    u0 = None
    if start != here:
        for _, res in sweep(mech, [start], param=param, mu=mu0, T=T0, start=here):
            u0 = res.u
    s0, first = 0.0, True
    while True:
        for p in arclength_path(mech, start, end, param=param, mu=mu0, T=T0, u0=u0, ds0=ld.ds0,
                                ds_min=ld.ds_min, ds_max=ld.ds_max, max_steps=ld.max_steps):
            if p.kind == "start" and not first:
                continue  # the switched state, already yielded
            yield p.value, p.result, {"arclength": s0 + p.arclength, "dparam_ds": p.dparam_ds, "kind": p.kind}
            if restart:
                start, u0, extra = restart.pop()
                s0, first = extra["arclength"], False
                break
        else:
            return


def _switch_branch(setup, built, res, mu, T, value, loss):
    """``stability.on_loss = "perturb"``: leave the unstable state ``res.u`` along the critical mode.

    ``u + a phi`` (``phi`` the monitor's mode of lambda_min, largest component 1; ``a`` =
    ``stability.perturb_amplitude``, 0: 1e-3 x the shortest element edge) is the start of
    :func:`splitgel.mechanics.branch.stabilised_solve`, a descent on the energy: plain
    Newton from there returns to the unstable state, the descent ends on a stable one.

    Returns
    -------
    (NewtonResult, dict)
        The result to go on with (the switched state, or ``res`` unchanged if the
        descent failed) and the record for summary.json.
    """
    from ..mechanics.branch import default_amplitude, stabilised_solve
    from ..mechanics.stability import lowest_eigenvalues

    mech, mon = built["mech"], built["stability"]
    param = setup.load_param
    amp = setup.stability.perturb_amplitude or default_amplitude(built["mesh"])
    rec = {param: float(value), "amplitude": float(amp), "loss": loss, "lambda_min_before": mon.last[0],
           "negative_before": mon.negative, "switched": False}
    # the eigensolver's sign of the mode is arbitrary (a random Lanczos start) and +phi, -phi may lead
    # to different states: the largest component is made positive, so that a run repeats
    phi = mon.mode * (1.0 if mon.mode[int(np.argmax(np.abs(mon.mode)))] > 0 else -1.0)
    new = stabilised_solve(mech, mu, T, res.u + amp * phi, M=mon.M)
    rec.update({"descent_iterations": new.iterations, "message": new.message})
    if not new.converged:
        log.warning("stability.on_loss = perturb at %s = %s: %s; the path goes on unperturbed", param, value,
                    new.message)
        return res, rec
    w, _, neg = lowest_eigenvalues(mech.tangent(new.u, mu, T), mon.M, mech.free, mon.modes)
    # the next crossing is judged against the switched state
    mon.last = (float(w[0]), value, mon.last[2], neg if neg is not None else int(w[0] < 0))
    mon.negative = neg
    rec.update({"switched": True, "lambda_min_after": float(w[0]), "negative_after": neg,
                "max_change": float(np.max(np.abs(new.u - res.u)))})
    log.warning("stability.on_loss = perturb at %s = %s: perturbed by %.3g x the critical mode, stable state "
                "after %d descent iterations (lambda_min %.3g, largest displacement change %.3g)", param, value,
                amp, new.iterations, w[0], rec["max_change"])
    new.time_assembly += res.time_assembly
    new.time_solve += res.time_solve
    return new, rec


def run_static(scene, out, progress, resume: bool = False) -> dict:
    """Run the static ``scene`` into ``out``; return the summary (see :func:`iter_static`)."""
    gen = iter_static(scene, out, progress, resume=resume)
    while True:
        try:
            next(gen)
        except StopIteration as done:
            return done.value


def iter_static(scene, out, progress, resume: bool = False, reraise: bool = False):
    """Run the static ``scene`` into ``out``, yielding each point of :func:`static_points` once written.

    The generator returns the summary (also in summary.json).  A caller that stops
    iterating early gets a summary with status ``"interrupted"``; with ``reraise`` a
    :class:`ContinuationStopped` is raised again after the summary is saved.
    """
    from ..mechanics import ContinuationStopped

    if resume:
        raise InputError("--resume applies to transient scenes; a static sweep is rerun from its start")
    setup = as_setup(scene)
    built = build_static(setup)
    rd = RunDirectory(out, setup)
    writer = FieldWriter(rd, built["mesh"], built["mech"]) if setup.output.xdmf else None
    param = setup.load_param
    targets = setup.load_path
    steps, final, probes, status, message = 0, {}, {}, "ok", "done"
    stopped_at, ended = None, None
    newton_its, folds = [], []
    arc = setup.arclength
    try:
        for point in static_points(setup, built):
            res, row, value = point["result"], point["row"], point["value"]
            rd.timings["mechanics assembly"] += res.time_assembly
            rd.timings["mechanics solve"] += res.time_solve
            newton_its.append(res.iterations)
            probes = point["probes"]
            rd.history_row(row)
            if writer:
                extra = None
                mon = built.get("stability")
                if mon is not None:
                    # the critical mode of lambda_min; zeros on the points not monitored
                    mode = mon.mode if mon.mode is not None else np.zeros_like(res.u)
                    extra = {"critical_mode": built["mech"].nodal_displacement(mode)}
                writer.write(steps, res.u, point["fields"], point["mu"], point["T"], point_data=extra)
            steps += 1
            final = {"volume_ratio": row["volume_ratio"], "J_mean": row["J_mean"], param: value}
            if arc:
                if point["kind"] == "fold":
                    folds.append({param: value, "J_mean": row["J_mean"], "arclength": point["arclength"]})
                progress.update(f"{param} = {value:.8g}  s = {point['arclength']:.4g}  ({len(folds)} folds)  "
                                f"newton {res.iterations}")
            else:
                progress.update(f"{param} = {value:.6g}  ({steps}/{len(targets)})  newton {res.iterations}")
            yield point
        loss = built.get("stopped_on_loss")
        if loss is not None:
            message = (f"stopped at the first loss of stability (stability.on_loss = stop): {loss['kind']} "
                       f"between {param} = {loss['from']:.8g} and {loss['to']:.8g}")
    except ContinuationStopped as stop:
        status = "failed"
        message = f"continuation stopped: {stop}"
        log.info(message)  # the command line reports it once, on stderr
        stopped_at, ended = stop.stopped_at, stop
    except GeneratorExit:
        status, message = "interrupted", f"stopped by the caller after {steps} load points"
    finally:
        progress.done()
        if writer:
            writer.close()
        rd.close()
    extra = {"folds": folds} if arc else {}
    if built.get("stability") is not None:
        extra["stability"] = {"losses": built["stability"].losses}
        if setup.stability.on_loss == "perturb":
            extra["stability"]["perturbations"] = [
                {k: v for k, v in p.items()} for p in built.get("perturbations", [])]
    summary = rd.write_summary(status, message, steps, final, probes,
                               newton_iterations=newton_its, F0=list(built["F0"]), stopped_at=stopped_at, **extra)
    _figure(rd, setup, param, stopped_at)
    if reraise and ended is not None:
        raise ended
    return summary


def _figure(rd, setup, param, stopped_at=None):
    """figures/path.png: J_mean along the FEM path, over the analytic curve where one applies.

    With ``initial.stretch = "free"``, ``"uniaxial"`` or ``"layer"`` the scene is meant to
    follow that homogeneous state, so its analytic branches (stable solid, unstable dashed)
    are drawn under the FEM points; a T path only.
    """
    from ..equilibrium import free_swelling, layer, uniaxial
    from ..equilibrium.plot import draw, new_figure, save
    from .figures import read_history

    if not setup.output.figures or not (rd.path / "history.csv").exists():
        return  # a run that failed before its first point has nothing to draw
    h = read_history(rd.path / "history.csv")
    if not h:
        return
    fig, ax = new_figure((5.5, 4.2))
    ini = setup.initial
    kind = ini.stretch if isinstance(ini.stretch, str) else None
    if param == "T" and kind is not None:
        gel = setup.gel
        eq = {"free": lambda: free_swelling(gel, ini.mu), "uniaxial": lambda: uniaxial(gel, ini.lam0, ini.mu),
              "layer": lambda: layer(gel, ini.lam0, ini.mu)}[kind]()
        lo, hi = min(h["T"].min(), ini.T), max(h["T"].max(), ini.T)
        draw(ax, eq, lo - 1.0, hi + 1.0, label=f"analytic ({kind})", color="0.4")
    if "arclength" in h:
        # the path in arc-length order: a line shows how it turns at the folds
        ax.plot(h[param], h["J_mean"], "o-", ms=3, lw=0.8, label="FEM arc-length path (mean J)")
        fold = h["fold"] == 1
        if fold.any():
            ax.plot(h[param][fold], h["J_mean"][fold], "D", ms=6, mfc="none", label="FEM folds")
    else:
        ax.plot(h[param], h["J_mean"], "o", ms=4, label="FEM (mean J)")
    if stopped_at:
        ax.plot(stopped_at[param], stopped_at["J_mean"], "rx", ms=8,
                label=f"FEM path stops ({param} = {stopped_at[param]:.5g})")
    ax.set_xlabel("T (K)" if param == "T" else "mu (kT)")
    ax.set_ylabel("J = V / V_dry")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save(fig, rd.path / "figures" / "path.png")
