"""Capillary bridge laws as compiled kernels, and the tables that register them.

One scalar ``@njit`` kernel per force law (gap s >= 0, the attractive magnitude [N]), per rupture
criterion and per radius convention, each registered by one row of its table. Everything else is
derived from the tables: the small integer ids the compiled code sees (:data:`MODEL_IDS`,
:data:`RUPTURE_IDS`, :data:`RADIUS_CONVENTIONS`, :data:`OVERLAP_MODES`), the dispatch
:func:`bridge_force` and :func:`rupture_gap`, the scene's choices for ``liquid.model`` and
``liquid.rupture``, and the validity warnings. The public, vectorised API (``wetdem.capillary.force``,
``rupture_distance``, ``validity_warnings``) sits above this module and above the dialects.

Adding a force law is one kernel and one row (docs/liquid.md, "Adding a capillary law")::

    @njit(cache=True)
    def my_law(gap, volume, radius, surface_tension, theta):
        return 2.0 * math.pi * radius * surface_tension * math.cos(theta) / (1.0 + gap / radius)

    register_law(CapillaryLaw("my-law", my_law, reference="...", validity=Validity(0.1, 50.0, False, "...")))

Register before the first wet simulation of the process: the engine's kernels are compiled with the
laws registered at that moment (and the numba cache of a process is keyed on the laws' sources).

Notation: ``s`` full surface gap (> 0 separated, < 0 overlapping), ``V`` bridge volume, ``gamma``
surface tension, ``theta`` contact angle [rad], ``R`` the law's effective radius (the dialect's radius
convention), ``S+ = (s/2) sqrt(R/V)`` (Willett's half-gap variable), ``V* = V/R^3``. SI units.

References
----------
Willett, Adams, Johnson, Seville, Langmuir 16 (2000) 9396 ·
Lian, Thornton, Adams, J. Colloid Interface Sci. 161 (1993) 138 ·
Herminghaus, Adv. Phys. 54 (2005) 221 ·
Rabinovich, Esayanur, Moudgil, Langmuir 21 (2005) 10992 ·
Lambert, Chau, Delchambre, Régnier, Langmuir 24 (2008) 3157 ·
Weigert & Ripperger, Part. Part. Syst. Charact. 16 (1999) 238 ·
Soulié, Cherblanc, El Youssoufi, Saix, Int. J. Numer. Anal. Meth. Geomech. 30 (2006) 213.
The laws are implemented from these papers' equations, not from the source code of MercuryDPM, YADE
or LIGGGHTS.
"""
from __future__ import annotations

import hashlib
import inspect
import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from . import jitcache

_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class Validity:
    """Where a law holds: V/R^3 below ``max_volume_ratio`` (R the law's radius; None: no bound) and
    theta below ``max_contact_angle_deg`` [deg]; ``published``: the paper's own bounds (True) or wetdem's
    warning thresholds for an approximation whose source states only its assumptions (False)."""

    max_volume_ratio: float | None
    max_contact_angle_deg: float | None
    published: bool
    note: str


@dataclass(frozen=True)
class CapillaryLaw:
    """One row of the force-law table.

    ``kernel``: ``kernel(gap, volume, R, gamma, theta)`` [N], or with ``pair_radii``
    ``kernel(gap, volume, r1, r2, gamma, theta)`` (the raw radii; a wall bridge passes r1 = r2 = R).
    ``full_at_contact``: F(0) = 2 pi R gamma cos(theta) for every V (the engine then evaluates a touching
    bridge as one product). ``checks``: an optional ``checks(v_star, theta_deg, volume, radius)`` giving
    the law's own extra validity messages (arrays, element-wise)."""

    name: str
    kernel: object
    reference: str
    validity: Validity
    pair_radii: bool = False
    full_at_contact: bool = False
    checks: object = field(default=None, compare=False)


@dataclass(frozen=True)
class RuptureCriterion:
    """One row of the rupture table: ``kernel(volume, theta, r_eff)`` gives the rupture gap s_c [m]."""

    name: str
    kernel: object
    reference: str


# ----------------------------------------------------------------------------------------------
# Radius conventions and overlap rules: names → ids (the branches of effective_radius and
# capillary_force)
# ----------------------------------------------------------------------------------------------
RADIUS_HARMONIC, RADIUS_HARMONIC_WALL_R, RADIUS_GEOMETRIC = range(3)

