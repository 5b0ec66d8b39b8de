"""Same inputs and thread count → identical bits."""
import numpy as np
import pytest

import wetdem
from scenes import random_box_scene


def run_once(threads):
    scene = random_box_scene(n=500, phi=0.2, threads=threads)
    sim = wetdem.Simulation(scene)
    sim.advance(2000)
    return sim.particles.positions, sim.particles.velocities, sim.particles.angular_velocities


@pytest.mark.parametrize("threads", [1, 2])
def test_same_bits(threads):
    a = run_once(threads)
    b = run_once(threads)
    for x, y in zip(a, b):
        assert np.array_equal(x, y)


_RUN_AND_HASH = """
import hashlib, sys
sys.path.insert(0, "tests")
import numba, wetdem
from test_determinism import run_once
out = run_once(2)
print(numba.threading_layer(), hashlib.sha256(b"".join(a.tobytes() for a in out)).hexdigest())
"""


def test_threading_layer_changes_no_bit():
    """wetdem prefers numba's OpenMP layer (wetdem.threads.prefer_openmp); the workqueue layer, which
    every numba has, must give the same bits on two threads, and a layer the user names is kept."""
    import os
    import subprocess
    import sys
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    runs = {}
    for layer in ("default", "workqueue"):
        env = dict(os.environ, NUMBA_THREADING_LAYER=layer, NUMBA_NUM_THREADS="2")
        done = subprocess.run([sys.executable, "-c", _RUN_AND_HASH], cwd=root, env=env, capture_output=True,
                              text=True, check=True)
        used, digest = done.stdout.split()[-2:]
        runs[layer] = (used, digest)
    assert runs["workqueue"][0] == "workqueue"
    assert runs["default"][1] == runs["workqueue"][1]
