"""One touching sphere pair: contact kinematics, then the normal and tangential laws (shared by the CPU
force pass and the CUDA pair kernel, so the pair physics exists once)."""
import math

from numba import njit

from .normal import linear_spring_dashpot
from .tangential import coulomb_spring


@njit(cache=True, inline="always")
def sphere_contact(d0, d1, d2, dist2, rsum, ri, rj, vi0, vi1, vi2, wi0, wi1, wi2, vj0, vj1, vj2, wj0, wj1, wj2,
                   kn, gn, kt, gt, mu, tension, friction, sx, sy, sz, dt):
    """Forces of the touching pair (i, j), d = x_i − x_j' (j's image), |d|² = dist2 < (r_i + r_j)² = rsum².

    n̂ = d/|d|, overlap δ = r_i + r_j − |d|, lever arms a_i = r_i − δ/2, a_j = r_j − δ/2 (contact point
    halfway through the overlap); contact velocity v_c = v_i − v_j − (a_i ω_i + a_j ω_j) × n̂, v_n = v_c·n̂.
    The normal force f_n n̂ (``linear_spring_dashpot``, kn [N/m], gn [kg/s]) and, with ``friction``, the
    tangential force f_t of the spring ξ = (sx, sy, sz) [m] (``coulomb_spring``; kt, gt, μ) and the
    lever m = n̂ × f_t, so that the torque on i is −a_i m and on j −a_j m (in i's frame).
    Returns (n̂, f_n, f_t, m, a_i, a_j, ξ'), ξ' the updated spring; f_t = m = 0 and ξ' = ξ without friction."""
    dist = math.sqrt(dist2)
    inv = 1.0 / dist
    n0, n1, n2 = d0 * inv, d1 * inv, d2 * inv
    overlap = rsum - dist
    ai = ri - 0.5 * overlap
    aj = rj - 0.5 * overlap
    s0 = ai * wi0 + aj * wj0
    s1 = ai * wi1 + aj * wj1
    s2 = ai * wi2 + aj * wj2
    c0 = vi0 - vj0 - (s1 * n2 - s2 * n1)
    c1 = vi1 - vj1 - (s2 * n0 - s0 * n2)
    c2 = vi2 - vj2 - (s0 * n1 - s1 * n0)
    vn = c0 * n0 + c1 * n1 + c2 * n2
    fn = linear_spring_dashpot(overlap, vn, kn, gn, tension)
    t0, t1, t2 = 0.0, 0.0, 0.0
    m0, m1, m2 = 0.0, 0.0, 0.0
    if friction:
        t0, t1, t2, sx, sy, sz = coulomb_spring(n0, n1, n2, c0 - vn * n0, c1 - vn * n1, c2 - vn * n2, sx, sy, sz,
                                                dt, kt, gt, mu, abs(fn))
        m0 = n1 * t2 - n2 * t1
        m1 = n2 * t0 - n0 * t2
        m2 = n0 * t1 - n1 * t0
    return n0, n1, n2, fn, t0, t1, t2, m0, m1, m2, ai, aj, sx, sy, sz


@njit(cache=True, inline="always")
def release_contact(k, touch, xi, friction):
    """Pair k no longer touches: its contact flag and (with ``friction``) its tangential spring xi[k] back to 0."""
    if touch[k]:
        touch[k] = 0
        if friction:
            xi[k, 0] = 0.0
            xi[k, 1] = 0.0
            xi[k, 2] = 0.0
