"""Solvent transport in the mesh state, fixed-stress form (paper Eqs. 39-44; docs/model.md section 6).

Nondimensional: lengths in mesh units, time ``tbar = D t / L^2``, so

    dJ'/dtbar = Div0( Mbar Grad0 mu ),     Mbar = (J - 1)/J * J' * C'^{-1}

with ``J`` the total swelling (from dry), ``J' = J / J0`` the swelling from the mesh
state and ``C'^{-1}`` the pulled-back inverse right Cauchy-Green tensor, all per cell.

One fixed-stress iteration ``k`` of the step ``n -> n+1`` solves for ``mu^{k+1}``

    (c / J0) (mu^{k+1} - mu^k) / dt + (J'^k - J'^n) / dt + r = Div0( Mbar^k Grad0 mu^{k+1} )

(the engines' transient term, ``TransientTerm`` on the FiPy engine, carries the first
term for the increment ``mu^{k+1} - mu^k`` from an old value of 0)

with ``c = dJ/dmu`` at fixed (Ibar, sigma_m) (the caller's ``law.capacity``), ``J'^k``
the mechanics' actual J' after iteration ``k`` and ``r`` an optional extra rate (e.g.
the thermal term of docs/model.md section 7b, see :meth:`SolventTransport.solve`).  When the loop has
converged (``mu^{k+1} = mu^k``) the discrete balance holds with the actual J':
``content(J'^k) - content(J'^n) = dt * inflow`` to solver tolerance.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, NumericalFailure
from ._fipy import solver_name
from .bridge import MeshView
from .operator import FVOperator, SolveInfo

_log = logging.getLogger(__name__)


@dataclass
class SolventInfo(SolveInfo):
    """The typed result of :meth:`SolventTransport.solve`: :class:`SolveInfo` plus the bookkeeping.

    Attributes
    ----------
    inflow : float
        Net solvent inflow rate through the bath faces, from the operator's face fluxes
        at the new mu (d content / d tbar, mesh-volume units): exactly the boundary term
        of the step's discrete balance.
    dmu : float
        ``max |mu^{k+1} - mu^k|``: the fixed-stress convergence measure.
    clipped : int
        Cells whose capacity was negative (unstable local relation) and was set to 0.
    """

    inflow: float = float("nan")
    dmu: float = float("nan")
    clipped: int = 0


class SolventTransport:
    """Fixed-stress solvent transport on the FiPy view of a scikit-fem mesh (a ``SolventPort``).

    It keeps no fields of its own: every solve gets the old and the iterate's fields
    as arguments (only a factorisation is kept, see :meth:`forget_factorizations`).

    Parameters
    ----------
    skmesh : skfem.MeshQuad1 or skfem.MeshHex1
        The mesh in its initial state, with named ``boundaries``.
    bath_faces : str or list of str
        Boundaries in contact with the bath (mu = mu_bath); all others are closed.
    mu_bath : float
        Bath chemical potential (kT), usually 0.
    J0 : float or ndarray (ncells,)
        ``det F0`` of the mesh state (``J = J0 J'``).
    axisymmetric : bool
        2-D r-z mesh (coordinate 0 = r): volumes and fluxes weighted by 2 pi r.
    engine : {"scipy", "fipy"}
        Who solves the finite-volume system (:mod:`splitgel.transport.operator`).
    solver : str
        ``"lu"`` or ``"gmres-lu"`` (default); ``"pcg"`` is a deprecated name of ``"gmres-lu"``.
    tol : float
        Linear tolerance and tangential-sweep tolerance.
    face_average : {"harmonic", "arithmetic"}
        Cell -> face interpolation of ``Mbar``.
    nonorthogonal : bool
        Non-orthogonal flux correction (see :mod:`splitgel.transport.operator`).
    """

    def __init__(self, skmesh, bath_faces=(), mu_bath=0.0, *, J0=1.0, axisymmetric=False, engine="scipy",
                 solver="gmres-lu", tol=1e-12, max_sweeps=50, face_average="harmonic", nonorthogonal=False):
        self.view = MeshView(skmesh, axisymmetric=axisymmetric)
        self.mu_bath = float(mu_bath)
        self.J0 = self.view.cell_values(J0, "J0").copy()
        # The solve is posed for the increment mu^{k+1} - mu^k (zero on the bath): the
        # linear residual is then relative to the step's change, not to c mu / dt, which
        # is what makes the mass balance hold to ~1e-12 of the content change.
        self.op = FVOperator(self.view, bath_faces, mu_bath, engine=engine, solver=solver_name(solver),
                             tol=tol, max_sweeps=max_sweeps, face_average=face_average, name="mu",
                             nonorthogonal=nonorthogonal)
        self.engine = engine

    def forget_factorizations(self):
        """Drop the kept factorisation: the next solve starts afresh (a step depends on its arguments alone)."""
        self.op.forget_factorizations()

    @property
    def cell_measure(self) -> np.ndarray:
        """Mesh-state cell volumes (2 pi r-weighted in r-z)."""
        return self.view.cell_measure

    def mobility(self, J, Jp, Cinv_p) -> np.ndarray:
        """``Mbar = (J-1)/J * J' * C'^{-1}`` per cell, shape (dim, dim, ncells).

        Parameters
        ----------
        J, Jp : ndarray (ncells,)
        Cinv_p : ndarray (dim, dim, ncells), (ncells,) or scalar (isotropic)
        """
        v = self.view
        J = v.cell_values(J, "J")
        Jp = v.cell_values(Jp, "Jp")
        if np.any(J <= 1.0):
            raise NumericalFailure("solvent transport: J <= 1 (dry or worse) in some cell",
                                   where={"cell": int(np.argmin(J)), "J": float(J.min())})
        return v.cell_tensor(Cinv_p, "Cinv_p") * ((J - 1.0) / J * Jp)[None, None, :]

    def content(self, Jp) -> float:
        """Solvent-plus-network volume ``sum(cell_measure * J')`` (current volume)."""
        return float(np.dot(self.view.cell_measure, self.view.cell_values(Jp, "Jp")))

    # -- the fixed-stress iteration ----------------------------------------------------------
    def solve(self, dt, mu_iter, Jp_iter, Jp_old, J, Cinv_p, cap, extra_rate=None):
        """One fixed-stress transport solve; returns the new mu per cell.

        Parameters
        ----------
        dt : float
            Step in tbar.
        mu_iter : ndarray (ncells,)
            ``mu^k``, the mu the mechanics of iteration k stands at.
        Jp_iter : ndarray (ncells,)
            The mechanics' actual J' after iteration k (``J'^k``).
        Jp_old : ndarray (ncells,)
            J' of the last accepted step (``J'^n``).
        J : ndarray (ncells,)
            Total J of iteration k (for ``Mbar``).
        Cinv_p : ndarray (dim, dim, ncells)
            Element means of ``C'^{-1}`` of iteration k.
        cap : ndarray (ncells,)
            Fixed-stress capacity ``dJ/dmu`` (``law.capacity``); negative values
            (unstable local relation) are clipped to 0 and counted in the result.
        extra_rate : ndarray (ncells,), optional
            An extra rate of J' per cell not contained in ``Jp_iter`` (method 1 + heat:
            ``(1/J0) dJ/dT dT/dt`` for the part of the temperature change the mechanics
            iterate has not seen yet; BDF2's history rate).  It enters the balance like
            ``(J'^k - J'^n)/dt``, so the ledger balances with the actual J' only if it
            vanishes at convergence.

        Returns
        -------
        mu : ndarray (ncells,)
        info : SolventInfo
        """
        v = self.view
        if not dt > 0:
            raise InputError(f"dt must be positive, got {dt!r}")
        Jp_iter = v.cell_values(Jp_iter, "Jp_iter")
        Jp_old = v.cell_values(Jp_old, "Jp_old")
        mu_k = v.cell_values(mu_iter, "mu_iter").copy()
        cap = v.cell_values(cap, "cap")
        clipped = int(np.count_nonzero(cap < 0))
        cap = np.maximum(cap, 0.0)
        M = self.mobility(J, Jp_iter, Cinv_p)
        div_k = self.op.divergence_integral(M, mu_k) / v.cell_measure
        s = div_k - (Jp_iter - Jp_old) / dt
        if extra_rate is not None:
            s = s - v.cell_values(extra_rate, "extra_rate")
        # (c/J0) (dmu - 0)/dt - Div(M Grad dmu) = s, dmu = 0 on the bath
        dmu, base = self.op.solve(M, 0.0, s, boundary=0.0, capacity=cap / self.J0, dt=dt, u_old=0.0,
                                  where={"operator": "solvent", "dt": dt})
        mu = mu_k + dmu
        info = SolventInfo(**vars(base))
        info.inflow = self.op.inflow(M, mu)
        info.dmu = float(np.max(np.abs(dmu)))
        info.clipped = clipped
        return mu, info

    # -- the balance as one residual (the coupled Newton, time.coupling = "monolithic") ------
    def balance(self, dt, mu, Jp, Jp_old, J, Cinv_p, rate=None) -> np.ndarray:
        """The step's discrete balance per cell, integrated: zero at the coupled solution.

        ``V (J' - J'^n)/dt + V r - int Div0(Mbar Grad0 mu)``, with the mobility at the
        given fields and mu = mu_bath on the bath faces: the equation a converged
        fixed-stress iteration satisfies, in content per tbar.

        Parameters
        ----------
        dt : float
        mu, Jp, Jp_old, J : ndarray (ncells,)
        Cinv_p : ndarray (dim, dim, ncells)
        rate : ndarray (ncells,), optional
            Known rates of J' (BDF2's history, the ledger's carried defect).

        Returns
        -------
        ndarray (ncells,)
        """
        v = self.view
        M = self.mobility(J, Jp, Cinv_p)
        storage = (v.cell_values(Jp, "Jp") - v.cell_values(Jp_old, "Jp_old")) / dt
        if rate is not None:
            storage = storage + v.cell_values(rate, "rate")
        return v.cell_measure * storage - self.op.divergence_integral(M, v.cell_values(mu, "mu"))

    def balance_jacobian(self, J, Jp, Cinv_p):
        """``d balance / d mu`` at the given (frozen) mobility: the diffusion matrix (CSC)."""
        return self.op.diffusion_matrix(self.mobility(J, Jp, Cinv_p))

    def inflow(self, mu, J, Jp, Cinv_p) -> float:
        """Net solvent inflow rate through the bath faces for the given fields.

        Computed from the discrete operator's face fluxes (two-point + tangential), so it
        is exactly the boundary term of the discrete balance.

        Parameters
        ----------
        mu, J, Jp : ndarray (ncells,)
        Cinv_p : ndarray (dim, dim, ncells)

        Returns
        -------
        float
            d content / d tbar through the bath (positive = swelling).
        """
        return self.op.inflow(self.mobility(J, Jp, Cinv_p), mu)

    def face_flux(self, mu, J, Jp, Cinv_p) -> np.ndarray:
        """Solvent flux out of each face (nfaces,), a -> b orientation (outward on the boundary)."""
        return self.op.face_flux(self.mobility(J, Jp, Cinv_p), mu)
