"""The compiled time step: neighbour update → force pass (→ viscous pass, with liquid.viscosity > 0) → event
pass (wet scenes) → integration, run in chunks of steps.

Integration is velocity Verlet (kick–drift–kick), symplectic for conservative forces:
v ← v + ½Δt a;  x ← x + Δt v;  forces;  v ← v + ½Δt a  (the same for ω with τ/I).
Forces go into one buffer per thread chunk (no atomics); a particle's force is the sum of the buffers
in chunk order, so a run is bit-identical for a given thread count.

Optional parts are passed as ``None`` when a scene does not use them (walls, periodic box or sector,
liquid), each as one named bundle (wetdem.state.Walls, Periodic; wetdem.liquid.Liquid); numba compiles a
separate specialisation without that code.
"""
import math

import numpy as np

from numba import njit, prange

from .bridge_law import (bridge_force, bridge_law, close_events, rupture_gap, touching_bridge_force,
                         touching_needs_law, viscous_force, viscous_law, viscous_wall_force)
from .contact.normal import linear_spring_dashpot
from .contact.tangential import coulomb_spring
from .geometry.walls import carry_with_wall, mark_near_walls, move_walls, wall_distance, wall_surface_velocity
from .liquid import BREAK, EVAPORATION, FORM, VISCOSITY, evaporate, event_pass, flag_event, liquid_arrays
from .liquid_rules import WALL_LIQUIDS
from .pair_loop import pair_range, turn_xy
from .neighbors import (bin_particles, build_pairs, build_reverse_index, carry_history, copy_list, drop_unbridged,
                        layout_grid,
                        permute_rows, turn_history, wrap_periodic, wrap_sector)
from .state import NO_IMAGE, image_position, periodic_arrays

# params layout (float64 array)
DT, GX, GY, GZ, SKIN, REACH, CELL, TENSION, FRICTION, ROTATE, SORT_INTERVAL = range(11)
N_PARAMS = 11
# counters layout (int64 array)
STEPS, BUILDS, NEEDED_PAIRS, LOST = range(4)
N_COUNTERS = 4

NO_WALL_LIQUID = WALL_LIQUIDS["none"]      # a wall whose liquid.walls is none forms no bridges
OK = 0
GROW_PAIRS = 1
LOST_CONTACT = 2


# what a pair's bridge needs of the bridge pass (bridge_work)
IDLE, LISTED, EVALUATE = 0, 1, 2


@njit(cache=True, inline="always")
def bridge_work(ev, volume, touching, general):
    """What the bridge pass does with a pair whose event flag is ``ev``, bridge volume ``volume`` [m³] and
    contact flag ``touching``: LISTED for a formation the pair loop marked (FORM), EVALUATE for a standing
    bridge (V > 0, no rupture flagged) that is stretched, or touching under a law without a constant C
    (``general``, see touching_bridge_force), else IDLE. Scalars only: a helper that takes arrays costs
    numba reference counts in the loop that calls it."""
    if ev == FORM:
        return LISTED
    if volume > 0.0 and ev != BREAK and not (touching and not general):
        return EVALUATE
    return IDLE


@njit(cache=True, inline="always")
def evaluated_bridge(ri, rj, d0, d1, d2, volume, touching, law):
    """A bridge that ``bridge_work`` marks EVALUATE, with d = x_i − x_j' [m] and gap s = |d| − (r_i + r_j):
    a stretched bridge whose s reached s_c(V) ruptures; otherwise (stretched, or touching under a law
    without a constant C) its attraction is F(s), the force on i −F(s) d/|d|. Returns (ruptures, F(s)/|d|)."""
    dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    gap = dist - (ri + rj)
    if not touching and gap >= rupture_gap(ri, rj, volume, law):
        return True, 0.0
    return False, bridge_force(ri, rj, gap, volume, law) / dist


