"""Scatter of element vectors and matrices into global arrays.

The sparsity pattern depends only on the element dofs, so it is built once;
each assembly is then one ``np.bincount`` into the CSR data array, which is
several times faster than building a COO matrix and summing duplicates.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


class Scatter:
    """Global assembly for a fixed element-to-dof map.

    Parameters
    ----------
    gdofs : ndarray, (nel, nvec)
        Global dof of each local dof.
    ndofs : int
    constrained : ndarray of int
        Dirichlet dofs: their rows and columns are replaced by the identity,
        which keeps the matrix symmetric (increments there are zero).
    """

    def __init__(self, gdofs, ndofs, constrained=()):
        self.gdofs = np.ascontiguousarray(gdofs)
        self.ndofs = int(ndofs)
        nel, nvec = gdofs.shape
        rows = np.repeat(gdofs, nvec, axis=1).ravel()
        cols = np.tile(gdofs, (1, nvec)).ravel()
        keys = rows.astype(np.int64) * self.ndofs + cols
        ukeys, self._map = np.unique(keys, return_inverse=True)
        self._map = self._map.ravel()
        urow, ucol = np.divmod(ukeys, self.ndofs)
        self.indices = ucol.astype(np.int32)
        self.indptr = np.searchsorted(urow, np.arange(self.ndofs + 1)).astype(np.int32)
        self.nnz = len(ukeys)
        self.set_constrained(constrained, urow, ucol)

    def set_constrained(self, constrained, urow=None, ucol=None):
        """Mark Dirichlet dofs (identity rows/columns in :meth:`matrix`)."""
        if urow is None:
            urow = np.repeat(np.arange(self.ndofs), np.diff(self.indptr))
            ucol = self.indices
        mask = np.zeros(self.ndofs, bool)
        mask[np.asarray(constrained, dtype=np.int64)] = True
        self.constrained = np.flatnonzero(mask)
        self._zero = np.flatnonzero(mask[urow] | mask[ucol])
        self._diag = np.flatnonzero(mask[urow] & (urow == ucol))

    def vector(self, re):
        """Sum element vectors ``re`` of shape (nel, nvec) into a global vector."""
        return np.bincount(self.gdofs.ravel(), weights=re.ravel(), minlength=self.ndofs)

    def matrix(self, Ke):
        """CSR matrix from element matrices ``Ke`` of shape (nel, nvec, nvec)."""
        data = np.bincount(self._map, weights=Ke.ravel(), minlength=self.nnz)
        data[self._zero] = 0.0
        data[self._diag] = 1.0
        return sp.csr_matrix((data, self.indices, self.indptr), shape=(self.ndofs, self.ndofs))
