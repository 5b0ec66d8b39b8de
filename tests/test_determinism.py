"""Same inputs and thread count → identical bits."""
import numpy as np
import pytest

import wetdem
from conftest import random_box_scene


def run_once(threads):
    scene = random_box_scene(n=500, phi=0.2, threads=threads)
    scene["particles"] = {k: v for k, v in scene["particles"].items() if v is not None}
    sim = wetdem.Simulation(scene)
    sim.advance(2000)
    return sim.particles.positions, sim.particles.velocities, sim.particles.angular_velocities


@pytest.mark.parametrize("threads", [1, 2])
def test_same_bits(threads):
    a = run_once(threads)
    b = run_once(threads)
    for x, y in zip(a, b):
        assert np.array_equal(x, y)
