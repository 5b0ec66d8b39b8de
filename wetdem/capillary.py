"""Capillary (liquid) bridge force laws and rupture distances.

Two layers:

* **numba kernels** (``@njit(cache=True)``, scalar, no allocation) for the engine's force loop:
  :func:`effective_radius`, :func:`bridge_force`, :func:`capillary_force`, :func:`rupture_gap`,
  :func:`rupture_gap_capped`, and one kernel per force law. They take small integer ids
  (:data:`MODEL_IDS`, :data:`RUPTURE_IDS`, :data:`RADIUS_CONVENTIONS`, :data:`OVERLAP_MODES`)
  and angles in radians.
* **public numpy functions** (the contract of DESIGN section 2.2): :func:`force` and
  :func:`rupture_distance`, vectorised with numpy broadcasting, angles in degrees; plus
  :func:`validity_warnings` and the table :data:`VALIDITY`.

Notation (DESIGN Appendix A): ``s`` full surface gap (> 0 separated, < 0 overlapping), ``V`` bridge
volume, ``gamma`` surface tension, ``theta`` contact angle [rad], ``R`` the model's effective radius
(chosen by the radius convention of the dialect), ``S+ = (s/2) sqrt(R/V)`` (Willett's half-gap
variable), ``V* = V/R^3``. All forces are returned as the magnitude of the attraction [N]
(positive = attractive). SI units everywhere.

References
----------
Willett, Adams, Johnson, Seville, Langmuir 16 (2000) 9396 ·
Lian, Thornton, Adams, J. Colloid Interface Sci. 161 (1993) 138 ·
Herminghaus, Adv. Phys. 54 (2005) 221 ·
Rabinovich, Esayanur, Moudgil, Langmuir 21 (2005) 10992 ·
Lambert, Chau, Delchambre, Régnier, Langmuir 24 (2008) 3157 ·
Weigert & Ripperger, Part. Part. Syst. Charact. 16 (1999) 238 ·
Soulié, Cherblanc, El Youssoufi, Saix, Int. J. Numer. Anal. Meth. Geomech. 30 (2006) 213.
The laws are implemented from these equations (as collected in DESIGN Appendix A), not from the
source code of MercuryDPM, YADE or LIGGGHTS.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "MODEL_IDS", "RUPTURE_IDS", "RADIUS_CONVENTIONS", "OVERLAP_MODES", "VALIDITY",
    "MODEL_NONE", "MODEL_WILLETT_NUMERIC", "MODEL_WILLETT_ANALYTIC", "MODEL_RABINOVICH",
    "MODEL_LAMBERT", "MODEL_WEIGERT", "MODEL_SOULIE",
    "RUPTURE_LIAN", "RUPTURE_WILLETT_15",
    "RADIUS_HARMONIC", "RADIUS_HARMONIC_WALL_R", "RADIUS_GEOMETRIC",
    "OVERLAP_HOLD_LAW", "OVERLAP_CONSTANT", "OVERLAP_NONE",
    "model_id", "rupture_id", "radius_convention_id", "overlap_mode_id",
    "effective_radius", "bridge_force", "capillary_force", "contact_force_coefficient", "rupture_gap",
    "rupture_gap_capped",
    "willett_numeric", "willett_numeric_coefficients", "willett_analytic", "rabinovich", "lambert",
    "weigert", "soulie",
    "force", "rupture_distance", "validity_warnings",
]

# ----------------------------------------------------------------------------------------------
# Registries: names → small integer ids (the ids are what the compiled kernels see)
# ----------------------------------------------------------------------------------------------
MODEL_NONE = 0
MODEL_WILLETT_NUMERIC = 1
MODEL_WILLETT_ANALYTIC = 2
MODEL_RABINOVICH = 3
MODEL_LAMBERT = 4
MODEL_WEIGERT = 5
MODEL_SOULIE = 6

#: capillary force law name → kernel id
MODEL_IDS = {
    "none": MODEL_NONE,
    "willett-numeric": MODEL_WILLETT_NUMERIC,
    "willett-analytic": MODEL_WILLETT_ANALYTIC,
    "rabinovich": MODEL_RABINOVICH,
    "lambert": MODEL_LAMBERT,
    "weigert": MODEL_WEIGERT,
    "soulie": MODEL_SOULIE,
}

RUPTURE_LIAN = 0
RUPTURE_WILLETT_15 = 1

#: rupture criterion name → kernel id
RUPTURE_IDS = {
    "lian": RUPTURE_LIAN,
    "willett-15": RUPTURE_WILLETT_15,
}

RADIUS_HARMONIC = 0
RADIUS_HARMONIC_WALL_R = 1
RADIUS_GEOMETRIC = 2

#: radius convention name → kernel id (see :func:`effective_radius`)
RADIUS_CONVENTIONS = {
    "harmonic": RADIUS_HARMONIC,                 # R_h = 2 r1 r2/(r1+r2); wall → 2 r1 (wetdem, MercuryDPM)
    "harmonic-wall-r": RADIUS_HARMONIC_WALL_R,   # R_h; wall → r1 (YADE)
    "geometric": RADIUS_GEOMETRIC,               # sqrt(r1 r2); wall → r1 (LIGGGHTS easo)
}

OVERLAP_HOLD_LAW = 0
OVERLAP_CONSTANT = 1
OVERLAP_NONE = 2

#: overlap rule name → kernel id (force while the particles overlap, gap < 0)
OVERLAP_MODES = {
    "hold-law": OVERLAP_HOLD_LAW,   # the law's value at s = 0, held constant
    "constant": OVERLAP_CONSTANT,   # 2 pi R gamma cos(theta)
    "none": OVERLAP_NONE,           # no capillary force while overlapping
}


def _lookup(name, table, what):
    """Id of ``name`` in ``table``; ValueError naming the bad value and the valid ones."""
    try:
        return table[name]
    except (KeyError, TypeError):
        valid = ", ".join(repr(k) for k in table)
        raise ValueError(f"unknown {what} {name!r}; valid: {valid}") from None


def model_id(name):
    """Kernel id of a capillary model name (ValueError if unknown)."""
    return _lookup(name, MODEL_IDS, "capillary model")


def rupture_id(name):
    """Kernel id of a rupture criterion name (ValueError if unknown)."""
    return _lookup(name, RUPTURE_IDS, "rupture criterion")


def radius_convention_id(name):
    """Kernel id of a radius convention name (ValueError if unknown)."""
    return _lookup(name, RADIUS_CONVENTIONS, "radius convention")


def overlap_mode_id(name):
    """Kernel id of an overlap rule name (ValueError if unknown)."""
    return _lookup(name, OVERLAP_MODES, "overlap mode")


_TWO_PI = 2.0 * math.pi

# ----------------------------------------------------------------------------------------------
# Radius conventions
# ----------------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def effective_radius(r1, r2, convention_id):
    """Radius that enters the force law for a bridge between radii r1, r2 (r2 = inf: flat wall).

    * ``harmonic`` (0): R = R_h = 2 r1 r2/(r1 + r2); wall → 2 r1 (the r2 → inf limit, Derjaguin's
      sphere–plane equivalent; wetdem and MercuryDPM, Willett 2000 for unequal spheres).
    * ``harmonic-wall-r`` (1): R_h between spheres; wall → r1 (YADE's ViscElCapMat convention).
    * ``geometric`` (2): sqrt(r1 r2); wall → r1 (LIGGGHTS easo/capillary/viscous, Soulié 2006).

    Either radius may be the wall (inf); an unknown convention id returns R_h.
    """
    if math.isinf(r1):
        r1, r2 = r2, r1
    if math.isinf(r2):
        if convention_id == RADIUS_HARMONIC:
            return 2.0 * r1
        return r1
    if convention_id == RADIUS_GEOMETRIC:
        return math.sqrt(r1 * r2)
    return 2.0 * r1 * r2 / (r1 + r2)


# ----------------------------------------------------------------------------------------------
# Force laws (gap >= 0; all return the attractive magnitude in N)
# ----------------------------------------------------------------------------------------------


@njit(cache=True)
def _q(a, b, c, t):
    return a + (b + c * t) * t


@njit(cache=True)
def willett_numeric_coefficients(v_star, theta):
    """Willett et al. 2000, appendix: f1..f4 = sum_k (a_k + b_k theta + c_k theta^2) L^k, L = ln V*.

    theta in radians. Coefficients (a, b, c) for k = 0, 1, 2(, 3) as in DESIGN Appendix A.
    """
    L = math.log(v_star)
    t = theta
    f1 = (_q(-0.44507, 0.050832, -1.1466, t)
          + L * (_q(-0.1119, -0.000411, -0.1490, t)
                 + L * (_q(-0.012101, -0.0036456, -0.01255, t)
                        + L * _q(-0.0005, -0.0003505, -0.00029076, t))))
    f2 = (_q(1.9222, -0.57473, -1.2918, t)
          + L * (_q(-0.0668, -0.1201, -0.22574, t)
                 + L * _q(-0.0013375, -0.0068988, -0.01137, t)))
    f3 = (_q(1.268, -0.01396, -0.23566, t)
          + L * (_q(0.198, 0.092, -0.06418, t)
                 + L * (_q(0.02232, 0.02238, -0.009853, t)
                        + L * _q(0.0008585, 0.001318, -0.00053, t))))
    f4 = (_q(-0.010703, 0.073776, -0.34742, t)
          + L * (_q(0.03345, 0.04543, -0.09056, t)
                 + L * _q(0.0018574, 0.004456, -0.006257, t)))
    return f1, f2, f3, f4


@njit(cache=True)
def willett_numeric(gap, volume, radius, surface_tension, theta):
    """Willett et al. 2000 (Langmuir 16, 9396), appendix, numerical fit to Laplace–Young solutions:

        F = 2 pi R gamma exp(f1 - f2 exp(f3 ln S+ + f4 ln^2 S+)),  S+ = (s/2) sqrt(R/V),

    f_i polynomials in L = ln(V/R^3) and theta (:func:`willett_numeric_coefficients`).
    Valid for V/R^3 < 0.1 and theta < 50 deg. At s = 0 the S+ → 0 limit is used:
    2 pi R gamma exp(f1) when f4 < 0 (the case throughout the valid range).
    """
    f1, f2, f3, f4 = willett_numeric_coefficients(volume / (radius * radius * radius), theta)
    scale = _TWO_PI * radius * surface_tension
    if gap <= 0.0:
        # limit ln S+ → -inf of f3 ln S+ + f4 ln^2 S+
        if f4 < 0.0 or (f4 == 0.0 and f3 > 0.0):
            return scale * math.exp(f1)
        if f4 == 0.0 and f3 == 0.0:
            return scale * math.exp(f1 - f2)
        # inner exponential → +inf (outside the fitted range)
        if f2 > 0.0:
            return 0.0
        if f2 == 0.0:
            return scale * math.exp(f1)
        return math.inf
    ln_s = math.log(0.5 * gap * math.sqrt(radius / volume))
    return scale * math.exp(f1 - f2 * math.exp(f3 * ln_s + f4 * ln_s * ln_s))


@njit(cache=True, inline="always")
def willett_analytic(gap, volume, radius, surface_tension, theta):
    """Willett et al. 2000, eqs. 12–13 (closed form):

        F = 2 pi R gamma cos(theta) / (1 + 2.1 S+ + 10 S+^2),  S+ = (s/2) sqrt(R/V),

    identical to MercuryDPM's 2 pi R gamma cos(theta) / (1 + (1.05 + 2.5 s^) s^) with
    s^ = s sqrt(R/V) (Herminghaus 2005).
    """
    sp = 0.5 * gap * math.sqrt(radius / volume)
    return _TWO_PI * radius * surface_tension * math.cos(theta) / (1.0 + sp * (2.1 + 10.0 * sp))


@njit(cache=True)
def _rabinovich_d_sp(gap, volume, radius):
    # d_sp = (H/2)(-1 + sqrt(1 + 2V/(pi R H^2)))  [Rabinovich 2005 eq. 20], written without the
    # cancellation: with q = 2V/(pi R), d_sp = q / (2 (H + sqrt(H^2 + q))); d_sp(0) = sqrt(q)/2.
    q = 2.0 * volume / (math.pi * radius)
    return q / (2.0 * (gap + math.sqrt(gap * gap + q)))


@njit(cache=True)
def lambert(gap, volume, radius, surface_tension, theta):
    """Lambert et al. 2008 (Langmuir 24, 3157), eq. 65 (= the first term of Rabinovich eq. 19):

        F = 2 pi R gamma cos(theta) / (1 + H/(2 d_sp)),
        d_sp = (H/2)(-1 + sqrt(1 + 2V/(pi R H^2))),  H = s.

    F(0) = 2 pi R gamma cos(theta).
    """
    d = _rabinovich_d_sp(gap, volume, radius)
    return _TWO_PI * radius * surface_tension * math.cos(theta) / (1.0 + gap / (2.0 * d))


@njit(cache=True)
def rabinovich(gap, volume, radius, surface_tension, theta):
    """Rabinovich et al. 2005 (Langmuir 21, 10992), eqs. 19, 20 and A3, H = s:

        d_sp = (H/2)(-1 + sqrt(1 + 2V/(pi R H^2))),
        alpha = sqrt((H/R)(-1 + sqrt(1 + 2V/(pi R H^2)))) = sqrt(2 d_sp/R),
        F = 2 pi R gamma cos(theta) / (1 + H/(2 d_sp)) + 2 pi R gamma sin(alpha) sin(theta + alpha).

    The first term tends to 2 pi R gamma cos(theta) as H → 0. The filling angle does not vanish at
    contact (alpha(0) = (2 V/(pi R^3))^(1/4)), so the full law at H = 0 is
    2 pi R gamma [cos(theta) + sin(alpha0) sin(theta + alpha0)], which approaches
    2 pi R gamma cos(theta) only for V/R^3 → 0.
    """
    d = _rabinovich_d_sp(gap, volume, radius)
    alpha = math.sqrt(2.0 * d / radius)
    scale = _TWO_PI * radius * surface_tension
    return (scale * math.cos(theta) / (1.0 + gap / (2.0 * d))
            + scale * math.sin(alpha) * math.sin(theta + alpha))


@njit(cache=True)
def weigert(gap, volume, radius, surface_tension, theta):
    """Weigert & Ripperger 1999 (Part. Part. Syst. Charact. 16, 238), toroidal approximation, a = s:

        Ca = 1 + 6a/(2R),  Ct = 1 + 1.1 sin(theta),
        beta = asin([V/(0.12 Ca Ct (2R)^3)]^(1/4))            (half filling angle),
        r1 = (2R(1 - cos beta) + a) / (2 cos(beta + theta)),  (meridional radius)
        r2 = R sin(beta) + r1 (sin(beta + theta) - 1),        (neck radius)
        Pk = gamma (1/r1 - 1/r2),
        F = (pi/4)(2R)^2 sin^2(beta) Pk + gamma pi (2R) sin(beta) sin(beta + theta).

    Evaluated through 1/r1 and the identity (sin x - 1)/cos x = -cos x/(1 + sin x), so that
    beta + theta → 90 deg is not a division by zero. The asin argument is clipped at 1
    (bridges with V > 0.12 Ca Ct (2R)^3 are far outside the model's range).
    """
    a = gap
    d = 2.0 * radius
    ca = 1.0 + 6.0 * a / d
    ct = 1.0 + 1.1 * math.sin(theta)
    x = (volume / (0.12 * ca * ct * d * d * d)) ** 0.25
    if x > 1.0:
        x = 1.0
    beta = math.asin(x)
    sb = math.sin(beta)
    bt = beta + theta
    num = d * (1.0 - math.cos(beta)) + a          # = 2 r1 cos(beta + theta)
    inv_r1 = 2.0 * math.cos(bt) / num
    r2 = radius * sb - num * math.cos(bt) / (2.0 * (1.0 + math.sin(bt)))
    pk = surface_tension * (inv_r1 - 1.0 / r2)
    return 0.25 * math.pi * d * d * sb * sb * pk + surface_tension * math.pi * d * sb * math.sin(bt)


@njit(cache=True)
def soulie(gap, volume, r1, r2, surface_tension, theta):
    """Soulié et al. 2006 (Int. J. Numer. Anal. Meth. Geomech. 30, 213), fit for unequal spheres:

        R2 = max(r1, r2),  V* = V/R2^3,
        a = -1.1 V*^(-0.53),
        b = (-0.148 ln V* - 0.96) theta^2 - 0.0082 ln V* + 0.48,
        c = 0.0018 ln V* + 0.078,
        F = pi gamma sqrt(r1 r2) [c + exp(a s/R2 + b)].

    r1, r2 are the radii as passed (YADE's variant passes r1 = r2 = R_h).
    """
    big = r1 if r1 > r2 else r2
    v_star = volume / (big * big * big)
    lv = math.log(v_star)
    a = -1.1 * v_star ** (-0.53)
    b = (-0.148 * lv - 0.96) * theta * theta - 0.0082 * lv + 0.48
    c = 0.0018 * lv + 0.078
    return math.pi * surface_tension * math.sqrt(r1 * r2) * (c + math.exp(a * gap / big + b))


@njit(cache=True, inline="always")
def bridge_force(model_id, gap, volume, r_eff, r1, r2, surface_tension, contact_angle_rad):
    """Attractive bridge force [N] of law ``model_id`` at surface gap ``gap`` >= 0.

    ``r_eff`` is the effective radius of the caller's radius convention (:func:`effective_radius`);
    ``r1``, ``r2`` the raw radii (r2 = inf for a sphere–wall bridge), used only by ``soulie``, which
    falls back to r1 = r2 = r_eff for a wall bridge (the Soulié fit is for two spheres). A negative
    gap is evaluated as s = 0. Volume <= 0, r_eff <= 0 or model ``none`` give 0.
    """
    if model_id == MODEL_NONE or not (volume > 0.0) or not (r_eff > 0.0):
        return 0.0
    s = gap if gap > 0.0 else 0.0
    if model_id == MODEL_WILLETT_ANALYTIC:
        return willett_analytic(s, volume, r_eff, surface_tension, contact_angle_rad)
    if model_id == MODEL_WILLETT_NUMERIC:
        return willett_numeric(s, volume, r_eff, surface_tension, contact_angle_rad)
    if model_id == MODEL_RABINOVICH:
        return rabinovich(s, volume, r_eff, surface_tension, contact_angle_rad)
    if model_id == MODEL_LAMBERT:
        return lambert(s, volume, r_eff, surface_tension, contact_angle_rad)
    if model_id == MODEL_WEIGERT:
        return weigert(s, volume, r_eff, surface_tension, contact_angle_rad)
    if model_id == MODEL_SOULIE:
        if math.isinf(r1) or math.isinf(r2):
            return soulie(s, volume, r_eff, r_eff, surface_tension, contact_angle_rad)
        return soulie(s, volume, r1, r2, surface_tension, contact_angle_rad)
    return 0.0


@njit(cache=True, inline="always")
def capillary_force(model_id, overlap_mode, gap, volume, r_eff, r1, r2, surface_tension,
                    contact_angle_rad):
    """Capillary force [N, attractive] with the overlap rule applied for gap < 0.

    Overlap rules (``overlap_mode``): 0 ``hold-law`` — the law's value at s = 0; 1 ``constant`` —
    2 pi R gamma cos(theta) with R = r_eff (MercuryDPM); 2 ``none`` — 0 while overlapping (YADE).
    For gap >= 0 this is :func:`bridge_force`. Volume <= 0 gives 0.
    """
    if model_id == MODEL_NONE or not (volume > 0.0):
        return 0.0
    if gap < 0.0:
        if overlap_mode == OVERLAP_HOLD_LAW:
            return bridge_force(model_id, 0.0, volume, r_eff, r1, r2, surface_tension,
                                contact_angle_rad)
        if overlap_mode == OVERLAP_CONSTANT:
            return _TWO_PI * r_eff * surface_tension * math.cos(contact_angle_rad)
        return 0.0
    return bridge_force(model_id, gap, volume, r_eff, r1, r2, surface_tension, contact_angle_rad)


def contact_force_coefficient(model_id, overlap_mode, surface_tension, contact_angle_rad):
    """C such that the force of an overlapping pair is C R (R the effective radius) whatever V, or 0 where
    no such constant exists: the ``constant`` rule, 2 pi R gamma cos(theta), and the ``hold-law`` rule for
    the laws whose value at s = 0 is that same 2 pi R gamma cos(theta) (willett-analytic, eq. 12 at S+ = 0;
    lambert, eq. 65 at H = 0). The engine then evaluates a touching bridge as one product."""
    full = _TWO_PI * surface_tension * math.cos(contact_angle_rad)
    if model_id == MODEL_NONE:
        return 0.0
    if overlap_mode == OVERLAP_CONSTANT:
        return full
    if overlap_mode == OVERLAP_HOLD_LAW and model_id in (MODEL_WILLETT_ANALYTIC, MODEL_LAMBERT):
        return full
    return 0.0


# ----------------------------------------------------------------------------------------------
# Rupture distances
# ----------------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def rupture_gap(criterion_id, volume, contact_angle_rad, r_eff):
    """Rupture gap s_c [m] of a bridge of volume V (theta in radians).

    * ``lian`` (0): s_c = (1 + theta/2) V^(1/3)  (Lian, Thornton, Adams 1993).
    * ``willett-15`` (1): s_c = (1 + theta/2)(V^(1/3) + 0.1 V^(2/3)/R)  (Willett et al. 2000, eq. 15,
      R = r_eff).

    Volume <= 0 gives 0.
    """
    if not (volume > 0.0):
        return 0.0
    cube = volume ** (1.0 / 3.0)
    pre = 1.0 + 0.5 * contact_angle_rad
    if criterion_id == RUPTURE_WILLETT_15:
        return pre * (cube + 0.1 * cube * cube / r_eff)
    return pre * cube


@njit(cache=True, inline="always")
def rupture_gap_capped(criterion_id, volume, contact_angle_rad, r_eff, r1, r2, cap_ratio):
    """:func:`rupture_gap`, capped at ``cap_ratio (r1 + r2)`` when cap_ratio > 0.

    The cap reproduces LIGGGHTS' ``maxSeparationDistanceRatio`` cut-off (cap_ratio = ratio - 1,
    0.1 for the recommended 1.1). A wall (inf radius) has no cap.
    """
    sc = rupture_gap(criterion_id, volume, contact_angle_rad, r_eff)
    if cap_ratio > 0.0:
        cap = cap_ratio * (r1 + r2)
        if cap < sc:
            return cap
    return sc


# ----------------------------------------------------------------------------------------------
# Public, numpy-vectorised functions (contract)
# ----------------------------------------------------------------------------------------------


@njit(cache=True)
def _force_loop(mid, overlap, conv, soulie_effective, gap, vol, ra, rb, gam, th, out):
    for i in range(out.size):
        a = ra[i]
        b = rb[i]
        reff = effective_radius(a, b, conv)
        if soulie_effective:
            a = reff
            b = reff
        out[i] = capillary_force(mid, overlap, gap[i], vol[i], reff, a, b, gam[i], th[i])


@njit(cache=True)
def _rupture_loop(crit, conv, cap_ratio, vol, th, ra, rb, out):
    for i in range(out.size):
        reff = effective_radius(ra[i], rb[i], conv)
        out[i] = rupture_gap_capped(crit, vol[i], th[i], reff, ra[i], rb[i], cap_ratio)


def _resolve_dialect(dialect):
    from .dialects import Dialect, get_dialect  # dialects sits above this module
    if isinstance(dialect, Dialect):
        return dialect
    return get_dialect(dialect)


def _flat(arrays):
    shaped = np.broadcast_arrays(*[np.asarray(a, dtype=np.float64) for a in arrays])
    shape = shaped[0].shape
    # C-contiguous, writeable float64 copies: one compiled signature for every input kind (np.require would
    # hand back a size-1 broadcast view uncopied, whose writeable flag numpy deprecates)
    return shape, [np.array(a, np.float64, order="C").ravel() for a in shaped]


def _result(out, shape):
    if shape == ():
        return float(out[0])
    return out.reshape(shape)


def force(model, gap, volume, radius1, radius2, surface_tension, contact_angle_deg,
          dialect="wetdem"):
    """Attractive capillary bridge force [N] (**contract**, DESIGN 2.2).

    Parameters broadcast against each other (numpy rules): ``gap`` surface gap s [m] (< 0:
    overlapping), ``volume`` bridge volume [m^3], ``radius1``, ``radius2`` [m] (``numpy.inf``:
    flat wall), ``surface_tension`` [N/m], ``contact_angle_deg`` [deg]. ``model`` is a name of
    :data:`MODEL_IDS`; ``dialect`` a name (or :class:`wetdem.dialects.Dialect`) whose radius
    convention, overlap rule (for gap < 0) and Soulié radius variant are applied.

    Returns a float for all-scalar input, else an array of the broadcast shape. This is the law of
    an existing bridge: whether the bridge exists (first contact, s < s_c) is up to the caller.
    """
    mid = model_id(model)
    d = _resolve_dialect(dialect)
    shape, (g, v, ra, rb, gam, th) = _flat(
        (gap, volume, radius1, radius2, surface_tension, contact_angle_deg))
    th = np.radians(th)
    out = np.empty(g.size, dtype=np.float64)
    soulie_eff = bool(d.soulie_effective_radius and mid == MODEL_SOULIE)
    _force_loop(mid, d.overlap_mode_id, d.radius_convention_id, soulie_eff, g, v, ra, rb, gam, th,
                out)
    return _result(out, shape)


def rupture_distance(volume, contact_angle_deg, radius1=None, radius2=None, criterion=None,
                     dialect=None):
    """Rupture gap s_c [m] of a bridge (**contract**, DESIGN 2.2).

    ``criterion``: ``"lian"`` (s_c = (1 + theta/2) V^(1/3), the default) or ``"willett-15"``
    (s_c = (1 + theta/2)(V^(1/3) + 0.1 V^(2/3)/R), which needs ``radius1`` and ``radius2``;
    radius2 = numpy.inf for a wall). With ``dialect`` given (name or Dialect), its radius
    convention, its rupture cap and, when ``criterion`` is None, its criterion are used; without
    it R is the harmonic R_h (wall: 2 r) and there is no cap. Inputs broadcast; a float is
    returned for all-scalar input.
    """
    if dialect is not None:
        d = _resolve_dialect(dialect)
        conv = d.radius_convention_id
        cap_ratio = d.rupture_cap_ratio or 0.0
        crit_name = d.rupture_criterion if criterion is None else criterion
    else:
        conv = RADIUS_HARMONIC
        cap_ratio = 0.0
        crit_name = "lian" if criterion is None else criterion
    crit = rupture_id(crit_name)
    needs_radii = crit == RUPTURE_WILLETT_15 or cap_ratio > 0.0
    if radius1 is None or radius2 is None:
        if needs_radii:
            why = (f"criterion {crit_name!r}" if crit == RUPTURE_WILLETT_15
                   else "the dialect's rupture cap")
            raise ValueError(f"rupture_distance: {why} needs radius1 and radius2 "
                             "(radius2 = numpy.inf for a wall)")
        radius1 = 1.0 if radius1 is None else radius1
        radius2 = 1.0 if radius2 is None else radius2
    shape, (v, th, ra, rb) = _flat((volume, contact_angle_deg, radius1, radius2))
    th = np.radians(th)
    out = np.empty(v.size, dtype=np.float64)
    _rupture_loop(crit, conv, float(cap_ratio), v, th, ra, rb, out)
    return _result(out, shape)


# ----------------------------------------------------------------------------------------------
# Validity ranges
# ----------------------------------------------------------------------------------------------

#: Published (or, where the source gives no sharp bound, wetdem's conservative) validity range of
#: each law. ``max_volume_ratio`` bounds V/R^3 with R the model's radius (R2 = max radius for
#: soulie); ``max_contact_angle_deg`` bounds theta; ``published`` says whether the bounds are the
#: paper's own statement (True) or wetdem's warning thresholds for an approximation whose source
#: states only its assumptions (False).
VALIDITY = {
    "none": dict(max_volume_ratio=None, max_contact_angle_deg=None, published=True,
                 reference="-", note="no capillary force"),
    "willett-numeric": dict(
        max_volume_ratio=0.1, max_contact_angle_deg=50.0, published=True,
        reference="Willett et al., Langmuir 16 (2000) 9396, appendix",
        note="fit to Laplace-Young solutions; valid for V/R^3 < 0.1 and theta < 50 deg"),
    "willett-analytic": dict(
        max_volume_ratio=0.1, max_contact_angle_deg=50.0, published=True,
        reference="Willett et al., Langmuir 16 (2000) 9396, eqs. 12-13",
        note="closed form checked against the same Laplace-Young data as the numeric fit "
             "(V/R^3 < 0.1, theta < 50 deg); most accurate for small V and theta"),
    "rabinovich": dict(
        max_volume_ratio=0.1, max_contact_angle_deg=50.0, published=False,
        reference="Rabinovich et al., Langmuir 21 (2005) 10992, eqs. 19, 20, A3",
        note="circle (toroidal) approximation with Derjaguin's approximation: small bridges "
             "(filling angle alpha << 1, V/R^3 << 1); bounds are wetdem's thresholds"),
    "lambert": dict(
        max_volume_ratio=0.1, max_contact_angle_deg=50.0, published=False,
        reference="Lambert et al., Langmuir 24 (2008) 3157, eq. 65",
        note="Derjaguin-type small-bridge approximation (small filling angle); "
             "bounds are wetdem's thresholds"),
    "weigert": dict(
        max_volume_ratio=0.1, max_contact_angle_deg=50.0, published=False,
        reference="Weigert & Ripperger, Part. Part. Syst. Charact. 16 (1999) 238",
        note="toroidal approximation for equal spheres with a fitted volume-filling angle "
             "relation; needs beta + theta < 90 deg; bounds are wetdem's thresholds"),
    "soulie": dict(
        max_volume_ratio=0.1, max_contact_angle_deg=50.0, published=False,
        reference="Soulié et al., Int. J. Numer. Anal. Meth. Geomech. 30 (2006) 213",
        note="regression of Laplace-Young solutions for unequal spheres (V* = V/R2^3, "
             "R2 the larger radius); bounds are wetdem's thresholds"),
}


def validity_warnings(model, volume, r_eff, contact_angle_deg):
    """Strings describing where (volume, r_eff, theta) leave ``model``'s validity range.

    ``r_eff`` is the radius the model uses for V* = V/R^3 (for soulie: the larger radius R2).
    Array inputs are checked element-wise; one message per violated bound. Empty list: in range.
    """
    model_id(model)
    info = VALIDITY[model]
    out = []
    v = np.asarray(volume, dtype=np.float64)
    r = np.asarray(r_eff, dtype=np.float64)
    th = np.asarray(contact_angle_deg, dtype=np.float64)
    if model == "none":
        return out
    tag = "" if info["published"] else " (wetdem threshold)"
    ref = info["reference"]
    if np.any(v <= 0):
        out.append(f"{model}: bridge volume <= 0 gives no force")
    vstar = np.where(v > 0, v, np.nan) / r ** 3
    vmax = info["max_volume_ratio"]
    if vmax is not None and np.any(vstar >= vmax):
        out.append(f"{model}: V/R^3 = {np.nanmax(vstar):.3g} outside the range V/R^3 < {vmax:g}"
                   f"{tag} [{ref}]")
    tmax = info["max_contact_angle_deg"]
    if tmax is not None and np.any(th >= tmax):
        out.append(f"{model}: contact angle {np.max(th):.3g} deg outside the range "
                   f"theta < {tmax:g} deg{tag} [{ref}]")
    if np.any(th >= 90.0):
        out.append(f"{model}: contact angle >= 90 deg: cos(theta) <= 0, the bridge does not "
                   "attract in these laws")
    if model == "willett-numeric":
        vs = vstar[np.isfinite(vstar)]
        ths = np.broadcast_to(np.radians(th), vstar.shape)[np.isfinite(vstar)]
        f4 = np.array([willett_numeric_coefficients(a, b)[3] for a, b in zip(vs.ravel(), ths.ravel())])
        if f4.size and np.any(f4 >= 0.0):
            out.append("willett-numeric: f4 >= 0 (V/R^3 far below the fitted range, about 1e-8 "
                       "and less): the fit no longer tends to 2 pi R gamma exp(f1) at contact")
    if model == "weigert":
        with np.errstate(invalid="ignore"):
            x = (np.where(v > 0, v, np.nan) / (0.12 * (1.0 + 1.1 * np.sin(np.radians(th)))
                                                 * (2.0 * r) ** 3)) ** 0.25
        if np.any(x > 1.0):
            out.append("weigert: V > 0.12 Ct (2R)^3: no filling angle (asin argument > 1, clipped)")
        beta = np.degrees(np.arcsin(np.clip(x, 0.0, 1.0)))
        if np.any(beta + th >= 90.0):
            out.append("weigert: beta + theta >= 90 deg at contact: the meridional radius changes "
                       f"sign (half filling angle beta up to {np.nanmax(beta):.3g} deg)")
    return out
