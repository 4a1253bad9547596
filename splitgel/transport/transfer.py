"""Moving fields between the mechanics' quadrature points and the FiPy cells.

Plain arrays only (no scikit-fem forms): the mechanics passes values at quadrature
points ``q`` of shape ``(..., nelems, nqp)`` and the quadrature weights times Jacobians
``dx`` of shape ``(nelems, nqp)`` (``basis.dx``).
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError


def cell_means(q, dx) -> np.ndarray:
    """Element means ``(q * dx).sum(-1) / dx.sum(-1)``: quadrature values -> FiPy cells.

    Parameters
    ----------
    q : array_like (..., nelems, nqp)
        Scalar, vector or tensor values at the quadrature points; leading axes are kept
        (e.g. ``C'^{-1}`` as (dim, dim, nelems, nqp) gives (dim, dim, nelems)).
    dx : array_like (nelems, nqp)

    Returns
    -------
    ndarray (..., nelems)
    """
    q = np.asarray(q, dtype=float)
    dx = np.asarray(dx, dtype=float)
    if dx.ndim != 2 or q.shape[-2:] != dx.shape:
        raise InputError(f"quadrature shapes do not match: q {q.shape}, dx {dx.shape}")
    return (q * dx).sum(-1) / dx.sum(-1)


def to_quadrature(cell_values, nqp: int) -> np.ndarray:
    """Cell-constant values at every quadrature point of their element.

    The same as interpolating with ``ElementQuad0``/``ElementHex0``: shape
    ``(..., nelems)`` -> ``(..., nelems, nqp)``.

    Parameters
    ----------
    cell_values : array_like (..., nelems)
    nqp : int

    Returns
    -------
    ndarray (..., nelems, nqp)
        A read-only broadcast view; copy it before writing.
    """
    c = np.asarray(cell_values, dtype=float)
    return np.broadcast_to(c[..., None], c.shape + (int(nqp),))
