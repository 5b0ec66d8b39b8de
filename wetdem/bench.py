"""``wetdem bench``: particle-steps/s on settled dry packings of the seed parameters.

The packing: N spheres (D = 2.2 mm ± 10 %) settled under gravity in a box periodic along x and y with flat
walls at the bottom and top, base about 0.66 N^(1/3) D wide. Settled packings are cached on disk and reused
(and handed to the peer codes, so that every code runs the very same scene). Throughput runs A B A B: for
each repeat every (N, threads) case runs once, so machine noise hits all cases alike; medians are reported.
"""
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

SEED_MATERIAL = dict(density=2000.0, stiffness_normal=110.0, stiffness_tangential=12.0, damping_normal=0.002,
                     damping_tangential=0.0005, friction=0.5)
DIAMETER = 2.2e-3


LIQUID = {
    "none": {"mode": "none"},
    # 20 nl per bridge (the wetting studies sweep V_b from 0 to 200 nl)
    "fixed": {"mode": "fixed", "bridge_volume": 2e-11},
    # about 10 nl of film per particle, bridges up to 40 nl
    "migration": {"mode": "migration", "water_content": 0.0018, "max_bridge_volume": 4e-11},
    # the same with the bridges' viscous forces (water: 1 mPa s)
    "migration-viscous": {"mode": "migration", "water_content": 0.0018, "max_bridge_volume": 4e-11,
                          "viscosity": 1e-3},
    # the two scenes as the peers run them (wetdem.peers): YADE's conventions for the fixed
    # bridges (ViscElCapMat), LIGGGHTS' easo/capillary/viscous (Soulie's law) for the migration
    "fixed-yade": {"mode": "fixed", "bridge_volume": 2e-11, "dialect": "yade"},
    "migration-liggghts": {"mode": "migration", "water_content": 0.0018, "max_bridge_volume": 4e-11,
                           "dialect": "liggghts", "model": "soulie"},
}

#: the scenes each peer code can run (LIQUID keys): LIGGGHTS' bridges always come from films, and the
#: Debian YADE has no liquid migration
PEER_SCENES = {"liggghts": ("none", "migration"), "yade": ("none", "fixed")}


def bench_scene(n, start=None, liquid="none"):
    """The benchmark scene for N particles (generated loose; or from a saved settled state), dry or with
    fixed-volume bridges or liquid migration (``liquid`` a key of LIQUID)."""
    width = 0.66 * n ** (1 / 3) * DIAMETER * 1.6
    height_loose = n * (math.pi / 6 * DIAMETER ** 3) / 0.30 / width ** 2
    scene = {
        "simulation": {"progress": False, "threads": 1, "sort_interval": 10, "steps_per_contact": 50.0},
        "material": dict(SEED_MATERIAL),
        "geometry": {"kind": "box", "lower": [0.0, 0.0, 0.0], "upper": [width, width, 1.3 * height_loose + 0.01],
                     "periodic": [True, True, False]},
        "particles": {"count": n, "radius_min": 0.45 * DIAMETER, "radius_max": 0.55 * DIAMETER,
                      "region": {"kind": "box", "lower": [0.0, 0.0, 0.0],
                                 "upper": [width, width, 1.2 * height_loose]}},
    }
    if start is not None:
        scene["particles"] = {"start": os.path.abspath(start)}
        with np.load(start) as packed:            # the packing's own box (a tiled packing is wider)
            if "box_lower" in packed.files:
                scene["geometry"].update(lower=packed["box_lower"].tolist(), upper=packed["box_upper"].tolist())
    scene["liquid"] = dict(LIQUID[liquid])
    return scene


TILE_BASE = 20_000   # packings larger than this are tiled copies of the settled 20 000 packing
SETTLED_RMS_SPEED = 0.01   # m/s: a packing counts as settled once its RMS speed is below this
SETTLE_CHECK = 0.05        # s of settling between two checks of the RMS speed
SETTLE_LONGEST = 3.0       # s: settling stops here even if the speed is still above SETTLED_RMS_SPEED


