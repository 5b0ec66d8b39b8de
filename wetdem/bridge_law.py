"""The capillary law of a wet scene as the compiled loops use it: :class:`BridgeLaw`, the scene's switches
and constants as one named value (loop invariants), and the force and rupture gap of one bridge under it.
The engine's pair and wall loops and the guard's bridge potentials share these functions; after the event
pass, :func:`close_events` adds the force of the bridges formed in it where the dialect has them pull at
the first touching evaluation.

    F(s) = capillary_force(law, s, V, R(r_i, r_j))       (wetdem.capillary_laws, with the overlap rule)
    s_c  = rupture_gap(criterion, V, θ, R), capped at cap (r_i + r_j) where the dialect caps it

R is the radius of the dialect's convention; a wall is r_j = inf.

With a viscosity η > 0 (``liquid.viscosity``) a particle-particle bridge also resists the relative motion
(:func:`viscous_force`, docs/liquid.md "Viscous forces"), with R* = r_i r_j/(r_i + r_j) and the gap held at s_min:

    F_n = −6π η R*² v_n / s,   F_t = −6π η R* (8/15 ln(R*/s) + 0.9588) v_t    (force on i; v = v_i − v_j at the lever)

It runs in a pass of its own (``wetdem.engine.viscous_pass``), only in scenes with η > 0.
"""
from collections import namedtuple

import math

from numba import njit

from .capillary_laws import MODEL_NONE, OVERLAP_NONE, capillary_force, effective_radius, rupture_gap_capped
from .liquid import (CAP_RATIO, CONTACT_COEFF, CONVENTION, FORCE_AT_FORMATION, GAMMA, MODEL, OVERLAP, RUPTURE,
                     SOULIE_EFFECTIVE, THETA, VISCOSITY, VISCOUS_GAP_RULE, VISCOUS_LEVER, VISCOUS_MIN_GAP,
                     VISCOUS_MIN_GAP_RATIO, follow_ruptures, row_of)
from .state import NO_IMAGE, image_position, periodic_arrays

BridgeLaw = namedtuple("BridgeLaw", [
    "model",            # force law id (capillary_laws.MODEL_IDS)
    "overlap",          # overlap rule id (capillary_laws.OVERLAP_MODES)
    "convention",       # radius convention id (capillary_laws.RADIUS_CONVENTIONS)
    "pair_effective",   # 1: a law with pair radii gets R for both (YADE's Soulié variant)
    "criterion",        # rupture criterion id (capillary_laws.RUPTURE_IDS)
    "gamma",            # surface tension [N/m]
    "theta",            # contact angle [rad]
    "cap",              # rupture cap ratio (s_c <= cap (r_i + r_j); 0: none)
    "contact",          # C [N/m]: a touching bridge pulls with C R whatever its volume; 0: evaluate the law
])

#: the law of a dry scene (no bridge is ever evaluated with it)
DRY = BridgeLaw(0, 0, 0, 0, 0, 0.0, 0.0, 0.0, 0.0)

ViscousLaw = namedtuple("ViscousLaw", [
    "eta",              # dynamic viscosity [Pa s] (> 0 wherever the law is used)
    "min_gap",          # s_min [m] given by the scene (0: by the ratio)
    "min_gap_ratio",    # s_min / R* (0: by min_gap); s_min = max(min_gap, min_gap_ratio R*)
    "cutoff",           # 1: no viscous force at s <= s_min nor while touching; 0: the force at s_min there
    "radius_lever",     # 1: a stretched bridge's lever arms are r_i, r_j (LIGGGHTS); 0: r_i + s/2 (the gap's middle)
])

#: the viscous law of a scene without viscosity (no bridge is ever evaluated with it)
INVISCID = ViscousLaw(0.0, 0.0, 0.0, 0, 0)

#: Goldman, Cox & Brenner (1967): F_t = 6π η R (8/15 ln(R/s) + GOLDMAN_CONSTANT) v_t for a sphere sliding near a wall
GOLDMAN_SLOPE = 8.0 / 15.0
GOLDMAN_CONSTANT = 0.9588


