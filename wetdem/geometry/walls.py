"""Analytic wall primitives: plane (optionally limited to a disc or ring about its normal through its
point, r_min ≤ ρ < r_max) and cylinder (particles inside or outside).

A wall may translate with a constant velocity and spin with a constant angular velocity about its
own normal (plane) or axis (cylinder) through its point; spinning leaves the surface in place and only
gives it a tangential surface velocity v_w + Ω ê × (c − p) at the contact point c.
"""
import math

import numpy as np
from numba import njit

from ..state import Walls

PLANE = 0
CYLINDER = 1
#: wall type name (scene key walls[].type) → kernel id (the branches of wall_distance)
WALL_KINDS = {"plane": PLANE, "cylinder": CYLINDER}


@njit(cache=True, inline="always")
def wall_distance(kind, point, direction, radius, inside, span, w, x0, x1, x2):
    """Distance from a centre to wall ``w``'s surface and the unit normal from the wall to the centre
    (``surface_distance`` of that wall's row of the wall arrays)."""
    return surface_distance(kind[w], point[w, 0], point[w, 1], point[w, 2], direction[w, 0], direction[w, 1],
                            direction[w, 2], radius[w], inside[w], span[w, 0], span[w, 1], x0, x1, x2)


@njit(cache=True, inline="always")
def surface_distance(kind, p0, p1, p2, e0, e1, e2, radius, inside, lo, hi, x0, x1, x2):
    """Distance from the centre x to a wall's surface and the unit normal from the wall to the centre, the
    wall given by scalars: its kind, point p, unit normal or axis ê, radius R, inside flag and span
    [lo, hi) (a plane's; m).

    Plane: d = (x − p)·n̂, for a centre whose distance ρ from the normal through p lies in the plane's
    span [r_min, r_max) (elsewhere d = ∞: no contact).  Cylinder of radius R about axis ê through p, with
    ρ the distance of x from the axis: inside d = R − ρ, n̂ towards the axis; outside d = ρ − R, n̂ away
    from it. Scalars only: a loop over the particles that calls it pays no reference counts.
    """
    q0 = x0 - p0
    q1 = x1 - p1
    q2 = x2 - p2
    along = q0 * e0 + q1 * e1 + q2 * e2
    if kind == PLANE:
        if lo > 0.0 or hi < math.inf:
            r0 = q0 - along * e0
            r1 = q1 - along * e1
            r2 = q2 - along * e2
            rho2 = r0 * r0 + r1 * r1 + r2 * r2
            if rho2 < lo * lo or rho2 >= hi * hi:
                return math.inf, e0, e1, e2
        return along, e0, e1, e2
    r0 = q0 - along * e0
    r1 = q1 - along * e1
    r2 = q2 - along * e2
    rho = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    if rho == 0.0:
        return radius, 1.0, 0.0, 0.0
    inv = 1.0 / rho
    if inside:
        return radius - rho, -r0 * inv, -r1 * inv, -r2 * inv
    return rho - radius, r0 * inv, r1 * inv, r2 * inv


@njit(cache=True, inline="always")
def wall_surface_velocity(point, direction, velocity, spin, w, c0, c1, c2):
    """Velocity of wall ``w``'s surface at the point c: v_w + Ω ê × (c − p)."""
    om = spin[w]
    v0, v1, v2 = velocity[w, 0], velocity[w, 1], velocity[w, 2]
    if om != 0.0:
        e0, e1, e2 = direction[w, 0], direction[w, 1], direction[w, 2]
        r0 = c0 - point[w, 0]
        r1 = c1 - point[w, 1]
        r2 = c2 - point[w, 2]
        v0 += om * (e1 * r2 - e2 * r1)
        v1 += om * (e2 * r0 - e0 * r2)
        v2 += om * (e0 * r1 - e1 * r0)
    return v0, v1, v2


