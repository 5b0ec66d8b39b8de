"""Run-time checks between compiled chunks: particles that leave the domain, overlaps beyond a fraction
of the radius, energy growth without input, the liquid balance. None of them changes the state (so a
run with checks gives the same bits as one without); escaped particles are *kept* (nothing is deleted)
and reported with their liquid, so the liquid balance never needs a 'lost' tally (docs/reliability.md).

``Guard`` is an observer for ``Simulation.run`` (``wetdem run`` adds one): it raises
:class:`~wetdem.errors.SimulationError` on a non-finite position, velocity, spin or film (never counted as
an escape), warns once per new escape, keeps a record that series.nc reports (``n_outside``, ``liquid_outside``), and raises
:class:`~wetdem.errors.SimulationError` on an overlap beyond ``simulation.max_overlap`` of the smaller
radius (the contact law is meaningless there: the step is unstable or the input overlapped) and on a
rise of the total mechanical energy (:func:`mechanical_energy`) beyond ``simulation.max_energy_growth``
of its scale (:func:`energy_scale`) in a scene without energy input (:func:`energy_input`).
"""
import math
import sys

import numpy as np
from numba import njit

from .bridge_law import DRY, bridge_force, bridge_law, rupture_gap
from .errors import SimulationError
from .geometry.walls import wall_distance
from .state import image_position


def domain_bounds(scene, radii):
    """The region a particle may occupy, widened by a margin of two largest radii: ('box', lower, upper)
    for a box (periodic axes unbounded), ('cell', r_max, z_min, z_max) for the split-bottom cell (its top
    is open: a particle higher than twice the wall height has been thrown out), or None (no geometry)."""
    geo = scene["geometry"]
    margin = 2.0 * float(np.max(radii)) if len(radii) else 0.0
    if geo["kind"] == "box":
        lower = np.array(geo["lower"], float) - margin
        upper = np.array(geo["upper"], float) + margin
        periodic = np.array(geo["periodic"], bool)
        lower[periodic], upper[periodic] = -np.inf, np.inf
        return ("box", lower, upper)
    if geo["kind"] == "split-bottom":
        return ("cell", geo["outer_radius"] + margin, -margin, 2.0 * geo["height"] + margin)
    return None


def outside_mask(pos, bounds):
    """True for each finite centre outside ``bounds``. A non-finite centre is never "outside": it is a
    SimulationError (:func:`finite_or_raise`, which the Guard and every compiled chunk run first)."""
    if bounds is None:
        return np.zeros(len(pos), bool)
    with np.errstate(invalid="ignore"):
        if bounds[0] == "box":
            _, lower, upper = bounds
            return (pos < lower).any(axis=1) | (pos > upper).any(axis=1)
        _, r_max, z_min, z_max = bounds
        r = np.hypot(pos[:, 0], pos[:, 1])
        return (r > r_max) | (pos[:, 2] < z_min) | (pos[:, 2] > z_max)


def particle_liquid(sim):
    """Liquid attached to each stored particle [m³]: its film, its wall bridges and half of each of its
    particle-particle bridges (so the sum over all particles is the total)."""
    n = len(sim.P.radius)
    if not sim.wet:
        return np.zeros(n)
    out = sim.liquid.film + sim.liquid.wall_bridge.sum(axis=1)
    m = sim.NL.start[-1]
    if m:
        i = np.repeat(np.arange(n), np.diff(sim.NL.start))
        half = 0.5 * sim.NL.bridge[:m]
        out = out + np.bincount(i, half, minlength=n) + np.bincount(sim.NL.j[:m], half, minlength=n)
    return out


# ---- contact sums: one compiled pass over the pairs, one over the particles near walls ------------------
GAUSS_NODES, GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(8)


@njit(cache=True, inline="always")
def _bridge_potential(ri, rj, gap, volume, law):
    """Potential energy [J] of a capillary bridge (rj = inf: a wall), 0 at its rupture gap s_c, negative
    inside it:

        U(s) = −∫_s^{s_c} F(s') ds'      for 0 ≤ s ≤ s_c (8-point Gauss–Legendre),
        U(s) = U(0) + F_ov s             while overlapping (s < 0),

    with the engine's force F, its overlap rule F_ov (the law's value at s = 0, a constant, or 0) and its
    rupture gap s_c: the scene's wetdem.bridge_law.BridgeLaw (radius convention, criterion, cap)."""
    s_c = rupture_gap(ri, rj, volume, law)
    lower = min(max(gap, 0.0), s_c)
    half = 0.5 * (s_c - lower)
    total = 0.0
    for q in range(GAUSS_NODES.shape[0]):
        total += GAUSS_WEIGHTS[q] * bridge_force(ri, rj, lower + half * (1.0 + GAUSS_NODES[q]), volume, law)
    u = -half * total
    if gap < 0.0:
        u += bridge_force(ri, rj, gap, volume, law) * gap
    return u


