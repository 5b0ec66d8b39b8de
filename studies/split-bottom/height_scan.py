"""Band centre and width of the mini split-bottom cell against the filling height (Fenistein & van Hecke).

For each particle count (filling height H) the mini cell is filled, settled, sheared dry for
``--shear`` seconds, and ω/Ω(r, z) is coarse-grained over the last half; the erf fit per height gives
R_c(z) and W(z). The surface values are compared with Fenistein & van Hecke, Nature 425 (2003) 256:
(R_s − R_c)/R_s = (H/R_s)^(5/2), and W growing with height. Writes out/height-scan.json and, with
matplotlib, out/height-scan.png.

    python studies/split-bottom/height_scan.py [--counts 1500,2300,3100] [--shear 3.0] [--append]
"""
import argparse
import json
import os
import time

import sys

import numpy as np

import wetdem
from wetdem.analysis import fit_band
from wetdem.fields import FieldRecorder

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from observables import fenistein_centre  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
MINI = os.path.join(HERE, "..", "..", "models", "split-bottom-mini.toml")


def filling_height(sim):
    """H [m]: mean top of the highest 5 % of the free particles (centre + radius)."""
    free = sim.particles.carriers < 0
    top = sim.particles.positions[free, 2] + sim.particles.radii[free]
    return float(np.mean(np.sort(top)[-max(1, len(top) // 20):]))


def one_height(count, shear, liquid_mode):
    t0 = time.perf_counter()
    base = wetdem.load_scene(MINI)
    # pour from high enough: random insertion fills about a third of the volume below geometry.height
    wall = max(base["geometry"]["height"], base["geometry"]["height"] * count / 2300 * 1.2)
    scene = wetdem.load_scene(MINI, {"particles.count": count, "liquid.mode": liquid_mode, "geometry.height": wall,
                                     "simulation.progress": False, "simulation.duration": shear})
    sim = wetdem.Simulation(scene)
    settled = time.perf_counter() - t0
    height = filling_height(sim)
    recorder = FieldRecorder(sim, duration=shear)
    t1 = time.perf_counter()
    sim.run(shear, observers=[recorder])
    recorder.finish(sim)
    sheared = time.perf_counter() - t1
    ds = recorder.dataset()
    ratio = ds["omega_ratio"].squeeze()
    r, z = ds["r"].values, ds["z"].values
    centre, width = fit_band(ratio, r, z)
    ok = np.isfinite(centre) & (z < height - 2 * np.mean(sim.particles.radii))
    surface = int(np.nonzero(ok)[0].max()) if ok.any() else None
    return dict(count=count, particles=len(sim.particles), filling_height=height, z=z.tolist(),
                centre=np.where(np.isfinite(centre), centre, None).tolist(),
                width=np.where(np.isfinite(width), width, None).tolist(),
                surface_centre=None if surface is None else float(centre[surface]),
                surface_width=None if surface is None else float(width[surface]),
                surface_z=None if surface is None else float(z[surface]),
                wall_settle_s=settled, wall_shear_s=sheared, shear_s=shear)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--counts", default="1500,2300,3100")
    ap.add_argument("--shear", type=float, default=3.0, help="seconds of shear after settling")
    ap.add_argument("--liquid", default="none", choices=("none", "fixed", "migration"))
    ap.add_argument("--append", action="store_true", help="add to the rows of an earlier scan")
    args = ap.parse_args()
    out = os.path.join(HERE, "out")
    os.makedirs(out, exist_ok=True)
    split = wetdem.load_scene(MINI)["geometry"]["split_radius"]
    path = os.path.join(out, "height-scan.json")
    rows = []
    if args.append and os.path.exists(path):
        with open(path) as fh:
            rows = json.load(fh)["rows"]
    for count in [int(c) for c in args.counts.split(",")]:
        row = one_height(count, args.shear, args.liquid)
        row["fenistein_centre"] = fenistein_centre(row["filling_height"], split)
        print(f"N = {count}: H = {row['filling_height'] * 1e3:.1f} mm, surface R_c = "
              f"{(row['surface_centre'] or float('nan')) * 1e3:.1f} mm (Fenistein–van Hecke "
              f"{row['fenistein_centre'] * 1e3:.1f} mm), W = {(row['surface_width'] or float('nan')) * 1e3:.1f} mm; "
              f"settle {row['wall_settle_s']:.0f} s, shear {row['wall_shear_s']:.0f} s wall", flush=True)
        rows = sorted([r for r in rows if r["count"] != count] + [row], key=lambda r: r["count"])
        with open(path, "w") as fh:       # after every height, so that an interrupted scan keeps its rows
            json.dump(dict(split_radius=split, liquid=args.liquid, rows=rows), fh, indent=1)

    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.6))
    for row in rows:
        z = np.array(row["z"], float)
        c = np.array([np.nan if v is None else v for v in row["centre"]], float)
        w = np.array([np.nan if v is None else v for v in row["width"]], float)
        label = f"H = {row['filling_height'] * 1e3:.0f} mm"
        a.plot(c * 1e3, z * 1e3, "o-", label=label)
        b.plot(w * 1e3, z * 1e3, "o-", label=label)
    hs = np.linspace(0.5 * min(r["filling_height"] for r in rows), 1.2 * max(r["filling_height"] for r in rows))
    a.set_xlabel("R_c(z) [mm]"), a.set_ylabel("z [mm]"), a.axvline(split * 1e3, color="k", lw=0.5)
    b.set_xlabel("W(z) [mm]"), b.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(out, "height-scan.png"), dpi=120)
    fig2, ax = plt.subplots(figsize=(4.5, 3.6))
    ax.plot(hs * 1e3, fenistein_centre(hs, split) * 1e3, "k-", label="Fenistein & van Hecke 2003")
    ax.plot([r["filling_height"] * 1e3 for r in rows], [(r["surface_centre"] or np.nan) * 1e3 for r in rows], "o",
            label="wetdem, mini cell")
    ax.set_xlabel("filling height H [mm]"), ax.set_ylabel("surface R_c [mm]"), ax.legend()
    fig2.tight_layout()
    fig2.savefig(os.path.join(out, "surface-centre.png"), dpi=120)


if __name__ == "__main__":
    main()
