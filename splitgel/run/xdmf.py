"""An XDMF + HDF5 time series that is readable after every frame.

meshio's ``TimeSeriesWriter`` writes the XML only when it is closed, so a run
that dies leaves no readable file.  This writer appends each frame to the
``.h5`` file and rewrites the small ``.xdmf`` index atomically after it, and it
can reopen an existing series and drop frames past a checkpoint (``--resume``).
"""

from __future__ import annotations

import os
from pathlib import Path
from xml.sax.saxutils import escape

import h5py
import numpy as np

TOPOLOGY = {"hexahedron": "Hexahedron", "quad": "Quadrilateral", "tetra": "Tetrahedron",
            "triangle": "Triangle"}


class XdmfSeries:
    """Fields on one fixed mesh over time, for ParaView (``Warp By Vector`` on ``displacement``).

    Parameters
    ----------
    path : Path
        The ``.xdmf`` file; the heavy data goes to the same stem with ``.h5``.
    points : (npoints, 3) array
    cells : (ncells, nverts) int array, in meshio/VTK node order
    cell_type : str
        meshio cell type name (``"hexahedron"``, ``"quad"``, ...).
    keep_frames : int or None
        Reopen an existing series keeping its first ``keep_frames`` frames; None starts afresh.
    """

    def __init__(self, path, points, cells, cell_type, keep_frames=None):
        self.path = Path(path)
        self.h5path = self.path.with_suffix(".h5")
        self.cell_type = cell_type
        pts = np.asarray(points, dtype=float)
        if pts.shape[1] == 2:
            pts = np.column_stack([pts, np.zeros(len(pts))])
        self.npoints, self.ncells = len(pts), len(cells)
        self.nverts = np.asarray(cells).shape[1]
        self.frames: list[tuple[float, dict]] = []
        if keep_frames is not None and self.h5path.exists():
            self._keep(keep_frames)
            self._h5 = h5py.File(self.h5path, "a")
            for k, t in enumerate(self._h5.attrs.get("times", [])):
                g = self._h5[f"frame{k}"]
                self.frames.append((float(t), {name: (g[name].attrs["center"], g[name].shape) for name in g}))
        else:
            self._h5 = h5py.File(self.h5path, "w")
            self._h5["points"] = pts
            self._h5["cells"] = np.asarray(cells, dtype=np.int64)
            self._h5.attrs["times"] = []
        self._write_xml()

    def _keep(self, keep: int) -> None:
        """Cut the series to its first ``keep`` frames by a copy renamed over the file.

        Deleting frames in place could leave a damaged HDF5 file if the process were
        killed meanwhile; the copy leaves the old file whole until the rename.
        """
        from ..errors import InputError
        from .checkpoint import fsync_dir, kill_point

        tmp = self.h5path.with_name(self.h5path.name + ".tmp")
        try:
            with h5py.File(self.h5path, "r") as src, h5py.File(tmp, "w") as dst:
                times = list(src.attrs.get("times", []))
                if len(times) < keep:
                    raise InputError(f"--resume: {self.h5path} has {len(times)} frames, the checkpoint was "
                                     f"written after {keep}: refusing to continue; rerun with --overwrite")
                for key in ("points", "cells", *(f"frame{k}" for k in range(keep))):
                    src.copy(src[key], dst, name=key)
                dst.attrs["times"] = times[:keep]
        except (OSError, KeyError) as exc:
            tmp.unlink(missing_ok=True)
            raise InputError(f"--resume: {self.h5path} cannot be read ({exc}): refusing to continue; rerun "
                             "with --overwrite") from None
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        kill_point("fields-written")
        os.replace(tmp, self.h5path)
        fsync_dir(self.h5path.parent)
        kill_point("fields-renamed")

    def write(self, t: float, point_data: dict | None = None, cell_data: dict | None = None) -> None:
        """Append one frame; NaN/inf values are refused so they never reach the file."""
        k = len(self.frames)
        g = self._h5.create_group(f"frame{k}")
        meta = {}
        for center, data in (("Node", point_data or {}), ("Cell", cell_data or {})):
            for name, arr in data.items():
                arr = np.asarray(arr, dtype=float)
                if not np.all(np.isfinite(arr)):
                    raise ValueError(f"field {name!r} at t={t} has non-finite values")
                if arr.ndim == 2 and arr.shape[1] == 2:
                    arr = np.column_stack([arr, np.zeros(len(arr))])
                ds = g.create_dataset(name, data=arr)
                ds.attrs["center"] = center
                meta[name] = (center, arr.shape)
        self.frames.append((float(t), meta))
        self._h5.attrs["times"] = [t for t, _ in self.frames]
        self._h5.flush()
        self._write_xml()

    def _write_xml(self) -> None:
        h5 = self.h5path.name
        topo = TOPOLOGY[self.cell_type]
        out = ['<?xml version="1.0"?>', '<Xdmf Version="3.0"><Domain>',
               '<Grid Name="TimeSeries" GridType="Collection" CollectionType="Temporal">']
        for k, (t, meta) in enumerate(self.frames):
            out.append(f'<Grid Name="frame{k}" GridType="Uniform"><Time Value="{t:.12g}"/>')
            out.append(f'<Topology TopologyType="{topo}" NumberOfElements="{self.ncells}">'
                       f'<DataItem Dimensions="{self.ncells} {self.nverts}" NumberType="Int" Precision="8" '
                       f'Format="HDF">{h5}:/cells</DataItem></Topology>')
            out.append(f'<Geometry GeometryType="XYZ"><DataItem Dimensions="{self.npoints} 3" '
                       f'Format="HDF">{h5}:/points</DataItem></Geometry>')
            for name, (center, shape) in meta.items():
                # (n, 9): a 3 x 3 tensor row-major (log_strain); (n, 3): a vector
                atype = "Scalar" if len(shape) == 1 else "Tensor" if shape[1] == 9 else "Vector"
                dims = " ".join(str(s) for s in shape)
                out.append(f'<Attribute Name="{escape(name)}" AttributeType="{atype}" Center="{center}">'
                           f'<DataItem Dimensions="{dims}" Format="HDF">{h5}:/frame{k}/{escape(name)}'
                           '</DataItem></Attribute>')
            out.append("</Grid>")
        out.append("</Grid></Domain></Xdmf>")
        tmp = self.path.with_suffix(".xdmf.tmp")
        tmp.write_text("\n".join(out))
        os.replace(tmp, self.path)

    def close(self) -> None:
        if self._h5:
            self._h5.close()
            self._h5 = None


def meshio_cells(skmesh):
    """(points, cells, meshio cell type) of a scikit-fem mesh, in meshio node order."""
    from skfem.io.meshio import to_meshio

    m = to_meshio(skmesh)
    block = m.cells[0]
    return m.points, block.data, block.type