@njit(cache=True)
def _pair_sums(pos, radius, inv_mass, species, start, partner, image, xi, kn, kt, shift, rot, bridge, lpar, lint):
    """Over the neighbour-list pairs: Σ ½ k_n δ² + ½ k_t |ξ|² of the overlapping pairs [J], Σ U of the
    bridges [J], and the largest δ / min(r_i, r_j) of the free-free pairs and of the pairs with a fixed
    particle. Overlaps come from the centres, not from the touch flags: the force pass sets those, and they
    lag behind when a start state's centres were moved."""
    law = DRY
    if lpar is not None:
        law = bridge_law(lpar, lint)
    friction = xi.shape[0] > 0
    springs, capillary, free, fixed = 0.0, 0.0, 0.0, 0.0
    for i in range(start.shape[0] - 1):
        ri = radius[i]
        for k in range(start[i], start[i + 1]):
            j = partner[k]
            xj0, xj1, xj2 = image_position(pos, j, image[k], shift, rot)
            d0, d1, d2 = pos[i, 0] - xj0, pos[i, 1] - xj1, pos[i, 2] - xj2
            rj = radius[j]
            gap = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - ri - rj
            if gap < 0.0:
                a, b = species[i], species[j]
                springs += 0.5 * kn[a, b] * gap * gap
                if friction:
                    springs += 0.5 * kt[a, b] * (xi[k, 0] ** 2 + xi[k, 1] ** 2 + xi[k, 2] ** 2)
                ratio = -gap / min(ri, rj)
                if inv_mass[i] == 0.0 or inv_mass[j] == 0.0:
                    fixed = max(fixed, ratio)
                else:
                    free = max(free, ratio)
            if bridge is not None and bridge[k] > 0.0:
                capillary += _bridge_potential(ri, rj, gap, bridge[k], law)
    return springs, capillary, free, fixed


@njit(cache=True)
def _wall_sums(pos, radius, species, walls, kn, kt, friction, wall_bridge, lpar, lint):
    """Σ ½ k_n δ² + ½ k_t |ξ|² [J] of the particle-wall contacts and Σ U [J] of the wall bridges, over the
    walls each particle was near at the last neighbour build (the only ones the force pass looks at)."""
    law = DRY
    if lpar is not None:
        law = bridge_law(lpar, lint)
    wet = wall_bridge is not None and wall_bridge.shape[1] > 0
    springs, capillary = 0.0, 0.0
    for i in range(pos.shape[0]):
        near = walls.near[i]
        for w in range(walls.kind.shape[0]):
            if not (near >> w) & 1:
                continue
            dist, _, _, _ = wall_distance(walls.kind, walls.point, walls.direction, walls.radius, walls.inside,
                                          walls.span, w, pos[i, 0], pos[i, 1], pos[i, 2])
            gap = dist - radius[i]
            if gap < 0.0:
                a, b = species[i], walls.species[w]
                springs += 0.5 * kn[a, b] * gap * gap
                if friction:
                    xi = walls.xi[i, w]
                    springs += 0.5 * kt[a, b] * (xi[0] ** 2 + xi[1] ** 2 + xi[2] ** 2)
            if wet and wall_bridge[i, w] > 0.0:
                capillary += _bridge_potential(radius[i], math.inf, gap, wall_bridge[i, w], law)
    return springs, capillary


def contact_sums(sim):
    """(springs [J], capillary [J], largest overlap ratio of free-free pairs, of pairs with a fixed
    particle) of this moment: the contact springs Σ ½ k_n δ² + ½ k_t |ξ|² of the touching particle pairs and
    particle-wall contacts (k_t only with friction), the bridge potentials Σ U (:func:`_bridge_potential`,
    particle pairs and walls), and the particle-pair overlaps δ / min(r_i, r_j)."""
    P, NL, T, liquid = sim.P, sim.NL, sim.tables, sim.liquid
    lpar, lint = (None, None) if liquid is None else (liquid.lpar, liquid.lint)
    springs, capillary, free, fixed = _pair_sums(P.pos, P.radius, P.inv_mass, P.species, NL.start, NL.j, NL.image,
                                                 NL.xi, T.kn, T.kt, sim.shift, sim.rot,
                                                 NL.bridge if sim.wet else None, lpar, lint)
    if sim.walls is not None:
        wall_springs, wall_capillary = _wall_sums(P.pos, P.radius, P.species, sim.walls, T.kn, T.kt, sim.friction,
                                                  None if liquid is None else liquid.wall_bridge, lpar, lint)
        springs, capillary = springs + wall_springs, capillary + wall_capillary
    return springs, capillary, free, fixed


