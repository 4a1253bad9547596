"""Dirichlet conditions by boundary name.

Specs (values of the ``bcs`` dict):

- ``"free"``: traction free (the default for untagged and unlisted faces);
- ``"fixed"``: all displacement components zero;
- ``"roller"`` / ``"symmetry"``: the normal component zero; each facet must be
  normal to a coordinate axis (the component is picked per facet);
- ``("stretch", k, lam)``: the stretch along axis k is held at ``lam``:
  ``u_k = (lam / F0_kk - 1) x_k`` on the face (pair it with a roller on the
  opposite face through ``x_k = 0``);
- ``("component", k, value)``: displacement component k set to ``value``.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError


def _facet_axes(mesh, facets):
    """Axis each facet is normal to (-1 where none)."""
    x = mesh.p[:, mesh.facets[:, facets]]  # (dim, nverts, nfacets)
    spread = x.max(axis=1) - x.min(axis=1)
    scale = max(float(np.ptp(mesh.p, axis=1).max()), 1e-300)
    flat = spread < 1e-9 * scale
    axes = np.where(flat.any(axis=0), np.argmax(flat, axis=0), -1)
    return axes


def dirichlet(mesh, sbasis, bcs, f0_diag, kind):
    """Constrained vector dofs and their values.

    Parameters
    ----------
    mesh : skfem.Mesh
    sbasis : skfem.CellBasis
        Scalar basis: vector dof of scalar dof s, component c is ``dim * s + c``.
    bcs : dict
        Boundary name -> spec (module docstring).
    f0_diag : ndarray, (3, nel)
        Diagonal of F0 per element.
    kind : str

    Returns
    -------
    dofs : ndarray of int
    values : ndarray
    """
    dim = mesh.dim()
    known = dict(mesh.boundaries or {})
    out: dict[int, float] = {}
    for name, spec in (bcs or {}).items():
        if name not in known:
            raise InputError(f"boundary {name!r} not in the mesh; it has {sorted(known) or 'none'}")
        facets = np.asarray(known[name])
        if isinstance(spec, str):
            spec_name, args = spec, ()
        else:
            spec_name, args = spec[0], tuple(spec[1:])
        if spec_name == "free":
            continue
        if spec_name == "fixed":
            s = sbasis.get_dofs(facets).flatten()
            for c in range(dim):
                out.update(dict.fromkeys((dim * s + c).tolist(), 0.0))
        elif spec_name in ("roller", "symmetry"):
            axes = _facet_axes(mesh, facets)
            if np.any(axes < 0):
                raise InputError(f"boundary {name!r}: '{spec_name}' needs faces normal to a coordinate axis")
            for k in np.unique(axes):
                s = sbasis.get_dofs(facets[axes == k]).flatten()
                out.update(dict.fromkeys((dim * s + int(k)).tolist(), 0.0))
        elif spec_name in ("stretch", "component"):
            if len(args) != 2:
                raise InputError(f"boundary {name!r}: {spec_name} needs (axis, value), got {args}")
            k, value = int(args[0]), float(args[1])
            if not 0 <= k < dim:
                raise InputError(f"boundary {name!r}: axis {k} out of range for a {dim}-D mesh")
            s = sbasis.get_dofs(facets).flatten()
            if spec_name == "stretch":
                elems = np.unique(mesh.f2t[:, facets])
                f0k = f0_diag[k, elems[elems >= 0]]
                if np.ptp(f0k) > 1e-12 * f0k.max():
                    raise InputError(f"boundary {name!r}: held stretch needs a uniform F0_{k}{k} on the face")
                if value <= 0:
                    raise InputError(f"boundary {name!r}: stretch must be positive, got {value}")
                vals = (value / f0k[0] - 1.0) * sbasis.doflocs[k, s]
            else:
                vals = np.full(len(s), value)
            out.update(zip((dim * s + k).tolist(), vals.tolist()))
        else:
            raise InputError(f"boundary {name!r}: unknown condition {spec!r} "
                             "(use free, fixed, roller, symmetry, ('stretch', k, lam), ('component', k, v))")
    dofs = np.fromiter(out.keys(), dtype=np.int64, count=len(out))
    vals = np.fromiter(out.values(), dtype=float, count=len(out))
    order = np.argsort(dofs)
    return dofs[order], vals[order]
