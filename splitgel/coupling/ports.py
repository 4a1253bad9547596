"""The small interface through which the coupling drives mechanics and transport.

The driver sees only these protocols.  Mechanics (scikit-fem) and transport
(FiPy) implement them in their own packages; neither knows the other.  All fields
are numpy arrays over cells (= elements), shape ``(ncells,)`` or, for the
pulled-back metric, ``(dim, dim, ncells)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np


class MechanicsSolution(Protocol):
    """What a mechanics solve returns (:class:`splitgel.mechanics.newton.NewtonResult` is one)."""

    u: np.ndarray
    converged: bool
    iterations: int
    message: str
    #: on failure, where: ``{"element" or "cell": index, ...}`` if known, else empty
    where: dict
    time_assembly: float
    time_solve: float


@dataclass
class Equilibrium:
    """A plain :class:`MechanicsSolution` (for stand-ins such as :class:`FrozenMechanics`)."""

    u: np.ndarray
    converged: bool = True
    iterations: int = 0
    message: str = ""
    where: dict = field(default_factory=dict)
    time_assembly: float = 0.0
    time_solve: float = 0.0


class CellBalance(Protocol):
    """The step's solvent balance as the coupled solve sees it (built by the driver)."""

    #: the step (its effective size, tbar)
    dt: float
    #: ``d balance / d J'`` per cell: cell volume / dt
    storage: np.ndarray
    #: tolerance of the balance in J' units
    tol: float

    def residual(self, fields: dict, mu: np.ndarray) -> np.ndarray:
        """The balance per cell at the mechanics' cell means (``J, Jp, Cinv_p``) and ``mu``."""

    def jacobian(self, fields: dict, mu: np.ndarray):
        """Its derivative in ``mu`` at frozen coefficients (sparse, ncells x ncells)."""


class MechanicsPort(Protocol):
    """Quasi-static equilibrium at given cell fields mu and T.

    Optional (the driver asks with ``hasattr``): ``kept_factorization()``, where the kept
    coupled factorisation was taken (a dict of arrays and scalars, or None), with
    ``restore_factorization(kept, balance)`` to rebuild it on resume and
    ``forget_factorizations(keep_coupled=True)`` to keep it at a checkpoint step; and
    ``viscous(u_ref, rate)``, a dashpot ``rate d (u - u_ref)`` beside the gel for the solves of
    one step (``viscous(None)`` switches it off; ``time.viscosity``).
    """

    #: True for a stand-in that does not move (no mechanics in the scene): nothing to iterate with
    frozen: bool
    #: its linear solves are direct factorisations ("auto" coupling takes the coupled Newton only then)
    factorizes: bool

    def solve(self, mu: np.ndarray, T: np.ndarray, u0: np.ndarray, looseness: float = 1.0) -> MechanicsSolution:
        """The equilibrium from ``u0``; ``looseness`` >= 1 scales the tolerances (an inexact
        solve).  Never raises for numerical trouble: ``converged = False`` says it."""

    def cell_fields(self, u: np.ndarray, mu: np.ndarray, T: np.ndarray) -> dict:
        """``J, Jp, Ibar, sigma_m`` (ncells,) and ``Cinv_p`` (dim, dim, ncells)."""

    def solve_coupled(self, mu0: np.ndarray, T: np.ndarray, u0: np.ndarray, balance: CellBalance,
                      looseness: float = 1.0) -> tuple[MechanicsSolution, np.ndarray]:
        """Displacement and cell mu together, from ``(u0, mu0)``, with the solvent ``balance``
        (``time.coupling = "monolithic"``; not called on a ``frozen`` stand-in).  Never raises for
        numerical trouble: ``converged = False`` says it."""

    def forget_factorizations(self) -> None:
        """Drop whatever is kept between solves (the next solve depends on its arguments alone)."""


class SolveResult(Protocol):
    """What every transport solve reports (attributes, typed; the callee fills no dict)."""

    sweeps: int
    residual: float
    linear_iterations: int
    wall_time_s: float


