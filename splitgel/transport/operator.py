"""The finite-volume operator shared by solvent and heat transport, and its two engines.

One cell-centred unknown ``u`` on a :class:`~splitgel.transport.bridge.MeshView`, with
Dirichlet values on chosen faces and zero flux elsewhere, and the implicit problem

.. math::

    c \\frac{u - u^{old}}{\\Delta t} + a u - \\operatorname{Div}(K \\operatorname{Grad} u) = s

(cell-wise, per unit mesh volume; docs/model.md section 9).  ``c``, ``a`` (>= 0) and
``s`` are cell arrays, ``K`` a symmetric cell tensor field (interpolated to faces by
:meth:`MeshView.faces_from_cells`); in r-z everything is weighted by 2 pi r.

**One description, two engines.**  :class:`FVDiscretisation` turns ``(K, c, a, s, dt,
u_old, boundary value)`` into an :class:`FVSystem`: per face the implicit two-point
transmissibility and the weights of the tangential flux, per cell the integrated
storage, sink and source, per face the Dirichlet value.  Both engines solve exactly
that system, so they cannot drift apart:

- ``"scipy"`` (:class:`ScipyEngine`) assembles it as one sparse matrix, tangential
  part implicit, and solves it at once;
- ``"fipy"`` (:class:`FipyEngine`) poses it as FiPy's own terms,
  ``TransientTerm + ImplicitSourceTerm - DiffusionTerm == source``, with the face
  coefficient of the ``DiffusionTerm`` set from the transmissibility, and sweeps the
  tangential flux as an explicit source (deferred correction) to the same fixed point.

Discretisation: the normal part of the face flux is the implicit two-point flux with
the over-relaxed non-orthogonal split: with ``e`` the unit vector from the cell centre
to the neighbour's (a boundary face's centre), ``n = e / (e.n) + k`` and

    (K Grad u).n |f| = (n.K.n) |f| (u_b - u_a) / (d e.n)  +  |f| (K n - (n.K.n) e / (e.n)) . g

The first term is implicit (an M-matrix); the second, with ``g`` the arithmetic mean
of the two cells' Gauss gradients, holds both the tangential part of a tensor ``K``
and the non-orthogonal correction ``(n.K.n) k.g`` (``k`` is tangential to the face).
The non-orthogonal split is opt-in (``nonorthogonal=True``): it makes the scheme
consistent on skewed cells but the matrix (correction implicit) is no longer an
M-matrix, and the maximum principle is lost (a distorted 3x3x3 cube cooled 303 -> 283 K
reached 308.98 K with it).  Off, ``e`` is taken as ``n``: the monotone two-point flux.
On orthogonal faces ``e = n`` and it reduces to ``n.K.(g - (g.n) n)``.  It is applied
on interior faces only: on a Dirichlet face the tangential derivative of a constant
boundary value is exactly zero, and a closed face carries no flux at all.  Without the
split the two-point flux does not converge on skewed cells (validation/transport_mms.py,
``skewed``: rate 0.01 on recombined Gmsh quads).

**Where FiPy is wrong, and what the FiPy engine does instead** (docs/model.md section 9):

1. FiPy's rank-2 ``DiffusionTerm`` adds its explicit tangential part on boundary faces
   too, so solvent leaks through closed faces (and it averages the gradients
   harmonically; its measured MMS rate was irregular, 2.07-2.19).  The engine gives
   ``DiffusionTerm`` only the scalar normal coefficient and adds the tangential flux
   of interior faces itself, as a source.
2. FiPy's ``cellVolumes`` come from face centres and normals, which is wrong for hexes
   with non-planar faces (negative on a distorted 3^3 cube).  FiPy multiplies every
   cell term by its own volume, so the engine hands it coefficients divided by FiPy's
   volume and multiplied by the exact one.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, NumericalFailure
from ._fipy import fipy, kept_lu_preconditioner, make_solver, solver_name
from .bridge import MeshView

_log = logging.getLogger(__name__)

#: transport engines: ``solver.transport_engine`` of a scene
ENGINES = ("scipy", "fipy")

#: a kept LU is refactorised when GMRES preconditioned by it needs more iterations than this
REFACTOR_AFTER = 10


@dataclass
class SolveInfo:
    """What one implicit solve did.

    Attributes
    ----------
    sweeps : int
        Solves of the deferred correction (FiPy engine; 1 on the scipy engine, where
        the tangential flux is implicit).
    residual : float
        Linear residual norm ``|A u - b|`` of the final system.
    change : float
        Max-norm change of the unknown from the starting guess (FiPy engine: in the
        last sweep).
    linear_iterations : int
        Krylov iterations of the (first) solve; 0 for a direct solve.
    wall_time_s : float
    """

    sweeps: int = 0
    residual: float = float("nan")
    change: float = float("nan")
    linear_iterations: int = 0
    wall_time_s: float = 0.0


@dataclass(frozen=True)
class FVSystem:
    """One implicit finite-volume problem, integrated over cells and 2 pi r-weighted.

    ``storage (u - u_old) / dt + sink u - sum_f flux_f(u) = source`` per cell, with the
    face flux (a -> b, outward on the boundary)
    ``flux_f = tpf_f (u_b - u_a) + w_f . avg(Grad u)`` on interior faces,
    ``tpf_f (boundary_f - u_a)`` on Dirichlet faces and 0 on closed faces.

    Attributes
    ----------
    tpf : ndarray (nfaces,)
        Implicit two-point transmissibility ``(n.K.n)/(e.n) |f| / d``.
    w : ndarray (dim, nfaces) or None
        Weights of the tangential / non-orthogonal flux (zero off interior faces); None
        when the flux has no such part.
    storage, sink, source : ndarray (ncells,)
        ``c V``, ``a V`` and ``s V`` (V the weighted exact cell volume).
    dt : float or None
        None: no transient term.
    u_old : ndarray (ncells,)
    boundary : ndarray (nfaces,)
        The Dirichlet value on Dirichlet faces, 0 elsewhere.
    """

    tpf: np.ndarray
    w: np.ndarray | None
    storage: np.ndarray
    sink: np.ndarray
    source: np.ndarray
    dt: float | None
    u_old: np.ndarray
    boundary: np.ndarray


class FVDiscretisation:
    """The one description of the finite-volume system both engines solve.

    Geometry from FiPy's public mesh properties (face areas, normals, centre
    distances, centres) except the cell volumes, which are the exact element volumes
    (:attr:`MeshView.cell_volumes`).  The face-cell incidence, the Gauss gradient and
    its face average are sparse matrices built once.

    Parameters
    ----------
    view : MeshView
    dirichlet_faces : str or list of str
        Boundary names held at a Dirichlet value; the rest of the boundary is closed.
    face_average : {"harmonic", "arithmetic"}
    nonorthogonal : bool
    """

    def __init__(self, view: MeshView, dirichlet_faces=(), face_average="harmonic", nonorthogonal=False):
        import scipy.sparse as sp

        if face_average not in ("harmonic", "arithmetic"):
            raise InputError(f"unknown face average {face_average!r}; use 'harmonic' or 'arithmetic'")
        self.view = view
        self.face_average = face_average
        fv = view.fv
        nc, nf, dim = view.ncells, view.nfaces, view.dim
        self.nc, self.nf, self.dim = nc, nf, dim
        self.mask = view.mask(dirichlet_faces)
        self.dirichlet = np.asarray(self.mask, dtype=bool)
        a, b = view.face_cells
        i = b >= 0
        self.a, self.b, self.interior = a, b, i
        self.normals = np.asarray(fv.faceNormals)            # a -> b, outward on the boundary
        self.fipy_area = np.asarray(fv.scaledFaceAreas, float)
        self.dist = np.asarray(fv.scaledCellDistances, float)
        self.area = self.fipy_area * view.face_weight
        self.volumes = view.cell_volumes
        self.measure = view.cell_measure                     # exact volume x 2 pi r
        # centre-to-centre direction: its angle to the normal is what the two-point flux
        # misses on skewed cells (over-relaxed split: implicit along e, the rest explicit)
        x = np.asarray(fv.cellCenters)
        d = np.where(i, x[:, np.maximum(b, 0)], np.asarray(fv.faceCenters)) - x[:, a]
        e = d / np.linalg.norm(d, axis=0)
        #: largest angle (deg) between a face normal and its cell-centre line
        self.max_nonorthogonality = float(np.degrees(np.arccos(np.clip(np.min(np.abs(
            np.einsum("if,if->f", e, self.normals))), 0.0, 1.0))))
        if not nonorthogonal:
            e = self.normals  # the plain two-point flux: e taken along n
        self.cos = np.einsum("if,if->f", e, self.normals)
        self.delta = e / self.cos
        self.skewed = bool(np.any(np.abs(self.cos[i] - 1.0) > 1e-12))

        fi, fd = np.nonzero(i)[0], np.nonzero(self.dirichlet)[0]
        # face difference: interior u_b - u_a, Dirichlet (value) - u_a, closed 0
        self.D = sp.csr_matrix((np.concatenate([np.ones(fi.size), -np.ones(fi.size), -np.ones(fd.size)]),
                                (np.concatenate([fi, fi, fd]), np.concatenate([b[fi], a[fi], a[fd]]))),
                               shape=(nf, nc))
        # a -> b face fluxes to cell integrals of the divergence (out of a, into b)
        self.S = sp.csr_matrix((np.concatenate([np.ones(nf), -np.ones(fi.size)]),
                                (np.concatenate([a, b[fi]]), np.concatenate([np.arange(nf), fi]))),
                               shape=(nc, nf))
        # Gauss gradient with FiPy's face value: (u_b - u_a) alpha + u_a on interior faces
        # (alpha FiPy's face-to-cell distance ratio), the cell value on closed faces and
        # the Dirichlet value on Dirichlet faces
        alpha = np.asarray(fv.scaledFaceToCellDistances, float)[0] / self.dist
        alpha = np.where(i, alpha, 0.0)
        keep = ~self.dirichlet
        bb = np.where(i, b, a)
        Fv = sp.csr_matrix((np.concatenate([(1.0 - alpha)[keep], alpha[fi]]),
                            (np.concatenate([np.nonzero(keep)[0], fi]), np.concatenate([a[keep], bb[fi]]))),
                           shape=(nf, nc))
        self._Fv_dirichlet = self.dirichlet.astype(float)     # times the boundary value
        proj = self.normals * self.fipy_area                   # (dim, nf), a -> b
        Vinv = sp.diags(1.0 / self.volumes)
        self.G = [(Vinv @ self.S @ sp.diags(proj[k]) @ Fv).tocsr() for k in range(dim)]
        self._G0 = [(Vinv @ self.S @ sp.diags(proj[k] * self._Fv_dirichlet)).tocsr() for k in range(dim)]
        avg = sp.csr_matrix((np.full(2 * fi.size, 0.5), (np.concatenate([fi, fi]),
                                                         np.concatenate([a[fi], b[fi]]))), shape=(nf, nc))
        self.P = [(avg @ G).tocsr() for G in self.G]
        self._P0 = [(avg @ G0).tocsr() for G0 in self._G0]
        # COO triples of diag(w_k) P_k and diag(tpf) D: assembling only weights them
        Pc = [P.tocoo() for P in self.P]
        self._q_f = np.concatenate([P.row for P in Pc])
        self._q_c = np.concatenate([P.col for P in Pc])
        self._q_v = np.concatenate([P.data for P in Pc])
        self._q_k = np.concatenate([np.full(P.nnz, k) for k, P in enumerate(Pc)])
        Dc = self.D.tocoo()
        self._t_f, self._t_c, self._t_v = Dc.row, Dc.col, Dc.data

    # -- the description ---------------------------------------------------------------------
    def boundary_values(self, value) -> np.ndarray:
        """The Dirichlet value on Dirichlet faces, 0 elsewhere (nfaces,)."""
        return np.where(self.dirichlet, float(value), 0.0)

    def face_tensor(self, K_cell) -> np.ndarray:
        """Face tensor (dim, dim, nfaces) interpolated from cells (unweighted)."""
        return self.view.faces_from_cells(np.asarray(K_cell, float), self.face_average)

    def coefficients(self, K_cell):
        """``(tpf, w)``: the face coefficients of :class:`FVSystem` for the cell tensor ``K``."""
        Kf = self.face_tensor(K_cell)
        n = self.normals
        Kn = np.einsum("ijf,jf->if", Kf, n)
        nKn = np.einsum("if,if->f", Kn, n)
        tpf = nKn * self.area / (self.dist * self.cos)
        w = None
        if self.skewed or _has_offdiagonal(Kf):
            w = (Kn - nKn[None, :] * self.delta) * (self.area * self.interior)[None, :]
        return tpf, w

    def system(self, K_cell, a_cell=0.0, s_cell=0.0, *, boundary=0.0, capacity=None, dt=None,
               u_old=None) -> FVSystem:
        """The :class:`FVSystem` of ``c (u - u_old)/dt + a u - Div(K Grad u) = s``.

        Parameters
        ----------
        K_cell : ndarray (dim, dim, ncells)
        a_cell, s_cell : float or ndarray (ncells,)
            Per unit mesh volume, unweighted.
        boundary : float
            The Dirichlet value.
        capacity : float or ndarray (ncells,), optional
            ``c``; with ``dt`` and ``u_old`` it makes the transient term.
        dt : float, optional
        u_old : ndarray (ncells,), optional
        """
        v = self.view
        tpf, w = self.coefficients(K_cell)
        m = self.measure
        if dt is None:
            storage, u_old = np.zeros(self.nc), np.zeros(self.nc)
        else:
            storage = v.cell_values(capacity, "capacity") * m
            u_old = v.cell_values(u_old, "u_old")
        return FVSystem(tpf=tpf, w=w, storage=storage, sink=v.cell_values(a_cell, "a") * m,
                        source=v.cell_values(s_cell, "s") * m, dt=None if dt is None else float(dt),
                        u_old=u_old, boundary=self.boundary_values(boundary))

    # -- operators of the description --------------------------------------------------------
    def grad(self, u, boundary) -> np.ndarray:
        """Gauss cell gradient (dim, ncells), FiPy's face values (constrained faces at ``boundary``)."""
        return np.array([G @ u + G0 @ boundary for G, G0 in zip(self.G, self._G0)])

    def tangential_flux(self, sysm: FVSystem, u) -> np.ndarray:
        """The explicit part of the face flux (nfaces,): ``w . avg(Grad u)``; zero without one."""
        if sysm.w is None:
            return np.zeros(self.nf)
        return sum(sysm.w[k] * (self.P[k] @ u + self._P0[k] @ sysm.boundary) for k in range(self.dim))

    def face_flux(self, sysm: FVSystem, u) -> np.ndarray:
        """Face flux (nfaces,) ``(K Grad u).n |f|``, a -> b (outward on the boundary); closed faces 0."""
        return sysm.tpf * (self.D @ u + sysm.boundary) + self.tangential_flux(sysm, u)

    def scatter(self, face_flux) -> np.ndarray:
        """Cell integrals of the divergence from a -> b face fluxes."""
        return self.S @ face_flux

    def matrix(self, sysm: FVSystem):
        """``(A, b)`` of the whole system, both flux parts implicit (CSC matrix)."""
        sp = _sparse()
        F = sp.csr_matrix((sysm.tpf[self._t_f] * self._t_v, (self._t_f, self._t_c)), shape=(self.nf, self.nc))
        f0 = sysm.tpf * sysm.boundary
        if sysm.w is not None:
            F = F + sp.csr_matrix((sysm.w[self._q_k, self._q_f] * self._q_v, (self._q_f, self._q_c)),
                                  shape=(self.nf, self.nc))
            f0 = f0 + sum(sysm.w[k] * (self._P0[k] @ sysm.boundary) for k in range(self.dim))
        diag = sysm.sink.copy()
        rhs = sysm.source + self.S @ f0
        if sysm.dt is not None:
            diag += sysm.storage / sysm.dt
            rhs += sysm.storage / sysm.dt * sysm.u_old
        return (sp.diags(diag) - self.S @ F).tocsc(), rhs


