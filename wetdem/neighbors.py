"""Cell list + Verlet half list (i < j) with a skin, contact-history carry-over and locality re-sorting.

The list holds every pair closer than r_i + r_j + reach, reach = largest interaction range + skin. It is
rebuilt when a particle has moved more than half the skin since the last build, so no pair inside its
interaction range can be missed in between. Pairs found through a periodic boundary carry the image
code of j (translation table in :class:`~wetdem.state.Periodic`).
"""
import math
from collections import namedtuple

import numpy as np
from numba import njit, prange

from .state import NO_IMAGE, ROTATE_BACK, ROTATE_ON, image_position

Grid = namedtuple("Grid", [
    "cell_start",   # (cap + 1,) int64, CSR offsets of the cells
    "items",        # (N,) int64, particles sorted by cell
    "cell_of",      # (N,) int64, cell of each particle
    "order",        # (N,) int64, new → old index of a re-sort
    "new_of_old",   # (N,) int64, old → new index of a re-sort
    "shape",        # (3,) int64, cells per axis of the current grid
    "origin",       # (3,) m, lower corner of the grid
    "size",         # (3,) m, cell edge per axis
])

Scratch = namedtuple("Scratch", ["v3", "v1", "i64", "i32", "w1", "w3", "w3f", "wrap", "chunk"])


def make_grid(n, cell_capacity):
    return Grid(np.zeros(cell_capacity + 1, np.int64), np.zeros(n, np.int64), np.zeros(n, np.int64),
                np.arange(n, dtype=np.int64), np.arange(n, dtype=np.int64), np.ones(3, np.int64),
                np.zeros(3), np.ones(3))


def make_scratch(n, n_walls, n_chunks):
    return Scratch(np.zeros((n, 3)), np.zeros(n), np.zeros(n, np.int64), np.zeros(n, np.int32),
                   np.zeros((n, n_walls), np.uint8), np.zeros((n, n_walls, 3)), np.zeros((n, n_walls)),
                   np.full(n, NO_IMAGE, np.int8), np.zeros(n_chunks, np.int64))


@njit(cache=True)
def layout_grid(pos, cell_size, periodic, grid):
    """Choose the cell grid for the centres ``pos`` (``shape_grid`` over their extent per axis). Returns the
    number of cells."""
    lo0, lo1, lo2 = np.inf, np.inf, np.inf
    hi0, hi1, hi2 = -np.inf, -np.inf, -np.inf
    for i in range(pos.shape[0]):
        lo0, hi0 = min(lo0, pos[i, 0]), max(hi0, pos[i, 0])
        lo1, hi1 = min(lo1, pos[i, 1]), max(hi1, pos[i, 1])
        lo2, hi2 = min(lo2, pos[i, 2]), max(hi2, pos[i, 2])
    return shape_grid(lo0, lo1, lo2, hi0, hi1, hi2, cell_size, periodic, grid)


@njit(cache=True)
def shape_grid(lo0, lo1, lo2, hi0, hi1, hi2, cell_size, periodic, grid):
    """Choose the cell grid: cells no smaller than ``cell_size``, covering the centres (which lie within
    (lo0, lo1, lo2) … (hi0, hi1, hi2) [m]) or the periodic box along periodic axes, at most as many cells as
    ``grid`` holds (cells are enlarged along open axes when the particles spread out). Returns the number
    of cells."""
    cap = grid.cell_start.shape[0] - 1
    size = cell_size
    lower = (lo0, lo1, lo2)
    upper = (hi0, hi1, hi2)
    while True:
        for a in range(3):
            wraps = False
            if periodic is not None:
                wraps = periodic.mask[a] != 0
            if wraps:
                grid.origin[a] = periodic.lower[a]
                extent = periodic.length[a]
                nc = max(1, int(extent / cell_size))
            else:
                grid.origin[a] = lower[a]
                extent = max(upper[a] - lower[a], 0.0)
                nc = max(1, int(extent / size))
            grid.shape[a] = nc
            grid.size[a] = max(extent / nc, cell_size)
        total = grid.shape[0] * grid.shape[1] * grid.shape[2]
        if total <= cap:
            return total
        size *= 1.2


@njit(cache=True, inline="always")
def _seam_distance(x, y, c, s):
    """Distance of the point (x, y) from the seam half-plane at angle ψ (cos ψ = c, sin ψ = s) about the
    z axis, for a point on the inner side of the sector (angle measured from that seam into it)."""
    along = x * c + y * s
    across = abs(y * c - x * s)
    if along >= 0.0:
        return across
    return math.sqrt(x * x + y * y)


