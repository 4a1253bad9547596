"""Total-Lagrangian finite-element mechanics of a gel at given mu and T.

The unknown is the displacement ``u`` from the mesh (initial, pre-swollen) state;
``F = F' F0`` with ``F' = I + grad u`` and ``F0 = diag(l1, l2, l3)``.  The energy
per mesh volume is ``(T / T_ref) w(F, mu, T) / J0``, so the residual is

    r(v) = int (T / T_ref) (S F0^T / J0) : grad v dX

and the tangent contracts ``A = dS/dF`` with ``F0`` on both material legs.  The
factor ``T / T_ref`` makes the energy density ``(kT/nu) w`` consistent when the
temperature varies in space (stresses of the law are in units of the local
kT/nu); it changes nothing when T is uniform.
"""

from __future__ import annotations

import logging

import numpy as np
import scipy.sparse as sp
import skfem

from ..errors import InputError
from ..material import law
from ..material.params import Gel
from .assembly import Scatter
from .bcs import dirichlet
from .kinematics import KINDS, StructuredTangent, deformation_gradient, operator, pairs
from .newton import FactorCache, NewtonResult, newton
from .solvers import STAT_KEYS, SymmetricLU, choose, get_solver, kept_factorizer

log = logging.getLogger(__name__)

_ELEMENTS = {
    ("MeshHex1", 1): skfem.ElementHex1, ("MeshHex1", 2): skfem.ElementHex2,
    ("MeshQuad1", 1): skfem.ElementQuad1, ("MeshQuad1", 2): skfem.ElementQuad2,
    ("MeshTet1", 1): skfem.ElementTetP1, ("MeshTet1", 2): skfem.ElementTetP2,
    ("MeshTri1", 1): skfem.ElementTriP1, ("MeshTri1", 2): skfem.ElementTriP2,
}
# Gauss rules: Q1 -> 2 points per direction, Q2 -> 3 (the default 2 x degree
# is much slower for Q2 and buys nothing visible here, see STACK.md).
_INTORDER = {("quad", 1): 2, ("quad", 2): 4, ("simplex", 1): 2, ("simplex", 2): 4}


#: the contraction at which modified Newton refreshes a kept PARDISO factorisation of the
#: drained tangent (SuperLU's: 0.1, :class:`~splitgel.mechanics.newton.FactorCache`); the coupled
#: step's value, whose reasoning (a factorisation costs about 30 back-substitutions) holds here too
DRAINED_KEPT_RATE_PARDISO = 0.3
#: linear solves of the energy descent that retries a failed Newton (contact.relax, snap)
RELAX_SOLVES = 300


