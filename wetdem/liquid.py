"""Liquid: films on the particles, bridges on the contacts, and the serial event pass that moves liquid
between them when bridges form and rupture (docs/liquid.md).

The force pass only *finds* events: a pair that starts touching without a bridge is flagged for
formation, a bridge whose gap reaches its rupture distance s_c(V_b) for rupture. The event pass then
applies them serially in sorted pair order (the order of the half list), so a run is deterministic
for a given thread count: the formations, then the ruptures (event order ``rupture-first``, YADE's
LiqControl: the other way round), then fill-deficits' push, then the particle-wall events.
Batched rules compute every particle's offer from the films as they are when the formations begin
(order-independent within a step); every operation moves volume from one array to another,
so Σ films + Σ bridges (+ wall bridges) is conserved to round-off.

Formation rules
- ``equal-split``: particle p offers (V_f,p − V_min) split equally over the n_p bridges it forms in this
  step; if the two offers exceed V_max both are scaled down proportionally.
- ``whole-film``: the same with V_min = 0 (the whole film is shared out; MercuryDPM, with
  ``formation_order = "sequential"``: each formation in pair order takes the whole current films).
- ``film-fraction``: the bridge takes the fraction φ of each film (LIGGGHTS' documentation: φ = 0.05),
  capped.
- ``cap-share``: p's share of each of its bridges is c_pq L_p (:func:`cap_fraction`), L_p = film + shares
  its whole liquid, and follows L_p when a rupture changes it (LIGGGHTS 3.8: the bridge does not draw
  the film down and is recomputed from it).
Rupture rules (each particle's part of V_b is half of it, with ``own-share`` or particle_conserve its own
share, with ``proportional-exchange`` its r³ part)
- ``to-films``, ``own-share``, ``proportional-exchange``: the part goes to the particle's film.
- ``to-bridges``: the fraction χ of the part is spread equally over that particle's other bridges
  (each up to V_max); the rest and any excess go to its film (MercuryDPM with χ = 1).
- ``fill-deficits``: the part goes to the film; after all events of the step, the film above V_min of each
  particle that lost a bridge is pushed into its bridges in proportion to their room up to V_max (YADE).
In fixed-volume mode every first contact gets a bridge of V_b and no film is tracked: a rupture
removes the bridge's liquid (the balance counts bridge liquid only).
"""
from collections import namedtuple

import math
import os

import numpy as np
from numba import njit, types
from numba.extending import overload

from . import capillary_laws
from .dialects import VISCOUS_GAP_RULES, VISCOUS_LEVERS, resolved_switches
from .errors import SceneError
from .liquid_rules import EVENT_ORDERS, FORMATION_ORDERS, FORMATION_RULES, RUPTURE_RULES, WALL_LIQUIDS

Liquid = namedtuple("Liquid", [
    "film",          # (N,) m^3, film volume on each particle (stored order)
    "lpar",          # float64 parameters, indices below
    "lint",          # int64 switches, indices below
    "counts",        # (C, 2) int64, events found by each force chunk in this step: pairs, walls
    "found",         # (C, L, 2) int64, (i, k) of the first L pairs each force chunk flagged, in pair order
    "pending",       # (cap, 2) uint32 scratch of the force pass: (k, i) of the pairs with bridge work left
                     #   after the pair loop (stretched bridges, formations, the law at contact), chunk c's
                     #   from its first pair start[bounds[c]]; cap: the pair arrays' capacity
    "n_form",        # (N,) int64 scratch: formations of each particle in this pass
    "film_start",    # (N,) m^3 scratch: films at the start of the pass
    "wall_bridge",   # (N, W) m^3, particle-wall bridges (W = 0 when every wall's liquid.walls is "none")
    "wall_liquid",   # (W,) int64, each wall's liquid (liquid_rules.WALL_LIQUIDS: none, dry, film, reservoir)
    "wall_offer",    # (W,) m^3, what a film or reservoir wall puts into each new bridge
    "dry",           # (N,) int32, 1: the particle holds no liquid (liquid.rough_walls = "dry": the rough-wall
                     #   particles), its part of a ruptured bridge goes to the other particle
    "wall_store",    # (W,) m^3, the liquid each wall holds (film walls; reservoir walls: the net liquid taken)
    "wall_event",    # (N, W) uint8
    "slots_k",       # (64,) int64 scratch: the bridges of one particle
    "slots_room",    # (64,) m^3 scratch: their room to V_max
    "tally",         # (2,) int64: bridges formed, bridges ruptured since the start
    "evaporated",    # (1,) m^3, the liquid evaporated since the start (liquid.evaporation_rate > 0)
])