@njit(cache=True)
def _cell_coord(x, origin, size, nc):
    c = int((x - origin) / size)
    if c < 0:
        return 0
    if c >= nc:
        return nc - 1
    return c


@njit(cache=True, inline="always")
def cell_index(i, pos, origin, size, shape):
    """The cell of particle i in the grid of ``origin`` [m], cell edges ``size`` [m] and ``shape`` cells per
    axis (a centre outside the grid goes to the nearest cell)."""
    cx = _cell_coord(pos[i, 0], origin[0], size[0], shape[0])
    cy = _cell_coord(pos[i, 1], origin[1], size[1], shape[1])
    cz = _cell_coord(pos[i, 2], origin[2], size[2], shape[2])
    return (cz * shape[1] + cy) * shape[0] + cx


@njit(cache=True)
def bin_particles(pos, grid, n_cells):
    """Counting sort of the particles into the cells: ``grid.items`` lists them cell by cell."""
    n = pos.shape[0]
    start = grid.cell_start
    for c in range(n_cells + 1):
        start[c] = 0
    for i in range(n):
        c = cell_index(i, pos, grid.origin, grid.size, grid.shape)
        grid.cell_of[i] = c
        start[c + 1] += 1
    for c in range(n_cells):
        start[c + 1] += start[c]
    for i in range(n):
        c = grid.cell_of[i]
        grid.items[start[c]] = i
        start[c] += 1
    for c in range(n_cells, 0, -1):
        start[c] = start[c - 1]
    start[0] = 0


@njit(cache=True, inline="always")
def _scan_cell(cell, i, d0, d1, d2, code, fixed, ri, radius, carrier, reach, pos, grid, partner, image, count,
               limit):
    """Append the pairs of i with the particles j > i of one cell that lie within r_i + r_j + reach of
    the point d (i's centre, or its image); pairs of two rough-wall particles (``carrier`` >= 0) are skipped.
    Returns the count (entries at ``limit`` and beyond only counted)."""
    for k in range(grid.cell_start[cell], grid.cell_start[cell + 1]):
        j = grid.items[k]
        if j <= i or (fixed and carrier[j] >= 0):
            continue
        e0 = d0 - pos[j, 0]
        e1 = d1 - pos[j, 1]
        e2 = d2 - pos[j, 2]
        cut = ri + radius[j] + reach
        if e0 * e0 + e1 * e1 + e2 * e2 < cut * cut:
            if count < limit:
                partner[count] = j
                image[count] = code
            count += 1
    return count


@njit(cache=True)
def _seam_scan(i, q0, q1, q2, code, radius, carrier, reach, pos, grid, partner, image, count, limit):
    """Pairs of i with the particles j > i near the point q (i's centre turned across a seam): their
    distance |q − x_j| is the distance from i to j's image of code ``code``. Returns the new count."""
    nx, ny, nz = grid.shape[0], grid.shape[1], grid.shape[2]
    cx = _cell_coord(q0, grid.origin[0], grid.size[0], nx)
    cy = _cell_coord(q1, grid.origin[1], grid.size[1], ny)
    cz = _cell_coord(q2, grid.origin[2], grid.size[2], nz)
    ri = radius[i]
    fixed = carrier[i] >= 0
    for z in range(max(cz - 1, 0), min(cz + 2, nz)):
        for y in range(max(cy - 1, 0), min(cy + 2, ny)):
            for x in range(max(cx - 1, 0), min(cx + 2, nx)):
                count = _scan_cell((z * ny + y) * nx + x, i, q0, q1, q2, code, fixed, ri, radius, carrier, reach,
                                   pos, grid, partner, image, count, limit)
    return count