@njit(cache=True, inline="always")
def viscous_law(lpar, lint):
    """The :class:`ViscousLaw` of a wet scene's liquid parameters (wetdem.liquid: ``lpar``, ``lint``)."""
    return ViscousLaw(lpar[VISCOSITY], lpar[VISCOUS_MIN_GAP], lpar[VISCOUS_MIN_GAP_RATIO], lint[VISCOUS_GAP_RULE],
                      lint[VISCOUS_LEVER])


@njit(cache=True, inline="always")
def viscous_coefficients(ri, rj, gap, law):
    """(c_n, c_t) [kg/s] of a bridge at surface gap ``gap`` [m] (< 0 while touching): F_n = −c_n v_n along the
    normal, F_t = −c_t v_t. R* = r_i r_j/(r_i + r_j); below s_min = max(min_gap, min_gap_ratio R*) the gap is
    held at s_min, or (cutoff) both are 0. c_n = 6π η R*²/s (Reynolds), c_t = 6π η R* (8/15 ln(R*/s) + 0.9588)
    (Goldman), not below 0 (it would be past s = 6.03 R*, far outside the formula's s ≪ R*)."""
    return viscous_coefficients_of(ri * rj / (ri + rj), gap, law)


@njit(cache=True, inline="always")
def viscous_coefficients_of(r, gap, law):
    """(c_n, c_t) [kg/s] of ``viscous_coefficients`` for the effective radius ``r`` = R* [m] (a wall: r_i)."""
    s_min = max(law.min_gap, law.min_gap_ratio * r)
    s = gap
    if gap <= s_min:
        if law.cutoff:
            return 0.0, 0.0
        s = s_min
    stokes = 6.0 * math.pi * law.eta * r
    return stokes * r / s, stokes * max(GOLDMAN_SLOPE * math.log(r / s) + GOLDMAN_CONSTANT, 0.0)


@njit(cache=True, inline="always")
def viscous_force(ri, rj, d0, d1, d2, u0, u1, u2, wi0, wi1, wi2, wj0, wj1, wj2, law):
    """Viscous force of a bridge on i [N] and its torque lever: d = x_i − x_j (j's image), u = v_i − v_j, w_i,
    w_j the spins [rad/s] (j's turned into i's frame). The relative velocity is taken at the lever points,
    v_c = u − (a_i w_i + a_j w_j) × n̂, n̂ = d/|d|, as the friction's; a_i = r_i + s/2 (r_i − δ/2 while
    touching), with ``radius_lever`` a_i = r_i for a stretched bridge. Returns (F0, F1, F2, m0, m1, m2, a_i,
    a_j): F on i (−F on j), m = n̂ × F_t, so the torque on i is −a_i m and on j −a_j m."""
    dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    gap = dist - ri - rj
    cn, ct = viscous_coefficients(ri, rj, gap, law)
    inv = 1.0 / dist
    n0, n1, n2 = d0 * inv, d1 * inv, d2 * inv
    ai = ri + 0.5 * gap
    aj = rj + 0.5 * gap
    if law.radius_lever and gap >= 0.0:
        ai, aj = ri, rj
    F0, F1, F2, m0, m1, m2 = _viscous_at(cn, ct, u0, u1, u2, ai * wi0 + aj * wj0, ai * wi1 + aj * wj1,
                                         ai * wi2 + aj * wj2, n0, n1, n2)
    return F0, F1, F2, m0, m1, m2, ai, aj


@njit(cache=True, inline="always")
def _viscous_at(cn, ct, u0, u1, u2, s0, s1, s2, n0, n1, n2):
    """The viscous force −c_n v_n n̂ − c_t v_t [N] and m = n̂ × F_t for the relative velocity at the lever
    points v_c = u − s × n̂ (s = a_i ω_i + a_j ω_j, the levers' spins)."""
    c0 = u0 - (s1 * n2 - s2 * n1)
    c1 = u1 - (s2 * n0 - s0 * n2)
    c2 = u2 - (s0 * n1 - s1 * n0)
    vn = c0 * n0 + c1 * n1 + c2 * n2
    t0 = -ct * (c0 - vn * n0)
    t1 = -ct * (c1 - vn * n1)
    t2 = -ct * (c2 - vn * n2)
    fn = -cn * vn
    return fn * n0 + t0, fn * n1 + t1, fn * n2 + t2, n1 * t2 - n2 * t1, n2 * t0 - n0 * t2, n0 * t1 - n1 * t0


