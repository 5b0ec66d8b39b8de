"""Simulation: holds the state arrays, runs compiled chunks of steps, calls observers between chunks."""
from __future__ import annotations

import math
import time as _time

import numba
import numpy as np

from . import engine
from . import interrupt
from .errors import SceneError, SimulationError
from .generate import generate
from .geometry import split_bottom
from .geometry.walls import make_walls, wall_tables
from .neighbors import make_grid, make_scratch
from .io.state_file import load_state, restore_history
from .liquid import MIGRATION, MODE, largest_rupture_distance, make_liquid, pending_pairs
from .guard import finite_or_raise
from .scene import Scene, check_duration, load_scene, wall_liquids
from .species import pair_tables, shortest_contact_time
from .pair_loop import block_arrays
from .state import Forces, Particles, box_periodic, empty_neighbor_list, sector_periodic
from .threads import choose_threads


class ParticleView:
    """The particles in the user's numbering (copies; assigning a whole array writes it back)."""

    def __init__(self, sim):
        self._sim = sim

    def _user(self, stored):
        out = np.empty_like(stored)
        out[self._sim.P.ids] = stored
        return out

    def _store(self, name, values):
        arr = getattr(self._sim.P, name)
        values = np.asarray(values, float)
        if values.shape != arr.shape:
            raise ValueError(f"{name}: expected shape {arr.shape}, got {values.shape}")
        if not np.isfinite(values).all():
            raise ValueError(f"{name}: every value must be finite")
        arr[:] = values[self._sim.P.ids]

    def __len__(self):
        return self._sim.P.pos.shape[0]

    @property
    def positions(self):
        return self._user(self._sim.P.pos)

    @positions.setter
    def positions(self, values):
        self._store("pos", values)
        self._sim._prime()

    @property
    def velocities(self):
        return self._user(self._sim.P.vel)

    @velocities.setter
    def velocities(self, values):
        self._store("vel", values)

    @property
    def angular_velocities(self):
        return self._user(self._sim.P.omega)

    @angular_velocities.setter
    def angular_velocities(self, values):
        self._store("omega", values)

    @property
    def radii(self):
        return self._user(self._sim.P.radius)

    @property
    def masses(self):
        return self._user(1.0 / self._sim.P.inv_mass)

    @property
    def species(self):
        return self._user(self._sim.P.species)

    @property
    def carriers(self):
        """Wall whose motion each particle follows (−1: a free particle; else a fixed rough-wall particle)."""
        return self._user(self._sim.P.carrier)

    @property
    def forces(self):
        return self._user(self._sim.F.force.sum(axis=0))

    @property
    def torques(self):
        return self._user(self._sim.F.torque.sum(axis=0))

    @property
    def film_volumes(self):
        """Film volume on each particle [m³] (zeros in a dry or fixed-volume scene)."""
        if self._sim.liquid is None:
            return np.zeros(len(self))
        return self._user(self._sim.liquid.film)

    @film_volumes.setter
    def film_volumes(self, values):
        if not self._sim.migrating:
            raise ValueError("film_volumes: only a migration scene (liquid.mode = 'migration') has films")
        values = np.asarray(values, float)
        if values.shape != self._sim.liquid.film.shape or not np.all(values >= 0) or not np.isfinite(values).all():
            raise ValueError("film_volumes: need one non-negative volume [m³] per particle")
        self._sim.liquid.film[:] = values[self._sim.P.ids]


