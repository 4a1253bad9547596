"""Displacement and cell chemical potential solved together: one Newton for the coupled step.

The fixed-stress split solves the mechanics *drained*, at a given mu.  Where the drained
equilibrium folds (a plate buckling into its next shape, a crease closing) that solve is
singular and the split stalls, although the coupled step, nearly undrained at small
``dt``, is regular there.  This module solves the step's two equations at once
(``time.coupling = "monolithic"``, docs/model.md section 10):

.. math::

    R_u(u, \\mu) = 0, \\qquad
    R_\\mu(u, \\mu)_c = V_c \\Big(\\frac{J'_c(u) - J'^n_c}{\\Delta t} + r_c\\Big)
    - \\int_{\\partial V_c} M(u) \\nabla\\mu \\cdot n \\, dA = 0

with Newton on ``x = (u, mu)`` and the Jacobian

.. math::

    \\begin{pmatrix} K & B \\\\ -\\Delta t\\, C & -\\Delta t\\, A \\end{pmatrix}, \\quad
    B = \\frac{\\partial R_u}{\\partial \\mu}, \\;
    C = \\frac{\\partial (V J')}{\\partial u}\\frac{1}{\\Delta t}, \\;
    A = \\frac{\\partial R_\\mu}{\\partial \\mu}\\Big|_{M}

``B`` and ``C`` come from the same array, ``d(J w_q / J0)/du`` per quadrature point
(:meth:`GelMechanics.volume_derivative`), because ``dS/dmu = -J F^{-T}``; ``d mu_q / d mu``
is the field transfer's (:meth:`QuadratureReconstruction.jacobian`).  ``A`` is the
finite-volume diffusion matrix at frozen mobility; the mobility's dependence on ``u`` is
left out of the Jacobian, not of the residual, so the converged state is the split's and
only the rate changes.  The mass rows are solved times ``-dt`` (the matrix is then nearly
symmetric, and its rows of one size) and weighed in the norm by ``1 / V`` and the ratio of
the two tolerances, so that one norm tests both balances.  The factorisation of the
coupled matrix is kept between iterations and steps while it contracts the residual, with
a Krylov step before a fresh one (:class:`~splitgel.mechanics.newton.FactorCache`).

The mechanics knows nothing of the transport: the balance comes in as an object with the
attributes and methods of :class:`splitgel.coupling.ports.CellBalance` (the coupling builds
it), the quadrature values of mu as a :class:`PointValues`.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import scipy.sparse as sp

from .assembly import CoordinatePattern
from .newton import FactorCache, NewtonResult, newton
from .solvers import kept_factorizer

#: a kept factorisation of the coupled matrix serves while it contracts the residual by this
#: per iteration.  The matrix depends on dt and the limiter is not smooth, so a stale one
#: rarely reaches the mechanics' 0.1; measured on the 4^3 method-1 cube, 182 steps (before the
#: Krylov step): 0.1 -> 177 factorisations and 774 linear solves, 0.5 -> 57 and 855, 0.7 -> 48
#: and 899, 0.9 -> 46 and 913 (8^3: 0.7 -> 35 and 966, 0.9 -> 33 and 964)
KEPT_FACTOR_RATE = 0.7
#: the same with PARDISO, whose factorisation costs about 30 back-substitutions (SuperLU's
#: about 135): fresher factorisations then pay.  8^3 method-1 cube, 207 steps, linear solves
#: and factorisations: 0.7 -> 1600 and 32, 0.5 -> 1336 and 35, 0.3 -> 1127 and 40, 0.2 -> 1007
#: and 47; the wall time is flat from 0.3 to 0.2 (70-83 s, a loaded machine's spread)
KEPT_FACTOR_RATE_PARDISO = 0.3


class PointValues(Protocol):
    """Cell values of mu at the quadrature points, and the derivative of that map."""

    def values(self, mu: np.ndarray):
        """What :meth:`GelMechanics.residual` takes as mu."""

    def jacobian(self, mu: np.ndarray):
        """``d mu_q / d mu_c`` (sparse, (nel nqp) x ncells), rows ``e nqp + q``."""


class CellConstant:
    """mu constant over each element (``solver.field_transfer = "constant"``)."""

    def __init__(self, nel: int, nqp: int):
        from ..mesh.reconstruct import cell_to_points

        self.nel, self.nqp = nel, nqp
        self._P = cell_to_points(nel, nqp)

    def values(self, mu):
        return np.asarray(mu, float)

    def jacobian(self, mu):
        return self._P


class BlockPattern:
    """A 2x2 block matrix (csc) put together on a kept structure.

    ``sp.bmat`` builds the coordinates of every entry and sorts them at each call (1.7 s of
    the 8^3 Q2 cube's 4.6 s of coupled tangents; with the kept coordinate patterns of B and C,
    :class:`~splitgel.mechanics.assembly.CoordinatePattern`, they take 3.7 s).  The blocks'
    patterns do not change from one tangent to the next (:func:`_on_pattern`), so the place
    of each block entry in the assembled matrix is found once, by assembling entry numbers
    instead of values, and later matrices are one gather.  A block with another pattern (contact
    changes K's) is assembled by ``sp.bmat`` and the structure is taken anew.
    """

    def __init__(self):
        self._patterns = None

    def _same(self, blocks):
        if self._patterns is None:
            return False
        return all(M.shape == s and (M.indptr is p or np.array_equal(M.indptr, p))
                   and (M.indices is i or np.array_equal(M.indices, i))
                   for M, (s, p, i) in zip(blocks, self._patterns))

    def assemble(self, blocks):
        """``[[blocks[0], blocks[1]], [blocks[2], blocks[3]]]`` as csc; blocks csr, canonical."""
        # sorted copies where needed: a block may share its index arrays with its maker (the
        # scatter's K), which an in-place sort would corrupt
        blocks = [M if M.has_sorted_indices else M.sorted_indices() for M in map(sp.csr_matrix, blocks)]
        if not self._same(blocks):
            marks, start = [], 1
            for M in blocks:
                marks.append(sp.csr_matrix((np.arange(start, start + M.nnz, dtype=float), M.indices, M.indptr),
                                           shape=M.shape))
                start += M.nnz
            S = sp.bmat([marks[:2], marks[2:]], format="csc")
            self._order = S.data.astype(np.int64) - 1
            self._indices, self._indptr, self._shape = S.indices, S.indptr, S.shape
            self._patterns = [(M.shape, M.indptr, M.indices) for M in blocks]
        data = np.concatenate([M.data for M in blocks])[self._order]
        return sp.csc_matrix((data, self._indices, self._indptr), shape=self._shape)


def _index_maps(mech):
    """The coupled blocks' sparsity maps (free-dof mask; B's structure at the quadrature
    points; C's; the block assembly), made once per mechanics: they depend on the mesh alone."""
    if mech._coupled_index is None:
        nel, nqp, nvec = mech.nel, mech.nqp, mech.gdofs.shape[1]
        n, m = mech.ndofs, nel
        Bq = CoordinatePattern(np.repeat(mech.gdofs[:, None, :], nqp, axis=1).ravel(),
                               np.repeat(np.arange(nel * nqp), nvec), (n, nel * nqp))
        C = CoordinatePattern(np.repeat(np.arange(nel), nvec), mech.gdofs.ravel(), (m, n))
        mech._coupled_index = (sp.diags(mech.free.astype(float)), Bq, C, BlockPattern())
    return mech._coupled_index


def _ones(M):
    """The stored pattern of ``M`` (explicit zeros included) with ones as values."""
    M = sp.csr_matrix(M, copy=True)
    M.data[:] = 1.0
    return M


def _cell_stencil(mesh):
    """The transport's stencil as a pattern of ones: each cell, its facet neighbours and the
    cells sharing an edge with it (3-D; in 2-D a vertex), which the cross terms of a deformed
    cell's mobility bring in.  Corner neighbours in 3-D are left out: their explicit zeros
    would only add fill to the factorisation."""
    nv, nc = mesh.t.shape
    dim = mesh.p.shape[0]
    incidence = sp.csr_matrix((np.ones(nv * nc), (np.repeat(np.arange(nc), nv), mesh.t.T.ravel())),
                              shape=(nc, mesh.p.shape[1]))
    shared = (incidence @ incidence.T).tocsr()  # vertices two cells share
    shared.data = (shared.data >= dim - 1).astype(float)
    shared.eliminate_zeros()
    return shared


def _scale_rows(M, d):
    """``diag(d) @ M`` on ``M``'s own pattern (a sparse product would drop the zero rows' entries)."""
    M = sp.csr_matrix(M, copy=True)
    M.data *= np.repeat(np.asarray(d, float), np.diff(M.indptr))
    return M


def _on_pattern(M, cache, structure):
    """``M`` (csr) with the sparsity pattern of ``structure()`` (a superset, made on the first
    call and kept in ``cache``): explicit zeros where ``M`` has none.

    Sparse products drop the entries that cancel, the limiter's derivative is exactly zero
    where a cell is an extremum, and the mesh state's flux has no cross terms, so the
    coupled matrix's pattern would change from one tangent to the next.  A fixed one lets a
    direct solver keep its symbolic analysis (PARDISO's is 40 % of a factorisation at 15k
    unknowns).  ``M`` with an entry outside the superset is returned as it is.
    """
    if "pattern" not in cache:
        S = sp.csr_matrix(structure())
        S.sort_indices()
        rows = np.repeat(np.arange(S.shape[0], dtype=np.int64), np.diff(S.indptr))
        cache["pattern"] = (S.indptr, S.indices, rows * S.shape[1] + S.indices)
    indptr, indices, keys = cache["pattern"]
    M = sp.csr_matrix(M)
    if keys.size == 0:
        return M
    M.sort_indices()
    rows = np.repeat(np.arange(M.shape[0], dtype=np.int64), np.diff(M.indptr))
    mine = rows * M.shape[1] + M.indices
    pos = np.minimum(np.searchsorted(keys, mine), keys.size - 1)
    if not np.array_equal(keys[pos], mine):
        # outside the expected pattern (a wider transport stencil): as it is, at the price of
        # a new analysis where the solver keeps one; the analysis stays a function of the matrix
        return M
    data = np.zeros(keys.size)
    data[pos] = M.data
    return sp.csr_matrix((data, indices, indptr), shape=M.shape)


def coupled_tangent(mech, transfer: PointValues, balance, T, x):
    """The coupled Jacobian ``[[K, B], [-dt C, -dt A]]`` at ``x = (u, mu)`` (csc).

    ``T`` is the temperature as :meth:`GelMechanics.residual` takes it, ``balance`` the
    step's :class:`splitgel.coupling.ports.CellBalance`.
    """
    n = mech.ndofs
    nel, nqp = mech.nel, mech.nqp
    dt = float(balance.dt)
    keep, Bq_pattern, C_pattern, blocks = _index_maps(mech)
    u, mu = x[:n], x[n:]
    mu_q = transfer.values(mu)
    mech._config = u
    K = mech.tangent(u, mu_q, T)
    dV = mech.volume_derivative(u)  # (nel, nqp, nvec)
    _, _, scale = mech._fields(mu_q, T)
    bq = -dV * np.broadcast_to(scale, (nel, nqp))[:, :, None]
    Bq = Bq_pattern.matrix(bq)
    jac = transfer.jacobian(mu)

    def structure():  # every entry the product can have: a product of the stored patterns' ones
        return keep @ (_ones(Bq) @ _ones(jac))
    B = _on_pattern(keep @ (Bq @ jac), mech._coupled_pattern.setdefault(type(transfer).__name__, {}), structure)
    dJp = dV.sum(axis=1) / mech.dx.sum(axis=1)[:, None]  # d(cell mean of J')/du_e
    C = C_pattern.matrix(dJp)
    C.data *= mech.free[C.indices]  # the constrained columns out, on C's own (fixed) pattern
    A = _on_pattern(balance.jacobian(mech.transport_fields(u), mu), mech._coupled_pattern.setdefault("A", {}),
                    lambda: _cell_stencil(mech.mesh))
    return blocks.assemble([K, B, _scale_rows(C, -dt * balance.storage), -dt * A])


def _new_cache(mech):
    """The coupled step's factorisation cache: PARDISO where the mechanics' solver is
    ``"pardiso"`` (named, or chosen by ``"auto"``), else SuperLU."""
    factorize = kept_factorizer("pardiso" if mech.solver_name == "pardiso" else "superlu")
    rate = KEPT_FACTOR_RATE_PARDISO if factorize.backend == "pardiso" else KEPT_FACTOR_RATE
    return FactorCache(factorize, rate=rate, krylov=True)


def kept_factorization(mech):
    """Where the kept coupled factorisation was taken (None if none is kept): ``x``, ``T``,
    ``dt``, which solver factorised it (``backend``) and whether it pivots.
    :func:`restore_factorization` rebuilds it from that."""
    cache = mech._coupled_cache
    if cache is None or cache.lu is None or getattr(mech, "_coupled_origin", None) is None:
        return None
    return {**mech._coupled_origin, "pivoting": bool(cache.lu.pivoting), "backend": cache.lu.backend}


def restore_factorization(mech, transfer: PointValues, kept, T, balance):
    """Rebuild the kept coupled factorisation described by ``kept`` (a checkpoint's copy of
    :func:`kept_factorization`): the same matrix, factorised the same way, so that a resumed
    run takes the steps the original took.  ``T`` is ``kept["T"]`` as the mechanics takes it
    and ``balance`` a balance of step ``kept["dt"]``."""
    x = np.asarray(kept["x"], float)
    K = coupled_tangent(mech, transfer, balance, T, x)
    cache = _new_cache(mech)
    cache.lu = cache.factorize(K, pivoting=bool(kept["pivoting"]), backend=kept.get("backend", "superlu"))
    mech._coupled_cache = cache
    mech._coupled_origin = {"x": x.copy(), "T": np.array(kept["T"], float, copy=True), "dt": float(kept["dt"])}
    mech.counters["factorizations"] += 1


def solve_coupled(mech, transfer: PointValues, mu0, T, u0, balance, looseness=1.0):
    """Newton on ``(u, mu)`` for the coupled step.

    Parameters
    ----------
    mech : GelMechanics
    transfer : PointValues
    mu0 : ndarray (ncells,)
        Starting mu (cell values; cell k is element k).
    T : float or ndarray
        Temperature as :meth:`GelMechanics.residual` takes it.
    u0 : ndarray (ndofs,)
    balance : splitgel.coupling.ports.CellBalance
    looseness : float
        Scales both tolerances (>= 1).

    Returns
    -------
    res : NewtonResult
        ``res.u`` the displacement; iterations, factorisations and linear solves of the
        coupled system (counted in ``mech.counters`` too).
    mu : ndarray (ncells,)
    """
    n, m = mech.ndofs, mech.nel
    r_tol = looseness * mech.rtol * mech.force_scale
    # The mass rows are solved times -dt, which makes the matrix nearly symmetric
    # ([[K, B], [B^T, -dt A]], with dt C = -B^T / (T/T_ref) where mu is cell-constant) and
    # its rows of one size; the norm weighs them so that a mass residual of tol (J' units)
    # in any one cell counts as much as r_tol: the stopping test then holds the balance to
    # tol in every cell, as the split's does
    dt = float(balance.dt)
    volume = dt * balance.storage
    weights = np.concatenate([np.ones(n), r_tol / (looseness * balance.tol) / volume])
    free = np.concatenate([mech.free, np.ones(m, bool)])

    def residual(x):
        u, mu = x[:n], x[n:]
        r_u, bad = mech.residual(u, transfer.values(mu), T)
        if bad is not None:
            return np.full(n + m, np.nan), bad
        r_mu = balance.residual(mech.transport_fields(u), mu)
        return np.concatenate([r_u, -dt * r_mu]), None

    def tangent(x):
        # where the factorisation is taken: a checkpoint stores it so that a resumed run
        # rebuilds the same one (restore_factorization)
        mech._coupled_origin = {"x": x.copy(), "T": np.array(T, float, copy=True), "dt": dt}
        return coupled_tangent(mech, transfer, balance, T, x)

    if mech._coupled_cache is None:
        mech._coupled_cache = _new_cache(mech)
    x0 = np.concatenate([mech.initial_guess(u0), np.asarray(mu0, float)])
    with np.errstate(invalid="ignore", divide="ignore"):
        res = newton(residual, tangent, None, x0, free, r_tol, looseness * mech.du_tol,
                     mech.maxiter, cache=mech._coupled_cache, weights=weights, min_iterations=1)
    x = res.u
    res.u = x[:n].copy()
    mech._count(res, None, None)
    return res, x[n:].copy()


__all__ = ["CellConstant", "NewtonResult", "PointValues", "coupled_tangent", "kept_factorization",
           "restore_factorization", "solve_coupled"]
