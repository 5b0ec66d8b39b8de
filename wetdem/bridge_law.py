"""The capillary law of a wet scene as the compiled loops use it: :class:`BridgeLaw`, the scene's switches
and constants as one named value (loop invariants), and the force and rupture gap of one bridge under it.
The engine's pair and wall loops and the guard's bridge potentials share these functions.

    F(s) = capillary_force(law, s, V, R(r_i, r_j))       (wetdem.capillary_laws, with the overlap rule)
    s_c  = rupture_gap(criterion, V, θ, R), capped at cap (r_i + r_j) where the dialect caps it

R is the radius of the dialect's convention; a wall is r_j = inf.
"""
from collections import namedtuple

from numba import njit

from .capillary_laws import MODEL_NONE, OVERLAP_NONE, capillary_force, effective_radius, rupture_gap_capped
from .liquid import CAP_RATIO, CONTACT_COEFF, CONVENTION, GAMMA, MODEL, OVERLAP, RUPTURE, SOULIE_EFFECTIVE, THETA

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


