"""Where a time step goes: neighbour build, force pass, event pass, integration, field accumulation.

A Python replica of ``engine.run_chunk`` calls the same compiled kernels one by one on the settled
benchmark packing (``wetdem bench``) and times each with ``perf_counter``; the replica's total is checked
against ``run_chunk`` itself on the same steps (the difference is the per-call dispatch, a few µs).
Then the force pass is set against the machine: bytes it streams per pair and per particle, measured
memory bandwidth (a STREAM-like triad, compiled) and clock.

    PYTHONPATH=. python studies/benchmarks/profile_step.py --n 20000 --liquid none,fixed,migration

Rows go to ``studies/benchmarks/profile.jsonl``; a markdown table is printed. With ``--scene`` it profiles a
scene from a settled state instead, the force pass split into its parts per chunk (pair loop, deferred
bridge pass, walls), each part called on its own on the states of successive steps, and the neighbour
build with its near-wall marks and sector wrap:

    PYTHONPATH=. python studies/benchmarks/profile_step.py --scene models/split-bottom.toml \
        --start /tmp/wetdem-tts-split-bottom.toml-41503.npz --threads 1,2   # time_to_science.py's state
"""
import argparse
import json
import os
import platform
import time

import numpy as np
from numba import njit, prange, set_num_threads

from wetdem import engine, pair_loop
from wetdem.bench import bench_scene, settled_packing
from wetdem.liquid import liquid_arrays
from wetdem.state import periodic_arrays

HERE = os.path.dirname(os.path.abspath(__file__))


@njit(cache=True, parallel=True)
def _triad(a, b, c, s):
    """a = b + s c (STREAM triad: 24 bytes moved per element)."""
    for i in prange(a.shape[0]):
        a[i] = b[i] + s * c[i]


def memory_bandwidth(threads, n=40_000_000, repeats=5):
    """Best triad bandwidth [bytes/s] over ``repeats`` on arrays far larger than the caches."""
    set_num_threads(threads)
    a, b, c = np.zeros(n), np.ones(n), np.full(n, 2.0)
    _triad(a, b, c, 3.0)
    best = min(_timed(lambda: _triad(a, b, c, 3.0)) for _ in range(repeats))
    return 24.0 * n / best


def _timed(call):
    t = time.perf_counter()
    call()
    return time.perf_counter() - t


def clock_hz():
    """Nominal clock of core 0 from /proc/cpuinfo [Hz] (0 where unknown)."""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("cpu MHz"):
                    return float(line.split(":")[1]) * 1e6
    except OSError:
        pass
    return 0.0


def replica_steps(sim, n_steps, fields=None):
    """Advance ``n_steps`` by the kernels of ``engine.run_chunk`` one at a time; seconds per phase."""
    P, F, NL, NS, grid, S, T = sim.P, sim.F, sim.NL, sim.NS, sim.grid, sim.scratch, sim.tables
    params, counters, disp, walls = sim.params, sim.counters, sim.max_disp2, sim.walls
    periodic, liquid = sim.periodic, sim.liquid
    half_skin = 0.5 * params[engine.SKIN]
    spent = dict(kick_drift=0.0, build=0.0, force=0.0, event=0.0, kick=0.0, fields=0.0)
    builds = events = 0
    for _ in range(n_steps):
        t0 = time.perf_counter()
        engine.kick(P, F, params, 1, True, disp, walls)
        moved = np.sqrt(disp.max())
        if walls is not None:
            moved += engine.move_walls(walls, params[engine.DT])
        t1 = time.perf_counter()
        spent["kick_drift"] += t1 - t0
        if moved > half_skin:
            status = engine.rebuild(P, F, NL, NS, grid, S, params, counters, walls, periodic, liquid)
            if status != engine.OK:
                raise RuntimeError(f"rebuild status {status}: run the warm-up with sim.advance first")
            builds += 1
            t2 = time.perf_counter()
            spent["build"] += t2 - t1
            t1 = t2
        engine.force_pass(P, F, NL, T, params, walls, periodic, liquid)
        t2 = time.perf_counter()
        spent["force"] += t2 - t1
        if liquid is not None and liquid.counts.sum() > 0:
            engine.event_pass(P.radius, NL, liquid, False)
            events += 1
            t3 = time.perf_counter()
            spent["event"] += t3 - t2
            t2 = t3
        engine.kick(P, F, params, 1, False, disp, walls)
        t3 = time.perf_counter()
        spent["kick"] += t3 - t2
        counters[engine.STEPS] += 1
        if fields is not None and sim.step_count % fields.interval_steps == 0:
            fields.snapshot(sim)
            spent["fields"] += time.perf_counter() - t3
    return spent, builds, events


def stream_bytes(sim):
    """Bytes the force pass reads and writes: per listed pair (its list entries) and per particle (its
    state, the force and torque rows it writes, the kick's read of them)."""
    per_pair = 4 + 1 + 1                       # partner j (int32), image (int8), touch (uint8)
    if sim.friction:
        per_pair += 24                         # spring ξ (3 float64), read and written
    if sim.wet:
        per_pair += 8 + 1                      # bridge volume, event flag
    per_particle = 3 * 24 + 8 + 4              # pos, vel, omega, radius, species
    per_particle += 2 * 24 * 2                 # force and torque rows: zeroed, written; read by the kick
    return per_pair, per_particle


