"""Transport on the finite-volume (FiPy) view of the scikit-fem mesh.

This package is the only place in splitgel that imports FiPy (lazily, see
:mod:`splitgel.transport._fipy`).  Operators take and return plain numpy per-cell
arrays, cell ``k`` being mesh element ``k``:

- :class:`SolventTransport` -- fixed-stress solvent transport (docs/model.md section 6);
- :class:`HeatTransport` -- heat conduction, method 2 (docs/model.md section 7);
- :class:`FVOperator` -- the finite-volume system (:class:`FVDiscretisation`, one
  description) and its two engines, ``"scipy"`` and ``"fipy"`` (FiPy's own terms);
- :func:`fipy_mesh`, :func:`face_mask`, :class:`MeshView` -- the mesh bridge;
- :func:`cell_means`, :func:`to_quadrature` -- field transfer to/from quadrature points.
"""

from .bridge import MeshView, face_mask, fipy_mesh
from .heat import HeatInfo, HeatTransport
from .operator import ENGINES, FVDiscretisation, FVOperator, FVSystem, SolveInfo
from .solvent import SolventInfo, SolventTransport
from .transfer import cell_means, to_quadrature

__all__ = ["MeshView", "face_mask", "fipy_mesh", "HeatInfo", "HeatTransport", "ENGINES", "FVDiscretisation",
           "FVOperator", "FVSystem", "SolveInfo", "SolventInfo", "SolventTransport", "cell_means", "to_quadrature"]