@njit(cache=True)
def _bridge_range(first, listed, pending, pos, radius, partner, image, touch, f, shift, rot, bridge, event, found,
                  chunk, lpar, lint):
    """The bridge work of the ``listed`` pairs (k, i) in pending[first:] that the pair loop only lists, done
    here in pair order so that the pair loop itself holds no call: the formations it marked are listed in
    found[chunk]; a stretched bridge (gap s > 0) ruptures once s ≥ s_c(V), else its attraction goes into
    f[i] and, turned back, f[j]; a touching bridge (s < 0) whose force has no constant C (see
    ``touching_bridge_force``) gets the law's value at s. Returns the number of pairs flagged for the event
    pass. One loop over the listed pairs, with no call per pair: a call taking the arrays costs their
    reference counts each time."""
    law = bridge_law(lpar, lint)
    general = touching_needs_law(law)
    events = 0
    for p in range(first, first + listed):
        k, i = np.uint64(pending[p, 0]), np.uint64(pending[p, 1])
        volume = bridge[k]
        touching = touch[k] != 0
        work = bridge_work(event[k], volume, touching, general)
        if work == IDLE:
            continue
        if work == EVALUATE:
            j = partner[k]
            xj0, xj1, xj2 = image_position(pos, j, image[k], shift, rot)
            d0, d1, d2 = pos[i, 0] - xj0, pos[i, 1] - xj1, pos[i, 2] - xj2
            ruptures, fc = evaluated_bridge(radius[i], radius[j], d0, d1, d2, volume, touching, law)
            if not ruptures:
                f[i, 0] -= fc * d0
                f[i, 1] -= fc * d1
                f[i, 2] -= fc * d2
                g0, g1 = fc * d0, fc * d1
                if shift is not None and image[k] != NO_IMAGE:
                    g0, g1 = turn_xy(rot[image[k], 0], -rot[image[k], 1], g0, g1)
                f[j, 0] += g0
                f[j, 1] += g1
                f[j, 2] += fc * d2
                continue
            event[k] = BREAK
        flag_event(found, chunk, events, i, k)
        events += 1
    return events


