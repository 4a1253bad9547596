"""The operator-split integrator: a generator of (t, state).

One time step ``n -> n+1`` of size ``dt`` (tbar):

1. heat (if built): ``T^{n+1}`` from implicit Euler with the gel's current J;
2. solvent (if built): fixed-stress iterations ``k = 0, 1, ...``
   (Kim, Tchelepi & Juanes 2011; docs/model.md sections 6 and 10)::

       (c/J0) (mu^{k+1} - mu^k)/dt + (J'^k - J'^n)/dt = Div0(M^k Grad0 mu^{k+1})
       u^{k+1} = mechanics(mu^{k+1}, T^{n+1})

   with ``c = dJ/dmu`` at fixed (Ibar, sigma_m) as the stabiliser and ``J'^k`` the
   mechanics' actual J'.  The iteration stops when the coupled mass residual
   ``max|J'^{k+1} - J'^k - (c/J0)(mu^{k+1} - mu^k)| < tol`` (the mechanics' actual
   change against the change the transport solve assumed); then the discrete mass
   balance holds with the actual J, so solvent is conserved to the tolerance.
   ``iterations = 1`` is one-pass staggering;
3. heat without solvent (method 2, ``mu = 0``): mechanics at ``T^{n+1}``,
   iterated with the heat solve (its coefficients depend on J) to ``tol``.

With ``time.coupling`` "monolithic" (and "auto", the default, with the scipy engine and a
direct mechanics solver) step 2 is instead one Newton on (u, mu) together
(:mod:`splitgel.mechanics.coupled`), for the equations the fixed-stress iteration
converges to; a step whose coupled Newton fails is taken by the iterations above.

Steps start at ``dt0`` (the bath jumps at t = 0+), grow by ``growth`` after easy
steps, and are halved and retried after a failed one (Newton failure, no
fixed-stress convergence, non-finite fields); below ``dt_min`` the run stops with
:class:`~splitgel.errors.NumericalFailure` saying where and why.  The generator
holds no output code: callers write history, fields, checkpoints and progress.
"""

from __future__ import annotations

import logging
import time
from contextlib import contextmanager
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import NumericalFailure
from ..material import law
from ..material.params import Gel
from ..scene.defaults import DEFAULTS
from .timestep import (
    MAX_RATIO,
    Coefficients,
    Controller,
    auto_atol,
    coefficients,
    error_norm,
    lte_factor,
    order,
    predict,
)

log = logging.getLogger(__name__)


#: a coupled step is accepted when its balance defect is below this share of its largest change of J'
#: (and 1e-2 tol): beside the absolute tolerance, which a tiny step meets before it has moved
#: (1e-6 sent the slow last steps of the 8^3 cube to the split: 13 fall-backs, 5 at 1e-4 on 4^3)
COUPLED_LEDGER = 1e-4

#: the coupled Newton starts from the scheme's predictor only where the field moved by more than
#: this (relative) in the last step
PREDICT_ABOVE = 1e-9

#: largest step growth after a step that needed more than half the fixed-stress iterations
STRUGGLING_GROWTH = 1.1


def _scene_default(section, key):
    return DEFAULTS[section][key][0]


@dataclass(frozen=True)
class StepControl:
    """Time-step and iteration settings (times in tbar).

    Every field is a scene key of the ``[time]`` table (``t_end`` is ``time.end``),
    with that key's default and meaning (:data:`splitgel.scene.defaults.DEFAULTS`):
    there is one table of defaults (``solver.reuse_factorization`` is the mechanics'
    own setting).  ``max_change`` is ABAQUS' DELTMX; ``fs_beta`` scales the
    fixed-stress stabiliser ``dJ/dmu|(Ibar, sigma_m)`` (any positive value has the same
    fixed point); ``fs_anderson`` is the Anderson depth of the fixed-stress loop (0:
    plain iteration); ``fs_forcing`` makes its mechanics solves inexact until the
    balance is met (0: exact).
    """

    t_end: float = _scene_default("time", "end")
    dt0: float = _scene_default("time", "dt0")
    dt_min: float = _scene_default("time", "dt_min")
    dt_max: float = _scene_default("time", "dt_max")
    growth: float = _scene_default("time", "growth")
    iterations: int = _scene_default("time", "iterations")
    tol: float = _scene_default("time", "tol")
    stop_tol: float = _scene_default("time", "stop_tol")
    max_change: float = _scene_default("time", "max_change")
    fs_beta: float = _scene_default("time", "fs_beta")
    fs_anderson: int = _scene_default("time", "fs_anderson")
    fs_forcing: float = _scene_default("time", "fs_forcing")
    max_steps: int = _scene_default("time", "max_steps")
    scheme: str = _scene_default("time", "scheme")
    coupling: str = _scene_default("time", "coupling")
    rtol: float = _scene_default("time", "rtol")
    atol: float = _scene_default("time", "atol")
    atol_T: float = _scene_default("time", "atol_T")
    viscosity: float = _scene_default("time", "viscosity")
    #: drop kept factorisations before every step that starts at a multiple of this (0: never);
    #: a runner sets its checkpoint interval, so that a resumed run repeats the original exactly
    refresh_every: int = 0


@dataclass
class StepStats:
    """What one accepted step took (``CoupledState.stats``; the t = 0 state has zeros)."""

    #: the step's size (tbar)
    dt: float = 0.0
    fs_iterations: int = 0
    newton_iterations: int = 0
    #: the coupled mass residual of the accepted state (J' units)
    mass_residual: float = 0.0
    #: its local error norm (None without error control)
    error: float | None = None
    #: largest change of mu or T, relative to its initial jump
    change: float = 0.0
    #: cells with a negative local capacity met during the step
    spinodal_cells: int = 0
    #: the ledger's bookkeeping of the step: the per-cell defect of the accepted state and the
    #: inflow rate of its last transport solve (None without solvent)
    defect: np.ndarray | None = field(default=None, repr=False)
    inflow: float | None = None


