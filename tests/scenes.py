"""Small scenes and helpers shared by the test modules (import with ``from scenes import ...``)."""
import io
from contextlib import redirect_stderr, redirect_stdout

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
