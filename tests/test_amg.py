"""The V-cycle preconditioner (mpsfsi.amg): PyAMG's cycle without its residual checks."""
import numpy as np
import pyamg
import pytest
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from mpsfsi import amg
from mpsfsi.amg import VCycle, smoothed_aggregation


def hierarchies():
    """A scalar Poisson problem (1 x 1 blocks, kept as CSR) and 2D elasticity with its rigid-body
    modes (2 x 2 blocks, kept as BSR), each with the smoothers and coarse solver of its use."""
    A = pyamg.gallery.poisson((40, 40, 40), format="csr")
    yield "poisson", A, pyamg.smoothed_aggregation_solver(
        A, symmetry="symmetric", presmoother=("gauss_seidel", {"sweep": "forward"}),
        postsmoother=("gauss_seidel", {"sweep": "backward"}))
    E, B = pyamg.gallery.linear_elasticity((60, 60))
    yield "elasticity", E.tocsr(), pyamg.smoothed_aggregation_solver(
        E.tocsr(), B=B, symmetry="symmetric", coarse_solver="splu", max_coarse=500)


@pytest.mark.parametrize("name, A, ml", list(hierarchies()), ids=["poisson", "elasticity"])
def test_the_cycle_is_pyamgs_and_symmetric(name, A, ml):
    rng = np.random.default_rng(1)
    r, s = rng.standard_normal((2, A.shape[0]))
    M = VCycle(ml).operator()
    z = M.matvec(r)
    reference = ml.aspreconditioner(cycle="V").matvec(r)
    assert np.linalg.norm(z - reference) <= 1e-12 * np.linalg.norm(reference)
    # symmetric (s . M r = r . M s) and positive (r . M r > 0): a valid CG preconditioner
    assert abs(s @ z - r @ M.matvec(s)) <= 1e-12 * np.linalg.norm(s) * np.linalg.norm(z)
    assert r @ z > 0


@pytest.mark.parametrize("name, A, ml", list(hierarchies()), ids=["poisson", "elasticity"])
def test_cg_takes_the_same_iterations_as_with_pyamgs_preconditioner(name, A, ml):
    b = np.random.default_rng(2).standard_normal(A.shape[0])
    counts, solutions = [], []
    for M in (VCycle(ml).operator(), ml.aspreconditioner(cycle="V")):
        calls = []
        x, info = spla.cg(A, b, rtol=1e-10, atol=0.0, M=M, callback=calls.append)
        assert info == 0
        counts.append(len(calls))
        solutions.append(x)
    assert counts[0] == counts[1]
    assert np.linalg.norm(A @ solutions[0] - b) <= 1e-10 * np.linalg.norm(b)


@pytest.mark.parametrize("size", [(30, 30), (3, 3)], ids=["levels", "coarse only"])
def test_a_permuted_and_changed_matrix_is_smoothed_on_its_own_rows(size):
    """Row k of the new matrix is the hierarchy's row rows[k] (the solver re-sorted its
    particles). With an order-free smoother (Jacobi) and the hierarchy's own matrix so
    permuted, the cycle is the permuted cycle; with Gauss-Seidel (whose sweeps follow
    the new rows) and a changed matrix, it stays symmetric and positive."""
    A = pyamg.gallery.poisson(size, format="csr")
    rng = np.random.default_rng(3)
    rows = rng.permutation(A.shape[0])
    r, s = rng.standard_normal((2, A.shape[0]))
    jacobi = ("jacobi", {"omega": 0.6, "withrho": False})
    cycle = VCycle(pyamg.smoothed_aggregation_solver(A, symmetry="symmetric", presmoother=jacobi,
                                                     postsmoother=jacobi))
    original = np.empty_like(r)
    original[rows] = r
    z = cycle.operator(A[rows][:, rows].tocsr(), rows).matvec(r)
    reference = cycle.operator().matvec(original)[rows]
    assert np.linalg.norm(z - reference) <= 1e-12 * np.linalg.norm(reference)

    cycle = VCycle(pyamg.smoothed_aggregation_solver(A, symmetry="symmetric",
                                                     presmoother=("gauss_seidel", {"sweep": "forward"}),
                                                     postsmoother=("gauss_seidel", {"sweep": "backward"})))
    changed = (A + 0.3 * sp.diags(rng.uniform(0, 1, A.shape[0])) @ abs(A)).tocsr()
    changed = ((changed + changed.T) / 2).tocsr()[rows][:, rows].tocsr()
    M = cycle.operator(changed, rows)
    z = M.matvec(r)
    assert abs(s @ z - r @ M.matvec(s)) <= 1e-12 * np.linalg.norm(s) * np.linalg.norm(z)
    assert r @ z > 0


