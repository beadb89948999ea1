"""Numba conjugate gradients preconditioned by one V-cycle, the whole solve in one call.

A solve driven from Python calls a dozen kernels per CG iteration and four per level of
its V-cycle. On the PPE of the 2D gate (about 700 rows, ``mpsfsi run``) the calls cost
more than their sums: ``krylov.cg`` took about 0.23 ms per iteration there, mostly
between the kernels (a scratch profile). Here the iteration and the cycle run in
compiled code, on the same parallel kernels (``csr_kernels``).

The cycle comes packed (``mpsfsi.amg.PackedCycle``): levels 0..L-1 are smoothed (a
forward block Gauss-Seidel sweep from zero before the coarse correction, a backward one
after, as ``amg.VCycle``), level L is solved directly: by the dense inverse of its
matrix (``amg.dense_inverse``) up to ``amg.DENSE_MAX`` rows, else by its sparse LU
factors. Several CSR matrices are packed as one tuple (ptr_off, ent_off, indptr, indices,
data): matrix k has the row pointers indptr[ptr_off[k]:ptr_off[k + 1]] (counted from its
own first entry) and the entries ent_off[k]:ent_off[k + 1] of indices and data. Vectors
of every level (the work vectors, the coarse levels' inverse diagonals and row splits) are
packed the same way, level k at rows row_off[k]:row_off[k + 1]. A cycle of no smoothed level is the
direct solve alone: with the factors of A's diagonal, Jacobi.
"""
from . import csr_kernels as ck
from ._jit import njit_serial


@njit_serial
def csr_at(pack, k):
    """CSR arrays (indptr, indices, data) of matrix k of a pack."""
    ptr_off, ent_off, indptr, indices, data = pack
    lo, hi = ent_off[k], ent_off[k + 1]
    return indptr[ptr_off[k]:ptr_off[k + 1]], indices[lo:hi], data[lo:hi]


@njit_serial
def direct_solve(coarsest, b, x, y):
    """x = C b with a dense C (an inverse or pseudo-inverse, stored transposed) where
    ``coarsest`` holds one, else x = A^-1 b from SuperLU's factors Pr A Pc = L U
    (``scipy.sparse.linalg.splu``): ``coarsest`` = (C^T, the strictly lower part of L as
    CSR and L's inverse diagonal, the strictly upper part of U and its inverse diagonal,
    perm_r, perm_c), C^T of shape (0, 0) for the factors. y, shape of b, is scratch.
    Serial (the coarsest level)."""
    dense, l_ptr, l_idx, l_val, l_inv, u_ptr, u_idx, u_val, u_inv, perm_r, perm_c = coarsest
    n = len(b)
    if dense.shape[0] > 0:
        x[:] = 0.0
        for j in range(n):              # x += C[:, j] b_j, C stored transposed: contiguous, vectorised
            bj = b[j]
            for i in range(n):
                x[i] += dense[j, i] * bj
        return
    for k in range(n):
        y[perm_r[k]] = b[k]
    for i in range(n):
        s = y[i]
        for e in range(l_ptr[i], l_ptr[i + 1]):
            s -= l_val[e] * y[l_idx[e]]
        y[i] = s * l_inv[i]
    for i in range(n - 1, -1, -1):
        s = y[i]
        for e in range(u_ptr[i], u_ptr[i + 1]):
            s -= u_val[e] * y[u_idx[e]]
        y[i] = s * u_inv[i]
    for k in range(n):
        x[k] = y[perm_c[k]]


@njit_serial
def _level(k, fine, coarse):
    """Level k's matrix (indptr, indices, data), row split, inverse diagonal, row blocks and
    whether its pre-smoothing is fused with its residual: level 0's from ``fine``."""
    if k == 0:
        return fine
    row_off, a_pack, p_pack, r_pack, mids, inv_diags, blocks, fused = coarse
    indptr, indices, data = csr_at(a_pack, k - 1)
    lo, hi = row_off[k], row_off[k + 1]
    blk_off, starts = blocks
    return (indptr, indices, data, mids[lo:hi], inv_diags[lo:hi], starts[blk_off[k - 1]:blk_off[k]], fused[k] != 0)