def overlap_ratios(sim):
    """Largest overlap of a touching pair divided by the smaller radius: (free-free pairs, pairs with a
    fixed particle — a rough-wall particle, moved by its wall whatever the force). 0 where none touch."""
    return contact_sums(sim)[2:]


def max_overlap_ratio(sim):
    """Largest particle-particle overlap of a touching pair divided by the smaller radius (0: none)."""
    return max(overlap_ratios(sim))


def mechanical_energy(sim, sums=None):
    """Total mechanical energy of the particles [J] and its parts (a dict):

    - ``kinetic``    Σ ½ m |v|² + ½ I |ω|² over the moving particles (``sim.kinetic_energy()``);
    - ``gravity``    −Σ m g·x over the moving particles (zero at the origin);
    - ``springs``    Σ ½ k_n δ² + ½ k_t |ξ|² over the touching particle pairs and particle-wall contacts
      (δ the overlap, ξ the tangential spring; k_t only when friction is on);
    - ``capillary``  Σ U over the bridges, particle pairs and walls (:func:`_bridge_potential`, ≤ 0);
    - ``total``      their sum.

    ``sums``: :func:`contact_sums` of this moment, when already at hand.
    """
    springs, capillary = (contact_sums(sim) if sums is None else sums)[:2]
    moving = sim.P.inv_mass > 0.0
    g = np.asarray(sim.scene["simulation"]["gravity"], float)
    gravity = -float(np.sum((sim.P.pos[moving] @ g) / sim.P.inv_mass[moving]))
    parts = dict(kinetic=sim.kinetic_energy(), gravity=gravity, springs=springs, capillary=capillary)
    parts["total"] = sum(parts.values())
    return parts


def energy_scale(sim, parts):
    """The energy against which growth is measured [J]: what the particles hold at the start besides
    gravity (``parts`` of :func:`mechanical_energy`) plus the work to lift every moving particle by its
    diameter, S = K + U_springs + |U_capillary| + Σ m |g| 2r (independent of where gravity's zero is)."""
    moving = sim.P.inv_mass > 0.0
    lift = float(np.sum(2.0 * sim.P.radius[moving] / sim.P.inv_mass[moving]))
    lift *= float(np.linalg.norm(sim.scene["simulation"]["gravity"]))
    return parts["kinetic"] + parts["springs"] + abs(parts["capillary"]) + lift


def energy_input(sim):
    """Why the scene's mechanical energy may rise without an instability, or None when it cannot: a wall
    that moves (the split-bottom cell's ring and outer cylinder, a wall with a velocity or spin; its work
    on the particles is not tracked), a kinematic particle that moves (particles.kinematic), or gravity
    along a periodic box axis (the centres are wrapped, so −m g·x jumps)."""
    if sim.walls is not None and (np.any(sim.walls.velocity != 0.0) or np.any(sim.walls.spin != 0.0)):
        return "a wall moves (its work on the particles is not tracked)"
    kinematic = sim.kinematic_rows
    if np.any(sim.P.vel[kinematic] != 0.0) or np.any(sim.P.omega[kinematic] != 0.0):
        return "a kinematic particle moves (its work on the others is not tracked)"
    g = np.asarray(sim.scene["simulation"]["gravity"], float)
    if sim.periodic is not None and np.any(g[sim.periodic.mask.astype(bool)] != 0.0):
        return "gravity has a component along a periodic axis (the wrapped centres make m g x jump)"
    return None