@njit(cache=True, inline="always")
def particle_pairs(i, pos, radius, carrier, reach, grid, periodic, seam_cut, ca, sa, partner, image, count, limit):
    """Append the pairs (i, j > i) of particle i: the 27 cells around its own, through the periodic box
    faces, and (``seam_cut`` > 0: r_largest + reach in a sector) across the seams. Returns the count."""
    nx, ny, nz = grid.shape[0], grid.shape[1], grid.shape[2]
    fixed = carrier[i] >= 0
    c = grid.cell_of[i]
    cx = c % nx
    cy = (c // nx) % ny
    cz = c // (nx * ny)
    xi0, xi1, xi2, ri = pos[i, 0], pos[i, 1], pos[i, 2], radius[i]
    for oz in range(-1, 2):
        z = cz + oz
        sz = 0
        if z < 0 or z >= nz:
            if periodic is None:
                continue
            if not periodic.mask[2]:
                continue
            sz = -1 if z < 0 else 1
            z -= sz * nz
        for oy in range(-1, 2):
            y = cy + oy
            sy = 0
            if y < 0 or y >= ny:
                if periodic is None:
                    continue
                if not periodic.mask[1]:
                    continue
                sy = -1 if y < 0 else 1
                y -= sy * ny
            for ox in range(-1, 2):
                x = cx + ox
                sx = 0
                if x < 0 or x >= nx:
                    if periodic is None:
                        continue
                    if not periodic.mask[0]:
                        continue
                    sx = -1 if x < 0 else 1
                    x -= sx * nx
                code = (sx + 1) * 9 + (sy + 1) * 3 + (sz + 1)
                d0 = xi0
                d1 = xi1
                d2 = xi2
                if periodic is not None:
                    if code != NO_IMAGE:
                        d0 -= periodic.shift[code, 0]
                        d1 -= periodic.shift[code, 1]
                        d2 -= periodic.shift[code, 2]
                count = _scan_cell((z * ny + y) * nx + x, i, d0, d1, d2, code, fixed, ri, radius, carrier,
                                   reach, pos, grid, partner, image, count, limit)
    if seam_cut > 0.0:
        # i near the seam φ = 0 meets j near φ = α through j's image turned by −α, and i near the
        # seam φ = α meets j near φ = 0 through j's image turned by +α
        cut = ri + seam_cut
        if _seam_distance(xi0, xi1, 1.0, 0.0) < cut:
            count = _seam_scan(i, ca * xi0 - sa * xi1, sa * xi0 + ca * xi1, xi2, ROTATE_BACK, radius, carrier,
                               reach, pos, grid, partner, image, count, limit)
        if _seam_distance(xi0, xi1, ca, sa) < cut:
            count = _seam_scan(i, ca * xi0 + sa * xi1, -sa * xi0 + ca * xi1, xi2, ROTATE_ON, radius, carrier,
                               reach, pos, grid, partner, image, count, limit)
    return count


@njit(cache=True, parallel=True)
def build_pairs(pos, radius, carrier, reach, grid, periodic, start, partner, image, chunk_count):
    """Half Verlet list of all pairs i < j with |x_i − x_j| < r_i + r_j + reach (full 27-cell stencil),
    through the periodic box faces or the seams of a sector; pairs of two rough-wall particles (``carrier``
    >= 0: moved by their walls) are left out (they exert nothing on each other that could move them).

    The particles are split into C = len(chunk_count) equal index ranges, scanned in parallel, each
    into its own 1/C of the pair arrays; then the regions are closed up in chunk order. Each particle's
    pairs come out in the same order whatever C, so the list is the same, bit for bit, for any thread
    count. Returns the number of pairs, or −(needed) when a region is too small (nothing is lost then:
    the caller grows the arrays and builds again)."""
    n = pos.shape[0]
    cap = partner.shape[0]
    n_chunks = chunk_count.shape[0]
    seam_cut = 0.0
    ca, sa = 1.0, 0.0
    if periodic is not None:
        sector = periodic.sector[0]
        if sector > 0.0:
            r_largest = 0.0
            for i in range(n):
                r_largest = max(r_largest, radius[i])
            seam_cut = r_largest + reach
            ca, sa = math.cos(sector), math.sin(sector)
    for c in prange(n_chunks):
        base = cap * c // n_chunks
        limit = cap * (c + 1) // n_chunks
        count = base
        for i in range(n * c // n_chunks, n * (c + 1) // n_chunks):
            start[i] = count
            count = particle_pairs(i, pos, radius, carrier, reach, grid, periodic, seam_cut, ca, sa, partner,
                                   image, count, limit)
        chunk_count[c] = count - base
    largest = 0
    overflow = False
    for c in range(n_chunks):
        largest = max(largest, chunk_count[c])
        overflow |= chunk_count[c] > cap * (c + 1) // n_chunks - cap * c // n_chunks
    if overflow:
        return -(n_chunks * (largest + 1))
    total = chunk_count[0]
    for c in range(1, n_chunks):
        moved_by = cap * c // n_chunks - total
        if moved_by > 0:
            base = cap * c // n_chunks
            for k in range(chunk_count[c]):
                partner[total + k] = partner[base + k]
                image[total + k] = image[base + k]
            for i in range(n * c // n_chunks, n * (c + 1) // n_chunks):
                start[i] -= moved_by
        total += chunk_count[c]
    start[n] = total
    return total


@njit(cache=True)
def carry_of(i_old, old_start, old_touch, old_j, old_image, old_xi, old_bridge, old_share, new_touch, new_j,
             new_start, new_xi, new_bridge, new_share, new_of_old, reorder, friction, rotation, wet):
    """``carry_history`` for the pairs of old particle i_old; returns how many of them the new list lacks."""
    missing = 0
    for k in range(old_start[i_old], old_start[i_old + 1]):
        bridged = wet and old_bridge[k] > 0.0
        if not old_touch[k] and not bridged:
            continue
        i = np.int64(i_old)
        j = np.int64(old_j[k])
        if reorder:
            i = new_of_old[i]
            j = new_of_old[j]
        sign = 1.0
        if i > j:
            i, j = j, i
            sign = -1.0
        found = -1
        for kk in range(new_start[i], new_start[i + 1]):
            if new_j[kk] == j:
                found = kk
                break
        if found < 0:
            missing += 1
            continue
        new_touch[found] = old_touch[k]
        if friction:
            x0, x1 = old_xi[k, 0], old_xi[k, 1]
            if rotation is not None and sign < 0.0 and old_image[k] != NO_IMAGE:
                c, s = rotation[old_image[k], 0], rotation[old_image[k], 1]
                x0, x1 = c * x0 + s * x1, c * x1 - s * x0
            new_xi[found, 0] = sign * x0
            new_xi[found, 1] = sign * x1
            new_xi[found, 2] = sign * old_xi[k, 2]
        if bridged:
            new_bridge[found] = old_bridge[k]
            first = 0 if sign > 0.0 else 1
            new_share[found, 0] = old_share[k, first]
            new_share[found, 1] = old_share[k, 1 - first]
    return missing


@njit(cache=True, parallel=True)
def carry_history(old, new, n_new, new_of_old, reorder, friction, rotation):
    """Copy the history of every touching or bridged pair of the old list into the new list.

    Pair indices are mapped through the re-sort (``new_of_old``); a pair whose order flips (i > j)
    gets its antisymmetric history (the tangential spring ξ, kept in i's frame) negated and its two
    bridge shares swapped; across a sector seam (``rotation``: the image rotations, None without a
    sector) the flipped spring is also turned into j's frame, ξ ← −R_cᵀ ξ. The old particles are
    visited in parallel: every new pair receives from one old pair only (all images of a pair sit in
    the list of the same old particle), so the result does not depend on the thread count. Returns the
    number of touching or bridged pairs that the new list lacks (0 unless the reach is broken; the
    caller stops the run rather than lose a contact or its liquid)."""
    n = old.start.shape[0] - 1
    old_start, old_touch, old_j, old_image, old_xi = old.start, old.touch, old.j, old.image, old.xi
    old_bridge, old_share = old.bridge, old.share
    new_touch, new_j, new_start, new_xi = new.touch, new.j, new.start, new.xi
    new_bridge, new_share, new_event = new.bridge, new.share, new.event
    wet = old_bridge.shape[0] > 0
    for k in prange(n_new):
        new_touch[k] = 0
        if friction:
            new_xi[k, 0] = 0.0
            new_xi[k, 1] = 0.0
            new_xi[k, 2] = 0.0
        if wet:
            new_bridge[k] = 0.0
            new_share[k, 0] = 0.0
            new_share[k, 1] = 0.0
            new_event[k] = 0
    lost = 0
    for i_old in prange(n):
        lost_here = carry_of(i_old, old_start, old_touch, old_j, old_image, old_xi, old_bridge, old_share, new_touch,
                           new_j, new_start, new_xi, new_bridge, new_share, new_of_old, reorder, friction, rotation,
                           wet)
        lost += lost_here
    return lost


@njit(cache=True, parallel=True)
def drop_unbridged(nl, pos, radius, cut, shift, rot, chunk_kept):
    """Drop from a freshly built wet list (its history carried) the pairs that hold no bridge and whose
    surface gap exceeds ``cut`` (the skin) [m].

    A wet list is built with the reach of the longest bridge, s_c(V_max) + skin, so that no stretched
    bridge leaves it. A pair without a bridge only forms one on contact, which it cannot make before the
    next build unless its gap is within the skin (a build follows any half-skin displacement), so the
    force pass need not visit it. j's image is x_j' = R x_j + t, as in the force pass. Each chunk of
    particles (the split of ``build_pairs``) closes up its kept pairs at the head of its own region, in
    parallel, and leaves their number in ``chunk_kept``; ``copy_list`` closes the regions up."""
    start, partner, image, touch, xi = nl.start, nl.j, nl.image, nl.touch, nl.xi
    bridge, share, event = nl.bridge, nl.share, nl.event
    friction = xi.shape[0] > 0
    n = start.shape[0] - 1
    n_chunks = chunk_kept.shape[0]
    for c in prange(n_chunks):
        i0, i1 = n * c // n_chunks, n * (c + 1) // n_chunks
        kept = start[i0]
        lo = kept
        for i in range(i0, i1):
            hi = start[i + 1]
            if i > i0:
                start[i] = kept
            for k in range(lo, hi):
                j = partner[k]
                if bridge[k] <= 0.0:
                    xj0, xj1, xj2 = image_position(pos, j, image[k], shift, rot)
                    d0, d1, d2 = pos[i, 0] - xj0, pos[i, 1] - xj1, pos[i, 2] - xj2
                    outer = radius[i] + radius[j] + cut
                    if d0 * d0 + d1 * d1 + d2 * d2 >= outer * outer:
                        continue
                if kept != k:
                    partner[kept] = j
                    image[kept] = image[k]
                    touch[kept] = touch[k]
                    if friction:
                        xi[kept, 0] = xi[k, 0]
                        xi[kept, 1] = xi[k, 1]
                        xi[kept, 2] = xi[k, 2]
                    bridge[kept] = bridge[k]
                    share[kept, 0] = share[k, 0]
                    share[kept, 1] = share[k, 1]
                    event[kept] = event[k]
                kept += 1
            lo = hi
        chunk_kept[c] = kept - start[i0]


@njit(cache=True, parallel=True)
def copy_list(src, dst, chunk_kept):
    """dst ← src, closing up the chunk regions: chunk c (particles n c / C … n (c + 1) / C, the split of
    ``build_pairs``) holds ``chunk_kept[c]`` pairs from src.start of its first particle on. Returns the
    number of pairs."""
    src_start, src_j, src_image, src_touch, src_xi = src.start, src.j, src.image, src.touch, src.xi
    src_bridge, src_share, src_event = src.bridge, src.share, src.event
    dst_start, dst_j, dst_image, dst_touch, dst_xi = dst.start, dst.j, dst.image, dst.touch, dst.xi
    dst_bridge, dst_share, dst_event = dst.bridge, dst.share, dst.event
    friction = src_xi.shape[0] > 0
    wet = src_bridge.shape[0] > 0
    n = src_start.shape[0] - 1
    n_chunks = chunk_kept.shape[0]
    for c in prange(n_chunks):
        i0, i1 = n * c // n_chunks, n * (c + 1) // n_chunks
        offset = 0
        for b in range(c):
            offset += chunk_kept[b]
        moved_by = src_start[i0] - offset
        for i in range(i0, i1):
            dst_start[i] = src_start[i] - moved_by
        if c == n_chunks - 1:        # (written here: numba drops a write after the parallel loop)
            dst_start[n] = offset + chunk_kept[c]
        for k in range(src_start[i0], src_start[i0] + chunk_kept[c]):
            d = k - moved_by
            dst_j[d] = src_j[k]
            dst_image[d] = src_image[k]
            dst_touch[d] = src_touch[k]
            if friction:
                dst_xi[d, 0] = src_xi[k, 0]
                dst_xi[d, 1] = src_xi[k, 1]
                dst_xi[d, 2] = src_xi[k, 2]
            if wet:
                dst_bridge[d] = src_bridge[k]
                dst_share[d, 0] = src_share[k, 0]
                dst_share[d, 1] = src_share[k, 1]
                dst_event[d] = src_event[k]
    return dst_start[n]


@njit(cache=True)
def build_reverse_index(nl, n_pairs):
    """For each particle p, the pairs in which it is j (CSR ``rev_start``/``rev_k``), so that liquid
    rules can visit every bridge of a particle."""
    n = nl.start.shape[0] - 1
    rev_start, rev_k, partner = nl.rev_start, nl.rev_k, nl.j
    for p in range(n + 1):
        rev_start[p] = 0
    for k in range(n_pairs):
        rev_start[partner[k] + 1] += 1
    for p in range(n):
        rev_start[p + 1] += rev_start[p]
    for k in range(n_pairs):
        p = partner[k]
        rev_k[rev_start[p]] = k
        rev_start[p] += 1
    for p in range(n, 0, -1):
        rev_start[p] = rev_start[p - 1]
    rev_start[0] = 0


@njit(cache=True)
def permute_rows(a, order, tmp):
    """a[k] ← a[order[k]] for every row, through the preallocated ``tmp`` (same shape and dtype)."""
    n = order.shape[0]
    for k in range(n):
        tmp[k] = a[order[k]]
    for k in range(n):
        a[k] = tmp[k]


@njit(cache=True, inline="always")
def _turn(c, s, a, i):
    """Rotate row i of the (N, 3) array ``a`` about the z axis by the angle with cosine c and sine s."""
    x, y = a[i, 0], a[i, 1]
    a[i, 0] = c * x - s * y
    a[i, 1] = s * x + c * y


@njit(cache=True, inline="always")
def wrap_sector_range(i0, i1, pos, vel, omega, wall_xi, sector, rotation, wrap):
    """``wrap_sector`` for particles i0 ≤ i < i1 (the CUDA build calls it for one particle per thread), α =
    ``sector`` [rad], ``rotation`` the image codes' (cos, sin): returns how many turned. The loop is here,
    so a CPU build pays the arrays' reference counts once, not per particle."""
    turned = 0
    for i in range(i0, i1):
        phi = math.atan2(pos[i, 1], pos[i, 0])
        if phi < 0.0:
            code = ROTATE_ON
        elif phi >= sector:
            code = ROTATE_BACK
        else:
            wrap[i] = NO_IMAGE
            continue
        wrap[i] = code
        c, s = rotation[code, 0], rotation[code, 1]
        _turn(c, s, pos, i)
        _turn(c, s, vel, i)
        _turn(c, s, omega, i)
        if wall_xi is not None:
            for w in range(wall_xi.shape[1]):
                x, y = wall_xi[i, w, 0], wall_xi[i, w, 1]
                wall_xi[i, w, 0] = c * x - s * y
                wall_xi[i, w, 1] = s * x + c * y
        turned += 1
    return turned


@njit(cache=True)
def wrap_sector(pos, vel, omega, wall_xi, periodic, wrap):
    """Turn every centre that has left the sector 0 ≤ φ < α back into it (by ±α about the z axis), its
    velocity, angular velocity and particle-wall springs with it (the cell's walls are symmetric about
    that axis). ``wrap[i]`` records the turn as an image code (NO_IMAGE: none). Returns how many turned."""
    return wrap_sector_range(0, pos.shape[0], pos, vel, omega, wall_xi, periodic.sector[0], periodic.rotation, wrap)


@njit(cache=True)
def turn_history(nl, periodic, wrap, friction):
    """Bring the old list up to date with the turns of ``wrap_sector``: a pair's image code becomes that
    of j's image as seen from the turned i (angle + ψ_i − ψ_j), and its spring, kept in i's frame, turns
    with i: ξ ← R(ψ_i) ξ. Then ``carry_history`` sees a list consistent with the new positions."""
    for i in range(nl.start.shape[0] - 1):
        turn_pairs_of(i, nl.start, nl.j, nl.image, nl.xi, periodic.rotation, wrap, friction)


@njit(cache=True, inline="always")
def turn_pairs_of(i, start, partner, image, xi, rot, wrap, friction):
    """``turn_history`` for the pairs of particle i."""
    wi = wrap[i] - NO_IMAGE
    for k in range(start[i], start[i + 1]):
        wj = wrap[partner[k]] - NO_IMAGE
        if wi == 0 and wj == 0:
            continue
        image[k] = image[k] + wi - wj
        if friction and wi != 0:
            _turn(rot[wrap[i], 0], rot[wrap[i], 1], xi, k)


@njit(cache=True)
def wrap_periodic(pos, periodic):
    """Put every centre back into the periodic box (only along periodic axes)."""
    for i in range(pos.shape[0]):
        wrap_into_box(i, pos, periodic)


@njit(cache=True, inline="always")
def wrap_into_box(i, pos, periodic):
    """``wrap_periodic`` for particle i."""
    for a in range(3):
        if not periodic.mask[a]:
            continue
        lo = periodic.lower[a]
        length = periodic.length[a]
        x = pos[i, a]
        if x < lo or x >= lo + length:
            x = lo + (x - lo) % length
            if x >= lo + length:
                x -= length
            pos[i, a] = x
