"""Finite-element mechanics of the gel (scikit-fem, total Lagrangian).

Main entry points: :class:`GelMechanics` (static equilibrium at given mu, T
fields), :class:`NewtonResult`, and :func:`splitgel.mechanics.continuation.sweep`
(adaptive temperature / chemical-potential paths).  Nothing here imports FiPy.
"""

from .continuation import ContinuationStopped, sweep
from .gel_mechanics import GelMechanics
from .newton import NewtonResult
from .solvers import available as available_solvers

__all__ = ["GelMechanics", "NewtonResult", "sweep", "ContinuationStopped", "available_solvers"]
