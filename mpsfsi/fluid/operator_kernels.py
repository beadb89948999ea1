"""MPS particle-interaction kernels: kernel function (Eq 3), number density (Eq 9),
asymmetry vector (Eq 11), gradient (Eq 4), divergence (Eq 5), Laplacian (Eq 6),
ghost-pressure interpolation, the pairwise collision model and the shear of a smooth
wall (law of the wall).

Every kernel loops (``prange``) over the destination particles ``rows`` and gathers
over their neighbour lists ``nbr[i, :cnt[i]]``, keeping the pairs with r < re; it
writes only ``out[rows]``. Prefactors such as ``D / n0`` are passed in as ``coef``.
"""
import math

import numpy as np

from .._jit import U, njit, njit_inline, prange
from .neighbour_kernels import CHUNKS, chunk, dist2, list_distances2, row3


@njit_inline
def weight(r, re):
    """Kernel function W(r) of Eq 3 (dimensionless): re / (0.85 r + 0.15 re) - 1 for r < re, else 0."""
    if r < re:
        return re / (0.85 * r + 0.15 * re) - 1.0
    return 0.0


@njit
def weights(r, re, out):
    """W(r) of Eq 3 for an array of distances ``r`` (m) into ``out``."""
    for k in prange(len(r)):
        out[k] = weight(r[k], re)



@njit_inline
def set_row3(a, i, v0, v1, v2):
    """Row i of an (n, m) array, m <= 3, from three numbers (those past m dropped)."""
    m = a.shape[1]
    a[i, 0] = v0
    if m > 1:
        a[i, 1] = v1
    if m > 2:
        a[i, 2] = v2


@njit_inline
def list_weights(x, nbr, cnt, i, re, r2, w):
    """r_ij^2 (m2) and W(r_ij) (Eq 3) over particle i's list, into r2[s] and w[s], s < cnt[i]
    (r2 may be w: then it holds W).

    The gathers of x come first, in a loop of their own: the square roots and divisions
    of W then run in a loop over contiguous arrays, which the compiler vectorises (one
    instruction for four pairs; the scalar ones are not pipelined).
    """
    list_distances2(x, nbr, cnt, i, r2)
    for s in range(U(cnt[i])):
        w[s] = weight(np.sqrt(r2[s]), re)


@njit_inline
def list_weights_over_r2(x, nbr, cnt, i, re, w_r2, w):
    """W(r_ij) (Eq 3) into w[s] and W(r_ij) / r_ij^2 (1/m2) into w_r2[s] over particle i's list,
    s < cnt[i] (w_r2 must not be w): the divisions of the gradient-type sums (Eqs 4, 5), in
    loops that vectorise (:func:`list_weights`), not in the loop over the pairs' fields."""
    list_weights(x, nbr, cnt, i, re, w_r2, w)
    for s in range(U(cnt[i])):
        w_r2[s] = w[s] / w_r2[s]


@njit
def density_and_asymmetry(x, nbr, cnt, rows, fluid, re, coef, n_out, f_out, fw_out):
    """Particle number density n_i (Eq 9) and asymmetry vector F_i (Eq 11), with its wall part.

    Parameters
    ----------
    x : ndarray, shape (n, D), m
    nbr, cnt : neighbour lists (int32)
    rows : ndarray, shape (m,), int64
        Destination particles.
    fluid : ndarray, shape (n,), bool
        Fluid particles; the others (walls, ghosts) make up the wall part.
    re : float, m
    coef : float
        D / n0 of Eq 11.
    n_out : ndarray, shape (n,), out
        n_i = sum_j W(r_ij) (dimensionless).
    f_out : ndarray, shape (n, D), out
        F_i = coef sum_j (r_j - r_i) / r_ij W(r_ij) (dimensionless).
    fw_out : ndarray, shape (n, D), out
        The part of F_i from the neighbours that are not fluid.
    """
    for c in prange(CHUNKS):
        w, cw = np.empty(nbr.shape[1]), np.empty(nbr.shape[1])
        lo, hi = chunk(c, len(rows))
        for k in range(lo, hi):
            i = U(rows[k])
            list_distances2(x, nbr, cnt, i, w)
            for s in range(U(cnt[i])):             # vectorised: W and coef W / r of each pair
                r = np.sqrt(w[s])
                w[s] = weight(r, re)
                cw[s] = coef / r * w[s]
            y0, y1, y2 = row3(x, i)
            ni = f0 = f1 = f2 = w0 = w1 = w2 = 0.0
            for s in range(U(cnt[i])):
                if w[s] > 0.0:
                    j = U(nbr[i, s])
                    t0, t1, t2 = row3(x, j)
                    t0, t1, t2 = t0 - y0, t1 - y1, t2 - y2
                    ni += w[s]
                    f0, f1, f2 = f0 + cw[s] * t0, f1 + cw[s] * t1, f2 + cw[s] * t2
                    if not fluid[j]:
                        w0, w1, w2 = w0 + cw[s] * t0, w1 + cw[s] * t1, w2 + cw[s] * t2
            n_out[i] = ni
            set_row3(f_out, i, f0, f1, f2)
            set_row3(fw_out, i, w0, w1, w2)