@njit(cache=True)
def wall_range(i0, i1, pos, vel, omega, radius, species, walls, T, f, tq, dt, tension, friction, wall_bridge,
                wall_event, wall_liquid, lpar, lint):
    """Contact forces between particles i0 ≤ i < i1 and the walls near them (contact point on the wall).
    Written out in the particle loop, like the pair loop: a call per particle near a wall would pay its
    array arguments' reference counts for every such particle, all of them in the bottom chunk of a
    packing on a floor."""
    kind, point, direction, wall_radius, inside = walls.kind, walls.point, walls.direction, walls.radius, walls.inside
    velocity, spin, wall_species, near, touch, xi = (walls.velocity, walls.spin, walls.species, walls.near,
                                                     walls.touch, walls.xi)
    span = walls.span
    kn_t, kt_t, gn_t, gt_t, mu_t = T.kn, T.kt, T.gn, T.gt, T.mu
    wet = False
    if wall_bridge is not None:
        wet = wall_bridge.shape[1] > 0
    events = 0
    for i in range(i0, i1):
        near_i = near[i]
        if near_i == 0:
            continue
        x0, x1, x2 = pos[i, 0], pos[i, 1], pos[i, 2]
        ri = radius[i]
        si = species[i]
        for w in range(kind.shape[0]):
            if not (near_i >> w) & 1:
                continue
            dist, n0, n1, n2 = wall_distance(kind, point, direction, wall_radius, inside, span, w, x0, x1, x2)
            overlap = ri - dist
            if overlap <= 0.0:
                if touch[i, w]:
                    touch[i, w] = 0
                    xi[i, w, 0] = 0.0
                    xi[i, w, 1] = 0.0
                    xi[i, w, 2] = 0.0
                if wet:
                    volume = wall_bridge[i, w]
                    if volume > 0.0 and wall_event[i, w] != BREAK:
                        if -overlap >= rupture_gap(ri, math.inf, volume, bridge_law(lpar, lint)):
                            wall_event[i, w] = BREAK
                            events += 1
                        else:
                            fc = bridge_force(ri, math.inf, -overlap, volume, bridge_law(lpar, lint))
                            f[i, 0] -= fc * n0
                            f[i, 1] -= fc * n1
                            f[i, 2] -= fc * n2
                continue
            a = ri - overlap
            u0, u1, u2 = wall_surface_velocity(point, direction, velocity, spin, w, x0 - a * n0, x1 - a * n1,
                                               x2 - a * n2)
            w0, w1, w2 = omega[i, 0], omega[i, 1], omega[i, 2]
            # v_c = v_i + ω_i × (−a n̂) − v_wall(c)
            c0 = vel[i, 0] - a * (w1 * n2 - w2 * n1) - u0
            c1 = vel[i, 1] - a * (w2 * n0 - w0 * n2) - u1
            c2 = vel[i, 2] - a * (w0 * n1 - w1 * n0) - u2
            vn = c0 * n0 + c1 * n1 + c2 * n2
            sw = wall_species[w]
            fn = linear_spring_dashpot(overlap, vn, kn_t[si, sw], gn_t[si, sw], tension)
            F0, F1, F2 = fn * n0, fn * n1, fn * n2
            if wet:
                volume = wall_bridge[i, w]
                if volume > 0.0:
                    fc = touching_bridge_force(ri, math.inf, -overlap, volume, bridge_law(lpar, lint))
                    F0 -= fc * n0
                    F1 -= fc * n1
                    F2 -= fc * n2
                elif not touch[i, w] and wall_liquid[w] != NO_WALL_LIQUID:
                    wall_event[i, w] = FORM
                    events += 1
            touch[i, w] = 1
            if friction:
                t0, t1, t2, xi[i, w, 0], xi[i, w, 1], xi[i, w, 2] = coulomb_spring(
                    n0, n1, n2, c0 - vn * n0, c1 - vn * n1, c2 - vn * n2, xi[i, w, 0], xi[i, w, 1], xi[i, w, 2],
                    dt, kt_t[si, sw], gt_t[si, sw], mu_t[si, sw], abs(fn))
                F0 += t0
                F1 += t1
                F2 += t2
                tq[i, 0] -= a * (n1 * t2 - n2 * t1)
                tq[i, 1] -= a * (n2 * t0 - n0 * t2)
                tq[i, 2] -= a * (n0 * t1 - n1 * t0)
            f[i, 0] += F0
            f[i, 1] += F1
            f[i, 2] += F2
    return events


@njit(cache=True, parallel=True)
def force_pass(P, F, NL, T, params, walls, periodic, liquid):
    """All contact forces of this step into the per-chunk buffers F.force[c], F.torque[c]; in a wet scene
    (``liquid`` not None) also capillary forces, with the pair and wall formations and ruptures found by
    chunk c counted in liquid.counts[c] and its flagged pairs listed in liquid.found[c]. The optional parts
    (``walls``, ``periodic``, ``liquid``) are None when the scene has none: numba compiles a specialisation
    without their code (the tests on them are resolved at compile time), and the loops below get their
    arrays one by one, never as a tuple (see pair_loop.pair_range)."""
    shift, rot = periodic_arrays(periodic)
    bridge, event, found, pending, lpar, lint, counts, wall_bridge, wall_event, wall_liquid = liquid_arrays(NL, liquid)
    dt = params[DT]
    tension = params[TENSION] != 0.0
    friction = params[FRICTION] != 0.0
    rotate = params[ROTATE] != 0.0          # friction, or a viscous bridge force (its torque)
    force, torque, bounds, rows, block, block_pairs = F.force, F.torque, F.bounds, F.rows, F.block, F.block_pairs
    pos, vel, omega, radius, species = P.pos, P.vel, P.omega, P.radius, P.species
    start, partner, image, touch, xi = NL.start, NL.j, NL.image, NL.touch, NL.xi
    n_chunks = bounds.shape[0] - 1
    for c in prange(n_chunks):
        f = force[c]
        tq = torque[c]
        _zero_rows(f, rows[c, 0], rows[c, 1])
        if rotate:
            _zero_rows(tq, rows[c, 0], rows[c, 1])
        listed = pair_range(bounds[c], bounds[c + 1], pos, vel, omega, radius, species, start, partner, image,
                            touch, xi, T, f, tq, dt, tension, friction, shift, rot, bridge, event, pending, lpar,
                            lint, block[c], block_pairs[c])
        pair_events = 0
        if liquid is not None and listed > 0:
            pair_events = _bridge_range(start[bounds[c]], listed, pending, pos, radius, partner, image, touch, f,
                                        shift, rot, bridge, event, found, c, lpar, lint)
        wall_events = 0
        if walls is not None:
            wall_events = wall_range(bounds[c], bounds[c + 1], pos, vel, omega, radius, species, walls, T, f, tq,
                                     dt, tension, friction, wall_bridge, wall_event, wall_liquid, lpar, lint)
        if liquid is not None:
            counts[c, 0] = pair_events
            counts[c, 1] = wall_events