def test_each_new_permutation_replaces_the_kept_one():
    """The cycle keeps the permuted prolongation for the next call with the same rows (the
    solver's particles keep their order between re-sorts) and takes a new one with new rows."""
    A = pyamg.gallery.poisson((30, 30), format="csr")
    rng = np.random.default_rng(4)
    first, second = rng.permutation(A.shape[0]), rng.permutation(A.shape[0])
    r = rng.standard_normal(A.shape[0])
    jacobi = ("jacobi", {"omega": 0.6, "withrho": False})
    cycle = VCycle(pyamg.smoothed_aggregation_solver(A, symmetry="symmetric", presmoother=jacobi,
                                                     postsmoother=jacobi))
    for rows in (first, second, first.copy()):
        original = np.empty_like(r)
        original[rows] = r
        z = cycle.operator(A[rows][:, rows].tocsr(), rows).matvec(r)
        reference = cycle.operator().matvec(original)[rows]
        assert np.linalg.norm(z - reference) <= 1e-12 * np.linalg.norm(reference)


def test_a_permutation_without_its_matrix_is_refused():
    A = pyamg.gallery.poisson((20, 20), format="csr")
    cycle = VCycle(pyamg.smoothed_aggregation_solver(A))
    with pytest.raises(ValueError, match="rows: a permutation of the rows needs the matrix A"):
        cycle.operator(rows=np.arange(A.shape[0]))


def test_block_sweeps_keep_the_cycle_symmetric_and_one_block_is_pyamgs():
    """Gauss-Seidel in row blocks (forward before, backward after): with 1 block the
    hierarchy's own forward/backward pair; with several, still a symmetric positive
    preconditioner on which CG converges about as fast."""
    name, A, ml = next(hierarchies())
    rng = np.random.default_rng(5)
    r, s = rng.standard_normal((2, A.shape[0]))
    reference = VCycle(ml).operator().matvec(r)
    assert np.linalg.norm(VCycle(ml, blocks=1).operator().matvec(r) - reference) <= 1e-12 * np.linalg.norm(reference)
    M = VCycle(ml, blocks=4).operator()
    z = M.matvec(r)
    assert abs(s @ z - r @ M.matvec(s)) <= 1e-12 * np.linalg.norm(s) * np.linalg.norm(z)
    assert r @ z > 0
    counts = []
    for M in (VCycle(ml).operator(), M):
        calls = []
        x, info = spla.cg(A, r, rtol=1e-10, atol=0.0, M=M, callback=calls.append)
        assert info == 0 and np.linalg.norm(A @ x - r) <= 1e-10 * np.linalg.norm(r)
        counts.append(len(calls))
    assert counts[1] <= counts[0] + 2


def test_the_fused_pre_smoothing_is_the_sweep_and_its_residual(monkeypatch):
    """Levels up to ``FUSED_MAX_NNZ`` entries pre-smooth and take the residual in one pass;
    larger ones by a sweep and a product: the same cycle up to round-off."""
    name, A, ml = next(hierarchies())
    r = np.random.default_rng(6).standard_normal(A.shape[0])
    fused = VCycle(ml, blocks=4).operator().matvec(r)
    monkeypatch.setattr(amg._Level, "FUSED_MAX_NNZ", 0)
    assert VCycle(ml, blocks=4).levels[0].mid is None
    separate = VCycle(ml, blocks=4).operator().matvec(r)
    assert np.linalg.norm(fused - separate) <= 1e-12 * np.linalg.norm(separate)


@pytest.mark.parametrize("blocks", [0, 2.5])
def test_a_bad_block_count_is_refused(blocks):
    A = pyamg.gallery.poisson((10, 10), format="csr")
    with pytest.raises(ValueError, match="blocks = "):
        VCycle(pyamg.smoothed_aggregation_solver(A), blocks=blocks)


