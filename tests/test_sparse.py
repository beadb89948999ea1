"""The parallel CSR products and block Gauss-Seidel sweeps (mpsfsi.sparse, mpsfsi.csr_kernels)."""
import numba
import numpy as np
import pyamg
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from mpsfsi import csr_kernels as ck
from mpsfsi import sparse


def random_csr(m, k, index_dtype, seed=0):
    A = sp.random(m, k, density=0.05, format="csr", random_state=seed)
    A.indices, A.indptr = A.indices.astype(index_dtype), A.indptr.astype(index_dtype)
    return A


def spd(n=400, seed=1):
    """A symmetric, diagonally dominant M-matrix like the PPE's, rows in random order."""
    A = abs(sp.random(n, n, density=0.03, format="csr", random_state=seed))
    A = A + A.T
    return (sp.diags(np.asarray(A.sum(axis=1)).ravel() + 0.1) - A).tocsr()


@pytest.mark.parametrize("index_dtype", [np.int32, np.int64])
def test_the_products_equal_scipys(index_dtype):
    rng = np.random.default_rng(0)
    A = random_csr(300, 200, index_dtype)
    x, y0 = rng.standard_normal(200), rng.standard_normal(300)
    scale = abs(A) @ abs(x)
    assert np.max(abs(sparse.matvec(A, x) - A @ x) - 1e-14 * scale) <= 0
    y = y0.copy()
    sparse.matvec_add(A, x, y)
    assert np.max(abs(y - (y0 + A @ x)) - 1e-14 * (scale + abs(y0))) <= 0
    S = spd()
    z, b = rng.standard_normal((2, S.shape[0]))
    assert np.max(abs(sparse.residual(S, z, b) - (b - S @ z)) - 1e-14 * (abs(S) @ abs(z) + abs(b))) <= 0
    # other formats go through SciPy
    assert np.array_equal(sparse.matvec(A.tocsc(), x), A.tocsc() @ x)
    assert np.array_equal(sparse.operator(A).matvec(x), sparse.matvec(A, x))


def test_the_inverse_diagonal():
    S = spd()
    out = np.empty(S.shape[0])
    ck.inverse_diagonal(S.indptr, S.indices, S.data, out)
    assert np.max(abs(out * S.diagonal() - 1)) <= 1e-15


def sweep(A, x, b, blocks, backward):
    out, scratch, inv_diag = x.copy(), np.empty_like(x), 1 / A.diagonal()
    ck.gauss_seidel(A.indptr, A.indices, A.data, inv_diag, out, b, sparse.row_blocks(A, blocks), backward, scratch)
    return out


@pytest.mark.parametrize("backward", [False, True], ids=["forward", "backward"])
def test_one_block_is_pyamgs_sweep(backward):
    S = spd()
    rng = np.random.default_rng(2)
    x, b = rng.standard_normal((2, S.shape[0]))
    reference = x.copy()
    pyamg.relaxation.relaxation.gauss_seidel(S, reference, b, sweep="backward" if backward else "forward")
    assert np.max(abs(sweep(S, x, b, 1, backward) - reference)) <= 1e-13 * np.max(abs(reference))


@pytest.mark.parametrize("blocks", [2, 3, 7])
@pytest.mark.parametrize("backward", [False, True], ids=["forward", "backward"])
def test_block_sweep_is_gauss_seidel_inside_jacobi_between(blocks, backward):
    """x + (D + L_b)^-1 (b - A x), L_b the strictly lower part of A inside the blocks (upper backward)."""
    S = spd()
    n = S.shape[0]
    rng = np.random.default_rng(3)
    x, b = rng.standard_normal((2, n))
    edges = sparse.row_blocks(S, blocks)
    block = np.searchsorted(edges, np.arange(n), side="right") - 1
    C = S.tocoo()
    inside = block[C.row] == block[C.col]
    part = (C.col <= C.row) if not backward else (C.col >= C.row)
    T = sp.csr_matrix((C.data[inside & part], (C.row[inside & part], C.col[inside & part])), shape=S.shape)
    expected = x + spla.spsolve_triangular(T, b - S @ x, lower=not backward)
    assert np.max(abs(sweep(S, x, b, blocks, backward) - expected)) <= 1e-12 * np.max(abs(expected))


