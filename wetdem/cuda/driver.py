"""The device driver: wetdem.engine's time step (neighbour rebuild → force pass → integration) as a sequence
of CUDA kernel launches over device copies of the simulation's arrays.

``DeviceEngine.prime`` and ``advance`` take the host arrays of the Simulation (wetdem.state), copy them to
the device, run there and copy them back, so that everything that reads or writes a Simulation between
calls (observers, checkpoints, the particle view) sees the same arrays as with the CPU driver: the
neighbour list in the same CSR layout, its history in the same pairs, the force of the last step in the
chunk buffers. What the device keeps to itself is the reverse index of the pairs and the per-pair force
slots. The particles stay in their order on the device (no locality re-sort).

A wet scene's liquid (films, bridges, wall bridges, stores, tallies) lives on the device as well: the pair
and wall kernels find the formations and ruptures, each particle lists its flagged pairs in pair order, and
one device thread applies them with the CPU driver's event pass (wetdem.liquid.apply_events) and what
closes it (wetdem.bridge_law.close_events), serially as on the CPU, so the liquid total is conserved to
round-off and the events come in the same order.
"""
import math

import numpy as np
from numba import cuda

from .. import engine
from ..liquid import EVAPORATION, VISCOSITY
from ..state import Forces, empty_neighbor_list
from . import kernels as K
from .kernels import TPB, blocks

_PARTICLE_STATE = ("pos", "vel", "omega", "pos_at_build")     # what a step changes
_WALL_STATE = ("point", "point_at_build", "span_at_build", "near", "touch", "xi")
_LIQUID_STATE = ("film", "wall_bridge", "wall_event", "wall_store", "tally", "evaporated")
_PAIR_STATE = ("j", "image", "touch", "xi", "bridge", "share", "event")     # besides start


_HOST_ONLY = ("pending",)   # scratch of the CPU force pass (wetdem.liquid.Liquid): length 0 on the device


def _to_device(tup):
    return type(tup)(*(cuda.to_device(np.ascontiguousarray(a[:0] if name in _HOST_ONLY else a))
                       for name, a in zip(tup._fields, tup)))