@njit
def laplacian(x, phi, nbr, cnt, rows, re, coef, source, out):
    """Laplacian model, Eq 6: coef sum_j (phi_j - phi_i) W(r_ij), coef = 2 D / (lambda n0),
    over the neighbours j with ``source[j]``.

    Parameters
    ----------
    x : ndarray, shape (n, D), m
    phi : ndarray, shape (n, m)
        m field components (e.g. the velocity, m/s).
    nbr, cnt, rows, re
        See :func:`density_and_asymmetry`.
    coef : float, 1/m2
    source : ndarray, shape (n,), bool
        The particles that enter the sums (all, or the fluid where a wall model
        stands in for the walls).
    out : ndarray, shape (n, m), out
        Units of phi / m2.
    """
    if phi.shape[1] > 3:
        raise ValueError("laplacian: phi has more than 3 components")
    for c in prange(CHUNKS):
        w = np.empty(nbr.shape[1])
        lo, hi = chunk(c, len(rows))
        for k in range(lo, hi):
            i = U(rows[k])
            list_weights(x, nbr, cnt, i, re, w, w)
            p0, p1, p2 = row3(phi, i)
            a0 = a1 = a2 = 0.0
            for s in range(U(cnt[i])):
                j = U(nbr[i, s])
                if not source[j]:
                    continue
                ws = coef * w[s]
                q0, q1, q2 = row3(phi, j)
                a0, a1, a2 = a0 + (q0 - p0) * ws, a1 + (q1 - p1) * ws, a2 + (q2 - p2) * ws
            set_row3(out, i, a0, a1, a2)


@njit
def divergence(x, u, nbr, cnt, rows, member, re, coef, out):
    """Divergence model, Eq 5: coef sum_j (u_j - u_i).(r_j - r_i) / r_ij^2 W(r_ij), coef = D / n0.

    The sum runs over the neighbours j with ``member[j]`` (in the PPE the others are
    mirrors whose velocity enters through the wall condition instead).

    Parameters
    ----------
    x : ndarray, shape (n, D), m
    u : ndarray, shape (n, D), m/s
    nbr, cnt, rows, re
        See :func:`density_and_asymmetry`.
    member : ndarray, shape (n,), bool
    coef : float
    out : ndarray, shape (n,), 1/s, out
    """
    for c in prange(CHUNKS):
        w_r2, w = np.empty(nbr.shape[1]), np.empty(nbr.shape[1])
        lo, hi = chunk(c, len(rows))
        for k in range(lo, hi):
            i = U(rows[k])
            list_weights_over_r2(x, nbr, cnt, i, re, w_r2, w)
            y0, y1, y2 = row3(x, i)
            v0, v1, v2 = row3(u, i)
            acc = 0.0
            for s in range(U(cnt[i])):
                j = U(nbr[i, s])
                if member[j] and w[s] > 0.0:
                    t0, t1, t2 = row3(x, j)
                    q0, q1, q2 = row3(u, j)
                    dot = (q0 - v0) * (t0 - y0) + (q1 - v1) * (t1 - y1) + (q2 - v2) * (t2 - y2)
                    acc += dot * w_r2[s]
            out[i] = coef * acc