def likely_causes(sim):
    """What usually makes a run unstable, with this run's dt against the stability bound of velocity Verlet
    on a linear spring, ω dt < 2, i.e. dt < (2/π) t_c = t_c/1.57 (t_c of the stiffest particle pair)."""
    k = sim.contact_time / sim.dt
    dt = f"dt = {sim.dt:.3g} s is t_c/{k:.3g} with t_c = {sim.contact_time:.3g} s"
    if k < 2.0:
        return f"likely cause: {dt}, close to or above the stability bound t_c/1.57; lower simulation.dt"
    return (f"likely causes: particles placed overlapping at the start (their springs hold ½ k_n δ², released in "
            "the first steps), contacts too soft for their load (k_n δ carries the weight above), walls of a "
            "material stiffer than the particles (wall contacts do not enter t_c), or a dt too close to the "
            f"stability bound t_c/1.57 ({dt}; the default is t_c/25)")


class Guard:
    """Observer: a non-finite state (stops the run, :func:`finite_or_raise`), escapes (reported, kept),
    overlap limit (between free particles: stops the run; with a rough-wall particle, which its wall drives
    whatever the force: warned once), energy growth (stops the run), liquid drift in migration mode, where
    the total is conserved (warned once; fixed-volume bridges create and remove liquid by definition, which
    :func:`bridge_report` tells).

    Energy growth: with no energy input (:func:`energy_input`: no moving wall, no gravity along a periodic
    axis) the total mechanical energy E (:func:`mechanical_energy`: kinetic, gravity, contact springs,
    capillary bridges) can only fall — damping, Coulomb slip and bridge formation dissipate, liquid
    moved into a bridge deepens its well. The run stops when E rises above its lowest value so far by
    more than ``max_energy_growth`` × S, S the energy scale of the start (:func:`energy_scale`). The
    lowest value, not the first: a settling packing loses most of its energy before an instability
    would begin. With energy input the test is off (``energy_off`` says why); the other checks stay on.
    Cost: one compiled pass over the neighbour list (the bridges' force law at 8 gaps each) and one over
    the particles near walls per call, i.e. per series row, shared with the overlap check
    (docs/performance.md)."""

    # a Guard restored from a checkpoint written before the energy test existed runs without it
    energy_scale = None
    energy_off = "the guard predates the energy test"
    max_energy_growth = 0.0
    largest_energy_growth = 0.0
    conserved = True                  # ... or before the drift check was limited to migration mode

    def __init__(self, sim, max_overlap=None, liquid_tolerance=1e-9, stream=None, max_energy_growth=None):
        self.bounds = domain_bounds(sim.scene, sim.P.radius)
        limit = sim.scene["simulation"]["max_overlap"] if max_overlap is None else max_overlap
        self.max_overlap = float(limit)
        self.liquid_tolerance = liquid_tolerance
        self.stream = stream
        self.reported = set()          # user ids already reported outside
        self.n_outside = 0
        self.liquid_outside = 0.0
        self.largest_overlap = 0.0        # free-free pairs
        self.largest_overlap_fixed = 0.0  # pairs with a rough-wall (fixed) particle
        self._pinch_warned = False
        self.liquid0 = sim.liquid_balance()["total"]
        self.conserved = sim.migrating
        self.tally0 = sim.liquid.tally.copy() if sim.wet else np.zeros(2, np.int64)
        self.largest_drift = 0.0
        self._drift_warned = False
        self.last_step = -1
        growth = sim.scene["simulation"]["max_energy_growth"] if max_energy_growth is None else max_energy_growth
        self.max_energy_growth = float(growth)
        self.energy_off = "simulation.max_energy_growth = 0" if self.max_energy_growth <= 0 else energy_input(sim)
        if self.energy_off is None:
            parts = mechanical_energy(sim)
            self.energy_scale = energy_scale(sim, parts)    # 0: nothing can move (the test is moot)
            self.lowest_energy, self.lowest_energy_time = parts["total"], sim.time

    def __getstate__(self):
        state = dict(self.__dict__)
        state["stream"] = None
        return state

    def _say(self, text):
        print(f"wetdem: warning: {text}", file=self.stream or sys.stderr)

    def __call__(self, sim):
        if sim.step_count == self.last_step:
            return
        finite_or_raise(sim)
        self.last_step = sim.step_count
        out = outside_mask(sim.P.pos, self.bounds)
        self.n_outside = int(out.sum())
        self.liquid_outside = float(particle_liquid(sim)[out].sum()) if self.n_outside else 0.0
        if self.n_outside:
            ids = sim.P.ids[out]
            new = [int(k) for k in ids if int(k) not in self.reported]
            if new:
                self.reported.update(new)
                shown = ", ".join(str(k) for k in new[:8]) + (" ..." if len(new) > 8 else "")
                self._say(f"{len(new)} particle(s) left the domain at t = {sim.time:.6g} s (ids {shown}); "
                          f"kept, with {self.liquid_outside:.3g} m^3 of liquid on the {self.n_outside} outside "
                          "(series.nc: n_outside, liquid_outside)")
        sums = contact_sums(sim)
        ratio, pinned = sums[2:]
        self.largest_overlap = max(self.largest_overlap, ratio)
        self.largest_overlap_fixed = max(self.largest_overlap_fixed, pinned)
        if self.max_overlap > 0:
            if ratio > self.max_overlap:
                raise SimulationError(f"an overlap of {ratio:.3g} radii at t = {sim.time:.6g} s exceeds "
                                      f"simulation.max_overlap = {self.max_overlap:g} (dt = {sim.dt:.3g} s too "
                                      "large, or particles placed overlapping?)")
            if pinned > self.max_overlap and not self._pinch_warned:
                self._pinch_warned = True
                self._say(f"a particle is squeezed against a rough-wall particle by {pinned:.3g} radii at "
                          f"t = {sim.time:.6g} s (more than simulation.max_overlap = {self.max_overlap:g}; "
                          "the wall moves it whatever the force; warned once)")
        if self.energy_scale:
            self._check_energy(sim, sums)
        if self.conserved and self.liquid0 > 0:
            drift = abs(sim.liquid_balance()["total"] - self.liquid0) / self.liquid0
            self.largest_drift = max(self.largest_drift, drift)
            if drift > self.liquid_tolerance and not self._drift_warned:
                self._drift_warned = True
                self._say(f"the liquid total drifted by {drift:.3g} (relative) at t = {sim.time:.6g} s")

    def _check_energy(self, sim, sums):
        """SimulationError when E − min E > max_energy_growth · S (see the class docstring)."""
        energy = mechanical_energy(sim, sums)["total"]
        if energy < self.lowest_energy:
            self.lowest_energy, self.lowest_energy_time = energy, sim.time
        growth = (energy - self.lowest_energy) / self.energy_scale
        self.largest_energy_growth = max(self.largest_energy_growth, growth)
        if growth > self.max_energy_growth:
            raise SimulationError(f"the total mechanical energy rose by {energy - self.lowest_energy:.3g} J from "
                                  f"t = {self.lowest_energy_time:.6g} s to t = {sim.time:.6g} s with no energy "
                                  f"input, {growth:.3g} of its scale {self.energy_scale:.3g} J (more than "
                                  f"simulation.max_energy_growth = {self.max_energy_growth:g}): the integration "
                                  "is unstable")


