"""Cost of the split-bottom models per simulated second of shear, measured side by side with the dry
benchmark packing (A B A B, medians), so that a loaded machine can be read as a ratio.

    python studies/split-bottom/cost.py --start runs/full/settled.npz --model models/split-bottom.toml

Prints particle-steps/s of the cell (from its settled state, sheared, as the model file sets it up) and
of the 20 000-particle dry benchmark packing (``wetdem bench``), their ratio, and the wall time per
simulated second of the cell at the measured rate.
"""
import argparse
import json
import os
import statistics
import time

import wetdem
from wetdem.bench import bench_scene, settled_packing

HERE = os.path.dirname(os.path.abspath(__file__))


def rate(sim, steps):
    t0 = time.perf_counter()
    sim.advance(steps)
    return steps * len(sim.particles) / (time.perf_counter() - t0)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", required=True)
    ap.add_argument("--start", required=True, help="settled state of the model (settled.npz of a run)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    cell = wetdem.Simulation(wetdem.load_scene(args.model, {"particles.start": os.path.abspath(args.start),
                                                            "particles.settle": False, "simulation.progress": False,
                                                            "simulation.threads": args.threads}))
    cache = os.path.join(HERE, "..", "benchmarks", "out")
    box = wetdem.Simulation(wetdem.load_scene(bench_scene(20000, settled_packing(20000, cache)),
                                              {"simulation.threads": args.threads}))
    rate(cell, 100), rate(box, 100)                      # warm-up (compile, first rebuilds)
    cell_rates, box_rates = [], []
    for _ in range(args.repeats):
        cell_rates.append(rate(cell, args.steps))
        box_rates.append(rate(box, args.steps))
    c, b = statistics.median(cell_rates), statistics.median(box_rates)
    row = dict(model=os.path.basename(args.model), particles=len(cell.particles), threads=args.threads,
               dt=cell.dt, cell_psteps=c, box20000_psteps=b, ratio=c / b,
               wall_per_simulated_s=len(cell.particles) / cell.dt / c, when=time.strftime("%Y-%m-%d %H:%M"))
    print(json.dumps(row))
    with open(os.path.join(HERE, "cost.jsonl"), "a") as fh:
        fh.write(json.dumps(row) + "\n")


if __name__ == "__main__":
    main()