GRADIENT_MODES = {"paper": 0, "pmin": 1, "corrected": 2}
"""Code of each ``MPSParams.gradient`` in :func:`gradient`."""

CORRECTION_MIN_DET = 0.3
"""The corrected gradient falls back to the plain difference form where det C_i is
below this to the power D: a particle with fewer neighbours than a flat free surface
leaves it (C_i = I on a full lattice; in the top row under a flat surface, for
re = 2.1 l0, diag(0.84, 0.5), det 0.42, in 2D and diag(0.83, 0.5, 0.83), det 0.35,
in 3D)."""


@njit_inline
def _solve_small(c, g, dim):
    """Solve c y = g in place of g for a 2 x 2 or 3 x 3 c (Cramer's rule); False where
    det c < CORRECTION_MIN_DET ** dim (g unchanged)."""
    if dim == 2:
        det = c[0, 0] * c[1, 1] - c[0, 1] * c[1, 0]
        if det < CORRECTION_MIN_DET ** 2:
            return False
        g0 = (c[1, 1] * g[0] - c[0, 1] * g[1]) / det
        g[1] = (c[0, 0] * g[1] - c[1, 0] * g[0]) / det
        g[0] = g0
        return True
    a = c[1, 1] * c[2, 2] - c[1, 2] * c[2, 1]
    b = c[1, 2] * c[2, 0] - c[1, 0] * c[2, 2]
    e = c[1, 0] * c[2, 1] - c[1, 1] * c[2, 0]
    det = c[0, 0] * a + c[0, 1] * b + c[0, 2] * e
    if det < CORRECTION_MIN_DET ** 3:
        return False
    y0 = (a * g[0] + (c[0, 2] * c[2, 1] - c[0, 1] * c[2, 2]) * g[1]
          + (c[0, 1] * c[1, 2] - c[0, 2] * c[1, 1]) * g[2]) / det
    y1 = (b * g[0] + (c[0, 0] * c[2, 2] - c[0, 2] * c[2, 0]) * g[1]
          + (c[0, 2] * c[1, 0] - c[0, 0] * c[1, 2]) * g[2]) / det
    y2 = (e * g[0] + (c[0, 1] * c[2, 0] - c[0, 0] * c[2, 1]) * g[1]
          + (c[0, 0] * c[1, 1] - c[0, 1] * c[1, 0]) * g[2]) / det
    g[0], g[1], g[2] = y0, y1, y2
    return True


@njit
def gradient(x, p, nbr, cnt, rows, re, coef, mode, out):
    """Gradient model, Eq 4: coef sum_j (p_j + p_i) (r_j - r_i) / r_ij^2 W(r_ij), coef = D / n0.

    ``mode`` (:data:`GRADIENT_MODES`) 0 is Eq 4 as printed. 1 uses p_j - p_min,i
    instead of p_j + p_i, where p_min,i is the smallest pressure among i and its
    neighbours within re: exact for a linear field on a full lattice and always
    repulsive (the common stable variant). 2 is the corrected gradient
    C_i^-1 coef sum_j (p_j - p_i) (r_j - r_i) / r_ij^2 W(r_ij) with the moment matrix
    C_i = coef sum_j (r_j - r_i) (r_j - r_i)^T / r_ij^2 W(r_ij): exact for a linear
    field on any particle arrangement. Where det C_i < CORRECTION_MIN_DET^D (a splash
    with few neighbours) it is the uncorrected difference.

    The p_j + p_i form pushes particles apart in proportion to the pressure: on a
    square lattice that makes a column of particles sliding along its neighbours (or
    along a wall) unstable, at a rate ~ sqrt(p / rho) / l0. The p_j - p_min form pushes
    them apart in proportion to p_i - p_min,i only; the corrected form not at all.

    Parameters
    ----------
    x : ndarray, shape (n, D), m
    p : ndarray, shape (n,), Pa
    nbr, cnt, rows, re
        See :func:`density_and_asymmetry`.
    coef : float
    mode : int
    out : ndarray, shape (n, D), Pa/m, out
    """
    dim = x.shape[1]
    for c in prange(CHUNKS):
        w_r2, w = np.empty(nbr.shape[1]), np.empty(nbr.shape[1])
        moment = np.empty((dim, dim))
        lo, hi = chunk(c, len(rows))
        for k in range(lo, hi):
            i = U(rows[k])
            list_weights_over_r2(x, nbr, cnt, i, re, w_r2, w)
            base = -p[i] if mode == 0 else p[i]
            if mode == 1:
                for s in range(U(cnt[i])):
                    j = U(nbr[i, s])
                    if w[s] > 0.0 and p[j] < base:
                        base = p[j]
            y0, y1, y2 = row3(x, i)
            g0 = g1 = g2 = 0.0
            for s in range(U(cnt[i])):
                if w[s] > 0.0:
                    j = U(nbr[i, s])
                    t0, t1, t2 = row3(x, j)
                    t0, t1, t2 = t0 - y0, t1 - y1, t2 - y2
                    f = coef * (p[j] - base) * w_r2[s]
                    g0, g1, g2 = g0 + f * t0, g1 + f * t1, g2 + f * t2
            set_row3(out, i, g0, g1, g2)
            if mode == 2:
                moment[:] = 0.0
                for s in range(U(cnt[i])):
                    if w[s] > 0.0:
                        j = U(nbr[i, s])
                        for d in range(dim):
                            for e in range(dim):
                                moment[d, e] += coef * w_r2[s] * (x[j, d] - x[i, d]) * (x[j, e] - x[i, e])
                _solve_small(moment, out[i], dim)