@njit(cache=True)
def move_walls(walls, dt):
    """Translate the walls by Δt v_w; returns the largest displacement of a wall surface since the last
    build (a plane moving within itself, or a cylinder along its axis, has not moved its surface)."""
    largest = 0.0
    for w in range(walls.kind.shape[0]):
        for a in range(3):
            walls.point[w, a] += dt * walls.velocity[w, a]
        e0 = walls.point[w, 0] - walls.point_at_build[w, 0]
        e1 = walls.point[w, 1] - walls.point_at_build[w, 1]
        e2 = walls.point[w, 2] - walls.point_at_build[w, 2]
        d0, d1, d2 = walls.direction[w, 0], walls.direction[w, 1], walls.direction[w, 2]
        along = e0 * d0 + e1 * d1 + e2 * d2
        if walls.kind[w] == PLANE:
            moved = abs(along)
        else:
            moved = math.sqrt(max(e0 * e0 + e1 * e1 + e2 * e2 - along * along, 0.0))
        largest = max(largest, moved)
    return largest


@njit(cache=True)
def mark_near_walls(walls, pos, radius, inv_mass, reach):
    """Bit w of near[i] is set when moving particle i lies within r_i + reach of wall w (rebuild time),
    so the force pass tests only those walls (a plane's span is widened by the reach, since a centre
    moves less than that between builds); the walls' positions at this build are recorded."""
    record_wall_build(walls, reach)
    mark_near_range(0, pos.shape[0], walls.kind, walls.point, walls.direction, walls.radius, walls.inside,
                    walls.span_at_build, walls.near, pos, radius, inv_mass, reach)


@njit(cache=True)
def record_wall_build(walls, reach):
    """The walls' points at this build, and their spans widened by the reach [m] (``mark_near_walls``)."""
    for w in range(walls.kind.shape[0]):
        for a in range(3):
            walls.point_at_build[w, a] = walls.point[w, a]
        walls.span_at_build[w, 0] = max(walls.span[w, 0] - reach, 0.0)
        walls.span_at_build[w, 1] = walls.span[w, 1] + reach


@njit(cache=True, inline="always")
def mark_near_range(i0, i1, kind, point, direction, wall_radius, inside, span, near, pos, radius, inv_mass, reach):
    """near[i] for i0 ≤ i < i1: the walls within r_i + reach of moving particle i, as bits
    (``mark_near_walls``; the CUDA build calls it for one particle per thread). The loop is here and the
    distance takes scalars, so a CPU build pays the arrays' reference counts once, not per particle."""
    for i in range(i0, i1):
        mask = 0
        if inv_mass[i] > 0.0:
            x0, x1, x2 = pos[i, 0], pos[i, 1], pos[i, 2]
            for w in range(kind.shape[0]):
                dist, n0, n1, n2 = surface_distance(kind[w], point[w, 0], point[w, 1], point[w, 2], direction[w, 0],
                                                    direction[w, 1], direction[w, 2], wall_radius[w], inside[w],
                                                    span[w, 0], span[w, 1], x0, x1, x2)
                if dist < radius[i] + reach:
                    mask |= 1 << w
        near[i] = mask