def liquid_arrays(NL, liquid):
    """The force pass's liquid arrays (bridge, event, found, pending, lpar, lint, counts, wall_bridge,
    wall_event, wall_liquid), or ten None in a dry scene: for compiled code, where the choice is made at
    compile time (the loops get plain arrays or None, never the tuple)."""
    if liquid is None:
        return (None,) * 10
    return (NL.bridge, NL.event, liquid.found, liquid.pending, liquid.lpar, liquid.lint, liquid.counts,
            liquid.wall_bridge, liquid.wall_event, liquid.wall_liquid)


@overload(liquid_arrays, jit_options={"cache": True})
def _liquid_arrays(NL, liquid):
    if isinstance(liquid, types.NoneType):
        return lambda NL, liquid: (None, None, None, None, None, None, None, None, None, None)
    return lambda NL, liquid: (NL.bridge, NL.event, liquid.found, liquid.pending, liquid.lpar, liquid.lint,
                               liquid.counts, liquid.wall_bridge, liquid.wall_event, liquid.wall_liquid)

# lpar (VISCOSITY [Pa s], 0: no viscous force; VISCOUS_MIN_GAP [m] and VISCOUS_MIN_GAP_RATIO [1]: the smallest
# gap of the viscous force, s_min = max(VISCOUS_MIN_GAP, VISCOUS_MIN_GAP_RATIO R_eff), wetdem.bridge_law)
# EVAPORATION [1/s]: the evaporation rate k (0: none)
(GAMMA, THETA, FIXED_VOLUME, V_MAX, V_MIN, CHI, CAP_RATIO, FILM_FRACTION, V_MAX_FACTOR, CONTACT_COEFF, VISCOSITY,
 VISCOUS_MIN_GAP, VISCOUS_MIN_GAP_RATIO, EVAPORATION) = range(14)
N_LPAR = 14
# lint (VISCOUS_GAP_RULE: dialects.VISCOUS_GAP_RULES; VISCOUS_LEVER: dialects.VISCOUS_LEVERS)
(MODE, MODEL, OVERLAP, CONVENTION, RUPTURE, FORMATION, ORDER, RUPTURE_RULE, SOULIE_EFFECTIVE, EVENT_ORDER,
 FORCE_AT_FORMATION, PARTICLE_CONSERVE, VISCOUS_GAP_RULE, VISCOUS_LEVER) = range(14)
N_LINT = 14

FIXED, MIGRATION = 1, 2
FORM, BREAK = 1, 2
# per-chunk event list length: one pair in EVENT_LIST_FRACTION particles per step (at least EVENT_LIST_MIN);
# a step that flags more is handled by a scan of the whole list
EVENT_LIST_FRACTION, EVENT_LIST_MIN = 8, 64