FINITE = (("P", "pos", "positions"), ("P", "vel", "velocities"), ("P", "omega", "angular velocities"),
          ("liquid", "film", "film volumes"))


def finite_or_raise(sim):
    """SimulationError unless every position, velocity, angular velocity and film volume (wet scenes) is
    finite: the state is then unusable, and no checkpoint or saved state may hold it."""
    for group, name, text in FINITE:
        arr = getattr(sim, group)
        if arr is None:
            continue
        arr = getattr(arr, name)
        if not np.isfinite(arr).all():
            rows = np.flatnonzero(~np.isfinite(arr.reshape(len(arr), -1)).all(axis=1))
            raise SimulationError(f"non-finite {text} of {len(rows)} particle(s) (first id "
                                  f"{int(sim.P.ids[rows[0]])}) at t = {sim.time:.6g} s (dt = {sim.dt:.3g} s too "
                                  "large?)")


def bridge_report(sim, guard):
    """Fixed-volume bridges since the guard's start: one phrase with how many formed and ruptured and the
    liquid they created and removed [m³] (fixed mode creates and removes liquid by definition); empty in
    other modes."""
    if not sim.wet or sim.migrating:
        return ""
    formed, ruptured = (sim.liquid.tally - getattr(guard, "tally0", np.zeros(2, np.int64))).tolist()
    volume = sim.scene["liquid"]["bridge_volume"]
    return (f"fixed-volume bridges: {formed} formed (created {formed * volume:.3g} m^3), {ruptured} ruptured "
            f"(removed {ruptured * volume:.3g} m^3)")


__all__ = ["Guard", "domain_bounds", "outside_mask", "particle_liquid", "max_overlap_ratio", "overlap_ratios",
           "contact_sums", "mechanical_energy", "energy_scale", "energy_input", "likely_causes",
           "finite_or_raise", "bridge_report"]
