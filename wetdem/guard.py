"""Run-time checks between compiled chunks: particles that leave the domain, overlaps beyond a fraction
of the radius, the liquid balance. None of them changes the state (so a run with checks gives the same
bits as one without); escaped particles are *kept* (nothing is deleted) and reported with their liquid,
so the liquid balance never needs a 'lost' tally (docs/reliability.md).

``Guard`` is an observer for ``Simulation.run`` (``wetdem run`` adds one): it warns once per new
escape, keeps a record that series.nc reports (``n_outside``, ``liquid_outside``), and raises
:class:`~wetdem.errors.SimulationError` on an overlap beyond ``simulation.max_overlap`` of the smaller
radius (the contact law is meaningless there: the step is unstable or the input overlapped).
"""
import sys

import numpy as np

from .errors import SimulationError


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
    """True for each centre outside ``bounds`` (or not finite)."""
    bad = ~np.isfinite(pos).all(axis=1)
    if bounds is None:
        return bad
    if bounds[0] == "box":
        _, lower, upper = bounds
        return bad | (pos < lower).any(axis=1) | (pos > upper).any(axis=1)
    _, r_max, z_min, z_max = bounds
    r = np.hypot(pos[:, 0], pos[:, 1])
    return bad | (r > r_max) | (pos[:, 2] < z_min) | (pos[:, 2] > z_max)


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


def overlap_ratios(sim):
    """Largest overlap of a touching pair divided by the smaller radius: (free-free pairs, pairs with a
    fixed particle — a rough-wall particle, moved by its wall whatever the force). 0 where none touch."""
    m = sim.NL.start[-1]
    touch = np.flatnonzero(sim.NL.touch[:m])
    if len(touch) == 0:
        return 0.0, 0.0
    n = len(sim.P.radius)
    i = np.repeat(np.arange(n), np.diff(sim.NL.start))[touch]
    j = sim.NL.j[:m][touch].astype(np.int64)
    xj = sim.P.pos[j].copy()
    if sim.periodic is not None:
        code = sim.NL.image[:m][touch]
        c, s = sim.rot[code, 0], sim.rot[code, 1]
        xj[:, 0], xj[:, 1] = c * xj[:, 0] - s * xj[:, 1], s * xj[:, 0] + c * xj[:, 1]
        xj += sim.shift[code]
    dist = np.linalg.norm(sim.P.pos[i] - xj, axis=1)
    ri, rj = sim.P.radius[i], sim.P.radius[j]
    ratio = (ri + rj - dist) / np.minimum(ri, rj)
    fixed = (sim.P.inv_mass[i] == 0.0) | (sim.P.inv_mass[j] == 0.0)
    free = ratio[~fixed]
    pinned = ratio[fixed]
    return (float(free.max()) if len(free) else 0.0), (float(pinned.max()) if len(pinned) else 0.0)


def max_overlap_ratio(sim):
    """Largest particle-particle overlap of a touching pair divided by the smaller radius (0: none)."""
    return max(overlap_ratios(sim))


class Guard:
    """Observer: escapes (reported, kept), overlap limit (between free particles: stops the run; with a
    rough-wall particle, which its wall drives whatever the force: warned once), liquid drift (warned once)."""

    def __init__(self, sim, max_overlap=None, liquid_tolerance=1e-9, stream=None):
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
        self.largest_drift = 0.0
        self._drift_warned = False
        self.last_step = -1

    def __getstate__(self):
        state = dict(self.__dict__)
        state["stream"] = None
        return state

    def _say(self, text):
        print(f"wetdem: warning: {text}", file=self.stream or sys.stderr)

    def __call__(self, sim):
        if sim.step_count == self.last_step:
            return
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
        ratio, pinned = overlap_ratios(sim)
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
        if self.liquid0 > 0:
            drift = abs(sim.liquid_balance()["total"] - self.liquid0) / self.liquid0
            self.largest_drift = max(self.largest_drift, drift)
            if drift > self.liquid_tolerance and not self._drift_warned:
                self._drift_warned = True
                self._say(f"the liquid total drifted by {drift:.3g} (relative) at t = {sim.time:.6g} s")


def finite_or_raise(sim):
    """SimulationError unless every position, velocity and angular velocity is finite."""
    for name in ("pos", "vel", "omega"):
        arr = getattr(sim.P, name)
        if not np.isfinite(arr).all():
            rows = np.flatnonzero(~np.isfinite(arr).all(axis=1))
            raise SimulationError(f"non-finite {name} of {len(rows)} particle(s) (first id {int(sim.P.ids[rows[0]])}) "
                                  f"at t = {sim.time:.6g} s (dt = {sim.dt:.3g} s too large?)")


__all__ = ["Guard", "domain_bounds", "outside_mask", "particle_liquid", "max_overlap_ratio", "overlap_ratios", "finite_or_raise"]
