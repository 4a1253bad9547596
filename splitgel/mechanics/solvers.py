"""Linear solvers, chosen by name or passed as a callable ``(A, b) -> x``.

``"superlu"`` is scipy's SuperLU in symmetric mode: minimum-degree ordering on
``A^T + A`` and diagonal pivots (the tangent is symmetric).  On 14.7k-dof 3-D
meshes this factorises in about 1.5-2 s against 3-8 s for scipy's default
(COLAMD with partial pivoting), because it fills in half as much.  Without
pivoting an indefinite tangent (near a limit point) could factorise badly, so
the solution is checked and, if its residual is poor, recomputed with the
pivoting default.  ``"superlu-colamd"`` is scipy's default, for comparison.

``"pardiso"`` is MKL PARDISO through ``pypardiso`` (optional: ``pip install
splitgel[pardiso]``; MKL is about 1 GB installed, so splitgel does not depend
on it).  It factorises with pivoting (real unsymmetric mode, which also
handles the indefinite tangents met far from equilibrium) on both cores; on
the 14.7k-dof benchmarks (16^3 Q1, 8^3 Q2 hexes) it solves in 0.8-1.0 s
against 2.2-2.4 s for ``"superlu"`` measured side by side, and a further
25-40 % less from the second solve on a sparsity pattern (Newton's tangents):
the symbolic analysis is kept and reused.  A poor residual is retried with a
fresh analysis; a failure falls back to ``"superlu"``.  The last factor stays
in MKL's memory until the next solve or :func:`release_pardiso`.

``"auto"`` is ``"pardiso"`` where pypardiso is installed and the system has at
least ``AUTO_PARDISO_MIN`` unknowns, else ``"superlu"`` (at 2187 dofs the two
are equally fast).

``"cg-amg"`` is conjugate gradients with a smoothed-aggregation AMG
preconditioner and rigid-body modes (``pyamg``, optional).  On these
benchmarks its set-up alone costs about as much as a SuperLU factorisation, so
it is not faster here; and CG breaks down on indefinite tangents (the first
Newton iteration after a large temperature jump has negative eigenvalues), in
which case, or when it does not reach its tolerance, the solve falls back to
``"superlu"``.
"""

from __future__ import annotations

import hashlib
import logging
import warnings

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import InputError

log = logging.getLogger(__name__)

#: "auto" uses pardiso from this many unknowns on (at 2187 dofs SuperLU was as fast)
AUTO_PARDISO_MIN = 4000

#: relative residual below which a solution is accepted without the fallback
ACCEPT = 1e-8


def _good(A, x, b, tol=ACCEPT):  # also used by gel_mechanics._SymmetricLU: keep the signature
    return bool(np.all(np.isfinite(x)) and np.linalg.norm(A @ x - b) <= tol * np.linalg.norm(b))


def _superlu_symmetric(A, b):
    A = sp.csc_matrix(A)
    try:
        x = spla.splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                      options={"SymmetricMode": True}).solve(b)
        if _good(A, x, b):
            return x
    except RuntimeError:  # exactly singular pivot
        pass
    return _superlu_colamd(A, b)


def _superlu_colamd(A, b):
    return spla.spsolve(sp.csc_matrix(A), b, permc_spec="COLAMD")


def _have(module):
    try:
        __import__(module)
        return True
    except ImportError:
        return False


_PARDISO = None  # one PyPardisoSolver per process: creating one costs ~0.4 s (library search)
_PARDISO_PATTERN = None  # sparsity pattern of the analysis it holds


def _pattern_key(A):
    return (A.shape, hashlib.sha1(A.indptr).hexdigest(), hashlib.sha1(A.indices).hexdigest())


def _pardiso_call(solver, A, b, reuse):
    """Factorise and solve; ``reuse``: keep the symbolic analysis (ordering) of the last call."""
    if hasattr(solver, "_call_pardiso"):
        solver._check_A(A)
        b = solver._check_b(A, b)
        solver.set_phase(23 if reuse else 13)
        return solver._call_pardiso(A, b)
    return solver.solve(A, b)  # pypardiso without the private entry point: analyse every time


