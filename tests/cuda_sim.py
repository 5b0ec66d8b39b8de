"""Run a scene on the CUDA driver under numba's CUDA simulator (a subprocess of tests/test_cuda.py, which
sets NUMBA_ENABLE_CUDASIM=1 and NUMBA_DISABLE_JIT=1 before numba loads): ``python cuda_sim.py scene.json
steps out.npz [repeats [resume]]``; writes the particles' state in the user's order after ``steps`` steps
for each of ``repeats`` runs, and with ``resume`` = 1 also that of a run checkpointed after half the steps
and resumed from the checkpoint in a new Simulation."""
import json
import os
import sys

import numpy as np

from wetdem.io.checkpoint import load_checkpoint, save_checkpoint
from wetdem.simulation import Simulation


def state(sim, label):
    view = sim.particles
    out = {f"pos{label}": view.positions, f"vel{label}": view.velocities, f"omega{label}": view.angular_velocities,
           f"contacts{label}": np.array(sim.n_contacts()), f"builds{label}": np.array(sim.neighbor_builds)}
    if sim.wet:
        balance = sim.liquid_balance()
        out.update({f"film{label}": view.film_volumes, f"bridges{label}": np.array(sim.n_bridges()),
                    f"tally{label}": sim.liquid.tally.copy(), f"liquid{label}": np.array(balance["total"])})
    return out


def main(scene_path, steps, out, repeats=1, resume=0):
    with open(scene_path) as f:
        scene = json.load(f)
    scene["simulation"]["device"] = "cuda"
    steps = int(steps)
    results = {}
    for r in range(int(repeats)):
        sim = Simulation(scene)
        sim.advance(steps)
        results.update(state(sim, r))
    if int(resume):
        sim = Simulation(scene)
        sim.advance(steps // 2)
        path = os.path.join(os.path.dirname(os.path.abspath(out)), "checkpoint.npz")
        save_checkpoint(path, sim)
        resumed = Simulation(scene, restart=load_checkpoint(path))
        resumed.advance(steps - steps // 2)
        results.update(state(resumed, "resumed"))
    np.savez(out, **results)


if __name__ == "__main__":
    main(*sys.argv[1:])
