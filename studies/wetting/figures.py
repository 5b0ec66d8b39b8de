"""Figures and numbers of the wetting study (docs/studies.md), each point the mean over its seeds with the
seed standard error.

    wetdem study studies/wetting/study.toml            # and studies/wetting/dry-walls/study.toml
    python studies/wetting/figures.py [OUT ...]         # default: studies/results/wetting, .../wetting-dry-walls

Writes studies/wetting/figures/*.png and numbers.md (the tables quoted in docs/studies.md): every
observable of studies/observables.py per condition as mean ± standard error (n seeds); the liquid
depletion of the band (band minus outside, away from the walls) against strain and at the end of the runs
in units of its standard error; the surface velocity profiles, R_c and W, mu_eff and the cohesion number
against bridge volume.
"""
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import xarray as xr

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from observables import OBSERVABLES, fmt, load_runs, markdown_table, mean_se  # noqa: E402

from wetdem.analysis import erf_profile  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "..", "results")
DEFAULT = [os.path.join(RESULTS, "wetting"), os.path.join(RESULTS, "wetting-dry-walls")]
FIG = os.path.join(HERE, "figures")
DPI = 90


def groups(folders):
    """condition label → the observables of its seeds (studies/observables.py); a dry-walls run's label says
    so; other dialects than wetdem (the code comparison's, in the same folder) are left out."""
    out = {}
    for folder in folders:
        if not os.path.isdir(folder):
            continue
        suffix = ", dry walls" if folder.rstrip("/").endswith("dry-walls") else ""
        for obs, cond, coords in load_runs(folder):
            if coords.get("dialect", "wetdem") != "wetdem":
                continue
            out.setdefault(cond + suffix, []).append(obs)
    return dict(sorted(out.items(), key=lambda kv: _order(kv[0])))


def _order(cond):
    if cond == "dry":
        return (0, 0.0, cond)
    mode, volume = cond.split()[:2]
    return (1 if mode == "fixed" else 2, float(volume), cond)


def volume_of(cond):
    return 0.0 if cond == "dry" else float(cond.split()[1])


def depletion(table):
    """The band-minus-outside water content (away from the walls) against strain, mean ± SE over seeds, and
    a line per wet condition: its end value (last quarter of the windows) in standard errors."""
    wet = {c: runs for c, runs in table.items() if c != "dry"}
    lines = []
    if not wet:
        return lines
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    colors = plt.cm.viridis(np.linspace(0, 0.9, max(len(wet), 1)))
    for (cond, runs), color in zip(wet.items(), colors):
        windows = [obs["water_windows"] for obs in runs]
        strain = np.mean([w["time"] * obs["strain_rate_band"] for w, obs in zip(windows, runs)], axis=0)
        mean, se, n = mean_se([w["difference"] for w in windows])
        style = "s--" if cond.startswith("migration") else "o-"
        ax.errorbar(strain, 100 * mean, yerr=None if n < 2 else 100 * se, fmt=style, ms=3, lw=1, capsize=2,
                    color="crimson" if "dry walls" in cond else color, label=f"{cond} ({n})")
        end, end_se, n_end = mean_se([obs["depletion_end"] for obs in runs])
        sigmas = abs(end) / end_se if n_end > 1 and end_se > 0 else math.nan
        lines.append(f"- {cond}: band − outside, away from the walls, over the last quarter of the windows "
                     f"(strain {strain[-len(strain) // 4]:.1f}–{strain[-1]:.1f}): {fmt(end, end_se, n_end, 100.0)} "
                     f"% water content" + ("" if not np.isfinite(sigmas) else f", {sigmas:.1f} standard errors"))
    ax.axhline(0, color="grey", lw=0.6)
    ax.set_xlabel("strain in the band γ")
    ax.set_ylabel("water content, band − outside [%]")
    ax.set_title("liquid depletion of the shear band, away from the walls (mean ± SE over seeds)", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(os.path.join(FIG, "depletion.png"), dpi=DPI)
    plt.close(fig)
    return lines


def surface_profiles(table):
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    colors = plt.cm.viridis(np.linspace(0, 0.9, max(len(table), 1)))
    for (cond, runs), color in zip(table.items(), colors):
        profiles = []
        for obs in runs:
            with xr.open_dataset(os.path.join(obs["folder"], "study.nc")) as ds:
                r = ds["r"].values
                profiles.append(ds["surface_omega_ratio"].values.ravel())
        mean, se, n = mean_se(profiles)
        ax.errorbar(r * 1e3, mean, yerr=None if n < 2 else se, fmt="o", ms=2.5, capsize=1.5, color=color,
                    label=f"{cond} ({n})")
        rc = mean_se([obs["surface_R_c"] for obs in runs])[0]
        w = mean_se([obs["surface_W"] for obs in runs])[0]
        if np.isfinite(rc):
            ax.plot(r * 1e3, erf_profile(r, rc, w), "-", lw=0.8, color=color)
    ax.set_xlabel("r [mm]")
    ax.set_ylabel(r"$\omega/\Omega$ near the surface")
    ax.set_title("surface angular velocity (mean ± SE over seeds) and the erf of the mean R_c, W", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(FIG, "surface_profiles.png"), dpi=DPI)
    plt.close(fig)


def against_volume(table):
    names = [("surface_R_c", "$R_c$ [mm]"), ("surface_W", "$W$ [mm]"), ("mu_band", r"$\mu_{eff}$ in the band"),
             ("cohesion_band", r"cohesion number $-p_{cap}/p_{contact}$")]
    fig, axes = plt.subplots(2, 2, figsize=(7.6, 5.6))
    for ax, (name, ylabel) in zip(axes.ravel(), names):
        scale = OBSERVABLES[name][2]
        for mode, style, color in (("dry", "o", "k"), ("fixed", "o-", "C0"), ("migration", "s", "crimson")):
            points = [(volume_of(c), mean_se([obs.get(name) for obs in runs])) for c, runs in table.items()
                      if (c == "dry") == (mode == "dry") and (mode == "dry" or c.startswith(mode))
                      and "dry walls" not in c]
            points = [(v, m) for v, m in points if m[2] > 0]
            if not points:
                continue
            v = np.array([p[0] for p in points])
            mean = np.array([p[1][0] for p in points]) * scale
            se = np.array([p[1][1] for p in points]) * scale
            ax.errorbar(v, mean, yerr=np.nan_to_num(se), fmt=style, ms=4, capsize=2, color=color, label=mode)
        ax.set_xscale("symlog", linthresh=5)
        ax.set_xlabel("bridge volume [nl] (migration: of the matched fixed run)")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("band position and width, effective friction and cohesion against bridge volume "
                 "(mean ± SE over seeds)", fontsize=9)
    fig.tight_layout()
    fig.savefig(os.path.join(FIG, "against_volume.png"), dpi=DPI)
    plt.close(fig)


def main(*folders):
    os.makedirs(FIG, exist_ok=True)
    table = groups(folders or DEFAULT)
    if not table:
        sys.exit("no complete runs under " + ", ".join(folders or DEFAULT))
    text = markdown_table(table)
    lines = depletion(table)
    surface_profiles(table)
    against_volume(table)
    with open(os.path.join(FIG, "numbers.md"), "w") as fh:
        fh.write(text + "\n\n" + "\n".join(lines) + "\n")
    print(text)
    print("\n".join(lines))


if __name__ == "__main__":
    main(*sys.argv[1:])
