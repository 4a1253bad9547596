"""The finite-volume operator shared by solvent and heat transport.

One cell-centred unknown ``u`` on a :class:`~splitgel.transport.bridge.MeshView`, with
Dirichlet values on chosen faces and zero flux elsewhere, and the implicit problem

    a u - Div( K Grad u ) = s            (cell-wise, per unit mesh volume)

``a`` (>= 0) and ``s`` are cell arrays, ``K`` a symmetric cell tensor field (interpolated
to faces by :meth:`MeshView.faces_from_cells`); in r-z everything is weighted by 2 pi r.

Discretisation: the normal part of the face flux is FiPy's implicit two-point flux
``(n.K.n) |f| (u_b - u_a) / d`` (an M-matrix, monotone, on orthogonal meshes).  The
tangential part ``n.K.(g - (g.n) n)``, with ``g`` the arithmetic mean of the two cells'
Gauss gradients, is an explicit source swept to a fixed point.  It is applied on
interior faces only: on a Dirichlet face the tangential derivative of a constant
boundary value is exactly zero, and a closed face carries no flux at all.  (FiPy's own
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
    """

    def __init__(self, view: MeshView, dirichlet_faces=(), dirichlet_value=0.0, u0=0.0, *,
                 solver="lu", tol=1e-12, max_sweeps=50, face_average="harmonic", name="u"):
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
        self._volume = np.asarray(fv.cellVolumes)
        self._eq = None

    # -- face quantities ---------------------------------------------------------------------
    def face_tensor(self, K_cell) -> np.ndarray:
        """Face tensor (dim, dim, nfaces) interpolated from cells (unweighted)."""
        return self.view.faces_from_cells(np.asarray(K_cell, float), self.face_average)

    def _normal_coeff(self, Kf):
        n = self._normals
        return np.einsum("if,ijf,jf->f", n, Kf, n)

    def _tangential_flux(self, Kf, u):
        """Explicit tangential flux through each face (a -> b), times weighted area."""
        if not _has_offdiagonal(Kf):
            return None
        n = self._normals
        g = np.asarray(self._grad(u))
        a, b, i = self._a, self._b, self._interior
        gf = np.zeros_like(n)
        gf[:, i] = 0.5 * (g[:, a[i]] + g[:, b[i]])
        Kn = np.einsum("ijf,jf->if", Kf, n)
        nKn = np.einsum("if,if->f", Kn, n)
        q = np.einsum("if,if->f", Kn, gf) - nKn * np.einsum("if,if->f", gf, n)
        q[~i] = 0.0
        return q * self._area

    def _grad(self, u):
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
        eq, coeff, a, s = self._equation()
        # The equation object is built once: rebuilding FiPy's lazy variable tree costs
        # far more than the sparse solve below ~10^4 cells.  Only values change here.
        coeff.value = self._normal_coeff(Kf) * v.face_weight
        a.value = np.asarray(a_cell, float) * v.cell_weight
        s_base = np.asarray(s_cell, float) * v.cell_weight
        s.value = s_base
        tangential = _has_offdiagonal(Kf)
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


def _has_offdiagonal(K):
    d = K.shape[0]
    off = ~np.eye(d, dtype=bool)
    return bool(np.any(K[off] != 0))