@njit(cache=True, inline="always")
def viscous_pair(k, i, x0, x1, x2, ri, pos, vel, omega, radius, partner, image, shift, rot, law):
    """The viscous force F and lever m of the bridge of pair k of particle i (centre x, radius r_i) with j's
    image (wetdem.bridge_law.viscous_force; j's velocity and spin turned into i's frame across a seam): the
    force on i is F, the torque on i −a_i m and on j −a_j m in i's frame. Returns (F, m, a_i, a_j, and the
    cosine and sine of the turn of j's image)."""
    j = partner[k]
    xj0, xj1, xj2 = image_position(pos, j, image[k], shift, rot)
    vj0, vj1, vj2 = vel[j, 0], vel[j, 1], vel[j, 2]
    wj0, wj1, wj2 = omega[j, 0], omega[j, 1], omega[j, 2]
    cr, sr = 1.0, 0.0
    if shift is not None and image[k] != NO_IMAGE:
        cr, sr = rot[image[k], 0], rot[image[k], 1]
        if sr != 0.0:
            vj0, vj1 = turn_xy(cr, sr, vj0, vj1)
            wj0, wj1 = turn_xy(cr, sr, wj0, wj1)
    F0, F1, F2, m0, m1, m2, ai, aj = viscous_force(
        ri, radius[j], x0 - xj0, x1 - xj1, x2 - xj2, vel[i, 0] - vj0, vel[i, 1] - vj1, vel[i, 2] - vj2,
        omega[i, 0], omega[i, 1], omega[i, 2], wj0, wj1, wj2, law)
    return F0, F1, F2, m0, m1, m2, ai, aj, cr, sr


@njit(cache=True, inline="always")
def add_load(f, tq, a, F0, F1, F2, m0, m1, m2, lever):
    """The force F onto f[a] and the torque −lever m onto tq[a]."""
    f[a, 0] += F0
    f[a, 1] += F1
    f[a, 2] += F2
    tq[a, 0] -= lever * m0
    tq[a, 1] -= lever * m1
    tq[a, 2] -= lever * m2


@njit(cache=True, inline="always")
def add_pair_load(fa, ta, a, fb, tb, b, F0, F1, F2, m0, m1, m2, ai, aj, cr, sr):
    """A pair's force F on i and lever m (torques −a_i m on i, −a_j m on j, in i's frame) added to row a of
    (fa, ta) for i, and −F, −a_j m turned back into j's frame (by the angle of cosine cr, sine sr) to row b of
    (fb, tb) for j."""
    add_load(fa, ta, a, F0, F1, F2, m0, m1, m2, ai)
    if sr != 0.0:
        F0, F1 = turn_xy(cr, -sr, F0, F1)
        m0, m1 = turn_xy(cr, -sr, m0, m1)
    add_load(fb, tb, b, -F0, -F1, -F2, m0, m1, m2, aj)


