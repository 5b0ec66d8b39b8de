"""Tangential contact law: linear spring with Coulomb limit (Cundall–Strack)."""
import math

from numba import njit


@njit(cache=True, inline="always")
def coulomb_cap(fx, fy, fz, limit):
    """The force (fx, fy, fz) [N] cut to the magnitude ``limit`` = μ|f_n| when longer, and whether it was."""
    f2 = fx * fx + fy * fy + fz * fz
    if f2 > limit * limit:
        scale = limit / math.sqrt(f2)
        return fx * scale, fy * scale, fz * scale, True
    return fx, fy, fz, False


@njit(cache=True, inline="always")
def coulomb_spring(nx, ny, nz, vtx, vty, vtz, sx, sy, sz, dt, kt, gt, mu, fn_abs):
    """Tangential force [N] from the spring ξ = (sx, sy, sz) [m], and the updated spring; Cundall & Strack (1979).

    ξ is first rotated into the current tangent plane (projected on it and rescaled to its old
    length), then incremented by v_t dt. The trial force f_t = −k_t ξ − γ_t v_t is truncated at the
    Coulomb limit μ|f_n|, |f_n| the elastic-dissipative normal force (never the capillary force);
    when it is, ξ is reset to the value that gives exactly that force: ξ = −(f_t + γ_t v_t)/k_t.
    Returns the force on particle i (contact normal n̂ points from j to i, v_t is v_i − v_j there) and the
    new ξ. Scalars in and out: a caller in a hot loop loads and stores ξ itself (an array passed into an
    inlined function costs a reference count per call where numba does not prune it).
    """
    old2 = sx * sx + sy * sy + sz * sz
    if old2 > 0.0:
        sn = sx * nx + sy * ny + sz * nz
        sx -= sn * nx
        sy -= sn * ny
        sz -= sn * nz
        new2 = sx * sx + sy * sy + sz * sz
        if new2 > 0.0:
            scale = math.sqrt(old2 / new2)
            sx *= scale
            sy *= scale
            sz *= scale
    sx += vtx * dt
    sy += vty * dt
    sz += vtz * dt
    fx, fy, fz, slipped = coulomb_cap(-kt * sx - gt * vtx, -kt * sy - gt * vty, -kt * sz - gt * vtz, mu * fn_abs)
    if slipped and kt > 0.0:
        sx = -(fx + gt * vtx) / kt
        sy = -(fy + gt * vty) / kt
        sz = -(fz + gt * vtz) / kt
    return fx, fy, fz, sx, sy, sz