def _sparse():
    import scipy.sparse as sp

    return sp


class _KeptLU:
    """A sparse LU kept between the solves of one step and used to precondition GMRES."""

    def __init__(self):
        self.lu = None

    def forget(self):
        self.lu = None

    def factor(self, A):
        import scipy.sparse.linalg as sla

        self.lu = sla.splu(A.tocsc())
        return self.lu


class ScipyEngine:
    """Assemble :class:`FVSystem` as one sparse matrix (tangential part implicit) and solve it.

    ``solver`` ``"lu"``: a fresh SuperLU per solve.  ``"gmres-lu"``: GMRES preconditioned
    with an LU kept from an earlier matrix (consecutive systems of the
    fixed-stress and Picard loops differ little, so it is a near-exact preconditioner),
    refactorised when GMRES needs more than ``REFACTOR_AFTER`` iterations or fails.
    """

    name = "scipy"

    def __init__(self, disc: FVDiscretisation, solver="lu", tol=1e-12, max_sweeps=50, label="u"):
        self.disc, self.solver, self.tol, self.label = disc, solver_name(solver), float(tol), label
        self.kept = _KeptLU()

    def forget_factorizations(self):
        self.kept.forget()

    def solve(self, sysm: FVSystem, u0, where=None):
        import scipy.sparse.linalg as sla

        A, b = self.disc.matrix(sysm)
        its = 0
        if self.solver == "lu":
            u = sla.splu(A).solve(b)
        else:
            u = None
            if self.kept.lu is not None:
                count = [0]

                def cb(_):
                    count[0] += 1

                M = sla.LinearOperator(A.shape, matvec=self.kept.lu.solve)
                x, code = sla.gmres(A, b, x0=u0, rtol=self.tol, atol=0.0, M=M, restart=30,
                                    maxiter=REFACTOR_AFTER, callback=cb, callback_type="pr_norm")
                its = count[0]
                if code == 0 and its <= REFACTOR_AFTER and np.all(np.isfinite(x)):
                    u = x
            if u is None:
                u = self.kept.factor(A).solve(b)
        if not np.all(np.isfinite(u)):
            raise NumericalFailure(f"{self.label}: linear solve gave non-finite values", where=dict(where or {}))
        return u, SolveInfo(sweeps=1, residual=float(np.linalg.norm(A @ u - b)),
                            change=float(np.max(np.abs(u - u0))), linear_iterations=its)


