"""How much of the band-minus-outside water difference is the binning: wetdem's own liquid binned two ways.

    python studies/binning.py                                              # the peers-cell runs below
    python studies/binning.py studies/results/wetting migration-wetdem-20nl studies/wetting/figures

wetdem's water_content puts a bridge's liquid at its middle; the peers' read-back puts each grain's whole liquid, its
film and its shares of its bridges, at the grain's centre (wetdem.peers.cell.cell_fields, as LIGGGHTS'
surfaceLiquidContent holds it), as wetdem's water_content_grain does (docs/fields.md). This takes the final state of
each wetdem run RUN-sK (checkpoint.npz, bridges and shares included; committed for these runs), bins its liquid both
ways on the run's own grid, and gives
the water content in and outside the band away from the walls (the run's own band, studies/observables.py's
interior) for each, and their difference: the part of a peer − wetdem difference that the binning alone makes, one
snapshot per seed. Writes FIGURES/binning-RUN.md and binning-RUN.json (defaults: the runs
migration-liggghts-20nl in studies/results/shear-rate, which LIGGGHTS' migration cell is compared with, and
studies/peers-cell/figures).
"""
import json
import os
import re
import sys
import warnings

import xarray as xr

import wetdem
from wetdem.fields import FieldAccumulator, fields_dataset, grid_for

from observables import mean_se, zone_mean, zones  # studies/observables.py, beside this script

HERE = os.path.dirname(os.path.abspath(__file__))
RUNS = os.path.join(HERE, "results", "shear-rate")
RUN = "migration-liggghts-20nl"
FIGURES = os.path.join(HERE, "peers-cell", "figures")


def water_numbers(water, run_ds):
    """Water content in and outside the run's band away from the walls, weighted as compare.py weights it."""
    band, outside, weight, inner = zones(run_ds.isel(bridge_volume=0))
    band_w, out_w = zone_mean(water, weight, band & inner), zone_mean(water, weight, outside & inner)
    return {"band": band_w, "outside": out_w, "difference": band_w - out_w}


def seed_numbers(folder):
    """Both binnings of one run's final state: {"bridge_middle": …, "grain_centre": …} of water_numbers."""
    run_ds = xr.open_dataset(os.path.join(folder, "study.nc")).load()
    run_ds = run_ds.squeeze([d for d in ("mode", "dialect", "seed") if d in run_ds.dims], drop=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sim = wetdem.Simulation(wetdem.load_scene(os.path.join(folder, "scene.toml"), {
            "particles.start": os.path.join(folder, "checkpoint.npz"), "simulation.progress": False}))
    grid = grid_for(sim)
    acc = FieldAccumulator(grid, len(sim.P.radius))
    acc.add_simulation(sim)
    fields = fields_dataset(grid, acc).isel(bridge_volume=0)
    out = {}
    for name, var in (("bridge_middle", "water_content"), ("grain_centre", "water_content_grain")):
        water = fields[var].transpose("r", "z").values
        if water.shape != (run_ds.sizes["r"], run_ds.sizes["z"]):
            sys.exit(f"binning.py: {folder}: the state's grid {water.shape} is not the run's")
        out[name] = water_numbers(water, run_ds)
    return out


def main(runs=RUNS, run=RUN, figures=FIGURES):
    seeds = sorted(int(f.rsplit("-s", 1)[1]) for f in os.listdir(runs) if re.fullmatch(re.escape(run) + r"-s\d+", f)
                   and os.path.isfile(os.path.join(runs, f, "done.json")))
    if not seeds:
        sys.exit(f"binning.py: no complete run {run}-sK in {runs}")
    table = {k: seed_numbers(os.path.join(runs, f"{run}-s{k}")) for k in seeds}
    shift = [t["grain_centre"]["difference"] - t["bridge_middle"]["difference"] for t in table.values()]
    lines = [f"# wetdem's liquid binned at the bridges' middles and at the grains' centres: {run}, final states", "",
             "| seed | band − outside, bridges at their middle [% points] | grains' liquid at their centres | "
             "grain centres − bridge middles |", "|---|---|---|---|"]
    for k, t in table.items():
        a, b = t["bridge_middle"]["difference"], t["grain_centre"]["difference"]
        lines.append(f"| {k} | {a * 100:+.4f} | {b * 100:+.4f} | {(b - a) * 100:+.4f} |")
    mean, se, n = mean_se(shift)
    lines += ["", f"Binning shift of band − outside over {n} seed(s): {mean * 100:+.4f}"
              + (f" ± {se * 100:.4f}" if n > 1 else "") + " % points" + (" (mean ± standard error)." if n > 1 else ".")]
    os.makedirs(figures, exist_ok=True)
    with open(os.path.join(figures, f"binning-{run}.md"), "w") as fh:
        fh.write("\n".join(lines) + "\n")
    with open(os.path.join(figures, f"binning-{run}.json"), "w") as fh:
        json.dump({"runs": os.path.relpath(os.path.abspath(runs), HERE), "run": run, "seeds": table,
                   "shift_mean": mean, "shift_se": se}, fh, indent=1, default=float)
    print("\n".join(lines))


if __name__ == "__main__":
    main(*sys.argv[1:4])
