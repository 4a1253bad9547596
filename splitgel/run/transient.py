"""Transient scenes: method 1, method 2, both at once, or heat alone.

Builds only what ``scene.physics`` lists, drives it with
:class:`~splitgel.coupling.OperatorSplit`, and turns the generator's states into
history rows, XDMF frames, checkpoints and progress.  Ctrl-C and numerical
failures keep what was computed: a checkpoint of the last accepted step and a
summary saying how it ended.
"""

from __future__ import annotations

import logging
from contextlib import nullcontext

import numpy as np

from ..coupling import FrozenMechanics, OperatorSplit
from ..coupling.driver import CoupledState
from ..errors import NumericalFailure
from ..material.thermal import dry_ratios
from .directory import RunDirectory
from .fields import FieldTransfer
from .frames import FieldWriter
from .interrupt import StopRequest, stop_between_steps
from .probes import Probes
from .setup import as_setup, build_mechanics, build_mesh, probe_points

log = logging.getLogger(__name__)


class TransientStability:
    """``stability.*`` in a transient run: the drained tangent's lowest eigenvalues every N steps.

    At every ``stability.every``-th accepted step the accepted state's drained tangent
    (at its mu and T) is checked by :class:`~splitgel.mechanics.stability.StabilityMonitor`.
    A change of the number of negative eigenvalues is an event (``loss`` or ``regain``),
    logged with the time, lambda_min and the region of the critical mode, and listed in
    summary.json under ``stability.losses`` (as for static paths).  ``on_loss``:
    ``"report"`` goes on; ``"stop"`` ends the run after that step (status ok);
    ``"perturb"`` moves the state ``perturb_amplitude`` x the critical mode (largest
    component 1), relaxes it to a stable equilibrium at the same fields and starts the next
    step from there (:meth:`_switch`).
    """

    def __init__(self, scene, mech, time_scale_s: float):
        from ..mechanics.branch import default_amplitude
        from ..mechanics.stability import StabilityMonitor

        st = as_setup(scene).stability
        self.every, self.on_loss = int(st.every), st.on_loss
        self.monitor = StabilityMonitor(mech, every=1, modes=st.modes)
        self.mech, self.time_scale_s = mech, time_scale_s
        self.amplitude = st.perturb_amplitude or default_amplitude(mech.mesh)
        #: the loss that ends the run (on_loss = "stop")
        self.stopped = None
        #: the displacement to add before the next step (on_loss = "perturb")
        self.kick = None

    def columns(self, state: CoupledState) -> dict:
        """The history cells of this state (empty where not computed); acts on a new loss."""
        from ..mechanics.stability import describe_region

        if state.step % self.every:
            return {"stability.lambda_min": None, "stability.negative": None}
        seen = len(self.monitor.losses)
        first = self.monitor.last is None
        lam = self.monitor(state.u, state.mu, state.T, value=state.t)
        if first and self.monitor.negative:
            # nothing before it to compare with: a state that is unstable when first seen is a loss too
            self.monitor.losses.append({"event": "loss", "kind": "unstable when first monitored", "from": None,
                                        "to": state.t, "lambda_min": [None, lam],
                                        "negative": [None, self.monitor.negative], "region": self.monitor.region()})
        for ev in self.monitor.losses[seen:]:
            ev.update(tbar=state.t, t_s=state.t * self.time_scale_s, step=state.step)
            log.warning("stability %s at tbar = %.6g (step %d): lambda_min = %.4g, %s negative eigenvalue(s); %s",
                        ev["event"], state.t, state.step, lam, self.monitor.negative, describe_region(ev["region"]))
            if ev["event"] != "loss" or self.stopped is not None:
                continue
            if self.on_loss == "stop":
                self.stopped = ev
            elif self.on_loss == "perturb":
                self.kick = self._switch(state, ev)
        return {"stability.lambda_min": lam, "stability.negative": self.monitor.negative}

    def _switch(self, state: CoupledState, ev: dict):
        """The change of displacement the next step starts with, off the unstable state.

        Newton started at ``u + a phi`` returns to the unstable equilibrium (its step undoes
        the perturbation, :mod:`splitgel.mechanics.branch`), so the perturbed state is first
        relaxed at the state's own mu and T by the energy descent of
        :func:`~splitgel.mechanics.branch.stabilised_solve`, which ends on a stable
        equilibrium; the next step starts from there.  The accepted state itself is not
        changed, so the solvent ledger is untouched.  If the descent fails, the next step
        starts from ``u + a phi``.
        """
        from ..mechanics.branch import stabilised_solve

        mode = self.monitor.mode
        # a fixed sign (largest component positive) so that a run repeats: +phi and -phi may differ
        phi = mode * (1.0 if mode[int(np.argmax(np.abs(mode)))] > 0 else -1.0)
        a = self.amplitude
        new = stabilised_solve(self.mech, state.mu, state.T, state.u + a * phi, M=self.monitor.M)
        ev.update(perturbed=a, switched=bool(new.converged), descent_iterations=new.iterations)
        if not new.converged:
            log.warning("stability.on_loss = perturb at tbar = %.6g: %s; the next step starts %.3g along the "
                        "critical mode", state.t, new.message, a)
            return a * phi
        kick = new.u - state.u
        ev["max_change"] = float(np.max(np.abs(kick)))
        log.warning("stability.on_loss = perturb at tbar = %.6g: a stable state %.3g away (largest displacement "
                    "change) after %d descent iterations; the next step starts there", state.t, ev["max_change"],
                    new.iterations)
        return kick

    def frame_data(self, state: CoupledState) -> dict:
        """fields.xdmf's ``critical_mode``: the mode of the newest monitored state (zeros before the first)."""
        # the monitor is called on monitored steps only, so its mode is the newest one
        mode = self.monitor.mode if self.monitor.mode is not None else np.zeros_like(state.u)
        return {"critical_mode": self.mech.nodal_displacement(mode)}

    def take_kick(self):
        """The displacement to add before the next step (None: none), once."""
        k, self.kick = self.kick, None
        return k

    def summary(self) -> dict:
        return {"losses": self.monitor.losses}


