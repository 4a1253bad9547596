"""Pseudo-transient continuation: through a snap to the next stable equilibrium at a fixed load.

Past a limit point of a static path (a crease snapping shut, a surface folding) the
equilibrium the path was on no longer exists, and Newton from the last state has no
nearby root to converge to.  The physical gel moves dynamically to another, stable,
state.  Pseudo-transient continuation (Kelley & Keyes 1998, "switched evolution
relaxation") follows a damped gradient flow of the energy towards it:

    (K(u_k) + eta_k I) du = -R(u_k),        eta_{k+1} = eta_k |R(u_{k+1})| / |R(u_k)|

``eta`` large: a short step down the residual (a viscous, overdamped motion); as the
residual falls ``eta -> 0`` and the steps become Newton's, with its quadratic end
convergence and the same stopping test.  Because the flow decreases the energy, it
ends on a stable equilibrium (a minimum), not on the saddle that a plain Newton
might reach.  The identity (on the free dofs) is the metric: on graded meshes the fine
cells relax faster, which changes the path but not where it ends.
"""

from __future__ import annotations

import logging
import time

import numpy as np
import scipy.sparse as sp

from .newton import NewtonResult

log = logging.getLogger(__name__)


def pseudo_transient(residual, tangent, solve, u, free, r_tol, du_tol, eta0=None, maxiter=400,
                     eta_min=0.0) -> NewtonResult:
    """Solve ``residual(u) = 0`` by switched-evolution-relaxation pseudo-transient continuation.

    Parameters
    ----------
    residual, tangent, solve, u, free, r_tol, du_tol
        As for :func:`splitgel.mechanics.newton.newton`.
    eta0 : float, optional
        First damping (units of the tangent); default: the mean of the tangent's
        diagonal on the free dofs (a step of about the Jacobi step).
    maxiter : int
        Linear solves at most.
    eta_min : float
        Damping kept at least (0: pure Newton at the end).

    Returns
    -------
    NewtonResult
        ``converged`` when ``|R| <= r_tol`` and the last step is below ``du_tol``;
        ``message`` says how many steps and which damping it ended with.
    """
    res = NewtonResult(u=u.copy(), converged=False)
    t0 = time.perf_counter()
    r, bad = residual(u)
    res.time_assembly += time.perf_counter() - t0
    if bad is not None:
        res.message, res.where = "inadmissible initial guess: " + bad["why"], bad
        return res
    rn = float(np.linalg.norm(r[free]))
    res.residual_norms.append(rn)
    eye = sp.diags(free.astype(float))
    eta = eta0
    for it in range(1, maxiter + 1):
        t0 = time.perf_counter()
        K = tangent(u)
        if eta is None:
            eta = float(np.mean(np.abs(K.diagonal()[free])))
        t1 = time.perf_counter()
        try:
            du = np.asarray(solve((K + eta * eye).tocsr(), -r)).ravel()
        except Exception as exc:  # noqa: BLE001 - a singular shifted tangent: damp more
            log.debug("pseudo-transient: solve failed (%s), eta %g -> %g", exc, eta, 10 * eta)
            eta = 10.0 * max(eta, 1e-12)
            continue
        t2 = time.perf_counter()
        res.time_assembly += t1 - t0
        res.time_solve += t2 - t1
        res.linear_solves += 1
        res.factorizations += 1
        du[~free] = 0.0
        trial = u + du
        rt, bad = residual(trial)
        res.time_assembly += time.perf_counter() - t2
        rtn = float(np.linalg.norm(rt[free])) if bad is None else np.inf
        if not np.isfinite(rtn) or (eta < 1e-3 * float(np.mean(np.abs(K.diagonal()[free]))) and rtn > 10 * rn):
            # inadmissible or a runaway Newton-like step: more damping, same state
            eta = 10.0 * max(eta, 1e-12)
            continue
        dn = float(np.max(np.abs(du))) if du.size else 0.0
        eta = max(eta_min, eta * rtn / rn) if rn > 0 else eta_min
        u, r, rn = trial, rt, rtn
        res.u, res.iterations = u, it
        res.residual_norms.append(rn)
        res.increment_norms.append(dn)
        if rn <= r_tol and dn <= du_tol:
            res.converged = True
            res.message = f"pseudo-transient continuation converged in {it} steps"
            return res
    res.message = f"pseudo-transient continuation: no convergence in {maxiter} steps (residual {rn:.3e})"
    return res