def _initial_particles(scene, species_index, state=None):
    """Centres, radii, velocities, angular velocities, species rows and carrier walls (−1: a free
    particle; else the wall a fixed rough-wall particle moves with) from the scene's [particles] (or from
    ``state``, a loaded checkpoint, which takes precedence)."""
    parts = scene["particles"]
    geo = scene["geometry"]
    history = state
    if state is None and parts["start"] is not None:
        import os
        history = load_state(os.path.join(scene.base_dir, parts["start"]))
    if history is not None:
        pos, radii = history["positions"], history["radii"]
        vel, omega = history["velocities"], history["angular_velocities"]
        names = [str(s) for s in history["species_names"]]
        for name in names:
            if name not in species_index:
                raise SceneError("particles.start", f"the saved state uses species '{name}' that this scene "
                                 "does not define", parts["start"])
        spc = np.array([species_index[names[k]] for k in history["species"]], np.int32)
        carrier = history["carrier"] if "carrier" in history else np.full(len(radii), -1, np.int32)
        return pos, radii, vel, omega, spc, carrier.astype(np.int32), history
    if parts["positions"] is not None:
        pos = np.array(parts["positions"], float)
        radii = np.array(parts["radii"], float)
        carrier = np.full(len(radii), -1, np.int32)
    elif geo["kind"] == "split-bottom":
        pos, radii, carrier = split_bottom.fill(parts, geo, scene["simulation"]["seed"])
    else:
        pos, radii = generate(parts, geo, scene["simulation"]["seed"])
        carrier = np.full(len(radii), -1, np.int32)
    n = len(radii)
    vel = np.array(parts["velocities"], float) if parts["velocities"] is not None else np.zeros((n, 3))
    omega = (np.array(parts["angular_velocities"], float) if parts["angular_velocities"] is not None
             else np.zeros((n, 3)))
    names = parts["species"]
    first = scene.species[0]["name"]
    if names is None or isinstance(names, str):
        spc = np.full(n, species_index[names or first], np.int32)
    else:
        spc = np.array([species_index[s] for s in names], np.int32)
    spc[carrier >= 0] = species_index[geo["wall_species"] or first]
    return pos, radii, vel, omega, spc, carrier, history


def _kinematic_mask(scene, carrier):
    """(N,) bool, user order: the particles of particles.kinematic (SceneError naming the key for an index
    beyond the particles or on a rough-wall particle, which its wall moves)."""
    mask = np.zeros(len(carrier), bool)
    indices = scene["particles"]["kinematic"] or []
    for i in indices:
        if i >= len(carrier):
            raise SceneError("particles.kinematic", f"indices must lie in 0..{len(carrier) - 1} (the scene has "
                             f"{len(carrier)} particles)", i)
        if carrier[i] >= 0:
            raise SceneError("particles.kinematic", "names a rough-wall particle, which moves with its wall", i)
    mask[indices] = True
    return mask


def settle_note(sim):
    """One line on a settling that did not reach its threshold (empty when it did or there was none)."""
    if sim.settled is not False:
        return ""
    moving = max(1, int((sim.P.inv_mass > 0.0).sum()))
    return (f"particles.settle_max_time: settling stopped at t = {sim.time:.6g} s with the kinetic energy per "
            f"particle at {sim.settled_kinetic_energy / moving:.3g} J, still above particles.settle_kinetic_energy "
            f"= {sim.settle_threshold:.3g} J (not settled)")


def _build_phase(scene, restart):
    """The name and the detail of the phase that makes the particles."""
    parts, geo = scene["particles"], scene["geometry"]
    if restart is not None:
        return "restoring", "the checkpoint"
    if parts["start"] is not None:
        return "loading", f"the start state {parts['start']}"
    if parts["positions"] is not None:
        return "building", f"{len(parts['positions'])} particles"
    where = "the split-bottom cell" if geo["kind"] == "split-bottom" else "the region"
    return "filling", f"{parts['count']} particles into {where}"


def _settle_progress(sim, max_time, threshold, n_moving):
    from .progress import SettleProgress
    return SettleProgress(sim._reporter(), max_time, threshold, n_moving, sim.time)