@njit(cache=True)
def _viscous_range(i0, i1, pos, vel, omega, radius, start, partner, image, bridge, event, f, tq, shift, rot, law):
    """The viscous force and torque (wetdem.bridge_law.viscous_force) of every bridge of particles
    i0 ≤ i < i1 with their half-list partners that the force pass left standing (a volume, no rupture
    flagged), touching or stretched, into f, tq of i and, turned back, of j."""
    for i in range(i0, i1):
        x0, x1, x2 = pos[i, 0], pos[i, 1], pos[i, 2]
        ri = radius[i]
        for k in range(start[i], start[i + 1]):
            if bridge[k] <= 0.0 or event[k] == BREAK:
                continue
            F0, F1, F2, m0, m1, m2, ai, aj, cr, sr = viscous_pair(k, i, x0, x1, x2, ri, pos, vel, omega, radius,
                                                                 partner, image, shift, rot, law)
            add_pair_load(f, tq, i, f, tq, partner[k], F0, F1, F2, m0, m1, m2, ai, aj, cr, sr)


@njit(cache=True)
def viscous_wall_range(i0, i1, pos, vel, omega, radius, walls, wall_bridge, wall_event, f, tq, law):
    """The viscous force and torque (wetdem.bridge_law.viscous_wall_force) of every particle-wall bridge of
    particles i0 ≤ i < i1 that the force pass left standing (a volume, no rupture flagged), into f, tq."""
    kind, point, direction, wall_radius, inside, span = (walls.kind, walls.point, walls.direction, walls.radius,
                                                         walls.inside, walls.span)
    near = walls.near
    for i in range(i0, i1):
        near_i = near[i]
        if near_i == 0:
            continue
        x0, x1, x2 = pos[i, 0], pos[i, 1], pos[i, 2]
        for w in range(wall_bridge.shape[1]):
            if not (near_i >> w) & 1 or wall_bridge[i, w] <= 0.0 or wall_event[i, w] == BREAK:
                continue
            dist, n0, n1, n2 = wall_distance(kind, point, direction, wall_radius, inside, span, w, x0, x1, x2)
            u0, u1, u2 = wall_surface_velocity(point, direction, walls.velocity, walls.spin, w, x0 - dist * n0,
                                               x1 - dist * n1, x2 - dist * n2)
            F0, F1, F2, m0, m1, m2, a = viscous_wall_force(radius[i], dist, n0, n1, n2, vel[i, 0] - u0,
                                                           vel[i, 1] - u1, vel[i, 2] - u2, omega[i, 0],
                                                           omega[i, 1], omega[i, 2], law)
            add_load(f, tq, i, F0, F1, F2, m0, m1, m2, a)


@njit(cache=True, parallel=True)
def viscous_pass(P, F, NL, walls, periodic, liquid):
    """The bridges' viscous forces of this step (a wet scene with liquid.viscosity > 0), pairs and then walls,
    after the force pass and before its event pass, into the same per-chunk buffers, chunk by chunk as the
    force pass (so a run is bit-identical for a given thread count); the scenes without viscosity never
    call it."""
    shift, rot = periodic_arrays(periodic)
    law = viscous_law(liquid.lpar, liquid.lint)
    force, torque, bounds = F.force, F.torque, F.bounds
    pos, vel, omega, radius = P.pos, P.vel, P.omega, P.radius
    start, partner, image, bridge, event = NL.start, NL.j, NL.image, NL.bridge, NL.event
    wall_bridge, wall_event = liquid.wall_bridge, liquid.wall_event
    n_chunks = bounds.shape[0] - 1
    for c in prange(n_chunks):
        _viscous_range(bounds[c], bounds[c + 1], pos, vel, omega, radius, start, partner, image, bridge, event,
                       force[c], torque[c], shift, rot, law)
        if walls is not None and wall_bridge.shape[1] > 0:
            viscous_wall_range(bounds[c], bounds[c + 1], pos, vel, omega, radius, walls, wall_bridge, wall_event,
                               force[c], torque[c], law)