def rms_speed(velocities):
    """RMS particle speed sqrt(<|v|²>) [m/s]."""
    return float(np.sqrt(np.mean(np.sum(velocities * velocities, axis=1))))


def settled_packing(n, cache):
    """Path of a settled packing of N particles: made once (settled under gravity until its RMS speed is
    below SETTLED_RMS_SPEED), or for N = TILE_BASE k² tiled k × k from the settled TILE_BASE packing
    along the periodic x and y: the larger packings have the same height and local structure and differ
    only in width, so their cost per particle-step shows the code's scaling in N (a taller packing would
    also settle longer and creep more). A cached file without the record of its RMS speed
    (``settled_rms_speed``) is made again."""
    from .io.state_file import save_state
    from .simulation import Simulation
    os.makedirs(cache, exist_ok=True)
    path = os.path.join(cache, f"packing-{n}.npz")
    if os.path.exists(path):
        with np.load(path) as packed:
            if "settled_rms_speed" in packed.files:
                return path
    if n > TILE_BASE:
        k = math.isqrt(n // TILE_BASE)
        if k * k * TILE_BASE != n:
            raise ValueError(f"--sizes: {n} is above {TILE_BASE} but not {TILE_BASE} k^2 (the tiled sizes: "
                             f"{', '.join(str(TILE_BASE * m * m) for m in range(2, 9))})")
        tile_packing(settled_packing(TILE_BASE, cache), path, k)
        return path
    sim = Simulation(bench_scene(n), threads=2)
    check = int(round(SETTLE_CHECK / sim.dt))
    sim.advance(check)
    while rms_speed(sim.particles.velocities) > SETTLED_RMS_SPEED and sim.time < SETTLE_LONGEST:
        sim.advance(check)
    if rms_speed(sim.particles.velocities) > SETTLED_RMS_SPEED:
        import warnings
        warnings.warn(f"packing of {n}: RMS speed {rms_speed(sim.particles.velocities):.3g} m/s after "
                      f"{SETTLE_LONGEST} s of settling, above SETTLED_RMS_SPEED = {SETTLED_RMS_SPEED} m/s; "
                      f"kept as it is", stacklevel=2)
    save_state(path, sim)
    geo = sim.scene["geometry"]
    state = dict(np.load(path))
    state.update(box_lower=np.array(geo["lower"]), box_upper=np.array(geo["upper"]),
                 periodic=np.array(geo["periodic"]), settled_rms_speed=rms_speed(sim.particles.velocities),
                 settle_time=sim.time)
    np.savez(path, **state)
    return path


def tile_packing(source, path, k):
    """Write to ``path`` the packing ``source`` repeated k × k times along x and y (both periodic), with
    its contact history and saved forces: copy t = (t_x, t_y) of particle i is i + t m; a pair (i, j) whose
    partner lies in the image shifted by s box lengths joins copy t of i with copy t − s of j (mod k)."""
    with np.load(source) as packed:
        state = {name: packed[name] for name in packed.files}
    if not (state["periodic"][0] and state["periodic"][1]):
        raise ValueError(f"{source}: only a packing periodic along x and y can be tiled")
    m = len(state["radii"])
    lower, upper = state["box_lower"], state["box_upper"]
    length = upper - lower
    pairs = state["pairs"]
    d = state["positions"][pairs[:, 1], :2] - state["positions"][pairs[:, 0], :2]
    image = np.rint(d / length[:2]).astype(np.int64)       # partner's image offset in box lengths
    per_particle = [name for name, arr in state.items()
                    if arr.ndim and len(arr) == m and name != "positions" and not name.startswith("pair")]
    per_pair = [name for name in state if name.startswith("pair_") and name != "pair_image"]  # images change
    out = {name: [] for name in ["positions", "pairs"] + per_particle + per_pair}
    for tx in range(k):
        for ty in range(k):
            t = tx * k + ty
            out["positions"].append(state["positions"] + np.array([tx * length[0], ty * length[1], 0.0]))
            jx, jy = (tx - image[:, 0]) % k, (ty - image[:, 1]) % k
            out["pairs"].append(np.stack([pairs[:, 0] + t * m, pairs[:, 1] + (jx * k + jy) * m], axis=1))
            for name in per_particle + per_pair:
                out[name].append(state[name])
    tiled = {name: np.concatenate(parts) for name, parts in out.items()}
    tiled.update({name: arr for name, arr in state.items() if name not in tiled and name != "pair_image"})
    upper = upper.copy()
    upper[:2] = lower[:2] + k * length[:2]
    tiled["box_upper"] = upper
    np.savez(path, **tiled)


def _memory_bytes(sim):
    arrays = list(sim.P) + list(sim.F) + list(sim.NL) + list(sim.NS) + list(sim.grid) + list(sim.scratch)
    if sim.walls is not None:
        arrays += list(sim.walls)
    if sim.liquid is not None:
        arrays += list(sim.liquid)
    return sum(a.nbytes for a in arrays if isinstance(a, np.ndarray))


def measure(n, threads, steps, packing, liquid="none", device="cpu"):
    """Particle-steps/s of one timed run (after a warm-up of 200 steps) on ``device`` (simulation.device)."""
    import warnings

    import numba
    from .simulation import Simulation
    numba.set_num_threads(threads)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scene = bench_scene(n, start=packing, liquid=liquid)
        scene["simulation"]["device"] = device
        sim = Simulation(scene, threads=threads)
    sim.advance(200)
    builds = sim.neighbor_builds
    t0 = time.perf_counter()
    sim.advance(steps)
    elapsed = time.perf_counter() - t0
    return dict(code="wetdem" if liquid == "none" else f"wetdem-{liquid}", device=device, n=n, threads=threads,
                steps=steps,
                seconds=elapsed, bridges_per_particle=sim.n_bridges() / n,
                particle_steps_per_s=n * steps / elapsed, us_per_particle_step=elapsed / (n * steps) * 1e6,
                builds=sim.neighbor_builds - builds, contacts_per_particle=2 * sim.n_contacts() / n,
                bytes_per_particle=_memory_bytes(sim) / n)


def compile_times():
    """Seconds to the first step of a tiny scene with an empty numba cache (cold) and again (cached)."""
    code = ("import time; t=time.perf_counter(); import wetdem; from wetdem.bench import bench_scene; "
            "s=wetdem.Simulation(bench_scene(300), threads=1); s.advance(10); print(time.perf_counter()-t)")
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for label in ("cold", "cached"):
            res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
            out[label] = float(res.stdout.strip().splitlines()[-1])
    return out


def runs_of_case(liquids, peers):
    """The runs of one (N, threads) case, in order: wetdem on each scene of ``liquids`` (LIQUID keys),
    then each peer on each of those scenes it can run (PEER_SCENES), as (code, scene) with code None for
    wetdem.  Unknown names raise SceneError naming the option and them."""
    from .errors import SceneError
    bad = [m for m in liquids if m not in LIQUID]
    if bad:
        raise SceneError("--liquid", f"unknown scene(s) {', '.join(bad)}; known: {', '.join(LIQUID)}")
    bad = [p for p in peers if p not in PEER_SCENES]
    if bad:
        raise SceneError("--peers", f"unknown code(s) {', '.join(bad)}; known: {', '.join(PEER_SCENES)}")
    return [(None, m) for m in liquids] + [(p, m) for p in peers for m in liquids if m in PEER_SCENES[p]]


def interleaved(sizes, threads, runs, repeats):
    """The timed runs A B A B: (repeat, N, threads, peer or None, scene) with every case once per repeat,
    so that the machine's drifts and noise hit all cases alike (``runs`` from :func:`runs_of_case`)."""
    for rep in range(repeats):
        for n in sizes:
            for th in threads:
                for peer, mode in runs:
                    yield rep, n, th, peer, mode


def _peer(name, packing, steps, threads, liquid="none", warmup=200):
    """One timed run of a peer code (wetdem.peers: liggghts, yade) on the same packing, dry or
    with the liquid scene ``liquid`` (one of PEER_SCENES[name])."""
    if name not in PEER_SCENES:
        raise ValueError(f"unknown peer code {name!r}; known: {', '.join(PEER_SCENES)}")
    if name == "liggghts":      # run_liggghts and run_yade refuse a scene they do not have
        from .peers.liggghts import run_liggghts
        res = run_liggghts(packing, steps, threads=threads, processors="* * 1", liquid=liquid, warmup=warmup)
    else:
        from .peers.yade import run_yade
        res = run_yade(packing, steps, threads=threads, liquid=liquid, warmup=warmup)
    return dict(code=res["code"], device="cpu", n=res["n"], threads=threads, steps=steps, seconds=res["loop_seconds"],
                particle_steps_per_s=res["particle_steps_per_s"], us_per_particle_step=res["us_per_particle_step"])


def same_scene_wetdem(code):
    """The wetdem code name of the scene a peer row ran: liggghts -> wetdem, yade-fixed -> wetdem-fixed."""
    return "wetdem" + code[code.index("-"):] if "-" in code else "wetdem"


def table(results):
    """Markdown table of the medians per (code, device, N, threads), with the wetdem/peer ratio on the same
    scene (wetdem's own conventions, on the cpu) and wet/dry for wetdem's wet scenes (on the same device)."""
    groups = {}
    for r in results:
        groups.setdefault((r["code"], r.get("device", "cpu"), r["n"], r["threads"]), []).append(r)
    med = {k: statistics.median(x["particle_steps_per_s"] for x in v) for k, v in groups.items()}
    lines = ["| code | device | N | threads | particle-steps/s (median) | µs/particle-step | runs | "
             "wetdem/peer or wet/dry |", "|---|---|---|---|---|---|---|---|"]
    for (code, dev, n, th), value in sorted(med.items(), key=lambda kv: (kv[0][2], kv[0][3], kv[0][1],
                                                                         kv[0][0] != "wetdem")):
        ratio = ""
        own = same_scene_wetdem(code)
        if not code.startswith("wetdem") and (own, "cpu", n, th) in med:
            ratio = f"{med[(own, 'cpu', n, th)] / value:.2f}"
        elif code.startswith("wetdem-") and ("wetdem", dev, n, th) in med:
            ratio = f"{value / med[('wetdem', dev, n, th)]:.2f} of dry"
        lines.append(f"| {code} | {dev} | {n} | {th} | {value / 1e6:.2f} M | {1e6 / value:.3f} | "
                     f"{len(groups[(code, dev, n, th)])} | {ratio} |")
    return "\n".join(lines)


def main(args):
    sizes = [int(s) for s in args.sizes.split(",") if s]
    threads = [int(t) for t in args.threads.split(",") if t]
    peers = [p for p in args.peers.split(",") if p]
    liquids = [m for m in args.liquid.split(",") if m]
    runs = runs_of_case(liquids, peers)
    packings = {n: settled_packing(n, args.cache) for n in sizes}
    results = []
    for rep, n, th, peer, mode in interleaved(sizes, threads, runs, args.repeats):
        steps = args.steps or max(200, int(4e7 / n))
        if peer is None:
            r = measure(n, th, steps, packings[n], mode, args.device)
        else:
            r = _peer(peer, packings[n], steps, th, mode)
        r["repeat"] = rep
        results.append(r)
        print(json.dumps(r), flush=True)
    text = table(results)
    if args.compile:
        ct = compile_times()
        text += f"\n\nCompile time to the first step: cold {ct['cold']:.1f} s, cached {ct['cached']:.1f} s"
    wet = [r for r in results if r["code"].startswith("wetdem")]
    if wet:
        text += f"\n\nMemory: {statistics.median(r['bytes_per_particle'] for r in wet):.0f} bytes per particle"
    print(text)
    if args.markdown:
        with open(args.markdown, "w") as fh:
            fh.write(text + "\n")
    return 0
