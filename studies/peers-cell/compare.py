"""LIGGGHTS 3.8 against wetdem on the mini split-bottom cell, binned by the same fields code.

    python -m wetdem.peers.cell --study studies/shear-rate/study.toml --seed 1 --out studies/results/peers/liggghts-shear-rate-s1
    python studies/peers-cell/compare.py [LIGGGHTS_OUT ...]

The LIGGGHTS runs (wetdem.peers.cell: the whole 360° cell made of the sector's filling, dry, 3 rpm, 1 s of
shear, fields over 0.5-1 s) against wetdem's dry runs of studies/shear-rate (the 45° sector, four seeds):
for every number the wetdem mean ± seed standard error, the wetdem run of the same filling, LIGGGHTS, and
LIGGGHTS − wetdem in units of the seed-to-seed standard deviation (the noise of one run). Writes
studies/peers-cell/figures/liggghts.md, liggghts.json and docs/figures/peers-cell-liggghts.png.
"""
import json
import math
import os
import re
import sys

import numpy as np
import xarray as xr

from wetdem.analysis import run_numbers

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
RUNS = os.path.join(ROOT, "studies", "results")
WETDEM = os.path.join(RUNS, "shear-rate")
DEFAULT = [os.path.join(RUNS, "peers", "liggghts-shear-rate-s1")]
FIG = os.path.join(ROOT, "docs", "figures", "peers-cell-liggghts.png")
NUMBERS = {  # name → (label, unit, scale)
    "surface_band_centre": ("surface R_c", "mm", 1e3),
    "surface_band_width": ("surface W", "mm", 1e3),
    "surface_height": ("surface height", "mm", 1e3),
    "solid_fraction_bulk": ("solid fraction, bulk", "1", 1.0),
    "mean_contact_number_band": ("<Z> band", "1", 1.0),
    "mean_contact_number_outside": ("<Z> outside", "1", 1.0),
    "P3_band": ("P(Z<=3) band", "1", 1.0),
    "P3_outside": ("P(Z<=3) outside", "1", 1.0),
    "R_c_rms": ("R_c(z) − wetdem mean, RMS over heights", "mm", 1e3),
}


def numbers(path):
    """The numbers of one fields.nc (wetdem.analysis.run_numbers, plus P(Z ≤ 3) per zone, the bulk solid
    fraction and the band centre per height) and its surface ω/Ω profile."""
    ds = xr.open_dataset(path).load()
    out, _, _, profile = run_numbers(ds)
    prob = ds["contact_number_probability"].isel(bridge_volume=0)
    zc = ds["contact_number"].values
    for zone in ("band", "outside"):
        out[f"P3_{zone}"] = float(prob.sel(zone=zone).values[zc <= 3].sum())
    sf = ds["solid_fraction"].isel(bridge_volume=0).transpose("r", "z").values
    out["solid_fraction_bulk"] = float(np.nanmean(sf[2:-2, 1:6]))
    out["band_centre"] = ds["band_centre"].isel(bridge_volume=0).values
    return out, profile, ds["r"].values


def main(paths=None):
    paths = paths or DEFAULT
    wet = {}
    for name in sorted(os.listdir(WETDEM)):
        m = re.fullmatch(r"dry-wetdem-s(\d+)", name)
        if m and os.path.isfile(os.path.join(WETDEM, name, "done.json")):
            wet[int(m.group(1))] = numbers(os.path.join(WETDEM, name, "fields.nc"))
    if len(wet) < 2:
        sys.exit(f"compare.py: needs the dry runs of studies/shear-rate in {WETDEM}")
    centre_mean = np.nanmean([w[0]["band_centre"] for w in wet.values()], axis=0)
    for w in wet.values():
        w[0]["R_c_rms"] = float(np.sqrt(np.nanmean((w[0]["band_centre"] - centre_mean) ** 2)))
    table, lines = {}, ["# LIGGGHTS 3.8 against wetdem: the mini cell, dry, 3 rpm", ""]
    for path in paths:
        seed = int(re.search(r"-s(\d+)$", path.rstrip("/")).group(1))
        done = json.load(open(os.path.join(path, "done.json")))
        lig, lig_profile, r = numbers(os.path.join(path, "fields.nc"))
        lig["R_c_rms"] = float(np.sqrt(np.nanmean((lig["band_centre"] - centre_mean) ** 2)))
        rows = {}
        lines += [f"## {os.path.basename(path)} (filling of seed {seed}; {done['n_atoms']} atoms, "
                  f"{done['loop_seconds']:.0f} s of LIGGGHTS loop, {done['particle_steps_per_s'] / 1e6:.2f} M "
                  "particle-steps/s)", "",
                  "| number | unit | wetdem, 4 seeds | wetdem, same filling | LIGGGHTS | LIGGGHTS − wetdem mean [seed SD] |",
                  "|---|---|---|---|---|---|"]
        for name, (label, unit, scale) in NUMBERS.items():
            values = np.array([w[0][name] for w in wet.values()], float)
            mean, sd = float(np.nanmean(values)), float(np.nanstd(values, ddof=1))
            same = wet[seed][0][name] if seed in wet else math.nan
            diff = (lig[name] - mean) / sd if sd > 0 else math.nan
            rows[name] = {"wetdem_mean": mean, "wetdem_sd": sd, "wetdem_same_filling": same, "liggghts": lig[name],
                          "z": diff, "n": len(values)}
            lines.append(f"| {label} | {unit} | {mean * scale:.4g} ± {sd / math.sqrt(len(values)) * scale:.2g} | "
                         f"{same * scale:.4g} | {lig[name] * scale:.4g} | {diff:+.2f} |")
        table[os.path.basename(path)] = {"rows": rows, "run": done}
        lines.append("")
        figure(wet, lig_profile, r, seed)
    os.makedirs(os.path.join(HERE, "figures"), exist_ok=True)
    with open(os.path.join(HERE, "figures", "liggghts.md"), "w") as fh:
        fh.write("\n".join(lines) + "\n")
    with open(os.path.join(HERE, "figures", "liggghts.json"), "w") as fh:
        json.dump(table, fh, indent=1, default=float)
    print("\n".join(lines))


def figure(wet, lig_profile, r, seed):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    others = sorted(set(wet) - {seed})
    for s, (_, profile, rr) in sorted(wet.items()):
        label = f"wetdem (45° sector), seed {s}, same filling" if s == seed else \
            ("wetdem, other seeds" if others and s == others[0] else None)
        ax.plot(rr * 1e3, profile, color="tab:blue", alpha=0.9 if s == seed else 0.35, label=label)
    ax.plot(r * 1e3, lig_profile, "o-", color="tab:orange", ms=3, label=f"LIGGGHTS 3.8 (360°), filling of seed {seed}")
    ax.set_xlabel("r [mm]")
    ax.set_ylabel("surface ω/Ω")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(FIG, dpi=130)
    plt.close(fig)


if __name__ == "__main__":
    main(sys.argv[1:] or None)