#: the dashpot's rate (time.viscosity / dt) at most: its lag is then min(eta, DASHPOT_CAP dt).
#: Uncapped, a dashpot freezes u in steps much shorter than eta, and the balance then fixes mu at
#: once (mu becomes the algebraic variable): right after the bath's jump mu jumps by a share of
#: about eta D / h^2 of it in every step, however small, and no error control can follow (the
#: coarse holey film with eta = 1e-2 stopped at tbar 5e-7, local error norm 781, as dt fell to
#: dt_min; the fine one with 1e-3 crept at dt 4e-10).  Capped, that share shrinks with the step.
#: A cap of 1 was too weak for the shipped holey film's wall fold at 279 K (lambda_min -0.84,
#: stalled at tbar 31.84); 100 passes it
DASHPOT_CAP = 100.0
#: atol = 0: the error control is relative down to this fraction of the change (t99) of mu or
#: of the swelling it drives, whichever is smaller (see OperatorSplit._mu_atol)
T99_FLOOR = 1e-2

#: the error test of mu ignores errors below this many times the mu the balance tolerance
#: resolves (see OperatorSplit._mu_atol)
NOISE_FLOOR = 10.0

#: the stop test also waits until the solvent content moves by at most this fraction of
#: its change so far per unit log t (see OperatorSplit._content_settled)
SETTLED = 1e-3


@dataclass
class CoupledState:
    """Everything needed to continue the integration (and to checkpoint it)."""

    t: float
    dt: float
    step: int
    u: np.ndarray
    mu: np.ndarray
    T: np.ndarray
    fields: dict
    content0: float = 0.0
    content: float = 0.0
    inflow_integral: float = 0.0
    #: per cell, the change of J' the transport solves have not booked so far (the ledger's
    #: error, E^n); stored in the next step so that it never accumulates (the sequential
    #: fixed-stress split's device, used for converged iterations too)
    defect: np.ndarray | None = None
    #: its last increment E^n - E^{n-1} (BDF2 re-books a share of it)
    defect_step: np.ndarray | None = None
    #: the multistep history, newest first: times t_{n-1}, t_{n-2} and their mu, T, J'
    past_t: tuple = ()
    past: tuple = ()
    #: the ledger increment of the last step (BDF2 carries a share of it into the next)
    q_last: float = 0.0
    #: the controller's memory: the last accepted error norm (0: none yet)
    err_last: float = 0.0
    #: where the mechanics' kept coupled factorisation was taken (x, T, dt, pivoting; None if
    #: none is kept): a resumed run rebuilds it, so checkpoints need not drop it
    kept: dict | None = field(default=None, repr=False)
    stats: StepStats = field(default_factory=StepStats)
    totals: dict = field(default_factory=lambda: {"cutbacks": 0, "fs_iterations": 0, "newton_iterations": 0,
                                                  "transport": 0.0, "mechanics assembly": 0.0,
                                                  "mechanics solve": 0.0, "dt_min_used": 0.0,
                                                  "dt_max_used": 0.0})

    @property
    def mass_error(self) -> float:
        """|content change - integrated inflow| / |integrated inflow| (0 before anything moved)."""
        change = self.content - self.content0
        scale = max(abs(change), abs(self.inflow_integral))
        return abs(change - self.inflow_integral) / scale if scale > 1e-14 * abs(self.content0) else 0.0

    def arrays(self) -> dict:
        out = {"u": self.u, "mu": self.mu, "T": self.T}
        if self.defect is not None:
            out["defect"] = self.defect
            out["defect_step"] = self.defect_step
        for i, p in enumerate(self.past):
            for k, v in p.items():
                out[f"past{i}.{k}"] = v
        if self.kept is not None:
            out["kept.x"], out["kept.T"] = self.kept["x"], np.asarray(self.kept["T"])
        return out

    def scalars(self) -> dict:
        return {"t": self.t, "dt": self.dt, "step": self.step, "content0": self.content0,
                "content": self.content, "inflow_integral": self.inflow_integral,
                "past_t": list(self.past_t), "q_last": self.q_last, "err_last": self.err_last,
                "totals": self.totals,
                "kept": None if self.kept is None else {"dt": float(self.kept["dt"]),
                                                        "pivoting": bool(self.kept["pivoting"]),
                                                        "backend": self.kept.get("backend", "superlu")}}

    @classmethod
    def restore(cls, arrays: dict, meta: dict, fields: dict) -> CoupledState:
        """The state :meth:`arrays` and :meth:`scalars` describe (``fields`` from the mechanics)."""
        past_t = tuple(float(t) for t in meta.get("past_t", ()))
        past = tuple({k.split(".", 1)[1]: v for k, v in arrays.items() if k.startswith(f"past{i}.")}
                     for i in range(len(past_t)))
        kept = meta.get("kept")
        if kept is not None and "kept.x" in arrays:
            kept = {**kept, "x": arrays["kept.x"], "T": arrays["kept.T"]}
        else:
            kept = None
        return cls(t=meta["t"], dt=meta["dt"], step=meta["step"], u=arrays["u"], mu=arrays["mu"],
                   T=arrays["T"], fields=fields, content0=meta["content0"], content=meta["content"],
                   inflow_integral=meta["inflow_integral"], defect=arrays.get("defect"),
                   defect_step=arrays.get("defect_step"),
                   past_t=past_t, past=past, q_last=float(meta.get("q_last", 0.0)),
                   err_last=float(meta.get("err_last", 0.0)), totals=dict(meta["totals"]), kept=kept)


@dataclass
class _Balance:
    """The solvent balance of one step as the coupled Newton needs it (a ``CellBalance``)."""

    solvent: object
    dt: float
    Jp_old: np.ndarray
    rates: np.ndarray | None
    tol: float

    @property
    def storage(self) -> np.ndarray:
        return self.solvent.cell_measure / self.dt

    def residual(self, fields, mu):
        return self.solvent.balance(self.dt, mu, fields["Jp"], self.Jp_old, fields["J"], fields["Cinv_p"],
                                    self.rates)

    def jacobian(self, fields, mu):
        return self.solvent.balance_jacobian(fields["J"], fields["Jp"], fields["Cinv_p"])


class StepFailed(Exception):
    """A step that must be retried with a smaller dt."""

    def __init__(self, why: str, where: dict | None = None):
        super().__init__(why)
        self.where = where or {}


def _spinodal(cap, stats) -> np.ndarray:
    """Cells whose local state is unstable (dJ/dmu < 0 at fixed Ibar, sigma_m); counted in stats."""
    cells = np.flatnonzero(cap < 0)
    stats.spinodal_cells = max(stats.spinodal_cells, int(cells.size))
    return cells


