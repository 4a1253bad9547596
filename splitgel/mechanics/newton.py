"""Newton's method with a backtracking line search on the residual norm."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

log = logging.getLogger(__name__)


@dataclass
class NewtonResult:
    """Outcome of one nonlinear solve.

    Attributes
    ----------
    u : ndarray
        Displacement dofs (the last accepted iterate if not converged).
    converged : bool
    iterations : int
        Newton iterations (tangent solves) done.
    residual_norms : list of float
        ``||r||`` (free dofs) of the initial guess and after each iteration.
    increment_norms : list of float
        ``max |du|`` of each accepted (line-searched) increment.
    time_assembly, time_solve : float
        Seconds in residual/tangent assembly and in the linear solver.
    message : str
        Why it stopped.
    where : dict
        On failure: element index, coordinates, J and the reason, if known.
    """

    u: np.ndarray
    converged: bool
    iterations: int = 0
    residual_norms: list = field(default_factory=list)
    increment_norms: list = field(default_factory=list)
    time_assembly: float = 0.0
    time_solve: float = 0.0
    #: tangent factorisations done (modified Newton: fewer than ``iterations``; an
    #: iterative solver: its direct fallbacks only)
    factorizations: int = 0
    #: linear solves done (with a kept factorisation: more than ``factorizations``)
    linear_solves: int = 0
    #: Krylov iterations of those solves (0 for direct solvers)
    krylov_iterations: int = 0
    message: str = ""
    where: dict = field(default_factory=dict)
    #: the solution was reached by the energy descent past a snap (a crease closing), far from
    #: the start on purpose: a continuation accepts that jump
    snapped: bool = False

    @property
    def seconds(self) -> dict:
        """``{"assembly": ..., "solve": ...}``."""
        return {"assembly": self.time_assembly, "solve": self.time_solve}


#: Krylov steps with a kept factorisation (FactorCache.krylov): GMRES's relative tolerance and
#: iterations at most before a fresh factorisation is cheaper
KRYLOV_RTOL = 1e-4
KRYLOV_MAXITER = 12


def _krylov_step(residual, u, r, lu, free):
    """The Newton step ``J du = -r`` by GMRES, ``J v`` by differences of ``residual``, preconditioned
    by the kept factorisation ``lu`` of an earlier Jacobian.  Returns ``(du, iterations)``."""
    import scipy.sparse.linalg as spla

    n = u.size
    fixed = ~free
    scale = 1.0 + float(np.max(np.abs(u)))
    its = [0]

    def matvec(v):
        v = np.asarray(v).ravel()
        vf = np.where(free, v, 0.0)
        nv = float(np.linalg.norm(vf))
        if nv == 0.0:
            return v * fixed
        h = 1e-7 * scale / nv
        rp, bad = residual(u + h * vf)
        if bad is not None:
            raise ArithmeticError("inadmissible state in a Krylov product")
        return (rp - r) / h + v * fixed

    def precond(v):
        its[0] += 1
        return np.asarray(lu.solve(np.asarray(v).ravel())).ravel()

    A = spla.LinearOperator((n, n), matvec=matvec, dtype=float)
    M = spla.LinearOperator((n, n), matvec=precond, dtype=float)
    du, info = spla.gmres(A, -r, M=M, rtol=KRYLOV_RTOL, atol=0.0, restart=KRYLOV_MAXITER,
                          maxiter=1)
    if info != 0:
        raise ArithmeticError(f"GMRES did not converge in {KRYLOV_MAXITER} iterations")
    return np.asarray(du).ravel(), its[0]


class FactorCache:
    """A tangent factorisation kept between Newton solves (modified Newton).

    ``factorize(K)`` returns an object with ``solve(b)``.  :func:`newton` first tries
    steps with the kept factorisation and refactorises at the current iterate when a
    step does not contract the residual by ``rate`` (or fails): the converged solution
    and the stopping test are those of full Newton, only the work changes.
    """

    def __init__(self, factorize, rate=0.1, krylov=False):
        # 0.1 rather than 0.25: on the 8^3 Q2 cube, 16 % fewer back-substitutions for one
        # factorisation more every ten steps (a back-substitution costs ~1/50 of a factorisation)
        self.factorize, self.rate = factorize, float(rate)
        #: after a poor modified step, try the Newton step by GMRES with the kept factorisation
        #: as preconditioner (differences of the residual for J v) before refactorising
        self.krylov = bool(krylov)
        self.lu = None

    def clear(self):
        """Drop the kept factorisation and free its memory (``factorize.free``, where the
        factoriser has one: PARDISO's factor lives in MKL's memory, not in the object)."""
        self.lu = None
        free = getattr(self.factorize, "free", None)
        if free is not None:
            free()


def newton(residual, tangent, solve, u, free, r_tol, du_tol, maxiter=25, max_halvings=12, cache=None,
           weights=None, min_iterations=0):
    """Solve ``residual(u) = 0``.

    Parameters
    ----------
    residual : callable(u) -> (r, bad)
        Global residual (zero at constrained dofs) and ``None`` or a dict
        describing why ``u`` is inadmissible (J <= 1, NaN).
    tangent : callable(u) -> K
        Tangent with identity rows/columns at constrained dofs.
    solve : callable(K, b) -> x
    u : ndarray
        Initial guess with the Dirichlet values already set.
    free : ndarray of bool
        Unconstrained dofs.
    r_tol : float
        Absolute residual tolerance.
    du_tol : float
        Tolerance on ``max |du|`` of the last increment.
    maxiter, max_halvings : int
    cache : FactorCache, optional
        Reuse a kept factorisation (modified Newton) while it contracts the residual by
        ``cache.rate`` per step; otherwise a fresh tangent is factorised (and kept).
    weights : ndarray, optional
        Per-dof weights of the residual norm (the tests and the line search measure
        ``||weights * r||``; the linear solves take ``r`` as it is): a system whose
        equations carry different units weighs them by their tolerances.
    min_iterations : int
        Iterations to take even when the start already meets the tolerance (0 or 1): a
        start that meets an absolute tolerance only because the problem is small (the
        coupled step at tiny dt) is not yet its solution.

    Returns
    -------
    NewtonResult
    """
    res = NewtonResult(u=u.copy(), converged=False)
    w = None if weights is None else np.asarray(weights, float)[free]

    def norm(r):
        return float(np.linalg.norm(r[free] if w is None else w * r[free]))

    t0 = time.perf_counter()
    r, bad = residual(u)
    res.time_assembly += time.perf_counter() - t0
    if bad is not None:
        res.message, res.where = "inadmissible initial guess: " + bad["why"], bad
        return res
    rn = norm(r)
    res.residual_norms.append(rn)
    if not np.isfinite(rn):
        res.message = "residual is not finite at the initial guess"
        return res
    if rn <= r_tol and min_iterations == 0:
        res.converged, res.message = True, "initial guess satisfies the tolerance"
        return res
    fresh_needed = cache is None or cache.lu is None
    it = 0
    while it < maxiter:
        if cache is not None and not fresh_needed:
            # modified step with the kept factorisation: accept only a good contraction; then
            # (cache.krylov) the Newton step by GMRES preconditioned with it, before refactorising
            for krylov in (False, True) if cache.krylov else (False,):
                t1 = time.perf_counter()
                res.linear_solves += 1
                try:
                    if krylov:
                        du, k = _krylov_step(residual, u, r, cache.lu, free)
                        res.krylov_iterations += k
                    else:
                        du = np.asarray(cache.lu.solve(-r)).ravel()
                    ok = bool(np.all(np.isfinite(du)))
                except Exception:  # noqa: BLE001 - any trouble: refactorise
                    ok = False
                t2 = time.perf_counter()
                res.time_solve += t2 - t1
                if not ok:
                    break
                du[~free] = 0.0
                trial = u + du
                rt, bad = residual(trial)
                res.time_assembly += time.perf_counter() - t2
                rtn = norm(rt) if bad is None else np.inf
                if bad is None and np.isfinite(rtn) and (rtn <= cache.rate * rn or rtn <= r_tol):
                    break
                ok = False
            if ok:
                it += 1
                res.iterations = it
                u, r, rn = trial, rt, rtn
                dn = float(np.max(np.abs(du))) if du.size else 0.0
                res.u = u
                res.residual_norms.append(rn)
                res.increment_norms.append(dn)
                # modified steps converge linearly at the observed rate rho, so what is
                # left of the error is about rho / (1 - rho) of the last increment
                # (a step accepted for being below r_tol without contracting: full Newton's test)
                rho = rn / res.residual_norms[-2] if res.residual_norms[-2] > 0 else 0.0
                left = dn * rho / (1.0 - rho) if rho < 0.5 else dn
                if rn <= r_tol and left <= du_tol:
                    res.converged = True
                    res.message = f"converged in {it} iterations ({res.factorizations} factorisations)"
                    return res
                continue
            fresh_needed = True
            continue
        it += 1
        if cache is not None:
            # the stale factor's memory (PARDISO's too) is given back before the tangent's
            # temporaries and the new factor need theirs: the peak holds one factor, not two
            cache.clear()
        t0 = time.perf_counter()
        K = tangent(u)
        t1 = time.perf_counter()
        res.linear_solves += 1
        try:
            if cache is not None:
                cache.lu = cache.factorize(K)
                res.factorizations += 1
                du = cache.lu.solve(-r)
                fresh_needed = False
            else:
                du = solve(K, -r)
                res.factorizations += 1
        except Exception as exc:  # singular factorisation, CG breakdown
            res.time_assembly += t1 - t0
            res.iterations = it
            res.message = f"linear solve failed: {exc}"
            return res
        t2 = time.perf_counter()
        res.time_assembly += t1 - t0
        res.time_solve += t2 - t1
        du = np.asarray(du).ravel()
        du[~free] = 0.0
        if not np.all(np.isfinite(du)):
            res.iterations = it
            res.message = "linear solve returned non-finite values (singular tangent)"
            return res
        alpha, accepted, last_bad = 1.0, False, None
        for _ in range(max_halvings + 1):
            trial = u + alpha * du
            t0 = time.perf_counter()
            rt, bad = residual(trial)
            res.time_assembly += time.perf_counter() - t0
            if bad is None:
                rtn = norm(rt)
                # Sufficient decrease, or already below tolerance (the norm
                # sits on its round-off floor and need not decrease further).
                if np.isfinite(rtn) and (rtn <= (1.0 - 1e-4 * alpha) * rn or rtn <= r_tol):
                    accepted = True
                    break
            else:
                last_bad = bad
            alpha *= 0.5
        res.iterations = it
        if not accepted:
            res.message = (f"line search failed at iteration {it} (residual {rn:.3e})"
                           + (f"; {last_bad['why']}" if last_bad else ""))
            res.where = last_bad or {}
            return res
        u, r, rn = trial, rt, rtn
        dn = float(alpha * np.max(np.abs(du))) if du.size else 0.0
        res.u = u
        res.residual_norms.append(rn)
        res.increment_norms.append(dn)
        log.debug("newton %d: |r| = %.3e, |du| = %.3e, alpha = %g", it, rn, dn, alpha)
        if rn <= r_tol and dn <= du_tol:
            res.converged = True
            res.message = f"converged in {it} iterations"
            return res
    if cache is not None:
        cache.clear()
    res.message = f"no convergence in {maxiter} iterations (residual {rn:.3e})"
    return res
