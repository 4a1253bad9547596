"""Pseudo-arc-length continuation of static equilibria through limit points (folds).

The unknowns are the displacement ``u`` and the load parameter ``lam`` (T in K or the
bath mu in kT).  Along the path, each new point ``y = (u, lam)`` solves

    R(u, lam) = 0,    N(y) = <t, y - y_prev>_W - ds = 0

with ``t`` the unit tangent at the previous point ``y_prev`` and ``ds`` the arc-length
step (Keller's pseudo-arc-length).  The inner product weighs the parameter by 1 and
the displacement by ``1 / (n_free L^2)`` (``L`` the mesh size), so that ``ds`` is in
units of the parameter and a unit of RMS displacement over the mesh size counts like a
unit of the parameter: both are O(1) across the volume transition of a gel.

Newton on the extended system solves the bordered matrix

    [ K      R_lam ] [du  ]   [-R]
    [ W t_u  t_lam ] [dlam] = [-N]

by block elimination (two solves with the mechanics' own linear solver) away from
folds.  At a fold ``K`` is singular (its null vector is the tangent), so elimination
divides by zero there; within ``fold_band`` of one (``|t_lam| < fold_band``), or when
elimination gives a poor answer, the full bordered matrix is factorised instead
(sparse LU with partial pivoting): it stays regular through a simple fold.

Folds are detected by a sign change of ``t_lam`` between consecutive points and located
by a secant (Illinois) iteration on the arc-length step from the point before, to
``|t_lam| <= fold_tol``.  ``R_lam`` is a central difference in ``lam``, exact up to
round-off because the residual is a quadratic in T (``T/T_ref`` times the affine
``chi(T)``) and affine in mu.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .continuation import ContinuationStopped, _cell_J
from .newton import NewtonResult

log = logging.getLogger(__name__)

_UNITS = {"T": "K", "mu": "kT"}


@dataclass
class ArcPoint:
    """One converged point of an arc-length path.

    Attributes
    ----------
    value : float
        The parameter (T in K or mu in kT).
    result : NewtonResult
        ``u`` and the Newton statistics of the corrector.
    arclength : float
        Arc length from the start (sum of the weighted chords, in units of the parameter).
    dparam_ds : float
        The parameter's component of the unit tangent (0 at a fold).
    kind : str
        ``"start"``, ``"point"``, ``"fold"`` (a located limit point) or ``"end"``.
    J_mean : float
        Mean of the element J (from dry).
    """

    value: float
    result: NewtonResult
    arclength: float
    dparam_ds: float
    kind: str
    J_mean: float


class _Path:
    """The extended system of one mechanics at a held field; the linear algebra of the path."""

    def __init__(self, mech, param, mu, T, fold_band):
        self.mech, self.param, self.mu, self.T = mech, param, mu, T
        self.free = mech.free
        nf = max(int(self.free.sum()), 1)
        size = float(np.ptp(mech.mesh.p, axis=1).max())
        # displacement weight of the arc-length metric (see the module docstring)
        self.w = self.free / (nf * size * size)
        self.r_tol = mech.rtol * mech.force_scale
        self.fold_band = float(fold_band)
        self.h = 1e-2 if param == "T" else 1e-3
        self.full_solves = 0
        self.block_solves = 0
        self.t_asm = 0.0
        self.t_sol = 0.0

    def _mu_T(self, lam):
        return (self.mu, lam) if self.param == "T" else (lam, self.T)

    def residual(self, u, lam):
        t0 = time.perf_counter()
        mu, T = self._mu_T(lam)
        r, bad = self.mech.residual(u, mu, T)
        self.t_asm += time.perf_counter() - t0
        return r, bad

    def r_lam(self, u, lam):
        """dR/dlam by central differences (exact for the quadratic dependence on T)."""
        rp, bp = self.residual(u, lam + self.h)
        rm, bm = self.residual(u, lam - self.h)
        if bp is not None or bm is not None:
            return None
        return (rp - rm) / (2.0 * self.h)

    def tangent_matrix(self, u, lam):
        t0 = time.perf_counter()
        mu, T = self._mu_T(lam)
        K = self.mech.tangent(u, mu, T)
        self.t_asm += time.perf_counter() - t0
        return K

    def norm(self, du, dlam):
        return math.sqrt(float(np.dot(self.w * du, du)) + dlam * dlam)

    def bordered(self, K, c, a, b, f, g, near_fold):
        """:func:`bordered_solve` with the mechanics' linear solver, counting the kind of solve."""
        t0 = time.perf_counter()
        try:
            x, y, full = bordered_solve(self.mech.solve_linear, K, c, a, b, f, g, near_fold)
        finally:
            self.t_sol += time.perf_counter() - t0
        if full:
            self.full_solves += 1
        else:
            self.block_solves += 1
        return x, y

    def unit_tangent(self, u, lam, t_prev, sign=1.0):
        """Unit tangent at (u, lam) oriented along ``t_prev`` (or with ``sign`` of t_lam at the start)."""
        c = self.r_lam(u, lam)
        if c is None:
            return None
        K = self.tangent_matrix(u, lam)
        if t_prev is None:
            # border a = 0, b = 1: y = 1 and K x = -c, the tangent of parameter stepping
            tu, tl = self.bordered(K, c, np.zeros_like(c), 1.0, np.zeros_like(c), 1.0, False)
        else:
            tu_p, tl_p = t_prev
            near = abs(tl_p) < self.fold_band
            tu, tl = self.bordered(K, c, self.w * tu_p, tl_p, np.zeros_like(c), 1.0, near)
        tu = np.asarray(tu)
        tu[~self.free] = 0.0
        n = self.norm(tu, tl)
        tu, tl = tu / n, tl / n
        if t_prev is None:
            if tl * sign < 0:
                tu, tl = -tu, -tl
        elif float(np.dot(self.w * tu, t_prev[0])) + tl * t_prev[1] < 0:
            tu, tl = -tu, -tl
        return tu, tl

    def correct(self, u0, lam0, t, ds, maxiter):
        """Newton on the extended system from the predictor ``y0 + ds t``; NewtonResult and lam."""
        tu, tl = t
        a = self.w * tu
        u = u0 + ds * tu
        lam = lam0 + ds * tl
        res = NewtonResult(u=u.copy(), converged=False)
        asm0, sol0 = self.t_asm, self.t_sol
        near = abs(tl) < self.fold_band

        def merit(r, n):
            return math.hypot(float(np.linalg.norm(r[self.free])) / self.mech.force_scale, n)

        r, bad = self.residual(u, lam)
        if bad is not None:
            res.message = "inadmissible predictor: " + bad["why"]
            return res, lam
        n = float(np.dot(a, u - u0)) + tl * (lam - lam0) - ds
        m = merit(r, n)
        for it in range(1, maxiter + 1):
            c = self.r_lam(u, lam)
            if c is None:
                res.message = "inadmissible state in dR/dlam"
                break
            K = self.tangent_matrix(u, lam)
            try:
                du, dl = self.bordered(K, c, a, tl, -r, -n, near)
            except Exception as exc:  # noqa: BLE001 - singular extended system
                res.message = f"bordered solve failed: {exc}"
                break
            du = np.asarray(du)
            du[~self.free] = 0.0
            if not (np.all(np.isfinite(du)) and math.isfinite(dl)):
                res.message = "bordered solve returned non-finite values"
                break
            alpha, ok = 1.0, False
            for _ in range(13):
                ut, lt = u + alpha * du, lam + alpha * dl
                rt, bad = self.residual(ut, lt)
                if bad is None:
                    nt = float(np.dot(a, ut - u0)) + tl * (lt - lam0) - ds
                    mt = merit(rt, nt)
                    if math.isfinite(mt) and (mt <= (1.0 - 1e-4 * alpha) * m or
                                              float(np.linalg.norm(rt[self.free])) <= self.r_tol):
                        ok = True
                        break
                alpha *= 0.5
            res.iterations = it
            if not ok:
                res.message = f"line search failed at iteration {it}"
                break
            u, lam, r, n, m = ut, lt, rt, nt, mt
            dn = float(alpha * np.max(np.abs(du))) if du.size else 0.0
            res.u = u
            res.residual_norms.append(float(np.linalg.norm(r[self.free])))
            res.increment_norms.append(dn)
            if (res.residual_norms[-1] <= self.r_tol and dn <= self.mech.du_tol
                    and abs(alpha * dl) <= 1e-10 * max(1.0, abs(lam)) and abs(n) <= 1e-10 * max(ds, 1e-300)
                    + 1e-14):
                res.converged = True
                res.message = f"converged in {it} iterations"
                break
        else:
            res.message = f"no convergence in {maxiter} iterations"
        res.time_assembly, res.time_solve = self.t_asm - asm0, self.t_sol - sol0
        res.factorizations = res.iterations
        return res, lam