@njit(cache=True, inline="always")
def viscous_wall_force(ri, dist, n0, n1, n2, u0, u1, u2, w0, w1, w2, law):
    """Viscous force of a particle-wall bridge on the particle [N] and its torque lever: ``dist`` the centre's
    distance from the wall's surface, n̂ from the wall to the centre, u = v_i − v_wall (the wall's surface
    velocity at its nearest point), w the particle's spin [rad/s]. The sphere-plane limit of the pair's
    forces, R* = r_i: F_n = −6π η r_i² v_n/s (Reynolds) and F_t = −6π η r_i (8/15 ln(r_i/s) + 0.9588) v_t
    (Goldman, Cox & Brenner, Chem. Eng. Sci. 22 (1967) 637, whose result is for a sphere beside a plane),
    s = dist − r_i held at s_min as for a pair; v at the lever point, v_c = u − a w × n̂ with a = r_i + s/2
    (r_i for a stretched bridge with ``radius_lever``). Returns (F0, F1, F2, m0, m1, m2, a): the torque on
    the particle is −a m, m = n̂ × F_t."""
    gap = dist - ri
    cn, ct = viscous_coefficients_of(ri, gap, law)
    a = ri + 0.5 * gap
    if law.radius_lever and gap >= 0.0:
        a = ri
    F0, F1, F2, m0, m1, m2 = _viscous_at(cn, ct, u0, u1, u2, a * w0, a * w1, a * w2, n0, n1, n2)
    return F0, F1, F2, m0, m1, m2, a


@njit(cache=True, inline="always")
def bridge_law(lpar, lint):
    """The :class:`BridgeLaw` of a wet scene's liquid parameters (wetdem.liquid: ``lpar``, ``lint``)."""
    return BridgeLaw(lint[MODEL], lint[OVERLAP], lint[CONVENTION], lint[SOULIE_EFFECTIVE], lint[RUPTURE], lpar[GAMMA],
                     lpar[THETA], lpar[CAP_RATIO], lpar[CONTACT_COEFF])


@njit(cache=True, inline="always")
def bridge_force(ri, rj, gap, volume, law):
    """Attractive capillary force [N] of a bridge of ``volume`` at surface gap ``gap`` (negative while
    overlapping), with the dialect's radius convention and overlap rule. Inlined: it takes scalars only
    (no reference counts), so the bridge pass, which evaluates it for every stretched bridge, makes no
    call per bridge."""
    r_eff = effective_radius(ri, rj, law.convention)
    r1, r2 = ri, rj
    if law.pair_effective:
        r1, r2 = r_eff, r_eff
    return capillary_force(law.model, law.overlap, gap, volume, r_eff, r1, r2, law.gamma, law.theta)


@njit(cache=True, inline="always")
def touching_bridge_force(ri, rj, gap, volume, law):
    """Force [N] of a bridge between overlapping particles (gap < 0): C R where the overlap rule makes it
    V-independent (``capillary_laws.contact_force_coefficient``, one product), else the law itself."""
    if law.contact > 0.0:
        return law.contact * effective_radius(ri, rj, law.convention)
    return bridge_force(ri, rj, gap, volume, law)


@njit(cache=True, inline="always")
def touching_needs_law(law):
    """Whether a touching bridge's force needs the law itself: a law, an overlap rule that gives a force
    (not ``none``, YADE's: no force while overlapping) and no constant C (see touching_bridge_force)."""
    return law.contact == 0.0 and law.model != MODEL_NONE and law.overlap != OVERLAP_NONE


@njit(cache=True, inline="always")
def rupture_gap(ri, rj, volume, law):
    """Rupture distance s_c(V_b) [m] of the dialect's criterion (with its cap); rj = inf: a wall."""
    r_eff = effective_radius(ri, rj, law.convention)
    return rupture_gap_capped(law.criterion, volume, law.theta, r_eff, ri, rj, law.cap)