class FipyEngine:
    """Pose :class:`FVSystem` as FiPy's own terms and solve it with FiPy.

    ``TransientTerm(c') + ImplicitSourceTerm(a') - DiffusionTerm(Gamma) == s'`` on one
    ``CellVariable`` constrained to the Dirichlet values, with

    - ``Gamma = tpf d / |f|`` (FiPy's ``DiffusionTerm`` multiplies a scalar face
      coefficient by its own ``|f| / d``), so its implicit flux is the description's
      two-point flux, r-weighting included;
    - ``c' = storage / V_fipy``, ``a' = sink / V_fipy``, ``s' = (source + tangential) / V_fipy``:
      FiPy multiplies cell terms by its own cell volume, which is wrong on non-planar hex
      faces, so the exact volume is carried in the coefficient;
    - the tangential flux an explicit source, swept to a fixed point: each further sweep
      re-solves FiPy's assembled matrix (``eq.matrix``, cached) with the right-hand side
      changed by the new tangential source, with one LU of that matrix.

    ``solver`` ``"lu"`` is FiPy's ``LinearLUSolver``; ``"gmres-lu"`` FiPy's
    ``LinearGMRESSolver`` preconditioned by an LU kept between solves (until
    :meth:`forget_factorizations`).
    """

    name = "fipy"

    def __init__(self, disc: FVDiscretisation, solver="lu", tol=1e-12, max_sweeps=50, label="u"):
        fp = fipy()
        self.disc, self.tol, self.max_sweeps, self.label = disc, float(tol), int(max_sweeps), label
        self.kept = _KeptLU()
        self.solver_name = solver_name(solver)
        precon = kept_lu_preconditioner(self.kept) if self.solver_name == "gmres-lu" else None
        self.solver = make_solver(self.solver_name, tol=tol, precon=precon)
        fv = disc.view.fv
        self.var = fp.CellVariable(mesh=fv, value=0.0, hasOld=True, name=label)
        self._bc = fp.FaceVariable(mesh=fv, value=0.0)
        if disc.dirichlet.any():
            self.var.constrain(self._bc, where=disc.mask)
        self._gamma = fp.FaceVariable(mesh=fv, value=0.0)
        self._c = fp.CellVariable(mesh=fv, value=0.0)
        self._a = fp.CellVariable(mesh=fv, value=0.0)
        self._s = fp.CellVariable(mesh=fv, value=0.0)
        v = self.var
        self.eq = (fp.TransientTerm(coeff=self._c, var=v) + fp.ImplicitSourceTerm(coeff=self._a, var=v)
                   - fp.DiffusionTerm(coeff=self._gamma, var=v) == self._s)
        # keep FiPy's assembled system: the deferred-correction sweeps re-solve it
        self.eq.cacheMatrix()
        self.eq.cacheRHSvector()
        vf = np.asarray(fv.cellVolumes, float)
        if np.any(np.abs(vf) < 1e-12 * np.abs(disc.volumes)):
            raise InputError("the fipy transport engine cannot carry the exact volumes of this mesh (FiPy's "
                             "own volume of a cell is zero); use solver.transport_engine = \"scipy\"")
        self._vf = vf

    def forget_factorizations(self):
        self.kept.forget()

    def solve(self, sysm: FVSystem, u0, where=None):
        d = self.disc
        self._bc.value = sysm.boundary
        # FiPy's transient term reads the variable's old value: set it, then the guess
        self.var.value = sysm.u_old
        self.var.updateOld()
        self.var.value = u0
        # a scalar face coefficient only: FiPy's rank-2 DiffusionTerm would add an explicit
        # tangential flux on boundary faces too, a leak through closed faces (FiPy fault 1)
        self._gamma.value = sysm.tpf * d.dist / d.fipy_area
        # FiPy multiplies cell terms by its own volumes, wrong on non-planar hexes (FiPy
        # fault 2): divide by them here, the description carries the exact ones
        self._c.value = sysm.storage / self._vf
        self._a.value = sysm.sink / self._vf
        t_int = d.scatter(d.tangential_flux(sysm, np.asarray(u0, float)))
        self._s.value = (sysm.source + t_int) / self._vf
        # no transient term: its coefficient is 0 and FiPy still wants some dt
        dt = 1.0 if sysm.dt is None else sysm.dt
        self.eq.sweep(var=self.var, dt=dt, solver=self.solver)
        conv = getattr(self.solver, "convergence", None)
        its = int(getattr(conv, "iterations", 0) or 0) if self.solver_name != "lu" else 0
        if its > REFACTOR_AFTER:
            self.kept.forget()   # the next solve of the step factorises afresh
        u = np.array(self.var.value)
        info = SolveInfo(sweeps=1, linear_iterations=its, change=float(np.max(np.abs(u - u0))))
        A = self.eq.matrix.matrix
        b_fixed = np.asarray(self.eq.RHSvector) - t_int
        if sysm.w is not None:
            u = self._sweep(A, b_fixed, sysm, u, info, where)
        if not np.all(np.isfinite(u)):
            raise NumericalFailure(f"{self.label}: linear solve gave non-finite values",
                                   where=dict(where or {}, sweep=info.sweeps))
        info.residual = float(np.linalg.norm(A @ u - b_fixed - d.scatter(d.tangential_flux(sysm, u))))
        return u, info

    def _sweep(self, A, b_fixed, sysm, u, info, where):
        """Fixed point of ``A u = b + T(u)`` on FiPy's matrix, factorised once."""
        import scipy.sparse.linalg as sla

        d = self.disc
        lu = sla.splu(A.tocsc())
        for k in range(2, self.max_sweeps + 1):
            u_new = lu.solve(b_fixed + d.scatter(d.tangential_flux(sysm, u)))
            info.change = float(np.max(np.abs(u_new - u)))
            info.sweeps = k
            u = u_new
            if not np.all(np.isfinite(u)):
                raise NumericalFailure(f"{self.label}: tangential sweep gave non-finite values",
                                       where=dict(where or {}, sweep=k))
            if info.change <= self.tol * max(1.0, float(np.max(np.abs(u)))):
                break
        else:
            _log.warning("%s: tangential sweeps stopped after %d, max change %.3e",
                         self.label, info.sweeps, info.change)
        return u


