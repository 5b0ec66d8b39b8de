"""The device check of the CUDA driver: correctness against the CPU driver, then throughput, into one JSON
file. gpu_check.sh runs it on a machine with one NVIDIA GPU (about 8 minutes); ``--sizes 300
--particle-steps 1500 --check-steps 10 --no-cell`` under NUMBA_ENABLE_CUDASIM=1 NUMBA_DISABLE_JIT=1 runs it
as a smoke test on any machine.

1. Correctness: the scenes of tests/test_cuda.py (a cluster crossing a sector seam, dry and with liquid
   migration, rough walls turning with a ring, a periodic box, dry and with fixed bridges) for
   ``--check-steps`` steps on both drivers: the largest difference of positions, velocities and spins in
   units of each array's largest value, the contacts, builds and bridges of both, the liquid total's
   change, and whether two device runs give the same bits.
2. Throughput: ``wetdem.bench.measure`` on the bench packings (settled once, the larger ones tiled from the
   20 000 one; studies/benchmarks/out holds them), dry and with liquid migration, on the device, about
   10⁹ particle-steps each; and the CPU driver on all cores of the same machine at the smallest size as the
   baseline of the same run.
3. The full-size quarter cell (models/split-bottom.toml: liquid migration, filled without settling) for
   ``--cell-time`` simulated seconds at its 0.6 rpm: wall time per simulated second.
"""
import argparse
import json
import os
import platform
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, os.path.join(ROOT, "tests"))


def correctness(steps):
    import wetdem
    from test_cuda import periodic_box, rough_spinning_cell, seam_cluster, wet_periodic_box, wet_seam_cluster
    rows = []
    for build in (seam_cluster, rough_spinning_cell, periodic_box, wet_seam_cluster, wet_periodic_box):
        runs = {}
        for label, device in (("cpu", "cpu"), ("device", "cuda"), ("device-again", "cuda")):
            scene = build()
            scene["simulation"].update(device=device, threads=1)
            sim = wetdem.Simulation(scene)
            total = sim.liquid_balance()["total"]
            sim.advance(steps)
            view = sim.particles
            runs[label] = dict(pos=view.positions, vel=view.velocities, omega=view.angular_velocities,
                               contacts=sim.n_contacts(), builds=sim.neighbor_builds, bridges=sim.n_bridges(),
                               liquid_change=sim.liquid_balance()["total"] - total)
        cpu, dev, again = runs["cpu"], runs["device"], runs["device-again"]
        row = dict(scene=build.__name__, steps=steps, contacts_cpu=cpu["contacts"], contacts_device=dev["contacts"],
                   builds_cpu=cpu["builds"], builds_device=dev["builds"], bridges_cpu=cpu["bridges"],
                   bridges_device=dev["bridges"], liquid_change_device_m3=dev["liquid_change"],
                   device_bits_repeat=all(np.array_equal(dev[k], again[k]) for k in ("pos", "vel", "omega")))
        for k in ("pos", "vel", "omega"):
            scale = float(np.abs(cpu[k]).max()) or 1.0
            row[f"{k}_max_difference_relative"] = float(np.abs(dev[k] - cpu[k]).max()) / scale
        rows.append(row)
        print(json.dumps(row), flush=True)
    return rows


def throughput(sizes, particle_steps, cache):
    import numba
    from wetdem.bench import measure, settled_packing
    rows = []
    cases = [(n, liquid, "cuda") for n in sizes for liquid in ("none", "migration")]
    cases += [(min(sizes), liquid, "cpu") for liquid in ("none", "migration")]
    for n, liquid, device in cases:
        steps = max(20, int(particle_steps / n))
        threads = numba.config.NUMBA_NUM_THREADS if device == "cpu" else 1
        row = measure(n, threads, steps if device == "cuda" else max(20, steps // 20), settled_packing(n, cache),
                      liquid, device)
        rows.append(row)
        print(json.dumps(row), flush=True)
    return rows


def quarter_cell(duration):
    import wetdem
    from wetdem.scene import load_scene
    scene = load_scene(os.path.join(ROOT, "models", "split-bottom.toml"),
                       overrides={"particles.settle": "false", "simulation.progress": "false",
                                  "simulation.device": "cuda"})
    sim = wetdem.Simulation(scene)
    sim.advance(200)
    steps = int(round(duration / sim.dt))
    t0 = time.perf_counter()
    sim.advance(steps)
    seconds = time.perf_counter() - t0
    row = dict(n=len(sim.P.radius), simulated_s=steps * sim.dt, wall_s=seconds, wall_s_per_simulated_s=seconds /
               (steps * sim.dt), particle_steps_per_s=len(sim.P.radius) * steps / seconds,
               builds=sim.neighbor_builds, contacts_per_particle=2 * sim.n_contacts() / len(sim.P.radius),
               bridges_per_particle=sim.n_bridges() / len(sim.P.radius))
    print(json.dumps(row), flush=True)
    return row


def machine():
    info = dict(python=platform.python_version(), host=platform.node())
    try:
        import numba
        from numba import cuda
        info["numba"] = numba.__version__
        info["gpu"] = cuda.get_current_device().name.decode() if not numba.config.ENABLE_CUDASIM else "simulator"
    except Exception as exc:       # the report says why instead of stopping the check
        info["gpu"] = f"none: {exc}"
    try:
        info["nvidia_smi"] = subprocess.run(["nvidia-smi", "--query-gpu=name,driver_version,memory.total",
                                             "--format=csv,noheader"], capture_output=True, text=True).stdout.strip()
    except FileNotFoundError:
        info["nvidia_smi"] = "not installed"
    return info


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", help="JSON file of the results")
    parser.add_argument("--sizes", default="20000,80000,320000,1280000", help="bench packing sizes")
    parser.add_argument("--particle-steps", type=float, default=1e9,
                        help="particle-steps per device throughput run (the CPU baseline runs 1/20 of them)")
    parser.add_argument("--check-steps", type=int, default=200, help="steps of each correctness scene")
    parser.add_argument("--cell-time", type=float, default=1.0, help="simulated seconds of the quarter cell")
    parser.add_argument("--no-cell", action="store_true", help="leave the quarter cell out")
    parser.add_argument("--cache", default=os.path.join(HERE, "out"), help="folder of the bench packings")
    args = parser.parse_args()
    report = dict(machine=machine())

    def save():
        with open(args.out, "w") as f:
            json.dump(report, f, indent=1)
    report["correctness"] = correctness(args.check_steps)
    save()
    report["throughput"] = throughput([int(s) for s in args.sizes.split(",")], args.particle_steps, args.cache)
    save()
    if not args.no_cell:
        report["quarter_cell"] = quarter_cell(args.cell_time)
        save()


if __name__ == "__main__":
    main()
