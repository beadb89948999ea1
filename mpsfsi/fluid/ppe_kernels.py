"""Assembly of the PPE (Eqs 6 and 8) as CSR, in two passes (count, then fill, which also
sums the wall (ghost) part of its right-hand side).

Row k belongs to particle ``rows[k]``, a PPE member (a fluid, wall or moving-wall
particle). The matrix has one row per member at every step, so that its size and
pattern change slowly and a preconditioner can be reused across steps. A member off
the free surface has the negated Laplacian of Eq 6,

    a_kk = shift + sum_j c W(r_ij),  a_kl = -c W(r_ij) for j = rows[l] off the surface,

over its member neighbours j, with c = 2 D / (lambda n0). Free-surface neighbours
(p = 0, Dirichlet) add to the diagonal only, and so, optionally, do the neighbours a
fluid row lacks near the free surface, as air at p = 0: a_kk += c (n0 - n_i) where its
number density n_i < n0 (``MPSParams.missing_neighbours = 'air'``). A free-surface member has the row
``a_kk = diag_surface`` and nothing else (its right-hand side is 0, so p = 0).
The matrix is symmetric; the diagonal ``shift`` (artificial compressibility) makes
it positive definite even for a region without free surface.

Ghost neighbours j (not members) enter Eq 6 as Neumann mirrors whose pressure
p_j = p_i + rho / dt (u*_i - u_j).(r_j - r_i) carries the projection's wall condition
dp/dn = rho / dt (u* - u_wall).n (at rest u* = g dt: the hydrostatic p_j = p_i +
rho g.(r_j - r_i)). Their terms c W (p_j - p_i) do not depend on the unknowns and
go to the right-hand side (:func:`fill_matrix` sums them), so near-wall particles see a
full stencil and the matrix stays symmetric. The wall condition replaces the
ghosts' share of the divergence of Eq 8 (see ``operator_kernels.divergence``).
"""
import numpy as np

from .._jit import U, njit, prange
from .neighbour_kernels import CHUNKS, chunk, list_distances2
from .operator_kernels import list_weights, weight

NOT_FINITE = 1
"""Status of :func:`fill_matrix`: a matrix entry is NaN or infinite."""


@njit
def count_entries(x, nbr, cnt, rows, row_of, surface, re, counts):
    """Entries per matrix row (the diagonal plus one per unknown neighbour within re).

    Parameters
    ----------
    x : ndarray, shape (n, D), m
    nbr, cnt : neighbour lists (int32)
    rows : ndarray, shape (m,), int64
        Particle of each row (the PPE members).
    row_of : ndarray, shape (n,), int64
        Row of each particle, -1 for non-members.
    surface : ndarray, shape (n,), bool
        Free-surface flags (Eqs 10-11).
    re : float, m
        Laplacian radius.
    counts : ndarray, shape (m,), int64, out
    """
    re2 = re * re
    for c in prange(CHUNKS):
        d2 = np.empty(nbr.shape[1])
        first, last = chunk(c, len(rows))
        for k in range(first, last):
            i = U(rows[k])
            entries = U(1)
            if not surface[i]:
                list_distances2(x, nbr, cnt, i, d2)
                for s in range(U(cnt[i])):
                    j = U(nbr[i, s])
                    # fill_matrix's test, without a branch
                    entries += U(row_of[j] >= 0) & U(not surface[j]) & U(d2[s] < re2)
            counts[k] = entries


