"""Contact and capillary forces of every listed pair and particle–wall contact, read off a state without
changing it: what the coarse-grained stress of wetdem.fields needs (docs/fields.md).

The laws are the force pass's (wetdem.engine): the normal force f_n = k_n δ − γ_n v_n (linear spring-dashpot,
clipped at 0 without tension), the tangential force of the stored spring ξ,

    f_t = −k_t ξ − γ_t v_t,   |f_t| ≤ μ |f_n|,

which is the force the last pass applied (after a Coulomb slip the pass resets ξ so that this holds), and the
force of each bridge under the scene's law (wetdem.bridge_law): its capillary force and, with a viscosity, its
viscous force (``viscous_force``, the viscous pass's). Velocities are the state's, so the dashpot and viscous
terms are those of the state's velocities (the pass used the half-step ones: a difference of order γ a Δt).
Nothing here runs in the time loop: the field recorder calls it once per snapshot.
"""
import math

from numba import njit

from .bridge_law import (DRY, INVISCID, bridge_force, bridge_law, touching_bridge_force, viscous_force,
                         viscous_law, viscous_wall_force)
from .contact.normal import linear_spring_dashpot
from .contact.tangential import coulomb_cap
from .geometry.walls import wall_distance, wall_surface_velocity
from .liquid import VISCOSITY
from .state import NO_IMAGE


@njit(cache=True, inline="always")
def _spring_force(xi, k, kt, gt, mu, fn_abs, vtx, vty, vtz):
    """f_t = −k_t ξ − γ_t v_t of the stored spring ξ = xi[k], cut at μ|f_n| [N]."""
    fx, fy, fz, _ = coulomb_cap(-kt * xi[k, 0] - gt * vtx, -kt * xi[k, 1] - gt * vty, -kt * xi[k, 2] - gt * vtz,
                                mu * fn_abs)
    return fx, fy, fz


@njit(cache=True)
def pair_forces(pos, vel, omega, radius, species, start, partner, image, touch, xi, bridge, T, tension, friction,
                shift, rot, lpar, lint, contact, capillary):
    """Forces on i from j for every listed pair k (n_pairs = start[-1]), in i's frame: ``contact[k]`` (n_pairs, 3)
    the elastic, dissipative and friction force of a touching pair [N], ``capillary[k]`` (n_pairs, 3) its
    bridge's force [N], capillary and viscous (zero without one). j's image: x_j' = R x_j + t, its velocity and
    spin turned by R."""
    law = DRY
    viscous = False
    vlaw = INVISCID
    if lpar is not None:
        law = bridge_law(lpar, lint)
        viscous = lpar[VISCOSITY] > 0.0
        vlaw = viscous_law(lpar, lint)
    wet = bridge.shape[0] > 0
    for i in range(radius.shape[0]):
        ri = radius[i]
        si = species[i]
        for k in range(start[i], start[i + 1]):
            for a in range(3):
                contact[k, a] = 0.0
                capillary[k, a] = 0.0
            volume = bridge[k] if wet else 0.0
            if not touch[k] and volume <= 0.0:
                continue
            j = partner[k]
            rj = radius[j]
            xj0, xj1, xj2 = pos[j, 0], pos[j, 1], pos[j, 2]
            vj0, vj1, vj2 = vel[j, 0], vel[j, 1], vel[j, 2]
            wj0, wj1, wj2 = omega[j, 0], omega[j, 1], omega[j, 2]
            if shift is not None and image[k] != NO_IMAGE:
                c, s = rot[image[k], 0], rot[image[k], 1]
                xj0, xj1 = c * xj0 - s * xj1 + shift[image[k], 0], s * xj0 + c * xj1 + shift[image[k], 1]
                xj2 += shift[image[k], 2]
                vj0, vj1 = c * vj0 - s * vj1, s * vj0 + c * vj1
                wj0, wj1 = c * wj0 - s * wj1, s * wj0 + c * wj1
            d0, d1, d2 = pos[i, 0] - xj0, pos[i, 1] - xj1, pos[i, 2] - xj2
            dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            if dist == 0.0:
                continue
            n0, n1, n2 = d0 / dist, d1 / dist, d2 / dist
            gap = dist - ri - rj
            if volume > 0.0:
                fc = touching_bridge_force(ri, rj, gap, volume, law) if touch[k] else \
                    bridge_force(ri, rj, gap, volume, law)
                capillary[k, 0] = -fc * n0
                capillary[k, 1] = -fc * n1
                capillary[k, 2] = -fc * n2
                if viscous:
                    v0, v1, v2, _, _, _, _, _ = viscous_force(ri, rj, d0, d1, d2, vel[i, 0] - vj0, vel[i, 1] - vj1,
                                                              vel[i, 2] - vj2, omega[i, 0], omega[i, 1], omega[i, 2],
                                                              wj0, wj1, wj2, vlaw)
                    capillary[k, 0] += v0
                    capillary[k, 1] += v1
                    capillary[k, 2] += v2
            if not touch[k]:
                continue
            overlap = -gap
            ai, aj = ri - 0.5 * overlap, rj - 0.5 * overlap
            s0 = ai * omega[i, 0] + aj * wj0
            s1 = ai * omega[i, 1] + aj * wj1
            s2 = ai * omega[i, 2] + aj * wj2
            c0 = vel[i, 0] - vj0 - (s1 * n2 - s2 * n1)
            c1 = vel[i, 1] - vj1 - (s2 * n0 - s0 * n2)
            c2 = vel[i, 2] - vj2 - (s0 * n1 - s1 * n0)
            vn = c0 * n0 + c1 * n1 + c2 * n2
            sj = species[j]
            fn = linear_spring_dashpot(overlap, vn, T.kn[si, sj], T.gn[si, sj], tension)
            f0, f1, f2 = fn * n0, fn * n1, fn * n2
            if friction:
                t0, t1, t2 = _spring_force(xi, k, T.kt[si, sj], T.gt[si, sj], T.mu[si, sj], abs(fn),
                                           c0 - vn * n0, c1 - vn * n1, c2 - vn * n2)
                f0 += t0
                f1 += t1
                f2 += t2
            contact[k, 0] = f0
            contact[k, 1] = f1
            contact[k, 2] = f2


