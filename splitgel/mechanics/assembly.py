"""Scatter of element vectors and matrices into global arrays.

The sparsity pattern depends only on the element dofs, so it is built once;
each assembly is then one ``np.bincount`` into the CSR data array, which is
several times faster than building a COO matrix and summing duplicates.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


class CoordinatePattern:
    """A sparse matrix's CSR structure from entry coordinates given once; each call then sums
    its values into that structure (one ``np.bincount``) instead of sorting the coordinates
    again, as ``sp.csr_matrix((v, (rows, cols)))`` would.

    Parameters
    ----------
    rows, cols : ndarray of int
        The entries' coordinates (duplicates are summed).
    shape : (int, int)
    """

    def __init__(self, rows, cols, shape):
        keys = np.asarray(rows, np.int64).ravel() * shape[1] + np.asarray(cols, np.int64).ravel()
        unique, where = np.unique(keys, return_inverse=True)
        #: the place in the CSR data of each coordinate given
        self.map = where.ravel()
        self.shape = (int(shape[0]), int(shape[1]))
        self.urow, ucol = np.divmod(unique, self.shape[1])
        self.indices = ucol.astype(np.int32)
        self.indptr = np.searchsorted(self.urow, np.arange(self.shape[0] + 1)).astype(np.int32)
        self.nnz = len(unique)

    def data(self, values):
        """The CSR data array: ``values`` (one per coordinate given) summed into place."""
        return np.bincount(self.map, weights=np.ravel(values), minlength=self.nnz)

    def matrix(self, values):
        """The CSR matrix with ``values`` summed into place."""
        return sp.csr_matrix((self.data(values), self.indices, self.indptr), shape=self.shape)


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
        pattern = CoordinatePattern(np.repeat(gdofs, nvec, axis=1), np.tile(gdofs, (1, nvec)),
                                    (self.ndofs, self.ndofs))
        self._map, self.indices, self.indptr, self.nnz = pattern.map, pattern.indices, pattern.indptr, pattern.nnz
        self.set_constrained(constrained, pattern.urow, pattern.indices)

    @classmethod
    def from_nodes(cls, node_dofs, nnodes, dim, constrained=()):
        """The same scatter for vector dofs ``dim * node + c`` from the node map alone.

        Every element couples all components of its nodes, so the pattern is the
        node-level pattern with each entry a ``dim x dim`` block: the unique-key sort
        runs over ``nb^2`` instead of ``(dim nb)^2`` keys per element (9x fewer in
        3-D; the set-up of a 24^3 Q1 mesh spent 3.6 s in it).  The result (pattern,
        map, matrices) is identical to ``Scatter(gdofs, dim * nnodes, constrained)``
        with ``gdofs = dim * node_dofs[:, :, None] + arange(dim)``.

        Parameters
        ----------
        node_dofs : ndarray, (nel, nb)
            Node (scalar dof) of each local basis function.
        nnodes : int
        dim : int
        constrained : ndarray of int
        """
        self = cls.__new__(cls)
        node_dofs = np.asarray(node_dofs, dtype=np.int64)
        nel, nb = node_dofs.shape
        n, d = int(nnodes), int(dim)
        self.ndofs = d * n
        self.gdofs = np.ascontiguousarray((d * node_dofs[:, :, None] + np.arange(d)).reshape(nel, -1))
        # node-level pattern (sorted: rows, then columns)
        ukeys, kmap = np.unique((node_dofs[:, :, None] * n + node_dofs[:, None, :]).ravel(), return_inverse=True)
        srow, scol = np.divmod(ukeys, n)
        nptr = np.searchsorted(srow, np.arange(n + 1))
        deg = np.diff(nptr)
        rank = np.arange(len(ukeys)) - nptr[srow]  # position of each entry in its node row
        # dof row d*s + i holds the columns d*t + j of node row s: d*deg(s) entries,
        # starting at d*d*nptr[s] + i*d*deg(s)
        rowlen = np.repeat(d * deg, d)
        indptr = np.concatenate([[0], np.cumsum(rowlen)])
        self.nnz = int(indptr[-1])
        self.indptr = indptr.astype(np.int32)
        cols = (d * scol[:, None] + np.arange(d)).ravel()
        rows = np.repeat(np.arange(self.ndofs), rowlen)
        k = np.arange(self.nnz) - indptr[rows]
        self.indices = cols[d * nptr[rows // d] + k].astype(np.int32)
        sa = node_dofs[:, :, None, None, None]  # row node of local entry (a, i, b, j)
        i = np.arange(d)[None, None, :, None, None]
        j = np.arange(d)[None, None, None, None, :]
        rk = rank[kmap.reshape(nel, nb, nb)][:, :, None, :, None]
        self._map = (d * d * nptr[sa] + i * d * deg[sa] + d * rk + j).reshape(-1)
        self.set_constrained(constrained)
        return self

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