class SolventResult(SolveResult, Protocol):
    """The result of :meth:`SolventPort.solve`."""

    #: net inflow rate through the bath faces at the new mu, from the solve's own face
    #: fluxes: exactly the boundary term of the step's discrete balance (content per tbar);
    #: None if the solver does not report it (the driver then asks :meth:`SolventPort.inflow`
    #: at this solve's solution and coefficients, which is the same)
    inflow: float | None
    #: ``max |mu^{k+1} - mu^k|``
    dmu: float


class HeatResult(SolveResult, Protocol):
    """The result of :meth:`HeatPort.solve`."""

    #: heat inflow rate through the bath faces at the new T
    inflow: float
    #: nonlinear (k_s(T)) iterations of the step
    picard: int


class SolventPort(Protocol):
    """Fixed-stress solve of the solvent mass balance for mu (time in tbar).

    An implementation keeps no fields of its own: the old and iterate fields are
    arguments, so a step depends on its arguments alone.
    """

    def solve(self, dt: float, mu_iter: np.ndarray, Jp_iter: np.ndarray, Jp_old: np.ndarray,
              J: np.ndarray, Cinv_p: np.ndarray, cap: np.ndarray,
              extra_rate: np.ndarray | None) -> tuple[np.ndarray, SolventResult]:
        """mu of the next iterate, and the solve's result."""

    #: mesh-state cell volumes (2 pi r-weighted in r-z)
    cell_measure: np.ndarray
    #: who solves the finite-volume system: "scipy" or "fipy" (the coupled Newton bypasses FiPy)
    engine: str

    def balance(self, dt: float, mu: np.ndarray, Jp: np.ndarray, Jp_old: np.ndarray, J: np.ndarray,
                Cinv_p: np.ndarray, rate: np.ndarray | None = None) -> np.ndarray:
        """The step's discrete balance per cell, integrated (zero at the coupled solution)."""

    def balance_jacobian(self, J: np.ndarray, Jp: np.ndarray, Cinv_p: np.ndarray):
        """``d balance / d mu`` at frozen mobility (sparse)."""

    def content(self, Jp: np.ndarray) -> float:
        """Solvent content: sum over cells of mesh volume times J'."""

    def inflow(self, mu: np.ndarray, J: np.ndarray, Jp: np.ndarray, Cinv_p: np.ndarray) -> float:
        """Net inflow rate through the bath faces (content per tbar)."""

    def forget_factorizations(self) -> None:
        """Drop any kept factorisation (the driver calls it at checkpoint steps and after a failed step)."""


class HeatPort(Protocol):
    """Implicit heat step (time in tbar), from the given old temperature."""

    def solve(self, dt: float, T_old: np.ndarray, J: np.ndarray, Jp: np.ndarray,
              Cinv_p: np.ndarray) -> tuple[np.ndarray, HeatResult]:
        """T at the end of the step, and the solve's result."""

    def forget_factorizations(self) -> None:
        """Drop any kept factorisation (the driver calls it at checkpoint steps and after a failed step)."""


class FrozenMechanics:
    """Stand-in for a scene without mechanics: the gel stays in its mesh state."""

    frozen = True
    factorizes = False

    def __init__(self, ncells: int, dim: int, J0: float, Ibar0: float):
        self.ncells, self.dim, self.J0, self.Ibar0 = ncells, dim, J0, Ibar0

    def solve(self, mu, T, u0, looseness=1.0) -> Equilibrium:
        return Equilibrium(u=u0)

    def forget_factorizations(self) -> None:
        pass

    def cell_fields(self, u, mu, T):
        n = self.ncells
        return {"J": np.full(n, self.J0), "Jp": np.ones(n), "Ibar": np.full(n, self.Ibar0),
                "sigma_m": np.zeros(n), "Cinv_p": np.broadcast_to(np.eye(self.dim)[:, :, None],
                                                                   (self.dim, self.dim, n)).copy()}
