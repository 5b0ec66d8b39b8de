"""Plain-array state (structure of arrays, float64), grouped in named tuples that numba kernels take.

Particles are stored in a locality order that changes at neighbour rebuilds; ``ids`` maps the stored
order back to the user's particle numbering (``sim.particles`` always shows the user's order).
"""
from collections import namedtuple

import numpy as np
from numba import njit, types
from numba.extending import overload

Particles = namedtuple("Particles", [
    "pos",            # (N, 3) m, centres
    "vel",            # (N, 3) m/s
    "omega",          # (N, 3) rad/s, angular velocity
    "radius",         # (N,) m
    "inv_mass",       # (N,) 1/kg; 0 for a particle that moves with a prescribed velocity
    "inv_inertia",    # (N,) 1/(kg m^2), solid sphere I = 2/5 m r^2
    "species",        # (N,) int32, row of the pair tables
    "ids",            # (N,) int64, user index of each stored particle
    "carrier",        # (N,) int32, wall whose rigid motion a fixed particle follows (−1: none)
    "pos_at_build",   # (N, 3) m, centres at the last neighbour build (unwrapped)
])

Forces = namedtuple("Forces", [
    "force",          # (C, N, 3) N, one buffer per thread chunk; a particle's force is the sum over C
    "torque",         # (C, N, 3) N m
    "bounds",         # (C + 1,) int64, particle index range of each chunk
    "rows",           # (C, 2) int64, rows [first, last + 1) that chunk c writes (its particles and their
                      #   partners); every row of force[c], torque[c] outside them stays 0
    "block",          # (C, R·S) float64, each chunk's block of touching pairs (wetdem.pair_loop), scratch
    "block_pairs",    # (C, 4, B) uint32, the block's pair, particle, partner and image code, scratch
])

NeighborList = namedtuple("NeighborList", [
    "start",          # (N + 1,) int64, CSR offsets into the pair arrays (half list, i < j)
    "j",              # (cap,) int32, partner of each pair
    "image",          # (cap,) int8, periodic image code of j as seen from i (13 = no shift)
    "touch",          # (cap,) uint8, 1 while the pair is in mechanical contact
    "xi",             # (cap, 3) m, tangential spring (contact history); (0, 3) without friction
    "bridge",         # (cap,) m^3, capillary bridge volume (0: no bridge); (0,) in a dry scene
    "share",          # (cap, 2) m^3, what i and j gave to the bridge (own-share rupture); (0, 2) dry
    "event",          # (cap,) uint8, formation (1) / rupture (2) found by the force pass; (0,) dry
    "rev_start",      # (N + 1,) int64, CSR offsets of the pairs in which a particle is j; (1,) dry
    "rev_k",          # (cap,) int64, those pairs' indices; (0,) dry
])

Walls = namedtuple("Walls", [
    "kind",           # (W,) int32: 0 plane, 1 cylinder
    "point",          # (W, 3) m, a point of the plane / of the axis (moves with the wall velocity)
    "direction",      # (W, 3) unit normal (plane, into the granular side) or axis (cylinder)
    "radius",         # (W,) m, cylinder radius
    "inside",         # (W,) int8, 1: particles inside the cylinder
    "velocity",       # (W, 3) m/s
    "spin",           # (W,) rad/s about direction through point
    "species",        # (W,) int32
    "point_at_build", # (W, 3) m, wall points at the last neighbour build
    "span",           # (W, 2) m, plane: radial range [r_min, r_max) about its normal through point
    "span_at_build",  # (W, 2) m, the span widened by the reach (for the near-wall marks)
    "near",           # (N,) int64, bit w set: the particle was within reach of wall w at the last build
    "touch",          # (N, W) uint8, particle-wall contact flags (history, in particle order)
    "xi",             # (N, W, 3) m, particle-wall tangential springs
])

Periodic = namedtuple("Periodic", [
    "lower",          # (3,) m, box lower corner
    "length",         # (3,) m, box edge lengths
    "mask",           # (3,) uint8, 1 for a periodic axis
    "shift",          # (27, 3) m, translation of each image code (sx+1)*9 + (sy+1)*3 + (sz+1)
    "rotation",       # (27, 2) cos, sin of each image code's rotation about the z axis through the origin
    "sector",         # (1,) rad, angle α of an angular-periodic sector (0: a box, translations only)
])


