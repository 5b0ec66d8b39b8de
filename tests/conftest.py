import numpy as np
import pytest


def random_box_scene(n=300, periodic=(False, False, False), seed=3, friction=0.5, gravity=(0.0, 0.0, -9.81),
                     skin="auto", sort_interval=10, threads=1, phi=0.3):
    """Polydisperse spheres at random non-overlapping positions in a box."""
    d = 2.2e-3
    edge = (n * np.pi / 6 * d ** 3 / phi) ** (1 / 3)
    return {
        "simulation": {"progress": False, "threads": threads, "gravity": list(gravity), "seed": seed,
                       "skin": skin, "sort_interval": sort_interval},
        "material": {"friction": friction},
        "geometry": {"kind": "box", "lower": [0.0, 0.0, 0.0], "upper": [edge, edge, edge],
                     "periodic": list(periodic)},
        "particles": {"count": n, "radius_min": 0.6e-3, "radius_max": 1.4e-3,
                      "velocities": None},
    }


@pytest.fixture
def box_scene():
    return random_box_scene
