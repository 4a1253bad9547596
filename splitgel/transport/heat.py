"""Heat conduction in the mesh state (method 2, paper Eqs. 45-46 and 61-63; docs/model.md section 7).

Physical form, pulled back to the mesh state:
``J' rho_m c_m dT/dt = Div0( J' k_m C'^{-1} Grad0 T )``.  With mesh coordinates
``X = L Xbar`` and ``t = L^2 tbar / D`` (D the gel's solvent diffusivity) both sides
carry ``1/L^2``, which cancels:

    J' rho_m c_m dT/dtbar = Div0( J' (k_m / D) C'^{-1} Grad0 T )   (lengths in mesh units)

so the physical length never enters; ``k_m / (rho_m c_m D)`` is the ratio of thermal to
solvent diffusivity (about 12 for water-swollen PNIPAM with D = 1.2e-8 m^2/s).
``phi = 1/J``; ``k_m`` depends on T through the solvent's ``k_s(T)``: each step is
swept (Picard) until ``max |dT|`` is below ``tol`` (relative to max |T|).

Implicit Euler with the capacity at the new state, ``C^{n+1} (T^{n+1} - T^n) / dt``;
two-point fluxes make this an M-matrix on orthogonal meshes, so T stays within the
bounds of T^n and T_bath for any step size (with an isotropic or grid-aligned
C'^{-1}; the explicit tangential part of a sheared tensor is not sign-preserving).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, NumericalFailure
from ..material.thermal import WATER_AND_PNIPAM, ThermalPhases
from ._fipy import solver_name
from .bridge import MeshView
from .operator import FVOperator, SolveInfo

_log = logging.getLogger(__name__)


@dataclass
class HeatInfo(SolveInfo):
    """The typed result of :meth:`HeatTransport.solve`: :class:`SolveInfo` of the last Picard iteration, plus the loop.

    Attributes
    ----------
    picard : int
        Nonlinear (k_s(T)) iterations of the step.
    dT : float
        Max change of T in the last Picard iteration (K).
    inflow : float
        Heat inflow rate through the bath faces at the new T, in
        ``J/m^3 K`` x mesh volume per tbar (i.e. d/dtbar of sum(V J' rho c T)).
    """

    picard: int = 0
    dT: float = float("nan")
    inflow: float = float("nan")


class HeatTransport:
    """Implicit-Euler heat conduction on the FiPy view of a scikit-fem mesh (a ``HeatPort``).

    It keeps no fields of its own: :meth:`solve` gets the old temperature as an argument
    and its Picard loop starts from it, so a step depends on its arguments alone.

    Parameters
    ----------
    skmesh : skfem.MeshQuad1 or skfem.MeshHex1
    gel_D : float
        The gel's solvent diffusivity D (m^2/s) that defines tbar.
    phases : ThermalPhases
    bath_faces : str or list of str
        Boundaries held at ``T_bath``; all others insulated.
    T_bath : float
    axisymmetric : bool
    engine : {"scipy", "fipy"}
        Who solves the finite-volume system (:mod:`splitgel.transport.operator`).
    solver : str
        ``"lu"`` or ``"gmres-lu"`` (default); ``"pcg"`` is a deprecated name of ``"gmres-lu"``.
    tol : float
        Linear tolerance; Picard and sweep tolerance relative to max |T|.
    max_picard : int
    face_average : {"harmonic", "arithmetic"}
    nonorthogonal : bool
        Non-orthogonal flux correction (see :mod:`splitgel.transport.operator`).
    """

    def __init__(self, skmesh, gel_D, phases: ThermalPhases = WATER_AND_PNIPAM, bath_faces=(), T_bath=283.0, *,
                 axisymmetric=False, engine="scipy", solver="gmres-lu", tol=1e-12, max_picard=30, max_sweeps=50,
                 face_average="harmonic", nonorthogonal=False):
        if not (gel_D > 0 and np.isfinite(gel_D)):
            raise InputError(f"gel_D must be a positive diffusivity in m^2/s, got {gel_D!r}")
        self.view = MeshView(skmesh, axisymmetric=axisymmetric)
        self.D = float(gel_D)
        self.phases = phases
        self.tol = float(tol)
        self.max_picard = int(max_picard)
        self.T_bath = float(T_bath)
        self.op = FVOperator(self.view, bath_faces, T_bath, engine=engine, solver=solver_name(solver), tol=tol,
                             max_sweeps=max_sweeps, face_average=face_average, name="T",
                             nonorthogonal=nonorthogonal)
        self.engine = engine

    def forget_factorizations(self):
        """Drop the kept factorisation: the next solve starts afresh."""
        self.op.forget_factorizations()

    def capacity(self, J, Jp) -> np.ndarray:
        """``J' rho_m c_m`` per cell (J/(m^3 K) per mesh volume)."""
        v = self.view
        return v.cell_values(Jp, "Jp") * self.phases.volumetric_heat_capacity(1.0 / v.cell_values(J, "J"))

    def conductivity_tensor(self, J, Jp, Cinv_p, T) -> np.ndarray:
        """``J' (k_m / D) C'^{-1}`` per cell, shape (dim, dim, ncells)."""
        v = self.view
        k = self.phases.conductivity(1.0 / v.cell_values(J, "J"), v.cell_values(T, "T"))
        return v.cell_tensor(Cinv_p, "Cinv_p") * (v.cell_values(Jp, "Jp") * k / self.D)[None, None, :]

    def solve(self, dt, T_old, J, Jp, Cinv_p):
        """One implicit step of ``dt`` (tbar) from ``T_old``; its Picard loop starts at ``T_old``.

        Parameters
        ----------
        dt : float
        T_old : float or ndarray (ncells,)
            The temperature the step starts from (BDF2: the driver's extrapolated start).
        J, Jp : ndarray (ncells,)
            Total J and J' = J/J0 at the new time level (the mechanics' current iterate).
        Cinv_p : ndarray (dim, dim, ncells), (ncells,) or scalar
            Element means of C'^{-1}.

        Returns
        -------
        T : ndarray (ncells,)
        info : HeatInfo
        """
        if not dt > 0:
            raise InputError(f"dt must be positive, got {dt!r}")
        t0 = time.perf_counter()
        v = self.view
        J = v.cell_values(J, "J")
        if np.any(J <= 1.0):
            raise NumericalFailure("heat transport: J <= 1 in some cell",
                                   where={"cell": int(np.argmin(J)), "J": float(J.min())})
        T_old = v.cell_values(T_old, "T_old").copy()
        C = self.capacity(J, Jp)
        info = HeatInfo()
        T_it = T_old
        for p in range(self.max_picard):
            K = self.conductivity_tensor(J, Jp, Cinv_p, T_it)
            T_new, base = self.op.solve(K, capacity=C, dt=dt, u_old=T_old, u0=T_it,
                                        where={"operator": "heat", "dt": dt, "picard": p + 1})
            info.dT = float(np.max(np.abs(T_new - T_it)))
            T_it = T_new
            if info.dT <= self.tol * max(1.0, float(np.max(np.abs(T_new)))) * 10:
                break
        else:
            _log.warning("heat: Picard stopped after %d iterations, max dT %.3e K", p + 1, info.dT)
        for key, val in vars(base).items():
            setattr(info, key, val)
        info.picard = p + 1
        info.inflow = self.op.inflow(K, T_it)
        info.wall_time_s = time.perf_counter() - t0
        return T_it, info

    def energy(self, J, Jp, T) -> float:
        """``sum(cell_measure * J' rho_m c_m T)`` (J per metre^3 of mesh-unit volume)."""
        return float(np.dot(self.view.cell_measure, self.capacity(J, Jp) * self.view.cell_values(T, "T")))
