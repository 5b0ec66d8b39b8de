"""Quick, non-overlapping test packing in wetdem's packing ``.npz`` format.

Only for smoke-testing the peer runners (``liggghts.py``) before wetdem writes
its own settled packings.  Spheres sit on a simple cubic lattice of pitch
``spacing_factor * 2 * radius_max`` with a random jitter small enough that no
two spheres (and no sphere and wall) can overlap; radii are uniform in
[radius_min, radius_max].  The lattice is as close to a cube as N allows.  The
particles are not settled: under gravity they fall, which is fine for timing.

File format (what wetdem writes): ``positions`` (N,3) [m], ``radii`` (N) [m],
``box_lower`` (3), ``box_upper`` (3), ``periodic`` (3 bools).

    python -m wetdem.peers.make_test_packing 5000 -o /tmp/pack5000.npz
"""

from __future__ import annotations

import argparse
import math

import numpy as np


def make_packing(n, radius_min=1.0e-3, radius_max=1.2e-3, spacing_factor=1.05,
                 periodic=(False, False, False), seed=0):
    """Return a dict with the packing arrays (see module docstring)."""
    if n < 1:
        raise ValueError("n must be >= 1")
    if not (0 < radius_min <= radius_max):
        raise ValueError("need 0 < radius_min <= radius_max")
    if spacing_factor < 1.0:
        raise ValueError("spacing_factor must be >= 1 (no overlaps)")
    rng = np.random.default_rng(seed)
    pitch = spacing_factor * 2.0 * radius_max
    # nx * ny * nz >= n, as cubic as possible, the spare sites at the top
    nx = ny = max(1, int(math.floor(n ** (1.0 / 3.0))))
    nz = int(math.ceil(n / (nx * ny)))
    ix, iy, iz = np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij")
    # order by height, so the lowest n sites are used
    sites = np.stack([ix.ravel(), iy.ravel(), iz.ravel()], axis=1)
    sites = sites[np.lexsort((sites[:, 0], sites[:, 1], sites[:, 2]))][:n]
    radii = rng.uniform(radius_min, radius_max, size=n)
    # each sphere may move by at most (pitch/2 - r) per axis: still no overlap
    slack = (0.5 * pitch - radii)[:, None]
    jitter = rng.uniform(-1.0, 1.0, size=(n, 3)) * slack
    box_lower = np.zeros(3)
    box_upper = np.array([nx, ny, nz], dtype=float) * pitch
    positions = (sites + 0.5) * pitch + jitter
    return {
        "positions": positions.astype(np.float64),
        "radii": radii.astype(np.float64),
        "box_lower": box_lower,
        "box_upper": box_upper,
        "periodic": np.asarray(periodic, dtype=bool),
    }


def check_no_overlap(positions, radii, box_lower, box_upper, periodic):
    """Raise if two spheres, or a sphere and a (non-periodic) wall, overlap.

    Brute force in blocks; fine for test sizes (N up to a few 10^4)."""
    n = len(radii)
    for k in range(3):
        if not periodic[k]:
            if np.any(positions[:, k] - radii < box_lower[k]) or np.any(
                positions[:, k] + radii > box_upper[k]
            ):
                raise AssertionError(f"sphere crosses a wall along axis {k}")
    length = np.asarray(box_upper) - np.asarray(box_lower)
    block = 512
    for a in range(0, n, block):
        d = positions[a:a + block, None, :] - positions[None, :, :]
        for k in range(3):
            if periodic[k]:
                d[..., k] -= length[k] * np.round(d[..., k] / length[k])
        dist = np.sqrt((d * d).sum(-1))
        rsum = radii[a:a + block, None] + radii[None, :]
        idx = np.arange(a, min(a + block, n))
        dist[idx - a, idx] = np.inf
        if np.any(dist < rsum):
            raise AssertionError("overlapping spheres")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("n", type=int, help="number of spheres")
    p.add_argument("-o", "--output", default=None, help="output .npz (default test_packing_N.npz)")
    p.add_argument("--radius-min", type=float, default=1.0e-3, help="[m] (default 1.0e-3)")
    p.add_argument("--radius-max", type=float, default=1.2e-3, help="[m] (default 1.2e-3)")
    p.add_argument("--spacing-factor", type=float, default=1.05,
                   help="lattice pitch in units of the largest diameter (default 1.05)")
    p.add_argument("--periodic", default="fff",
                   help="three letters p/f for x, y, z, e.g. ppf (default fff: walls everywhere)")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    if len(args.periodic) != 3 or set(args.periodic) - set("pf"):
        p.error("--periodic must be three letters from {p, f}")
    periodic = tuple(c == "p" for c in args.periodic)
    pack = make_packing(args.n, args.radius_min, args.radius_max, args.spacing_factor,
                        periodic, args.seed)
    check_no_overlap(pack["positions"], pack["radii"], pack["box_lower"], pack["box_upper"],
                     pack["periodic"])
    out = args.output or f"test_packing_{args.n}.npz"
    np.savez(out, **pack)
    print(f"wrote {out}: N={args.n}, box {pack['box_upper'] - pack['box_lower']} m, "
          f"periodic {list(periodic)}")


if __name__ == "__main__":
    main()