def diagnose(mech, state: CoupledState, start: CoupledState | None = None) -> str:
    """What the drained tangent says about a state where the run failed: one sentence.

    A failure after a loss of positive definiteness is a mechanical instability, not a
    numerical accident; the sentence names the lowest eigenvalue and where its mode lives.
    A lowest eigenvalue far below that of ``start`` (the run's first state) means the state
    is near a limit point of the drained equilibrium: the branch it follows ends there.
    Empty when the mesh is too large for the eigenvalue solve or the solve fails.
    """
    from ..mechanics.stability import describe_region, lowest_eigenvalues, mass_matrix, mode_region

    if mech.ndofs > DIAGNOSE_MAX_DOFS:
        return ""
    M = mass_matrix(mech)

    def lowest(s):
        w, vec, neg = lowest_eigenvalues(mech.tangent(s.u, s.mu, s.T), M, mech.free, modes=1)
        return float(w[0]), vec[:, 0], neg

    try:
        lam, mode, neg = lowest(state)
        lam0 = lowest(start)[0] if start is not None and start is not state else None
    except Exception as exc:  # noqa: BLE001 - a diagnosis must not hide the failure it explains
        log.debug("no stability diagnosis: %s", exc)
        return ""
    region = describe_region(mode_region(mech.basis, mode, boundaries=mech.mesh.boundaries))
    if lam > 0 and not neg:
        text = f"the drained tangent of the last accepted state is positive definite (lambda_min = {lam:.3g}"
        if lam0 is not None and lam0 > 0 and lam < NEAR_FOLD * lam0:
            return (text + f", down from {lam0:.3g} at tbar = {start.t:.6g}): the drained equilibrium is close to a "
                    f"limit point, where the branch it follows ends; {region}")
        return text + "): not a mechanical instability"
    return (f"the mechanics lost stability: the drained tangent of the last accepted state has lambda_min = "
            f"{lam:.3g} ({neg if neg is not None else 'some'} negative eigenvalue(s)); {region}")


#: lambda_min below this fraction of its value at the start reads as the approach to a limit point
NEAR_FOLD = 0.02
#: the failure diagnosis solves two eigenproblems up to this size (shift-invert with a direct
#: factorisation: some 10-30 s each at 14.7k 3-D Q2 dofs, minutes at 47k)
DIAGNOSE_MAX_DOFS = 20000


