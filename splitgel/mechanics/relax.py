"""Through a snap to the next stable equilibrium at a fixed load: damped Newton descent of the energy.

Past a limit point of a static path (a crease snapping shut, a surface folding) the
equilibrium the path was on no longer exists, and Newton from the last state has no
nearby root.  The physical gel moves dynamically to another, stable, state, one of lower
energy (the drained energy at fixed mu and T: :meth:`GelMechanics.energy`, contact
included).  A Levenberg-Marquardt descent finds it:

    (K(u) + eta D) du = -R(u),     D = |diag K| on the free dofs

a step is taken only if it lowers the energy (then ``eta`` shrinks by 3, and below
``1e-8`` it is dropped: plain Newton, with its quadratic end convergence and the same
stopping test as :func:`splitgel.mechanics.newton.newton`); otherwise ``eta`` grows by 4
and the step is retried from the same state.  Large ``eta`` is a short, overdamped step
down the energy (a viscous motion); because every accepted step lowers the energy, the
descent ends on a minimum, not on the saddle a plain Newton might reach.  Steps are
shortened to ``max_step``: with self-contact no node may jump through the surface between
two contact searches (a fold's flanks would pass through each other unseen).
"""

from __future__ import annotations

import logging
import time

import numpy as np
import scipy.sparse as sp

from .newton import NewtonResult

log = logging.getLogger(__name__)


def descend(energy, residual, tangent, solve, u, free, r_tol, du_tol, eta0=1.0, maxiter=300,
            max_step=None) -> NewtonResult:
    """Minimise ``energy`` from ``u`` (a damped Newton descent); stop where ``residual`` vanishes.

    Parameters
    ----------
    energy : callable(u) -> float
        The potential whose gradient is ``residual`` (inf where inadmissible).
    residual, tangent, solve, u, free, r_tol, du_tol
        As for :func:`splitgel.mechanics.newton.newton`.
    eta0 : float
        First damping, relative to the tangent's diagonal.
    maxiter : int
        Linear solves at most.
    max_step : float, optional
        Largest displacement of any dof in one step (a longer step is shortened along
        its direction): with self-contact, less than the surface segments, so that no
        node jumps through a surface between two contact searches.

    Returns
    -------
    NewtonResult
        ``converged`` when ``|R| <= r_tol`` and the last step is below ``du_tol``.
    """
    res = NewtonResult(u=u.copy(), converged=False)
    t0 = time.perf_counter()
    r, bad = residual(u)
    E = energy(u)
    res.time_assembly += time.perf_counter() - t0
    if bad is not None or not np.isfinite(E):
        res.message, res.where = "inadmissible initial guess" + (": " + bad["why"] if bad else ""), bad or {}
        return res
    rn = float(np.linalg.norm(r[free]))
    res.residual_norms.append(rn)
    eta, K, D = float(eta0), None, None
    for it in range(1, maxiter + 1):
        t0 = time.perf_counter()
        if K is None:
            K = tangent(u)
            D = sp.diags(np.where(free, np.abs(K.diagonal()), 0.0))
        t1 = time.perf_counter()
        try:
            du = np.asarray(solve((K + eta * D).tocsr() if eta > 0 else K, -r)).ravel()
            good = bool(np.all(np.isfinite(du)))
        except Exception:  # noqa: BLE001 - a singular (shifted) tangent: damp more
            good = False
        t2 = time.perf_counter()
        res.time_assembly += t1 - t0
        res.time_solve += t2 - t1
        res.linear_solves += 1
        res.factorizations += 1
        if good:
            du[~free] = 0.0
            big = float(np.max(np.abs(du))) if du.size else 0.0
            if max_step is not None and big > max_step:
                du *= max_step / big
            trial = u + du
            Et = energy(trial)
            rt, bad = residual(trial) if np.isfinite(Et) else (None, True)
            rtn = float(np.linalg.norm(rt[free])) if bad is None else np.inf
            res.time_assembly += time.perf_counter() - t2
            # downhill; at the round-off floor of E, a smaller residual decides
            tiny = 1e-12 * max(1.0, abs(E))
            if bad is None and np.isfinite(rtn) and (Et < E - tiny or (abs(Et - E) <= tiny and rtn < rn)):
                dn = float(np.max(np.abs(du))) if du.size else 0.0
                u, r, rn, E, K = trial, rt, rtn, Et, None
                res.u, res.iterations = u, it
                res.residual_norms.append(rn)
                res.increment_norms.append(dn)
                log.debug("descent %d: E %.12g |r| %.3e |du| %.3e eta %.3g", it, E, rn, dn, eta)
                if rn <= r_tol and dn <= du_tol:
                    res.converged = True
                    res.message = f"energy descent converged in {it} solves"
                    return res
                eta = eta / 3.0 if eta > 1e-8 else 0.0
                continue
        eta = 4.0 * max(eta, 1e-9)
    res.message = f"energy descent: no convergence in {maxiter} solves (residual {rn:.3e})"
    return res