#: radius convention name → kernel id (see :func:`effective_radius`)
RADIUS_CONVENTIONS = {
    "harmonic": RADIUS_HARMONIC,                 # R_h = 2 r1 r2/(r1+r2); wall → 2 r1 (wetdem, MercuryDPM)
    "harmonic-wall-r": RADIUS_HARMONIC_WALL_R,   # R_h; wall → r1 (YADE)
    "geometric": RADIUS_GEOMETRIC,               # sqrt(r1 r2); wall → r1 (LIGGGHTS easo)
}

OVERLAP_HOLD_LAW, OVERLAP_CONSTANT, OVERLAP_NONE = range(3)

#: overlap rule name → kernel id (force while the particles overlap, gap < 0)
OVERLAP_MODES = {
    "hold-law": OVERLAP_HOLD_LAW,   # the law's value at s = 0, held constant
    "constant": OVERLAP_CONSTANT,   # 2 pi R gamma cos(theta)
    "none": OVERLAP_NONE,           # no capillary force while overlapping
}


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
def no_force(gap, volume, radius, surface_tension, theta):
    """The ``none`` law: no capillary force."""
    return 0.0


@njit(cache=True)
def _q(a, b, c, t):
    return a + (b + c * t) * t


@njit(cache=True)
def willett_numeric_coefficients(v_star, theta):
    """Willett et al. 2000, appendix: f1..f4 = sum_k (a_k + b_k theta + c_k theta^2) L^k, L = ln V*.

    theta in radians. Coefficients (a, b, c) for k = 0, 1, 2(, 3) from the paper's appendix table.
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


# ----------------------------------------------------------------------------------------------
# Rupture criteria
# ----------------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def lian_rupture(volume, theta, r_eff):
    """Lian, Thornton, Adams 1993: s_c = (1 + theta/2) V^(1/3)."""
    return (1.0 + 0.5 * theta) * volume ** (1.0 / 3.0)


@njit(cache=True, inline="always")
def willett_rupture(volume, theta, r_eff):
    """Willett et al. 2000, eq. 15: s_c = (1 + theta/2)(V^(1/3) + 0.1 V^(2/3)/R), R = r_eff."""
    cube = volume ** (1.0 / 3.0)
    return (1.0 + 0.5 * theta) * (cube + 0.1 * cube * cube / r_eff)


# ----------------------------------------------------------------------------------------------
# The tables
# ----------------------------------------------------------------------------------------------


def _willett_numeric_checks(v_star, theta_deg, volume, radius):
    finite = np.isfinite(v_star)
    ths = np.broadcast_to(np.radians(theta_deg), v_star.shape)[finite]
    f4 = np.array([willett_numeric_coefficients(a, b)[3] for a, b in zip(v_star[finite].ravel(), ths.ravel())])
    if f4.size and np.any(f4 >= 0.0):
        return ["willett-numeric: f4 >= 0 (V/R^3 far below the fitted range, about 1e-8 and less): the fit "
                "no longer tends to 2 pi R gamma exp(f1) at contact"]
    return []


def _weigert_checks(v_star, theta_deg, volume, radius):
    out = []
    with np.errstate(invalid="ignore"):
        x = (np.where(volume > 0, volume, np.nan) / (0.12 * (1.0 + 1.1 * np.sin(np.radians(theta_deg)))
                                                      * (2.0 * radius) ** 3)) ** 0.25
    if np.any(x > 1.0):
        out.append("weigert: V > 0.12 Ct (2R)^3: no filling angle (asin argument > 1, clipped)")
    beta = np.degrees(np.arcsin(np.clip(x, 0.0, 1.0)))
    if np.any(beta + theta_deg >= 90.0):
        out.append("weigert: beta + theta >= 90 deg at contact: the meridional radius changes sign (half "
                   f"filling angle beta up to {np.nanmax(beta):.3g} deg)")
    return out


#: the force laws, in id order (``none`` is id 0); :func:`register_law` adds a row
LAWS = {}
#: the rupture criteria, in id order
RUPTURES = {}
#: capillary force law name → kernel id (derived from :data:`LAWS`)
MODEL_IDS = {}
#: rupture criterion name → kernel id (derived from :data:`RUPTURES`)
RUPTURE_IDS = {}
_frozen = []
_fingerprint = []            # the cached value of tables_fingerprint(), cleared by each registration


def lookup(name, table, what):
    """Id of ``name`` in ``table`` (one of the dicts above); ValueError naming the bad value and the valid
    ones (``what`` says what was looked up)."""
    try:
        return table[name]
    except (KeyError, TypeError):
        valid = ", ".join(repr(k) for k in table)
        raise ValueError(f"unknown {what} {name!r}; valid: {valid}") from None


def _law_chain(rows, k):
    """The dispatch over the laws ``rows[k:]``: a chain of inlined tests ``model_id == k`` (the same
    code as a written-out if-chain), each calling its row's kernel."""
    if k == len(rows):
        @njit(inline="always")
        def unknown(model_id, gap, volume, r_eff, r1, r2, surface_tension, theta):
            return 0.0
        return unknown
    kernel, rest = rows[k].kernel, _law_chain(rows, k + 1)
    if rows[k].pair_radii:
        @njit(inline="always")
        def pair_law(model_id, gap, volume, r_eff, r1, r2, surface_tension, theta):
            if model_id == k:
                if math.isinf(r1) or math.isinf(r2):
                    return kernel(gap, volume, r_eff, r_eff, surface_tension, theta)
                return kernel(gap, volume, r1, r2, surface_tension, theta)
            return rest(model_id, gap, volume, r_eff, r1, r2, surface_tension, theta)
        return pair_law

    @njit(inline="always")
    def law(model_id, gap, volume, r_eff, r1, r2, surface_tension, theta):
        if model_id == k:
            return kernel(gap, volume, r_eff, surface_tension, theta)
        return rest(model_id, gap, volume, r_eff, r1, r2, surface_tension, theta)
    return law


