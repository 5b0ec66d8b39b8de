"""Scene builders and the in-process command line shared by the tests (no pytest fixtures; import with
``from scenes import ...``)."""
import io
import os
from contextlib import contextmanager, redirect_stderr, redirect_stdout

import numpy as np

from wetdem import cli


def run_cli(argv):
    """wetdem.cli.main in this process: (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        rc = cli.main(argv)
    return rc, out.getvalue(), err.getvalue()


def small_scene(**sim):
    """A small wet box with walls (explicit particles, fast to build)."""
    rng = np.random.default_rng(5)
    pos = [[x, y, z] for x in np.arange(0.002, 0.0181, 0.0032) for y in np.arange(0.002, 0.0181, 0.0032)
           for z in (0.002, 0.0055, 0.009)]
    pos = (np.array(pos) + rng.uniform(-2e-4, 2e-4, (len(pos), 3))).tolist()
    return {
        "simulation": dict({"duration": 0.01, "progress": False, "threads": 1, "output_interval": 0.002}, **sim),
        "liquid": {"mode": "migration", "film_volume": 1e-11, "max_bridge_volume": 4e-11},
        "particles": {"positions": pos, "radii": rng.uniform(0.99e-3, 1.21e-3, len(pos)).tolist()},
        "geometry": {"kind": "box", "lower": [0.0, 0.0, 0.0], "upper": [0.02, 0.02, 0.03]},
        "output": {"fields": True},
    }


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
        "particles": {"count": n, "radius_min": 0.6e-3, "radius_max": 1.4e-3},
    }


def placed_scene(positions, radii, velocities=None, angular_velocities=None, *, material=None, species=None,
                 contact=None, liquid=None, walls=None, geometry=None, **simulation):
    """A scene of explicitly placed particles (positions [m], radii [m], velocities [m/s], angular
    velocities [rad/s]): weightless, one thread, no progress unless ``simulation`` says otherwise; the
    other tables as given (left out: their defaults)."""
    particles = {"positions": np.asarray(positions, float).tolist(), "radii": np.asarray(radii, float).tolist()}
    if velocities is not None:
        particles["velocities"] = np.asarray(velocities, float).tolist()
    if angular_velocities is not None:
        particles["angular_velocities"] = np.asarray(angular_velocities, float).tolist()
    scene = {"simulation": dict({"gravity": [0.0, 0.0, 0.0], "progress": False, "threads": 1}, **simulation),
             "particles": particles}
    for name, table in (("material", material), ("species", species), ("contact", contact), ("liquid", liquid),
                        ("walls", walls), ("geometry", geometry)):
        if table is not None:
            scene[name] = table
    return scene


def mtime(path):
    """A file's modification time [ns], or None while it does not exist."""
    try:
        return os.stat(path).st_mtime_ns
    except FileNotFoundError:
        return None


@contextmanager
def stopping_after_checkpoints(count):
    """Within the block, ``wetdem run`` stops, as if killed, right after it has written ``count``
    checkpoints."""
    import pytest
    from wetdem import runner
    real = runner.Checkpointer.__call__

    def stopping(self, sim):
        real(self, sim)
        if self.written == count:
            raise KeyboardInterrupt
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(runner.Checkpointer, "__call__", stopping)
        yield
