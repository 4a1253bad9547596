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

#: Transport solver names -> what runs (both engines; see :mod:`splitgel.transport.operator`)
SOLVERS = {
    "lu": "a fresh sparse LU (SuperLU) per solve",
    "gmres-lu": "GMRES preconditioned by an LU kept between solves (until forget_factorizations), "
                "refactorised when it needs more than 10 iterations",
}

#: Old names that ran something else than they said -> their honest name.  ``"pcg"`` and
#: ``"gmres"`` both ran GMRES with a kept LU on the production (scipy) path.
DEPRECATED = {"pcg": "gmres-lu", "gmres": "gmres-lu"}


def solver_name(solver: str, warn: bool = True) -> str:
    """The honest transport solver name for ``solver`` (an old alias warns).

    Parameters
    ----------
    solver : str
        ``"lu"`` or ``"gmres-lu"``; the deprecated ``"pcg"`` and ``"gmres"`` give
        ``"gmres-lu"`` with a :class:`DeprecationWarning`.
    warn : bool
        Whether an alias warns (the scene loader logs its own warning instead).

    Returns
    -------
    str

    Raises
    ------
    InputError
        For an unknown name.
    """
    name = str(solver).lower()
    if name in DEPRECATED:
        new = DEPRECATED[name]
        if warn:
            warnings.warn(f"transport solver {name!r} is deprecated: it runs {SOLVERS[new]}; call it {new!r}",
                          DeprecationWarning, stacklevel=3)
        return new
    if name not in SOLVERS:
        raise InputError(f"unknown transport solver {solver!r}; choose one of {', '.join(SOLVERS)}")
    return name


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


def make_solver(solver="lu", tol: float = 1e-12, iterations: int = 2000, precon=None):
    """Build the FiPy linear solver of a transport solver name (the FiPy engine's).

    Parameters
    ----------
    solver : str
        ``"lu"`` (FiPy's ``LinearLUSolver``) or ``"gmres-lu"`` (FiPy's
        ``LinearGMRESSolver``; pass the kept-LU preconditioner as ``precon``).
    tol : float
        Residual tolerance relative to the right-hand side norm (``criterion="RHS"``).
    iterations : int
        Maximum Krylov iterations (LU: refinement steps, capped at 10 by FiPy).
    precon : fipy Preconditioner, optional

    Returns
    -------
    fipy Solver
    """
    fp = fipy()
    name = solver_name(solver)
    kwargs = dict(tolerance=tol, criterion="RHS", iterations=iterations)
    if name == "lu":
        return fp.LinearLUSolver(**kwargs)
    return fp.LinearGMRESSolver(precon=precon, **kwargs)


def kept_lu_preconditioner(kept):
    """A FiPy (scipy-suite) preconditioner that applies the LU held by ``kept``.

    FiPy builds a preconditioner afresh for every solve; the transport loops solve
    many nearly equal systems per step, so this one factorises only when ``kept``
    holds no LU (``kept.forget()`` at the start of a step, or after a slow solve).
    It subclasses FiPy's own preconditioner base class the way FiPy's
    ``ILUPreconditioner`` does.

    Parameters
    ----------
    kept : object with ``lu`` (SuperLU or None) and ``factor(A)``
    """
    fipy()
    from fipy.solvers.scipy.preconditioners.scipyPreconditioner import ScipyPreconditioner
    from scipy.sparse.linalg import LinearOperator

    class KeptLUPreconditioner(ScipyPreconditioner):
        def _applyToMatrix(self, matrix):
            lu = kept.lu if kept.lu is not None else kept.factor(matrix)
            return LinearOperator(matrix.shape, lu.solve), matrix

    return KeptLUPreconditioner()
