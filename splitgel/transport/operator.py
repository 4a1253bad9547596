"""The finite-volume operator shared by solvent and heat transport.

One cell-centred unknown ``u`` on a :class:`~splitgel.transport.bridge.MeshView`, with
Dirichlet values on chosen faces and zero flux elsewhere, and the implicit problem

    a u - Div( K Grad u ) = s            (cell-wise, per unit mesh volume)

``a`` (>= 0) and ``s`` are cell arrays, ``K`` a symmetric cell tensor field (interpolated
to faces by :meth:`MeshView.faces_from_cells`); in r-z everything is weighted by 2 pi r.

Discretisation: the normal part of the face flux is FiPy's implicit two-point flux
with the over-relaxed non-orthogonal split: with ``e`` the unit vector from the cell
centre to the neighbour's (a boundary face's centre), ``n = e / (e.n) + k`` and

    (K Grad u).n |f| = (n.K.n) |f| (u_b - u_a) / (d e.n)  +  |f| (K n - (n.K.n) e / (e.n)) . g

The first term is implicit (an M-matrix); the second, with ``g`` the arithmetic mean
of the two cells' Gauss gradients, holds both the tangential part of a tensor ``K``
and the non-orthogonal correction ``(n.K.n) k.g`` (``k`` is tangential to the face),
and is an explicit source swept to a fixed point (deferred correction).  The
non-orthogonal split is opt-in (``nonorthogonal=True``): it makes the scheme consistent on
skewed cells but the matrix of the fast path (correction implicit) is no longer an
M-matrix, and the maximum principle is lost (a distorted 3x3x3 cube cooled 303 -> 283 K
reached 308.98 K with it).  Off, ``e`` is taken as ``n``: the monotone two-point flux.  On
orthogonal faces ``e = n`` and it reduces to ``n.K.(g - (g.n) n)``.  It is applied on
interior faces only: on a Dirichlet face the tangential derivative of a constant
boundary value is exactly zero, and a closed face carries no flux at all.  Without the
split the two-point flux does not converge on skewed cells (validation/transport_mms.py,
``skewed``: rate 0.01 on recombined Gmsh quads).  (FiPy's own
rank-2 DiffusionTerm adds its explicit tangential part on boundary faces too, which
lets solvent leak through closed faces, and averages gradients harmonically; its
measured MMS rate was irregular, 2.07-2.19, hence this replacement.)
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from ..errors import NumericalFailure
from ._fipy import fipy, make_solver
from .bridge import MeshView

_log = logging.getLogger(__name__)


@dataclass
class SolveInfo:
    """What one implicit solve did.

    Attributes
    ----------
    sweeps : int
        FiPy sweeps (fixed-point iterations on the explicit tangential flux).
    residual : float
        FiPy's linear residual norm of the last sweep, before its solve.
    change : float
        Max-norm change of the unknown in the last sweep.
    linear_iterations : int
        Krylov iterations (LU: refinement steps) of the last sweep.
    wall_time_s : float
    """

    sweeps: int = 0
    residual: float = float("nan")
    change: float = float("nan")
    linear_iterations: int = 0
    wall_time_s: float = 0.0


class FVOperator:
    """Implicit cell-centred diffusion on the FiPy view of a scikit-fem mesh.

    Parameters
    ----------
    view : MeshView
    dirichlet_faces : str or list of str
        Boundary names (``skmesh.boundaries``) held at ``dirichlet_value``; the rest of
        the boundary is closed (zero flux).
    dirichlet_value : float
    u0 : float or ndarray (ncells,)
    solver : str or fipy Solver
        See :func:`~splitgel.transport._fipy.make_solver`.
    tol : float
        Linear tolerance, and the sweep tolerance on ``max |du| / max(1, max |u|)``.
    max_sweeps : int
    face_average : {"harmonic", "arithmetic"}
        Cell -> face interpolation of the coefficient tensor.
    name : str
        For messages.
    fast : bool
        Solve with scipy (:class:`_LinearFV`) instead of FiPy's terms: the same system.
    nonorthogonal : bool
        Over-relaxed non-orthogonal correction (module docstring): consistent on skewed
        cells, not monotone.
    """

    def __init__(self, view: MeshView, dirichlet_faces=(), dirichlet_value=0.0, u0=0.0, *,
                 solver="lu", tol=1e-12, max_sweeps=50, face_average="harmonic", name="u",
                 fast=True, nonorthogonal=False):
        fp = fipy()
        self.view = view
        self.name = name
        self.tol = float(tol)
        self.max_sweeps = int(max_sweeps)
        self.face_average = face_average
        self.solver = make_solver(solver, tol=tol)
        self.var = fp.CellVariable(mesh=view.fv, value=view.cell_values(u0, name), name=name)
        self.dirichlet_value = float(dirichlet_value)
        self.mask = view.mask(dirichlet_faces)
        self.dirichlet = np.asarray(self.mask, dtype=bool)
        if self.dirichlet.any():
            self.var.constrain(self.dirichlet_value, where=self.mask)
        fv = view.fv
        a, b = view.face_cells
        self._a, self._b = a, b
        self._interior = b >= 0
        self._normals = np.asarray(fv.faceNormals)          # a -> b, outward on the boundary
        self._area = np.asarray(fv._faceAreas) * view.face_weight
        self._dist = np.asarray(fv._cellDistances)
        # centre-to-centre direction: its angle to the normal is what the two-point flux
        # misses on skewed cells (over-relaxed split: implicit along e, the rest explicit)
        x = np.asarray(fv.cellCenters)
        d = np.where(self._interior, x[:, np.maximum(b, 0)], np.asarray(fv.faceCenters)) - x[:, a]
        e = d / np.linalg.norm(d, axis=0)
        #: largest angle (deg) between a face normal and its cell-centre line
        self.max_nonorthogonality = float(np.degrees(np.arccos(np.clip(np.min(np.abs(
            np.einsum("if,if->f", e, self._normals))), 0.0, 1.0))))
        if not nonorthogonal:
            e = self._normals  # the plain two-point flux: e taken along n
        self._cos = np.einsum("if,if->f", e, self._normals)
        self._delta = e / self._cos
        self._skewed = bool(np.any(np.abs(self._cos[self._interior] - 1.0) > 1e-12))
        self._volume = view.cell_volumes
        self._eq = None
        #: assemble and solve the same discrete system with scipy (see :class:`_LinearFV`)
        #: instead of FiPy's term machinery; FiPy stays the geometry and the reference
        self.fast = bool(fast)
        self._lin = _LinearFV(self) if self.fast else None

    def forget_factorizations(self):
        """Drop the kept LU preconditioner (the next Krylov solve factorises afresh)."""
        if self._lin is not None:
            self._lin._lu = None

    # -- face quantities ---------------------------------------------------------------------
    def face_tensor(self, K_cell) -> np.ndarray:
        """Face tensor (dim, dim, nfaces) interpolated from cells (unweighted)."""
        return self.view.faces_from_cells(np.asarray(K_cell, float), self.face_average)

    def _normal_coeff(self, Kf):
        """Implicit face coefficient ``(n.K.n) / (e.n)`` (times area / d: the two-point flux)."""
        n = self._normals
        return np.einsum("if,ijf,jf->f", n, Kf, n) / self._cos

    def _explicit(self, Kf) -> bool:
        """Whether the flux has an explicit part: a tensor with off-diagonals, or skewed faces."""
        return self._skewed or _has_offdiagonal(Kf)

    def _tangential_flux(self, Kf, u):
        """Explicit flux through each face (a -> b), times weighted area: tangential + non-orthogonal."""
        if not self._explicit(Kf):
            return None
        n = self._normals
        g = np.asarray(self._grad(u))
        a, b, i = self._a, self._b, self._interior
        gf = np.zeros_like(n)
        gf[:, i] = 0.5 * (g[:, a[i]] + g[:, b[i]])
        Kn = np.einsum("ijf,jf->if", Kf, n)
        nKn = np.einsum("if,if->f", Kn, n)
        q = np.einsum("if,if->f", Kn, gf) - nKn * np.einsum("if,if->f", gf, self._delta)
        q[~i] = 0.0
        return q * self._area

    def _grad(self, u):
        if self._lin is not None:
            return self._lin.grad(np.asarray(self.var.value) if u is None else np.asarray(u, float))
        if u is not None:
            self.var.value = u
        return self.var.grad.value

    def _scatter(self, face_flux):
        """Cell integrals of the divergence from face fluxes (a -> b)."""
        nc = self.view.ncells
        out = np.bincount(self._a, weights=face_flux, minlength=nc)
        i = self._interior
        out -= np.bincount(self._b[i], weights=face_flux[i], minlength=nc)
        return out

    # -- solve -------------------------------------------------------------------------------
    def _equation(self):
        if self._eq is None:
            fp = fipy()
            fv = self.view.fv
            coeff = fp.FaceVariable(mesh=fv, value=0.0)
            a = fp.CellVariable(mesh=fv, value=0.0)
            s = fp.CellVariable(mesh=fv, value=0.0)
            eq = fp.ImplicitSourceTerm(coeff=a, var=self.var) - fp.DiffusionTerm(coeff=coeff, var=self.var) == s
            # keep the assembled system: the tangential sweeps reuse it
            eq.cacheMatrix()
            eq.cacheRHSvector()
            self._eq = (eq, coeff, a, s)
        return self._eq

    def solve(self, K_cell, a_cell, s_cell, where=None) -> SolveInfo:
        """Solve ``a u - Div(K Grad u) = s`` for ``u`` (in place on :attr:`var`).

        Parameters
        ----------
        K_cell : ndarray (dim, dim, ncells)
        a_cell, s_cell : ndarray (ncells,)
            Per unit mesh volume, unweighted.
        where : dict, optional
            Context for the message of a failed solve.

        Returns
        -------
        SolveInfo
        """
        t0 = time.perf_counter()
        v = self.view
        Kf = self.face_tensor(K_cell)
        if self._lin is not None:
            return self._solve_fast(Kf, a_cell, s_cell, where, t0)
        eq, coeff, a, s = self._equation()
        # The equation object is built once: rebuilding FiPy's lazy variable tree costs
        # far more than the sparse solve below ~10^4 cells.  Only values change here.
        coeff.value = self._normal_coeff(Kf) * v.face_weight
        a.value = np.asarray(a_cell, float) * v.cell_weight
        s_base = np.asarray(s_cell, float) * v.cell_weight
        s.value = s_base
        tangential = self._explicit(Kf)
        info = SolveInfo()
        t_int = self._scatter(self._tangential_flux(Kf, None)) if tangential else 0.0
        # FiPy multiplies sources by the cell volume: pass the integral / volume.
        s.value = s_base + t_int / self._volume
        before = np.array(self.var.value)
        info.residual = float(eq.sweep(var=self.var, solver=self.solver))
        info.sweeps = 1
        conv = getattr(self.solver, "convergence", None)
        info.linear_iterations = int(getattr(conv, "iterations", 0) or 0)
        u = self._check(where, 1)
        info.change = float(np.max(np.abs(u - before)))
        if tangential:
            self._sweep_tangential(eq, Kf, t_int, info, where)
        info.wall_time_s = time.perf_counter() - t0
        return info

    def _solve_fast(self, Kf, a_cell, s_cell, where, t0) -> SolveInfo:
        """The same discrete problem in one direct (or Krylov) solve, tangential part implicit.

        FiPy's path sweeps the explicit tangential flux to a fixed point of
        ``A u = b + T u + t0``; here ``(A - T) u = b + t0`` is assembled and solved at once,
        which is that fixed point (to the sweep tolerance) without the sweeps.
        """
        v = self.view
        lin = self._lin
        A, b = lin.system(Kf, np.asarray(a_cell, float) * v.cell_weight * self._volume,
                          np.asarray(s_cell, float) * v.cell_weight * self._volume)
        before = np.asarray(self.var.value)
        u, its = lin.linear_solve(A, b, before)
        info = SolveInfo(sweeps=1, linear_iterations=its)
        if not np.all(np.isfinite(u)):
            raise NumericalFailure(f"{self.name}: linear solve gave non-finite values",
                                   where=dict(where or {}, sweep=1))
        info.change = float(np.max(np.abs(u - before)))
        info.residual = float(np.linalg.norm(A @ u - b))
        self.var.value = u
        info.wall_time_s = time.perf_counter() - t0
        return info

    def _sweep_solver(self, A):
        import scipy.sparse.linalg as sla

        kind = type(self.solver).__name__
        if "LU" in kind:
            lu = sla.splu(A.tocsc())
            return lambda b, x0: lu.solve(b)
        dinv = 1.0 / A.diagonal()
        M = sla.LinearOperator(A.shape, matvec=lambda x: dinv * x)
        krylov = sla.cg if "CG" in kind else sla.gmres

        def solve(b, x0):
            x, code = krylov(A, b, x0=x0, rtol=self.tol, atol=0.0, M=M, maxiter=5000)
            if code != 0:
                _log.warning("%s: tangential Krylov sweep did not converge (code %s)", self.name, code)
            return x

        return solve

    def _check(self, where, sweep):
        u = np.asarray(self.var.value)
        if not np.all(np.isfinite(u)):
            raise NumericalFailure(f"{self.name}: linear solve gave non-finite values",
                                   where=dict(where or {}, sweep=sweep))
        return u

    def _sweep_tangential(self, eq, Kf, t_int, info, where):
        """Fixed point on the explicit tangential flux with FiPy's matrix factorised once.

        Only the right-hand side changes between sweeps (by the tangential source), so
        re-assembling and re-factorising in FiPy for each sweep (what ``eq.sweep`` does)
        would repeat the same LU 10-30 times.  The first solve above used the configured
        solver; with LU the sweeps reuse one SuperLU factorisation of the same matrix,
        with a Krylov solver they run scipy's CG/GMRES (Jacobi) warm-started from the
        previous sweep.
        """
        A = eq.matrix.matrix
        b_fixed = np.asarray(eq.RHSvector) - t_int
        solve = self._sweep_solver(A)
        u = np.array(self.var.value)
        for k in range(2, self.max_sweeps + 1):
            t_int = self._scatter(self._tangential_flux(Kf, u))
            u_new = solve(b_fixed + t_int, u)
            info.change = float(np.max(np.abs(u_new - u)))
            info.sweeps = k
            u = u_new
            if not np.all(np.isfinite(u)):
                raise NumericalFailure(f"{self.name}: tangential sweep gave non-finite values",
                                       where=dict(where or {}, sweep=k))
            if info.change <= self.tol * max(1.0, float(np.max(np.abs(u)))):
                break
        else:
            _log.warning("%s: tangential sweeps stopped after %d, max change %.3e",
                         self.name, info.sweeps, info.change)
        self.var.value = u
        info.residual = float(np.linalg.norm(A @ u - b_fixed - t_int))

    # -- fluxes ------------------------------------------------------------------------------
    def face_flux(self, K_cell, u=None) -> np.ndarray:
        """Flux ``(K Grad u).n |f|`` through every face (a -> b; outward on the boundary).

        This is the discrete operator's own flux (two-point normal part + tangential part),
        2 pi r-weighted in r-z.  Closed faces carry exactly zero.

        Parameters
        ----------
        K_cell : ndarray (dim, dim, ncells)
        u : ndarray (ncells,), optional
            Defaults to the current value.

        Returns
        -------
        ndarray (nfaces,)
        """
        saved = np.array(self.var.value)
        u = saved if u is None else self.view.cell_values(u, self.name)
        Kf = self.face_tensor(K_cell)
        if self._lin is not None:
            return self._lin.face_flux(Kf, u)
        tpf = self._normal_coeff(Kf) * self._area / self._dist
        a, b, i = self._a, self._b, self._interior
        du = np.zeros(self.view.nfaces)
        du[i] = u[b[i]] - u[a[i]]
        d = self.dirichlet
        du[d] = self.dirichlet_value - u[a[d]]
        q = tpf * du
        try:
            t = self._tangential_flux(Kf, u)
        finally:
            self.var.value = saved
        if t is not None:
            q = q + t
        return q

    def divergence_integral(self, K_cell, u=None) -> np.ndarray:
        """Cell integrals of ``Div(K Grad u)`` (weighted); their sum is the boundary inflow."""
        return self._scatter(self.face_flux(K_cell, u))

    def inflow(self, K_cell, u=None) -> float:
        """Net inflow through the Dirichlet faces: ``sum (K Grad u).n |f|`` over them.

        The transported quantity's flux is ``-K Grad u``, so its inflow is the sum of
        :meth:`face_flux` (outward-oriented) over the Dirichlet faces.
        """
        q = self.face_flux(K_cell, u)
        return float(q[self.dirichlet].sum())


class _LinearFV:
    """The operator's discrete system as scipy sparse matrices, geometry precomputed once.

    Everything in :class:`FVOperator`'s discretisation is linear in ``u`` for given face
    coefficients: the two-point normal flux ``tpf (D u + d0)`` (``D`` the face-cell
    difference, ``d0`` the Dirichlet values) and the tangential flux
    ``area * w . avg(G u + g0)`` with ``G`` FiPy's Gauss cell gradient (face values
    interpolated with FiPy's distance ratio, constrained faces at their value) and
    ``avg`` the arithmetic mean of the two cells on interior faces.  The face-cell
    incidence, ``G`` and ``avg G`` are built once; a solve only rescales rows.
    """

    def __init__(self, op: FVOperator):
        import scipy.sparse as sp

        self.sp = sp
        v, fv = op.view, op.view.fv
        nc, nf, dim = v.ncells, v.nfaces, v.dim
        a, b, i = op._a, op._b, op._interior
        d = op.dirichlet
        self.nc, self.nf, self.dim = nc, nf, dim
        self.op = op
        fi = np.nonzero(i)[0]
        fd = np.nonzero(d)[0]
        # face difference: interior u_b - u_a, Dirichlet (value) - u_a, closed 0
        rows = np.concatenate([fi, fi, fd])
        cols = np.concatenate([b[fi], a[fi], a[fd]])
        vals = np.concatenate([np.ones(fi.size), -np.ones(fi.size), -np.ones(fd.size)])
        self.D = sp.csr_matrix((vals, (rows, cols)), shape=(nf, nc))
        self.d0 = np.where(d, op.dirichlet_value, 0.0)
        # scatter of a -> b face fluxes to cell integrals (out of a, into b)
        self.S = sp.csr_matrix((np.concatenate([np.ones(nf), -np.ones(fi.size)]),
                                (np.concatenate([a, b[fi]]), np.concatenate([np.arange(nf), fi]))),
                               shape=(nc, nf))
        # FiPy's face value: (u_2 - u_1) alpha + u_1 (id2 = id1 on boundary faces), then the
        # constraint value on constrained faces
        alpha = np.asarray(fv._faceToCellDistanceRatio, float)
        alpha = np.where(i, alpha, 0.0)
        bb = np.where(i, b, a)
        keep = ~d
        rows = np.concatenate([np.nonzero(keep)[0], fi])
        cols = np.concatenate([a[keep], bb[fi]])
        vals = np.concatenate([(1.0 - alpha)[keep], alpha[fi]])
        Fv = sp.csr_matrix((vals, (rows, cols)), shape=(nf, nc))
        fv0 = np.where(d, op.dirichlet_value, 0.0)
        proj = np.asarray(fv._areaProjections, float)          # (dim, nf), a -> b
        # Gauss gradient: (1/V) sum_f orientation * areaProj * face value
        O = sp.csr_matrix((np.concatenate([np.ones(nf), -np.ones(fi.size)]),
                           (np.concatenate([a, b[fi]]), np.concatenate([np.arange(nf), fi]))),
                          shape=(nc, nf))
        Vinv = sp.diags(1.0 / op.view.cell_volumes)
        self.G = [(Vinv @ O @ sp.diags(proj[k]) @ Fv).tocsr() for k in range(dim)]
        self.g0 = [Vinv @ (O @ (proj[k] * fv0)) for k in range(dim)]
        avg = sp.csr_matrix((np.full(2 * fi.size, 0.5), (np.concatenate([fi, fi]),
                                                         np.concatenate([a[fi], b[fi]]))), shape=(nf, nc))
        self.P = [(avg @ G).tocsr() for G in self.G]
        self.p0 = [avg @ g for g in self.g0]
        self.area, self.dist, self.normals = op._area, op._dist, op._normals
        self.cos, self.delta = op._cos, op._delta
        self.interior = i
        self._tangential_pattern()
        self._lu = None

    def _tangential_pattern(self):
        """COO triples of ``S diag(area w_k) P_k`` so that a solve only weights and sums them."""
        sp = self.sp
        # Q_k = diag(area * w_k) P_k : entries (f, c) of P_k scaled by (area w_k)[f]
        Pc = [P.tocoo() for P in self.P]
        self._q_f = np.concatenate([P.row for P in Pc])
        self._q_c = np.concatenate([P.col for P in Pc])
        self._q_v = np.concatenate([P.data for P in Pc])
        self._q_k = np.concatenate([np.full(P.nnz, k) for k, P in enumerate(Pc)])
        # tpf pattern: S diag(tpf) D
        Dc = self.D.tocoo()
        self._t_f, self._t_c, self._t_v = Dc.row, Dc.col, Dc.data
        del sp

    def grad(self, u) -> np.ndarray:
        return np.array([G @ u + g0 for G, g0 in zip(self.G, self.g0)])

    def _coefficients(self, Kf):
        op = self.op
        n = self.normals
        Kn = np.einsum("ijf,jf->if", Kf, n)
        nKn = np.einsum("if,if->f", Kn, n)
        tpf = nKn * self.area / (self.dist * self.cos)
        w = None
        if op._explicit(Kf):
            w = (Kn - nKn[None, :] * self.delta) * (self.area * self.interior)[None, :]
        del op
        return tpf, w

    def system(self, Kf, aV, sV):
        """``(A, b)`` of ``a V u - div_int(u) = s V`` with both flux parts implicit."""
        sp = self.sp
        tpf, w = self._coefficients(Kf)
        # face operator F u + f0 = face flux (a -> b)
        F = sp.csr_matrix((tpf[self._t_f] * self._t_v, (self._t_f, self._t_c)), shape=(self.nf, self.nc))
        f0 = tpf * self.d0
        if w is not None:
            Q = sp.csr_matrix((w[self._q_k, self._q_f] * self._q_v, (self._q_f, self._q_c)),
                              shape=(self.nf, self.nc))
            F = F + Q
            f0 = f0 + sum(w[k] * self.p0[k] for k in range(self.dim))
        A = (sp.diags(aV) - self.S @ F).tocsc()
        b = sV + self.S @ f0
        return A, b

    def face_flux(self, Kf, u):
        tpf, w = self._coefficients(Kf)
        q = tpf * (self.D @ u + self.d0)
        if w is not None:
            q = q + sum(w[k] * (self.P[k] @ u + self.p0[k]) for k in range(self.dim))
        return q

    def linear_solve(self, A, b, x0):
        """Direct (``"lu"``) or GMRES preconditioned with a kept LU of an earlier matrix.

        Consecutive systems (fixed-stress iterations, Picard, steps) differ little, so a
        kept factorisation is a near-exact preconditioner; it is renewed when GMRES needs
        more than ``REFACTOR_AFTER`` iterations or fails.  The tolerance is the operator's.
        """
        import scipy.sparse.linalg as sla

        kind = type(self.op.solver).__name__
        if "LU" in kind:
            return sla.splu(A).solve(b), 0
        its = 0
        if self._lu is not None:
            count = [0]

            def cb(_):
                count[0] += 1

            M = sla.LinearOperator(A.shape, matvec=self._lu.solve)
            x, code = sla.gmres(A, b, x0=x0, rtol=self.op.tol, atol=0.0, M=M, restart=30,
                                maxiter=self.REFACTOR_AFTER, callback=cb, callback_type="pr_norm")
            its = count[0]
            if code == 0 and its <= self.REFACTOR_AFTER and np.all(np.isfinite(x)):
                return x, its
        self._lu = sla.splu(A)
        x = self._lu.solve(b)
        return x, its

    REFACTOR_AFTER = 10


def _has_offdiagonal(K):
    d = K.shape[0]
    off = ~np.eye(d, dtype=bool)
    return bool(np.any(K[off] != 0))