class DeviceEngine:
    """The device copies of one Simulation's arrays and the launches of its time step."""

    def __init__(self, sim):
        self.sim = sim
        n = len(sim.P.radius)
        self.n = n
        self.nb = blocks(n)
        self.sector = sim.periodic is not None and sim.periodic.sector[0] > 0.0
        self.seam_cut, self.ca, self.sa = 0.0, 1.0, 0.0
        if self.sector:
            self.seam_cut = float(sim.P.radius.max()) + sim.params[engine.REACH]
            self.ca, self.sa = math.cos(sim.periodic.sector[0]), math.sin(sim.periodic.sector[0])
        self.P = _to_device(sim.P)
        self.T = _to_device(sim.tables)
        self.grid = _to_device(sim.grid)
        self.periodic = None if sim.periodic is None else _to_device(sim.periodic)
        self.walls = None if sim.walls is None else _to_device(sim.walls)
        self.wet = sim.liquid is not None
        self.liquid = _to_device(sim.liquid) if self.wet else None
        self.viscous = self.wet and sim.liquid.lpar[VISCOSITY] > 0.0
        self.evaporating = self.wet and sim.liquid.lpar[EVAPORATION] > 0.0
        # one force buffer, as wetdem.state.Forces with a single chunk (for close_events; no pair block: the
        # CUDA pair kernel takes a thread per particle), and its (N, 3) views
        self.F = _to_device(Forces(np.zeros((1, n, 3)), np.zeros((1, n, 3)), np.array([0, n], np.int64),
                                   np.array([[0, n]], np.int64), np.zeros((1, 0)), np.zeros((1, 4, 0), np.uint32)))
        self.force = self.F.force.reshape(n, 3)
        self.torque = self.F.torque.reshape(n, 3)
        self.wall_events = cuda.device_array(1, np.int64)
        self.offsets = cuda.device_array(n + 1, np.int64)       # flagged pairs per particle, scanned
        self.wrap = cuda.device_array(n, np.int8)
        self.block_largest = cuda.device_array(self.nb)
        self.partial = cuda.device_array((self.nb, 6))
        self.cursor = cuda.device_array(max(len(sim.grid.cell_start), n + 1), np.int64)
        self.ints = cuda.device_array(1, np.int64)        # n_cells, turned, lost: one at a time
        self.displacement = cuda.device_array(1)
        self._scan_sums = {}
        self._allocate_pairs(len(sim.NL.j))

    # ---- host ↔ device --------------------------------------------------------------------------------
    def _allocate_pairs(self, capacity):
        """The two pair lists (each with a reverse index, also when dry), the per-pair force slots and, wet,
        the pair flags and the flagged-pair list."""
        self.capacity = capacity
        lists = []
        for _ in range(2):
            nl = empty_neighbor_list(self.n, capacity, self.sim.friction, self.wet)
            lists.append(_to_device(nl._replace(rev_start=np.zeros(self.n + 1, np.int64),
                                                rev_k=np.zeros(capacity, np.int64))))
        self.NL, self.NS = lists
        self.slots = [cuda.device_array((capacity, 3)) for _ in range(4)]     # fi, ti, fj, tj
        if self.wet:
            self.flagged = cuda.device_array(capacity, np.uint8)
            self.pairs = cuda.device_array((capacity, 2), np.int64)

    def upload(self):
        """The host's particles, walls, pair tables, neighbour list (with its history) and last forces to the
        device (all of them: the host may have changed any between calls)."""
        sim = self.sim
        if len(sim.NL.j) > self.capacity:
            self._allocate_pairs(len(sim.NL.j))
        for dev, host in ((self.P, sim.P), (self.walls, sim.walls), (self.T, sim.tables), (self.liquid, sim.liquid)):
            if dev is not None:
                for name in host._fields:
                    if name not in _HOST_ONLY:
                        getattr(dev, name).copy_to_device(np.ascontiguousarray(getattr(host, name)))
        m = len(sim.NL.j)
        self.NL.start.copy_to_device(sim.NL.start)
        for name in _PAIR_STATE:
            host, dev = getattr(sim.NL, name), getattr(self.NL, name)
            if len(host):
                dev[:m].copy_to_device(host)
        self._reverse_index(int(sim.NL.start[-1]))     # the host may have brought another list (a restart)
        self.force.copy_to_device(np.ascontiguousarray(sim.F.force.sum(axis=0)))
        self.torque.copy_to_device(np.ascontiguousarray(sim.F.torque.sum(axis=0)))

    def download(self):
        """The device state back into the host arrays (the host list grown when the device's holds more)."""
        sim = self.sim
        for name in _PARTICLE_STATE:
            getattr(self.P, name).copy_to_host(getattr(sim.P, name))
        for dev, host, names in ((self.walls, sim.walls, _WALL_STATE), (self.liquid, sim.liquid, _LIQUID_STATE)):
            if dev is not None:
                for name in names:
                    getattr(dev, name).copy_to_host(getattr(host, name))
        start = self.NL.start.copy_to_host()
        m = int(start[-1])
        if m > len(sim.NL.j):
            sim._grow(m)
        sim.NL.start[:] = start
        for name in _PAIR_STATE:
            host = getattr(sim.NL, name)
            if len(host):
                host[:m] = getattr(self.NL, name)[:m].copy_to_host()
        engine.balance_chunks(sim.NL, sim.F)
        engine.set_forces(sim.F, self.force.copy_to_host(), self.torque.copy_to_host())

    # ---- building blocks -------------------------------------------------------------------------------
    def _scan(self, a, n):
        """Inclusive prefix sum of the int64 device array a[:n], in place."""
        nb = blocks(n)
        if nb not in self._scan_sums:
            self._scan_sums[nb] = cuda.device_array(nb, np.int64)
        sums = self._scan_sums[nb]
        K.block_scan[nb, TPB](a, n, sums)
        if nb > 1:
            self._scan(sums, nb)
            K.add_block_offsets[nb, TPB](a, n, sums)

    def _read_int(self):
        return int(self.ints.copy_to_host()[0])

    def _zero(self, a, n):
        K.zero_ints[blocks(n), TPB](a, n)

    # ---- the time step ---------------------------------------------------------------------------------
    def rebuild(self):
        """Neighbour rebuild on the device (wetdem.engine.rebuild without the re-sort). Returns a status
        of wetdem.engine (OK, LOST_CONTACT)."""
        sim, P, n, nb = self.sim, self.P, self.n, self.nb
        params = sim.params
        friction = sim.friction
        if self.sector:
            self._zero(self.ints, 1)
            wall_xi = None if self.walls is None else self.walls.xi
            K.wrap_sector[nb, TPB](P.pos, P.vel, P.omega, wall_xi, self.periodic, self.wrap, self.ints)
            if self._read_int():
                NL = self.NL
                K.turn_history[nb, TPB](NL.start, NL.j, NL.image, NL.xi, self.periodic.rotation, self.wrap, friction)
        elif self.periodic is not None:
            K.wrap_box[nb, TPB](P.pos, self.periodic)
        grid = self.grid
        K.block_extent[nb, TPB](P.pos, self.partial)
        K.layout_grid[1, 1](self.partial, nb, params[engine.CELL], self.periodic, grid, self.ints)
        n_cells = self._read_int()
        self._zero(grid.cell_start, n_cells + 1)
        K.count_cells[nb, TPB](P.pos, grid)
        self._scan(grid.cell_start, n_cells + 1)
        self._zero(self.cursor, n_cells)
        K.fill_cells[nb, TPB](grid, self.cursor)
        K.sort_segments[blocks(n_cells), TPB](grid.cell_start, n_cells, grid.items)
        reach = params[engine.REACH]
        NS = self.NS
        self._zero(NS.start, 1)
        K.count_pairs[nb, TPB](P.pos, P.radius, P.carrier, reach, grid, self.periodic, self.seam_cut, self.ca, self.sa,
                               NS.j, NS.image, NS.start)
        self._scan(NS.start, n + 1)
        n_pairs = int(NS.start[n:n + 1].copy_to_host()[0])
        if n_pairs > self.capacity:
            self._grow(n_pairs)
            NS = self.NS
        K.fill_pairs[nb, TPB](P.pos, P.radius, P.carrier, reach, grid, self.periodic, self.seam_cut, self.ca, self.sa,
                              NS.start, NS.j, NS.image)
        K.clear_history[blocks(n_pairs), TPB](n_pairs, NS, friction, self.wet)
        self._zero(self.ints, 1)
        rotation = self.periodic.rotation if self.sector else None
        K.carry_history[nb, TPB](self.NL, NS, grid.new_of_old, friction, rotation, self.wet, self.ints)
        lost = self._read_int()
        self.NL, self.NS = NS, self.NL
        self._reverse_index(n_pairs)
        if self.walls is not None:
            K.record_walls[1, 1](self.walls, reach)
        K.mark_build[nb, TPB](P.pos, P.pos_at_build, P.radius, P.inv_mass, self.walls, reach)
        sim.counters[engine.BUILDS] += 1
        if lost:
            sim.counters[engine.LOST] += lost
            return engine.LOST_CONTACT
        return engine.OK

    def _grow(self, needed):
        """Larger pair arrays: the old list's pairs and history kept, the new list's offsets (just counted)
        kept."""
        old, counted = self.NL, self.NS.start
        m = self.capacity
        self._allocate_pairs(int(needed * 1.3) + 64)
        self.NL.start.copy_to_device(old.start)
        for name in _PAIR_STATE:
            src = getattr(old, name)
            if src.shape[0]:
                getattr(self.NL, name)[:m].copy_to_device(src)
        self.NS.start.copy_to_device(counted)

    def _reverse_index(self, n_pairs):
        n, NL = self.n, self.NL
        self._zero(NL.rev_start, n + 1)
        K.count_reverse[blocks(n_pairs), TPB](NL.j, n_pairs, NL.rev_start)
        self._scan(NL.rev_start, n + 1)
        self._zero(self.cursor, n)
        K.fill_reverse[blocks(n_pairs), TPB](NL.j, n_pairs, NL.rev_start, self.cursor, NL.rev_k)
        K.sort_segments[self.nb, TPB](NL.rev_start, n, NL.rev_k)

    def forces(self):
        """The force pass: pair slots (with the bridges' viscous forces), the particles' gather, their wall
        contacts (and wall bridges' viscous forces); wet, then the event pass."""
        sim, P, NL, nb = self.sim, self.P, self.NL, self.nb
        params = sim.params
        dt = params[engine.DT]
        tension = params[engine.TENSION] != 0.0
        shift = None if self.periodic is None else self.periodic.shift
        rot = None if self.periodic is None else self.periodic.rotation
        fi, ti, fj, tj = self.slots
        L = self.liquid
        wet = (NL.bridge, NL.event, self.flagged, L.lpar, L.lint) if self.wet else (None,) * 5
        K.pair_forces[nb, TPB](P.pos, P.vel, P.omega, P.radius, P.species, NL.start, NL.j, NL.image, NL.touch, NL.xi,
                               self.T, dt, tension, sim.friction, shift, rot, fi, ti, fj, tj, *wet)
        if self.viscous:
            K.viscous_slots[nb, TPB](P.pos, P.vel, P.omega, P.radius, NL.start, NL.j, NL.image, NL.bridge, NL.event,
                                     shift, rot, L.lpar, L.lint, fi, ti, fj, tj)
        K.gather_forces[nb, TPB](NL.start, NL.rev_start, NL.rev_k, fi, ti, fj, tj, self.force, self.torque)
        if self.wet:
            self._zero(self.wall_events, 1)
        if self.walls is not None:
            wall_wet = (L.wall_bridge, L.wall_event, L.wall_liquid, L.lpar, L.lint) if self.wet else (None,) * 5
            K.wall_forces[nb, TPB](P.pos, P.vel, P.omega, P.radius, P.species, self.walls, self.T, self.force,
                                   self.torque, dt, tension, sim.friction, *wall_wet, self.wall_events)
            if self.viscous and sim.liquid.wall_bridge.shape[1] > 0:
                K.viscous_walls[nb, TPB](P.pos, P.vel, P.omega, P.radius, self.walls, L.wall_bridge, L.wall_event,
                                         L.lpar, L.lint, self.force, self.torque)
        if self.wet:
            self._zero(self.offsets, 1)
            K.count_flagged[nb, TPB](NL.start, self.flagged, self.offsets)
            self._scan(self.offsets, self.n + 1)
            K.list_flagged[nb, TPB](NL.start, self.flagged, self.offsets, self.pairs)
            K.apply_liquid_events[1, 1](P, self.F, NL, self.periodic, L, self.pairs, self.offsets, self.wall_events)

    def kick(self, halves, drift):
        sim, P = self.sim, self.P
        params = sim.params
        dt = params[engine.DT]
        K.kick[self.nb, TPB](P.pos, P.vel, P.omega, P.pos_at_build, P.inv_mass, P.inv_inertia, P.carrier, self.walls,
                             self.force, self.torque, halves, drift, params[engine.ROTATE] != 0.0, 0.5 * dt, dt,
                             params[engine.GX], params[engine.GY], params[engine.GZ], self.block_largest)

    def moved(self):
        K.moved_since_build[1, 1](self.block_largest, self.nb, self.walls, self.sim.params[engine.DT], self.displacement)
        return float(self.displacement.copy_to_host()[0])

    # ---- what the Simulation calls ---------------------------------------------------------------------
    def prime(self, evaluate):
        """wetdem.engine.prime on the device: the first build and (with ``evaluate``) the forces."""
        self.upload()
        status = self.rebuild()
        if status == engine.OK and evaluate:
            self.forces()
        self.download()
        return status

    def advance(self, n_steps):
        """wetdem.engine.run_chunk on the device. Returns (steps completed, status)."""
        sim = self.sim
        self.upload()
        half_skin = 0.5 * sim.params[engine.SKIN]
        for step in range(n_steps):
            if step == 0:
                self.kick(1, True)
            if self.moved() > half_skin:
                status = self.rebuild()
                if status != engine.OK:
                    self.download()
                    return step, status
            self.forces()
            if self.evaporating:
                K.evaporate_step[1, 1](self.NL, self.liquid, sim.params[engine.DT])
            if step + 1 < n_steps:
                self.kick(2, True)
            else:
                self.kick(1, False)
            sim.counters[engine.STEPS] += 1
        self.download()
        return n_steps, engine.OK
