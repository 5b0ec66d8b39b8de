"""Show by measurement that a scene runs only the code it needs.

- a dry scene: the compiled force pass is the specialisation whose liquid arguments are None (no
  capillary or event code is in it), the bridge arrays have length 0, and it is faster than the same
  packing with liquid on;
- a scene without walls: the walls argument is None, so the wall loop is compiled out (shown by the
  compiled specialisations); what the loop costs when walls exist is timed by adding two walls that no
  particle comes near to the packing's two box walls (a wall-less version of the packing cannot be timed
  like for like: without its floor it falls freely and its contacts relax);
- a frictionless scene: no tangential spring array (shape (0, 3)), no rotation integration, timed against
  the same packing with friction.

Prints a table (A B A B, medians of particle-steps/s on one thread) and the compiled signatures.

    python studies/benchmarks/skipped_work.py [--n 5000] [--repeats 3]
"""
import argparse
import os
import statistics
import time

import wetdem
from wetdem import engine
from wetdem.bench import bench_scene, settled_packing

HERE = os.path.dirname(os.path.abspath(__file__))


def cases(n, packing):
    dry = bench_scene(n, packing)
    far_walls = bench_scene(n, packing)
    far_walls["walls"] = [{"type": "plane", "point": [0.0, 0.0, 10.0], "normal": [0.0, 0.0, -1.0]},
                          {"type": "plane", "point": [0.0, 0.0, 11.0], "normal": [0.0, 0.0, -1.0]}]
    no_walls = bench_scene(n, packing)
    no_walls["geometry"]["periodic"] = [True, True, True]   # no wall left (compiled without the wall loop)
    frictionless = bench_scene(n, packing)
    frictionless["material"]["friction"] = 0.0
    wet = bench_scene(n, packing, liquid="fixed")
    return {"dry (box walls)": dry, "dry, no walls": no_walls, "dry + 2 far walls": far_walls, "dry, frictionless": frictionless,
            "fixed-volume bridges": wet}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=5000)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    packing = settled_packing(args.n, os.path.join(HERE, "out"))
    sims = {name: wetdem.Simulation(wetdem.load_scene(scene, {"simulation.threads": 1}))
            for name, scene in cases(args.n, packing).items()}
    for sim in sims.values():
        sim.advance(200)
    timed = [name for name in sims if name != "dry, no walls"]   # unsupported, it relaxes its contacts: not timed
    rates = {name: [] for name in timed}
    for _ in range(args.repeats):
        for name in timed:
            sim = sims[name]
            t0 = time.perf_counter()
            sim.advance(args.steps)
            rates[name].append(args.steps * len(sim.particles) / (time.perf_counter() - t0))
    base = statistics.median(rates["dry (box walls)"])
    print(f"N = {args.n}, one thread, {args.repeats} × {args.steps} steps, A B A B")
    print(f"{'case':26s} {'M p-steps/s':>12s} {'vs dry':>8s}  state")
    for name in timed:
        sim = sims[name]
        r = statistics.median(rates[name])
        state = (f"xi {sim.NL.xi.shape}, bridge {sim.NL.bridge.shape}, walls "
                 f"{0 if sim.walls is None else len(sim.walls.kind)}, rotate {bool(sim.params[engine.ROTATE])}")
        print(f"{name:26s} {r / 1e6:12.2f} {r / base:8.2f}  {state}")
    print("\ncompiled run_chunk specialisations (arguments typed none are compiled out):")
    names = ["n_steps", "pending", "P", "F", "NL", "NS", "grid", "S", "T", "params", "counters", "max_disp2", "walls",
             "periodic", "shift", "rot", "liquid"]
    for sig in engine.run_chunk.signatures:
        absent = [nm for nm, t in zip(names, sig) if str(t) == "none"]
        print("  none:", ", ".join(absent) or "-")

if __name__ == "__main__":
    main()