@njit(cache=True, inline="always")
def kick_particle(i, f0, f1, f2, t0, t1, t2, halves, drift, rotate, h, dt, g0, g1, g2, pos, vel, omega, start,
                  inv_mass, inv_inertia, carrier, walls):
    """Particle i's ``halves`` half kicks v += h (F/m + g), ω += h τ/I (h = ½Δt; F = (f0, f1, f2) [N],
    τ = (t0, t1, t2) [N m]) and, with ``drift``, x += Δt v (or the rigid motion of its carrier wall);
    returns its squared displacement since the last neighbour build [m²] (0 without ``drift``)."""
    im = inv_mass[i]
    if im > 0.0:
        for _ in range(halves):
            vel[i, 0] += h * (f0 * im + g0)
            vel[i, 1] += h * (f1 * im + g1)
            vel[i, 2] += h * (f2 * im + g2)
        if rotate:
            ii = inv_inertia[i]
            for _ in range(halves):
                omega[i, 0] += h * t0 * ii
                omega[i, 1] += h * t1 * ii
                omega[i, 2] += h * t2 * ii
    if not drift:
        return 0.0
    if walls is not None and im == 0.0 and carrier[i] >= 0:
        carry_with_wall(walls, carrier[i], pos, vel, omega, i, dt)
    else:
        pos[i, 0] += dt * vel[i, 0]
        pos[i, 1] += dt * vel[i, 1]
        pos[i, 2] += dt * vel[i, 2]
    e0 = pos[i, 0] - start[i, 0]
    e1 = pos[i, 1] - start[i, 1]
    e2 = pos[i, 2] - start[i, 2]
    return e0 * e0 + e1 * e1 + e2 * e2


@njit(cache=True, parallel=True)
def kick(P, F, params, halves, drift, max_disp2, walls):
    """``halves`` (1 or 2) half kicks v += ½Δt (F/m + g) (and ω += ½Δt τ/I), one after the other: two
    are a step's closing half kick and the next step's opening one, in one pass over the particles and
    with the same bits as two passes. With ``drift`` then x += Δt v (a fixed particle with a carrier wall
    moves rigidly with it instead), recording each chunk's largest squared displacement since the last
    neighbour build in ``max_disp2``."""
    h = 0.5 * params[DT]
    dt = params[DT]
    g0, g1, g2 = params[GX], params[GY], params[GZ]
    rotate = params[ROTATE] != 0.0
    # plain local arrays: numba's parfor drops writes made through a tuple attribute
    pos, vel, omega, start = P.pos, P.vel, P.omega, P.pos_at_build
    inv_mass, inv_inertia, carrier = P.inv_mass, P.inv_inertia, P.carrier
    force, torque, bounds, rows, block, block_pairs = F.force, F.torque, F.bounds, F.rows, F.block, F.block_pairs
    n_chunks = bounds.shape[0] - 1
    for c in prange(n_chunks):
        largest = 0.0
        for i in range(bounds[c], bounds[c + 1]):
            f0, f1, f2, t0, t1, t2 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
            if inv_mass[i] > 0.0:
                for b in range(n_chunks):      # chunks that do not write row i hold 0 there
                    if rows[b, 0] <= i < rows[b, 1]:
                        f0 += force[b, i, 0]
                        f1 += force[b, i, 1]
                        f2 += force[b, i, 2]
                if rotate:
                    for b in range(n_chunks):
                        if rows[b, 0] <= i < rows[b, 1]:
                            t0 += torque[b, i, 0]
                            t1 += torque[b, i, 1]
                            t2 += torque[b, i, 2]
            moved2 = kick_particle(i, f0, f1, f2, t0, t1, t2, halves, drift, rotate, h, dt, g0, g1, g2, pos, vel,
                                   omega, start, inv_mass, inv_inertia, carrier, walls)
            largest = max(largest, moved2)
        max_disp2[c] = largest


