"""Field frames for ParaView: displacement (points) and cell fields, from any runner."""

from __future__ import annotations

import numpy as np

from .xdmf import XdmfSeries, meshio_cells


def log_strain(mech, u) -> np.ndarray:
    """Cell means of the Lagrangian logarithmic (Hencky) strain relative to the mesh state.

    ``E = ln(U') = 1/2 ln(F'^T F')`` with ``F' = F F0^{-1}`` the deformation from the
    initial mesh state, at every quadrature point (full 3 x 3: plane strain has
    ``E_33 = 0``), averaged over each cell with the integration weights.

    Returns
    -------
    ndarray (nel, 9)
        Row-major 3 x 3 tensors (``[:, 0]`` is ``E_xx``, the lateral strain of a layer).
    """
    _, Fp = mech.kinematics(u)
    C = np.einsum("kI...,kJ...->...IJ", Fp, Fp)  # (nel, nqp, 3, 3)
    lam, vec = np.linalg.eigh(C)
    E = np.einsum("...ik,...k,...jk->...ij", vec, 0.5 * np.log(lam), vec)
    w = mech.dx[:, :, None, None]
    return ((E * w).sum(axis=1) / w.sum(axis=1)).reshape(-1, 9)


class FieldWriter:
    """Writes ``fields.xdmf`` frames: displacement, J, mu, T, mean stress, von Mises, log strain."""

    def __init__(self, rd, mesh, mech=None, keep_frames=None):
        pts, cells, ctype = meshio_cells(mesh)
        self.mech = mech
        self.npoints, self.dim = mesh.p.shape[1], mesh.p.shape[0]
        self.series = XdmfSeries(rd.path / "fields.xdmf", pts, cells, ctype, keep_frames=keep_frames)

    @property
    def frames(self) -> int:
        return len(self.series.frames)

    def write(self, t, u, fields: dict, mu, T, point_data: dict | None = None) -> None:
        """One frame; ``point_data`` adds fields at the mesh vertices (e.g. ``critical_mode``)."""
        ncells = len(fields["J"])
        disp = self.mech.nodal_displacement(u) if self.mech is not None else np.zeros((self.npoints, self.dim))
        cell = {"J": fields["J"], "mu": np.broadcast_to(mu, (ncells,)), "T": np.broadcast_to(T, (ncells,)),
                "mean_stress": fields["sigma_m"]}
        if "von_mises" in fields:
            cell["von_mises"] = fields["von_mises"]
        if self.mech is not None and hasattr(self.mech, "kinematics"):
            cell["log_strain"] = log_strain(self.mech, u)
        self.series.write(t, point_data={"displacement": disp, **(point_data or {})}, cell_data=cell)

    def close(self) -> None:
        self.series.close()
