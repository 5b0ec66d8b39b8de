"""The peers (LIGGGHTS 3.8, YADE 2023.02a) against wetdem on the mini split-bottom cell, binned by the same fields code.

    wetdem study studies/peers-cell/study.toml
    python -m wetdem.peers.cell --study studies/peers-cell/study.toml --code liggghts    # and --code yade
    python studies/peers-cell/compare.py

Every peer run in studies/results/shear-rate/peers (CODE-RUN-sK: the whole 360° cell of seed K's filling, the
wetdem run RUN repeated: 3 rpm, 1 s of shear, fields over 0.5-1 s) against wetdem's runs RUN-s1 … s4 (the 45°
sector, four fillings): for every number the wetdem mean ± seed standard error, the wetdem run of the same
filling, the peer, and peer − wetdem mean in units of the seed-to-seed standard deviation (the noise of one
run). Writes
studies/peers-cell/figures/peers.md, peers.json and docs/figures/peers-cell.png.
"""
import json
import math
import os
import re
import sys

import numpy as np
import xarray as xr

from wetdem.analysis import run_numbers

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from observables import zone_mean, zones  # noqa: E402  (studies/observables.py)

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
RUNS = os.path.join(ROOT, "studies", "results", "shear-rate")
PEERS = os.path.join(RUNS, "peers")
FIG = os.path.join(ROOT, "docs", "figures", "peers-cell.png")
CODES = {"liggghts": "LIGGGHTS 3.8", "yade": "YADE 2023.02a"}
NUMBERS = {  # name → (label, unit, scale, wet only)
    "surface_band_centre": ("surface R_c", "mm", 1e3, False),
    "surface_band_width": ("surface W", "mm", 1e3, False),
    "surface_height": ("surface height", "mm", 1e3, False),
    "solid_fraction_bulk": ("solid fraction, bulk", "1", 1.0, False),
    "mean_contact_number_band": ("<Z> band", "1", 1.0, False),
    "mean_contact_number_outside": ("<Z> outside", "1", 1.0, False),
    "P3_band": ("P(Z<=3) band", "1", 1.0, False),
    "P3_outside": ("P(Z<=3) outside", "1", 1.0, False),
    "R_c_rms": ("R_c(z) − wetdem mean, RMS over heights", "mm", 1e3, False),
    "water_band_interior": ("water content, band, away from the walls", "%", 100.0, True),
    "water_outside_interior": ("water content, outside, away from the walls", "%", 100.0, True),
    "water_difference_interior": ("water content, band − outside, away from the walls", "% points", 100.0, True),
}


def numbers(path):
    """The numbers of one fields.nc or study.nc (wetdem.analysis.run_numbers, plus P(Z ≤ 3) per zone, the bulk
    solid fraction, the water content in and outside the band away from the walls (studies/observables.py: at
    the walls the binnings differ, wetdem putting a bridge with a rough grain, both its shares, at the contact,
    the peers' read-back each free grain's liquid at its centre) and the band centre per height) and its
    surface ω/Ω profile."""
    ds = xr.open_dataset(path).load()
    ds = ds.squeeze([d for d in ("mode", "dialect", "seed") if d in ds.dims], drop=True)   # a study.nc
    out, _, _, profile = run_numbers(ds)
    prob = ds["contact_number_probability"].isel(bridge_volume=0)
    zc = ds["contact_number"].values
    for zone in ("band", "outside"):
        out[f"P3_{zone}"] = float(prob.sel(zone=zone).values[zc <= 3].sum())
    sf = ds["solid_fraction"].isel(bridge_volume=0).transpose("r", "z").values
    out["solid_fraction_bulk"] = float(np.nanmean(sf[2:-2, 1:6]))
    band, outside, weight, inner = zones(ds.isel(bridge_volume=0))
    water = ds["water_content"].isel(bridge_volume=0).transpose("r", "z").values
    out["water_band_interior"] = zone_mean(water, weight, band & inner)
    out["water_outside_interior"] = zone_mean(water, weight, outside & inner)
    out["water_difference_interior"] = out["water_band_interior"] - out["water_outside_interior"]
    out["band_centre"] = ds["band_centre"].isel(bridge_volume=0).values
    return out, profile, ds["r"].values


def wetdem_runs(run):
    """The complete wetdem runs RUN-sK by seed: (numbers, profile, r) of their study.nc."""
    found = {}
    for name in sorted(os.listdir(RUNS)):
        m = re.fullmatch(re.escape(run) + r"-s(\d+)", name)
        if m and os.path.isfile(os.path.join(RUNS, name, "done.json")):
            found[int(m.group(1))] = numbers(os.path.join(RUNS, name, "study.nc"))
    return found