def periodic_arrays(periodic):
    """(shift, rotation) of a Periodic, or (None, None) without one: for compiled code, where the choice
    is made at compile time (the loops get plain arrays or None, never the tuple)."""
    return (None, None) if periodic is None else (periodic.shift, periodic.rotation)


@overload(periodic_arrays, jit_options={"cache": True})
def _periodic_arrays(periodic):
    if isinstance(periodic, types.NoneType):
        return lambda periodic: (None, None)
    return lambda periodic: (periodic.shift, periodic.rotation)

PairTables = namedtuple("PairTables", [
    "kn", "kt", "gn", "gt", "mu",   # (S, S) N/m, N/m, kg/s, kg/s, 1
])

NO_IMAGE = 13
# angular-periodic sector: j's image is j rotated by −α (ROTATE_BACK) or +α (ROTATE_ON) about the z axis
ROTATE_BACK = 12
ROTATE_ON = 14


@njit(cache=True, inline="always")
def image_position(pos, j, code, shift, rot):
    """Centre [m] of particle j's periodic image of code ``code``: x_j' = R x_j + t, R the turn about the
    z axis with cosine and sine rot[code], t = shift[code]; x_j itself for NO_IMAGE or without periodic
    images (``shift`` None). (The force pass writes this out itself, since it also turns j's velocity and
    spin and skips the turn of a box image.)"""
    x0, x1, x2 = pos[j, 0], pos[j, 1], pos[j, 2]
    if shift is None or code == NO_IMAGE:
        return x0, x1, x2
    c, s = rot[code, 0], rot[code, 1]
    return c * x0 - s * x1 + shift[code, 0], s * x0 + c * x1 + shift[code, 1], x2 + shift[code, 2]


def inverse_image(code):
    """The image code of i as seen from j when j's image as seen from i has ``code``."""
    return 26 - code


def box_periodic(lower, length, mask):
    """Periodic box: image code (sx+1)*9 + (sy+1)*3 + (sz+1) shifts j by (sx L_x, sy L_y, sz L_z)."""
    shift = np.zeros((27, 3))
    for sx in (-1, 0, 1):
        for sy in (-1, 0, 1):
            for sz in (-1, 0, 1):
                shift[(sx + 1) * 9 + (sy + 1) * 3 + (sz + 1)] = (sx * length[0], sy * length[1], sz * length[2])
    rotation = np.zeros((27, 2))
    rotation[:, 0] = 1.0
    return Periodic(np.asarray(lower, float), np.asarray(length, float), np.asarray(mask, np.uint8), shift,
                    rotation, np.zeros(1))


def sector_periodic(angle):
    """Angular-periodic sector 0 ≤ φ < α about the z axis through the origin: an image of j is j rotated by
    ∓α (codes ROTATE_BACK, ROTATE_ON); positions, velocities and angular velocities rotate alike."""
    rotation = np.zeros((27, 2))
    rotation[:, 0] = 1.0
    rotation[ROTATE_BACK] = (np.cos(angle), -np.sin(angle))
    rotation[ROTATE_ON] = (np.cos(angle), np.sin(angle))
    return Periodic(np.zeros(3), np.zeros(3), np.zeros(3, np.uint8), np.zeros((27, 3)), rotation,
                    np.array([float(angle)]))


def empty_neighbor_list(n, capacity, friction, wet=False):
    wet_capacity = capacity if wet else 0
    return NeighborList(
        start=np.zeros(n + 1, np.int64),
        j=np.zeros(capacity, np.int32),
        image=np.full(capacity, NO_IMAGE, np.int8),
        touch=np.zeros(capacity, np.uint8),
        xi=np.zeros((capacity if friction else 0, 3)),
        bridge=np.zeros(wet_capacity),
        share=np.zeros((wet_capacity, 2)),
        event=np.zeros(wet_capacity, np.uint8),
        rev_start=np.zeros(n + 1 if wet else 1, np.int64),
        rev_k=np.zeros(wet_capacity, np.int64),
    )