def profile(n, liquid, threads, steps, cache, with_fields):
    from wetdem.simulation import Simulation
    packing = settled_packing(n, cache)
    scene = bench_scene(n, start=packing, liquid=liquid)
    sim = Simulation(scene, threads=threads)
    sim.advance(200)
    fields = None
    if with_fields:
        from wetdem.fields import FieldRecorder
        fields = FieldRecorder(sim, steps * sim.dt)
    replica_steps(sim, 20)                     # compiles / loads the kernels called from Python
    spent, builds, events = replica_steps(sim, steps, fields)
    t_chunk = _timed(lambda: sim.advance(steps))
    n_pairs = int(sim.NL.start[-1])
    touching = int(sim.NL.touch[:n_pairs].sum())
    per_pair, per_particle = stream_bytes(sim)
    force_s = spent["force"] / steps
    bytes_step = per_pair * n_pairs + per_particle * n
    return dict(n=n, liquid=liquid, threads=threads, steps=steps, pairs=n_pairs, touching=touching,
                builds=builds, event_steps=events, replica_s=sum(spent.values()), run_chunk_s=t_chunk,
                **{f"{k}_s": v for k, v in spent.items()},
                force_ns_per_pair=1e9 * force_s / n_pairs, force_bytes_per_step=bytes_step,
                force_bytes_per_s=bytes_step / force_s, bytes_per_pair=per_pair, bytes_per_particle=per_particle)


def force_parts(sim, steps):
    """Seconds per step of the force pass's parts per chunk, [chunk][zero, pairs, bridges, walls], each part of
    ``engine.force_pass`` called on its own on the state of each of ``steps`` steps, which is then restored
    (the parts increment springs and flag events) before the real step advances it."""
    P, F, NL, T, params, walls = sim.P, sim.F, sim.NL, sim.tables, sim.params, sim.walls
    dt, tension, friction = params[engine.DT], params[engine.TENSION] != 0, params[engine.FRICTION] != 0
    n_chunks = F.bounds.shape[0] - 1
    spent = np.zeros((n_chunks, 4))
    for _ in range(steps):
        shift, rot = periodic_arrays(sim.periodic)
        bridge, event, found, pending, lpar, lint, counts, wall_bridge, wall_event, wall_liquid = \
            liquid_arrays(NL, sim.liquid)
        changed = [NL.touch, NL.xi] + [a for a in (event, wall_event) if a is not None]
        if walls is not None:
            changed += [walls.touch, walls.xi]
        saved = [a.copy() for a in changed]
        for c in range(n_chunks):
            f, tq, i0, i1 = F.force[c], F.torque[c], F.bounds[c], F.bounds[c + 1]
            t0 = time.perf_counter()
            engine._zero_rows(f, F.rows[c, 0], F.rows[c, 1])
            engine._zero_rows(tq, F.rows[c, 0], F.rows[c, 1])
            t1 = time.perf_counter()
            listed = pair_loop.pair_range(i0, i1, P.pos, P.vel, P.omega, P.radius, P.species, NL.start, NL.j,
                                          NL.image, NL.touch, NL.xi, T, f, tq, dt, tension, friction, shift, rot,
                                          bridge, event, pending, lpar, lint, F.block[c], F.block_pairs[c])
            t2 = time.perf_counter()
            if sim.liquid is not None and listed > 0:
                engine._bridge_range(NL.start[i0], listed, pending, P.pos, P.radius, NL.j, NL.image, NL.touch, f,
                                     shift, rot, bridge, event, found, c, lpar, lint)
            t3 = time.perf_counter()
            if walls is not None:
                engine.wall_range(i0, i1, P.pos, P.vel, P.omega, P.radius, P.species, walls, T, f, tq, dt, tension,
                                  friction, wall_bridge, wall_event, wall_liquid, lpar, lint)
            t4 = time.perf_counter()
            spent[c] += (t1 - t0, t2 - t1, t3 - t2, t4 - t3)
        for a, b in zip(changed, saved):
            a[:] = b
        sim.advance(1)
    return spent / steps


def build_parts(sim, repeats=5):
    """Seconds of one neighbour build (``engine.rebuild``) on the current state, and of its near-wall marks
    and sector wrap alone (0 where the scene has none), medians of ``repeats``."""
    from wetdem.geometry.walls import mark_near_walls
    from wetdem.neighbors import wrap_sector
    P, walls, periodic, S = sim.P, sim.walls, sim.periodic, sim.scratch
    sector = periodic is not None and periodic.sector[0] > 0.0
    calls = {"build": lambda: engine.rebuild(P, sim.F, sim.NL, sim.NS, sim.grid, S, sim.params, sim.counters, walls,
                                             periodic, sim.liquid),
             "near": lambda: walls is not None and mark_near_walls(walls, P.pos, P.radius, P.inv_mass,
                                                                   sim.params[engine.REACH]),
             "wrap": lambda: sector and wrap_sector(P.pos, P.vel, P.omega, None if walls is None else walls.xi,
                                                    periodic, S.wrap)}
    out = {}
    for name, call in calls.items():
        call()
        out[name] = float(np.median([_timed(call) for _ in range(repeats)]))
    return out