def _rupture_chain(rows, k):
    """The dispatch over the rupture criteria ``rows[k:]``; an unknown id gives the first row's."""
    if k == len(rows):
        first = rows[0].kernel

        @njit(inline="always")
        def fallback(criterion_id, volume, theta, r_eff):
            return first(volume, theta, r_eff)
        return fallback
    kernel, rest = rows[k].kernel, _rupture_chain(rows, k + 1)

    @njit(inline="always")
    def criterion(criterion_id, volume, theta, r_eff):
        if criterion_id == k:
            return kernel(volume, theta, r_eff)
        return rest(criterion_id, volume, theta, r_eff)
    return criterion


def _check_open(what):
    if _frozen:
        raise RuntimeError(f"register {what} before the first wet simulation or capillary.force call of the "
                           "process: the compiled kernels hold the tables of that moment")


def _add_row(table, ids, row, what, plural):
    """Put ``row`` into ``table`` with the next id in ``ids`` (the caller rebuilds the dispatch over the
    rows it returns). RuntimeError once the tables are compiled, ValueError on a name already taken."""
    _check_open(plural)
    if row.name in table:
        raise ValueError(f"{what} {row.name!r} is already registered")
    table[row.name] = row
    ids[row.name] = len(ids)
    _fingerprint.clear()
    return list(table.values())


def register_law(law):
    """Add a force law (a :class:`CapillaryLaw` row): it gets the next id, becomes a choice of
    ``liquid.model`` and is dispatched by :func:`bridge_force`. ValueError on a name already taken."""
    global _dispatch_law
    _dispatch_law = _law_chain(_add_row(LAWS, MODEL_IDS, law, "capillary law", "capillary laws"), 0)
    return law


def register_rupture(criterion):
    """Add a rupture criterion (a :class:`RuptureCriterion` row), the next id."""
    global _dispatch_rupture
    _dispatch_rupture = _rupture_chain(_add_row(RUPTURES, RUPTURE_IDS, criterion, "rupture criterion",
                                                    "rupture criteria"), 0)
    return criterion


def freeze():
    """Called when the tables are first compiled into kernels (a wet simulation, capillary.force):
    later registrations raise (they would not reach the compiled code)."""
    if not _frozen:
        _frozen.append(True)


def tables_fingerprint():
    """A hash of every row's name and kernel source: part of the numba cache stamp (wetdem.jitcache), so
    that kernels compiled with another set of laws are never loaded from the cache."""
    if _fingerprint:
        return _fingerprint[0]
    h = hashlib.sha256()
    for table in (LAWS, RUPTURES):
        for name, row in table.items():
            h.update(name.encode())
            try:
                h.update(inspect.getsource(row.kernel.py_func).encode())
            except (OSError, TypeError, AttributeError):
                h.update(repr(row.kernel).encode())
    _fingerprint.append(h.hexdigest())
    return _fingerprint[0]


_THRESHOLD = "bounds are wetdem's thresholds"
register_law(CapillaryLaw("none", no_force, "-", Validity(None, None, True, "no capillary force")))
register_law(CapillaryLaw(
    "willett-numeric", willett_numeric, "Willett et al., Langmuir 16 (2000) 9396, appendix",
    Validity(0.1, 50.0, True, "fit to Laplace-Young solutions; valid for V/R^3 < 0.1 and theta < 50 deg"),
    checks=_willett_numeric_checks))
