"""Particle generation: random sequential insertion without overlap in a box or a cylindrical annulus."""
import math

import numpy as np
from numba import njit

from .errors import SceneError

BOX = 0
ANNULUS = 1


@njit(cache=True)
def _seam_distance(rho, angle):
    """Distance of a point at radius ρ, angle ``angle`` ≥ 0 from a seam (the half-plane at angle 0)."""
    if angle >= 0.5 * math.pi:
        return rho
    return rho * math.sin(angle)


@njit(cache=True)
def insert(radii, kind, lo, hi, r_in, r_out, phi_max, seed, max_attempts, pos, first):
    """Random sequential insertion: place spheres first, first+1, … at uniformly random positions inside
    the region (box [lo, hi], or annulus r_in ≤ ρ ≤ r_out, 0 ≤ φ < phi_max about the z axis through lo,
    lo[2] ≤ z ≤ hi[2]) that overlap none placed before (pos[:first] are given); a cell hash keeps each
    test local. In a sector (phi_max < 2π) a sphere also keeps clear of the two seams, so that it
    overlaps no periodic image. Stops at the first sphere that finds no room in ``max_attempts`` tries
    (a failure for the caller to report, or how a layer is filled to saturation). Returns the number
    placed and the positions."""
    np.random.seed(seed)
    n = radii.shape[0]
    rmax = radii.max()
    size = 2.0 * rmax
    if kind == BOX:
        blo0, blo1, blo2 = lo[0], lo[1], lo[2]
        bhi0, bhi1, bhi2 = hi[0], hi[1], hi[2]
    else:
        blo0, blo1, blo2 = lo[0] - r_out, lo[1] - r_out, lo[2]
        bhi0, bhi1, bhi2 = lo[0] + r_out, lo[1] + r_out, hi[2]
    nx = max(1, int((bhi0 - blo0) / size))
    ny = max(1, int((bhi1 - blo1) / size))
    nz = max(1, int((bhi2 - blo2) / size))
    sx, sy, sz = (bhi0 - blo0) / nx, (bhi1 - blo1) / ny, (bhi2 - blo2) / nz
    head = -np.ones(nx * ny * nz, np.int64)
    nxt = -np.ones(n, np.int64)
    for i in range(n):
        if i < first:
            cx = min(nx - 1, max(0, int((pos[i, 0] - blo0) / sx)))
            cy = min(ny - 1, max(0, int((pos[i, 1] - blo1) / sy)))
            cz = min(nz - 1, max(0, int((pos[i, 2] - blo2) / sz)))
            c = (cz * ny + cy) * nx + cx
            nxt[i] = head[c]
            head[c] = i
            continue
        r = radii[i]
        placed = False
        for attempt in range(max_attempts):
            if kind == BOX:
                x = lo[0] + r + np.random.random() * (hi[0] - lo[0] - 2 * r)
                y = lo[1] + r + np.random.random() * (hi[1] - lo[1] - 2 * r)
            else:
                a = r_in + r
                b = r_out - r
                rho = math.sqrt(a * a + np.random.random() * (b * b - a * a))
                phi = phi_max * np.random.random()
                if phi_max < 2.0 * math.pi:
                    if _seam_distance(rho, phi) < r or _seam_distance(rho, phi_max - phi) < r:
                        continue
                x = lo[0] + rho * math.cos(phi)
                y = lo[1] + rho * math.sin(phi)
            z = lo[2] + r + np.random.random() * (hi[2] - lo[2] - 2 * r)
            cx = min(nx - 1, max(0, int((x - blo0) / sx)))
            cy = min(ny - 1, max(0, int((y - blo1) / sy)))
            cz = min(nz - 1, max(0, int((z - blo2) / sz)))
            ok = True
            for oz in range(max(0, cz - 1), min(nz, cz + 2)):
                for oy in range(max(0, cy - 1), min(ny, cy + 2)):
                    for ox in range(max(0, cx - 1), min(nx, cx + 2)):
                        j = head[(oz * ny + oy) * nx + ox]
                        while j >= 0 and ok:
                            d = (x - pos[j, 0]) ** 2 + (y - pos[j, 1]) ** 2 + (z - pos[j, 2]) ** 2
                            if d < (r + radii[j]) ** 2:
                                ok = False
                            j = nxt[j]
            if ok:
                pos[i, 0], pos[i, 1], pos[i, 2] = x, y, z
                c = (cz * ny + cy) * nx + cx
                nxt[i] = head[c]
                head[c] = i
                placed = True
                break
        if not placed:
            return i, pos
    return n, pos


def generate(particles_table, geometry, seed):
    """Radii uniform in [radius_min, radius_max] and non-overlapping random centres (seeded)."""
    count = particles_table["count"]
    rng = np.random.default_rng(seed)
    radii = rng.uniform(particles_table["radius_min"], particles_table["radius_max"], count)
    region = particles_table["region"]
    if region["kind"] == "box":
        lower, upper = region["lower"], region["upper"]
        if lower is None or upper is None:
            if geometry["kind"] != "box":
                raise SceneError("particles.region", "give lower and upper (no box geometry to fill)")
            lower, upper = lower or geometry["lower"], upper or geometry["upper"]
        lo, hi = np.array(lower, float), np.array(upper, float)
        if np.any(hi - lo <= 2 * radii.max()):
            raise SceneError("particles.region.upper", "region narrower than a particle diameter", list(hi))
        kind, r_in, r_out = BOX, 0.0, 0.0
    else:
        lo = np.array(region["center"], float)
        hi = lo + np.array([0.0, 0.0, region["height"]])
        kind, r_in, r_out = ANNULUS, region["radius_inner"], region["radius_outer"]
    placed, pos = insert(radii, kind, lo, hi, r_in, r_out, 2.0 * math.pi, int(seed), 2000, np.zeros((count, 3)), 0)
    if placed < count:
        raise SceneError("particles.count", f"only {placed} particles fit in the region without overlap "
                         "(enlarge particles.region or lower the count)", count)
    return pos, radii
