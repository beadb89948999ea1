"""St Venant-Kirchhoff stresses at the quadrature points (Numba): 3 x 3 algebra per point,
which NumPy spends more time dispatching than computing on a gate's few elements."""
from .._jit import njit_serial


@njit_serial
def stresses(H, lam, mu, F, E, S):
    """Deformation gradient, Green-Lagrange strain and second Piola-Kirchhoff stress from
    the displacement gradient at every quadrature point:

        F = I + H,   E = (H + H^T + H^T H) / 2,   S = lam tr(E) I + 2 mu E

    (E without the cancellation of (F^T F - I) / 2).

    Parameters
    ----------
    H : ndarray, shape (n_el, 3, 3, n_q)
        H[e, c, k, q] = du_c / dX_k (dimensionless).
    lam, mu : float
        Lame parameters, Pa.
    F, E : ndarray, shape (n_el, 3, 3, n_q), out
        Dimensionless.
    S : ndarray, shape (n_el, 3, 3, n_q), Pa, out
    """
    n_el, n_q = H.shape[0], H.shape[3]
    for e in range(n_el):
        for q in range(n_q):
            trace = 0.0
            for k in range(3):
                for m in range(3):
                    hh = 0.0
                    for c in range(3):
                        hh += H[e, c, k, q] * H[e, c, m, q]
                    E[e, k, m, q] = 0.5 * (H[e, k, m, q] + H[e, m, k, q] + hh)
                    F[e, k, m, q] = H[e, k, m, q] + (1.0 if k == m else 0.0)
                trace += E[e, k, k, q]
            for k in range(3):
                for m in range(3):
                    S[e, k, m, q] = 2.0 * mu * E[e, k, m, q] + (lam * trace if k == m else 0.0)


@njit_serial
def first_piola(F, S, dx, out):
    """First Piola-Kirchhoff stress P = F S (Pa) times the quadrature weight dx (m3) at every
    point, into ``out`` (N m): out[e, c, k, q] = dx[e, q] sum_i F[e, c, i, q] S[e, i, k, q]."""
    n_el, n_q = F.shape[0], F.shape[3]
    for e in range(n_el):
        for q in range(n_q):
            for c in range(3):
                for k in range(3):
                    p = 0.0
                    for i in range(3):
                        p += F[e, c, i, q] * S[e, i, k, q]
                    out[e, c, k, q] = p * dx[e, q]