@njit(cache=True, inline="always")
def carry_with_wall(walls, w, pos, vel, omega, i, dt):
    """Move a fixed particle with wall ``w`` over one step: its centre turns by Ω Δt about the wall's
    axis ê through p (Rodrigues: r' = r cos θ + (ê × r) sin θ + ê (ê·r)(1 − cos θ)) and translates by
    v_w Δt; its velocity is v_w + Ω ê × r', its angular velocity Ω ê (rigid motion with the wall)."""
    om = walls.spin[w]
    e0, e1, e2 = walls.direction[w, 0], walls.direction[w, 1], walls.direction[w, 2]
    p0, p1, p2 = walls.point[w, 0], walls.point[w, 1], walls.point[w, 2]
    r0, r1, r2 = pos[i, 0] - p0, pos[i, 1] - p1, pos[i, 2] - p2
    if om != 0.0:
        c = math.cos(om * dt)
        s = math.sin(om * dt)
        er = e0 * r0 + e1 * r1 + e2 * r2
        x0 = r0 * c + (e1 * r2 - e2 * r1) * s + e0 * er * (1.0 - c)
        x1 = r1 * c + (e2 * r0 - e0 * r2) * s + e1 * er * (1.0 - c)
        x2 = r2 * c + (e0 * r1 - e1 * r0) * s + e2 * er * (1.0 - c)
        r0, r1, r2 = x0, x1, x2
    v0, v1, v2 = walls.velocity[w, 0], walls.velocity[w, 1], walls.velocity[w, 2]
    pos[i, 0] = p0 + r0 + dt * v0
    pos[i, 1] = p1 + r1 + dt * v1
    pos[i, 2] = p2 + r2 + dt * v2
    vel[i, 0] = v0 + om * (e1 * r2 - e2 * r1)
    vel[i, 1] = v1 + om * (e2 * r0 - e0 * r2)
    vel[i, 2] = v2 + om * (e0 * r1 - e1 * r0)
    omega[i, 0] = om * e0
    omega[i, 1] = om * e1
    omega[i, 2] = om * e2


def wall_tables(scene):
    """The scene's walls (box faces that are not periodic, or the split-bottom cell's four walls, then
    [[walls]]) as plain dicts, each with a ``name`` for messages and docs: x-, x+, y-, y+, z-, z+ (box faces),
    disc, ring, inner, outer (the cell's), walls[k]."""
    walls = []
    geo = scene["geometry"]
    names = [s["name"] for s in (scene["species"] or [scene["material"]])]    # a Scene or its data dict
    default_species = geo["wall_species"] or names[0]
    if geo["kind"] == "box":
        for axis in range(3):
            if geo["periodic"][axis]:
                continue
            for side, corner in ((1.0, geo["lower"]), (-1.0, geo["upper"])):
                normal = [0.0, 0.0, 0.0]
                normal[axis] = side
                walls.append(dict(name="xyz"[axis] + ("-" if side > 0 else "+"), type="plane", point=list(corner), normal=normal, velocity=[0.0] * 3,
                                  angular_velocity=0.0, species=default_species, radius=None, inside=True,
                                  axis=[0.0, 0.0, 1.0], span=[0.0, math.inf]))
    elif geo["kind"] == "split-bottom":
        from .split_bottom import cell_walls
        walls.extend(cell_walls(geo, default_species))
    for k, w in enumerate(scene["walls"]):
        walls.append(dict(w, name=f"walls[{k}]", species=w["species"] or names[0],
                          span=[w["radius_min"], w["radius_max"] or math.inf]))
    return walls


def make_walls(tables, species_index, n_particles):
    """Walls arrays from wall dicts (``wall_tables``); the history arrays are sized for the particles."""
    n = len(tables)
    kind = np.array([WALL_KINDS[w["type"]] for w in tables], np.int32)
    direction = np.zeros((n, 3))
    for k, w in enumerate(tables):
        vec = np.asarray(w["normal"] if w["type"] == "plane" else w["axis"], float)
        direction[k] = vec / np.linalg.norm(vec)
    return Walls(
        kind=kind,
        point=np.array([w["point"] for w in tables], float).reshape(n, 3),
        direction=direction,
        radius=np.array([w["radius"] or 0.0 for w in tables], float),
        inside=np.array([1 if w["inside"] else 0 for w in tables], np.int8),
        velocity=np.array([w["velocity"] for w in tables], float).reshape(n, 3),
        spin=np.array([w["angular_velocity"] for w in tables], float),
        species=np.array([species_index[w["species"]] for w in tables], np.int32),
        point_at_build=np.array([w["point"] for w in tables], float).reshape(n, 3),
        span=np.array([w["span"] for w in tables], float).reshape(n, 2),
        span_at_build=np.array([w["span"] for w in tables], float).reshape(n, 2),
        near=np.zeros(n_particles, np.int64),
        touch=np.zeros((n_particles, n), np.uint8),
        xi=np.zeros((n_particles, n, 3)),
    )