class Simulation:
    """A DEM run of one scene. ``sim.run(duration)`` advances it; ``sim.particles`` shows the state.
    ``restart``: a checkpoint (path or ``wetdem.io.checkpoint.load_checkpoint``) of a run of this scene,
    which the new simulation continues bit for bit (no generation, no settling). ``progress``: report the
    phases (filling, compiling kernels, settling, running) on stderr; default simulation.progress."""

    def __init__(self, scene, threads=None, restart=None, progress=None):
        self.scene = scene if isinstance(scene, Scene) else load_scene(scene)
        sim_t = self.scene["simulation"]
        if sim_t["device"] == "cuda":
            from .cuda import check_device
            check_device()
        self.progress = bool(sim_t["progress"] if progress is None else progress)
        report = self._reporter()
        threads = threads if threads is not None else sim_t["threads"]
        if restart is not None and not isinstance(restart, dict):   # a checkpoint file's path
            from .io.checkpoint import load_checkpoint
            restart = load_checkpoint(restart)
        self._requested_threads = threads
        self.species_names = [s["name"] for s in self.scene.species]
        species_index = {name: k for k, name in enumerate(self.species_names)}
        self.tables = pair_tables(self.scene.species)
        with report.step(*_build_phase(self.scene, restart)):
            pos, radii, vel, omega, spc, carrier, history = _initial_particles(self.scene, species_index, restart)
        density = np.array([s["density"] for s in self.scene.species])[spc]
        mass = density * 4.0 / 3.0 * math.pi * radii ** 3
        n = len(radii)
        free = (carrier < 0) & ~_kinematic_mask(self.scene, carrier)
        self.threads = choose_threads(self._requested_threads, n)
        numba.set_num_threads(self.threads)
        self.P = Particles(pos=np.ascontiguousarray(pos), vel=np.ascontiguousarray(vel),
                           omega=np.ascontiguousarray(omega), radius=radii.copy(), inv_mass=np.where(free, 1.0 / mass, 0.0),
                           inv_inertia=np.where(free, 1.0 / (0.4 * mass * radii ** 2), 0.0), species=spc,
                           ids=np.arange(n, dtype=np.int64), carrier=carrier.copy(), pos_at_build=pos.copy())
        self.wall_list = wall_tables(self.scene)
        self.walls = make_walls(self.wall_list, species_index, n) if self.wall_list else None
        self.periodic = self._periodic()
        geo = self.scene["geometry"]
        self.cell_angular_velocity = split_bottom.angular_velocity(geo) if geo["kind"] == "split-bottom" else 0.0
        self.shift = None if self.periodic is None else self.periodic.shift
        self.rot = None if self.periodic is None else self.periodic.rotation
        wall_species = [species_index[w["species"]] for w in self.wall_list]
        # of the material (also for normal = none), particle pairs and particle-wall contacts
        self.contact_time = shortest_contact_time(self.tables, spc, mass, wall_species)
        dt = sim_t["dt"]
        self.dt = self.contact_time / sim_t["steps_per_contact"] if dt == "auto" else dt
        if self.dt > self.contact_time / 5.0:
            raise SceneError("simulation.dt", f"must be below t_c/5 = {self.contact_time / 5:.6g} s for a stable "
                             "contact integration", self.dt)
        self.friction = self._friction_on()
        if self.scene["contact"]["normal"] == "none":
            self.tables = self.tables._replace(kn=0.0 * self.tables.kn, gn=0.0 * self.tables.gn)
        skin = sim_t["skin"]
        self.skin = 0.2 * float(np.mean(radii)) if skin == "auto" else skin
        # how far beyond touching a pair interacts [m]: the longest a bridge can stretch (0 when dry)
        self.interaction_range = largest_rupture_distance(self.scene, radii, wall_liquids(self.scene)[1])
        reach = self.skin + self.interaction_range
        cell = 2.0 * radii.max() + reach
        self._check_periodic_box(cell)
        if geo["kind"] == "split-bottom":
            split_bottom.check_sector_width(geo, cell, float(radii.min()))
        g = sim_t["gravity"]
        self.params = np.zeros(engine.N_PARAMS)
        self.params[[engine.DT, engine.GX, engine.GY, engine.GZ]] = [self.dt, g[0], g[1], g[2]]
        self.params[engine.SKIN] = self.skin
        self.params[engine.REACH] = reach
        self.params[engine.CELL] = cell
        self.params[engine.TENSION] = float(self._normal_tension())
        self.params[engine.FRICTION] = float(self.friction)
        # spins are integrated where a torque can act: friction, or the viscous force of a bridge
        self.params[engine.ROTATE] = float(self.friction or self._viscous())
        self.params[engine.SORT_INTERVAL] = sim_t["sort_interval"]
        self.counters = np.zeros(engine.N_COUNTERS, np.int64)
        chunks = self.threads
        self.F = Forces(np.zeros((chunks, n, 3)), np.zeros((chunks, n, 3)), np.zeros(chunks + 1, np.int64),
                        np.zeros((chunks, 2), np.int64), *block_arrays(chunks))
        self.F.bounds[-1] = n
        self.F.rows[:, 1] = n
        self.max_disp2 = np.zeros(chunks)
        self.grid = make_grid(n, max(4 * n, 64) + self._periodic_cells(cell))
        self.scratch = make_scratch(n, len(self.wall_list), chunks)
        self.liquid = make_liquid(self.scene, radii, carrier, chunks, wall_liquids(self.scene))
        self.wet = self.liquid is not None
        self.pair_lists(8 * n + 64)
        self._warn_validity(radii)
        self.step_count = 0
        self.start_time = 0.0
        self.settled = None            # after settle(): whether the kinetic energy fell below its threshold
        self.device_engine = None
        if sim_t["device"] == "cuda":
            from .cuda import device_engine
            self.device_engine = device_engine(self)
        else:
            self._compile_kernels(report)
        if restart is not None:   # a checkpoint (wetdem.io.checkpoint): every engine array as it was saved
            from .io.checkpoint import restore_checkpoint
            restore_checkpoint(self, restart)
            return
        saved_forces = None
        if history is not None:
            restore_history(self, history)   # the saved history goes into the list before the first build
            if "forces" in history:
                saved_forces = (history["forces"], history["torques"])
        self._prime(saved_forces)
        if history is not None and self.wet and str(history.get("liquid_mode", "none")) == "none":
            self._wet_existing_contacts()
        if self.scene["particles"]["settle"]:
            self.settle()

    # ---- set-up helpers -------------------------------------------------------------------------
    def _reporter(self, progress=None):
        from .progress import Reporter
        return Reporter(self.progress if progress is None else progress)

    def _compile_kernels(self, report):
        """Compile the step and the set-up kernel for this scene's argument types (or load them from
        numba's cache) as a phase of its own, before any work is timed; nothing when this process has
        them already (or when numba's JIT is off, NUMBA_DISABLE_JIT=1, as for the simulator tests)."""
        if numba.config.DISABLE_JIT:
            return
        run_args = (1, False, self.P, self.F, self.NL, self.NS, self.grid, self.scratch, self.tables, self.params,
                    self.counters, self.max_disp2, self.walls, self.periodic, self.liquid)
        prime_args = (self.P, self.F, self.NL, self.NS, self.grid, self.scratch, self.tables, self.params,
                      self.counters, self.walls, self.periodic, self.liquid, True)
        todo = []
        for kernel, args in ((engine.prime, prime_args), (engine.run_chunk, run_args)):
            sig = tuple(numba.typeof(a) for a in args)
            if sig not in kernel.overloads:
                todo.append((kernel, sig))
        if todo:
            with report.step("compiling kernels (first run only; cached afterwards)"):
                for kernel, sig in todo:
                    kernel.compile(sig)

    def _friction_on(self):
        choice = self.scene["contact"]["tangential"]
        if choice == "none":
            return False
        if choice == "coulomb":
            return True
        return bool(np.any(self.tables.mu > 0.0))

    def _viscous(self):
        """Whether the bridges have viscous forces (a wet scene with liquid.viscosity > 0)."""
        table = self.scene["liquid"]
        return table["mode"] != "none" and table["viscosity"] > 0.0

    def _normal_tension(self):
        choice = self.scene["contact"]["normal_tension"]
        if choice != "auto":
            return choice
        if self.scene["liquid"]["mode"] == "none":
            return True
        from .dialects import get_dialect
        return get_dialect(self.scene["liquid"]["dialect"]).normal_tension

    def _warn_validity(self, radii):
        """Warn once when the scene's bridges leave the force law's published validity range."""
        table = self.scene["liquid"]
        if not self.wet:
            return
        import warnings
        from .capillary import validity_warnings
        volume = table["bridge_volume"] if table["mode"] == "fixed" else table["max_bridge_volume"]
        if volume:
            for text in validity_warnings(table["model"], volume, float(np.min(radii)), table["contact_angle_deg"]):
                warnings.warn(f"liquid.model: {text}", stacklevel=3)

    def _periodic(self):
        geo = self.scene["geometry"]
        if geo["kind"] == "split-bottom":
            alpha = split_bottom.sector_angle(geo)
            return None if alpha is None else sector_periodic(alpha)
        if geo["kind"] != "box" or not any(geo["periodic"]):
            return None
        lower = np.array(geo["lower"], float)
        length = np.array(geo["upper"], float) - lower
        return box_periodic(lower, length, geo["periodic"])

    def _check_periodic_box(self, cell):
        if self.periodic is None:
            return
        for a in range(3):
            if self.periodic.mask[a] and self.periodic.length[a] < 3.0 * cell:
                raise SceneError(f"geometry.upper[{a}]", f"a periodic box edge must be at least 3 neighbour cells "
                                 f"({3 * cell:.3g} m)", float(self.periodic.lower[a] + self.periodic.length[a]))

    def _periodic_cells(self, cell):
        if self.periodic is None:
            return 0
        return int(np.prod([self.periodic.length[a] / cell if self.periodic.mask[a] else 1 for a in range(3)]))

    def _wet_existing_contacts(self):
        """A wet run started from a dry state: every contact that already touches forms its bridge now,
        by the scene's formation rule, as if it had just touched."""
        from .bridge_law import close_events
        from .liquid import FORM, event_pass
        n_pairs = self.NL.start[-1]
        touching = self.NL.touch[:n_pairs] == 1
        self.NL.event[:n_pairs][touching] = FORM
        pairs, n_flagged = event_pass(self.P.radius, self.NL, self.liquid, True)
        close_events(self.P, self.F, self.NL, self.periodic, self.liquid, pairs, n_flagged)

    def pair_lists(self, capacity):
        """Empty neighbour lists NL and NS of ``capacity`` pairs, and the force pass's per-pair scratch
        (``Liquid.pending``) of the same length: every array indexed by pair has the lists' capacity."""
        n = len(self.P.radius)
        self.NL = empty_neighbor_list(n, capacity, self.friction, self.wet)
        self.NS = empty_neighbor_list(n, capacity, self.friction, self.wet)
        if self.wet:
            self.liquid = self.liquid._replace(pending=pending_pairs(capacity))

    def _grow(self, needed):
        capacity = int(needed * 1.3) + 64
        lists = self.NL, self.NS
        self.pair_lists(capacity)
        for old, new in zip(lists, (self.NL, self.NS)):
            m = min(len(old.j), capacity)
            new.start[:] = old.start
            new.j[:m], new.image[:m], new.touch[:m] = old.j[:m], old.image[:m], old.touch[:m]
            if self.friction:
                new.xi[:m] = old.xi[:m]
            if self.wet:
                new.bridge[:m], new.share[:m], new.event[:m] = old.bridge[:m], old.share[:m], old.event[:m]
                new.rev_start[:] = old.rev_start
                new.rev_k[:m] = old.rev_k[:m]

    def _check_status(self, status):
        if status == engine.GROW_PAIRS:
            self._grow(self.counters[engine.NEEDED_PAIRS])
            return True
        if status == engine.LOST_CONTACT:
            raise SimulationError(f"{self.counters[engine.LOST]} touching or bridged pairs were missing after a "
                                  f"neighbour rebuild at t = {self.time:.6g} s: particles moved farther in one step "
                                  f"than the skin allows — the run has most likely gone unstable (dt = {self.dt:.3g} s, "
                                  f"t_c = {self.contact_time:.3g} s); stopping rather than lose a contact or its liquid")
        return False

    def _prime(self, saved_forces=None):
        """Neighbour build and forces before the first step (forces of a saved state are taken as they
        were, so that a restart continues the same trajectory)."""
        evaluate = saved_forces is None
        while self._check_status(self.device_engine.prime(evaluate) if self.device_engine is not None else
                                 engine.prime(self.P, self.F, self.NL, self.NS, self.grid, self.scratch, self.tables,
                                              self.params, self.counters, self.walls, self.periodic, self.liquid,
                                              evaluate)):
            pass
        if saved_forces is not None:
            engine.set_forces(self.F, saved_forces[0][self.P.ids], saved_forces[1][self.P.ids])

    # ---- running ---------------------------------------------------------------------------------
    @property
    def time(self):
        """Simulated time [s]."""
        return self.start_time + self.step_count * self.dt

    @property
    def particles(self):
        return ParticleView(self)

    def advance(self, n_steps):
        """Advance exactly ``n_steps`` steps in one compiled call (grows the list if it must)."""
        pending = False
        while n_steps > 0:
            if self.device_engine is not None:
                done, status = self.device_engine.advance(n_steps)
            else:
                done, status = engine.run_chunk(n_steps, pending, self.P, self.F, self.NL, self.NS, self.grid,
                                                self.scratch, self.tables, self.params, self.counters,
                                                self.max_disp2, self.walls, self.periodic, self.liquid)
            self.step_count += done
            n_steps -= done
            pending = self._check_status(status)
            if not pending and status != engine.OK:
                break
        finite_or_raise(self)

    @interrupt.deferred()       # wetdem run's signals: acted on at check() below (wetdem.interrupt)
    def run(self, duration=None, observers=(), progress=None):
        """Run for ``duration`` seconds (default: the scene's simulation.duration); each observer is
        called as ``observer(sim)`` at the start, at every output interval and at the end — or, when it has
        an attribute ``interval_steps``, at the start, at every multiple of that many steps and at the end
        (chunks stop there too; wetdem.fields.FieldRecorder, wetdem.io.vtk.VtkWriter)."""
        from .progress import Progress
        key = "simulation.duration" if duration is None else "duration"
        duration = self.scene["simulation"]["duration"] if duration is None else duration
        check_duration(key, duration, self.dt)
        total_steps = int(round(duration / self.dt))
        show = self.progress if progress is None else progress
        bar = Progress(total_steps, self.dt, len(self.particles), enabled=show,
                       name="shearing" if self.scene["geometry"]["kind"] == "split-bottom" else "running")
        out_every = max(1, int(round(self.scene["simulation"]["output_interval"] / self.dt)))
        chunk, done = min(out_every, 50), 0
        every = [max(1, int(getattr(obs, "interval_steps", 0) or out_every)) for obs in observers]
        stops = sorted(set(every) | {out_every})
        for obs in observers:
            obs(self)
        while done < total_steps:
            interrupt.check()     # every observer has seen the last step: a safe point to stop
            n = min(chunk, total_steps - done, min(c - self.step_count % c for c in stops))
            t0 = _time.perf_counter()
            self.advance(n)
            elapsed = _time.perf_counter() - t0
            done += n
            if elapsed < 0.1:
                chunk = min(chunk * 2, 1_000_000)
            elif elapsed > 0.5 and chunk > 1:
                chunk = max(1, chunk // 2)
            for obs, c in zip(observers, every):
                if self.step_count % c == 0 or done == total_steps:
                    obs(self)
            bar.update(done)
        bar.close()

    def settle(self):
        """Run until the mean kinetic energy per particle falls below particles.settle_kinetic_energy
        (auto: 1e-6 m g d of the mean particle) or particles.settle_max_time has passed. The walls and the
        kinematic particles stand still while the particles settle (a shear cell is filled at rest)."""
        held = self.kinematic_rows
        ids, vel, omega = self.P.ids[held], self.P.vel[held].copy(), self.P.omega[held].copy()
        self.P.vel[held] = 0.0
        self.P.omega[held] = 0.0
        walls = () if self.walls is None else (self.walls.spin, self.walls.velocity)
        moving = [w.copy() for w in walls]
        for w in walls:
            w[:] = 0.0
        try:
            self._settle()
        finally:
            for w, m in zip(walls, moving):
                w[:] = m
            rows = np.argsort(self.P.ids)[ids]       # the particles were re-sorted while settling
            self.P.vel[rows] = vel
            self.P.omega[rows] = omega

    def _settle(self):
        parts = self.scene["particles"]
        threshold = parts["settle_kinetic_energy"]
        moving = self.P.inv_mass > 0.0
        if threshold == "auto":
            g = np.linalg.norm(self.scene["simulation"]["gravity"]) or 9.81
            m = np.mean(1.0 / self.P.inv_mass[moving])
            threshold = 1e-6 * m * g * 2.0 * np.mean(self.P.radius[moving])
        t_end = self.time + parts["settle_max_time"]
        check = max(1, int(round(1e-3 / self.dt)))
        self.settled = False
        bar = _settle_progress(self, parts["settle_max_time"], threshold, moving.sum())
        while self.time < t_end:
            self.advance(check)
            bar.update_from(self)
            if self.kinetic_energy() / max(1, moving.sum()) < threshold and self.time > 20 * self.contact_time:
                self.settled = True
                break
        bar.close()
        self.settled_kinetic_energy = self.kinetic_energy()
        self.settle_threshold = float(threshold)
        self.step_count_settled = self.step_count
        if not self.settled:
            import warnings
            warnings.warn(settle_note(self), stacklevel=3)

    # ---- observables -----------------------------------------------------------------------------
    def kinetic_energy(self):
        """Translational plus rotational kinetic energy of the moving particles [J]."""
        moving = self.P.inv_mass > 0
        m = 1.0 / self.P.inv_mass[moving]
        inertia = 1.0 / self.P.inv_inertia[moving]
        return float(0.5 * np.sum(m * np.sum(self.P.vel[moving] ** 2, axis=1))
                     + 0.5 * np.sum(inertia * np.sum(self.P.omega[moving] ** 2, axis=1)))

    @property
    def neighbor_builds(self):
        """Neighbour-list builds so far (they also set when the particles are re-sorted)."""
        return int(self.counters[engine.BUILDS])

    @property
    def kinematic_rows(self):
        """(N,) bool in the stored order: the kinematic particles (particles.kinematic; zero inverse mass and no
        carrier wall)."""
        return (self.P.inv_mass == 0.0) & (self.P.carrier < 0)

    @property
    def migrating(self):
        """Whether the scene moves liquid between films and bridges (liquid.mode = 'migration')."""
        return self.liquid is not None and int(self.liquid.lint[MODE]) == MIGRATION

    def n_contacts(self):
        """Touching particle-particle pairs (particle-wall contacts not included)."""
        n_pairs = self.NL.start[-1]
        return int(self.NL.touch[:n_pairs].sum())

    def n_wall_contacts(self):
        return 0 if self.walls is None else int(self.walls.touch.sum())

    def n_bridges(self):
        """Capillary bridges (touching or stretched), particle-particle and particle-wall."""
        if not self.wet:
            return 0
        n_pairs = self.NL.start[-1]
        return int(np.count_nonzero(self.NL.bridge[:n_pairs] > 0.0)
                   + np.count_nonzero(self.liquid.wall_bridge > 0.0))

    def liquid_balance(self):
        """Liquid in films, in bridges (particle-particle and particle-wall), in the wall stores (film walls;
        reservoir walls: the net liquid they took, negative when they gave), evaporated since the start
        (liquid.evaporation_rate) and in total [m³]: the total is constant to round-off."""
        if not self.wet:
            return {"film": 0.0, "bridge": 0.0, "wall": 0.0, "evaporated": 0.0, "total": 0.0}
        film = float(self.liquid.film.sum())
        bridge = float(self.NL.bridge[:self.NL.start[-1]].sum() + self.liquid.wall_bridge.sum())
        wall = float(self.liquid.wall_store.sum())
        gone = float(self.liquid.evaporated[0])
        return {"film": film, "bridge": bridge, "wall": wall, "evaporated": gone, "total": film + bridge + wall + gone}

    def _pair_rows(self, selected):
        n_pairs = self.NL.start[-1]
        i = np.repeat(np.arange(len(self.NL.start) - 1), np.diff(self.NL.start))
        return np.stack([self.P.ids[i[selected]], self.P.ids[self.NL.j[:n_pairs][selected]]], axis=1)

    def contact_pairs(self):
        """(M, 2) user indices of the touching pairs and their tangential springs (M, 3) [m]."""
        n_pairs = self.NL.start[-1]
        touch = self.NL.touch[:n_pairs] == 1
        pairs = self._pair_rows(touch)
        xi = self.NL.xi[:n_pairs][touch] if self.friction else np.zeros((len(pairs), 3))
        return pairs, xi

    def history_pairs(self, with_images=False):
        """Every pair with history (touching or bridged): user indices (M, 2), touch flags, springs
        (M, 3) [m] in the first particle's frame, bridge volumes (M,) [m³] and the two shares (M, 2) [m³]
        (and with ``with_images`` the image code of the second particle as seen from the first)."""
        n_pairs = self.NL.start[-1]
        keep = self.NL.touch[:n_pairs] == 1
        if self.wet:
            keep |= self.NL.bridge[:n_pairs] > 0.0
        pairs = self._pair_rows(keep)
        m = len(pairs)
        xi = self.NL.xi[:n_pairs][keep] if self.friction else np.zeros((m, 3))
        bridge = self.NL.bridge[:n_pairs][keep] if self.wet else np.zeros(m)
        share = self.NL.share[:n_pairs][keep] if self.wet else np.zeros((m, 2))
        touch = self.NL.touch[:n_pairs][keep].copy()
        if with_images:
            return pairs, touch, xi, bridge, share, self.NL.image[:n_pairs][keep].copy()
        return pairs, touch, xi, bridge, share

    def bridges(self):
        """(M, 2) user indices of the bridged pairs and their volumes (M,) [m³]."""
        pairs, _, _, bridge, _ = self.history_pairs()
        keep = bridge > 0.0
        return pairs[keep], bridge[keep]

    def neighbor_pairs(self):
        """(M, 2) user indices of every pair in the Verlet list."""
        n_pairs = self.NL.start[-1]
        i = np.repeat(np.arange(len(self.NL.start) - 1), np.diff(self.NL.start))
        return np.stack([self.P.ids[i], self.P.ids[self.NL.j[:n_pairs]]], axis=1)