class TransientRun:
    """Everything a transient scene builds, and the initial fields.

    ``scene``: a :class:`~splitgel.run.model.RunSetup` or a resolved scene.
    """

    def __init__(self, scene):
        from ..transport import HeatTransport, SolventTransport

        self.setup = setup = as_setup(scene)
        self.gel = gel = setup.gel
        self.mesh = mesh = build_mesh(setup)
        self.F0, self.J0 = F0, J0 = setup.F0, setup.J0
        ncells, dim = mesh.t.shape[1], mesh.p.shape[0]
        self.ncells = ncells
        T1, mu_bath = setup.bath.T, setup.bath.mu
        faces = list(setup.bath.faces)
        axisym = setup.scene.kind == "axisymmetric"
        sv = setup.solver
        self.has_mech, self.has_diff, self.has_heat = setup.has_mechanics, setup.has_diffusion, setup.has_heat
        # input checks first: nothing is built for a scene that is going to be refused
        self.points = probe_points(setup, mesh)
        if self.has_mech:
            self.mech = build_mechanics(setup, mesh, reuse_factorization=sv.reuse_factorization)
        else:
            Ibar0 = float(np.sum(np.square(F0)) / J0 ** (2 / 3))
            self.mech = FrozenMechanics(ncells, dim, J0, Ibar0)
        T_gel, mu_gel = setup.T_init, setup.mu_init
        # heat conduction keeps T between its initial and bath values, and so do its point values
        T_range = (min(float(T_gel), float(T1)), max(float(T_gel), float(T1)))
        self.probes = Probes(self.points, mesh, self.mech if self.has_mech else None, faces, setup.scene.kind, J0,
                             T_range)
        self.mu_bath, self.T_bath = float(mu_bath), float(T1)
        if self.has_mech and sv.field_transfer != "constant":
            self.mech = FieldTransfer(self.mech, faces, mu_bath, T1, T_range, sv.field_transfer)
        self.T_init = np.full(ncells, float(T_gel))
        self.mu_init = np.full(ncells, float(mu_gel))
        # a checkpoint written before solver.transport_engine existed resumes on its default, the engine it ran
        engine = sv.transport_engine
        self.solvent = None
        if self.has_diff:
            self.solvent = SolventTransport(mesh, faces, mu_bath, J0=J0, axisymmetric=axisym,
                                            engine=engine, solver=sv.transport,
                                            tol=sv.transport_tol, nonorthogonal=sv.nonorthogonal)
        self.heat = None
        if self.has_heat:
            self.heat = HeatTransport(mesh, gel.D, bath_faces=faces, T_bath=T1, axisymmetric=axisym,
                                      engine=engine, solver=sv.transport,
                                      tol=sv.transport_tol, nonorthogonal=sv.nonorthogonal)
        self.split = OperatorSplit(self.mech, gel, J0, solvent=self.solvent, heat=self.heat,
                                   control=setup.step_control, mu_bath=mu_bath, T_bath=T1, mu_init=mu_gel,
                                   T_init=T_gel, mu_scale=setup.mu_scale, T_scale=setup.T_scale)
        self.time_scale_s = setup.time_scale_s
        self.stability = TransientStability(setup, self.mech, self.time_scale_s) \
            if self.has_mech and setup.stability.monitor else None

    def initial_state(self) -> CoupledState:
        u0 = None if self.has_mech else np.zeros(1)
        state = self.split.initial_state(u0, self.mu_init, self.T_init)
        self._bath_acts()
        return state

    def _bath_acts(self):
        if isinstance(self.mech, FieldTransfer):
            self.mech.bath_acts = True

    def state_from_checkpoint(self, arrays: dict, meta: dict) -> CoupledState:
        self._bath_acts()
        u, mu, T = arrays["u"], arrays["mu"], arrays["T"]
        fields = self.mech.cell_fields(u if self.has_mech else None, mu, T)
        return CoupledState.restore(arrays, meta, fields)

    def probe_values(self, state: CoupledState) -> dict:
        """``{probe: {quantity: value}}`` at the probe points (see :mod:`splitgel.run.probes`)."""
        return self.probes.values(state.u, state.mu, state.T, self.mu_bath, self.T_bath,
                                  with_mu=self.has_diff, with_T=self.has_heat)

    def row(self, state: CoupledState) -> dict:
        f = state.fields
        vol = self.mech.volume_ratio(state.u) if self.has_mech else 1.0
        v_dry, m_dry = dry_ratios(vol, self.J0)
        row = {"t_s": state.t * self.time_scale_s, "volume_ratio_dry": v_dry, "mass_ratio_dry": m_dry,
               "tbar": state.t, "dt": state.stats.dt, "volume_ratio": vol, "J_mean": float(np.mean(f["J"])),
               "fs_iterations": state.stats.fs_iterations,
               "newton_iterations": state.stats.newton_iterations}
        row.update(Probes.columns(self.probe_values(state)))
        if self.has_diff:
            row["mass_error"] = state.mass_error
        if self.stability is not None:
            row.update(self.stability.columns(state))
        return row


