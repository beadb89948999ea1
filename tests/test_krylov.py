"""Preconditioned conjugate gradients (mpsfsi.krylov) against SciPy's and the exact solution."""
import numba
import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from mpsfsi import csr_kernels as ck
from mpsfsi import krylov
from mpsfsi.amg import PackedCycle


def laplacian_2d(k=40, shift=0.01):
    """The 5-point Laplacian on a k x k grid plus ``shift`` on the diagonal (SPD)."""
    T = sp.diags([-1.0, 2.0 + shift / 2, -1.0], [-1, 0, 1], shape=(k, k))
    return (sp.kron(T, sp.eye(k)) + sp.kron(sp.eye(k), T)).tocsr()


def scipy_cg(A, b, x0=None, M=None, rtol=1e-10, maxiter=None):
    count = [0]
    x, info = spla.cg(A, b, x0=x0, M=M, rtol=rtol, atol=0.0, maxiter=maxiter,
                      callback=lambda _: count.__setitem__(0, count[0] + 1))
    return x, count[0], info


@pytest.mark.parametrize("start", ["zero", "guess"])
def test_cg_takes_scipys_iterations_to_the_same_solution(start):
    A = laplacian_2d()
    rng = np.random.default_rng(0)
    b = rng.standard_normal(A.shape[0])
    x0 = None if start == "zero" else rng.standard_normal(A.shape[0])
    inv_diag = 1.0 / A.diagonal()
    exact = spla.spsolve(A.tocsc(), b)
    ref, ref_iterations, info = scipy_cg(A, b, x0, sp.diags(inv_diag))
    res = krylov.cg(A, b, x0, PackedCycle.direct(sp.diags(A.diagonal(), format="csr")), rtol=1e-10)
    assert info == 0 and res.converged
    # the same iteration (round-off differs only in the order of the dot products' sums)
    assert abs(res.iterations - ref_iterations) <= 1
    assert np.linalg.norm(b - A @ res.x) <= 2e-10 * np.linalg.norm(b)
    assert np.max(abs(res.x - exact)) <= 1e-7 * np.max(abs(exact))
    assert np.max(abs(res.x - ref)) <= 1e-7 * np.max(abs(exact))
    if x0 is not None:
        assert not np.shares_memory(res.x, x0)


def test_cg_on_other_formats_and_without_preconditioner():
    A = laplacian_2d(20)
    b = np.ones(A.shape[0])
    csr, bsr = krylov.cg(A, b, rtol=1e-12), krylov.cg(A.tobsr(), b, rtol=1e-12)
    assert csr.converged and bsr.converged
    assert np.max(abs(csr.x - bsr.x)) <= 1e-10 * np.max(abs(csr.x))


def test_cg_reports_no_convergence_within_maxiter():
    A = laplacian_2d()
    b = np.ones(A.shape[0])
    res = krylov.cg(A, b, maxiter=5, rtol=1e-12)
    assert res.iterations == 5 and not res.converged
    # b = 0 or an exact guess: converged in 0 iterations
    assert krylov.cg(A, np.zeros(A.shape[0])).iterations == 0
    exact = spla.spsolve(A.tocsc(), b)
    assert krylov.cg(A, b, x0=exact, rtol=1e-8).iterations == 0


def test_the_dot_products_do_not_depend_on_the_thread_count():
    rng = np.random.default_rng(1)
    A = laplacian_2d(60)
    x = rng.standard_normal(A.shape[0])
    r, p, q = rng.standard_normal((3, A.shape[0]))
    results = []
    before = numba.get_num_threads()
    try:
        for threads in sorted({1, before}):
            numba.set_num_threads(threads)
            y = np.empty_like(x)
            xx, rr = x.copy(), r.copy()
            results.append((ck.matvec_dot(A.indptr, A.indices, A.data, x, y), y,
                            ck.cg_update(xx, rr, p, q, 0.3), xx, rr))
    finally:
        numba.set_num_threads(before)
    first = results[0]
    for other in results[1:]:
        assert all(np.array_equal(a, b) for a, b in zip(first, other))
    pq, y, rr2, xx, rr = first
    assert np.allclose(y, A @ x, rtol=0, atol=1e-13 * np.max(abs(A) @ abs(x)))
    assert abs(pq - x @ (A @ x)) <= 1e-12 * (abs(x) @ (abs(A) @ abs(x)))
    assert np.array_equal(xx, x + 0.3 * p) and np.array_equal(rr, r - 0.3 * q)
    assert abs(rr2 - rr @ rr) <= 1e-12 * (rr @ rr)


def test_cg_with_a_packed_cycle_solves_in_fewer_iterations_on_any_thread_count():
    """CG preconditioned by one V-cycle, the whole solve in Numba: the exact solution, far
    fewer iterations than with the diagonal, and bitwise the same result on one thread
    and on all (the sweeps depend on the row blocks, the sums on fixed chunks)."""
    from mpsfsi.amg import VCycle, smoothed_aggregation

    A = laplacian_2d(120)
    assert A.nnz > krylov.SERIAL_MAX_NNZ            # above it, CG runs on all threads
    b = np.random.default_rng(6).standard_normal(A.shape[0])
    exact = spla.spsolve(A.tocsc(), b)
    cycle = VCycle(smoothed_aggregation(A, 0.0, 50, blocks=2), blocks=2)
    jacobi = krylov.cg(A, b, M=PackedCycle.direct(sp.diags(A.diagonal(), format="csr")), rtol=1e-10)
    results = []
    before = numba.get_num_threads()
    try:
        for threads in sorted({1, before}):
            numba.set_num_threads(threads)
            results.append(krylov.cg(A, b, M=cycle.packed(), rtol=1e-10))
    finally:
        numba.set_num_threads(before)
    res = results[0]
    assert res.converged and jacobi.converged
    assert np.max(abs(res.x - exact)) <= 1e-8 * np.max(abs(exact))
    assert res.iterations * 5 <= jacobi.iterations
    assert all(np.array_equal(res.x, other.x) and res.iterations == other.iterations for other in results[1:])
    # a small solve runs on one thread and gives the threads back
    small = laplacian_2d(20)
    assert krylov.cg(small, np.ones(small.shape[0])).converged and numba.get_num_threads() == before
    z = np.random.default_rng(7).standard_normal(A.shape[0])
    dots = []
    try:
        for threads in sorted({1, before}):
            numba.set_num_threads(threads)
            dots.append(ck.vector_dot(b, z))
    finally:
        numba.set_num_threads(before)
    assert len(set(dots)) == 1 and abs(dots[0] - b @ z) <= 1e-12 * (abs(b) @ abs(z))


def test_cg_refuses_a_preconditioner_of_another_shape():
    A = laplacian_2d(10)
    with pytest.raises(ValueError, match=r"M: a preconditioner of shape \(50, 50\)"):
        krylov.cg(A, np.ones(A.shape[0]), M=PackedCycle.direct(sp.identity(50, format="csr")))