register_law(CapillaryLaw(
    "willett-analytic", willett_analytic, "Willett et al., Langmuir 16 (2000) 9396, eqs. 12-13",
    Validity(0.1, 50.0, True, "closed form checked against the same Laplace-Young data as the numeric fit "
             "(V/R^3 < 0.1, theta < 50 deg); most accurate for small V and theta"),
    full_at_contact=True))
register_law(CapillaryLaw(
    "rabinovich", rabinovich, "Rabinovich et al., Langmuir 21 (2005) 10992, eqs. 19, 20, A3",
    Validity(0.1, 50.0, False, "circle (toroidal) approximation with Derjaguin's approximation: small bridges "
             f"(filling angle alpha << 1, V/R^3 << 1); {_THRESHOLD}")))
register_law(CapillaryLaw(
    "lambert", lambert, "Lambert et al., Langmuir 24 (2008) 3157, eq. 65",
    Validity(0.1, 50.0, False, f"Derjaguin-type small-bridge approximation (small filling angle); {_THRESHOLD}"),
    full_at_contact=True))
register_law(CapillaryLaw(
    "weigert", weigert, "Weigert & Ripperger, Part. Part. Syst. Charact. 16 (1999) 238",
    Validity(0.1, 50.0, False, "toroidal approximation for equal spheres with a fitted volume-filling angle "
             f"relation; needs beta + theta < 90 deg; {_THRESHOLD}"),
    checks=_weigert_checks))
register_law(CapillaryLaw(
    "soulie", soulie, "Soulié et al., Int. J. Numer. Anal. Meth. Geomech. 30 (2006) 213",
    Validity(0.1, 50.0, False, "regression of Laplace-Young solutions for unequal spheres (V* = V/R2^3, R2 the "
             f"larger radius); {_THRESHOLD}"),
    pair_radii=True))
register_rupture(RuptureCriterion("lian", lian_rupture, "Lian, Thornton, Adams, J. Colloid Interface Sci. 161 "
                                  "(1993) 138"))
register_rupture(RuptureCriterion("willett-15", willett_rupture, "Willett et al., Langmuir 16 (2000) 9396, "
                                  "eq. 15"))
MODEL_NONE = MODEL_IDS["none"]
jitcache.add_stamp(tables_fingerprint)


# ----------------------------------------------------------------------------------------------
# Dispatch
# ----------------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def bridge_force(model_id, gap, volume, r_eff, r1, r2, surface_tension, contact_angle_rad):
    """Attractive bridge force [N] of law ``model_id`` at surface gap ``gap`` >= 0.

    ``r_eff`` is the effective radius of the caller's radius convention (:func:`effective_radius`);
    ``r1``, ``r2`` the raw radii (r2 = inf for a sphere–wall bridge), used only by the laws with
    ``pair_radii`` (soulie), which fall back to r1 = r2 = r_eff for a wall bridge. A negative gap is
    evaluated as s = 0. Volume <= 0, r_eff <= 0, model ``none`` or an unknown id give 0.
    """
    if model_id == MODEL_NONE or not (volume > 0.0) or not (r_eff > 0.0):
        return 0.0
    s = gap if gap > 0.0 else 0.0
    return _dispatch_law(model_id, s, volume, r_eff, r1, r2, surface_tension, contact_angle_rad)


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
    the laws whose value at s = 0 is that same 2 pi R gamma cos(theta) (``full_at_contact``:
    willett-analytic, eq. 12 at S+ = 0; lambert, eq. 65 at H = 0). The engine then evaluates a touching
    bridge as one product."""
    full = _TWO_PI * surface_tension * math.cos(contact_angle_rad)
    if model_id == MODEL_NONE:
        return 0.0
    if overlap_mode == OVERLAP_CONSTANT:
        return full
    if overlap_mode == OVERLAP_HOLD_LAW and list(LAWS.values())[model_id].full_at_contact:
        return full
    return 0.0


@njit(cache=True, inline="always")
def rupture_gap(criterion_id, volume, contact_angle_rad, r_eff):
    """Rupture gap s_c [m] of a bridge of volume V (theta in radians) by criterion ``criterion_id``
    (:data:`RUPTURE_IDS`: ``lian``, ``willett-15``). Volume <= 0 gives 0."""
    if not (volume > 0.0):
        return 0.0
    return _dispatch_rupture(criterion_id, volume, contact_angle_rad, r_eff)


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