@njit
def shift(x, nbr, cnt, rows, re, coef, normal_limit, out):
    """Particle-shifting direction: the number-density gradient grad n_i (1/m), without
    its component along the asymmetry vector F_i (Eq 11) where |F_i| > normal_limit.

    grad n_i = 2 coef sum_j (r_j - r_i) / r_ij^2 W(r_ij) (the gradient model of Eq 4
    applied to n = 1), zero on a full lattice; shifting particles against it (down
    the density gradient) keeps them spread evenly. Near a free surface F_i points
    into the fluid and its component is dropped, so that shifting does not push the
    surface out.

    Parameters
    ----------
    x, nbr, cnt, rows, re
        See :func:`density_and_asymmetry`.
    coef : float
        D / n0.
    normal_limit : float
        |F| above which the component along F is removed.
    out : ndarray, shape (n, D), 1/m, out
    """
    for c in prange(CHUNKS):
        gw, fw = np.empty(nbr.shape[1]), np.empty(nbr.shape[1])
        lo, hi = chunk(c, len(rows))
        for k in range(lo, hi):
            i = U(rows[k])
            list_weights(x, nbr, cnt, i, re, gw, fw)   # r^2 into gw, W into fw
            for s in range(U(cnt[i])):             # vectorised: 2 coef W / r^2 and coef W / r of each pair
                gw[s], fw[s] = 2.0 * coef * fw[s] / gw[s], coef * fw[s] / np.sqrt(gw[s])
            y0, y1, y2 = row3(x, i)
            g0 = g1 = g2 = f0 = f1 = f2 = 0.0
            for s in range(U(cnt[i])):
                if fw[s] > 0.0:
                    t0, t1, t2 = row3(x, U(nbr[i, s]))
                    t0, t1, t2 = t0 - y0, t1 - y1, t2 - y2
                    g0, g1, g2 = g0 + gw[s] * t0, g1 + gw[s] * t1, g2 + gw[s] * t2
                    f0, f1, f2 = f0 + fw[s] * t0, f1 + fw[s] * t1, f2 + fw[s] * t2
            f_norm = np.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
            if f_norm > normal_limit:
                along = (g0 * f0 + g1 * f1 + g2 * f2) / f_norm ** 2
                g0, g1, g2 = g0 - along * f0, g1 - along * f1, g2 - along * f2
            set_row3(out, i, g0, g1, g2)


