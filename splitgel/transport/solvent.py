"""Solvent transport in the mesh state, fixed-stress form (paper Eqs. 39-44; docs/model.md section 6).

Nondimensional: lengths in mesh units, time ``tbar = D t / L^2``, so

    dJ'/dtbar = Div0( Mbar Grad0 mu ),     Mbar = (J - 1)/J * J' * C'^{-1}

with ``J`` the total swelling (from dry), ``J' = J / J0`` the swelling from the mesh
state and ``C'^{-1}`` the pulled-back inverse right Cauchy-Green tensor, all per cell.

One fixed-stress iteration ``k`` of the step ``n -> n+1`` solves for ``mu^{k+1}``

    (c / J0) (mu^{k+1} - mu^k) / dt + (J'^k - J'^n) / dt + r = Div0( Mbar^k Grad0 mu^{k+1} )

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
from .bridge import MeshView
from .operator import FVOperator, SolveInfo

_log = logging.getLogger(__name__)


@dataclass
class SolventInfo(SolveInfo):
    """:class:`~splitgel.transport.operator.SolveInfo` plus the solvent bookkeeping.

    Attributes
    ----------
    inflow : float
        Net solvent inflow rate through the bath faces, from the operator's face fluxes
        at the new mu (d content / d tbar, mesh-volume units).
    dmu : float
        ``max |mu^{k+1} - mu^k|``: the fixed-stress convergence measure.
    clipped : int
        Cells whose capacity was negative (unstable local relation) and was set to 0.
    """

    inflow: float = float("nan")
    dmu: float = float("nan")
    clipped: int = 0


class SolventTransport:
    """Fixed-stress solvent transport operator on the FiPy view of a scikit-fem mesh.

    Parameters
    ----------
    skmesh : skfem.MeshQuad1 or skfem.MeshHex1
        The mesh in its initial state, with named ``boundaries``.
    bath_faces : str or list of str
        Boundaries in contact with the bath (mu = mu_bath); all others are closed.
    mu_bath : float
        Bath chemical potential (kT), usually 0.
    mu0 : float or ndarray (ncells,)
        Initial chemical potential per cell.
    Jp0 : float or ndarray (ncells,)
        Initial J' (1 in the mesh state); starts the content ledger.
    axisymmetric : bool
        2-D r-z mesh (coordinate 0 = r): volumes and fluxes weighted by 2 pi r.
    solver : str or fipy Solver
        ``"lu"`` (default), ``"pcg"``, ``"gmres"`` (``"pcg:ilu"`` etc.).
    tol : float
        Linear tolerance and tangential-sweep tolerance.
    face_average : {"harmonic", "arithmetic"}
        Cell -> face interpolation of ``Mbar``.
    nonorthogonal : bool
        Non-orthogonal flux correction (see :mod:`splitgel.transport.operator`).
    """

    def __init__(self, skmesh, bath_faces=(), mu_bath=0.0, mu0=0.0, *, Jp0=1.0,
                 axisymmetric=False, solver="lu", tol=1e-12, max_sweeps=50,
                 face_average="harmonic", nonorthogonal=False):
        self.view = MeshView(skmesh, axisymmetric=axisymmetric)
        self.op = FVOperator(self.view, bath_faces, mu_bath, mu0, solver=solver, tol=tol,
                             max_sweeps=max_sweeps, face_average=face_average, name="mu",
                             nonorthogonal=nonorthogonal)
        self.mu_bath = float(mu_bath)
        # The solve is posed for the increment mu^{k+1} - mu^k (zero on the bath): the
        # linear residual is then relative to the step's change, not to c mu / dt, which
        # is what makes the mass balance hold to ~1e-12 of the content change.
        self.inc = FVOperator(self.view, bath_faces, 0.0, 0.0, solver=self.op.solver, tol=tol,
                              max_sweeps=max_sweeps, face_average=face_average, name="dmu",
                              nonorthogonal=nonorthogonal)
        self.mu_old = self.view.cell_values(mu0, "mu0").copy()
        self.Jp_old = self.view.cell_values(Jp0, "Jp0").copy()
        self.content0 = self.content(self.Jp_old)
        #: time integral of the accepted inflow (content units)
        self.inflow_total = 0.0
        self._pending = None

    # -- fields ------------------------------------------------------------------------------
    def forget_factorizations(self):
        """Drop kept factorisations (see :meth:`FVOperator.forget_factorizations`)."""
        self.op.forget_factorizations()
        self.inc.forget_factorizations()

    @property
    def mu(self) -> np.ndarray:
        """Latest mu per cell (the last solve; after :meth:`accept`, the accepted one)."""
        return np.array(self.op.var.value)

    @mu.setter
    def mu(self, value):
        self.op.var.value = self.view.cell_values(value, "mu")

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
    def solve(self, dt, Jp_iter, Jp_old, J, Cinv_p, cap, J0, mu_iter=None, extra_rate=None):
        """One fixed-stress transport solve; returns the new mu per cell.

        Parameters
        ----------
        dt : float
            Step in tbar.
        Jp_iter : ndarray (ncells,)
            The mechanics' actual J' after the current iteration (``J'^k``).
        Jp_old : ndarray (ncells,) or None
            J' of the last accepted step (``J'^n``); None = the one recorded by :meth:`accept`.
        J : ndarray (ncells,)
            Total J of iteration k (for ``Mbar``).
        Cinv_p : ndarray (dim, dim, ncells)
            Element means of ``C'^{-1}`` of iteration k.
        cap : ndarray (ncells,)
            Fixed-stress capacity ``dJ/dmu`` (``law.capacity``); negative values
            (unstable local relation) are clipped to 0 and counted in the info.
        J0 : float or ndarray (ncells,)
            ``det F0`` of the mesh state.
        mu_iter : ndarray (ncells,), optional
            ``mu^k`` the mechanics used; default: the latest mu.
        extra_rate : ndarray (ncells,), optional
            An extra rate of J' per cell not contained in ``Jp_iter`` (method 1 + heat:
            ``(1/J0) dJ/dT dT/dt`` for the part of the temperature change the mechanics
            iterate has not seen yet).  It enters the balance like ``(J'^k - J'^n)/dt``, so
            the ledger balances with the actual J' only if it vanishes at convergence.

        Returns
        -------
        mu : ndarray (ncells,)
        info : SolventInfo
        """
        v = self.view
        if not dt > 0:
            raise InputError(f"dt must be positive, got {dt!r}")
        Jp_iter = v.cell_values(Jp_iter, "Jp_iter")
        Jp_old = self.Jp_old if Jp_old is None else v.cell_values(Jp_old, "Jp_old")
        mu_k = self.mu if mu_iter is None else v.cell_values(mu_iter, "mu_iter").copy()
        cap = v.cell_values(cap, "cap")
        clipped = int(np.count_nonzero(cap < 0))
        cap = np.maximum(cap, 0.0)
        a = cap / v.cell_values(J0, "J0") / dt
        M = self.mobility(J, Jp_iter, Cinv_p)
        div_k = self.op.divergence_integral(M, mu_k) / v.cell_measure
        s = div_k - (Jp_iter - Jp_old) / dt
        if extra_rate is not None:
            s = s - v.cell_values(extra_rate, "extra_rate")
        self.inc.var.value = 0.0
        base = self.inc.solve(M, a, s, where={"operator": "solvent", "dt": dt})
        mu = mu_k + np.asarray(self.inc.var.value)
        self.op.var.value = mu
        info = SolventInfo(**vars(base))
        info.inflow = self.op.inflow(M, mu)
        info.dmu = float(np.max(np.abs(mu - mu_k)))
        info.clipped = clipped
        self._pending = (dt, info.inflow)
        return mu, info

    def boundary_flux(self, mu, J, Jp, Cinv_p) -> float:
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

    # -- bookkeeping -------------------------------------------------------------------------
    def accept(self, Jp_new, dt=None, inflow=None):
        """Commit the step: ``Jp_new`` becomes ``J'^n``, the latest mu becomes ``mu^n``.

        Parameters
        ----------
        Jp_new : ndarray (ncells,)
            The converged J'.
        dt, inflow : float, optional
            Default: those of the last :meth:`solve`; added to :attr:`inflow_total`.
        """
        if dt is None or inflow is None:
            if self._pending is None:
                raise RuntimeError("accept() without a solve() since the last accept")
            dt = self._pending[0] if dt is None else dt
            inflow = self._pending[1] if inflow is None else inflow
        self.inflow_total += float(dt) * float(inflow)
        self.Jp_old = self.view.cell_values(Jp_new, "Jp_new").copy()
        self.mu_old = self.mu
        self._pending = None

    def reject(self):
        """Discard the iterations of the current step: mu returns to the accepted ``mu^n``."""
        self.mu = self.mu_old
        self._pending = None

    def mass_error(self, Jp=None) -> float:
        """``(content(J') - content0 - inflow_total) / content0``; 0 for exact conservation."""
        Jp = self.Jp_old if Jp is None else Jp
        return (self.content(Jp) - self.content0 - self.inflow_total) / self.content0
