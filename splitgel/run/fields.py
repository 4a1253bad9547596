"""How the transport's cell values reach the mechanics' quadrature points.

The finite volumes give one mu (and T) per cell; the gel's stress needs them at the
quadrature points.  ``solver.field_transfer = "constant"`` takes the cell value
everywhere in the element (first order at the bath: an element beside the bath sees its
own mean, which lags the bath value until the whole cell has equilibrated, so surface
stretches reach their final values about h^2/D late).  ``"linear"`` takes the limited
least-squares reconstruction of :mod:`splitgel.mesh.reconstruct`, with the bath value on
bath faces, and keeps each element's quadrature mean equal to its cell value, so the
solvent balance and its capacity are unchanged.  ``"quadratic"`` (the default) adds a
quadratic part where it stays inside the local range (:mod:`splitgel.mesh.quadratic`):
the same means, 40-50 % less error in the face stretch of the cubes, and a smooth map
for the coupled Newton.

:class:`FieldTransfer` wraps a mechanics object as the coupling's MechanicsPort; all
else is passed through.
"""

from __future__ import annotations

import numpy as np

from ..mesh.quadratic import QuadraticReconstruction
from ..mesh.reconstruct import QuadratureReconstruction, cell_to_points


class FieldTransfer:
    """A mechanics whose ``solve`` and ``cell_fields`` take cell values of mu and T.

    Parameters
    ----------
    mech : GelMechanics
    bath_faces : list of str
    mu_bath, T_bath : float
        The boundary values on the bath faces.
    T_range : (float, float), optional
        The temperature's physical range ``(lo, hi)`` (between its initial and bath
        values), which its reconstruction keeps to (maximum principle); None: only the
        neighbour ranges.
    order : {"linear", "quadratic"}
        The reconstruction (``solver.field_transfer``).
    """

    def __init__(self, mech, bath_faces, mu_bath, T_bath, T_range=None, order="linear"):
        self.mech = mech
        mesh = mech.mesh
        facets = [np.asarray(mesh.boundaries[b]) for b in bath_faces if b in (mesh.boundaries or {})]
        fixed = np.concatenate(facets) if facets else np.zeros(0, dtype=np.int64)
        xq = np.asarray(mech.sbasis.global_coordinates())  # (dim, nel, nqp)
        kind = {"linear": QuadratureReconstruction, "quadratic": QuadraticReconstruction}[order]
        self.recon = kind(mesh, xq, mech.sbasis.dx, fixed)
        self.mu_bath, self.T_bath = float(mu_bath), float(T_bath)
        self.T_range = T_range
        #: the bath acts from t = 0+ on: the t = 0 state is the mesh state, solved with
        #: cell values (the runner switches this on once that state is made)
        self.bath_acts = False

    def _at_points(self, v, v_b, bounds=None):
        v = np.asarray(v, float)
        if not self.bath_acts or v.ndim == 0 or (np.ptp(v) == 0.0 and v[0] == v_b):
            return v  # nothing to reconstruct
        return self.recon.values(v, v_b, bounds)

    def _T(self, T):
        return self._at_points(T, self.T_bath, self.T_range)

    def solve(self, mu, T, u0, looseness=1.0):
        return self.mech.solve(self._at_points(mu, self.mu_bath), self._T(T), u0,
                               looseness=looseness)

    def residual(self, u, mu, T):
        """The residual at the fields the solve uses (for the branch switch's descent)."""
        return self.mech.residual(u, self._at_points(mu, self.mu_bath), self._T(T))

    def energy(self, u, mu, T):
        """The energy at the fields the solve uses (for the branch switch's descent)."""
        return self.mech.energy(u, self._at_points(mu, self.mu_bath), self._T(T))

    def tangent(self, u, mu, T):
        """The drained tangent at the fields the solve used (the stability monitor's operator)."""
        return self.mech.tangent(u, self._at_points(mu, self.mu_bath), self._T(T))

    def solve_coupled(self, mu0, T, u0, balance, looseness=1.0):
        """Displacement and cell mu together, mu reconstructed at the quadrature points
        (:func:`splitgel.mechanics.coupled.solve_coupled`)."""
        from ..mechanics.coupled import solve_coupled

        return solve_coupled(self.mech, _Reconstructed(self), mu0, self._T(T), u0,
                             balance, looseness)

    def restore_factorization(self, kept, balance):
        """Rebuild the coupled factorisation a checkpoint describes, mu reconstructed as in
        :meth:`solve_coupled` (``kept["T"]`` is already at the quadrature points)."""
        from ..mechanics.coupled import restore_factorization

        restore_factorization(self.mech, _Reconstructed(self), kept, kept["T"], balance)

    def cell_fields(self, u, mu, T):
        return self.mech.cell_fields(u, self._at_points(mu, self.mu_bath), self._T(T))

    def __getattr__(self, name):
        return getattr(self.mech, name)


class _Reconstructed:
    """The transfer's map of cell mu to quadrature points, and its derivative (a ``PointValues``)."""

    def __init__(self, transfer: FieldTransfer):
        self.t = transfer
        mech = transfer.mech
        # before the bath acts the values are the cell values themselves
        self._constant = None if transfer.bath_acts else cell_to_points(mech.nel, mech.nqp)

    def values(self, mu):
        return self.t._at_points(mu, self.t.mu_bath)

    def jacobian(self, mu):
        if self._constant is not None:
            return self._constant
        return self.t.recon.jacobian(mu, self.t.mu_bath)