class GelMechanics:
    """Static equilibrium of a gel mesh at prescribed (mu, T) fields.

    Parameters
    ----------
    mesh : skfem.Mesh
        MeshHex / MeshTet (kind ``"3d"``) or MeshQuad / MeshTri (2-D kinds), in
        the initial state, with named ``boundaries``.
    gel : Gel
    F0 : float or sequence of 3 floats or ndarray (3, nel)
        Diagonal of the initial stretch (from the dry state); a float is
        isotropic; per-element arrays are accepted.
    kind : {"3d", "plane_strain", "axisymmetric"}
        Axisymmetric meshes use x = r, y = z; the hoop stretch is
        ``(R + u_r) / R * l_t`` with ``l_t = F0[2]``, and integrals carry the
        weight R (2 pi left out).  Plane strain holds ``F_33 = F0[2]``.
    order : {1, 2}
        Lagrange element degree on the (linear) mesh geometry.
    bcs : dict, optional
        Boundary name -> condition (see :mod:`splitgel.mechanics.bcs`).  For
        ``"axisymmetric"`` a boundary named ``axis`` gets ``u_r = 0`` unless listed.
    T_ref : float, optional
        Temperature of the energy scale kT_ref/nu; default: the T of the first solve.
    solver : str or callable
        ``"superlu"`` (default), ``"superlu-colamd"``, ``"pardiso"`` (needs
        pypardiso), ``"gmres-amg"``, ``"cg-amg"`` (need pyamg), ``"auto"``
        (chosen by the number of unknowns, see
        :func:`splitgel.mechanics.solvers.choose`; the choice is in
        :attr:`linear_choice`) or ``callable(A, b) -> x``.
    intorder : int, optional
        Quadrature degree; default 2 for order 1 and 4 for order 2.
    rtol : float
        Newton residual tolerance relative to the force of a unit stress
        (1 kT_ref/nu) on the mesh.
    du_tol : float
        Tolerance on the last increment, relative to the mesh size.
    maxiter : int
    contact : dict, optional
        Frictionless self-contact of a 2-D free surface (crease folds):
        ``{"faces": [...], "penalty": eps, "depth": d, "relax": True}``, see
        :class:`splitgel.mechanics.contact.SelfContact`; its energy, force and stiffness
        join the residual and tangent.  With ``relax`` a solve whose Newton fails is
        retried by a damped Newton descent of the energy (:mod:`splitgel.mechanics.relax`),
        which follows a snap (a crease closing) to the next stable state.  None: no contact.
    snap : bool
        Without contact too: a full-tolerance solve whose Newton fails is retried by that
        descent, which follows a snap through a fold of the drained equilibrium (a buckled
        plate jumping to its next shape) instead of failing.

    Attributes
    ----------
    linear_choice : dict
        ``{"requested", "solver", "reason", "dofs"}``: the linear solver used
        and why (for ``"auto"``: the size rule; a run records it).
    counters : dict
        Work done by all solves so far: ``linear_solves``, ``factorizations``
        (direct ones, fallbacks included), ``krylov_iterations``,
        ``amg_setups``, ``direct_fallbacks``; :meth:`solve` also puts the
        counts of that solve on its :class:`NewtonResult`.
    """

    #: the coupling's MechanicsPort flag: this mechanics moves
    frozen = False

    def __init__(self, mesh, gel: Gel, F0=1.0, kind="3d", order=1, bcs=None, T_ref=None,
                 solver="superlu", intorder=None, rtol=1e-10, du_tol=1e-8, maxiter=30,
                 reuse_factorization=False, contact=None, snap=False):
        if kind not in KINDS:
            raise InputError(f"unknown mechanics kind {kind!r}; use one of {', '.join(KINDS)}")
        dim = mesh.dim()
        if (kind == "3d") != (dim == 3):
            raise InputError(f"kind {kind!r} needs a {'3' if kind == '3d' else '2'}-D mesh, got {dim}-D")
        key = (type(mesh).__name__, int(order))
        if key not in _ELEMENTS:
            raise InputError(f"no element of order {order} for {key[0]}")
        self.mesh, self.gel, self.kind, self.order, self.dim = mesh, gel, kind, int(order), dim
        shape = "quad" if key[0] in ("MeshHex1", "MeshQuad1") else "simplex"
        self.intorder = int(intorder) if intorder is not None else _INTORDER[(shape, self.order)]
        self.element = _ELEMENTS[key]()
        self.sbasis = skfem.CellBasis(mesh, self.element, intorder=self.intorder)
        self.nel, self.nqp = self.sbasis.dx.shape
        self.ndofs = dim * self.sbasis.N
        self.T_ref = None if T_ref is None else float(T_ref)
        self.rtol, self.maxiter = float(rtol), int(maxiter)

        self.f0 = self._initial_stretch(F0)
        self.J0 = np.prod(self.f0, axis=0)  # (nel, 1)
        self._f0q = self.f0  # (3, nel, 1), broadcasts over quadrature points

        self.pairs = pairs(kind, dim)
        self.op, self.dx = operator(self.sbasis, kind)
        # 3-D tangents from the law's structure (2-D kinds: the generic B^T D B)
        self._structured = StructuredTangent(self.sbasis, self.f0) if kind == "3d" else None
        sd = self.sbasis.element_dofs.T  # (nel, nb)
        self.gdofs = (dim * sd[:, :, None] + np.arange(dim)).reshape(self.nel, -1)

        bcs = dict(bcs or {})
        if kind == "axisymmetric" and "axis" in (mesh.boundaries or {}) and "axis" not in bcs:
            bcs["axis"] = "symmetry"
            log.info("axisymmetric: u_r = 0 on 'axis'")
        self.bcs = bcs
        self.dirichlet_dofs, self.dirichlet_values = dirichlet(mesh, self.sbasis, bcs, self.f0[:, :, 0], kind)
        self._lift = self._homogeneous_lift(bcs)
        self.free = np.ones(self.ndofs, bool)
        self.free[self.dirichlet_dofs] = False
        # the pattern from the node map (9x fewer keys to sort in 3-D than from gdofs)
        self.scatter = Scatter.from_nodes(sd, self.sbasis.N, dim, self.dirichlet_dofs)
        requested = solver if isinstance(solver, str) else getattr(solver, "__name__", "callable")
        if solver == "auto":
            solver, reason = choose(self.ndofs, dim, self.order)
        else:
            reason = "requested"
        self.solver_name = solver if isinstance(solver, str) else requested
        self.linear_choice = {"requested": requested, "solver": self.solver_name, "reason": reason,
                              "dofs": int(self.ndofs)}
        log.info("mechanics linear solver: %s (%s)", self.solver_name, reason)
        #: the linear solves are direct factorisations (the coupled Newton factorises too; above
        #: the size where "auto" picks AMG the coupled matrix's fill would be what AMG avoids)
        self.factorizes = self.solver_name in ("superlu", "superlu-colamd", "pardiso")
        # AMG's near-null space: rigid-body modes of the configuration of the tangent
        # being solved (set by solve()), evaluated when a hierarchy is built
        self._config = None
        self.solve_linear = get_solver(solver, near_nullspace=lambda: self._rigid_modes(self._config),
                                       blocksize=dim)
        self.counters = dict.fromkeys(STAT_KEYS, 0)
        # modified Newton (kept SuperLU factorisation between iterations and solves): the
        # fixed-stress loop changes mu a little per call, so one factorisation often serves
        # many solves; the stopping test is full Newton's
        self._factors = None
        self.reuse_factorization(reuse_factorization)
        #: the kept factorisation of the coupled (u, mu) system (mechanics.coupled)
        self._coupled_cache = None
        #: where the kept coupled factorisation was taken (x, T, dt; see mechanics.coupled)
        self._coupled_origin = None
        #: the coupled blocks' sparsity maps (mechanics.coupled._index_maps)
        self._coupled_index = None
        #: the coupled blocks' structural patterns (B per field transfer, the flux block;
        #: mechanics.coupled._on_pattern): a fixed pattern keeps PARDISO's analysis for the run
        self._coupled_pattern = {}
        #: the last displacement's (u, F, F') (see :meth:`kinematics`)
        self._kinematics = None
        #: the viscous regularisation in force: (u_ref, c d) (see :meth:`viscous`), or None
        self._viscous = None
        self._viscous_weights = None

        # Unit-stress force scale: what 1 kT/nu of stress puts on the dofs.
        self.force_scale = float(np.linalg.norm(
            self.scatter.vector(self.op.abs_divergence(self.dx))[self.free]))
        size = float(np.ptp(mesh.p, axis=1).max())
        self.du_tol = float(du_tol) * size
        self._vbasis = None
        self.contact = None
        self.snap = bool(snap)
        if contact:
            from .contact import SelfContact

            self.contact = SelfContact(self.sbasis, contact["faces"], contact["penalty"], contact.get("depth"),
                                       relax=contact.get("relax", True))
        self._centroids = mesh.p[:, mesh.t].mean(axis=1)
        log.info("mechanics %s order %d on %d elements: %d dofs, %d constrained, intorder %d",
                 kind, self.order, self.nel, self.ndofs, len(self.dirichlet_dofs), self.intorder)

    # -- set-up helpers -------------------------------------------------------------
    def _initial_stretch(self, F0):
        a = np.asarray(F0, dtype=float)
        if a.ndim == 0:
            a = np.full(3, float(a))
        if a.shape == (3,):
            a = np.repeat(a[:, None], self.nel, axis=1)
        if a.shape != (3, self.nel):
            raise InputError(f"F0 must be a number, 3 stretches or a (3, {self.nel}) array; got shape {a.shape}")
        if not np.all(np.isfinite(a)) or np.any(a <= 0) or np.any(np.prod(a, axis=0) <= 1.0):
            raise InputError("F0 stretches must be positive with det F0 > 1 (the dry state is J = 1)")
        return a[:, :, None]

    def _homogeneous_lift(self, bcs):
        u = np.zeros((self.sbasis.N, self.dim))
        for spec in bcs.values():
            if not isinstance(spec, str) and spec[0] == "stretch":
                k, lam = int(spec[1]), float(spec[2])
                u[:, k] = (lam / np.mean(self.f0[k]) - 1.0) * self.sbasis.doflocs[k]
        return u.ravel()

    def _rigid_modes(self, u=None):
        """Rigid-body modes (ndofs, nmodes) of the configuration ``X + u`` at every dof location.

        Axisymmetric meshes: the two translations only (a rotation in the r-z
        plane is not a motion of the body of revolution; a radial translation
        is kept as a smooth low-energy candidate for AMG).
        """
        x = self.sbasis.doflocs
        if u is not None:
            x = x + np.asarray(u).reshape(-1, self.dim).T
        n = x.shape[1]
        modes = []
        for c in range(self.dim):
            m = np.zeros((n, self.dim))
            m[:, c] = 1.0
            modes.append(m.ravel())
        rot = [] if self.kind == "axisymmetric" else [(0, 1)] if self.dim == 2 else [(0, 1), (1, 2), (0, 2)]
        for i, j in rot:
            m = np.zeros((n, self.dim))
            m[:, i], m[:, j] = -x[j], x[i]
            modes.append(m.ravel())
        return np.array(modes).T

    def _fields(self, mu, T):
        """mu, T and T/T_ref broadcastable to (nel, nqp) (scalars, per element or per quadrature point)."""
        out = []
        for name, v in (("mu", mu), ("T", T)):
            v = np.asarray(v, dtype=float)
            if v.ndim == 1:
                if v.shape[0] != self.nel:
                    raise InputError(f"{name} array must have shape ({self.nel},), got {v.shape}")
                v = v[:, None]
            elif v.ndim == 2:
                # values at the quadrature points (a field reconstructed from cell values)
                if v.shape != (self.nel, self.nqp):
                    raise InputError(f"{name} array must have shape ({self.nel},) or ({self.nel}, {self.nqp}), "
                                     f"got {v.shape}")
            elif v.ndim != 0:
                raise InputError(f"{name} must be a scalar, a per-element or a per-quadrature-point array")
            out.append(v)
        mu, T = out
        if self.T_ref is None:
            self.T_ref = float(np.mean(T))
        return mu, T, T / self.T_ref

    @property
    def basis(self):
        """Vector ``skfem.CellBasis`` with the same dof numbering (for output/interop)."""
        if self._vbasis is None:
            self._vbasis = skfem.CellBasis(self.mesh, skfem.ElementVector(self.element), intorder=self.intorder)
        return self._vbasis

    # -- kinematics -----------------------------------------------------------------
    def kinematics(self, u):
        """``(F, F')`` at quadrature points, each (3, 3, nel, nqp), read-only.

        The last displacement's are kept: the coupled Newton asks for the residual, the
        transport's cell fields and the tangent at one iterate, and the gradient is the
        dearest part of each (2.6 ms of a 35 ms coupled residual on the 8^3 Q2 cube).
        """
        u = np.asarray(u)
        kept = self._kinematics
        if kept is not None and kept[0].shape == u.shape and np.array_equal(kept[0], u):
            return kept[1], kept[2]
        ue = u[self.gdofs]  # (nel, nvec)
        Gu = self.op.grad(ue)
        F, Fp = deformation_gradient(Gu, self.pairs, self._f0q)
        F.flags.writeable = False
        Fp.flags.writeable = False
        self._kinematics = (u.copy(), F, Fp)
        return F, Fp

    def _admissible(self, F):
        J = law.det(F)
        bad = ~(J > 1.0)  # catches NaN too
        if not bad.any():
            return None
        e, q = np.unravel_index(np.argmax(bad), bad.shape)
        why = "J is NaN" if np.isnan(J[e, q]) else f"J = {J[e, q]:.6g} <= 1 (drier than dry)"
        return {"element": int(e), "x": self._centroids[:, e].tolist(), "J": float(J[e, q]), "why": why}

    # -- residual, tangent, energy -------------------------------------------------
    def _stress_pairs(self, F, mu, T, scale):
        S = law.nominal_stress(F, mu, T, self.gel)
        w = scale * self.dx / self.J0  # (nel, nqp)
        P = np.stack([S[i, K] * self._f0q[K] for (i, K) in self.pairs], axis=-1)
        return P * w[:, :, None]  # (nel, nqp, npairs)

    def residual(self, u, mu, T):
        """Global residual (zero at constrained dofs) and the inadmissibility report.

        Returns
        -------
        r : ndarray (ndofs,)
        bad : None or dict
        """
        mu, T, scale = self._fields(mu, T)
        F, _ = self.kinematics(u)
        bad = self._admissible(F)
        if bad is not None:
            return np.full(self.ndofs, np.nan), bad
        with np.errstate(invalid="ignore", divide="ignore"):
            P = self._stress_pairs(F, mu, T, scale)
        re = self.op.divergence(P)
        r = self.scatter.vector(re)
        if self.contact is not None:
            r += self.contact.residual(u)
        if self._viscous is not None:
            u_ref, cd = self._viscous
            r += cd * (u - u_ref)
        r[~self.free] = 0.0
        return r, None

    def tangent(self, u, mu, T):
        """Tangent matrix (CSR) with identity rows/columns at constrained dofs."""
        mu, T, scale = self._fields(mu, T)
        F, _ = self.kinematics(u)
        K = self.scatter.matrix(self._element_tangents(F, mu, T, scale))
        if self.contact is not None:
            # constrained rows and columns stay the identity's
            keep = sp.diags(self.free.astype(float))
            K = (K + keep @ self.contact.tangent(u) @ keep).tocsr()
        if self._viscous is not None:
            # every diagonal entry is in the pattern: setdiag keeps it (the coupled blocks' kept structures)
            K.setdiag(K.diagonal() + self._viscous[1])
        return K

    def _element_tangents(self, F, mu, T, scale):
        if self._structured is None:
            return self._element_tangents_generic(F, mu, T, scale)
        # the law's tangent is c0 I + ca (H x H)^T + cb H x H (law.tangent): its three
        # coefficients suffice, see kinematics.StructuredTangent
        _, J, H = law.kinematics(F)
        g1 = law.m1(J, T, self.gel) - mu
        w = scale * self.dx / self.J0
        c0 = np.broadcast_to(self.gel.Nv * w, J.shape)
        ca = (self.gel.Nv - J * g1) * w
        cb = J * (g1 + J * law.m2(J, T, self.gel)) * w
        return self._structured.element_matrices(H, c0, ca, cb)

    def _element_tangents_generic(self, F, mu, T, scale):
        """Element tangents from the full ``dS/dF`` (the 2-D kinds; the reference for 3-D)."""
        A = law.tangent(F, mu, T, self.gel)  # (3,3,3,3,nel,nqp)
        idx = [3 * i + K for (i, K) in self.pairs]
        A = A.reshape(9, 9, self.nel, self.nqp)[np.ix_(idx, idx)]
        fK = np.array([self._f0q[K] for (_, K) in self.pairs])  # (np, nel, 1)
        w = scale * self.dx / self.J0
        D = A * (fK[:, None] * fK[None, :]) * w  # (np, np, nel, nqp)
        return self.op.stiffness(np.ascontiguousarray(D.transpose(2, 3, 0, 1)))

    def energy(self, u, mu, T):
        """Total energy ``int (T/T_ref) w / J0 dX`` (inf if inadmissible)."""
        mu, T, scale = self._fields(mu, T)
        F, _ = self.kinematics(u)
        if self._admissible(F) is not None:
            return np.inf
        E = float(np.sum(law.energy(F, mu, T, self.gel) * scale * self.dx / self.J0))
        if self._viscous is not None:
            u_ref, cd = self._viscous
            E += 0.5 * float(np.sum(cd * (u - u_ref) ** 2))
        return E + (self.contact.energy(u) if self.contact is not None else 0.0)

    # -- viscous regularisation ---------------------------------------------------
    def viscous_weights(self) -> np.ndarray:
        """Per-dof weights ``d`` of the viscous regularisation (zero at constrained dofs).

        The diagonal of the network's stiffness at the mesh state, ``Nv int |grad phi|^2 / J0``
        with the F0 legs (the ``c0 I`` part of the law's tangent): a term ``(eta / dt) d (u - u_n)``
        then relaxes a mode about as stiff as its own nodes' in a time ``eta``, whatever the mesh
        size, and depends on the mesh alone (a resumed run rebuilds it bit for bit).
        """
        if self._viscous_weights is None:
            c0 = self.gel.Nv * self.dx / self.J0  # (nel, nqp)
            npairs = len(self.pairs)
            D = np.zeros((self.nel, self.nqp, npairs, npairs))
            for p, (_, K) in enumerate(self.pairs):
                D[:, :, p, p] = c0 * self._f0q[K] ** 2
            d = self.scatter.matrix(self.op.stiffness(D)).diagonal()
            self._viscous_weights = np.where(self.free, d, 0.0)
        return self._viscous_weights

    def viscous(self, u_ref=None, rate=0.0):
        """Switch the viscous regularisation on (``rate = eta / dt`` > 0) or off (``u_ref`` None).

        On, the residual gains ``rate d (u - u_ref)`` (:meth:`viscous_weights`), the tangent
        ``rate d`` on its diagonal and the energy ``rate/2 d (u - u_ref)^2``: an implicit step of
        a Kelvin-Voigt dashpot in parallel with the gel.  It keeps the step's tangent regular
        where the quasi-static one is singular (a snap through a fold, a bifurcation), at the
        cost of a lag of order ``eta`` behind the quasi-static path.
        """
        if u_ref is None or rate <= 0.0:
            self._viscous = None
            return
        self._viscous = (np.asarray(u_ref, float), float(rate) * self.viscous_weights())

    # -- solve ----------------------------------------------------------------------
    def forget_factorizations(self, keep_coupled=False):
        """Drop the kept tangent factorisation or AMG hierarchy (the next solve starts afresh).

        The transient driver calls this before every step that starts at a checkpoint
        step, so that the steps after it depend on the checkpointed state alone (a
        resumed run repeats the original bit for bit), and after a failed step.
        ``keep_coupled``: keep the coupled step's factorisation (a checkpoint stores where
        it was taken, :meth:`kept_factorization`, and a resumed run rebuilds it).
        """
        if self._factors is not None:
            self._factors.clear()
        if self._coupled_cache is not None and not keep_coupled:
            self._coupled_cache.clear()
        forget = getattr(self.solve_linear, "forget", None)
        if forget is not None:
            forget()

    def reuse_factorization(self, on=True) -> bool:
        """Switch modified Newton on (a kept SuperLU or PARDISO factorisation; the direct
        solvers ``"superlu"`` and ``"pardiso"`` only).

        Returns whether it is on.  Full Newton (off) is the default for single solves;
        transient runs build the mechanics with it on, where consecutive solves differ little.  The
        factorisation is kept until a step contracts poorly or :meth:`forget_factorizations`.
        With PARDISO a factorisation costs about 30 back-substitutions (SuperLU's about 135),
        so it is refreshed sooner (:data:`DRAINED_KEPT_RATE_PARDISO`).
        """
        if on and self.solver_name in ("superlu", "pardiso"):
            if self._factors is None:
                if self.solver_name == "pardiso":
                    factorize = kept_factorizer("pardiso")
                    rate = DRAINED_KEPT_RATE_PARDISO if factorize.backend == "pardiso" else 0.1
                    self._factors = FactorCache(factorize, rate=rate)
                else:
                    self._factors = FactorCache(SymmetricLU)
        else:
            self._factors = None
        return self._factors is not None

    def initial_guess(self, u0=None):
        """``u0`` with the Dirichlet values imposed.

        Without ``u0``: the mesh state, stretched homogeneously along every axis
        that has a held stretch (so that a held stretch does not start by
        crushing the first layer of elements).
        """
        if u0 is None:
            u = self._lift.copy()
        else:
            u = np.array(u0, dtype=float, copy=True)
        if u.shape != (self.ndofs,):
            raise InputError(f"u0 must have shape ({self.ndofs},), got {u.shape}")
        u[self.dirichlet_dofs] = self.dirichlet_values
        return u

    def solve(self, mu=0.0, T=None, u0=None, maxiter=None, looseness=1.0, relax_solves=None) -> NewtonResult:
        """Newton solve of the equilibrium at (mu, T).

        Parameters
        ----------
        mu, T : float or ndarray (nel,)
            Chemical potential (kT) and temperature (K); T defaults to T_ref.
        u0 : ndarray, optional
            Starting guess (default: the mesh state).
        maxiter : int, optional
        looseness : float
            Stop at ``looseness`` times the tolerances (>= 1): an inexact solve, for an
            outer iteration that only needs the equilibrium to its own current accuracy.
        relax_solves : int, optional
            Linear solves the energy descent may take where it retries a failed Newton
            (default :data:`RELAX_SOLVES`).  Near a limit point the energy is flat along
            the snap's mode and the descent creeps; a static path that would otherwise
            stop there gives it more (:func:`splitgel.mechanics.continuation.sweep`).

        Returns
        -------
        NewtonResult
            ``converged=False`` with ``message``/``where`` if it failed; it
            never raises for numerical trouble.
        """
        if T is None:
            if self.T_ref is None:
                raise InputError("solve needs T (no T_ref set)")
            T = self.T_ref
        self._fields(mu, T)  # validates and fixes T_ref
        u = self.initial_guess(u0)

        def tangent(v):
            self._config = v  # AMG's rigid-body modes follow the configuration
            return self.tangent(v, mu, T)
        stats = getattr(self.solve_linear, "stats", None)
        before = dict(stats) if stats is not None else None
        with np.errstate(invalid="ignore", divide="ignore"):
            res = newton(lambda v: self.residual(v, mu, T), tangent,
                         self.solve_linear, u, self.free, looseness * self.rtol * self.force_scale,
                         looseness * self.du_tol, maxiter or self.maxiter, cache=self._factors)
        if not res.converged and self._factors is not None:
            self._factors.clear()
        relax = (self.contact is not None and self.contact.relax) or (self.snap and looseness == 1.0)
        if not res.converged and relax:
            # past a snap (a crease closing, a fold of the drained equilibrium) there is no nearby
            # root: descend to the next stable state
            from ..mesh.imperfection import smallest_edge
            from .relax import descend

            step = self.contact.min_segment if self.contact is not None else smallest_edge(self.mesh)

            log.info("Newton failed at T=%s mu=%s (%s): energy descent", np.mean(T), np.mean(mu), res.message)
            with np.errstate(invalid="ignore", divide="ignore"):
                res2 = descend(lambda v: self.energy(v, mu, T), lambda v: self.residual(v, mu, T), tangent,
                               self.solve_linear, u, self.free, looseness * self.rtol * self.force_scale,
                               looseness * self.du_tol, maxiter=relax_solves or RELAX_SOLVES, max_step=0.25 * step)
            res2.iterations += res.iterations
            res2.factorizations += res.factorizations
            res2.linear_solves += res.linear_solves
            res2.time_assembly += res.time_assembly
            res2.time_solve += res.time_solve
            if not res2.converged:
                res2.message = f"{res.message}; then {res2.message}"
            res2.snapped = res2.converged  # the continuation accepts the jump of a snap
            res = res2
        self._count(res, stats, before)
        log.debug("solve at T=%s mu=%s: %s", np.mean(T), np.mean(mu), res.message)
        return res

    def _count(self, res, stats, before):
        """Put this solve's linear-algebra counts on ``res`` and add them to :attr:`counters`."""
        if stats is not None and self._factors is None:
            delta = {k: stats[k] - before[k] for k in STAT_KEYS}
            res.factorizations = delta["factorizations"]
        else:
            # kept factorisations (newton counts them) or a bare callable (a solve is a factorisation)
            delta = dict.fromkeys(STAT_KEYS, 0)
            delta["factorizations"] = res.factorizations
            delta["krylov_iterations"] = res.krylov_iterations  # newton's own Krylov steps
        delta["linear_solves"] = res.linear_solves  # newton's count: kept-factor solves included
        res.krylov_iterations = delta["krylov_iterations"]
        for k in STAT_KEYS:
            self.counters[k] += delta[k]

    # -- output ---------------------------------------------------------------------
    def _mean(self, q):
        return (q * self.dx).sum(-1) / self.dx.sum(-1)

    def cell_fields(self, u, mu=0.0, T=None):
        """Element means of the state.

        Returns
        -------
        dict of ndarray (nel,)
            ``J`` (from dry), ``Jp`` (``J' = J / J0``), ``Ibar``, ``sigma_m`` and
            ``von_mises`` (in kT/nu at the local T), and ``Cinv_p`` of shape
            (dim, dim, nel): ``(F'^T F')^{-1}`` restricted to the mesh
            dimensions.  Means are weighted by the integration weights
            (for axisymmetric meshes the true volume, R dR dZ).
        """
        T = self.T_ref if T is None else T
        mu, T, _ = self._fields(mu, T)
        F, Fp = self.kinematics(u)
        with np.errstate(invalid="ignore", divide="ignore"):
            J = law.det(F)
            out = {
                "J": self._mean(J),
                "Jp": self._mean(J / self.J0),
                "Ibar": self._mean(law.isochoric_invariant(F)),
                "sigma_m": self._mean(law.mean_stress(F, mu, T, self.gel)),
                "von_mises": self._mean(law.von_mises(F, mu, T, self.gel)),
                "Cinv_p": self._mean(self._cinv_p(Fp, law.det(Fp))),
            }
        return out

    def transport_fields(self, u):
        """The cell means the solvent balance needs, ``J``, ``Jp`` and ``Cinv_p`` (no stresses).

        The same values as :meth:`cell_fields`, at a fraction of its cost (a coupled
        Newton evaluates them at every iterate).
        """
        F, Fp = self.kinematics(u)
        with np.errstate(invalid="ignore", divide="ignore"):
            Jp = law.det(Fp)
            Cinv = self._cinv_p(Fp, Jp)
        return {"J": self._mean(Jp * self.J0), "Jp": self._mean(Jp), "Cinv_p": self._mean(Cinv)}

    def _cinv_p(self, Fp, Jp):
        """``(F'^T F')^{-1}`` in the mesh dimensions, by cofactors (a batched ``inv`` cost 1.4 s a cube run)."""
        # C'^{-1} = F'^{-1} F'^{-T} = G^T G with G = F'^{-T} = cof F' / J'
        G = law.cofactor(Fp)[:, : self.dim] / Jp
        return np.einsum("kI...,kJ...->IJ...", G, G)

    def volume_derivative(self, u):
        """``d (J w_q / J0) / d u_e`` at each quadrature point: (nel, nqp, nvec).

        ``dJ = J H : dF`` with ``dF = grad(du) F0``; weighted by the integration weight
        ``w_q`` over ``J0``, it is both the change of an element's solvent volume ``J'``
        with its dofs and (times ``-T/T_ref``) the change of its residual with ``mu`` at
        the point, since ``dS/dmu = -J H`` (``S = Nv (F - H) + J (m1 - mu) H``).
        """
        F, _ = self.kinematics(u)
        _, J, H = law.kinematics(F)
        w = J * self.dx / self.J0
        P = np.stack([H[i, K] * self._f0q[K] * w for (i, K) in self.pairs], axis=-1)
        return self.op.divergence_points(P)

    def solve_coupled(self, mu0, T, u0, balance, looseness=1.0):
        """Displacement and cell mu together (see :func:`splitgel.mechanics.coupled.solve_coupled`).

        Here ``mu`` is constant over each element (``solver.field_transfer = "constant"``).
        """
        from .coupled import CellConstant, solve_coupled

        return solve_coupled(self, CellConstant(self.nel, self.nqp), mu0, T, u0, balance, looseness)

    def kept_factorization(self):
        """Where the kept coupled factorisation was taken, or None (see
        :func:`splitgel.mechanics.coupled.kept_factorization`)."""
        from .coupled import kept_factorization

        return kept_factorization(self)

    def restore_factorization(self, kept, balance):
        """Rebuild the coupled factorisation a checkpoint describes (cell-constant mu)."""
        from .coupled import CellConstant, restore_factorization

        restore_factorization(self, CellConstant(self.nel, self.nqp), kept, kept["T"], balance)

    def quadrature_F(self, u):
        """Full ``F`` (3, 3, nel, nqp) at quadrature points, for the material law."""
        return self.kinematics(u)[0]

    def nodal_displacement(self, u):
        """Displacement at the mesh vertices, shape (npoints, dim)."""
        return u.reshape(-1, self.dim)[self.sbasis.nodal_dofs[0]]

    def probes(self, points):
        """Displacement interpolation at fixed points (mesh coordinates).

        Parameters
        ----------
        points : array_like (npoints, dim)

        Returns
        -------
        callable(u) -> ndarray (npoints, dim)
        """
        pts = np.asarray(points, dtype=float).reshape(-1, self.dim)
        P = self.sbasis.probes(pts.T).tocsr()
        return lambda u: np.column_stack([P @ u.reshape(-1, self.dim)[:, c] for c in range(self.dim)])

    def point_values(self, points):
        """A :class:`~splitgel.mechanics.points.PointEvaluator` of J, displacement and stress at ``points``."""
        from .points import PointEvaluator

        return PointEvaluator(self, points)

    def volume_ratio(self, u):
        """Current volume / initial mesh volume (axisymmetric: of the body of revolution)."""
        _, Fp = self.kinematics(u)
        return float(np.sum(law.det(Fp) * self.dx) / np.sum(self.dx))