class FVOperator:
    """Implicit cell-centred diffusion on the FiPy view of a scikit-fem mesh.

    Parameters
    ----------
    view : MeshView
    dirichlet_faces : str or list of str
        Boundary names (``skmesh.boundaries``) held at a Dirichlet value; the rest of
        the boundary is closed (zero flux).
    dirichlet_value : float
        The default Dirichlet value (each call may pass another ``boundary``).
    engine : {"scipy", "fipy"}
        Who solves the system (module docstring).
    solver : str
        ``"lu"`` or ``"gmres-lu"`` (see :func:`~splitgel.transport._fipy.solver_name`).
    tol : float
        Linear tolerance, and the sweep tolerance on ``max |du| / max(1, max |u|)``.
    max_sweeps : int
        FiPy engine: deferred-correction sweeps at most.
    face_average : {"harmonic", "arithmetic"}
        Cell -> face interpolation of the coefficient tensor.
    name : str
        For messages.
    nonorthogonal : bool
        Over-relaxed non-orthogonal correction (module docstring): consistent on skewed
        cells, not monotone.
    """

    def __init__(self, view: MeshView, dirichlet_faces=(), dirichlet_value=0.0, *, engine="scipy",
                 solver="lu", tol=1e-12, max_sweeps=50, face_average="harmonic", name="u",
                 nonorthogonal=False):
        if engine not in ENGINES:
            raise InputError(f"unknown transport engine {engine!r}; choose one of {', '.join(ENGINES)}")
        self.view = view
        self.name = name
        self.dirichlet_value = float(dirichlet_value)
        self.disc = FVDiscretisation(view, dirichlet_faces, face_average, nonorthogonal)
        cls = ScipyEngine if engine == "scipy" else FipyEngine
        self.engine = cls(self.disc, solver, tol, max_sweeps, name)
        self.max_nonorthogonality = self.disc.max_nonorthogonality

    def forget_factorizations(self):
        """Drop the kept LU (the next Krylov solve factorises afresh)."""
        self.engine.forget_factorizations()

    def _bval(self, boundary):
        return self.dirichlet_value if boundary is None else float(boundary)

    def system(self, K_cell, a_cell=0.0, s_cell=0.0, *, boundary=None, capacity=None, dt=None,
               u_old=None) -> FVSystem:
        """The :class:`FVSystem` (see :meth:`FVDiscretisation.system`); ``boundary`` None = the default."""
        return self.disc.system(K_cell, a_cell, s_cell, boundary=self._bval(boundary), capacity=capacity,
                                dt=dt, u_old=u_old)

    def solve(self, K_cell, a_cell=0.0, s_cell=0.0, *, boundary=None, capacity=None, dt=None, u_old=None,
              u0=None, where=None):
        """Solve ``c (u - u_old)/dt + a u - Div(K Grad u) = s`` for ``u``.

        Parameters
        ----------
        K_cell : ndarray (dim, dim, ncells)
        a_cell, s_cell : float or ndarray (ncells,)
            Per unit mesh volume, unweighted.
        boundary : float, optional
            The Dirichlet value (default: the operator's).
        capacity, dt, u_old : optional
            The transient term ``c (u - u_old)/dt`` (all three, or none).
        u0 : ndarray (ncells,), optional
            Starting guess (Krylov, deferred correction); default ``u_old`` or 0.
        where : dict, optional
            Context for the message of a failed solve.

        Returns
        -------
        u : ndarray (ncells,)
        info : SolveInfo
        """
        t0 = time.perf_counter()
        sysm = self.system(K_cell, a_cell, s_cell, boundary=boundary, capacity=capacity, dt=dt, u_old=u_old)
        if u0 is None:
            u0 = sysm.u_old
        u, info = self.engine.solve(sysm, self.view.cell_values(u0, "u0").astype(float), where)
        info.wall_time_s = time.perf_counter() - t0
        return u, info

    # -- fluxes ------------------------------------------------------------------------------
    def grad(self, u, boundary=None) -> np.ndarray:
        """Gauss cell gradient (dim, ncells) of ``u`` (Dirichlet faces at ``boundary``)."""
        return self.disc.grad(self.view.cell_values(u, self.name), self.disc.boundary_values(self._bval(boundary)))

    def face_flux(self, K_cell, u, boundary=None) -> np.ndarray:
        """Flux ``(K Grad u).n |f|`` through every face (a -> b; outward on the boundary).

        The discrete operator's own flux (two-point normal part + tangential part),
        2 pi r-weighted in r-z.  Closed faces carry exactly zero.

        Parameters
        ----------
        K_cell : ndarray (dim, dim, ncells)
        u : ndarray (ncells,)
        boundary : float, optional

        Returns
        -------
        ndarray (nfaces,)
        """
        sysm = self.system(K_cell, boundary=boundary)
        return self.disc.face_flux(sysm, self.view.cell_values(u, self.name))

    def diffusion_matrix(self, K_cell):
        """``-d/du`` of :meth:`divergence_integral` (CSC): the system's matrix without storage or sink."""
        A, _ = self.disc.matrix(self.system(K_cell))
        return A

    def divergence_integral(self, K_cell, u, boundary=None) -> np.ndarray:
        """Cell integrals of ``Div(K Grad u)`` (weighted); their sum is the boundary inflow."""
        return self.disc.scatter(self.face_flux(K_cell, u, boundary))

    def inflow(self, K_cell, u, boundary=None) -> float:
        """Net inflow through the Dirichlet faces: ``sum (K Grad u).n |f|`` over them.

        The transported quantity's flux is ``-K Grad u``, so its inflow is the sum of
        :meth:`face_flux` (outward-oriented) over the Dirichlet faces.
        """
        q = self.face_flux(K_cell, u, boundary)
        return float(q[self.disc.dirichlet].sum())


def _has_offdiagonal(K):
    d = K.shape[0]
    off = ~np.eye(d, dtype=bool)
    return bool(np.any(K[off] != 0))