@njit
def fill_matrix(x, u, nbr, cnt, rows, row_of, surface, fluid, re, coef, shift, diag_surface, wall_u, indptr,
                indices, data, mirrors, air_n0):
    """Fill the CSR arrays whose row pointers ``indptr`` come from :func:`count_entries`, and
    the ghost mirrors' part of the right-hand side in the same pass over the lists.

    Row k's mirror term (particle i off the free surface) is

        mirrors[k] = coef sum_j W(r_ij) (u_i - u_j).(r_j - r_i)

    over its ghost neighbours j (``row_of[j] < 0``); times rho / dt it is the part
    c W (p_j - p_i) of Eq 6 that a mirror pressure contributes, moved to the right-hand
    side of -<lap p> (so it is added to the PPE right-hand side with the sign shown). A
    wall row's sum is coef sum_j W(r_ij) wall_u.(r_j - r_i), the same for every wall: a
    wall beside the ghosts of another, moving wall (a floor under a gate) must not feel
    their relative motion. wall_u = 0 makes a wall row's mirrors p_j = p_i, wall_u = g dt
    hydrostatic, p_j = p_i + rho g.(r_j - r_i). A surface row's term is 0.

    Parameters
    ----------
    x, nbr, cnt, rows, row_of, surface, re
        See :func:`count_entries`.
    u : ndarray, shape (n, D), m/s
        Predicted velocities u* (prescribed ones for walls).
    fluid : ndarray, shape (n,), bool
        Fluid particles.
    coef : float, 1/m2
        2 D / (lambda n0) of Eq 6.
    shift : float, 1/m2
        Added to the diagonal of every row off the free surface.
    diag_surface : float, 1/m2
        Diagonal of a free-surface row.
    wall_u : ndarray, shape (D,), m/s
        Velocity whose head gives a wall row's mirrors.
    indptr : ndarray, shape (m + 1,), int64
    indices : ndarray, shape (nnz,), int32, out
        Column indices; each row holds the diagonal first, then the columns below it
        in neighbour-list order, then those above it in reverse order (the order of
        ``mpsfsi.sparse.split_rows``, which then only reads the rows).
    data : ndarray, shape (nnz,), 1/m2, out
    mirrors : ndarray, shape (m,), 1/s, out
    air_n0 : float
        n0 of the Laplacian's radius, or 0. Where it exceeds the number density n_i of a
        fluid row (the sum of W over all its neighbours within re), the neighbours it lacks
        count as air at p = 0: a_kk += coef (air_n0 - n_i) (``MPSParams.missing_neighbours``).

    Returns
    -------
    status : int
        0, or NOT_FINITE if an entry is not finite.
    """
    re2 = re * re
    dim = x.shape[1]
    bad = 0
    for c in prange(CHUNKS):
        r2, w = np.empty(nbr.shape[1]), np.empty(nbr.shape[1])
        first, last = chunk(c, len(rows))
        for k in range(first, last):
            i = U(rows[k])
            low, high = U(indptr[k] + 1), U(indptr[k + 1] - 1)
            diag = diag_surface
            mirror = 0.0
            if not surface[i]:
                diag = shift
                fluid_row = fluid[i]
                list_weights(x, nbr, cnt, i, re, r2, w)
                present = 0.0
                for s in range(U(cnt[i])):
                    if r2[s] >= re2:            # count_entries' test (W may round to 0 at r = re)
                        continue
                    present += w[s]
                    j = U(nbr[i, s])
                    if row_of[j] < 0:
                        head = 0.0
                        for d in range(dim):
                            head += ((u[i, d] - u[j, d]) if fluid_row else wall_u[d]) * (x[j, d] - x[i, d])
                        mirror += w[s] * head
                        continue
                    ws = coef * w[s]
                    diag += ws
                    if not surface[j]:
                        col = row_of[j]
                        if col < k:
                            indices[low] = col
                            data[low] = -ws
                            low += U(1)
                        else:
                            indices[high] = col
                            data[high] = -ws
                            high -= U(1)
                if fluid_row and present < air_n0:
                    diag += coef * (air_n0 - present)
            indices[indptr[k]] = k
            data[indptr[k]] = diag
            mirrors[k] = coef * mirror
            if not np.isfinite(diag):
                bad += 1
    return NOT_FINITE if bad > 0 else 0


@njit
def dirichlet_source(x, nbr, cnt, rows, row_of, surface, re, coef, p_fixed, out):
    """Add the known pressures of Dirichlet neighbours to the rows off the free surface.

    Row k (particle i off the surface) gets out[k] += sum_j c W(r_ij) p_fixed[j] over its
    member neighbours j on the surface: the part of Eq 6 that :func:`fill_matrix` leaves
    out of the matrix, for surface values other than 0.

    Parameters
    ----------
    x, nbr, cnt, rows, row_of, surface, re
        See :func:`count_entries`.
    coef : float, 1/m2
        2 D / (lambda n0) of Eq 6.
    p_fixed : ndarray, shape (n,), Pa
        The Dirichlet value of each surface particle.
    out : ndarray, shape (m,), Pa/m2, in/out
    """
    dim = x.shape[1]
    for k in prange(len(rows)):
        i = U(rows[k])
        if surface[i]:
            continue
        acc = 0.0
        for s in range(U(cnt[i])):
            j = U(nbr[i, s])
            if row_of[j] < 0 or not surface[j] or p_fixed[j] == 0.0:
                continue
            r2 = 0.0
            for d in range(dim):
                r2 += (x[j, d] - x[i, d]) ** 2
            acc += coef * weight(np.sqrt(r2), re) * p_fixed[j]
        out[k] += acc


@njit
def zero_rows(indptr, indices, data, zero, diag, out):
    """The values of a square CSR matrix with the rows and columns ``zero`` replaced by p = 0
    rows, in its own pattern: out[e] = diag on the diagonal of such a row, 0 elsewhere in
    its row and column, data[e] otherwise (D A D + diag(zero) diag, D = diag(~zero)).

    Parameters
    ----------
    indptr, indices, data : CSR arrays of A, shape (m, m)
    zero : ndarray, shape (m,), bool
    diag : float
    out : ndarray, shape (nnz,), out
    """
    for k in prange(len(zero)):
        for e in range(U(indptr[k]), U(indptr[k + 1])):
            j = U(indices[e])
            if zero[k]:
                out[e] = diag if j == U(k) else 0.0
            elif zero[j]:
                out[e] = 0.0
            else:
                out[e] = data[e]