def _refuse_nonfinite(row: dict, s: CoupledState) -> None:
    """A state with a non-finite output is a numerical failure before anything of it is written."""
    bad = [k for k, v in row.items() if isinstance(v, float) and not np.isfinite(v)]
    bad += [k for k, v in s.fields.items() if not np.all(np.isfinite(np.asarray(v)))]
    if bad:
        raise NumericalFailure(f"non-finite {', '.join(bad[:4])} at tbar = {s.t:.6g}", {"t": s.t, "quantity": bad[0]})


def _loop(tr, state, rd, writer, progress, resume, checkpoint, stop, box):
    """Drive the integrator; ``box["last"]`` is always a state whose outputs are all written.

    Yields each state once its outputs are written (the checkpointed state of a resume is
    not yielded again: it is already in history and fields).
    """
    outcfg, t_end = tr.setup.output, tr.setup.time.end
    first = True
    for _t, s in tr.split.run(state):
        if first and resume:
            first = False
            continue  # the checkpointed state is already in history and fields
        first = False
        row = tr.row(s)
        _refuse_nonfinite(row, s)
        rd.history_row(row)
        if writer and (s.step % outcfg.every == 0 or s.t >= t_end * (1 - 1e-12)):
            writer.write(s.t, s.u, s.fields, s.mu, s.T, point_data=tr.stability.frame_data(s) if tr.stability else None)
        box["last"] = s
        if outcfg.checkpoint_every and s.step % outcfg.checkpoint_every == 0:
            checkpoint(s)
        progress.update(f"tbar = {s.t:.4g} / {t_end:g}  dt = {s.stats.dt:.3g}  "
                        f"fs {s.stats.fs_iterations}  newton {s.stats.newton_iterations}")
        yield s
        if stop.requested or (tr.stability is not None and tr.stability.stopped is not None):
            return
        kick = tr.stability.take_kick() if tr.stability is not None else None
        if kick is not None:
            tr.split.perturb(kick)


def run_transient(scene, out, progress, resume: bool = False, source: dict | None = None) -> dict:
    """Run ``scene`` into the run directory ``out``; return the summary (see :func:`iter_transient`)."""
    gen = iter_transient(scene, out, progress, resume=resume, source=source)
    while True:
        try:
            next(gen)
        except StopIteration as done:
            return done.value


