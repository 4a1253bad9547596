"""Past a bifurcation of a static path: locate the crossing, switch to another branch.

:func:`locate_crossing` finds the load value where ``lambda_min`` of the drained
tangent (:mod:`splitgel.mechanics.stability`) crosses zero between two converged
points, by Brent's method on ``lambda_min(value)`` with the equilibrium re-solved at
each trial value: the bifurcation to the solver's tolerance instead of to the load step.

:func:`stabilised_solve` is the solve after a perturbation along the critical mode
(``stability.on_loss = "perturb"``).  Plain Newton started from ``u + a phi`` next to
an unstable equilibrium converges back to it: the residual there is ``a lambda M phi``
and the Newton step ``-a phi`` undoes the perturbation (checked on the wrinkling layer:
back to 1e-14 in two iterations).  So the first solve after the perturbation
minimises the energy instead: Newton steps on ``K + sigma M`` with ``sigma`` above
``-lambda_min`` (a descent direction) and an Armijo line search on the energy, until
the residual is below the tolerance and ``K`` has no negative eigenvalue.  Started in
the unstable direction it moves away from the saddle and ends on a stable state: the
branch the path continues on.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.optimize import brentq

from .stability import lowest_eigenvalues, mass_matrix, negative_count

log = logging.getLogger(__name__)


def _mu_T(param, value, mu, T):
    return (value, T) if param == "mu" else (mu, value)


def locate_crossing(mech, param, lo, hi, u_lo, mu=0.0, T=None, M=None, xtol=1e-10, modes=1):
    """The load value in ``(lo, hi)`` where ``lambda_min`` crosses zero.

    Parameters
    ----------
    mech : GelMechanics
    param : {"mu", "T"}
    lo, hi : float
        Values of the parameter on either side of the crossing (``lambda_min`` of
        opposite signs there).
    u_lo : ndarray
        Converged state at ``lo`` (the first guess of every trial solve).
    mu, T : float
        The held field.
    M : sparse matrix, optional
        The L2 mass matrix (built if not given).
    xtol : float
        Tolerance on the parameter.
    modes : int
        Eigenvalues per evaluation.

    Returns
    -------
    dict
        ``value``, ``u`` (the state there), ``lambda_min`` (~0), ``mode`` (the critical
        mode, largest component 1), ``evaluations`` (Newton solves + eigensolves).

    Raises
    ------
    ValueError
        If ``lambda_min`` has the same sign at ``lo`` and ``hi``, or a trial solve fails.
    """
    M = mass_matrix(mech) if M is None else M
    T = mech.T_ref if T is None else T
    cache = {}

    def lam_min(v):
        m, t = _mu_T(param, v, mu, T)
        res = mech.solve(mu=m, T=t, u0=u_lo)
        if not res.converged:
            # next to the crossing K is nearly singular along the critical mode, and Newton's steps
            # amplify round-off along it: the residual sits just above the tolerance
            res = mech.solve(mu=m, T=t, u0=res.u if res.u is not None else u_lo, looseness=100.0)
        if not res.converged:
            raise ValueError(f"locate_crossing: no equilibrium at {param} = {v:.10g}: {res.message}")
        w, vec, _ = lowest_eigenvalues(mech.tangent(res.u, m, t), M, mech.free, modes)
        cache[v] = (res.u, float(w[0]), vec[:, 0])
        return float(w[0])

    f_lo, f_hi = lam_min(lo), lam_min(hi)
    if f_lo * f_hi > 0:
        raise ValueError(f"lambda_min has one sign on [{lo}, {hi}]: {f_lo:.3g}, {f_hi:.3g}")
    v = brentq(lam_min, lo, hi, xtol=xtol, rtol=4 * np.finfo(float).eps)
    if v not in cache:
        lam_min(v)
    u, lam, mode = cache[v]
    mode = mode / max(float(np.max(np.abs(mode))), 1e-300)
    return {"value": float(v), "u": u, "lambda_min": lam, "mode": mode, "evaluations": len(cache)}


def default_amplitude(mesh, fraction=1e-3) -> float:
    """``stability.perturb_amplitude = 0``: ``fraction`` x the shortest element edge of ``mesh``."""
    from ..mesh.imperfection import smallest_edge

    return float(fraction) * smallest_edge(mesh)


def amplitude_branch(mech, param, value, u, mode, amplitudes, mu=0.0, T=None, M=None, maxiter=30):
    """Points of the branch that bifurcates from ``(value, u)`` along ``mode``, at given mode amplitudes.

    For each amplitude ``a`` the equilibrium is solved with the parameter free and the
    constraint ``mode^T M (u_a - u) = a mode^T M mode`` (the mode's share of the
    displacement held at ``a``: Newton on the bordered system of
    :func:`splitgel.mechanics.arclength.bordered_solve`).  Near a symmetric bifurcation
    ``value_a - value = c a^2``: ``c > 0`` supercritical (the branch exists past the
    bifurcation), ``c < 0`` subcritical (it exists only before it, unstable).

    Returns
    -------
    list of dict
        ``amplitude``, ``value``, ``u``, ``iterations`` (amplitudes whose solve failed are left out).
    """
    from .arclength import bordered_solve

    M = mass_matrix(mech) if M is None else M
    T = mech.T_ref if T is None else T
    free = mech.free
    c = np.asarray(M @ mode).ravel()
    c[~free] = 0.0
    norm = float(c @ mode)
    c /= norm  # so that c @ (u_a - u) is the amplitude in units of the mode (largest component 1)
    r_tol = mech.rtol * mech.force_scale
    h = 1e-3 if param == "mu" else 1e-2
    out = []
    for a in amplitudes:
        ua, va = u + a * mode, float(value)
        for it in range(1, maxiter + 1):
            m, t = _mu_T(param, va, mu, T)
            r, bad = mech.residual(ua, m, t)
            if bad is not None:
                break
            rp, _ = mech.residual(ua, *_mu_T(param, va + h, mu, T))
            rm, _ = mech.residual(ua, *_mu_T(param, va - h, mu, T))
            g = a - float(c @ (ua - u))
            if np.linalg.norm(r[free]) <= r_tol and abs(g) <= 1e-12:
                out.append({"amplitude": float(a), "value": va, "u": ua, "iterations": it - 1})
                break
            du, dv, _ = bordered_solve(mech.solve_linear, mech.tangent(ua, m, t), (rp - rm) / (2 * h), c, 0.0,
                                       -r, g, near_fold=True)
            du = np.asarray(du)
            du[~free] = 0.0
            ua, va = ua + du, va + dv
    return out


def stabilised_solve(mech, mu, T, u0, M=None, maxiter=300, shift=1.25, armijo=1e-4, max_halvings=30):
    """Equilibrium at (mu, T) reached from ``u0`` by descent on the energy (a stable state).

    Each iteration solves ``(K + sigma M) du = -R`` on the free dofs, ``sigma = 0`` when
    ``K`` has no negative eigenvalue (Newton) and ``shift |lambda_min|`` otherwise (then
    ``K + sigma M`` is positive definite and ``du`` a descent direction), and takes the
    largest step ``2^-k`` that lowers the energy by the Armijo condition.  Converged
    when the residual is below the mechanics' tolerance at a state with no negative
    eigenvalue.

    Returns
    -------
    NewtonResult
        ``converged`` False (with ``message``) if the descent stalled.
    """
    from .newton import NewtonResult

    M = mass_matrix(mech) if M is None else M
    free = mech.free
    idx = np.flatnonzero(free)
    Mf = sp.csc_matrix(M)[idx][:, idx]
    r_tol = mech.rtol * mech.force_scale
    u = mech.initial_guess(u0)
    res = NewtonResult(u=u.copy(), converged=False)
    E = mech.energy(u, mu, T)
    if not math.isfinite(E):
        res.message = "inadmissible start of the stabilised solve"
        return res
    for it in range(1, maxiter + 1):
        r, bad = mech.residual(u, mu, T)
        if bad is not None:
            res.message = "inadmissible state: " + bad["why"]
            return res
        rn = float(np.linalg.norm(r[free]))
        res.residual_norms.append(rn)
        K = mech.tangent(u, mu, T)
        Kf = sp.csc_matrix(K)[idx][:, idx]
        neg = negative_count(Kf)
        if rn <= r_tol and neg == 0:
            res.converged, res.u = True, u
            res.message = f"stable equilibrium in {it - 1} descent iterations"
            return res
        sigma = 0.0
        if neg is None or neg > 0:
            # just above -lambda_min: the unstable directions grow fastest (x (1 + 1/(shift - 1)) per
            # step on the critical mode), the line search keeps the energy going down
            w, _, _ = lowest_eigenvalues(K, M, free, 1)
            sigma = shift * abs(float(w[0]))
        du = np.zeros_like(u)
        du[idx] = spla.spsolve((Kf + sigma * Mf).tocsc(), -r[idx])
        slope = float(r @ du)
        alpha, ok = 1.0, False
        for _ in range(max_halvings):
            En = mech.energy(u + alpha * du, mu, T)
            if math.isfinite(En) and (En <= E + armijo * alpha * slope):
                ok = True
                break
            alpha *= 0.5
        if not ok:
            res.message = f"stabilised solve: line search failed at iteration {it} (residual {rn:.3e})"
            return res
        u, E = u + alpha * du, En
        res.iterations = it
        res.factorizations += 1
        res.linear_solves += 1
        res.u = u
        log.debug("descent %d: residual %.3e, %s negative, sigma %.3g, step %.3g", it, rn, neg, sigma, alpha)
    res.message = f"stabilised solve: no stable equilibrium in {maxiter} iterations"
    return res