@njit(cache=True)
def _permute_particles(P, walls, liquid, S, order):
    permute_rows(P.pos, order, S.v3)
    permute_rows(P.vel, order, S.v3)
    permute_rows(P.omega, order, S.v3)
    permute_rows(P.radius, order, S.v1)
    permute_rows(P.inv_mass, order, S.v1)
    permute_rows(P.inv_inertia, order, S.v1)
    permute_rows(P.species, order, S.i32)
    permute_rows(P.ids, order, S.i64)
    permute_rows(P.carrier, order, S.i32)
    if walls is not None:
        permute_rows(walls.near, order, S.i64)
        permute_rows(walls.touch, order, S.w1)
        permute_rows(walls.xi, order, S.w3)
    if liquid is not None:
        permute_rows(liquid.film, order, S.v1)
        permute_rows(liquid.dry, order, S.i32)
        if liquid.wall_bridge.shape[1] > 0:
            permute_rows(liquid.wall_bridge, order, S.w3f)
            permute_rows(liquid.wall_event, order, S.w1)


@njit(cache=True)
def balance_chunks(NL, F):
    """Chunk boundaries with about equal numbers of pairs (then of particles) per chunk, and the rows
    each chunk writes: from its first particle to the last of them or of their partners."""
    bounds, rows = F.bounds, F.rows
    n = NL.start.shape[0] - 1
    n_chunks = bounds.shape[0] - 1
    total = NL.start[n] + n
    i = 0
    bounds[0] = 0
    for c in range(1, n_chunks):
        target = total * c // n_chunks
        while i < n and NL.start[i] + i < target:
            i += 1
        bounds[c] = i
    bounds[n_chunks] = n
    for c in range(n_chunks):
        last = bounds[c + 1]
        for k in range(NL.start[bounds[c]], NL.start[bounds[c + 1]]):
            last = max(last, NL.j[k] + 1)
        rows[c, 0] = bounds[c]
        rows[c, 1] = last


def set_forces(F, force, torque):
    """Put the summed force and torque of every particle [N, N m] into the buffers of the chunk that owns
    it (a restart's saved forces), the other rows 0, so the next half kick uses them as they were."""
    F.force[:] = 0.0
    F.torque[:] = 0.0
    for c in range(F.bounds.shape[0] - 1):
        own = slice(F.bounds[c], F.bounds[c + 1])
        F.force[c, own] = force[own]
        F.torque[c, own] = torque[own]


@njit(cache=True)
def _zero_rows(a, first, last):
    for i in range(first, last):
        a[i, 0] = 0.0
        a[i, 1] = 0.0
        a[i, 2] = 0.0


@njit(cache=True)
def rebuild(P, F, NL, NS, grid, S, params, counters, walls, periodic, liquid):
    """Neighbour rebuild: wrap periodic centres, (every few builds) re-sort the particles along the
    cells, build the new half list, carry the contact history over. Returns a status code; on
    GROW_* nothing is lost and the caller grows the arrays and calls again."""
    n = P.pos.shape[0]
    friction = params[FRICTION] != 0.0
    sector = False
    if periodic is not None:
        sector = periodic.sector[0] > 0.0
        if sector:
            if walls is not None:
                turned = wrap_sector(P.pos, P.vel, P.omega, walls.xi, periodic, S.wrap)
            else:
                turned = wrap_sector(P.pos, P.vel, P.omega, None, periodic, S.wrap)
            if turned:
                turn_history(NL, periodic, S.wrap, friction)
        else:
            wrap_periodic(P.pos, periodic)
    n_cells = layout_grid(P.pos, params[CELL], periodic, grid)
    bin_particles(P.pos, grid, n_cells)
    interval = int(params[SORT_INTERVAL])
    reorder = interval > 0 and counters[BUILDS] % interval == 0
    if reorder:
        for k in range(n):
            grid.order[k] = grid.items[k]
            grid.new_of_old[grid.items[k]] = k
        _permute_particles(P, walls, liquid, S, grid.order)
        permute_rows(grid.cell_of, grid.order, S.i64)
        for k in range(n):
            grid.items[k] = k
    n_pairs = build_pairs(P.pos, P.radius, P.carrier, params[REACH], grid, periodic, NS.start, NS.j, NS.image,
                          S.chunk)
    if n_pairs < 0:
        if reorder:
            _permute_particles(P, walls, liquid, S, grid.new_of_old)
        counters[NEEDED_PAIRS] = -n_pairs
        return GROW_PAIRS
    if sector:
        lost = carry_history(NL, NS, n_pairs, grid.new_of_old, reorder, friction, periodic.rotation)
    else:
        lost = carry_history(NL, NS, n_pairs, grid.new_of_old, reorder, friction, None)
    if liquid is not None:
        if periodic is not None:
            drop_unbridged(NS, P.pos, P.radius, params[SKIN], periodic.shift, periodic.rotation, S.chunk)
        else:
            drop_unbridged(NS, P.pos, P.radius, params[SKIN], None, None, S.chunk)
    n_pairs = copy_list(NS, NL, S.chunk)
    if liquid is not None:
        build_reverse_index(NL, n_pairs)
    for i in range(n):
        P.pos_at_build[i, 0] = P.pos[i, 0]
        P.pos_at_build[i, 1] = P.pos[i, 1]
        P.pos_at_build[i, 2] = P.pos[i, 2]
    if walls is not None:
        mark_near_walls(walls, P.pos, P.radius, P.inv_mass, params[REACH])
    for c in range(F.force.shape[0]):      # the rows a chunk wrote may not be its rows from now on
        _zero_rows(F.force[c], 0, n)
        _zero_rows(F.torque[c], 0, n)
    balance_chunks(NL, F)
    counters[BUILDS] += 1
    if lost:
        counters[LOST] += lost
        return LOST_CONTACT
    return OK