@njit(cache=True)
def _formation_forces(P, F, nl, shift, rot, liquid, pairs, n_flagged):
    """The capillary force of every bridge the event pass just formed (a flagged pair that touches and now
    holds liquid), at its gap (< 0: the overlap rule), and with a viscosity its viscous force and torque, added
    to this step's forces of i and of j (turned back for a periodic image) in the buffers of the chunks that
    own them, which the next half kick sums."""
    law = bridge_law(liquid.lpar, liquid.lint)
    viscous = liquid.lpar[VISCOSITY] > 0.0
    vlaw = viscous_law(liquid.lpar, liquid.lint)
    pos, vel, omega, radius, force, torque, bounds = P.pos, P.vel, P.omega, P.radius, F.force, F.torque, F.bounds
    for e in range(n_flagged):
        i, k = pairs[e, 0], pairs[e, 1]
        if nl.touch[k] == 0 or nl.bridge[k] <= 0.0:
            continue
        j = nl.j[k]
        code = nl.image[k]
        xj0, xj1, xj2 = image_position(pos, j, code, shift, rot)
        d0, d1, d2 = pos[i, 0] - xj0, pos[i, 1] - xj1, pos[i, 2] - xj2
        dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        fc = touching_bridge_force(radius[i], radius[j], dist - radius[i] - radius[j], nl.bridge[k], law) / dist
        f0, f1, f2 = -fc * d0, -fc * d1, -fc * d2
        turned = shift is not None and code != NO_IMAGE
        c, s = 1.0, 0.0
        if turned:
            c, s = rot[code, 0], rot[code, 1]
        ci, cj = row_of(bounds, i), row_of(bounds, j)
        if viscous:          # the first touching evaluation's viscous force too (at s_min)
            vj0, vj1, wj0, wj1 = vel[j, 0], vel[j, 1], omega[j, 0], omega[j, 1]
            if turned:
                vj0, vj1 = c * vj0 - s * vj1, s * vj0 + c * vj1
                wj0, wj1 = c * wj0 - s * wj1, s * wj0 + c * wj1
            v0, v1, v2, m0, m1, m2, ai, aj = viscous_force(
                radius[i], radius[j], d0, d1, d2, vel[i, 0] - vj0, vel[i, 1] - vj1, vel[i, 2] - vel[j, 2],
                omega[i, 0], omega[i, 1], omega[i, 2], wj0, wj1, omega[j, 2], vlaw)
            f0 += v0
            f1 += v1
            f2 += v2
            torque[ci, i, 0] -= ai * m0
            torque[ci, i, 1] -= ai * m1
            torque[ci, i, 2] -= ai * m2
            if turned:
                m0, m1 = c * m0 + s * m1, -s * m0 + c * m1
            torque[cj, j, 0] -= aj * m0
            torque[cj, j, 1] -= aj * m1
            torque[cj, j, 2] -= aj * m2
        force[ci, i, 0] += f0
        force[ci, i, 1] += f1
        force[ci, i, 2] += f2
        g0, g1 = f0, f1
        if turned:           # turned back: −Rᵀ F on j
            g0, g1 = c * f0 + s * f1, -s * f0 + c * f1
        force[cj, j, 0] -= g0
        force[cj, j, 1] -= g1
        force[cj, j, 2] -= f2


@njit(cache=True)
def close_events(P, F, nl, periodic, liquid, pairs, n_flagged):
    """After the event pass (``wetdem.liquid.event_pass``, which returns its flagged ``pairs``): the force of
    the bridges it formed where the dialect applies it at the first touching evaluation (LIGGGHTS; the force
    pass found the touch before the bridge existed), then, for cap-share, the shares of the particles that
    lost a bridge follow their liquid (``wetdem.liquid.follow_ruptures``), so that the new bridges pull with
    the volumes of the step's start."""
    if liquid.lint[FORCE_AT_FORMATION]:
        shift, rot = periodic_arrays(periodic)
        _formation_forces(P, F, nl, shift, rot, liquid, pairs, n_flagged)
    follow_ruptures(P.radius, nl, liquid, pairs, n_flagged)
