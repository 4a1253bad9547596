"""The one place in splitgel that imports FiPy.

FiPy reads ``sys.argv`` when it is imported: an argument containing ``--cache``
makes it exit and ``--petsc``/``--trilinos``/... switch the solver suite.  It
also picks the first suite it finds (petsc -> trilinos -> scipy), so installing
petsc4py would silently change every result.  :func:`fipy` therefore pins
``FIPY_SOLVERS`` (default ``"scipy"``) and hides ``sys.argv`` during the
import, and :func:`make_solver` builds solvers by name so that every solve
passes ``solver=`` explicitly.
"""

from __future__ import annotations

import importlib
import logging
import os
import sys
import warnings

from ..errors import InputError

_log = logging.getLogger(__name__)
_FIPY = None

#: Solver names accepted by :func:`make_solver` -> FiPy class names.
SOLVERS = {
    "lu": "LinearLUSolver",
    "pcg": "LinearPCGSolver",
    "gmres": "LinearGMRESSolver",
}

#: Preconditioner names accepted by :func:`make_solver` (scipy suite).
PRECONDITIONERS = {
    "none": None,
    "jacobi": "JacobiPreconditioner",
    "ilu": "ILUPreconditioner",
}


def fipy():
    """Import and return the ``fipy`` module, once, with the argv shield.

    Returns
    -------
    module
        The imported ``fipy`` package.
    """
    global _FIPY
    if _FIPY is not None:
        return _FIPY
    os.environ.setdefault("FIPY_SOLVERS", "scipy")
    saved = sys.argv
    # Only the program name survives, so pytest/CLI flags cannot reach FiPy's parser.
    sys.argv = saved[:1]
    try:
        with warnings.catch_warnings():
            # numpy 2.x: FiPy still touches numpy.core (DeprecationWarning at import).
            warnings.filterwarnings("ignore", category=DeprecationWarning)
            warnings.filterwarnings("ignore", message=".*numpy.core.*")
            _FIPY = importlib.import_module("fipy")
            importlib.import_module("fipy.meshes.mesh2D")
            importlib.import_module("fipy.meshes.mesh")
    finally:
        sys.argv = saved
    _log.debug("imported fipy %s, solver suite %s", _FIPY.__version__,
               getattr(_FIPY.solvers, "solver_suite", os.environ.get("FIPY_SOLVERS")))
    return _FIPY


def mesh_classes():
    """``(Mesh2D, Mesh)``: FiPy's general 2-D and 3-D mesh classes (not exported by ``fipy``)."""
    fp = fipy()
    return fp.meshes.mesh2D.Mesh2D, fp.meshes.mesh.Mesh


def make_solver(solver="lu", tol: float = 1e-12, iterations: int = 2000, precon="default"):
    """Build a FiPy linear solver by name.

    Parameters
    ----------
    solver : str or fipy Solver
        ``"lu"`` (scipy SuperLU, the default), ``"pcg"`` or ``"gmres"``; a solver
        instance is returned unchanged.  ``"pcg:jacobi"``/``"gmres:ilu"`` choose a
        preconditioner too.
    tol : float
        Residual tolerance relative to the right-hand side norm (``criterion="RHS"``).
    iterations : int
        Maximum Krylov iterations (LU: refinement steps, capped at 10 by FiPy).
    precon : str
        ``"none"``, ``"jacobi"`` or ``"ilu"`` for Krylov solvers; ``"default"`` is
        Jacobi for PCG and ILU for GMRES (FiPy's own default is none).

    Returns
    -------
    fipy Solver
    """
    fp = fipy()
    if not isinstance(solver, str):
        return solver
    name, _, pre = solver.lower().partition(":")
    if name not in SOLVERS:
        raise InputError(f"unknown transport solver {solver!r}; choose one of {', '.join(SOLVERS)}")
    cls = getattr(fp, SOLVERS[name])
    kwargs = dict(tolerance=tol, criterion="RHS", iterations=iterations)
    if name != "lu":
        pre = pre or (precon if precon != "default" else {"pcg": "jacobi", "gmres": "ilu"}[name])
        if pre not in PRECONDITIONERS:
            raise InputError(f"unknown preconditioner {pre!r}; choose one of {', '.join(PRECONDITIONERS)}")
        pcls = PRECONDITIONERS[pre]
        kwargs["precon"] = None if pcls is None else getattr(fp, pcls)()
    return cls(**kwargs)
