"""PPE matrix (Eqs 6, 8): symmetric positive definite CSR; Krylov solves match a direct solve."""
import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from mpsfsi.fluid import ppe
from mpsfsi.fluid.neighbours import NeighbourList
from mpsfsi.fluid.operators import lattice_constants
from mpsfsi.fluid.particles import Particles
from mpsfsi.fluid.seeding import box_tank, fluid_block
from mpsfsi.fluid.solver import MPSParams, MPSSolver


def system(dim, shift=1e-3, seed=0, hi=None):
    """A jittered water block (default 12 x 8 or 7 x 6 x 5 l0) whose top two rows are Dirichlet (free surface)."""
    l0, re = 1.0, 4.01
    hi = hi or ((12.0, 8.0) if dim == 2 else (7.0, 6.0, 5.0))
    x = fluid_block(np.zeros(dim), hi, l0).x
    x += 0.15 * np.random.default_rng(seed).uniform(-1, 1, x.shape)
    nl = NeighbourList(x.min(0) - 1, x.max(0) + 1, re)
    nl.build(x)
    rows = np.arange(len(x))
    surface = x[:, 1] >= hi[1] - 2 * l0
    c = lattice_constants(dim, re, l0)
    coef = 2 * dim / (c.lam * c.n0)
    return ppe.assemble(x, nl.nbr, nl.cnt, rows, rows, surface, re, coef, shift, coef * c.n0)[0]


@pytest.mark.parametrize("dim", [2, 3])
def test_matrix_is_symmetric_positive_definite(dim):
    A = system(dim)
    # W(r_ij) and W(r_ji) come from the same squared differences: symmetry is exact
    assert abs(A - A.T).max() == 0.0
    assert np.linalg.eigvalsh(A.toarray()).min() > 0


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("method", ppe.SOLVERS)
def test_solution_matches_direct_solve(dim, method):
    A = system(dim)
    b = np.random.default_rng(1).standard_normal(A.shape[0])
    exact = spla.spsolve(A.tocsc(), b)
    res = ppe.solve(A, b, method, tol=1e-12, maxiter=2000)
    assert res.converged and res.residual <= 2e-12
    # relative residual 1e-12 times the condition number (~1e3 for this size) stays below 1e-8
    np.testing.assert_allclose(res.p, exact, rtol=0, atol=1e-8 * np.abs(exact).max())


def test_amg_needs_fewer_iterations_than_jacobi():
    A = system(2, shift=0.0)
    b = np.ones(A.shape[0])
    assert ppe.solve(A, b, "amg", 1e-10).iterations < ppe.solve(A, b, "jacobi", 1e-10).iterations


@pytest.mark.parametrize("dim, hi", [(2, (60.0, 40.0)), (3, (16.0, 14.0, 12.0))])
def test_the_coarsening_keeps_the_near_neighbours_strong(dim, hi):
    """With every neighbour within re strong (theta = 0) an aggregate spans a stencil: the
    coarse level is smaller and CG needs more iterations than with theta = amg_strength(n0)."""
    A = system(dim, shift=0.0, hi=hi)
    b = np.ones(A.shape[0])
    n0 = lattice_constants(dim, 4.01, 1.0).n0
    near, every = (ppe.solve(A, b, "amg", 1e-10, theta=t) for t in (ppe.amg_strength(n0), 0.0))
    assert near.converged and every.converged
    assert near.iterations < every.iterations


def test_zero_right_hand_side_and_non_convergence():
    A = system(2)
    res = ppe.solve(A, np.zeros(A.shape[0]), "amg")
    assert res.converged and res.iterations == 0 and not res.p.any()
    res = ppe.solve(A, np.ones(A.shape[0]), "jacobi", tol=1e-14, maxiter=1)
    assert not res.converged and res.residual > 1e-14


def test_reused_hierarchy_on_a_changed_matrix():
    """A hierarchy built for one matrix preconditions a perturbed, permuted one: CG still converges."""
    hi = (40.0, 30.0)                                  # 1,200 rows: more than ppe.MAX_COARSE, two levels
    A = system(2, hi=hi)
    assert len(ppe.amg_hierarchy(A, 0.0).levels) > 1
    solver = ppe.PPESolver("amg", 1e-10, 500, amg_reuse=10)
    b = np.random.default_rng(2).standard_normal(A.shape[0])
    first = solver.solve(A, b)
    perm = np.random.default_rng(3).permutation(A.shape[0])
    B = system(2, seed=1, hi=hi)[perm][:, perm]        # other jitter, rows permuted (a re-sort)
    second = solver.solve(B, b[perm], ids=perm)
    assert first.rebuilt and not second.rebuilt and solver.builds == 1
    assert second.converged
    # a nearby matrix's hierarchy is still a good preconditioner: at most GROWTH times the iterations + 2
    assert second.iterations <= solver.GROWTH * first.iterations + 2
    np.testing.assert_allclose(B @ second.p, b[perm], atol=1e-8 * np.abs(b).max())


def test_unknown_method():
    with pytest.raises(ValueError, match="method = 'lu'"):
        ppe.solve(system(2), np.ones(3), "lu")


def test_solver_raises_on_a_non_converged_solve():
    l0 = 0.02
    tank = ((0.0, 0.0), (0.2, 0.2))
    parts = Particles.concatenate(box_tank(*tank, l0), fluid_block((0, 0), (0.2, 0.1), l0, tank=tank))
    solver = MPSSolver(parts, MPSParams(l0=l0, dim=2, ppe_solver="jacobi", ppe_maxiter=1, ppe_tol=1e-12))
    with pytest.raises(ppe.PPEConvergenceError, match=r"step 1 .*relative residual .*ppe_maxiter = 1"):
        solver.step()


def test_a_small_ppe_still_coarsens():
    """Below ppe.MAX_COARSE rows the hierarchy goes down to SMALL_COARSE rows (a dense coarse
    solve), not one sparse LU of the whole PPE, which every changed matrix would refactorise."""
    A = system(2, hi=(20.0, 15.0))                   # 300 rows
    levels = ppe.amg_hierarchy(A, 0.0).levels
    assert A.shape[0] < ppe.MAX_COARSE and len(levels) > 1
    assert levels[-1].A.shape[0] <= ppe.SMALL_COARSE


def test_zero_rows_replaces_rows_and_columns_in_the_same_pattern():
    """The active-set pass's matrix (``ppe_kernels.zero_rows``): D A D + diag(zero) d with
    D = diag(~zero), in A's own pattern."""
    from mpsfsi.fluid import ppe_kernels

    rng = np.random.default_rng(11)
    A = sp.random(80, 80, density=0.1, random_state=rng, format="csr")
    A = (A + A.T + sp.eye(80)).tocsr()
    zero = rng.random(80) < 0.3
    out = np.empty_like(A.data)
    ppe_kernels.zero_rows(A.indptr, A.indices, A.data, zero, 7.5, out)
    D = sp.diags((~zero).astype(float))
    reference = (D @ A @ D + sp.diags(7.5 * zero)).toarray()
    np.testing.assert_array_equal(sp.csr_matrix((out, A.indices, A.indptr), shape=A.shape).toarray(), reference)