def test_block_sweeps_on_a_permuted_changed_matrix_stay_symmetric_positive():
    """The PPE's path: a hierarchy of an older matrix, the current matrix with its rows
    permuted, sweeps in row blocks. CG converges on it."""
    A = pyamg.gallery.poisson((40, 40), format="csr")
    rng = np.random.default_rng(6)
    rows = rng.permutation(A.shape[0])
    changed = (A + 0.3 * sp.diags(rng.uniform(0, 1, A.shape[0])) @ abs(A)).tocsr()
    changed = ((changed + changed.T) / 2).tocsr()[rows][:, rows].tocsr()
    ml = pyamg.smoothed_aggregation_solver(A, symmetry="symmetric", max_coarse=50)
    assert len(ml.levels) > 1
    M = VCycle(ml, blocks=3).operator(changed, rows)
    r, s = rng.standard_normal((2, A.shape[0]))
    z = M.matvec(r)
    assert abs(s @ z - r @ M.matvec(s)) <= 1e-12 * np.linalg.norm(s) * np.linalg.norm(z)
    assert r @ z > 0
    x, info = spla.cg(changed, r, rtol=1e-10, atol=0.0, M=M)
    assert info == 0 and np.linalg.norm(changed @ x - r) <= 1e-10 * np.linalg.norm(r)


@pytest.mark.parametrize("shift", [1e-3, 0.5], ids=["near-singular", "shifted"])
def test_smoothed_aggregation_is_pyamgs_hierarchy(shift):
    """The finest level's P and R and the first Galerkin product equal those of PyAMG's
    smoothed_aggregation_solver with the PPE's options, to round-off; the coarser levels
    aggregate in the storage order of their own products (PyAMG's greedy aggregation
    follows it), and CG takes as many iterations with either hierarchy. Each builder gets
    its own copy of A: PyAMG sorts the column indices in place."""
    # Poisson with its off-diagonal entries scaled at random, so that no strength test ties
    A = pyamg.gallery.poisson((60, 60), format="csr")
    off = sp.triu(A, 1).tocsr()
    off.data *= np.random.default_rng(8).uniform(0.5, 1.5, off.nnz)
    off = off + off.T
    A = (sp.diags(np.asarray(abs(off).sum(axis=1)).ravel() + shift) - off).tocsr()
    theta, max_coarse = 0.1, 100
    reference = pyamg.smoothed_aggregation_solver(
        A.copy(), symmetry="symmetric", strength=("symmetric", {"theta": theta}), smooth=("jacobi", {"weighting": "local"}),
        improve_candidates=(("gauss_seidel", {"sweep": "symmetric", "iterations": 4}), None), max_coarse=max_coarse,
        coarse_solver="splu")
    ml = smoothed_aggregation(A.copy(), theta, max_coarse)
    assert len(ml.levels) > 2 and len(reference.levels) > 2
    P, theirs = ml.levels[0].P, reference.levels[0].P
    assert abs(P - theirs).max() <= 1e-12 * abs(theirs).max()
    assert abs(ml.levels[0].R - theirs.T).max() <= 1e-12 * abs(theirs).max()
    assert abs(ml.levels[1].A - reference.levels[1].A).max() <= 1e-12 * abs(reference.levels[1].A).max()
    assert ml.levels[-1].A.shape[0] <= max_coarse
    r = np.random.default_rng(7).standard_normal(A.shape[0])
    counts = []
    for hierarchy in (ml, reference):
        calls = []
        x, info = spla.cg(A, r, rtol=1e-10, atol=0.0, M=VCycle(hierarchy, blocks=2).operator(), callback=calls.append)
        assert info == 0 and np.linalg.norm(A @ x - r) <= 1e-10 * np.linalg.norm(r)
        counts.append(len(calls))
    assert counts[0] <= counts[1] + 1


@pytest.mark.parametrize("fused", [True, False], ids=["fused pre-smoothing", "sweep then residual"])
def test_the_packed_cycle_is_the_operators_cycle(fused, monkeypatch):
    """``VCycle.packed`` runs the same sweeps and transfers in Numba (``krylov_kernels.vcycle``);
    its coarsest level by a dense pseudo-inverse, so the two agree to round-off, on the hierarchy's
    own matrix and on a permuted, changed one."""
    if not fused:
        monkeypatch.setattr(amg._Level, "FUSED_MAX_NNZ", 0)
    A = pyamg.gallery.poisson((24, 24, 24), format="csr")
    ml = smoothed_aggregation(A, 0.0, 30, blocks=2)
    assert len(ml.levels) >= 3
    rng = np.random.default_rng(8)
    rows = rng.permutation(A.shape[0])
    r = rng.standard_normal(A.shape[0])
    changed = (A + 0.3 * sp.diags(rng.uniform(0, 1, A.shape[0])) @ abs(A)).tocsr()
    changed = ((changed + changed.T) / 2).tocsr()[rows][:, rows].tocsr()
    cycle = VCycle(ml, blocks=2)
    for args in ((), (changed.copy(), rows)):
        reference = cycle.operator(*args).matvec(r)
        z = cycle.packed(*args).apply(r)
        assert np.linalg.norm(z - reference) <= 1e-13 * np.linalg.norm(reference)


