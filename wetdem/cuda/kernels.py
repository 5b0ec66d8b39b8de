"""CUDA kernels of the device time step: one thread per particle (or pair, or cell), each calling the
per-particle functions of the CPU driver (wetdem.engine, wetdem.neighbors, wetdem.geometry.walls,
wetdem.contact.pair) as device functions, so the physics exists once.

No float atomics anywhere: the pair kernel writes each pair's force and torques into per-pair slots and
every particle gathers its own in pair order (its half-list pairs, then the pairs where it is j, sorted),
so a run gives the same bits on one device. Integer atomics (counts, cell and reverse-index slots) are
exact, and the slots they hand out are sorted before use.
"""
import math

from numba import config, cuda, float64, int64, njit

from ..bridge_law import DRY, bridge_law, close_events, touching_needs_law, viscous_law
from ..capillary_laws import effective_radius
from ..contact.pair import release_contact, sphere_contact
from ..engine import (EVALUATE, IDLE, add_pair_load, bridge_work, evaluated_bridge, kick_particle, viscous_pair,
                      viscous_wall_range, wall_range)
from ..liquid import BREAK, FORM, apply_events, evaporate
from ..pair_loop import turn_xy
from ..geometry.walls import mark_near_range, move_walls, record_wall_build
from ..neighbors import (carry_of, cell_index, particle_pairs, shape_grid, turn_pairs_of, wrap_into_box,
                         wrap_sector_range)
from ..state import image_position

# threads per block, a power of two (the shared arrays of the reductions and the scan have this length); the
# simulator runs each thread as a Python thread, so it gets small blocks
TPB = 32 if config.ENABLE_CUDASIM else 128


