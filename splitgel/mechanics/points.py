"""Point values of the finite-element solution: displacement, J and von Mises stress.

The deformation gradient of a C0 element is discontinuous across element faces, so a
point on an element boundary (a probe at a corner, on an edge or on a face) gets the
mean over the elements whose closure holds it.  Each (point, element) pair is a
one-point quadrature rule at the point's reference coordinates, evaluated with the same
gradient operator (and so the same plane-strain and hoop terms) as the assembly.
"""

from __future__ import annotations

import numpy as np
import skfem

from ..errors import InputError
from ..material import law
from ..mesh.locate import elements_holding
from .kinematics import deformation_gradient, operator


class PointEvaluator:
    """Displacement, J and von Mises stress at fixed points (mesh coordinates).

    Parameters
    ----------
    mech : GelMechanics
    points : array_like (npoints, dim)

    Raises
    ------
    InputError
        A point outside every element.
    """

    def __init__(self, mech, points):
        self.mech = mech
        pts = np.asarray(points, dtype=float).reshape(-1, mech.dim)
        self.npoints = len(pts)
        self._pairs = []  # (point index, element, operator, dofs, f0)
        size = float(np.ptp(mech.mesh.p, axis=1).max())
        for i, x in enumerate(pts):
            held = elements_holding(mech.mesh, x, nearest=True)
            if not held:
                raise InputError(f"point {x.tolist()} lies in no element of the mesh")
            for e, X in held:
                if mech.kind == "axisymmetric" and x[0] <= 1e-12 * size:
                    # on the axis the hoop stretch u_r/R is the limit du_r/dR: evaluate just off it,
                    # moving towards the element's centre (which reference axis maps to r depends on
                    # the element's orientation; a quad's centre is (1/2, 1/2), a triangle's (1/3, 1/3))
                    centre = np.full_like(X, 0.5 if mech.mesh.t.shape[0] == 4 else 1.0 / 3.0)
                    X = X + 1e-7 * (centre - X)
                basis = skfem.CellBasis(mech.mesh, mech.element, elements=np.array([e]),
                                        quadrature=(X[:, None], np.ones(1)))
                op, _ = operator(basis, mech.kind)
                self._pairs.append((i, e, op, mech.gdofs[e], mech.f0[:, e:e + 1, :], basis))
        self._count = np.bincount([p[0] for p in self._pairs], minlength=self.npoints).astype(float)

    def _F(self, u):
        """Full F (3, 3) of every (point, element) pair."""
        out = []
        for _, _, op, dofs, f0, _ in self._pairs:
            Gu = op.grad(u[dofs][None, :])
            F, _ = deformation_gradient(Gu, self.mech.pairs, f0)
            out.append(F[:, :, 0, 0])
        return np.stack(out, axis=-1)  # (3, 3, npairs)

    def _mean(self, values):
        idx = np.array([p[0] for p in self._pairs])
        return np.bincount(idx, weights=values, minlength=self.npoints) / self._count

    def displacement(self, u) -> np.ndarray:
        """Displacement at the points, shape (npoints, dim)."""
        dim = self.mech.dim
        out = np.zeros((self.npoints, dim))
        for i, _, _, dofs, _, basis in self._pairs:
            ue = u[dofs].reshape(-1, dim)
            phi = np.array([np.asarray(basis.basis[a][0])[0, 0] for a in range(ue.shape[0])])
            out[i] = phi @ ue  # continuous: every element gives the same value
        return out

    def J(self, u) -> np.ndarray:
        """J (from dry) at the points: the mean over the elements sharing each point."""
        return self._mean(law.det(self._F(u)))

    def von_mises(self, u, mu, T) -> np.ndarray:
        """Von Mises stress of the full Cauchy stress (kT/nu, sigma_33 included) at the points.

        Parameters
        ----------
        mu, T : ndarray (npoints,)
            The transport fields at the points.

        Returns
        -------
        ndarray (npoints,)
            NaN where an element's field at the point is drier than dry (J <= 1: the mixing
            law is not defined there), which a vertex extrapolated from an element folding at
            an instability can be while its quadrature points are not.
        """
        idx = np.array([p[0] for p in self._pairs])
        F = self._F(u)
        with np.errstate(invalid="ignore", divide="ignore"):
            vm = law.von_mises(F, np.asarray(mu, float)[idx], np.asarray(T, float)[idx], self.mech.gel)
        return self._mean(np.where(law.det(F) > 1.0, vm, np.nan))
