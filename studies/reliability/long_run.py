"""Long run: a wet sheared split-bottom cell (models/split-bottom-mini.toml: migration, rough walls,
angular-periodic sector) for at least 10⁶ steps after settling. Records, at every output interval, the
liquid in films, in bridges and in total, the particle count, the particles outside the domain (with
their liquid) and the largest overlap; reports the largest relative deviation of the liquid total.

    python studies/reliability/long_run.py                 # 10⁶ steps, about 11 min on one free core
    python studies/reliability/long_run.py --steps 100000  # the short version the slow test runs

Writes OUT/long_run.nc (the series) and OUT/long_run.json (the summary; docs/reliability.md quotes it).
"""
import argparse
import json
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, ROOT)

import wetdem  # noqa: E402
from wetdem.guard import Guard  # noqa: E402


class Balance:
    """Observer: one row per output interval."""

    def __init__(self, sim, guard):
        self.guard = guard
        self.rows = []
        self.n0 = len(sim.particles)

    def __call__(self, sim):
        self.guard(sim)
        b = sim.liquid_balance()
        self.rows.append((sim.time, sim.step_count, b["film"], b["bridge"], b["total"], len(sim.particles),
                          self.guard.n_outside, self.guard.liquid_outside, self.guard.largest_overlap,
                          self.guard.largest_overlap_fixed,
                          sim.n_bridges(), sim.kinetic_energy(),
                          int(np.isfinite(sim.P.pos).all() and np.isfinite(sim.P.vel).all())))


COLUMNS = ["time", "step", "liquid_film", "liquid_bridge", "liquid_total", "n_particles", "n_outside",
           "liquid_outside", "largest_overlap", "largest_overlap_fixed", "n_bridges", "kinetic_energy", "finite"]


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", default=os.path.join(ROOT, "models", "split-bottom-mini.toml"))
    ap.add_argument("--steps", type=int, default=1_000_000, help="timed steps after settling")
    ap.add_argument("--out", default=os.path.join(ROOT, "studies", "reliability", "out"))
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = ap.parse_args(argv)
    overrides = {"simulation.progress": False, "simulation.threads": args.threads}
    overrides.update(dict(s.split("=", 1) for s in args.set))
    os.makedirs(args.out, exist_ok=True)
    t0 = time.perf_counter()
    sim = wetdem.Simulation(wetdem.load_scene(args.scene, overrides))
    t_setup = time.perf_counter() - t0
    settle_steps = sim.step_count
    start = sim.liquid_balance()["total"]
    guard = Guard(sim, max_overlap=0.0)   # record the overlaps, never stop (the numbers are the point)
    rec = Balance(sim, guard)
    t1 = time.perf_counter()
    sim.run(args.steps * sim.dt, observers=[rec])
    wall = time.perf_counter() - t1
    data = np.array(rec.rows, float)
    total = data[:, 4]
    deviation = np.abs(total - start) / start if start > 0 else np.zeros_like(total)
    summary = {
        "scene": os.path.relpath(args.scene, ROOT), "overrides": args.set,
        "particles": len(sim.particles), "free_particles": int((sim.P.inv_mass > 0).sum()),
        "dt": sim.dt, "settle_steps": int(settle_steps), "timed_steps": int(sim.step_count - settle_steps),
        "simulated_time": sim.time, "liquid_total_start": start,
        "liquid_total_end": float(total[-1]), "max_relative_deviation": float(deviation.max()),
        "rows": len(rec.rows), "particle_count_min": int(data[:, 5].min()),
        "particle_count_max": int(data[:, 5].max()), "max_outside": int(data[:, 6].max()),
        "max_liquid_outside": float(data[:, 7].max()), "largest_overlap": float(data[:, 8].max()),
        "largest_overlap_with_rough_wall_particle": float(data[:, 9].max()),
        "bridges_end": int(data[-1, 10]), "film_end": float(data[-1, 2]), "bridge_end": float(data[-1, 3]),
        "all_finite": bool(data[:, 12].all()), "wall_s_setup": t_setup, "wall_s_run": wall,
        "bridges_formed": int(sim.liquid.tally[0]) if sim.wet else 0,
        "bridges_ruptured": int(sim.liquid.tally[1]) if sim.wet else 0,
        "neighbor_builds": sim.neighbor_builds, "threads": sim.threads,
    }
    import xarray as xr
    ds = xr.Dataset({name: ("row", data[:, k]) for k, name in enumerate(COLUMNS)})
    ds.attrs["summary"] = json.dumps(summary)
    tag = f"long_run{'' if args.steps == 1_000_000 else f'_{args.steps}'}"
    ds.to_netcdf(os.path.join(args.out, f"{tag}.nc"))
    with open(os.path.join(args.out, f"{tag}.json"), "w") as fh:
        json.dump(summary, fh, indent=1)
    print(json.dumps(summary, indent=1))
    ok = (summary["max_relative_deviation"] <= 1e-12 and summary["particle_count_min"] == summary["particles"]
          and summary["all_finite"])
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