def bordered_solve(solve_linear, K, c, a, b, f, g, near_fold=False, check=1e-8):
    """Solve ``[[K, c], [a^T, b]] [x; y] = [f; g]``.

    Block elimination (``K x1 = f``, ``K x2 = c`` with ``solve_linear``) unless
    ``near_fold``; its answer is checked against the whole system and, when poor (K
    nearly singular) or when a solve fails, the full bordered matrix is factorised
    (sparse LU, partial pivoting).

    Returns
    -------
    x : ndarray
    y : float
    full : bool
        Whether the full bordered system was solved.
    """
    if not near_fold:
        try:
            x1 = np.asarray(solve_linear(K, f)).ravel()
            x2 = np.asarray(solve_linear(K, c)).ravel()
            den = b - float(np.dot(a, x2))
            scale = abs(b) + float(np.linalg.norm(a) * np.linalg.norm(x2))
            if np.all(np.isfinite(x1)) and np.all(np.isfinite(x2)) and abs(den) > 1e-10 * scale:
                y = (g - float(np.dot(a, x1))) / den
                x = x1 - y * x2
                # elimination amplifies the error of a nearly singular K: check the whole system
                res = np.linalg.norm(K @ x + c * y - f) + abs(float(np.dot(a, x)) + b * y - g)
                if res <= check * (np.linalg.norm(f) + abs(g) + 1e-300):
                    return x, y, False
        except Exception as exc:  # noqa: BLE001 - a singular or failed solve: use the full system
            log.debug("block elimination failed (%s): full bordered system", exc)
    A = sp.bmat([[sp.csr_matrix(K), sp.csr_matrix(c[:, None])], [sp.csr_matrix(a[None, :]), sp.csr_matrix([[b]])]],
                format="csc")
    # partial pivoting: the bordered matrix is neither symmetric nor definite
    z = spla.spsolve(A, np.concatenate([f, [g]]), permc_spec="COLAMD")
    return z[:-1], float(z[-1]), True