def scene_profile(path, start, threads, steps):
    """The force pass's parts (``force_parts``) and the whole step of scene ``path`` from the settled state
    ``start``, printed per chunk."""
    from wetdem.scene import load_scene
    from wetdem.simulation import Simulation
    sim = Simulation(load_scene(path, {"particles.start": start, "particles.settle": False,
                                       "simulation.progress": False, "simulation.threads": threads}))
    sim.advance(100)
    force_parts(sim, 5)                        # compiles / loads the kernels called from Python
    parts = force_parts(sim, steps)
    t_chunk = _timed(lambda: sim.advance(steps)) / steps
    n_pairs = int(sim.NL.start[-1])
    print(f"{path}, {len(sim.particles)} particles, {threads} thread(s): {n_pairs} listed pairs, "
          f"{int(sim.NL.touch[:n_pairs].sum())} touching; step (run_chunk) {1e3 * t_chunk:.2f} ms")
    for c, (zero, pairs, bridges, walls) in enumerate(parts):
        print(f"  chunk {c}: zero {1e3 * zero:.2f} ms, pair loop {1e3 * pairs:.2f} ms, bridge pass "
              f"{1e3 * bridges:.2f} ms, walls {1e3 * walls:.2f} ms")
    build = build_parts(sim)
    print(f"  neighbour build {1e3 * build['build']:.1f} ms, of which near-wall marks {1e3 * build['near']:.2f} ms "
          f"and sector wrap {1e3 * build['wrap']:.2f} ms")


def table(rows, bandwidth):
    head = ("| N | liquid | thr | build | force | event | kick+drift | kick | fields | replica vs run_chunk | "
            "force ns/pair | force GB/s (of triad) | builds / event steps |")
    lines = [head, "|" + "---|" * 13]
    for r in rows:
        total = r["replica_s"]
        share = {k: 100 * r[f"{k}_s"] / total for k in ("build", "force", "event", "kick_drift", "kick", "fields")}
        bw = bandwidth[r["threads"]]
        lines.append(f"| {r['n']} | {r['liquid']} | {r['threads']} | {share['build']:.0f} % | {share['force']:.0f} % | "
                     f"{share['event']:.0f} % | {share['kick_drift']:.0f} % | {share['kick']:.0f} % | "
                     f"{share['fields']:.0f} % | {total / r['run_chunk_s']:.2f} | {r['force_ns_per_pair']:.1f} | "
                     f"{r['force_bytes_per_s'] / 1e9:.2f} ({100 * r['force_bytes_per_s'] / bw:.0f} %) | "
                     f"{r['builds']} / {r['event_steps']} of {r['steps']} |")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", default="20000", help="packing sizes, comma separated")
    ap.add_argument("--liquid", default="none,fixed,migration", help="none, fixed, migration (comma separated)")
    ap.add_argument("--threads", default="1", help="thread counts, comma separated")
    ap.add_argument("--steps", type=int, default=0, help="steps per profile (default: 2e7 particle-steps)")
    ap.add_argument("--fields", action="store_true", help="also accumulate fields at the default cadence")
    ap.add_argument("--cache", default=os.path.join(HERE, "out"))
    ap.add_argument("--jsonl", default=os.path.join(HERE, "profile.jsonl"))
    ap.add_argument("--scene", help="profile this scene's force pass by parts instead of the benchmark packings")
    ap.add_argument("--start", help="with --scene: its settled state (.npz)")
    args = ap.parse_args()
    threads = [int(t) for t in args.threads.split(",")]
    if args.scene:
        if not args.start:
            ap.error("--scene needs --start (a settled state of the scene)")
        for th in threads:
            set_num_threads(th)
            scene_profile(args.scene, args.start, th, args.steps or 50)
        return
    bandwidth = {t: memory_bandwidth(t) for t in threads}
    machine = dict(machine=platform.processor() or platform.machine(), clock_hz=clock_hz(),
                   triad_bytes_per_s={str(t): b for t, b in bandwidth.items()})
    print(json.dumps(machine))
    rows = []
    for n in [int(s) for s in args.n.split(",")]:
        steps = args.steps or max(100, int(2e7 / n))
        for th in threads:
            set_num_threads(th)
            for liquid in args.liquid.split(","):
                row = dict(profile(n, liquid, th, steps, args.cache, args.fields), **machine)
                rows.append(row)
                print(json.dumps(row), flush=True)
                with open(args.jsonl, "a") as fh:
                    fh.write(json.dumps(row) + "\n")
    print(table(rows, bandwidth))
    print("triad bandwidth: " + ", ".join(f"{t} thread(s) {b / 1e9:.1f} GB/s" for t, b in bandwidth.items())
          + f"; clock {machine['clock_hz'] / 1e9:.2f} GHz")


if __name__ == "__main__":
    main()
