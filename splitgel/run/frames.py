"""Field frames for ParaView: displacement (points) and cell fields, from any runner."""

from __future__ import annotations

import numpy as np

from .xdmf import XdmfSeries, meshio_cells


class FieldWriter:
    """Writes ``fields.xdmf`` frames: displacement, J, mu, T, mean stress, von Mises."""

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
        self.series.write(t, point_data={"displacement": disp, **(point_data or {})}, cell_data=cell)

    def close(self) -> None:
        self.series.close()