def arclength_path(mech, start, end, param="T", mu=0.0, T=None, u0=None, ds0=0.25, ds_min=1e-6, ds_max=1.0,
              target_iterations=4, max_steps=2000, max_dJ=0.25, min_cos=0.8, fold_band=0.05, fold_tol=1e-8,
              corrector_maxit=15):
    """Follow equilibria by pseudo-arc-length from ``param = start`` until it reaches ``end``.

    Parameters
    ----------
    mech : GelMechanics
    start, end : float
        First and last value of the parameter.  The path ends at its first crossing of
        ``end`` in the direction from ``start`` to ``end`` (after any folds in between).
    param : {"T", "mu"}
        The free parameter; the other one is held (``mu`` or ``T``).
    mu, T : float or ndarray (nel,)
        The held field (``T`` defaults to ``mech.T_ref``).
    u0 : ndarray, optional
        Guess of the state at ``start`` (default: the mesh state).
    ds0, ds_min, ds_max : float
        First, smallest and largest arc-length step (units of the parameter).
    target_iterations : int
        Corrector iterations aimed at; the step grows (up to x2) below, shrinks above.
    max_steps : int
        Accepted steps at most before :class:`ContinuationStopped`.
    max_dJ : float
        Largest accepted relative change of an element's J per step (a jump to another
        branch is rejected and the step halved).
    min_cos : float
        Smallest accepted cosine between consecutive tangents (a sharp turn means the
        corrector left the branch).
    fold_band : float
        ``|dparam/ds|`` below which the full bordered system is used.
    fold_tol : float
        A located fold has ``|dparam/ds| <= fold_tol``.
    corrector_maxit : int

    Yields
    ------
    ArcPoint
        The start, every accepted point, each located fold (kind ``"fold"``, between the
        points on either side) and the end point at exactly ``end`` (kind ``"end"``).

    Raises
    ------
    ContinuationStopped
        The step fell below ``ds_min``, ``max_steps`` was reached, or the path returned
        past ``start``; ``last`` holds the last converged ``(value, NewtonResult)``.
    """
    if param not in ("T", "mu"):
        raise ValueError(f"param must be 'T' or 'mu', got {param!r}")
    unit = _UNITS[param]
    if T is None:
        T = mech.T_ref
    start, end = float(start), float(end)
    if start == end:
        raise ValueError("arc-length continuation needs start != end")
    direction = math.copysign(1.0, end - start)
    path = _Path(mech, param, mu, T, fold_band)

    res = mech.solve(mu=mu, T=start, u0=u0) if param == "T" else mech.solve(mu=start, T=T, u0=u0)
    if not res.converged:
        raise ContinuationStopped(
            f"initial state at {param}={start:.6g} {unit} did not converge: {res.message}",
            {**res.where, param: start}, param, None, 0.0, res.message)
    u, lam = res.u, start
    t = path.unit_tangent(u, lam, None, sign=direction)
    if t is None:
        raise ContinuationStopped("inadmissible state at the start", {param: start}, param, (lam, res), 0.0,
                                  "inadmissible")
    J = _cell_J(mech, u)
    s = 0.0
    yield ArcPoint(lam, res, s, t[1], "start", float(np.mean(J)))

    def stop(msg, tried):
        log.info(msg)
        raise ContinuationStopped(msg, {param: lam, "arclength": s, "tried_step": tried}, param, (lam, res),
                                  tried, msg)

    def attempt(u_a, lam_a, t_a, J_a, h):
        """Corrector from (u_a, lam_a) along t_a with step h; (result, lam, tangent, J) or a reason."""
        r, ln = path.correct(u_a, lam_a, t_a, h, corrector_maxit)
        if not r.converged:
            return None, r.message
        Jn = _cell_J(mech, r.u)
        jump = float(np.max(np.abs(Jn / J_a - 1.0)))
        if jump > max_dJ:
            return None, f"J jumped by {jump:.0%} (another branch)"
        tn = path.unit_tangent(r.u, ln, t_a)
        if tn is None:
            return None, "inadmissible tangent"
        cos = float(np.dot(path.w * tn[0], t_a[0])) + tn[1] * t_a[1]
        if cos < min_cos:
            return None, f"tangent turned by {math.degrees(math.acos(max(-1.0, min(1.0, cos)))):.0f} deg"
        return (r, ln, tn, Jn), ""

    ds = float(ds0)
    steps = 0
    while True:
        if steps >= max_steps:
            stop(f"arc-length continuation: {max_steps} steps without reaching {param} = {end:.6g} {unit}", ds)
        out, why = attempt(u, lam, t, J, ds)
        if out is None:
            ds *= 0.5
            log.debug("arc-length step rejected (%s): ds -> %.3g", why, ds)
            if ds < ds_min:
                stop(f"arc-length continuation stopped at {param} = {lam:.8g} {unit}, s = {s:.6g}: "
                     f"step below {ds_min:g} ({why})", ds)
            continue
        r, ln, tn, Jn = out
        steps += 1
        if tn[1] * t[1] < 0:
            fold = _locate_fold(path, attempt, u, lam, t, J, ds, t[1], tn[1], fold_tol)
            if fold is not None:
                rf, lf, tf, Jf, hf = fold
                sf = s + path.norm(rf.u - u, lf - lam)
                log.info("fold at %s = %.8g %s, J = %.6g (s = %.6g, dparam/ds = %.2e)", param, lf, unit,
                         float(np.mean(Jf)), sf, tf[1])
                yield ArcPoint(lf, rf, sf, tf[1], "fold", float(np.mean(Jf)))
            else:
                log.warning("fold between %s = %.8g and %.8g %s not located to |dparam/ds| <= %g", param, lam,
                            ln, unit, fold_tol)
        crossed = (ln - end) * direction >= 0 and tn[1] * direction > 0
        if crossed:
            # the last point at exactly the end value: parameter stepping from the interpolated state
            frac = (end - lam) / (ln - lam) if ln != lam else 1.0
            guess = u + frac * (r.u - u)
            re = mech.solve(mu=mu, T=end, u0=guess) if param == "T" else mech.solve(mu=end, T=T, u0=guess)
            if not re.converged:
                stop(f"the end point {param} = {end:.6g} {unit} did not converge: {re.message}", ds)
            s_end = s + path.norm(re.u - u, end - lam)
            te = path.unit_tangent(re.u, end, t)
            lam, u, res = end, re.u, re
            log.info("arc-length path reached %s = %.6g %s after %d steps (s = %.6g; %d full bordered, %d block "
                     "solves)", param, end, unit, steps, s_end, path.full_solves, path.block_solves)
            s = s_end
            yield ArcPoint(end, re, s_end, te[1] if te is not None else float("nan"), "end",
                           float(np.mean(_cell_J(mech, re.u))))
            return
        s += path.norm(r.u - u, ln - lam)
        u, lam, t, J, res = r.u, ln, tn, Jn, r
        if (lam - start) * direction < -abs(end - start):
            stop(f"arc-length path went back past the start ({param} = {lam:.6g} {unit})", ds)
        yield ArcPoint(lam, r, s, t[1], "point", float(np.mean(J)))
        if r.iterations <= target_iterations:
            ds = min(ds * min(2.0, target_iterations / max(r.iterations, 1)), ds_max)
        else:
            ds = max(ds * max(0.5, target_iterations / r.iterations), ds_min)


def _locate_fold(path, attempt, u, lam, t, J, ds, g0, g1, tol, maxit=30):
    """Illinois iteration for the step h in (0, ds) from (u, lam) where dparam/ds = 0."""
    a, b, ga, gb = 0.0, ds, g0, g1
    best = None
    side = 0
    for _ in range(maxit):
        h = b - gb * (b - a) / (gb - ga)
        if not (a < h < b):
            h = 0.5 * (a + b)
        out, _ = attempt(u, lam, t, J, h)
        if out is None:
            h = 0.5 * (a + b)
            out, _ = attempt(u, lam, t, J, h)
            if out is None:
                return best
        r, ln, tn, Jn = out
        g = tn[1]
        best = (r, ln, tn, Jn, h)
        if abs(g) <= tol:
            return best
        if g * ga > 0:
            a, ga = h, g
            if side == -1:
                gb *= 0.5
            side = -1
        else:
            b, gb = h, g
            if side == 1:
                ga *= 0.5
            side = 1
        if b - a <= 1e-14 * max(ds, 1.0):
            return best
    return best