@njit
def wetted(x, nbr, cnt, rows, fluid, re, out):
    """Whether a fluid particle lies within ``re`` of each particle of ``rows``.

    Parameters
    ----------
    x, nbr, cnt, rows, re
        See :func:`density_and_asymmetry`.
    fluid : ndarray, shape (n,), bool
    out : ndarray, shape (n,), bool, out
    """
    for k in prange(len(rows)):
        i = U(rows[k])
        found = False
        for s in range(U(cnt[i])):
            j = U(nbr[i, s])
            if fluid[j] and dist2(x, i, j) < re * re:
                found = True
                break
        out[i] = found


@njit
def ghost_pressure(x, p, member, nbr, cnt, rows, re, rho, g, out):
    """Pressure of ghost particles from their PPE neighbours, shifted hydrostatically.

    p_i = sum_j W(r_ij) (p_j + rho g.(r_i - r_j)) / sum_j W(r_ij) over the neighbours
    j with ``member[j]`` (fluid and wall particles), exact for a hydrostatic field;
    0 if there is none.

    Parameters
    ----------
    x : ndarray, shape (n, D), m
    p : ndarray, shape (n,), Pa
    member : ndarray, shape (n,), bool
    nbr, cnt, rows, re
        See :func:`density_and_asymmetry`.
    rho : float, kg/m3
    g : ndarray, shape (D,), m/s2
    out : ndarray, shape (n,), Pa, out
    """
    dim = x.shape[1]
    for k in prange(len(rows)):
        i = U(rows[k])
        num = 0.0
        den = 0.0
        for s in range(U(cnt[i])):
            j = U(nbr[i, s])
            if not member[j]:
                continue
            r2 = 0.0
            head = 0.0
            for d in range(dim):
                t = x[i, d] - x[j, d]
                r2 += t * t
                head += g[d] * t
            w = weight(np.sqrt(r2), re)
            num += w * (p[j] + rho * head)
            den += w
        out[i] = num / den if den > 0.0 else 0.0


@njit
def collision(x, v, nbr, cnt, rows, fluid, distance, wall_distance, restitution, out):
    """Velocity change of the pairwise collision model (Koshizuka's MPS code), with walls.

    For every fluid neighbour j closer than ``distance`` that approaches i, the
    particle gets -(1 + e)/2 ((v_i - v_j).n) n, n = (r_j - r_i) / r_ij: equal masses,
    and the opposite change for j in its own row, so momentum is conserved between
    fluid particles. A wall, ghost or moving-boundary neighbour closer than
    ``wall_distance`` that i approaches is an infinite mass: i gets
    -(1 + e) ((v_i - v_j).n) n, its approach velocity reversed and scaled by e.

    Parameters
    ----------
    x : ndarray, shape (n, D), m
    v : ndarray, shape (n, D), m/s
    nbr, cnt, rows
        See :func:`density_and_asymmetry`.
    fluid : ndarray, shape (n,), bool
        Fluid particles; the others are walls.
    distance : float, m
        Contact distance between fluid particles.
    wall_distance : float, m
        Contact distance between a fluid particle and a wall particle.
    restitution : float
        Coefficient e in [0, 1].
    out : ndarray, shape (n, D), m/s, out
    """
    for c in prange(CHUNKS):
        r2 = np.empty(nbr.shape[1])
        lo, hi = chunk(c, len(rows))
        for k in range(lo, hi):
            i = U(rows[k])
            list_distances2(x, nbr, cnt, i, r2)
            y0, y1, y2 = row3(x, i)
            u0, u1, u2 = row3(v, i)
            a0 = a1 = a2 = 0.0
            for s in range(U(cnt[i])):
                j = U(nbr[i, s])
                contact = distance if fluid[j] else wall_distance
                if r2[s] < contact * contact:       # a few pairs of the list: only they read velocities
                    t0, t1, t2 = row3(x, j)
                    t0, t1, t2 = t0 - y0, t1 - y1, t2 - y2
                    q0, q1, q2 = row3(v, j)
                    vn = (u0 - q0) * t0 + (u1 - q1) * t1 + (u2 - q2) * t2
                    if vn > 0.0:
                        f = (0.5 if fluid[j] else 1.0) * (1.0 + restitution) * vn / r2[s]
                        a0, a1, a2 = a0 - f * t0, a1 - f * t1, a2 - f * t2
            set_row3(out, i, a0, a1, a2)


