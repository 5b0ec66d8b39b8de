"""Tangential contact law: linear spring with Coulomb limit (Cundall–Strack)."""
import math

from numba import njit


@njit(cache=True, inline="always")
def coulomb_cap(fx, fy, fz, limit):
    """The force (fx, fy, fz) [N] cut to the magnitude ``limit`` = μ|f_n| when longer, and whether it was.
    Without a branch (selects, no division by zero), so that a loop over pairs vectorises."""
    f2 = fx * fx + fy * fy + fz * fz
    slipped = f2 > limit * limit
    scale = limit / math.sqrt(f2 if slipped else 1.0)
    return (fx * scale if slipped else fx), (fy * scale if slipped else fy), (fz * scale if slipped else fz), slipped


@njit(cache=True, inline="always")
def coulomb_spring(nx, ny, nz, vtx, vty, vtz, sx, sy, sz, dt, kt, gt, mu, fn_abs):
    """Tangential force [N] from the spring ξ = (sx, sy, sz) [m], and the updated spring; Cundall & Strack (1979).

    ξ is first rotated into the current tangent plane (projected on it and rescaled to its old
    length), then incremented by v_t dt. The trial force f_t = −k_t ξ − γ_t v_t is truncated at the
    Coulomb limit μ|f_n|, |f_n| the elastic-dissipative normal force (never the capillary force);
    when it is, ξ is reset to the value that gives exactly that force: ξ = −(f_t + γ_t v_t)/k_t.
    Returns the force on particle i (contact normal n̂ points from j to i, v_t is v_i − v_j there) and the
    new ξ. Scalars in and out: a caller in a hot loop loads and stores ξ itself (an array passed into an
    inlined function costs a reference count per call where numba does not prune it). Written with selects
    instead of branches (the same arithmetic on the path taken), so that the pair loop's block vectorises.
    """
    old2 = sx * sx + sy * sy + sz * sz
    sn = sx * nx + sy * ny + sz * nz
    px = sx - sn * nx
    py = sy - sn * ny
    pz = sz - sn * nz
    new2 = px * px + py * py + pz * pz
    turn = old2 > 0.0
    rescale = turn & (new2 > 0.0)
    scale = math.sqrt(old2 / (new2 if rescale else 1.0))
    sx = (px * scale if rescale else px) if turn else sx
    sy = (py * scale if rescale else py) if turn else sy
    sz = (pz * scale if rescale else pz) if turn else sz
    sx += vtx * dt
    sy += vty * dt
    sz += vtz * dt
    fx, fy, fz, slipped = coulomb_cap(-kt * sx - gt * vtx, -kt * sy - gt * vty, -kt * sz - gt * vtz, mu * fn_abs)
    reset = slipped & (kt > 0.0)
    kr = kt if reset else 1.0
    sx = -(fx + gt * vtx) / kr if reset else sx
    sy = -(fy + gt * vty) / kr if reset else sy
    sz = -(fz + gt * vtz) / kr if reset else sz
    return fx, fy, fz, sx, sy, sz
