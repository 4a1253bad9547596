"""Linear solvers, chosen by name or passed as a callable ``(A, b) -> x``.

``"superlu"`` is scipy's direct solver with a minimum-degree ordering on
``A^T + A`` (the tangent is symmetric: this ordering fills in far less than the
default COLAMD on 3-D meshes, see ``validation/bench_mechanics.py``).
``"superlu-colamd"`` keeps scipy's default ordering for comparison.
``"cg-amg"`` is conjugate gradients with a smoothed-aggregation AMG
preconditioner and rigid-body modes; it needs ``pyamg``, which splitgel does not
depend on (install it yourself to use it).  ``"cg-ilu"`` is CG with an
incomplete-LU preconditioner from scipy, a dependency-free iterative option.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import InputError


def _superlu(permc):
    def solve(A, b):
        return spla.spsolve(sp.csc_matrix(A), b, permc_spec=permc)
    solve.__name__ = f"superlu[{permc}]"
    return solve


def _cg_ilu(A, b, rtol=1e-12):
    A = sp.csc_matrix(A)
    ilu = spla.spilu(A, drop_tol=1e-4, fill_factor=10)
    M = spla.LinearOperator(A.shape, ilu.solve)
    x, info = spla.cg(A, b, rtol=rtol, atol=0.0, M=M, maxiter=2000)
    if info != 0:
        raise np.linalg.LinAlgError(f"CG-ILU did not converge (info={info})")
    return x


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
    names = ["superlu", "superlu-colamd", "cg-ilu"]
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
        return _superlu("MMD_AT_PLUS_A")
    if solver == "superlu-colamd":
        return _superlu("COLAMD")
    if solver == "cg-ilu":
        return _cg_ilu
    if solver == "cg-amg":
        try:
            return _cg_amg_factory(near_nullspace)
        except ImportError:
            raise InputError("solver 'cg-amg' needs pyamg, which is not installed") from None
    raise InputError(f"unknown linear solver {solver!r}; available: {', '.join(available())} or a callable")
