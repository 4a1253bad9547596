"""Probe histories: point values at named points, not the values of the cells holding them.

* stretch ``J^(1/3)``, displacement and von Mises stress from the finite-element
  solution at the point (the mean over the elements sharing it, see
  :mod:`splitgel.mechanics.points`);
* mu and T from the least-squares linear reconstruction of the cell values, with the
  bath value on bath faces (:mod:`splitgel.mesh.reconstruct`).

Column names: ``<probe>.stretch``, ``.T`` / ``.mu`` (the transport fields solved),
``.ux .uy .uz`` (r-z meshes: ``.ur .uz``) and ``.mises`` (kT/nu, of the full Cauchy
stress: sigma_33 included in plane strain and axisymmetry).
"""

from __future__ import annotations

import logging

import numpy as np

from ..mesh.reconstruct import PointReconstruction

log = logging.getLogger(__name__)


class Probes:
    """Point values of a run's state at its named probes.

    Parameters
    ----------
    points : dict of name -> ndarray (dim,)
    mesh : skfem.Mesh
    mech : GelMechanics or None
        None for scenes without mechanics (the gel stays in its mesh state ``J0``).
    bath_faces : list of str
        Boundaries held at the bath values.
    kind : str
        ``"3d"``, ``"plane_strain"`` or ``"axisymmetric"`` (names the displacement columns).
    J0 : float
        ``det F0`` (for scenes without mechanics).
    T_range : (float, float), optional
        The temperature's physical range ``(lo, hi)``, which its point values keep to.
    """

    def __init__(self, points: dict, mesh, mech, bath_faces=(), kind="3d", J0=1.0, T_range=None):
        from ..mechanics.points import PointEvaluator

        self.names = list(points)
        self.T_range = T_range
        self._warned = set()  # probes whose inverted map was reported
        self.J0 = float(J0)
        if not self.names:
            self.mech_at = self.cells_at = None
            return
        xs = np.array([points[n] for n in self.names])
        facets = [np.asarray(mesh.boundaries[b]) for b in bath_faces if b in (mesh.boundaries or {})]
        fixed = np.concatenate(facets) if facets else np.zeros(0, dtype=np.int64)
        self.cells_at = PointReconstruction(mesh, xs, fixed)
        self.mech_at = PointEvaluator(mech, xs) if mech is not None else None
        dim = mesh.p.shape[0]
        self.u_names = ("ur", "uz") if kind == "axisymmetric" else ("ux", "uy", "uz")[:dim]

    def values(self, u, mu, T, mu_bath=0.0, T_bath=None, with_mu=True, with_T=True) -> dict:
        """``{probe: {quantity: value}}`` for the state ``(u, mu, T)`` (cell fields mu, T)."""
        if not self.names:
            return {}
        mu_p = self.cells_at.values(mu, mu_bath) if np.ndim(mu) else np.full(len(self.names), float(mu))
        T_b = T_bath if T_bath is not None else float(np.mean(T))
        T_p = self.cells_at.values(T, T_b, self.T_range) if np.ndim(T) else np.full(len(self.names), float(T))
        out = {n: {} for n in self.names}
        if self.mech_at is not None:
            J = self.mech_at.J(u)
            disp = self.mech_at.displacement(u)
            mises = self.mech_at.von_mises(u, mu_p, T_p)
        else:
            J = np.full(len(self.names), self.J0)
            disp, mises = None, None
        for i, n in enumerate(self.names):
            row = out[n]
            # J <= 0 at a point: the map is inverted there (a penalty contact lets a crease tip overlap
            # by a little); the stretch is then not defined and its cell stays empty
            row["stretch"] = float(J[i]) ** (1.0 / 3.0) if J[i] > 0 else None
            if J[i] <= 0 and n not in self._warned:
                self._warned.add(n)
                log.warning("probe %s: J = %.3g <= 0 (the element map is inverted there); its stretch is left "
                            "empty where this holds", n, float(J[i]))
            row["J"] = float(J[i])
            if with_T:
                row["T"] = float(T_p[i])
            if with_mu:
                row["mu"] = float(mu_p[i])
            if disp is not None:
                for c, name in enumerate(self.u_names):
                    row[name] = float(disp[i, c])
                # the stress is not defined where the point's J <= 1 (an extrapolated vertex of an
                # element folding at an instability): left empty there, as the stretch is
                row["mises"] = float(mises[i]) if J[i] > 1.0 and np.isfinite(mises[i]) else None
                if row["mises"] is None and (n, "mises") not in self._warned:
                    self._warned.add((n, "mises"))
                    log.warning("probe %s: J = %.3g at the point, where the stress is not defined; its mises "
                                "is left empty where this holds", n, float(J[i]))
        return out

    @staticmethod
    def columns(values: dict) -> dict:
        """History columns ``<probe>.<quantity>`` (J left out: the stretch carries it)."""
        return {f"{n}.{q}": v for n, row in values.items() for q, v in row.items() if q != "J"}