def iter_transient(scene, out, progress, resume: bool = False, source: dict | None = None,
                   handle_sigint: bool = True, reraise: bool = False):
    """Run ``scene`` into ``out``, yielding ``(TransientRun, CoupledState)`` after each written step.

    The generator returns the summary (also written to summary.json).  A caller that
    stops iterating early (``close()``) gets a checkpoint and a summary with status
    ``"interrupted"``, as for Ctrl-C.

    Parameters
    ----------
    handle_sigint : bool
        Turn the first Ctrl-C into a stop between steps.  Off for callers whose own code
        runs between the steps (a handler left installed there would swallow their Ctrl-C).
    reraise : bool
        After saving, raise the :class:`NumericalFailure` or ``KeyboardInterrupt`` that ended
        the run instead of only recording it: a caller consuming the states needs to see it.
    """
    setup = as_setup(scene)
    rd = RunDirectory(out, setup, resume=resume, source=source)
    tr = TransientRun(setup)
    outcfg, t_end = setup.output, setup.time.end
    if resume:
        meta = rd.checkpoint_meta
        state = tr.state_from_checkpoint(rd.read_checkpoint_state(), meta)
        keep = meta.get("frames")
        log.info("resuming from tbar = %.6g (step %d)", state.t, state.step)
    else:
        state, keep = tr.initial_state(), None
    writer = FieldWriter(rd, tr.mesh, tr.mech if tr.has_mech else None, keep_frames=keep) \
        if outcfg.xdmf else None
    status, message = "ok", ""
    box = {"last": state}  # the newest state whose history row and frame are written

    def checkpoint(s):
        rd.write_checkpoint(s.arrays(), {**s.scalars(), "frames": writer.frames if writer else 0,
                                         "wall_time_s": rd.elapsed()})

    ended = None  # the exception to re-raise after saving (reraise=True)
    try:
        with (stop_between_steps() if handle_sigint else nullcontext(StopRequest())) as stop:
            for s in _loop(tr, state, rd, writer, progress, resume, checkpoint, stop, box):
                yield tr, s
        if stop.requested:
            raise KeyboardInterrupt
        t_last = box["last"].t
        message = (f"reached equilibrium at tbar = {t_last:.6g}" if t_last < t_end * (1 - 1e-12)
                   else f"reached time.end = {t_end:g}")
        lost = tr.stability.stopped if tr.stability is not None else None
        if lost is not None:
            from ..mechanics.stability import describe_region

            message = (f"stopped at the first loss of stability (stability.on_loss = stop) at tbar = "
                       f"{lost['tbar']:.6g}: lambda_min = {lost['lambda_min'][1]:.3g}, {lost['negative'][1]} negative "
                       f"eigenvalue(s) ({lost['kind']}); {describe_region(lost['region'])}")
    except NumericalFailure as exc:
        status = "failed"
        why = diagnose(tr.mech, box["last"], state) if tr.has_mech else ""
        message = (f"{exc}; saved up to tbar = {box['last'].t:.6g} (checkpoint, history, fields)"
                   + (f"; {why}" if why else ""))
        log.info(message)
        ended = exc
    except KeyboardInterrupt as exc:
        status = "interrupted"
        message = (f"interrupted at tbar = {box['last'].t:.6g}; continue with: splitgel run --out "
                   f"{rd.path} --resume")
        ended = exc
    except GeneratorExit:
        # the caller stopped iterating: saved like an interrupt, so that it can be resumed
        status = "interrupted"
        message = (f"stopped by the caller at tbar = {box['last'].t:.6g}; continue with: splitgel run "
                   f"--out {rd.path} --resume")
    finally:
        last = box["last"]
        progress.done()
        checkpoint(last)
        if writer and (not writer.series.frames or writer.series.frames[-1][0] < last.t):
            writer.write(last.t, last.u, last.fields, last.mu, last.T)
        if writer:
            writer.close()
        rd.close()
    for k in ("transport", "mechanics assembly", "mechanics solve"):
        rd.timings[k] = last.totals[k]
    probes = tr.probe_values(last)
    final = {"tbar": last.t, "t_s": last.t * tr.time_scale_s,
             "volume_ratio": tr.mech.volume_ratio(last.u) if tr.has_mech else 1.0,
             "volume_ratio_dry": None, "mass_ratio_dry": None,
             "J_mean": float(np.mean(last.fields["J"])), "T_mean": float(np.mean(last.T)),
             "mu_mean": float(np.mean(last.mu))}
    final["volume_ratio_dry"], final["mass_ratio_dry"] = dry_ratios(final["volume_ratio"], tr.J0)
    extra = {"F0": list(tr.F0), "totals": last.totals}
    if tr.has_mech:
        # the mechanics' linear algebra of this process (a resumed run counts from its resume)
        extra["totals"] = {**last.totals, **{k: int(v) for k, v in tr.mech.counters.items()}}
        extra["linear_solver"] = tr.mech.linear_choice
    if tr.has_diff:
        extra["mass_error"] = last.mass_error
    if tr.stability is not None:
        extra["stability"] = tr.stability.summary()
    summary = rd.write_summary(status, message, last.step, final, probes, **extra)
    if outcfg.figures:
        from .figures import history_figure

        history_figure(rd, setup.scene.name)
    if reraise and ended is not None:
        raise ended
    return summary