@njit(cache=True)
def forces_and_events(P, F, NL, T, params, walls, periodic, liquid):
    """Force pass, then (wet scenes with a viscosity) the viscous pass, then (wet scenes, when the force pass
    found any events) the serial event pass and what closes it (wetdem.bridge_law.close_events)."""
    force_pass(P, F, NL, T, params, walls, periodic, liquid)
    if liquid is not None:
        if liquid.lpar[VISCOSITY] > 0.0:
            viscous_pass(P, F, NL, walls, periodic, liquid)
        if liquid.counts.sum() > 0:
            pairs, n_flagged = event_pass(P.radius, NL, liquid, False)
            close_events(P, F, NL, periodic, liquid, pairs, n_flagged)


@njit(cache=True)
def run_chunk(n_steps, pending, P, F, NL, NS, grid, S, T, params, counters, max_disp2, walls, periodic, liquid):
    """Advance ``n_steps`` steps. ``pending``: the first step already kicked and drifted and waits for
    its neighbour rebuild (after a GROW_* return). Returns (steps completed, status)."""
    half_skin = 0.5 * params[SKIN]
    for step in range(n_steps):
        if pending and step == 0:
            rebuild_now = True
        else:
            if step == 0:
                kick(P, F, params, 1, True, max_disp2, walls)
            moved = math.sqrt(max_disp2.max())
            if walls is not None:
                moved += move_walls(walls, params[DT])
            rebuild_now = moved > half_skin
        if rebuild_now:
            status = rebuild(P, F, NL, NS, grid, S, params, counters, walls, periodic, liquid)
            if status != OK:
                return step, status
        forces_and_events(P, F, NL, T, params, walls, periodic, liquid)
        if liquid is not None and liquid.lpar[EVAPORATION] > 0.0:
            evaporate(NL, liquid, params[DT])
        if step + 1 < n_steps:      # this step's closing half kick, the next step's opening one and its drift
            kick(P, F, params, 2, True, max_disp2, walls)
        else:
            kick(P, F, params, 1, False, max_disp2, walls)
        counters[STEPS] += 1
    return n_steps, OK


@njit(cache=True)
def prime(P, F, NL, NS, grid, S, T, params, counters, walls, periodic, liquid, evaluate):
    """First neighbour build and (with ``evaluate``) force evaluation before the first step; a restart
    brings its forces from the saved state instead, so its springs are not incremented twice."""
    status = rebuild(P, F, NL, NS, grid, S, params, counters, walls, periodic, liquid)
    if status == OK and evaluate:
        forces_and_events(P, F, NL, T, params, walls, periodic, liquid)
    return status