def _sublayer_edge(karman, b):
    """The y+ where the viscous sublayer u+ = y+ meets the log law u+ = ln(y+) / karman + b."""
    y = 11.0
    for _ in range(20):
        y -= (y - math.log(y) / karman - b) / (1 - 1 / (karman * y))
    return y


KARMAN, LOG_LAW_B = 0.41, 5.2
"""Law of the wall for a smooth wall: u+ = ln(y+) / KARMAN + LOG_LAW_B above the viscous
sublayer (u+ = y+), the two meeting at y+ = SUBLAYER_EDGE (11.06)."""
SUBLAYER_EDGE = _sublayer_edge(KARMAN, LOG_LAW_B)


@njit_inline
def friction_velocity(u, y, nu):
    """Friction velocity u* = sqrt(tau_w / rho) (m/s) of a smooth wall under a tangential
    speed ``u`` (m/s) at distance ``y`` (m) from it, in a fluid of viscosity ``nu`` (m2/s):
    u / u* = y u* / nu in the viscous sublayer, ln(y u* / nu) / KARMAN + LOG_LAW_B above it."""
    laminar = np.sqrt(nu * u / y)
    if y * laminar / nu <= SUBLAYER_EDGE:
        return laminar
    s = u / (np.log(y * laminar / nu) / KARMAN + LOG_LAW_B)      # above the root: Newton falls monotonically
    for _ in range(50):
        ln = np.log(y * s / nu) / KARMAN + LOG_LAW_B
        step = (s * ln - u) / (ln + 1.0 / KARMAN)
        s -= step
        if abs(step) <= 1e-12 * s:
            break
    return s


@njit
def wall_friction(x, v, nbr, cnt, rows, fluid, l0, nu, dt, out):
    """Velocity change (m/s) over ``dt`` of the fluid particles next to a wall under the
    shear of a smooth wall, tau_w = rho u*^2 (:func:`friction_velocity`).

    A fluid particle with a wall, ghost or moving-boundary particle nearer than 1.5 l0
    lies y = d - l0 / 2 from the wall's surface (d: the nearest such distance; the surface
    lies half-way between the lattice rows). The shear acts on the particle's face
    l0^(D-1) against its velocity relative to the wall, tangential to the wall (normal
    n: the W-weighted mean of (r_i - r_j) over those wall particles, and the wall's
    velocity their W-weighted mean velocity), so that the particle of mass rho l0^D
    decelerates at u*^2 / l0; the change is capped at the tangential speed itself.

    Parameters
    ----------
    x : ndarray, shape (n, D), m
    v : ndarray, shape (n, D), m/s
    nbr, cnt, rows
        See :func:`density_and_asymmetry`.
    fluid : ndarray, shape (n,), bool
    l0 : float, m
    nu : float, m2/s
    dt : float, s
    out : ndarray, shape (n, D), m/s, out
    """
    dim = x.shape[1]
    reach = 1.5 * l0
    for k in prange(len(rows)):
        i = U(rows[k])
        normal = np.zeros(dim)
        wall_v = np.zeros(dim)
        total = 0.0
        nearest = reach
        for s in range(U(cnt[i])):
            j = U(nbr[i, s])
            if fluid[j]:
                continue
            r = np.sqrt(dist2(x, i, j))
            if r >= reach:
                continue
            w = weight(r, reach)
            nearest = min(nearest, r)
            total += w
            for d in range(dim):
                normal[d] += w * (x[i, d] - x[j, d])
                wall_v[d] += w * v[j, d]
        for d in range(dim):
            out[i, d] = 0.0
        size = np.sqrt(np.sum(normal * normal))
        if total == 0.0 or size == 0.0 or nearest <= 0.5 * l0:
            continue
        normal /= size
        rel = v[i] - wall_v / total
        rel -= np.sum(rel * normal) * normal
        u = np.sqrt(np.sum(rel * rel))
        if u == 0.0:
            continue
        ustar = friction_velocity(u, nearest - 0.5 * l0, nu)
        change = min(dt * ustar * ustar / l0, u)
        for d in range(dim):
            out[i, d] = -change * rel[d] / u