def test_the_direct_packed_solve_follows_superlus_pivots():
    """``PackedCycle.direct`` solves by SuperLU's factors Pr A Pc = L U, also where the
    rows must be pivoted (a zero diagonal) and the columns permuted."""
    rng = np.random.default_rng(9)
    A = sp.random(60, 60, density=0.1, random_state=rng, format="csr") + sp.eye(60, k=1) + sp.eye(60, k=-3)
    A = sp.csr_matrix(A)
    A.setdiag(0.0)
    A.eliminate_zeros()
    b = rng.standard_normal(60)
    exact = spla.spsolve(A.tocsc(), b)
    assert np.all(np.isfinite(exact))
    z = amg.PackedCycle.direct(A).apply(b)
    assert np.linalg.norm(z - exact) <= 1e-10 * np.linalg.norm(exact)


def test_a_cycle_without_row_blocks_cannot_be_packed():
    A = pyamg.gallery.poisson((20, 20), format="csr")
    with pytest.raises(ValueError, match="blocks = None"):
        VCycle(pyamg.smoothed_aggregation_solver(A)).packed()


def test_the_dense_inverse_is_the_inverse_or_where_singular_the_pseudo_inverse():
    """``amg.dense_inverse`` (a packed cycle's coarsest level): A^-1 of a positive definite A
    from its Cholesky factor, symmetric; the pseudo-inverse where a row is empty (a vanished
    candidate) or a pivot is below ``PIVOT_RATIO`` of the largest, where the factorisation
    itself still succeeds."""
    A = pyamg.gallery.poisson((12, 12), format="csr").toarray()
    inverse = amg.dense_inverse(A)
    assert np.array_equal(inverse, inverse.T)
    assert np.linalg.norm(A @ inverse - np.eye(len(A))) <= 1e-12 * np.linalg.cond(A)
    singular = A.copy()
    singular[5, :] = singular[:, 5] = 0.0
    near = A.copy()                     # row 5's Schur complement 1e-15 a_55: the last pivot
    near[[5, -1]] = near[[-1, 5]]
    near[:, [5, -1]] = near[:, [-1, 5]]
    rest = slice(0, -1)
    near[-1, -1] = 1e-15 * A[5, 5] + near[-1, rest] @ np.linalg.solve(near[rest, rest], near[rest, -1])
    assert scipy.linalg.lapack.dpotrf(near, lower=True)[1] == 0
    for M in (singular, near, np.zeros((1, 1))):
        expected = scipy.linalg.pinv(M)
        assert np.linalg.norm(amg.dense_inverse(M) - expected) <= 1e-12 * max(np.linalg.norm(expected), 1.0)
    assert np.linalg.norm(scipy.linalg.pinv(near)) < 1e3 < np.linalg.norm(np.linalg.inv(near))


def test_a_pseudo_inverse_coarse_solver_stays_one_in_the_packed_cycle():
    """The coarsest level of a hierarchy with PyAMG's 'pinv' coarse solver (the small PPEs')
    is solved by the same dense pseudo-inverse in the packed cycle, also where it is
    singular: an aggregate whose candidate vanished gives a zero column of P and an empty
    row of the coarse matrix (the 2D gate's PPE coarsened to such a 1 x 1 level, on which
    sparse LU stops: "Factor is exactly singular")."""
    A = pyamg.gallery.poisson((20, 20), format="csr")
    ml = smoothed_aggregation(A, 0.0, 30, blocks=2)
    levels = ml.levels
    P = sp.hstack([levels[-2].P, sp.csr_matrix((levels[-2].P.shape[0], 1))]).tocsr()
    levels[-2].P, levels[-2].R = P, P.T.tocsr()
    levels[-1].A = (P.T @ levels[-2].A @ P).tocsr()
    assert levels[-1].A[-1].nnz == 0
    ml = pyamg.MultilevelSolver(levels, coarse_solver="pinv")
    cycle = VCycle(ml, blocks=2)
    r = np.random.default_rng(10).standard_normal(A.shape[0])
    reference = cycle.operator().matvec(r)
    assert np.linalg.norm(cycle.packed().apply(r) - reference) <= 1e-12 * np.linalg.norm(reference)
