"""Adaptive continuation of static equilibria along a temperature or mu path.

Each sub-step starts Newton from the previous converged state moved by a secant
predictor; easy steps (few iterations) grow the step, failures halve it.  A
converged solution whose J jumped by more than ``max_dJ`` (relative, in some
element) is rejected too: the path jumped to another branch, which for a gel
means it went through the volume transition instead of stopping at the limit
point.  Below ``dT_min`` the sweep raises :class:`ContinuationStopped`, whose
``last`` holds the last converged point: at a limit point of the FEM path
that is the turning point of the branch.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from ..errors import NumericalFailure

log = logging.getLogger(__name__)

_UNITS = {"T": "K", "mu": "kT"}
#: linear solves of the energy descent at the last try before a path stops (ten times
#: splitgel.mechanics.gel_mechanics.RELAX_SOLVES: it runs only where the path would end)
LAST_RESORT_SOLVES = 3000


class ContinuationStopped(NumericalFailure):
    """The path could not be continued (a limit point, or a solver failure).

    Attributes
    ----------
    param : str
        ``"T"`` or ``"mu"``.
    last : tuple (value, NewtonResult)
        Last converged point.
    tried_step : float
        The smallest step that failed.
    reason : str
        Newton's message for that step.
    """

    def __init__(self, message, where, param, last, tried_step, reason):
        super().__init__(message, where)
        self.param, self.last, self.tried_step, self.reason = param, last, tried_step, reason


def _cell_J(mech, u):
    from ..material import law

    return mech._mean(law.det(mech.quadrature_F(u)))


def sweep(mech, targets, param="T", mu=0.0, T=None, start=None, u0=None, dT0=0.5, dT_min=1e-4,
          dT_max=2.0, grow=1.5, easy=4, max_dJ=0.25, predictor=True):
    """Follow equilibria from ``start`` through ``targets``; yield each target.

    Parameters
    ----------
    mech : GelMechanics
    targets : sequence of float
        Values of ``param`` to stop at, in path order (any direction).
    param : {"T", "mu"}
        The swept quantity; the other one is held (``mu`` or ``T`` argument).
    mu, T : float or ndarray (nel,)
        The held field (``T`` defaults to ``mech.T_ref``).
    start : float, optional
        Initial value of the parameter (default: ``mech.T_ref`` for T, ``mu``
        for mu): the state ``u0`` (default: the mesh state) is solved there first.
    u0 : ndarray, optional
    dT0, dT_min, dT_max : float
        First, smallest and largest sub-step, in units of ``param`` (K or kT).
    grow : float
        Step growth factor after an easy step (<= ``easy`` Newton iterations).
    max_dJ : float
        Largest accepted relative change of an element's J in one sub-step.
    predictor : bool
        Use a secant predictor from the last two converged points.

    Yields
    ------
    (value, NewtonResult)
        At each target, in order.

    Raises
    ------
    ContinuationStopped
        When the step fell below ``dT_min``: with the last converged point.
    """
    if param not in ("T", "mu"):
        raise ValueError(f"param must be 'T' or 'mu', got {param!r}")
    unit = _UNITS[param]
    if T is None:
        T = mech.T_ref
    if start is None:
        start = float(T) if param == "T" else float(np.mean(mu))
    if start is None:
        raise ValueError("sweep needs a start value (or mech.T_ref)")

    def solve_at(value, guess, relax_solves=None):
        if param == "T":
            return mech.solve(mu=mu, T=value, u0=guess, relax_solves=relax_solves)
        return mech.solve(mu=value, T=T, u0=guess, relax_solves=relax_solves)

    cur = float(start)
    res = solve_at(cur, u0)
    if not res.converged:
        raise ContinuationStopped(
            f"initial state at {param}={cur:.6g} {unit} did not converge: {res.message}",
            {**res.where, param: cur}, param, None, 0.0, res.message)
    u, J = res.u, _cell_J(mech, res.u)
    prev = None  # (value, u) of the point before cur
    step = float(dT0)
    for target in targets:
        target = float(target)
        while cur != target:
            direction = math.copysign(1.0, target - cur)
            h = min(step, abs(target - cur))
            trial = target if h >= abs(target - cur) else cur + direction * h
            guesses = [u]
            if predictor and prev is not None and prev[0] != cur:
                guesses.insert(0, u + (u - prev[1]) * (trial - cur) / (cur - prev[0]))
            why = ""
            # at the smallest step, where the path would otherwise stop, a snap's energy descent
            # (contact.relax, mechanics.snap) may creep on for longer: the energy is flat there
            last_try = abs(trial - cur) / 2.0 < dT_min
            for guess in guesses:
                r = solve_at(trial, guess, LAST_RESORT_SOLVES if last_try else None)
                if r.converged:
                    Jn = _cell_J(mech, r.u)
                    jump = float(np.max(np.abs(Jn / J - 1.0)))
                    # a snap through a limit point, found on purpose (contact.relax), is not a branch jump
                    if jump <= max_dJ or r.snapped:
                        break
                    why = f"J jumped by {jump:.0%} (another branch)"
                else:
                    why = r.message
                r = None
            if r is not None:
                log.debug("%s = %.6g %s accepted (%d iterations, step %.3g)", param, trial, unit,
                          r.iterations, abs(trial - cur))
                prev, cur, u, J, res = (cur, u), trial, r.u, Jn, r
                if r.iterations <= easy:
                    step = min(step * grow, dT_max)
                continue
            step = abs(trial - cur) / 2.0
            if step < dT_min:
                if prev is None and cur == float(start):
                    # not one step left the start: a limit point there is unlikely; a solver limit is not
                    msg = (f"Newton did not converge on any step from the start {param}={cur:.6g} {unit} "
                           f"(down to {abs(trial - cur):.3g} {unit}): no point of the path beyond the start "
                           f"was computed; check solver.newton_maxit / solver.newton_rtol ({why})")
                else:
                    msg = (f"Newton did not converge from {param}={cur:.6g} {unit}, step "
                           f"{abs(trial - cur):.3g} {unit}: limit point of the FEM path ({why})")
                log.info(msg)
                raise ContinuationStopped(msg, {param: cur, "tried_step": abs(trial - cur), "why": why},
                                          param, (cur, res), abs(trial - cur), why)
        yield cur, res
