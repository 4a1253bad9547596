"""Linear solvers, chosen by name or passed as a callable ``(A, b) -> x``.

``"superlu"`` is scipy's SuperLU in symmetric mode: minimum-degree ordering on
``A^T + A`` and diagonal pivots (the tangent is symmetric).  On 14.7k-dof 3-D
meshes this factorises in about 1.5 s against 3-8 s for scipy's default
(COLAMD with partial pivoting), because it fills in half as much.  Without
pivoting an indefinite tangent (near a limit point) could factorise badly, so
the solution is checked and, if its residual is poor, recomputed with the
pivoting default.  ``"superlu-colamd"`` is scipy's default, for comparison.
``"cg-amg"`` is conjugate gradients with a smoothed-aggregation AMG
preconditioner and rigid-body modes; it needs ``pyamg``, which splitgel does not
depend on (install it yourself to use it).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import InputError


def _superlu_symmetric(A, b):
    A = sp.csc_matrix(A)
    try:
        x = spla.splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                      options={"SymmetricMode": True}).solve(b)
        if np.all(np.isfinite(x)) and np.linalg.norm(A @ x - b) <= 1e-8 * np.linalg.norm(b):
            return x
    except RuntimeError:  # exactly singular pivot
        pass
    return _superlu_colamd(A, b)


def _superlu_colamd(A, b):
    return spla.spsolve(sp.csc_matrix(A), b, permc_spec="COLAMD")


def _cg_amg_factory(near_nullspace=None):
    import pyamg  # optional; see module docstring

    def solve(A, b):
        ml = pyamg.smoothed_aggregation_solver(sp.csr_matrix(A), B=near_nullspace)
        res = []
        x = ml.solve(b, tol=1e-12, accel="cg", residuals=res, maxiter=500)
        return x
    return solve


def available():
    """Names of the solvers usable on this machine."""
    names = ["superlu", "superlu-colamd"]
    try:
        import pyamg  # noqa: F401
        names.append("cg-amg")
    except ImportError:
        pass
    return names


def get_solver(solver, near_nullspace=None):
    """A callable ``(A, b) -> x`` for a name or a callable.

    Parameters
    ----------
    solver : str or callable
    near_nullspace : ndarray, optional
        Rigid-body modes (ndofs, nmodes) for AMG.
    """
    if callable(solver):
        return solver
    if solver == "superlu":
        return _superlu_symmetric
    if solver == "superlu-colamd":
        return _superlu_colamd
    if solver == "cg-amg":
        try:
            return _cg_amg_factory(near_nullspace)
        except ImportError:
            raise InputError("solver 'cg-amg' needs pyamg, which is not installed") from None
    raise InputError(f"unknown linear solver {solver!r}; available: {', '.join(available())} or a callable")
