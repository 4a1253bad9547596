"""The coupled tangent's kept structures against scipy's own assembly (assembly.CoordinatePattern,
coupled.BlockPattern): the same matrices entry for entry, explicit zeros kept, and a new
block pattern taken as it comes."""

import numpy as np
import scipy.sparse as sp

from splitgel.mechanics.assembly import CoordinatePattern
from splitgel.mechanics.coupled import BlockPattern


def _random_block(rng, shape, density, explicit_zeros=0):
    M = sp.random(*shape, density=density, random_state=rng, format="csr")
    if explicit_zeros:
        M.data[rng.choice(M.nnz, explicit_zeros, replace=False)] = 0.0
    return M


def test_fixed_pattern_sums_duplicates_like_coo():
    rng = np.random.default_rng(1)
    rows, cols = rng.integers(0, 7, 60), rng.integers(0, 5, 60)  # many duplicates
    pattern = CoordinatePattern(rows, cols, (7, 5))
    for _ in range(2):
        v = rng.standard_normal(60)
        M = pattern.matrix(v)
        ref = sp.csr_matrix((v, (rows, cols)), shape=(7, 5)).toarray()
        assert np.allclose(M.toarray(), ref, rtol=0, atol=1e-14)
        for r in range(7):  # canonical: columns increase along every row
            assert np.all(np.diff(M.indices[M.indptr[r]:M.indptr[r + 1]]) > 0)


def test_block_pattern_is_bmat_entry_for_entry_with_explicit_zeros():
    rng = np.random.default_rng(2)
    shapes = [(9, 9), (9, 4), (4, 9), (4, 4)]
    first = [_random_block(rng, s, 0.4, explicit_zeros=2) for s in shapes]
    assembler = BlockPattern()
    for _ in range(3):
        # the same patterns, new values (zeros among them stay stored entries)
        blocks = []
        for M in first:
            B = M.copy()
            B.data = rng.standard_normal(B.nnz)
            B.data[::5] = 0.0
            blocks.append(B)
        got = assembler.assemble(blocks)
        ref = sp.bmat([blocks[:2], blocks[2:]], format="csc")
        ref.sort_indices()
        got.sort_indices()
        assert got.format == "csc"
        assert np.array_equal(got.indptr, ref.indptr) and np.array_equal(got.indices, ref.indices)
        assert np.array_equal(got.data, ref.data)
        assert got.nnz == sum(M.nnz for M in first)  # explicit zeros are entries too


def test_block_pattern_takes_a_changed_pattern_anew():
    rng = np.random.default_rng(3)
    shapes = [(6, 6), (6, 3), (3, 6), (3, 3)]
    assembler = BlockPattern()
    for density in (0.3, 0.6, 0.3):
        blocks = [_random_block(rng, s, density) for s in shapes]
        got = assembler.assemble(blocks).toarray()
        assert np.array_equal(got, sp.bmat([blocks[:2], blocks[2:]]).toarray())


def test_a_block_with_unsorted_indices_is_not_sorted_in_place():
    # a block sharing its index arrays with its maker (the scatter's K) must keep them
    indptr = np.array([0, 2, 3], dtype=np.int32)
    indices = np.array([1, 0, 1], dtype=np.int32)  # row 0 unsorted
    K = sp.csr_matrix((np.array([2.0, 1.0, 3.0]), indices, indptr), shape=(2, 2))
    B, C, A = sp.csr_matrix(np.ones((2, 1))), sp.csr_matrix(np.ones((1, 2))), sp.csr_matrix(np.ones((1, 1)))
    assert np.shares_memory(K.indices, indices)
    got = BlockPattern().assemble([K, B, C, A]).toarray()
    assert np.array_equal(indices, [1, 0, 1])
    assert np.array_equal(got, sp.bmat([[K, B], [C, A]]).toarray())