@njit(cache=True)
def wall_forces(pos, vel, omega, radius, species, walls, T, tension, friction, wall_bridge, lpar, lint, contact,
                capillary, branch):
    """Forces on each particle i from each wall w (N, W, 3) [N]: ``contact[i, w]`` of a touching contact,
    ``capillary[i, w]`` of a particle-wall bridge, capillary and viscous, and ``branch[i, w]`` = x_i − x_c [m],
    x_c the point of the wall's surface nearest to the centre (the contact point); all zero where the pair
    has neither."""
    kind, point, direction, wall_radius, inside = walls.kind, walls.point, walls.direction, walls.radius, walls.inside
    law = DRY
    viscous = False
    vlaw = INVISCID
    if lpar is not None:
        law = bridge_law(lpar, lint)
        viscous = lpar[VISCOSITY] > 0.0
        vlaw = viscous_law(lpar, lint)
    wet = wall_bridge.shape[1] > 0
    for i in range(radius.shape[0]):
        ri = radius[i]
        x0, x1, x2 = pos[i, 0], pos[i, 1], pos[i, 2]
        for w in range(kind.shape[0]):
            for a in range(3):
                contact[i, w, a] = 0.0
                capillary[i, w, a] = 0.0
                branch[i, w, a] = 0.0
            volume = wall_bridge[i, w] if wet else 0.0
            if not walls.touch[i, w] and volume <= 0.0:
                continue
            dist, n0, n1, n2 = wall_distance(kind, point, direction, wall_radius, inside, walls.span, w, x0, x1, x2)
            if not dist < math.inf:
                continue
            branch[i, w, 0] = dist * n0
            branch[i, w, 1] = dist * n1
            branch[i, w, 2] = dist * n2
            overlap = ri - dist
            if volume > 0.0:
                fc = touching_bridge_force(ri, math.inf, -overlap, volume, law) if walls.touch[i, w] else \
                    bridge_force(ri, math.inf, -overlap, volume, law)
                capillary[i, w, 0] = -fc * n0
                capillary[i, w, 1] = -fc * n1
                capillary[i, w, 2] = -fc * n2
                if viscous:
                    u0, u1, u2 = wall_surface_velocity(point, direction, walls.velocity, walls.spin, w,
                                                       x0 - dist * n0, x1 - dist * n1, x2 - dist * n2)
                    v0, v1, v2, _, _, _, _ = viscous_wall_force(ri, dist, n0, n1, n2, vel[i, 0] - u0, vel[i, 1] - u1,
                                                                vel[i, 2] - u2, omega[i, 0], omega[i, 1],
                                                                omega[i, 2], vlaw)
                    capillary[i, w, 0] += v0
                    capillary[i, w, 1] += v1
                    capillary[i, w, 2] += v2
            if not walls.touch[i, w]:
                continue
            u0, u1, u2 = wall_surface_velocity(point, direction, walls.velocity, walls.spin, w, x0 - dist * n0,
                                               x1 - dist * n1, x2 - dist * n2)
            w0, w1, w2 = omega[i, 0], omega[i, 1], omega[i, 2]
            c0 = vel[i, 0] - dist * (w1 * n2 - w2 * n1) - u0
            c1 = vel[i, 1] - dist * (w2 * n0 - w0 * n2) - u1
            c2 = vel[i, 2] - dist * (w0 * n1 - w1 * n0) - u2
            vn = c0 * n0 + c1 * n1 + c2 * n2
            si, sw = species[i], walls.species[w]
            fn = linear_spring_dashpot(overlap, vn, T.kn[si, sw], T.gn[si, sw], tension)
            f0, f1, f2 = fn * n0, fn * n1, fn * n2
            if friction:
                t0, t1, t2 = _spring_force(walls.xi[i], w, T.kt[si, sw], T.gt[si, sw], T.mu[si, sw], abs(fn),
                                           c0 - vn * n0, c1 - vn * n1, c2 - vn * n2)
                f0 += t0
                f1 += t1
                f2 += t2
            contact[i, w, 0] = f0
            contact[i, w, 1] = f1
            contact[i, w, 2] = f2