def _not_converged(c, r, resid, spinodal) -> StepFailed:
    why = (f"fixed-stress iterations did not converge in {c.iterations} "
           f"(coupled mass residual {r:.3g} > tol {c.tol:g})")
    where = {"quantity": "mass residual", "cell": int(np.argmax(resid))}
    if spinodal.size:
        # the usual reason: a negative local capacity makes the solvent balance anti-diffusive
        why += (f"; {spinodal.size} cells are inside the spinodal (dJ/dmu < 0 at fixed stress: the volume "
                "phase transition, which this model, without an interface energy, cannot resolve)")
        where = {"quantity": "dJ/dmu < 0", "cell": int(spinodal[0])}
    return StepFailed(why, where)


def _plus(a, b):
    """Sum of two optional rates (None = absent)."""
    if a is None:
        return b
    return a if b is None else a + b


def _finite(fields: dict) -> bool:
    return all(np.all(np.isfinite(v)) for v in fields.values())


class OperatorSplit:
    """Drives mechanics and transport through :mod:`splitgel.coupling.ports`.

    Parameters
    ----------
    mechanics : MechanicsPort
        The mechanics (or :class:`~splitgel.coupling.ports.FrozenMechanics`).
    gel : Gel
    J0 : float
        det F0 of the mesh state.
    solvent : SolventPort or None
        Built for diffusion scenes (method 1, and both at once).
    heat : HeatPort or None
        Built for heat scenes (method 2, and both at once).
    control : StepControl
    mu_bath, T_bath, mu_init, T_init : float
        For the stop criterion (relative deviation of the transport fields).
    """

    def __init__(self, mechanics, gel: Gel, J0: float, solvent=None, heat=None,
                 control: StepControl = StepControl(), mu_bath=0.0, T_bath=None, mu_init=0.0, T_init=None,
                 mu_scale=None, T_scale=None):
        self.mech, self.gel, self.J0 = mechanics, gel, J0
        self.solvent, self.heat, self.control = solvent, heat, control
        self.mu_bath, self.T_bath, self.mu_init, self.T_init = mu_bath, T_bath, mu_init, T_init
        # the size of the disturbance each field undergoes, for the step-size and stop criteria
        self.mu_scale = mu_scale if mu_scale is not None else abs(mu_bath - mu_init)
        self.T_scale = T_scale if T_scale is not None else (
            abs(T_bath - T_init) if T_bath is not None and T_init is not None else 0.0)
        #: a displacement added to the next step's starting point (see :meth:`perturb`)
        self._kick = None

    def perturb(self, du) -> None:
        """Add ``du`` to the displacement the next step starts from.

        Branch switching (``stability.on_loss = "perturb"``): at an unstable equilibrium the
        mechanics' Newton solve starts off the fundamental branch, along the critical mode.
        The accepted states stay equilibria; only the start of the next solve moves.
        """
        self._kick = np.asarray(du, float)

    # -- the generator -------------------------------------------------------
    def initial_state(self, u0, mu0, T0) -> CoupledState:
        """Equilibrate the mechanics at (mu0, T0) and wrap it as the t = 0 state."""
        res = self.mech.solve(mu0, T0, u0)
        if not res.converged:
            raise NumericalFailure(f"initial mechanics solve failed: {res.message}", {"t": 0.0})
        fields = self.mech.cell_fields(res.u, mu0, T0)
        content = self.solvent.content(fields["Jp"]) if self.solvent else 0.0
        return CoupledState(t=0.0, dt=self.control.dt0, step=0, u=res.u, mu=np.asarray(mu0, float),
                            T=np.asarray(T0, float), fields=fields, content0=content, content=content)

    def run(self, state: CoupledState):
        """Yield ``(t, state)`` for the given state and after every accepted step."""
        c = self.control
        self._restore_kept(state)
        yield state.t, state
        while state.t < c.t_end * (1 - 1e-12):
            if c.stop_tol > 0 and self.at_equilibrium(state):
                log.info("equilibrium reached at tbar = %.6g", state.t)
                break
            if c.max_steps and state.step >= c.max_steps:
                raise NumericalFailure(self._budget_message(state), {"t": state.t, "quantity": "steps"})
            dt = min(state.dt, c.dt_max, c.t_end - state.t)
            if self._kick is not None:
                # the history moves with it, so that the coupled step's predictor keeps the kick as it is
                kick = self._kick
                past = tuple({**p, "u": p["u"] + kick} if "u" in p else p for p in state.past)
                state, self._kick = replace(state, u=state.u + kick, past=past), None
            new, stats, dt, err, k = self._attempt(state, dt)
            new.dt = self._next_dt(state, new, stats, dt, err, k)
            new.kept = self._kept()
            self._record(new, stats, dt, err)
            state = new
            yield state.t, state

    def _attempt(self, state: CoupledState, dt: float):
        """Take the step from ``state``, shrinking ``dt`` until it converges and its error is accepted."""
        c = self.control
        while True:
            try:
                try:
                    with np.errstate(over="raise", invalid="raise", divide="raise"):
                        new, stats = self.step(state, dt)
                except (ArithmeticError, RuntimeError, np.linalg.LinAlgError) as exc:
                    if isinstance(exc, NumericalFailure):
                        raise StepFailed(str(exc), exc.where) from None
                    raise StepFailed(f"{type(exc).__name__}: {exc}") from None
                err, k = self._error(state, new, dt)
                reason = self._out_of_bounds(new, dt)
                if reason is None and (err is None or err <= 1.0):
                    return new, stats, dt, err, k
                state.totals["rejected"] = state.totals.get("rejected", 0) + 1
                shrink = 0.5 if reason else self._controller.factor(err, None, k, accepted=False)
                log.debug("step at t=%.6g dt=%.3g rejected (%s); x%.3g", state.t, dt,
                          reason or f"error norm {err:.3g}", shrink)
                dt *= shrink
                if dt < c.dt_min:
                    raise NumericalFailure(
                        f"time step fell below dt_min = {c.dt_min:g} at tbar = {state.t:.6g}: "
                        f"{reason or f'local error norm {err:.3g} > 1'}",
                        {"t": state.t, "dt": dt, "quantity": "T" if reason else "local error"}) from None
            except StepFailed as fail:
                state.totals["cutbacks"] += 1
                # the retry starts afresh: a kept factorisation of a state before the trouble can
                # "converge" steps that a current tangent refuses, and the run would creep at dt_min
                self.forget_factorizations()
                log.debug("step at t=%.6g dt=%.3g failed: %s; halving", state.t, dt, fail)
                dt *= 0.5
                if dt < c.dt_min:
                    where = {"t": state.t, "dt": dt, **fail.where}
                    raise NumericalFailure(
                        f"time step fell below dt_min = {c.dt_min:g} at tbar = {state.t:.6g}: {fail} "
                        f"({', '.join(f'{k}={v}' for k, v in fail.where.items())})", where) from None

    @property
    def _controller(self) -> Controller:
        growth = min(self.control.growth, MAX_RATIO) if self._scheme() == "bdf2" else self.control.growth
        return Controller(growth=growth)

    def _next_dt(self, state, new, stats, dt, err, k) -> float:
        """The next step: the error controller's proposal (estimate of order ``k - 1``) within the safety limits."""
        c = self.control
        ctl = self._controller
        if err is not None:
            factor = ctl.factor(err, state.err_last or None, k, accepted=True)
        else:
            factor = ctl.growth
        if stats.fs_iterations > max(4, c.iterations // 2):
            # the coupling is struggling: grow slowly.  Not at all froze runs whose iteration
            # count is high at every step size (the 80 x 32 dry disk sat at dt 0.53 with
            # 17-19 of 30); a step that then fails is halved as usual
            factor = min(factor, STRUGGLING_GROWTH)
        change = self._change(state, new)
        stats.change = change
        if change > 0:
            factor = min(factor, max(0.5, c.max_change / change))
        return min(max(dt * factor, c.dt_min), c.dt_max)

    def _record(self, new, stats, dt, err):
        """Step statistics into the new state (and its running totals)."""
        new.err_last = float(err) if err is not None else 0.0
        stats.dt, stats.error = dt, (float(err) if err is not None else None)
        stats.defect = None  # booked into the state; not a statistic to keep
        new.stats = stats
        new.totals["fs_iterations"] += stats.fs_iterations
        new.totals["newton_iterations"] += stats.newton_iterations
        if stats.spinodal_cells:
            if not new.totals.get("spinodal_cells"):
                log.warning("tbar = %.4g: %d cells inside the spinodal (dJ/dmu < 0 at fixed stress); the "
                            "solvent balance is anti-diffusive there", new.t, stats.spinodal_cells)
            new.totals["spinodal_cells"] = max(new.totals.get("spinodal_cells", 0), stats.spinodal_cells)
        first = new.totals["dt_max_used"] == 0.0
        new.totals["dt_min_used"] = dt if first else min(new.totals["dt_min_used"], dt)
        new.totals["dt_max_used"] = max(new.totals["dt_max_used"], dt)

    # -- accuracy ------------------------------------------------------------
    def _scheme(self) -> str:
        # one-pass staggering lags the coupling by a step: first order whatever the scheme
        return "euler" if self.control.iterations == 1 else self.control.scheme

    def _coefficients(self, state, dt) -> Coefficients:
        h1 = state.t - state.past_t[0] if state.past_t else None
        return coefficients(self._scheme(), dt, h1)

    def _error(self, old: CoupledState, new: CoupledState, dt: float):
        """Local error norm of the step (None without error control or history) and its order."""
        c = self.control
        if c.rtol <= 0 or not old.past_t:
            return None, 0
        scheme = self._scheme()
        npts = min(order(scheme) + 1, len(old.past_t) + 1)
        times = [old.t, *old.past_t][:npts]
        steps = [dt] + [times[i] - times[i + 1] for i in range(npts - 1)]
        factor = lte_factor(scheme, steps, self._coefficients(old, dt).dt_eff)
        err = 0.0
        checks = []
        if self.solvent is not None:
            checks.append(("mu", old.mu, new.mu, self.mu_bath, c.atol, self.mu_scale))
        if self.heat is not None and self.T_bath is not None:
            checks.append(("T", old.T, new.T, self.T_bath, c.atol_T, self.T_scale))
        for name, y_old, y_new, bath, atol, jump in checks:
            values = [y_old] + [p[name] for p in old.past][: npts - 1]
            lte = factor * (y_new - predict(times, values, new.t))
            if name == "mu":
                atol = self._mu_atol(new, atol)
            else:
                atol = self._T_atol(jump or 1.0)
            err = max(err, error_norm(lte, y_old, y_new, bath, c.rtol, atol))
        return err, npts

    def _T_atol(self, scale: float) -> float:
        """The absolute error floor of T (K): ``time.atol_T``, or for ``atol_T = 0``
        :data:`T99_FLOOR` x rtol x ``scale`` (the jump of T): T follows no flat relation as
        mu does near the swollen state, so relative control down to t99 suffices.  It is also
        the slack of the bounds [bath, initial] (:meth:`_out_of_bounds`)."""
        c = self.control
        return c.atol_T if c.atol_T > 0 else T99_FLOOR * c.rtol * scale

    def _mu_atol(self, state: CoupledState, atol: float) -> np.ndarray:
        """Per cell, the absolute error floor of mu (kT): ``time.atol``, or for ``atol = 0``
        ``max(rtol stop_tol jump, min(1e-2 rtol jump, 1e-2 rtol |dJ'| / (dJ'/dmu)))``, and
        never below the noise of the step's solve.

        The middle term keeps the control relative to the distance from the bath down to
        1 % of the change (t99) of whichever is smaller, mu or the swelling it drives: of
        mu (``jump``) in a gel whose J' follows mu about linearly, of the mean change of J'
        so far (``|dJ'|``) where the swollen gel is so flat in mu (the dry start:
        ``dJ/dmu`` from 3e-4 to 3e4) that the last percent of the swelling happens while mu
        is within 1e-5 of its jump.  The noise: a solve meets its balance to ``time.tol``
        (J' units) per cell, so mu is known to about ``tol / (dJ'/dmu)``; below
        :data:`NOISE_FLOOR` times that, an error test measures the solve, not the scheme
        (without it the split's late steps on the dry disk were cut to a fifth of the
        coupled Newton's).
        """
        c = self.control
        f = state.fields
        cap = np.abs(law.capacity(f["J"], f["Ibar"], state.T, self.gel)) * np.asarray(f["Jp"]) / np.asarray(f["J"])
        cap = np.maximum(cap, 1e-300)
        noise = NOISE_FLOOR * c.tol / cap
        if atol > 0:
            return np.maximum(atol, noise)
        jump = self.mu_scale or 1.0
        moved = abs(state.content - state.content0) / float(np.sum(self.solvent.cell_measure))
        relative = np.minimum(T99_FLOOR * c.rtol * jump, T99_FLOOR * c.rtol * moved / cap)
        return np.maximum(np.maximum(auto_atol(c.rtol, jump, c.stop_tol), relative), noise)

    def _out_of_bounds(self, new: CoupledState, dt: float) -> str | None:
        """Why ``new.T`` leaves [bath, initial] (None if it does not): such a step is too large."""
        if self.heat is None or self.T_bath is None or self.T_init is None:
            return None
        lo, hi = sorted((float(self.T_bath), float(np.max(self.T_init))))
        # "up to the tolerance": the local error allowed in a cell at the bath value
        slack = self._T_atol(self.T_scale) + 1e-9 * max(self.T_scale, 1.0)
        T = np.asarray(new.T)
        bad = np.flatnonzero((T < lo - slack) | (T > hi + slack))
        if bad.size == 0:
            return None
        cell = int(bad[np.argmax(np.abs(T[bad] - 0.5 * (lo + hi)))])
        return f"T = {T[cell]:.6g} K in cell {cell} outside [{lo:g}, {hi:g}] K"

    def _budget_message(self, state: CoupledState) -> str:
        tot = state.totals
        msg = (f"time.max_steps = {self.control.max_steps} steps used up at tbar = {state.t:.6g} "
               f"(last step {state.stats.dt or state.dt:.3g}, {tot['cutbacks']} cut-backs)")
        if tot.get("spinodal_cells"):
            cell = int(np.argmin(law.capacity(state.fields["J"], state.fields["Ibar"], state.T, self.gel)))
            msg += (f": {tot['spinodal_cells']} cells entered the spinodal (dJ/dmu < 0 at fixed stress, e.g. "
                    f"cell={cell}), where the solvent balance is anti-diffusive and the steps collapse; the "
                    "volume phase transition needs an interface energy this model does not have")
        return msg

    def _change(self, old: CoupledState, new: CoupledState) -> float:
        """Largest change of mu or T in the step, relative to its initial jump."""
        out = 0.0
        if self.solvent is not None and self.mu_scale > 0:
            out = max(out, float(np.max(np.abs(new.mu - old.mu))) / self.mu_scale)
        if self.heat is not None and self.T_scale > 0:
            out = max(out, float(np.max(np.abs(new.T - old.T))) / self.T_scale)
        return out

    def at_equilibrium(self, state: CoupledState) -> bool:
        tol = self.control.stop_tol
        ok = True
        if self.solvent is not None:
            # with an equilibrium start and only T jumping, judge mu on an absolute kT scale
            ok &= float(np.max(np.abs(state.mu - self.mu_bath))) < tol * (self.mu_scale or 1.0)
            ok &= self._content_settled(state)
        if self.heat is not None and self.T_bath is not None:
            ok &= float(np.max(np.abs(state.T - self.T_bath))) < tol * (self.T_scale or 1.0)
        return ok

    @staticmethod
    def _content_settled(state: CoupledState) -> bool:
        """Whether the solvent content has stopped moving: its last step's change per unit
        ``log t`` (``|q| t / dt``) is at most :data:`SETTLED` of its change so far.

        mu near the bath does not mean the volume is there: from the dry state the swollen
        gel is so flat in mu (dJ/dmu ~ 3e3-3e4) that with mu within 1e-5 of its jump 0.4-1 %
        of the swelling is still to come (the coarse B03 disk of the tests, the shipped B07).
        A late relaxation with time constant tau changes the content per unit ``log t`` by
        ``t / tau`` times what is left, so this test holds what is left to below
        ``SETTLED``; at the stop test of a usual scene it is 1e-4 or less and does not bind.
        """
        change = abs(state.content - state.content0)
        dt = state.stats.dt or state.dt
        if change == 0.0 or dt <= 0.0:
            return True
        return abs(state.q_last) * state.t / dt <= SETTLED * change

    def forget_factorizations(self, keep_coupled=False):
        """Drop every kept factorisation and preconditioner (mechanics and transport).

        Kept ones make a step depend on the steps before it; :meth:`step` calls this at
        every ``control.refresh_every``-th state (the runner's checkpoints), so that a run
        resumed from a checkpoint repeats the original bit for bit.  ``keep_coupled``
        keeps the mechanics' coupled factorisation, which the state records
        (``CoupledState.kept``) and a resumed run rebuilds (:meth:`_restore_kept`): about
        half the coupled factorisations of a run were these refreshes (4^3 cube: 30 with
        checkpoints every 10 steps, 17 without).
        """
        for port in (self.mech, self.solvent, self.heat):
            if port is None:
                continue
            if keep_coupled and port is self.mech and hasattr(port, "kept_factorization"):
                port.forget_factorizations(keep_coupled=True)
            else:
                port.forget_factorizations()

    def _kept(self) -> dict | None:
        """Where the mechanics' kept coupled factorisation was taken (None if none is kept)."""
        kept = getattr(self.mech, "kept_factorization", None)
        return None if kept is None else kept()

    def _restore_kept(self, state: CoupledState) -> None:
        """Rebuild the coupled factorisation ``state.kept`` describes, unless one is kept (a
        run resumed from a checkpoint takes its next steps with the factorisation the
        original run had there)."""
        if state.kept is None or self.solvent is None or self._kept() is not None:
            return
        dt = float(state.kept["dt"])
        balance = _Balance(self.solvent, dt, state.fields["Jp"], None, self.control.tol)
        # the tangent's dashpot depends on dt alone, not on where it is anchored
        with self._dashpot(state, dt):
            self.mech.restore_factorization(state.kept, balance)

    # -- one step ------------------------------------------------------------
    def step(self, state: CoupledState, dt: float):
        """One step of size ``dt`` from ``state`` (the scheme's coefficients from its history)."""
        every = self.control.refresh_every
        if every and state.step % every == 0:
            # this state may be a checkpoint: what follows it must not depend on what came before
            # but the state itself (which records the coupled factorisation's origin)
            self.forget_factorizations(keep_coupled=True)
        coef = self._coefficients(state, dt)
        prev = state.past[0] if coef.bdf2 else None
        totals = dict(state.totals)
        stats = StepStats()
        fields_n = state.fields
        # BDF2 on C dT/dt: implicit Euler over dt_eff from T^n + beta (T^n - T^{n-1})
        T_start = state.T if prev is None else state.T + coef.beta * (state.T - prev["T"])
        with self._dashpot(state, coef.dt_eff, prev, coef.beta):
            u, mu, fields, T_new = self._solve_step(state, dt, coef, prev, totals, stats, T_start)

        content = state.content
        inflow_integral = state.inflow_integral
        q = 0.0
        if self.solvent is not None:
            content = self.solvent.content(fields["Jp"])
            inflow = stats.inflow
            # the scheme's own quadrature of the inflow: content^{n+1} - content^n =
            # dt_eff F^{n+1} + beta (content^n - content^{n-1}), the latter as booked before
            q = coef.dt_eff * inflow + coef.beta * state.q_last
            inflow_integral += q
        defect, defect_step = self._carry(state, stats.defect, coef)
        past = ({"mu": state.mu, "T": state.T, "Jp": fields_n["Jp"], "u": state.u},) + state.past[:1]
        new = replace(state, t=state.t + dt, step=state.step + 1, u=u, mu=mu, T=T_new, fields=fields,
                      content=content, inflow_integral=inflow_integral, totals=totals,
                      defect=defect, defect_step=defect_step, past_t=(state.t,) + state.past_t[:1],
                      past=past, q_last=q)
        return new, stats

    def _solve_step(self, state, dt, coef, prev, totals, stats, T_start):
        """The step's transport and mechanics solves: ``(u, mu, fields, T)`` at its end."""
        fields_n = state.fields
        T_new = state.T
        t0 = time.perf_counter()
        if self.heat is not None:
            T_new, _ = self.heat.solve(coef.dt_eff, T_start, fields_n["J"], fields_n["Jp"],
                                       fields_n["Cinv_p"])
            self._check_finite({"T": T_new}, state, dt)
        totals["transport"] += time.perf_counter() - t0

        if self.solvent is not None:
            # BDF2 on dJ'/dt: implicit Euler over dt_eff plus the history rate
            # -beta (J'^n - J'^{n-1}) / dt_eff, constant over the step's iterations
            history = None if prev is None else -coef.beta / coef.dt_eff * (fields_n["Jp"] - prev["Jp"])
            # the ledger's per-cell error so far is stored now, so it never accumulates
            carry = None if state.defect is None else state.defect / coef.dt_eff
            rates = _plus(history, carry)
            if self._monolithic_step():
                try:
                    start = {k: self._predicted(state, k, state.t + dt) for k in ("u", "mu")}
                    u, mu, fields = self._monolithic(state, coef.dt_eff, T_new, totals, stats, rates, **start)
                except StepFailed as fail:
                    # the split shares the fixed point, and needs no derivative of the limited
                    # reconstruction (not smooth while the field is still uniform, right after the jump)
                    log.debug("t=%.6g: coupled Newton failed (%s); fixed-stress iterations instead", state.t, fail)
                    totals["coupled_fallbacks"] = totals.get("coupled_fallbacks", 0) + 1
                    # one factorisation held at a time: the split's drained one beside the kept
                    # coupled one made the run's peak memory (12^3 Q2 with PARDISO: 2.79 GB in the
                    # fall-back step against 2.2 GB in the rest of the run)
                    self.mech.forget_factorizations()
                    u, mu, fields = self._fixed_stress(state, coef.dt_eff, T_new, totals, stats, rates)
                    self.mech.forget_factorizations()
            else:
                u, mu, fields = self._fixed_stress(state, coef.dt_eff, T_new, totals, stats, rates)
        else:
            u, mu, fields, T_new = self._heat_driven(state, coef.dt_eff, T_new, totals, stats, T_start)
        return u, mu, fields, T_new

    @contextmanager
    def _dashpot(self, state, dt, prev=None, beta=0.0):
        """The mechanics' viscous regularisation (``time.viscosity``) over one step's solves.

        The dashpot's rate is the scheme's: ``(u - u_start) / dt`` (``dt`` the effective step)
        with ``u_start = u^n + beta (u^n - u^{n-1})`` (``prev`` the state before, None for
        implicit Euler), as the storage and heat terms; off outside the step, so that the
        stability monitor and the static solves see the quasi-static mechanics.
        """
        on = self.control.viscosity > 0.0 and hasattr(self.mech, "viscous")
        if on:
            u_start = state.u if prev is None else state.u + beta * (state.u - prev["u"])
            self.mech.viscous(u_start, self._dashpot_rate(dt))
        try:
            yield
        finally:
            if on:
                self.mech.viscous(None)

    def _dashpot_rate(self, dt: float) -> float:
        """``min(eta / dt, DASHPOT_CAP)``: a dashpot of time eta, or for steps shorter than
        ``eta / DASHPOT_CAP`` a spring to the step's start (``DASHPOT_CAP`` times the network's
        stiffness)."""
        return min(float(self.control.viscosity) / float(dt), DASHPOT_CAP)

    @staticmethod
    def _carry(state, D, coef):
        """The per-cell ledger error after the step and its increment (None without solvent).

        The step's storage held the error so far, ``E^n``; what the accepted state adds is
        the defect ``D`` of its last solve, and BDF2's history term re-books a share
        ``beta`` of the last step's increment, so ``E^{n+1} = D + beta (E^n - E^{n-1})``:
        the content error is that of one step, however long the run.
        """
        if D is None:
            return None, None
        E_n = 0.0 if state.defect is None else state.defect
        e_n = 0.0 if state.defect_step is None else state.defect_step
        E = D + coef.beta * e_n
        return E, E - E_n

    def _mechanics(self, mu, T, u0, totals, stats, state, dt, looseness=1.0):
        res = self.mech.solve(mu, T, u0, looseness=looseness)
        totals["mechanics assembly"] += res.time_assembly
        totals["mechanics solve"] += res.time_solve
        stats.newton_iterations += res.iterations
        if not res.converged:
            where = dict(res.where)
            if "cell" not in where and "element" not in where:
                # no location from the solver: the cell whose mu or T moved most this step
                # is where the equilibrium changed most
                moved = np.abs(np.asarray(mu) - state.mu) if self.solvent is not None else \
                    np.abs(np.asarray(T) - state.T)
                where.update(cell=int(np.argmax(moved)), quantity="mechanics residual")
            raise StepFailed(f"mechanics did not converge ({res.message})", where)
        fields = self.mech.cell_fields(res.u, mu, T)
        self._check_finite(fields, state, dt)
        return res.u, fields

    def _check_finite(self, fields, state, dt):
        for name, v in fields.items():
            bad = ~np.isfinite(np.asarray(v))
            if np.any(bad):
                cell = int(np.argwhere(bad.reshape(-1, bad.shape[-1]).any(axis=0))[0][0]) if bad.ndim else 0
                raise StepFailed(f"non-finite {name}", {"cell": cell, "quantity": name})
        J = fields.get("J")
        if J is not None and np.any(J <= 1.0):
            cell = int(np.argmin(J))
            raise StepFailed("J <= 1 (drier than the dry network)", {"cell": cell, "quantity": "J",
                                                                     "value": float(J[cell])})

    def _thermal_rate(self, state, T_new, dt):
        """Rate of J' the temperature change drives at fixed (mu, Ibar, sigma_m); None without heat.

        docs/model.md section 7b. ``dt`` is the effective step over which the storage changes (``dt_eff``).
        """
        if self.heat is None:
            return None
        dJdT = law.dJ_dT(state.fields["J"], state.fields["Ibar"], state.T, self.gel)
        return dJdT * (T_new - state.T) / (dt * self.J0)

    def _fixed_stress(self, state, dt, T_new, totals, stats, rates=None):
        """Fixed-stress iterations over the effective step ``dt``, Anderson-mixed.

        Iterate ``x_k`` (the mu the mechanics stands at, its fields ``f_k``); the
        transport solve from it gives ``G(x_k)``, and ``g_k = G(x_k) - x_k``.  The next
        ``x_{k+1}`` mixes the last ``fs_anderson`` pairs (Anderson type II, least squares
        on the differences of ``g``); depth 0 is the plain iteration ``x_{k+1} = G(x_k)``.
        The loop stops when the coupled mass residual of ``(x_k, f_k)`` is below ``tol``:
        ``max |(c/J0) g_k|`` (+ the thermal rate not yet seen), which is exactly what the
        discrete balance with the actual J' misses.  The accepted state is ``(x_k, f_k)``
        with the inflow of that last solve, and ``f_k`` is always an exact equilibrium
        (the mechanics solves before it may be inexact, ``fs_forcing``).

        ``rates`` are storage rates known before the step (BDF2's history, the carried
        ledger defect), the same in every iteration.  On return ``stats.defect`` is the
        signed change of J' per cell that the accepted state has and the last transport
        solve did not account for.  ``iterations = 1`` is one-pass staggering: one
        transport solve, one mechanics solve, the difference booked as the defect.
        """
        c = self.control
        m = int(c.fs_anderson)
        fields_n = state.fields
        x, u_k, fields_k = state.mu, state.u, fields_n
        extra = self._thermal_rate(state, T_new, dt)
        X, Gs = [], []  # histories of x_k and g_k
        r, resid = np.inf, None
        exact = True  # f_k is an equilibrium to the mechanics' full tolerance
        r_prev, contracting = np.inf, True
        for k in range(c.iterations + 1):
            cap = law.capacity(fields_k["J"], fields_k["Ibar"], T_new, self.gel)
            spinodal = _spinodal(cap, stats)
            # inside the spinodal the local capacity is negative; the stabiliser must stay positive
            cap = np.where(cap > 0, cap, np.abs(cap)) * c.fs_beta
            t0 = time.perf_counter()
            ex = extra if k == 0 else None
            mu_t, info = self.solvent.solve(dt, x, fields_k["Jp"], fields_n["Jp"], fields_k["J"],
                                            fields_k["Cinv_p"], cap, _plus(rates, ex))
            totals["transport"] += time.perf_counter() - t0
            self._check_finite({"mu": mu_t}, state, dt)
            g = mu_t - x
            # the change of J' beyond f_k's that this solve booked (its storage term)
            booked = cap / self.J0 * g if ex is None else cap / self.J0 * g + ex * dt
            resid = np.abs(booked)
            r = float(np.max(resid))
            if k > 0 and r < c.tol and not exact:
                # converged with an inexact equilibrium: solve it exactly at the same x (the
                # fixed point must be the monolithic one).  Its change of J' moves the balance
                # by at most that much, so when both together stay below tol it is accepted
                # as it is, the change booked in the defect; otherwise the balance is judged again
                u_e, fields_e = self._mechanics(x, T_new, u_k, totals, stats, state, dt)
                moved = fields_e["Jp"] - fields_k["Jp"]
                stats.fs_iterations = k + 1
                if r + float(np.max(np.abs(moved))) < c.tol:
                    return self._accepted(stats, r, moved - booked, info, mu_t, fields_k, u_e, x, fields_e)
                u_k, fields_k, exact = u_e, fields_e, True
                continue
            if k > 0 and r < c.tol:
                stats.fs_iterations = k
                return self._accepted(stats, r, -booked, info, mu_t, fields_k, u_k, x, fields_k)
            if k == c.iterations:
                break
            X.append(x)
            Gs.append(g)
            x_next = mu_t
            if m > 0 and len(X) > 1:
                dG = np.array([Gs[i + 1] - Gs[i] for i in range(len(Gs) - 1)][-m:]).T
                dX = np.array([X[i + 1] - X[i] for i in range(len(X) - 1)][-m:]).T
                gamma, *_ = np.linalg.lstsq(dG, g, rcond=None)
                x_next = x + g - (dX + dG) @ gamma
            if len(X) > m + 1:
                X.pop(0)
                Gs.pop(0)
            # the equilibrium is needed only about as accurately as the balance holds so far
            # (Eisenstat-Walker-like forcing; fs_forcing 0.1 measured best, see the issue-10 notes);
            # one-pass staggering accepts this solve, so it is exact; and so is every solve from the
            # first iteration that did not halve the residual on (inexact solves can stall Anderson's
            # mixing: the late, flat relaxation of the B07 dry disk crept at 30 iterations per step)
            contracting = contracting and r < 0.5 * r_prev
            r_prev = r
            inexact = c.fs_forcing > 0 and c.iterations > 1 and contracting
            loose = max(1.0, c.fs_forcing * r / c.tol) if inexact else 1.0
            u_new, fields_new = self._mechanics(x_next, T_new, u_k, totals, stats, state, dt, looseness=loose)
            stats.fs_iterations = k + 1
            if c.iterations == 1:
                # what the mechanics changed beyond what the solve assumed is this step's defect
                defect = fields_new["Jp"] - fields_k["Jp"] - booked
                return self._accepted(stats, float(np.max(np.abs(defect))), defect, info, mu_t, fields_k,
                                      u_new, x_next, fields_new)
            x, u_k, fields_k, exact = x_next, u_new, fields_new, loose == 1.0
        raise _not_converged(c, r, resid, spinodal)

    def _monolithic_step(self) -> bool:
        """Whether a solvent step is one coupled Newton (``time.coupling``; "auto": unless FiPy solves the
        transport or the mechanics solves iteratively)."""
        c = self.control
        if c.coupling == "fixed-stress" or self.mech.frozen or c.iterations == 1:
            return False
        return c.coupling == "monolithic" or (self.solvent.engine != "fipy" and self.mech.factorizes)

    def _predicted(self, state, name, t_new):
        """``state.<name>`` at ``t_new``, extrapolated through the last accepted states (the
        scheme's predictor; a history without the field gives its last value)."""
        npts = min(order(self._scheme()) + 1, len(state.past_t) + 1)
        if any(name not in p for p in state.past[: npts - 1]):
            npts = 1
        elif npts > 1:
            last, before = getattr(state, name), state.past[0][name]
            if np.max(np.abs(last - before)) <= PREDICT_ABOVE * (1.0 + float(np.max(np.abs(last)))):
                # nothing moving: extrapolating round-off would amplify it step by step (a gel at
                # equilibrium with its bath drifted until the error control rejected every step)
                npts = 1
        times = [state.t, *state.past_t][:npts]
        values = [getattr(state, name)] + [p[name] for p in state.past[: npts - 1]]
        return predict(times, values, t_new)

    def _monolithic(self, state, dt, T_new, totals, stats, rates=None, u=None, mu=None):
        """One Newton on (u, mu) together over the effective step ``dt`` (``time.coupling = "monolithic"``).

        The mechanics solves the step's coupled equations (:mod:`splitgel.mechanics.coupled`)
        with the solvent balance of :meth:`SolventPort.balance`: the same discrete balance
        a converged fixed-stress iteration satisfies, so the two couplings share their
        fixed point.  What the accepted state leaves of the balance (below ``tol``) is the
        step's ledger defect, booked into the next step as the split's is.
        """
        fields_n = state.fields
        balance = _Balance(self.solvent, dt, fields_n["Jp"], rates, self.control.tol)
        res, mu = self.mech.solve_coupled(state.mu if mu is None else mu, T_new, state.u if u is None else u,
                                          balance)
        totals["mechanics assembly"] += res.time_assembly
        totals["mechanics solve"] += res.time_solve
        stats.newton_iterations += res.iterations
        stats.fs_iterations = res.iterations
        if not res.converged:
            where = dict(res.where) or {"quantity": "coupled residual"}
            raise StepFailed(f"coupled Newton did not converge ({res.message})", where)
        self._check_finite({"mu": mu}, state, dt)
        fields = self.mech.cell_fields(res.u, mu, T_new)
        self._check_finite(fields, state, dt)
        resid = self.solvent.balance(dt, mu, fields["Jp"], fields_n["Jp"], fields["J"], fields["Cinv_p"], rates)
        # the change of J' the accepted state has beyond what its balance books
        defect = resid * dt / self.solvent.cell_measure
        worst = float(np.max(np.abs(defect)))
        if worst > COUPLED_LEDGER * float(np.max(np.abs(fields["Jp"] - fields_n["Jp"]))) + 1e-2 * self.control.tol:
            # met tol, but not small against the step's own change (tiny steps, or a damped Newton
            # step where the limiter is not smooth): the ledger would carry a large share
            raise StepFailed(f"coupled Newton left a balance defect of {worst:.3g} (J' units), large against "
                             "the step's change", {"quantity": "mass residual", "cell": int(np.argmax(np.abs(defect)))})
        _spinodal(law.capacity(fields["J"], fields["Ibar"], T_new, self.gel), stats)
        totals["coupled_steps"] = totals.get("coupled_steps", 0) + 1
        stats.mass_residual = float(np.max(np.abs(defect)))
        stats.defect = defect
        stats.inflow = self.solvent.inflow(mu, fields["J"], fields["Jp"], fields["Cinv_p"])
        return res.u, mu, fields

    def _accepted(self, stats, r, defect, info, mu_solved, fields_solved, u, mu, fields):
        """Book the accepted state: its residual, its ledger defect and the last solve's inflow.

        The inflow is the boundary flux of the last transport solve, exactly the discrete
        balance's boundary term; a solver that does not report it (``info.inflow is None``)
        has it computed from that solve's solution and coefficients, which is the same.
        """
        stats.mass_residual = r
        stats.defect = defect
        inflow = info.inflow
        if inflow is None:
            inflow = self.solvent.inflow(mu_solved, fields_solved["J"], fields_solved["Jp"], fields_solved["Cinv_p"])
        stats.inflow = inflow
        return u, mu, fields

    def _heat_driven(self, state, dt, T_new, totals, stats, T_start):
        c = self.control
        mu = state.mu
        u, fields = state.u, state.fields
        for k in range(c.iterations):
            u, fields = self._mechanics(mu, T_new, u, totals, stats, state, dt)
            stats.fs_iterations = k + 1
            if self.heat is None or c.iterations == 1 or self.mech.frozen:
                return u, mu, fields, T_new
            t0 = time.perf_counter()
            T_next, _ = self.heat.solve(dt, T_start, fields["J"], fields["Jp"], fields["Cinv_p"])
            totals["transport"] += time.perf_counter() - t0
            change = float(np.max(np.abs(T_next - T_new)))
            if change < c.tol * max(1.0, abs(self.T_bath or 1.0)):
                # the mechanics already stands at a temperature within tol of the heat solve's
                return u, mu, fields, T_new
            T_new = T_next
        raise StepFailed(f"heat-mechanics iterations did not converge in {c.iterations} "
                         f"(last change of T {change:.3g} K)", {"quantity": "T"})
