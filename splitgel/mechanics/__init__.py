"""Finite-element mechanics of the gel (scikit-fem, total Lagrangian).

Main entry points: :class:`GelMechanics` (static equilibrium at given mu, T
fields), :class:`NewtonResult`, and :func:`splitgel.mechanics.continuation.sweep`
(adaptive temperature / chemical-potential paths) and
:func:`splitgel.mechanics.arclength.arclength_path` (pseudo-arc-length through
folds).  Nothing here imports FiPy.
"""

from .arclength import ArcPoint, arclength_path
from .continuation import ContinuationStopped, sweep
from .gel_mechanics import GelMechanics
from .newton import NewtonResult
from .solvers import available as available_solvers

__all__ = ["GelMechanics", "NewtonResult", "sweep", "arclength_path", "ArcPoint", "ContinuationStopped",
           "available_solvers"]
