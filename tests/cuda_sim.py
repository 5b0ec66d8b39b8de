"""Run a scene on the CUDA driver under numba's CUDA simulator (a subprocess of tests/test_cuda.py, which
sets NUMBA_ENABLE_CUDASIM=1 and NUMBA_DISABLE_JIT=1 before numba loads): ``python cuda_sim.py scene.json
steps out.npz [repeats]``; writes the particles' state in the user's order after ``steps`` steps, for each
of ``repeats`` runs."""
import json
import sys

import numpy as np

from wetdem.simulation import Simulation


def main(scene_path, steps, out, repeats=1):
    with open(scene_path) as f:
        scene = json.load(f)
    scene["simulation"]["device"] = "cuda"
    results = {}
    for r in range(int(repeats)):
        sim = Simulation(scene)
        sim.advance(int(steps))
        view = sim.particles
        results.update({f"pos{r}": view.positions, f"vel{r}": view.velocities, f"omega{r}": view.angular_velocities,
                        f"contacts{r}": np.array(sim.n_contacts()), f"builds{r}": np.array(sim.neighbor_builds)})
    np.savez(out, **results)


if __name__ == "__main__":
    main(*sys.argv[1:])
