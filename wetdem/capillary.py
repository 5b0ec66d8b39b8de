"""The public capillary API: vectorised bridge forces, rupture distances and validity warnings, with a
dialect's conventions applied.

:func:`force` and :func:`rupture_distance` take numpy arrays (broadcast against each other) and angles in
degrees; :func:`validity_warnings` says where a bridge leaves its law's range. The laws themselves, their
kernels and their tables are in :mod:`wetdem.capillary_laws`; the dialects
(:mod:`wetdem.dialects`) sit between the two. All forces are the magnitude of the attraction [N].
"""
from __future__ import annotations

import numpy as np
from numba import njit

from . import capillary_laws as laws
from .capillary_laws import (LAWS, MODEL_IDS, RADIUS_HARMONIC, RUPTURE_IDS, capillary_force, effective_radius,
                             lookup, rupture_gap_capped)
from .dialects import Dialect, get_dialect

__all__ = ["force", "rupture_distance", "validity_warnings", "model_id", "rupture_id"]


def model_id(name):
    """Kernel id of a capillary law name (ValueError if unknown)."""
    return lookup(name, MODEL_IDS, "capillary model")


def rupture_id(name):
    """Kernel id of a rupture criterion name (ValueError if unknown)."""
    return lookup(name, RUPTURE_IDS, "rupture criterion")


@njit(cache=True)
def _force_loop(mid, overlap, conv, pair_effective, gap, vol, ra, rb, gam, th, out):
    for i in range(out.size):
        a = ra[i]
        b = rb[i]
        reff = effective_radius(a, b, conv)
        if pair_effective:
            a = reff
            b = reff
        out[i] = capillary_force(mid, overlap, gap[i], vol[i], reff, a, b, gam[i], th[i])


@njit(cache=True)
def _rupture_loop(crit, conv, cap_ratio, vol, th, ra, rb, out):
    for i in range(out.size):
        reff = effective_radius(ra[i], rb[i], conv)
        out[i] = rupture_gap_capped(crit, vol[i], th[i], reff, ra[i], rb[i], cap_ratio)


def _resolve_dialect(dialect):
    return dialect if isinstance(dialect, Dialect) else get_dialect(dialect)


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
    """Attractive capillary bridge force [N].

    Parameters broadcast against each other (numpy rules): ``gap`` surface gap s [m] (< 0:
    overlapping), ``volume`` bridge volume [m^3], ``radius1``, ``radius2`` [m] (``numpy.inf``:
    flat wall), ``surface_tension`` [N/m], ``contact_angle_deg`` [deg]. ``model`` is a name of
    :data:`wetdem.capillary_laws.LAWS`; ``dialect`` a name (or :class:`wetdem.dialects.Dialect`) whose radius
    convention, overlap rule (for gap < 0), contact angle rule and Soulié radius variant are applied.

    Returns a float for all-scalar input, else an array of the broadcast shape. This is the law of
    an existing bridge: whether the bridge exists (first contact, s < s_c) is up to the caller.
    """
    mid = model_id(model)
    d = _resolve_dialect(dialect)
    laws.freeze()
    shape, (g, v, ra, rb, gam, th) = _flat(
        (gap, volume, radius1, radius2, surface_tension, contact_angle_deg))
    th = d.law_contact_angle(np.radians(th))
    out = np.empty(g.size, dtype=np.float64)
    pair_eff = bool(d.soulie_effective_radius and LAWS[model].pair_radii)
    _force_loop(mid, d.overlap_mode_id, d.radius_convention_id, pair_eff, g, v, ra, rb, gam, th,
                out)
    return _result(out, shape)


def rupture_distance(volume, contact_angle_deg, radius1=None, radius2=None, criterion=None,
                     dialect=None):
    """Rupture gap s_c [m] of a bridge.

    ``criterion``: ``"lian"`` (s_c = (1 + theta/2) V^(1/3), the default) or ``"willett-15"``
    (s_c = (1 + theta/2)(V^(1/3) + 0.1 V^(2/3)/R), which needs ``radius1`` and ``radius2``;
    radius2 = numpy.inf for a wall). With ``dialect`` given (name or Dialect), its radius
    convention, its contact angle rule, its rupture cap and, when ``criterion`` is None, its criterion are
    used; without it R is the harmonic R_h (wall: 2 r) and there is no cap. Inputs broadcast; a float is
    returned for all-scalar input.
    """
    if dialect is not None:
        d = _resolve_dialect(dialect)
        conv = d.radius_convention_id
        cap_ratio = d.rupture_cap_ratio or 0.0
        crit_name = d.rupture_criterion if criterion is None else criterion
        law_angle = d.law_contact_angle
    else:
        conv = RADIUS_HARMONIC
        cap_ratio = 0.0
        crit_name = "lian" if criterion is None else criterion
        law_angle = None
    crit = rupture_id(crit_name)
    needs_radii = crit_name == "willett-15" or cap_ratio > 0.0
    if radius1 is None or radius2 is None:
        if needs_radii:
            why = (f"criterion {crit_name!r}" if crit_name == "willett-15"
                   else "the dialect's rupture cap")
            raise ValueError(f"rupture_distance: {why} needs radius1 and radius2 "
                             "(radius2 = numpy.inf for a wall)")
        radius1 = 1.0 if radius1 is None else radius1
        radius2 = 1.0 if radius2 is None else radius2
    shape, (v, th, ra, rb) = _flat((volume, contact_angle_deg, radius1, radius2))
    th = np.radians(th) if law_angle is None else law_angle(np.radians(th))
    out = np.empty(v.size, dtype=np.float64)
    laws.freeze()
    _rupture_loop(crit, conv, float(cap_ratio), v, th, ra, rb, out)
    return _result(out, shape)


def validity_warnings(model, volume, r_eff, contact_angle_deg):
    """Strings describing where (volume, r_eff, theta) leave ``model``'s validity range.

    ``r_eff`` is the radius the model uses for V* = V/R^3 (for soulie: the larger radius R2).
    Array inputs are checked element-wise; one message per violated bound (and the law's own ``checks``).
    Empty list: in range.
    """
    model_id(model)
    law = LAWS[model]
    info = law.validity
    out = []
    v = np.asarray(volume, dtype=np.float64)
    r = np.asarray(r_eff, dtype=np.float64)
    th = np.asarray(contact_angle_deg, dtype=np.float64)
    if model == "none":
        return out
    tag = "" if info.published else " (wetdem threshold)"
    ref = law.reference
    if np.any(v <= 0):
        out.append(f"{model}: bridge volume <= 0 gives no force")
    vstar = np.where(v > 0, v, np.nan) / r ** 3
    vmax = info.max_volume_ratio
    if vmax is not None and np.any(vstar >= vmax):
        out.append(f"{model}: V/R^3 = {np.nanmax(vstar):.3g} outside the range V/R^3 < {vmax:g}"
                   f"{tag} [{ref}]")
    tmax = info.max_contact_angle_deg
    if tmax is not None and np.any(th >= tmax):
        out.append(f"{model}: contact angle {np.max(th):.3g} deg outside the range "
                   f"theta < {tmax:g} deg{tag} [{ref}]")
    if np.any(th >= 90.0):
        out.append(f"{model}: contact angle >= 90 deg: cos(theta) <= 0, the bridge does not "
                   "attract in these laws")
    if law.checks is not None:
        out.extend(law.checks(vstar, th, v, r))
    return out