def blocks(n):
    """Blocks of TPB threads that cover n items."""
    return max(1, (n + TPB - 1) // TPB)


# ---- prefix sums and segment sorts ---------------------------------------------------------------------
@cuda.jit
def block_scan(a, n, sums):
    """Inclusive prefix sum of a[:n] (int64) within each block of TPB items; sums[b]: block b's total."""
    s = cuda.shared.array(TPB, int64)
    t = cuda.threadIdx.x
    i = cuda.grid(1)
    s[t] = a[i] if i < n else 0
    cuda.syncthreads()
    offset = 1
    while offset < TPB:
        v = s[t - offset] if t >= offset else 0
        cuda.syncthreads()
        s[t] += v
        cuda.syncthreads()
        offset *= 2
    if i < n:
        a[i] = s[t]
    if t == TPB - 1:
        sums[cuda.blockIdx.x] = s[t]


@cuda.jit
def add_block_offsets(a, n, sums):
    """a[i] += the inclusive sum of the blocks before i's (``sums`` scanned): completes a prefix sum."""
    i = cuda.grid(1)
    b = cuda.blockIdx.x
    if i < n and b > 0:
        a[i] += sums[b - 1]


@cuda.jit
def sort_segments(offsets, n_segments, values):
    """values[offsets[s]:offsets[s + 1]] in ascending order for every segment s (insertion sort: the
    segments are a cell's particles or a particle's pairs, a few tens at most)."""
    s = cuda.grid(1)
    if s < n_segments:
        for a in range(offsets[s] + 1, offsets[s + 1]):
            v = values[a]
            b = a - 1
            while b >= offsets[s] and values[b] > v:
                values[b + 1] = values[b]
                b -= 1
            values[b + 1] = v


@cuda.jit
def zero_ints(a, n):
    k = cuda.grid(1)
    if k < n:
        a[k] = 0


# ---- neighbour rebuild ---------------------------------------------------------------------------------
@cuda.jit
def wrap_sector(pos, vel, omega, wall_xi, periodic, wrap, turned):
    i = cuda.grid(1)
    if i < pos.shape[0]:
        if wrap_sector_range(i, i + 1, pos, vel, omega, wall_xi, periodic.sector[0], periodic.rotation, wrap):
            cuda.atomic.add(turned, 0, 1)


@cuda.jit
def turn_history(start, partner, image, xi, rot, wrap, friction):
    i = cuda.grid(1)
    if i < start.shape[0] - 1:
        turn_pairs_of(i, start, partner, image, xi, rot, wrap, friction)


@cuda.jit
def wrap_box(pos, periodic):
    i = cuda.grid(1)
    if i < pos.shape[0]:
        wrap_into_box(i, pos, periodic)


@cuda.jit
def block_extent(pos, partial):
    """partial[b] = (lowest x, y, z, highest x, y, z) [m] of the centres of block b."""
    s = cuda.shared.array((TPB, 6), float64)
    t = cuda.threadIdx.x
    i = cuda.grid(1)
    for a in range(3):
        if i < pos.shape[0]:
            s[t, a] = pos[i, a]
            s[t, 3 + a] = pos[i, a]
        else:
            s[t, a] = math.inf
            s[t, 3 + a] = -math.inf
    cuda.syncthreads()
    step = TPB // 2
    while step > 0:
        if t < step:
            for a in range(3):
                s[t, a] = min(s[t, a], s[t + step, a])
                s[t, 3 + a] = max(s[t, 3 + a], s[t + step, 3 + a])
        cuda.syncthreads()
        step //= 2
    if t == 0:
        for a in range(6):
            partial[cuda.blockIdx.x, a] = s[0, a]


@cuda.jit
def layout_grid(partial, n_blocks, cell_size, periodic, grid, n_cells):
    """One thread: the extent of all centres from the blocks' (``block_extent``), then the grid
    (wetdem.neighbors.shape_grid); n_cells[0] = its number of cells."""
    if cuda.grid(1) == 0:
        lo0, lo1, lo2 = math.inf, math.inf, math.inf
        hi0, hi1, hi2 = -math.inf, -math.inf, -math.inf
        for b in range(n_blocks):
            lo0, hi0 = min(lo0, partial[b, 0]), max(hi0, partial[b, 3])
            lo1, hi1 = min(lo1, partial[b, 1]), max(hi1, partial[b, 4])
            lo2, hi2 = min(lo2, partial[b, 2]), max(hi2, partial[b, 5])
        n_cells[0] = shape_grid(lo0, lo1, lo2, hi0, hi1, hi2, cell_size, periodic, grid)


@cuda.jit
def count_cells(pos, grid):
    """Each particle's cell into grid.cell_of, and grid.cell_start[c + 1] += 1 for its cell c."""
    i = cuda.grid(1)
    if i < pos.shape[0]:
        c = cell_index(i, pos, grid.origin, grid.size, grid.shape)
        grid.cell_of[i] = c
        cuda.atomic.add(grid.cell_start, c + 1, 1)


@cuda.jit
def fill_cells(grid, cursor):
    """Each particle into a slot of its cell in grid.items (the cells sorted afterwards)."""
    i = cuda.grid(1)
    if i < grid.cell_of.shape[0]:
        c = grid.cell_of[i]
        slot = cuda.atomic.add(cursor, c, 1)
        grid.items[grid.cell_start[c] + slot] = i


@cuda.jit
def count_pairs(pos, radius, carrier, reach, grid, periodic, seam_cut, ca, sa, partner, image, counts):
    """counts[i + 1] = the number of half-list pairs of particle i (wetdem.neighbors.particle_pairs)."""
    i = cuda.grid(1)
    if i < pos.shape[0]:
        counts[i + 1] = particle_pairs(i, pos, radius, carrier, reach, grid, periodic, seam_cut, ca, sa, partner,
                                        image, 0, 0)


@cuda.jit
def fill_pairs(pos, radius, carrier, reach, grid, periodic, seam_cut, ca, sa, start, partner, image):
    i = cuda.grid(1)
    if i < pos.shape[0]:
        particle_pairs(i, pos, radius, carrier, reach, grid, periodic, seam_cut, ca, sa, partner, image, start[i],
                        start[i + 1])


@cuda.jit
def clear_history(n_pairs, nl, friction, wet):
    """The history of the first n_pairs pairs of a fresh list zeroed (contact, spring, bridge, shares, event)."""
    k = cuda.grid(1)
    if k < n_pairs:
        nl.touch[k] = 0
        if friction:
            nl.xi[k, 0] = 0.0
            nl.xi[k, 1] = 0.0
            nl.xi[k, 2] = 0.0
        if wet:
            nl.bridge[k] = 0.0
            nl.share[k, 0] = 0.0
            nl.share[k, 1] = 0.0
            nl.event[k] = 0


@cuda.jit
def carry_history(old, new, new_of_old, friction, rotation, wet, lost):
    """wetdem.neighbors.carry_of for each old particle (no re-sort on the device); lost[0] += pairs lost."""
    i = cuda.grid(1)
    if i < old.start.shape[0] - 1:
        missing = carry_of(i, old.start, old.touch, old.j, old.image, old.xi, old.bridge, old.share, new.touch,
                           new.j, new.start, new.xi, new.bridge, new.share, new_of_old, False, friction, rotation,
                           wet)
        if missing > 0:
            cuda.atomic.add(lost, 0, missing)


@cuda.jit
def count_reverse(partner, n_pairs, rev_start):
    k = cuda.grid(1)
    if k < n_pairs:
        cuda.atomic.add(rev_start, partner[k] + 1, 1)


@cuda.jit
def fill_reverse(partner, n_pairs, rev_start, cursor, rev_k):
    """Each pair k into a slot of its j's reverse list (the lists sorted afterwards)."""
    k = cuda.grid(1)
    if k < n_pairs:
        j = partner[k]
        rev_k[rev_start[j] + cuda.atomic.add(cursor, j, 1)] = k


@cuda.jit
def record_walls(walls, reach):
    if cuda.grid(1) == 0:
        record_wall_build(walls, reach)


@cuda.jit
def mark_build(pos, pos_at_build, radius, inv_mass, walls, reach):
    """The centres at this build, and (with walls) each particle's near-wall bits."""
    i = cuda.grid(1)
    if i < pos.shape[0]:
        pos_at_build[i, 0] = pos[i, 0]
        pos_at_build[i, 1] = pos[i, 1]
        pos_at_build[i, 2] = pos[i, 2]
        if walls is not None:
            mark_near_range(i, i + 1, walls.kind, walls.point, walls.direction, walls.radius, walls.inside,
                            walls.span_at_build, walls.near, pos, radius, inv_mass, reach)


# ---- forces --------------------------------------------------------------------------------------------
@cuda.jit
def pair_forces(pos, vel, omega, radius, species, start, partner, image, touch, xi, T, dt, tension, friction, shift,
                rot, fi, ti, fj, tj, bridge, event, flagged, lpar, lint):
    """Each half-list pair of particle i (wetdem.contact.pair.sphere_contact, j's image x_j' = R x_j + t):
    the force on i into fi[k] [N] and the torque on i into ti[k] [N m]; j's reaction, turned back into its
    frame, into fj[k], tj[k]. A pair that does not touch drops its history. In a wet scene (``bridge`` not
    None) also the bridge's attraction (C R while touching where the law has a constant C, else the law:
    wetdem.engine.evaluated_bridge), and flagged[k] = 1 for a formation or rupture for the event pass."""
    i = cuda.grid(1)
    if i >= pos.shape[0]:
        return
    law = DRY
    if lpar is not None:
        law = bridge_law(lpar, lint)
    contact, convention = law.contact, law.convention
    general = touching_needs_law(law)
    x0, x1, x2 = pos[i, 0], pos[i, 1], pos[i, 2]
    ri = radius[i]
    vi0, vi1, vi2 = vel[i, 0], vel[i, 1], vel[i, 2]
    wi0, wi1, wi2 = omega[i, 0], omega[i, 1], omega[i, 2]
    si = species[i]
    for k in range(start[i], start[i + 1]):
        j = partner[k]
        xj0, xj1, xj2 = image_position(pos, j, image[k], shift, rot)
        cr, sr = 1.0, 0.0
        if shift is not None:
            cr, sr = rot[image[k], 0], rot[image[k], 1]
        d0, d1, d2 = x0 - xj0, x1 - xj1, x2 - xj2
        dist2 = d0 * d0 + d1 * d1 + d2 * d2
        rsum = ri + radius[j]
        F0, F1, F2 = 0.0, 0.0, 0.0
        for a in range(3):
            ti[k, a] = 0.0
            tj[k, a] = 0.0
        if dist2 >= rsum * rsum:
            release_contact(k, touch, xi, friction)
        else:
            vj0, vj1, vj2 = vel[j, 0], vel[j, 1], vel[j, 2]
            wj0, wj1, wj2 = omega[j, 0], omega[j, 1], omega[j, 2]
            if sr != 0.0:
                vj0, vj1 = turn_xy(cr, sr, vj0, vj1)
                wj0, wj1 = turn_xy(cr, sr, wj0, wj1)
            sj = species[j]
            sx, sy, sz = 0.0, 0.0, 0.0
            if friction:
                sx, sy, sz = xi[k, 0], xi[k, 1], xi[k, 2]
            n0, n1, n2, fn, t0, t1, t2, m0, m1, m2, ai, aj, sx, sy, sz = sphere_contact(
                d0, d1, d2, dist2, rsum, ri, radius[j], vi0, vi1, vi2, wi0, wi1, wi2, vj0, vj1, vj2, wj0, wj1, wj2,
                T.kn[si, sj], T.gn[si, sj], T.kt[si, sj], T.gt[si, sj], T.mu[si, sj], tension, friction, sx, sy, sz,
                dt)
            F0, F1, F2 = fn * n0, fn * n1, fn * n2
            if bridge is not None:
                if bridge[k] > 0.0:
                    if contact > 0.0:        # C R (as touching_bridge_force)
                        fc = contact * effective_radius(ri, radius[j], convention)
                        F0 -= fc * n0
                        F1 -= fc * n1
                        F2 -= fc * n2
                elif not touch[k]:
                    event[k] = FORM
            touch[k] = 1
            if friction:
                xi[k, 0], xi[k, 1], xi[k, 2] = sx, sy, sz
                F0 += t0
                F1 += t1
                F2 += t2
                ti[k, 0] = -ai * m0
                ti[k, 1] = -ai * m1
                ti[k, 2] = -ai * m2
                if sr != 0.0:
                    m0, m1 = turn_xy(cr, -sr, m0, m1)
                tj[k, 0] = -aj * m0
                tj[k, 1] = -aj * m1
                tj[k, 2] = -aj * m2
        if bridge is not None:
            flagged[k] = 0
            volume = bridge[k]
            touching = touch[k] != 0
            work = bridge_work(event[k], volume, touching, general)
            if work == EVALUATE:
                ruptures, fc = evaluated_bridge(ri, radius[j], d0, d1, d2, volume, touching, law)
                if ruptures:
                    event[k] = BREAK
                    flagged[k] = 1
                else:
                    F0 -= fc * d0
                    F1 -= fc * d1
                    F2 -= fc * d2
            elif work != IDLE:
                flagged[k] = 1
        fi[k, 0] = F0
        fi[k, 1] = F1
        fi[k, 2] = F2
        if sr != 0.0:
            F0, F1 = turn_xy(cr, -sr, F0, F1)
        fj[k, 0] = -F0
        fj[k, 1] = -F1
        fj[k, 2] = -F2


@njit(inline="always")
def add_slot(f, t, k, f0, f1, f2, t0, t1, t2):
    """(f0, f1, f2) + f[k] and (t0, t1, t2) + t[k]."""
    return f0 + f[k, 0], f1 + f[k, 1], f2 + f[k, 2], t0 + t[k, 0], t1 + t[k, 1], t2 + t[k, 2]


@cuda.jit
def gather_forces(start, rev_start, rev_k, fi, ti, fj, tj, force, torque):
    """Each particle's force and torque: its own pairs' fi, ti in pair order, then fj, tj of the pairs in
    which it is j, in pair order."""
    i = cuda.grid(1)
    if i >= force.shape[0]:
        return
    f0, f1, f2, t0, t1, t2 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    for k in range(start[i], start[i + 1]):
        f0, f1, f2, t0, t1, t2 = add_slot(fi, ti, k, f0, f1, f2, t0, t1, t2)
    for r in range(rev_start[i], rev_start[i + 1]):
        f0, f1, f2, t0, t1, t2 = add_slot(fj, tj, rev_k[r], f0, f1, f2, t0, t1, t2)
    force[i, 0] = f0
    force[i, 1] = f1
    force[i, 2] = f2
    torque[i, 0] = t0
    torque[i, 1] = t1
    torque[i, 2] = t2


@cuda.jit
def wall_forces(pos, vel, omega, radius, species, walls, T, force, torque, dt, tension, friction, wall_bridge,
                wall_event, wall_liquid, lpar, lint, wall_events):
    """Each particle's wall contacts (wetdem.engine.wall_range for that particle), added to its force, with
    its wall bridges in a wet scene; wall_events[0] += the particle-wall events it flagged."""
    i = cuda.grid(1)
    if i < pos.shape[0]:
        events = wall_range(i, i + 1, pos, vel, omega, radius, species, walls, T, force, torque, dt, tension,
                            friction, wall_bridge, wall_event, wall_liquid, lpar, lint)
        if events > 0:
            cuda.atomic.add(wall_events, 0, events)


@cuda.jit
def viscous_slots(pos, vel, omega, radius, start, partner, image, bridge, event, shift, rot, lpar, lint, fi, ti, fj,
                  tj):
    """Each standing bridge's viscous force and torques (wetdem.engine.viscous_pair) added into its pair's
    slots, j's turned back into its frame (a scene with liquid.viscosity > 0)."""
    i = cuda.grid(1)
    if i >= pos.shape[0]:
        return
    law = viscous_law(lpar, lint)
    x0, x1, x2 = pos[i, 0], pos[i, 1], pos[i, 2]
    ri = radius[i]
    for k in range(start[i], start[i + 1]):
        if bridge[k] <= 0.0 or event[k] == BREAK:
            continue
        F0, F1, F2, m0, m1, m2, ai, aj, cr, sr = viscous_pair(k, i, x0, x1, x2, ri, pos, vel, omega, radius, partner,
                                                             image, shift, rot, law)
        add_pair_load(fi, ti, k, fj, tj, k, F0, F1, F2, m0, m1, m2, ai, aj, cr, sr)


@cuda.jit
def viscous_walls(pos, vel, omega, radius, walls, wall_bridge, wall_event, lpar, lint, force, torque):
    """Each particle's standing wall bridges' viscous force and torque (wetdem.engine.viscous_wall_range)."""
    i = cuda.grid(1)
    if i < pos.shape[0]:
        viscous_wall_range(i, i + 1, pos, vel, omega, radius, walls, wall_bridge, wall_event, force, torque,
                           viscous_law(lpar, lint))


@cuda.jit
def evaporate_step(NL, liquid, dt):
    """One thread: one step of evaporation (wetdem.liquid.evaporate), serially in array order as on the CPU."""
    if cuda.grid(1) == 0:
        evaporate(NL, liquid, dt)


# ---- liquid events -------------------------------------------------------------------------------------
@cuda.jit
def count_flagged(start, flagged, counts):
    """counts[i + 1] = the number of particle i's pairs that the pair kernel flagged."""
    i = cuda.grid(1)
    if i < start.shape[0] - 1:
        m = 0
        for k in range(start[i], start[i + 1]):
            m += flagged[k]
        counts[i + 1] = m


@cuda.jit
def list_flagged(start, flagged, offsets, pairs):
    """(i, k) of the flagged pairs into pairs, particle by particle in pair order (offsets: counts scanned)."""
    i = cuda.grid(1)
    if i < start.shape[0] - 1:
        m = offsets[i]
        for k in range(start[i], start[i + 1]):
            if flagged[k]:
                pairs[m, 0] = i
                pairs[m, 1] = k
                m += 1


@cuda.jit
def apply_liquid_events(P, F, NL, periodic, liquid, pairs, offsets, wall_events):
    """One thread: the event pass over the flagged pairs and, when any were flagged, the particle-wall events
    (wetdem.liquid.apply_events), then what closes it (wetdem.bridge_law.close_events), as on the CPU:
    serially, in pair order. F holds one force buffer (bounds 0, N)."""
    if cuda.grid(1) == 0:
        n_flagged = offsets[offsets.shape[0] - 1]
        walls = wall_events[0] > 0
        if n_flagged > 0 or walls:
            apply_events(P.radius, NL, liquid, pairs, n_flagged, walls)
            close_events(P, F, NL, periodic, liquid, pairs, n_flagged)


# ---- integration ---------------------------------------------------------------------------------------
@cuda.jit
def kick(pos, vel, omega, pos_at_build, inv_mass, inv_inertia, carrier, walls, force, torque, halves, drift, rotate,
         h, dt, g0, g1, g2, block_largest):
    """wetdem.engine.kick_particle for each particle; block_largest[b]: block b's largest squared
    displacement since the last build [m²]."""
    s = cuda.shared.array(TPB, float64)
    t = cuda.threadIdx.x
    i = cuda.grid(1)
    moved2 = 0.0
    if i < pos.shape[0]:
        moved2 = kick_particle(i, force[i, 0], force[i, 1], force[i, 2], torque[i, 0], torque[i, 1], torque[i, 2],
                               halves, drift, rotate, h, dt, g0, g1, g2, pos, vel, omega, pos_at_build, inv_mass,
                               inv_inertia, carrier, walls)
    s[t] = moved2
    cuda.syncthreads()
    step = TPB // 2
    while step > 0:
        if t < step:
            s[t] = max(s[t], s[t + step])
        cuda.syncthreads()
        step //= 2
    if t == 0:
        block_largest[cuda.blockIdx.x] = s[0]


@cuda.jit
def moved_since_build(block_largest, n_blocks, walls, dt, out):
    """One thread: out[0] = the largest particle displacement since the last build plus that of the walls,
    which move here by one step (wetdem.geometry.walls.move_walls) [m]."""
    if cuda.grid(1) == 0:
        largest = 0.0
        for b in range(n_blocks):
            largest = max(largest, block_largest[b])
        moved = math.sqrt(largest)
        if walls is not None:
            moved += move_walls(walls, dt)
        out[0] = moved
