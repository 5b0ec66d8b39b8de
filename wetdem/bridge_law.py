"""The capillary law of a wet scene as the compiled loops use it: :class:`BridgeLaw`, the scene's switches
and constants as one named value (loop invariants), and the force and rupture gap of one bridge under it.
The engine's pair and wall loops and the guard's bridge potentials share these functions; after the event
pass, :func:`close_events` adds the force of the bridges formed in it where the dialect has them pull at
the first touching evaluation.

    F(s) = capillary_force(law, s, V, R(r_i, r_j))       (wetdem.capillary_laws, with the overlap rule)
    s_c  = rupture_gap(criterion, V, θ, R), capped at cap (r_i + r_j) where the dialect caps it

R is the radius of the dialect's convention; a wall is r_j = inf.
"""
from collections import namedtuple

import math

from numba import njit

from .capillary_laws import MODEL_NONE, OVERLAP_NONE, capillary_force, effective_radius, rupture_gap_capped
from .liquid import (CAP_RATIO, CONTACT_COEFF, CONVENTION, FORCE_AT_FORMATION, GAMMA, MODEL, OVERLAP, RUPTURE,
                     SOULIE_EFFECTIVE, THETA, follow_ruptures, row_of)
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


@njit(cache=True, inline="always")
def bridge_law(lpar, lint):
    """The :class:`BridgeLaw` of a wet scene's liquid parameters (wetdem.liquid: ``lpar``, ``lint``)."""
    return BridgeLaw(lint[MODEL], lint[OVERLAP], lint[CONVENTION], lint[SOULIE_EFFECTIVE], lint[RUPTURE], lpar[GAMMA],
                     lpar[THETA], lpar[CAP_RATIO], lpar[CONTACT_COEFF])


@njit(cache=True)
def bridge_force(ri, rj, gap, volume, law):
    """Attractive capillary force [N] of a bridge of ``volume`` at surface gap ``gap`` (negative while
    overlapping), with the dialect's radius convention and overlap rule. Kept out of line: the pair
    loops call it for stretched bridges and for touching ones without a constant C."""
    r_eff = effective_radius(ri, rj, law.convention)
    r1, r2 = ri, rj
    if law.pair_effective:
        r1, r2 = r_eff, r_eff
    return capillary_force(law.model, law.overlap, gap, volume, r_eff, r1, r2, law.gamma, law.theta)


@njit(cache=True, inline="always")
def touching_bridge_force(ri, rj, gap, volume, law):
    """Force [N] of a bridge between overlapping particles (gap < 0): C R where the overlap rule makes it
    V-independent (``capillary_laws.contact_force_coefficient``, one product), else the law out of line."""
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
    holds liquid), at its gap (< 0: the overlap rule), added to this step's forces of i and of j (turned back
    for a periodic image) in the buffers of the chunks that own them, which the next half kick sums."""
    law = bridge_law(liquid.lpar, liquid.lint)
    pos, radius, force, bounds = P.pos, P.radius, F.force, F.bounds
    for e in range(n_flagged):
        i, k = pairs[e, 0], pairs[e, 1]
        if nl.touch[k] == 0 or nl.bridge[k] <= 0.0:
            continue
        j = nl.j[k]
        xj0, xj1, xj2 = image_position(pos, j, nl.image[k], shift, rot)
        d0, d1, d2 = pos[i, 0] - xj0, pos[i, 1] - xj1, pos[i, 2] - xj2
        dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        fc = touching_bridge_force(radius[i], radius[j], dist - radius[i] - radius[j], nl.bridge[k], law) / dist
        ci, cj = row_of(bounds, i), row_of(bounds, j)
        force[ci, i, 0] -= fc * d0
        force[ci, i, 1] -= fc * d1
        force[ci, i, 2] -= fc * d2
        g0, g1 = fc * d0, fc * d1
        if shift is not None and nl.image[k] != NO_IMAGE:
            c, s = rot[nl.image[k], 0], -rot[nl.image[k], 1]
            g0, g1 = c * g0 - s * g1, s * g0 + c * g1
        force[cj, j, 0] += g0
        force[cj, j, 1] += g1
        force[cj, j, 2] += fc * d2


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