@njit_serial
def vcycle(fine, coarse, coarsest, work):
    """One V-cycle from zero: x = M b at level 0 of the work vectors (x, b, r, scratch).

    Parameters
    ----------
    fine : tuple
        Level 0: (indptr, indices, data, mid, inv_diag, starts, fused) of its matrix (the
        CSR arrays with the rows split at the diagonal, ``csr_kernels.split_rows``; its
        inverse diagonal; its row blocks, ``sparse.row_blocks``; whether the forward sweep
        and the residual run as one pass, ``csr_kernels.gauss_seidel_from_zero``).
    coarse : tuple
        (row_off, a_pack, p_pack, r_pack, mids, inv_diags, blocks, fused): the levels'
        row offsets (L + 2 entries); the matrices of levels 1..L-1, the prolongations
        and restrictions of levels 0..L-1 (packs); the split rows and inverse diagonals
        of levels 1..L-1 (packed by rows); their row blocks (blk_off, starts), matrix k
        at starts[blk_off[k - 1]:blk_off[k]]; whether each level's pre-smoothing is fused.
    coarsest : tuple
        The solve of level L (:func:`direct_solve`).
    work : tuple
        (x, b, r, scratch), packed by rows; level 0's b is read, its x written.
    """
    row_off, a_pack, p_pack, r_pack, mids, inv_diags, blocks, fused = coarse
    xs, bs, rs, scratch = work
    levels = len(row_off) - 2
    for k in range(levels):
        indptr, indices, data, mid, inv_diag, starts, fuse = _level(k, fine, coarse)
        lo, hi, top = row_off[k], row_off[k + 1], row_off[k + 2]
        x, b, r = xs[lo:hi], bs[lo:hi], rs[lo:hi]
        if fuse:
            ck.gauss_seidel_from_zero(indptr, indices, data, mid, inv_diag, b, starts, x, r)
        else:
            x[:] = 0.0
            ck.gauss_seidel(indptr, indices, data, inv_diag, x, b, starts, False, scratch[lo:hi])
            ck.residual(indptr, indices, data, x, b, r)
        r_ptr, r_idx, r_val = csr_at(r_pack, k)
        ck.matvec(r_ptr, r_idx, r_val, r, bs[hi:top])
    lo, hi = row_off[levels], row_off[levels + 1]
    direct_solve(coarsest, bs[lo:hi], xs[lo:hi], scratch[lo:hi])
    for k in range(levels - 1, -1, -1):
        indptr, indices, data, mid, inv_diag, starts, fuse = _level(k, fine, coarse)
        lo, hi, top = row_off[k], row_off[k + 1], row_off[k + 2]
        p_ptr, p_idx, p_val = csr_at(p_pack, k)
        ck.matvec_add(p_ptr, p_idx, p_val, xs[hi:top], xs[lo:hi])
        ck.gauss_seidel(indptr, indices, data, inv_diag, xs[lo:hi], bs[lo:hi], starts, True, scratch[lo:hi])


@njit_serial
def cg(indptr, indices, data, b, x, rtol, maxiter, fine, coarse, coarsest, work, p, q):
    """Solve A x = b (A symmetric positive definite, CSR) by conjugate gradients
    preconditioned by :func:`vcycle`, in place of x (the initial guess).

    The iteration of ``scipy.sparse.linalg.cg`` (Hestenes-Stiefel with the preconditioned
    residual) with its stopping test on the recursive residual, |r| < rtol |b|. The
    residual r lives in level 0's b of the work vectors (the cycle's input), the
    preconditioned z = M r in its x.

    Parameters
    ----------
    indptr, indices, data : CSR arrays of A, shape (m, m)
    b : ndarray, shape (m,)
    x : ndarray, shape (m,), in/out
    rtol : float
    maxiter : int
    fine, coarse, coarsest, work
        As for :func:`vcycle`.
    p, q : ndarray, shape (m,), scratch

    Returns
    -------
    iterations : int
        Updates of x taken.
    converged : bool
        Whether |r| < rtol |b| (b = 0: x = 0, converged).
    """
    m = len(b)
    r, z = work[1][:m], work[0][:m]
    bb = ck.vector_dot(b, b)
    if bb == 0.0:
        x[:] = 0.0
        return 0, True
    ck.residual(indptr, indices, data, x, b, r)
    tol2 = rtol * rtol * bb
    rr = ck.vector_dot(r, r)
    rz_old = 0.0
    for iteration in range(maxiter):
        if rr < tol2:
            return iteration, True
        vcycle(fine, coarse, coarsest, work)
        rz = ck.vector_dot(r, z)
        if iteration == 0:
            p[:] = z
        else:
            ck.cg_direction(z, p, rz / rz_old)
        pq = ck.matvec_dot(indptr, indices, data, p, q)
        rr = ck.cg_update(x, r, p, q, rz / pq)
        rz_old = rz
    return maxiter, rr < tol2