@pytest.mark.parametrize("blocks", [1, 2, 3, 7])
def test_row_blocks_share_the_entries_evenly(blocks):
    """Contiguous blocks covering every row, each within one row's entries of nnz / blocks,
    on a matrix whose rows grow 1 to 40 entries long (blocks of equal rows would not be)."""
    rng = np.random.default_rng(8)
    lengths = np.linspace(1, 40, 600).astype(int)
    indptr = np.concatenate([[0], np.cumsum(lengths)])
    A = sp.csr_matrix((rng.standard_normal(indptr[-1]), np.zeros(indptr[-1], np.int32), indptr), shape=(600, 600))
    starts = sparse.row_blocks(A, blocks)
    assert starts[0] == 0 and starts[-1] == 600 and np.all(np.diff(starts) >= 0) and len(starts) == blocks + 1
    entries = np.diff(A.indptr[starts])
    assert entries.sum() == A.nnz and np.all(abs(entries - A.nnz / blocks) <= lengths.max())


@pytest.mark.parametrize("blocks", [0, 2.5])
def test_a_bad_block_count_is_refused_by_row_blocks(blocks):
    with pytest.raises(ValueError, match="blocks = "):
        sparse.row_blocks(spd(), blocks)


def test_a_sweep_does_not_depend_on_the_thread_count():
    S = spd(2000)
    rng = np.random.default_rng(4)
    x, b = rng.standard_normal((2, S.shape[0]))
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = sweep(S, x, b, 4, False)
    finally:
        numba.set_num_threads(threads)
    assert np.array_equal(sweep(S, x, b, 4, False), one)


@pytest.mark.parametrize("index_dtype", [np.int32, np.int64])
def test_the_matrix_product_equals_scipys(index_dtype):
    A, B = random_csr(300, 200, index_dtype, seed=1), random_csr(200, 150, index_dtype, seed=2)
    C = sparse.matmat(A, B)
    reference = (A @ B).tocsr()
    assert C.shape == reference.shape and C.nnz == reference.nnz
    assert abs(C - reference).max() <= 1e-14 * abs(reference).max()
    assert abs(sparse.matmat(A.tocsc(), B) - reference).max() <= 1e-14 * abs(reference).max()


def test_split_rows_reorders_without_changing_the_matrix():
    S = spd()
    rng = np.random.default_rng(6)
    for i in range(S.shape[0]):                         # shuffle each row's entries
        seg = slice(S.indptr[i], S.indptr[i + 1])
        order = rng.permutation(S.indptr[i + 1] - S.indptr[i])
        S.indices[seg], S.data[seg] = S.indices[seg][order], S.data[seg][order]
    S.has_sorted_indices = False
    before = S.toarray()
    mid, inv_diag = sparse.split_rows(S)
    assert np.array_equal(S.toarray(), before) and not S.has_sorted_indices
    assert np.array_equal(inv_diag, 1 / S.diagonal())
    rows = np.repeat(np.arange(S.shape[0]), np.diff(S.indptr))
    upper = np.arange(S.nnz) >= np.repeat(mid, np.diff(S.indptr))
    assert np.array_equal(upper, S.indices > rows)
    again = S.indices.copy()
    assert np.array_equal(sparse.split_rows(S)[0], mid) and np.array_equal(S.indices, again)   # only read


@pytest.mark.parametrize("blocks", [1, 2, 3, 7])
def test_the_sweep_from_zero_is_the_sweep_and_its_residual(blocks):
    S = spd()
    b = np.random.default_rng(7).standard_normal(S.shape[0])
    x_ref = sweep(S, np.zeros_like(b), b, blocks, backward=False)
    r_ref = b - S @ x_ref
    mid, _ = sparse.split_rows(S)
    x, r = np.empty_like(b), np.empty_like(b)
    sparse.gauss_seidel_from_zero(S, mid, 1 / S.diagonal(), b, sparse.row_blocks(S, blocks), x, r)
    # the same sums in another order: round-off of the row sums of |a_ij x_j|
    assert np.max(abs(x - x_ref) / (abs(S) @ abs(x_ref) / S.diagonal() + abs(b) / S.diagonal())) <= 1e-14
    assert np.max(abs(r - r_ref) / (abs(S) @ abs(x_ref) + abs(b))) <= 1e-14