def _pardiso_factory():
    import pypardiso  # optional; see module docstring

    def pardiso(A, b):
        global _PARDISO, _PARDISO_PATTERN
        if _PARDISO is None:
            _PARDISO = pypardiso.PyPardisoSolver(mtype=11)
        solver = _PARDISO
        A = sp.csr_matrix(A, dtype=float)
        A.sort_indices()
        b = np.ascontiguousarray(b, dtype=float)
        key = _pattern_key(A)
        # Newton tangents share one pattern: the ordering (METIS, 25-40 % of a
        # solve at 14.7k dofs) is computed once and reused; the numerical
        # factorisation is redone each call.  The factor stays in MKL's memory
        # until the next call or release_pardiso().
        for reuse in ((True, False) if key == _PARDISO_PATTERN else (False,)):
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # pypardiso's conversion notes
                    x = np.asarray(_pardiso_call(solver, A, b, reuse)).ravel()
                _PARDISO_PATTERN = key
                if _good(A, x, b):
                    return x
                log.info("pardiso: poor residual (reused analysis: %s)", reuse)
            except Exception as exc:  # PyPardisoError: singular or out of memory
                log.info("pardiso failed (%s)", exc)
                release_pardiso()
        log.info("pardiso: falling back to SuperLU")
        return _superlu_symmetric(A, b)
    return pardiso


def release_pardiso():
    """Free MKL PARDISO's factor and analysis (if any)."""
    global _PARDISO_PATTERN
    _PARDISO_PATTERN = None
    if _PARDISO is not None:
        try:
            _PARDISO.free_memory(everything=True)
        except Exception:  # pragma: no cover - nothing held
            pass


def _cg_amg_factory(near_nullspace=None, tol=1e-10, maxiter=200):
    import pyamg  # optional; see module docstring

    def cg_amg(A, b):
        A = sp.csr_matrix(A)
        try:
            ml = pyamg.smoothed_aggregation_solver(A, B=near_nullspace, symmetry="symmetric")
            # pyamg's CG re-enables its own warnings ("Indefinite matrix detected")
            # at each call, so they are recorded and dropped rather than filtered.
            with warnings.catch_warnings(record=True):
                x = ml.solve(b, tol=tol, accel="cg", maxiter=maxiter)
            if _good(A, x, b, max(ACCEPT, 10 * tol)):
                return x
            log.info("cg-amg did not converge (indefinite tangent?), falling back to SuperLU")
        except Exception as exc:
            log.info("cg-amg failed (%s), falling back to SuperLU", exc)
        return _superlu_symmetric(A, b)
    return cg_amg


def available():
    """Names of the solvers usable on this machine."""
    names = ["superlu", "superlu-colamd"]
    if _have("pypardiso"):
        names.append("pardiso")
    if _have("pyamg"):
        names.append("cg-amg")
    return names


def get_solver(solver, near_nullspace=None):
    """A callable ``(A, b) -> x`` for a name or a callable.

    Parameters
    ----------
    solver : str or callable
        ``"superlu"``, ``"superlu-colamd"``, ``"pardiso"``, ``"cg-amg"``,
        ``"auto"`` (pardiso if installed and the system is large, else superlu)
        or a callable.
    near_nullspace : ndarray, optional
        Rigid-body modes (ndofs, nmodes) for AMG.
    """
    if callable(solver):
        return solver
    if solver == "auto":
        if not _have("pypardiso"):
            return _superlu_symmetric
        pardiso = _pardiso_factory()

        def auto(A, b):
            # below a few thousand dofs SuperLU is as fast and has no set-up cost
            return (pardiso if A.shape[0] >= AUTO_PARDISO_MIN else _superlu_symmetric)(A, b)
        return auto
    if solver == "superlu":
        return _superlu_symmetric
    if solver == "superlu-colamd":
        return _superlu_colamd
    if solver == "pardiso":
        try:
            return _pardiso_factory()
        except ImportError:
            raise InputError("solver 'pardiso' needs pypardiso (pip install splitgel[pardiso]), "
                             "which is not installed") from None
    if solver == "cg-amg":
        try:
            return _cg_amg_factory(near_nullspace)
        except ImportError:
            raise InputError("solver 'cg-amg' needs pyamg, which is not installed") from None
    raise InputError(f"unknown linear solver {solver!r}; available: {', '.join(available() + ['auto'])} "
                     "or a callable")