def compare(folder):
    """One peer run's table rows and figure data."""
    code, run, seed = re.fullmatch(r"(liggghts|yade)-(.+)-s(\d+)", os.path.basename(folder)).groups()
    seed = int(seed)
    wet = wetdem_runs(run)
    if seed not in wet or len(wet) < 2:
        sys.exit(f"compare.py: {folder} needs the wetdem run {run}-s{seed} and another seed of it in {RUNS}")
    centre_mean = np.nanmean([w[0]["band_centre"] for w in wet.values()], axis=0)
    for w in wet.values():
        w[0]["R_c_rms"] = float(np.sqrt(np.nanmean((w[0]["band_centre"] - centre_mean) ** 2)))
    done = json.load(open(os.path.join(folder, "done.json")))
    peer, peer_profile, r = numbers(os.path.join(folder, "fields.nc"))
    peer["R_c_rms"] = float(np.sqrt(np.nanmean((peer["band_centre"] - centre_mean) ** 2)))
    wet_run = done["liquid"] == "migration"      # the peer reads back each grain's liquid
    rows, lines = {}, [f"## {CODES[code]}: {run}, filling of seed {seed}", "",
                       f"{done['n_atoms']} particles, {done['steps']} steps, {done['loop_seconds']:.0f} s of "
                       f"{code}'s loop, {done['particle_steps_per_s'] / 1e6:.2f} M particle-steps/s on "
                       f"{done['threads']} thread(s); wetdem: {len(wet)} seeds; noise: the seeds' standard deviation",
                       "",
                       f"| number | unit | wetdem, {len(wet)} seed(s) | wetdem, same filling | {CODES[code]} | "
                       "peer − wetdem mean [one run's SD] |", "|---|---|---|---|---|---|"]
    for name, (label, unit, scale, wet_only) in NUMBERS.items():
        if wet_only and not wet_run:
            continue
        values = np.array([w[0][name] for w in wet.values()], float)
        mean = float(np.nanmean(values))
        sd = float(np.nanstd(values, ddof=1))
        same = wet[seed][0][name]
        z = (peer[name] - mean) / sd if sd > 0 else math.nan
        rows[name] = {"wetdem_mean": mean, "wetdem_sd": sd, "wetdem_same_filling": same, "peer": peer[name],
                      "z": z, "n": len(values)}
        lines.append(f"| {label} | {unit} | {mean * scale:.4g} ± {sd / math.sqrt(len(values)) * scale:.2g} | {same * scale:.4g} | {peer[name] * scale:.4g} | "
                     + ("–" if math.isnan(z) else f"{z:+.2f}") + " |")
    lines.append("")
    return {"code": code, "run": run, "seed": seed, "rows": rows, "run_record": done}, lines, \
        (code, run, seed, wet, peer_profile, r)


def figure(panels):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ncols = min(len(panels), 2)
    nrows = -(-len(panels) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.2 * ncols, 3.6 * nrows), squeeze=False)
    for ax in axes.flat[len(panels):]:
        ax.set_visible(False)
    for ax, (code, run, seed, wet, peer_profile, r) in zip(axes.flat, panels):
        others = sorted(set(wet) - {seed})
        for s, (_, profile, rr) in sorted(wet.items()):
            label = f"wetdem (45° sector), seed {s}" if s == seed else \
                ("wetdem, other seeds" if others and s == others[0] else None)
            ax.plot(rr * 1e3, profile, color="tab:blue", alpha=0.9 if s == seed else 0.35, label=label)
        ax.plot(r * 1e3, peer_profile, "o-", color="tab:orange", ms=3, label=f"{CODES[code]} (360°), seed {seed}")
        ax.set_title(f"{CODES[code]}: {run}", fontsize=9)
        ax.set_xlabel("r [mm]")
        ax.set_ylabel("surface ω/Ω")
        ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(FIG, dpi=130)
    plt.close(fig)


def main(folders=None):
    folders = folders or sorted(os.path.join(PEERS, f) for f in os.listdir(PEERS)
                                if os.path.isfile(os.path.join(PEERS, f, "done.json")))
    table, lines, panels = {}, ["# The peers against wetdem: the mini cell, 3 rpm, 1 s of shear", ""], []
    for folder in folders:
        entry, rows, panel = compare(folder)
        table[os.path.basename(folder)] = entry
        lines += rows
        panels.append(panel)
    figure(panels)
    os.makedirs(os.path.join(HERE, "figures"), exist_ok=True)
    with open(os.path.join(HERE, "figures", "peers.md"), "w") as fh:
        fh.write("\n".join(lines) + "\n")
    with open(os.path.join(HERE, "figures", "peers.json"), "w") as fh:
        json.dump(table, fh, indent=1, default=float)
    print("\n".join(lines))


if __name__ == "__main__":
    main(sys.argv[1:] or None)