def make_liquid(scene, radii, carrier, n_chunks, walls):
    """Liquid arrays for a wet scene (films from film_volume, water_content, film_volumes or film_file, in the
    user's particle order as ``radii`` and ``carrier``, the wall that carries each particle or -1), or None
    when dry. ``walls``: each analytic wall's liquid name, film at start and offer (wetdem.scene.wall_liquids).
    ``pending`` is sized with the pair lists (``Simulation.pair_lists``).
    With liquid.rough_walls = "dry" the rough-wall particles (carrier >= 0) hold no film."""
    table = scene["liquid"]
    if table["mode"] == "none":
        return None
    sw, dialect = resolved_switches(table)
    capillary_laws.freeze()      # the kernels compiled from here on hold the law tables as they are now
    lpar = np.zeros(N_LPAR)
    lint = np.zeros(N_LINT, np.int64)
    lpar[GAMMA] = table["surface_tension"]
    lpar[THETA] = dialect.law_contact_angle(math.radians(table["contact_angle_deg"]))
    lpar[FIXED_VOLUME] = table["bridge_volume"] or 0.0
    lpar[V_MAX] = table["max_bridge_volume"] or 0.0
    lpar[V_MIN] = table["min_film_volume"]
    lpar[CHI] = sw["bridge_fraction"]
    lpar[CAP_RATIO] = dialect.rupture_cap_ratio or 0.0
    lpar[FILM_FRACTION] = dialect.bridge_volume_fraction or 0.0
    lpar[V_MAX_FACTOR] = dialect.max_bridge_volume_factor or 0.0
    lint[MODE] = FIXED if table["mode"] == "fixed" else MIGRATION
    lint[MODEL] = capillary_laws.MODEL_IDS[table["model"]]
    lint[OVERLAP] = dialect.overlap_mode_id
    lint[CONVENTION] = dialect.radius_convention_id
    lint[RUPTURE] = capillary_laws.RUPTURE_IDS[sw["rupture"]]
    lint[FORMATION] = FORMATION_RULES[sw["formation"]]
    lint[ORDER] = FORMATION_ORDERS[sw["formation_order"]]
    lint[RUPTURE_RULE] = RUPTURE_RULES[sw["rupture_rule"]]
    lint[SOULIE_EFFECTIVE] = int(dialect.soulie_effective_radius)
    lint[EVENT_ORDER] = EVENT_ORDERS[dialect.event_order]
    lint[FORCE_AT_FORMATION] = int(dialect.force_at_formation)
    lint[PARTICLE_CONSERVE] = int(table["particle_conserve"])
    # force per effective radius of a touching bridge where it depends on R alone [N/m] (0: evaluate the law)
    lpar[CONTACT_COEFF] = capillary_laws.contact_force_coefficient(lint[MODEL], lint[OVERLAP], lpar[GAMMA], lpar[THETA])
    # viscous (lubrication) force of the bridges (wetdem.bridge_law.viscous_force; off at viscosity 0)
    lpar[VISCOSITY] = table["viscosity"]
    if table["viscous_min_gap"] == "auto":
        lpar[VISCOUS_MIN_GAP_RATIO] = dialect.viscous_min_gap_ratio
    else:
        lpar[VISCOUS_MIN_GAP] = table["viscous_min_gap"]
    lint[VISCOUS_GAP_RULE] = VISCOUS_GAP_RULES[dialect.viscous_gap_rule]
    lint[VISCOUS_LEVER] = VISCOUS_LEVERS[dialect.viscous_lever]
    lpar[EVAPORATION] = table["evaporation_rate"]
    n = len(radii)
    film = np.zeros(n)
    dry = np.zeros(n, np.int32)
    if lint[MODE] == MIGRATION:
        film = initial_films(scene, radii)
        if table["rough_walls"] == "dry":
            dry[:] = carrier >= 0
            film[dry == 1] = 0.0
    _, kinds, films, offers = walls
    walls = len(kinds) if any(kind != "none" for kind in kinds) else 0
    kinds, films, offers = kinds[:walls], films[:walls], offers[:walls]
    listed = max(EVENT_LIST_MIN, n // (EVENT_LIST_FRACTION * n_chunks))
    return Liquid(film=film, lpar=lpar, lint=lint, counts=np.zeros((n_chunks, 2), np.int64),
                  found=np.zeros((n_chunks, listed, 2), np.int64), pending=pending_pairs(0),
                  n_form=np.zeros(n, np.int64), film_start=np.zeros(n),
                  dry=dry, wall_bridge=np.zeros((n, walls)),
                  wall_liquid=np.array([WALL_LIQUIDS[kind] for kind in kinds], np.int64),
                  wall_offer=np.array(offers, float),
                  wall_store=np.array(films, float),
                  wall_event=np.zeros((n, walls), np.uint8),
                  slots_k=np.zeros(64, np.int64), slots_room=np.zeros(64), tally=np.zeros(2, np.int64),
                  evaporated=np.zeros(1))


def pending_pairs(pair_capacity):
    """``Liquid.pending`` for pair arrays of length ``pair_capacity``: every pair of a chunk may be listed."""
    return np.zeros((pair_capacity, 2), np.uint32)


def read_film_file(path, key="liquid.film_file"):
    """The film volumes [m^3] of a film file (.npy: a 1-D array; else text, one number per line) as a 1-D float
    array; SceneError naming ``key`` and the path when it cannot be read, is not 1-D, or holds a value that is
    not finite or is negative."""
    try:
        films = np.load(path, allow_pickle=False) if path.endswith(".npy") else np.loadtxt(path, ndmin=1)
    except Exception as exc:      # unreadable, not a .npy, text that is not numbers ...
        raise SceneError(key, f"cannot be read as film volumes: {type(exc).__name__}: {exc}", path) from None
    films = np.asarray(films)
    if films.ndim != 1 or films.dtype.kind not in "fiu":
        raise SceneError(key, f"must hold one number per particle (a 1-D array); found shape {films.shape}, dtype "
                         f"{films.dtype}", path)
    films = films.astype(float)
    bad = np.flatnonzero(~np.isfinite(films) | (films < 0))
    if len(bad):
        raise SceneError(key, f"entry {bad[0]} is {float(films[bad[0]])!r}: every film volume must be finite and "
                         ">= 0 [m^3]", path)
    return films


def initial_films(scene, radii):
    """The initial film volume of each particle [m^3] (user order, as ``radii``) from the scene's one film key:
    film_volume (the same for all), water_content w (w 4/3 π r³), film_volumes or film_file (one each; a
    SceneError naming the key when the count is not one per particle)."""
    table = scene["liquid"]
    n = len(radii)
    if table["water_content"] is not None:
        return table["water_content"] * 4.0 / 3.0 * math.pi * radii ** 3
    if table["film_volumes"] is not None:
        key, films = "liquid.film_volumes", np.array(table["film_volumes"], float)
    elif table["film_file"] is not None:
        key = "liquid.film_file"
        films = read_film_file(os.path.join(scene.base_dir, table["film_file"]), key)
    else:
        return np.full(n, table["film_volume"] or 0.0)
    if len(films) != n:
        raise SceneError(key, f"must hold one film volume per particle ({n})", f"{len(films)} values")
    return films


def largest_rupture_distance(scene, radii, wall_kinds):
    """The largest s_c any bridge of the scene can reach [m] (its volume is at most V_max, or V_b in
    fixed mode): the neighbour reach must cover it so that no stretched bridge leaves the list.
    ``wall_kinds``: each analytic wall's liquid (wetdem.scene.wall_liquids). A dialect's rupture cap
    s_c <= c (r_i + r_j) bounds the pairs' s_c by 2 c r_largest; wall bridges have no cap, so it bounds
    the reach only when no wall forms bridges."""
    table = scene["liquid"]
    if table["mode"] == "none":
        return 0.0
    sw, dialect = resolved_switches(table)
    r_small, r_big = float(np.min(radii)), float(np.max(radii))
    if table["mode"] == "fixed":
        volume = table["bridge_volume"]
    elif dialect.max_bridge_volume_factor:
        volume = dialect.max_bridge_volume_factor * r_big ** 3
    else:
        volume = table["max_bridge_volume"]
    theta = dialect.law_contact_angle(math.radians(table["contact_angle_deg"]))
    # the smallest effective radius gives the largest willett-15 distance (wall with R = r included)
    gap = float(capillary_laws.rupture_gap(capillary_laws.RUPTURE_IDS[sw["rupture"]], volume, theta, r_small))
    if dialect.rupture_cap_ratio and all(kind == "none" for kind in wall_kinds):
        return min(gap, dialect.rupture_cap_ratio * 2.0 * r_big)
    return gap


@njit(cache=True)
def _bridge_cap(lpar, ri, rj):
    factor = lpar[V_MAX_FACTOR]
    if factor > 0.0:
        r = min(ri, rj)
        return factor * r * r * r
    return lpar[V_MAX]


@njit(cache=True, inline="always")
def cap_fraction(ri, rj):
    """The part of particle i's liquid that a cap-share bridge with j holds (LIGGGHTS 3.8):
    c_ij = ½ (1 − sqrt(1 − r_j²/(r_i + r_j)²)), the area fraction of i's surface in the cap of half-angle
    asin(r_j/(r_i + r_j)); 2 − sqrt(3) over 4 = 0.0670 for equal spheres."""
    q = rj / (ri + rj)
    return 0.5 * (1.0 - math.sqrt(1.0 - q * q))


@njit(cache=True)
def row_of(offsets, k):
    """The row r with offsets[r] <= k < offsets[r + 1] of ascending CSR-style offsets (binary search): the i
    of pair k in a pair list's start, the chunk of particle k in the force chunks' bounds."""
    lo = 0
    hi = offsets.shape[0] - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if offsets[mid] <= k:
            lo = mid
        else:
            hi = mid
    return lo


@njit(cache=True)
def _collect_bridges(p, skip, nl, radius, lpar, slots_k, slots_room, forming):
    """p's bridges other than ``skip`` that are not rupturing in this pass (with ``forming``: and the pairs
    still flagged for formation), as 2 k + side (side 0: p is the pair's i, 1: its j) in slots_k, with their
    room to V_max in slots_room. Returns how many were collected (at most len(slots_k); further ones are
    left alone)."""
    start, partner, bridge, event = nl.start, nl.j, nl.bridge, nl.event
    count = 0
    for side in range(2):
        lo = start[p] if side == 0 else nl.rev_start[p]
        hi = start[p + 1] if side == 0 else nl.rev_start[p + 1]
        for m in range(lo, hi):
            k = m if side == 0 else nl.rev_k[m]
            live = bridge[k] > 0.0 or (forming and event[k] == FORM)
            if k == skip or not live or event[k] == BREAK or count == slots_k.shape[0]:
                continue
            other = partner[k] if side == 0 else row_of(start, k)
            slots_k[count] = 2 * k + side
            slots_room[count] = max(_bridge_cap(lpar, radius[p], radius[other]) - bridge[k], 0.0)
            count += 1
    return count


@njit(cache=True)
def _spread(amount, count, slots_k, slots_room, bridge, share, by_room):
    """Give ``amount`` to the collected bridges (and to the giver's share of each), each at most its room: in
    equal parts, or in proportion to the rooms (``by_room``). Returns what did not fit."""
    if count == 0 or amount <= 0.0:
        return amount
    total_room = 0.0
    for m in range(count):
        total_room += slots_room[m]
    given = 0.0
    for m in range(count):
        if by_room:
            g = slots_room[m] if amount >= total_room else amount * slots_room[m] / total_room
        else:
            g = min(amount / count, slots_room[m])
        k, side = slots_k[m] // 2, slots_k[m] % 2
        bridge[k] += g
        share[k, side] += g
        given += g
    return amount - given


@njit(cache=True)
def _follow_liquid(p, nl, film, radius, lpar, slots_k, slots_room):
    """cap-share: p's share of each of its bridges becomes c_pq L_p (:func:`cap_fraction`), L_p its whole
    liquid (film + shares), so the shares follow L_p and the film holds the rest. Where Σ c_pq > 1 (more than
    14 bridges on equal spheres; LIGGGHTS then counts more liquid in the bridges than the particle holds) the
    shares are scaled to sum to L_p; each share is at most its geometric part c_pq/(c_pq + c_qp) of V_max.
    Bridges flagged for rupture in this pass count in L_p but keep their shares; pairs still flagged for
    formation are included."""
    count = _collect_bridges(p, -1, nl, radius, lpar, slots_k, slots_room, True)
    start, partner, bridge, share, event = nl.start, nl.j, nl.bridge, nl.share, nl.event
    total = film[p]
    claimed = 0.0
    for side in range(2):        # the bridges about to rupture still hold their shares
        lo = start[p] if side == 0 else nl.rev_start[p]
        hi = start[p + 1] if side == 0 else nl.rev_start[p + 1]
        for m in range(lo, hi):
            k = m if side == 0 else nl.rev_k[m]
            if event[k] == BREAK:
                total += share[k, side]
                other = partner[k] if side == 0 else row_of(start, k)
                claimed += cap_fraction(radius[p], radius[other])
    for m in range(count):
        k, side = slots_k[m] // 2, slots_k[m] % 2
        other = partner[k] if side == 0 else row_of(start, k)
        slots_room[m] = cap_fraction(radius[p], radius[other])
        total += share[k, side]
        claimed += slots_room[m]
    scale = 1.0 / claimed if claimed > 1.0 else 1.0
    for m in range(count):
        k, side = slots_k[m] // 2, slots_k[m] % 2
        other = partner[k] if side == 0 else row_of(start, k)
        c = slots_room[m]
        limit = _bridge_cap(lpar, radius[p], radius[other]) * c / (c + cap_fraction(radius[other], radius[p]))
        new = min(c * scale * total, limit)
        change = new - share[k, side]
        share[k, side] = new
        bridge[k] += change
        film[p] -= change
    if film[p] < 0.0:            # round-off of shares scaled to sum to L_p (a few ulp of it)
        film[p] = 0.0


@njit(cache=True)
def _return_liquid(p, part, k, nl, film, radius, lpar, rule, slots_k, slots_room):
    """Particle p's part ``part`` of ruptured bridge k goes back by the rupture ``rule``: to-bridges spreads
    the fraction χ of it over p's other bridges, every other rule gives it to the film (fill-deficits pushes
    the film on afterwards, :func:`_fill_deficits`)."""
    if rule == RUPTURE_RULE_IDS_TO_BRIDGES:
        chi = lpar[CHI]
        count = _collect_bridges(p, k, nl, radius, lpar, slots_k, slots_room, False)
        left = _spread(chi * part, count, slots_k, slots_room, nl.bridge, nl.share, False)
        film[p] += left + (1.0 - chi) * part
    else:
        film[p] += part


@njit(cache=True)
def _fill_deficits(p, nl, film, radius, lpar, slots_k, slots_room):
    """fill-deficits: p's film above V_min goes into its bridges in proportion to their room up to V_max
    (YADE's LiqControl::updateLiquid)."""
    spare = film[p] - lpar[V_MIN]
    if spare > 0.0:
        count = _collect_bridges(p, -1, nl, radius, lpar, slots_k, slots_room, False)
        left = _spread(spare, count, slots_k, slots_room, nl.bridge, nl.share, True)
        film[p] -= spare - left


RUPTURE_RULE_IDS_TO_BRIDGES = RUPTURE_RULES["to-bridges"]
RUPTURE_RULE_IDS_FILL_DEFICITS = RUPTURE_RULES["fill-deficits"]
RULE_OWN_SHARE = RUPTURE_RULES["own-share"]
RULE_PROPORTIONAL = RUPTURE_RULES["proportional-exchange"]
FORM_EQUAL, FORM_WHOLE, FORM_FRACTION, FORM_CAP_SHARE = (FORMATION_RULES[name] for name in (
    "equal-split", "whole-film", "film-fraction", "cap-share"))
RUPTURE_FIRST = EVENT_ORDERS["rupture-first"]


@njit(cache=True)
def _offer(film_now, film0, n_new, rule, sequential, lpar):
    """What a particle gives to one new bridge (before the V_max cap)."""
    base = film_now if sequential else film0
    if rule == FORM_EQUAL:
        avail = max(base - lpar[V_MIN], 0.0)
    elif rule == FORM_WHOLE:
        avail = max(base, 0.0)
    else:
        avail = lpar[FILM_FRACTION] * max(base, 0.0)
    if sequential:
        return min(avail, max(film_now, 0.0))
    return avail / n_new


@njit(cache=True)
def flag_event(found, chunk, m, i, k):
    """Record the m-th flagged pair (i, k) of force chunk ``chunk`` in its event list (if it has room)."""
    if m < found.shape[1]:
        found[chunk, m, 0] = i
        found[chunk, m, 1] = k


@njit(cache=True)
def _flagged_pairs(nl, liquid, scan):
    """(i, k) of every pair with an event, in pair order, and their number: the force chunks' lists
    joined in place (chunk c covers a range of i after chunk c − 1's), or, with ``scan`` or when a
    list overflowed, a scan of the whole neighbour list (allocates; rare)."""
    found, counts = liquid.found, liquid.counts
    n_chunks, listed = found.shape[0], found.shape[1]
    flat = found.reshape(n_chunks * listed, 2)
    if not scan:
        for c in range(n_chunks):
            if counts[c, 0] > listed:
                scan = True
    if not scan:
        m = 0
        for c in range(n_chunks):
            for e in range(counts[c, 0]):
                flat[m, 0] = found[c, e, 0]
                flat[m, 1] = found[c, e, 1]
                m += 1
        return flat, m
    start, event = nl.start, nl.event
    n = start.shape[0] - 1
    m = 0
    for k in range(start[n]):
        if event[k] != 0:
            m += 1
    pairs = np.empty((m, 2), np.int64)
    m = 0
    for i in range(n):
        for k in range(start[i], start[i + 1]):
            if event[k] != 0:
                pairs[m, 0] = i
                pairs[m, 1] = k
                m += 1
    return pairs, m


@njit(cache=True)
def _formations(radius, nl, liquid, pairs, n_flagged):
    """The formations among the flagged pairs: each particle's offer from its film at this point (batched:
    for all its new bridges alike; sequential: the film the previous formation left), the two offers
    scaled to V_max; cap-share gives the two particles' shares by :func:`_follow_liquid`. A formation that
    finds no liquid makes no bridge."""
    film, film0, n_form = liquid.film, liquid.film_start, liquid.n_form
    lpar, lint = liquid.lpar, liquid.lint
    partner, bridge, share, event = nl.j, nl.bridge, nl.share, nl.event
    fixed = lint[MODE] == FIXED
    sequential = lint[ORDER] == 1
    rule = lint[FORMATION]
    follow = rule == FORM_CAP_SHARE and not fixed
    # count each particle's new bridges and keep its film at this point
    for e in range(n_flagged):
        i, k = pairs[e, 0], pairs[e, 1]
        if event[k] == FORM:
            j = partner[k]
            n_form[i] = 0
            n_form[j] = 0
            film0[i] = film[i]
            film0[j] = film[j]
    for e in range(n_flagged):
        i, k = pairs[e, 0], pairs[e, 1]
        if event[k] == FORM:
            n_form[i] += 1
            n_form[partner[k]] += 1
    for e in range(n_flagged):
        i, k = pairs[e, 0], pairs[e, 1]
        if event[k] != FORM:
            continue
        j = partner[k]
        if follow:
            _follow_liquid(i, nl, film, radius, lpar, liquid.slots_k, liquid.slots_room)
            _follow_liquid(j, nl, film, radius, lpar, liquid.slots_k, liquid.slots_room)
            continue
        event[k] = 0
        if fixed:
            v = lpar[FIXED_VOLUME]
            liquid.tally[0] += 1
            bridge[k] = v
            share[k, 0] = 0.5 * v
            share[k, 1] = 0.5 * v
            continue
        oi = _offer(film[i], film0[i], n_form[i], rule, sequential, lpar)
        oj = _offer(film[j], film0[j], n_form[j], rule, sequential, lpar)
        vmax = _bridge_cap(lpar, radius[i], radius[j])
        total = oi + oj
        if total > vmax:
            scale = vmax / total
            oi *= scale
            oj *= scale
        oi = min(oi, film[i])        # the last of a batch of equal shares may exceed the film's rest by round-off
        oj = min(oj, film[j])
        if oi + oj <= 0.0:
            continue
        liquid.tally[0] += 1
        bridge[k] = oi + oj
        share[k, 0] = oi
        share[k, 1] = oj
        film[i] -= oi
        film[j] -= oj
    if follow:
        for e in range(n_flagged):
            k = pairs[e, 1]
            if event[k] == FORM:
                event[k] = 0
                if bridge[k] > 0.0:
                    liquid.tally[0] += 1


@njit(cache=True)
def _ruptures(radius, nl, liquid, pairs, n_flagged):
    """The ruptures among the flagged pairs: each particle's part of V_b (half; with own-share or
    particle_conserve in proportion to what it gave; proportional-exchange in proportion to r³; all of it
    when the other particle holds no liquid, ``liquid.dry``) goes back by the rupture rule
    (:func:`_return_liquid`); in fixed mode the liquid is removed."""
    film, lpar, lint = liquid.film, liquid.lpar, liquid.lint
    partner, bridge, share, event = nl.j, nl.bridge, nl.share, nl.event
    fixed = lint[MODE] == FIXED
    rrule = lint[RUPTURE_RULE]
    own = rrule == RULE_OWN_SHARE or lint[PARTICLE_CONSERVE] != 0
    for e in range(n_flagged):
        i, k = pairs[e, 0], pairs[e, 1]
        if event[k] != BREAK:
            continue
        j = partner[k]
        v = bridge[k]
        bridge[k] = 0.0
        event[k] = 0
        liquid.tally[1] += 1
        si, sj = share[k, 0], share[k, 1]
        share[k, 0] = 0.0
        share[k, 1] = 0.0
        if fixed:
            continue
        if own and si + sj > 0.0:
            gi = v * si / (si + sj)
        elif rrule == RULE_PROPORTIONAL:
            wi = radius[i] ** 3
            gi = v * wi / (wi + radius[j] ** 3)
        else:
            gi = 0.5 * v
        if liquid.dry[i]:                # a particle that holds no liquid gives its part to the other one
            gi = 0.0
        elif liquid.dry[j]:
            gi = v
        _return_liquid(i, gi, k, nl, film, radius, lpar, rrule, liquid.slots_k, liquid.slots_room)
        _return_liquid(j, v - gi, k, nl, film, radius, lpar, rrule, liquid.slots_k, liquid.slots_room)


@njit(cache=True)
def event_pass(radius, nl, liquid, scan):
    """Apply the formations and ruptures that the force pass flagged (``apply_events``). The flagged pairs
    come from the force chunks' event lists, or (``scan``: flags set elsewhere) from a scan of the neighbour
    list; they are returned, (i, k) and their number, for :func:`follow_ruptures` and the forces at
    formation (``wetdem.bridge_law.close_events``)."""
    pairs, n_flagged = _flagged_pairs(nl, liquid, scan)
    apply_events(radius, nl, liquid, pairs, n_flagged, scan or liquid.counts[:, 1].sum() > 0)
    return pairs, n_flagged


@njit(cache=True)
def apply_events(radius, nl, liquid, pairs, n_flagged, walls):
    """The events of the flagged pairs (i, k) = pairs[:n_flagged] (in pair order), serially: the formations,
    then the ruptures (``rupture-first``: the other way round), then fill-deficits' push of every particle
    that lost a bridge, then (``walls``: some were flagged) the particle-wall events."""
    film, lpar, lint = liquid.film, liquid.lpar, liquid.lint
    fixed = lint[MODE] == FIXED
    if lint[EVENT_ORDER] == RUPTURE_FIRST:
        _ruptures(radius, nl, liquid, pairs, n_flagged)
        _formations(radius, nl, liquid, pairs, n_flagged)
    else:
        _formations(radius, nl, liquid, pairs, n_flagged)
        _ruptures(radius, nl, liquid, pairs, n_flagged)
    if lint[RUPTURE_RULE] == RUPTURE_RULE_IDS_FILL_DEFICITS and not fixed:
        for e in range(n_flagged):       # a ruptured pair no longer touches (a rupture needs a gap)
            i, k = pairs[e, 0], pairs[e, 1]
            if nl.touch[k] == 0:
                _fill_deficits(i, nl, film, radius, lpar, liquid.slots_k, liquid.slots_room)
                _fill_deficits(nl.j[k], nl, film, radius, lpar, liquid.slots_k, liquid.slots_room)
    if walls:
        _wall_events(radius, liquid)


@njit(cache=True)
def follow_ruptures(radius, nl, liquid, pairs, n_flagged):
    """cap-share: the shares of the particles that lost a bridge in the event pass follow their new liquid
    (:func:`_follow_liquid`); run after the forces at formation, which see the volumes before the pass's
    ruptures, as LIGGGHTS' force pass does."""
    if liquid.lint[FORMATION] != FORM_CAP_SHARE or liquid.lint[MODE] == FIXED:
        return
    for e in range(n_flagged):
        i, k = pairs[e, 0], pairs[e, 1]
        if nl.touch[k] == 0:
            _follow_liquid(i, nl, liquid.film, radius, liquid.lpar, liquid.slots_k, liquid.slots_room)
            _follow_liquid(nl.j[k], nl, liquid.film, radius, liquid.lpar, liquid.slots_k, liquid.slots_room)


WALL_FILM, WALL_RESERVOIR = WALL_LIQUIDS["film"], WALL_LIQUIDS["reservoir"]


@njit(cache=True)
def _wall_events(radius, liquid):
    """Particle-wall bridges, serially in particle and wall order, by each wall's liquid. Formation: the
    particle offers its film above V_min; a film wall adds its offer from its store (at most what it holds),
    a reservoir wall its offer; both parts scaled down together to the cap V_max. Rupture: a dry wall's
    bridge goes back whole to the particle; a film or reservoir wall takes half back into its store. Fixed
    mode: V_b on formation, removed at rupture. Every operation moves volume between the film, the bridge
    and the store. (A "none" wall never flags an event.)"""
    film, lpar, store = liquid.film, liquid.lpar, liquid.wall_store
    fixed = liquid.lint[MODE] == FIXED
    wall_liquid, wall_offer = liquid.wall_liquid, liquid.wall_offer
    wall_bridge, wall_event = liquid.wall_bridge, liquid.wall_event
    for i in range(wall_bridge.shape[0]):
        for w in range(wall_bridge.shape[1]):
            e = wall_event[i, w]
            if e == 0:
                continue
            wall_event[i, w] = 0
            walled = wall_liquid[w] == WALL_FILM or wall_liquid[w] == WALL_RESERVOIR
            if e == FORM:
                if fixed:
                    wall_bridge[i, w] = lpar[FIXED_VOLUME]
                    continue
                o = max(film[i] - lpar[V_MIN], 0.0)
                ow = 0.0
                if walled:
                    offer = wall_offer[w]
                    ow = offer if wall_liquid[w] == WALL_RESERVOIR else min(offer, max(store[w], 0.0))
                cap = _bridge_cap(lpar, radius[i], radius[i])
                if o + ow > cap:
                    if ow == 0.0:
                        o = cap
                    else:
                        scale = cap / (o + ow)
                        o *= scale
                        ow *= scale
                wall_bridge[i, w] = o + ow
                film[i] -= o
                store[w] -= ow
            else:
                volume = wall_bridge[i, w]
                if not fixed:
                    if walled:
                        back = 0.5 * volume
                        film[i] += volume - back
                        store[w] += back
                    else:
                        film[i] += volume
                wall_bridge[i, w] = 0.0


@njit(cache=True)
def evaporate(NL, liquid, dt):
    """One step of evaporation at the rate k = liquid.evaporation_rate [1/s] (called only when k > 0):
    dV/dt = −k V for every film, bridge (with its shares) and film-wall store, integrated exactly over the
    step, V → V e^{−k dt}. Every volume of the liquid scales by the same factor, so each rule that relates
    them (caps, shares, the cap-share fractions) holds as before. What is lost goes to liquid.evaporated,
    serially in array order (the same bits for a given thread count), so films + bridges + stores +
    evaporated stays constant to round-off."""
    keep = math.exp(-liquid.lpar[EVAPORATION] * dt)
    lost = 0.0
    film = liquid.film
    for i in range(film.shape[0]):
        v = film[i]
        if v > 0.0:
            film[i] = v * keep
            lost += v - film[i]
    bridge, share = NL.bridge, NL.share
    for k in range(NL.start[-1]):
        v = bridge[k]
        if v > 0.0:
            bridge[k] = v * keep
            lost += v - bridge[k]
            share[k, 0] *= keep
            share[k, 1] *= keep
    wall_bridge = liquid.wall_bridge
    for i in range(wall_bridge.shape[0]):
        for w in range(wall_bridge.shape[1]):
            v = wall_bridge[i, w]
            if v > 0.0:
                wall_bridge[i, w] = v * keep
                lost += v - wall_bridge[i, w]
    store = liquid.wall_store
    for w in range(store.shape[0]):
        v = store[w]
        if liquid.wall_liquid[w] == WALL_FILM and v > 0.0:
            store[w] = v * keep
            lost += v - store[w]
    liquid.evaporated[0] += lost
