"""Time to science: wall time per simulated second of shear of the split-bottom cells at two time steps and
on 1 and 2 threads, and the projected wall time of the seed's 50 s run.

    python studies/split-bottom/time_to_science.py [--spc 50,25] [--threads 1,2] [--settle 0.4]

For each cell — the mini cell (models/split-bottom-mini.toml), a half-size quarter cell (the full quarter
cell with every length scaled by 2^(-1/3) and half the grains) and the full-size quarter cell
(models/split-bottom.toml) — it fills the cell, lets it settle for at most ``--settle`` s (walls at rest;
the poured grains are then at rest on the bottom: a step of grains still falling costs more, since the
neighbour list is rebuilt more often) and then times the sheared cell from that state at each dt = t_c/k,
alternating the resolutions
(A B A B, ``--repeats`` blocks of ``--steps`` steps each). Each row holds the median block and the best
block: the machine's second virtual core is shared with another tenant, whose load changes a run's speed
by up to 2× within seconds, so the median is what a run sees on the shared machine and the best block
what the code does when the core is free. Rows go to studies/split-bottom/time-to-science.jsonl with the
machine's load; the table is printed. The whole 360° cell (about 145 000 grains) is projected from the
full-size quarter cell's rate per particle-step.
"""
import argparse
import json
import os
import statistics
import tempfile
import time

import wetdem
from wetdem.io.state_file import save_state

HERE = os.path.dirname(os.path.abspath(__file__))
MODELS = os.path.join(HERE, "..", "..", "models")
OUT = os.path.join(HERE, "time-to-science.jsonl")
HALF = 2.0 ** (-1.0 / 3.0)
CELLS = {
    "mini": ("split-bottom-mini.toml", {}),
    "half-size quarter": ("split-bottom.toml", {
        "geometry.inner_radius": round(0.0147 * HALF, 5), "geometry.outer_radius": round(0.110 * HALF, 4),
        "geometry.split_radius": round(0.085 * HALF, 4), "geometry.height": round(0.11 * HALF, 4),
        "particles.count": 19000}),
    "full-size quarter": ("split-bottom.toml", {}),
}
SEED_RUN_S = 50.0          # s of shear of the seed's run
WHOLE_CELL_GRAINS = 145000


def rate(sim, steps):
    t0 = time.perf_counter()
    sim.advance(steps)
    return steps * len(sim.particles) / (time.perf_counter() - t0)


def settled(model, over, settle):
    """A state of the cell filled and settled for ``settle`` s (two threads), as a file."""
    scene = wetdem.load_scene(os.path.join(MODELS, model), dict(over, **{
        "particles.settle_max_time": settle, "simulation.progress": False, "simulation.threads": 2}))
    sim = wetdem.Simulation(scene)
    path = os.path.join(tempfile.gettempdir(), f"wetdem-tts-{model}-{len(sim.particles)}.npz")
    save_state(path, sim)
    return path


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spc", default="50,25", help="steps per contact time, comma-separated")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--settle", type=float, default=0.4, help="s of settling before the timing")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cells", default=",".join(CELLS))
    args = ap.parse_args()
    resolutions = [float(k) for k in args.spc.split(",")]
    rows = []
    for name in args.cells.split(","):
        model, over = CELLS[name]
        start = settled(model, over, args.settle)
        for threads in (int(t) for t in args.threads.split(",")):
            sims = {k: wetdem.Simulation(wetdem.load_scene(os.path.join(MODELS, model), dict(over, **{
                "particles.start": start, "particles.settle": False, "simulation.progress": False,
                "simulation.threads": threads, "simulation.steps_per_contact": k}))) for k in resolutions}
            for sim in sims.values():
                rate(sim, 100)                              # warm-up: compile, first rebuilds
            rates = {k: [] for k in resolutions}
            for _ in range(args.repeats):
                for k, sim in sims.items():
                    rates[k].append(rate(sim, args.steps))
            for k, sim in sims.items():
                psteps, best = statistics.median(rates[k]), max(rates[k])
                wall = len(sim.particles) / sim.dt / psteps
                row = dict(cell=name, model=model, particles=len(sim.particles), threads=threads,
                           steps_per_contact=k, dt=sim.dt, psteps=psteps, psteps_best=best, blocks=rates[k],
                           steps_per_block=args.steps, wall_per_simulated_s=wall,
                           seed_run_h=wall * SEED_RUN_S / 3600, seed_run_h_best=wall * psteps / best * SEED_RUN_S / 3600,
                           load=os.getloadavg()[0], when=time.strftime("%Y-%m-%d %H:%M"))
                if name == "full-size quarter":
                    row["whole_cell_run_h"] = row["seed_run_h"] * WHOLE_CELL_GRAINS / len(sim.particles)
                    row["whole_cell_run_h_best"] = row["seed_run_h_best"] * WHOLE_CELL_GRAINS / len(sim.particles)
                rows.append(row)
                print(json.dumps(row), flush=True)
                with open(OUT, "a") as fh:
                    fh.write(json.dumps(row) + "\n")
    print("| cell | grains | threads | dt | M particle-steps/s, median (best block) | wall per simulated s | "
          "50 s of shear, median (best block) |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['cell']} | {r['particles']} | {r['threads']} | t_c/{r['steps_per_contact']:g} | "
              f"{r['psteps'] / 1e6:.2f} ({r['psteps_best'] / 1e6:.2f}) | {r['wall_per_simulated_s'] / 60:.1f} min | "
              f"{r['seed_run_h']:.1f} h ({r['seed_run_h_best']:.1f} h) |")


if __name__ == "__main__":
    main()
