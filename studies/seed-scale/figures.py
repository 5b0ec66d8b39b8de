"""Figures and numbers of the seed-scale study (docs/studies.md): the full-size quarter cell at 0.6 rpm, dry,
fixed 20 nl and migration at the fixed run's water content.

    wetdem study studies/seed-scale/study.toml
    python studies/seed-scale/figures.py [OUT]          # default: studies/results/seed-scale

Writes studies/seed-scale/figures/: the seed's three figures (surface_profiles.png, contact_number.png,
depletion.png: the water content of the band minus outside against strain), band_in_time.png (the surface
R_c and W per 1 s window: when the band is steady), band_profile.png (R_c(z), W(z) with the surface law of
Fenistein & van Hecke, Nature 425 (2003) 256, R_c = R_s (1 − (H/R_s)^(5/2))), and numbers.md (every
observable of studies/observables.py per condition, the band's drift between the run's halves and the
surface law).
"""
import os
import sys
import tomllib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from observables import fenistein_centre, load_runs, mean_se  # noqa: E402
from seed_figures import DPI, band_in_time, common_outputs, depletion  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT = os.path.join(HERE, "..", "results", "seed-scale")
FIG = os.path.join(HERE, "figures")
ORDER = {"dry": 0, "fixed": 1, "migration": 2}


def groups(folder):
    """condition label ('dry', 'fixed 20 nl', 'migration 20 nl') → the observables of its runs."""
    out = {}
    for obs, cond, _ in load_runs(folder):
        out.setdefault(cond, []).append(obs)
    return dict(sorted(out.items(), key=lambda kv: (ORDER[kv[0].split()[0]], kv[0])))


def split_radius(obs):
    with open(os.path.join(obs["folder"], "scene.toml"), "rb") as fh:
        return float(tomllib.load(fh)["geometry"]["split_radius"])


def band_profile(table, folder):
    """R_c(z) and W(z) per condition (mean ± SE over its runs), the surface law at the measured surface
    height; returns a line per condition comparing the surface R_c with the law."""
    lines = []
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.8), sharey=True)
    colors = plt.cm.viridis(np.linspace(0, 0.9, max(len(table), 1)))
    for (cond, runs), color in zip(table.items(), colors):
        with xr.open_dataset(os.path.join(runs[0]["folder"], "study.nc")) as ds:
            z = ds["z"].values
        h = float(np.mean([obs["surface_height"] for obs in runs]))
        law = fenistein_centre(h, split_radius(runs[0]))
        for ax, key in zip(axes, ("R_c_z_profile", "W_z_profile")):
            values = np.array([obs[key] for obs in runs])        # NaN at heights without a fit (above H)
            n = np.isfinite(values).sum(axis=0)
            if not n.any():
                continue
            with np.errstate(invalid="ignore", divide="ignore"):
                mean = np.nanmean(np.where(n > 0, values, 0.0), axis=0)
                se = np.where(n > 1, np.nanstd(values, axis=0, ddof=1) / np.sqrt(n), np.nan) if len(runs) > 1 \
                    else None
            mean = np.where(n > 0, mean, np.nan)
            ax.errorbar(1e3 * mean, 1e3 * z, xerr=None if se is None else 1e3 * se, fmt="o-", ms=3, lw=1,
                        capsize=2, color=color, label=f"{cond} ({len(runs)})")
        axes[0].plot([1e3 * law], [1e3 * h], "*", ms=10, color=color, mec="k", mew=0.5)
        rc, rc_se, n = mean_se([obs["surface_R_c"] for obs in runs])
        lines.append(f"- {cond}: surface height H = {1e3 * h:.1f} mm, surface R_c = {1e3 * rc:.1f}"
                     + (f" ± {1e3 * rc_se:.2g}" if n > 1 else "") + f" mm; Fenistein–van Hecke "
                     f"R_s (1 − (H/R_s)^(5/2)) = {1e3 * law:.1f} mm")
    axes[0].set_xlabel("band centre $R_c(z)$ [mm] (★: the surface law at H)")
    axes[1].set_xlabel("band width $W(z)$ [mm]")
    axes[0].set_ylabel("height z [mm]")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(folder, "band_profile.png"), dpi=DPI)
    plt.close(fig)
    return lines


def main(folder=DEFAULT):
    os.makedirs(FIG, exist_ok=True)
    table = groups(folder) if os.path.isdir(folder) else {}
    if not table:
        sys.exit("no complete runs under " + folder)
    lines = band_profile(table, FIG) + band_in_time(table, FIG) + depletion(table, FIG)
    common_outputs(table, FIG, lines)


if __name__ == "__main__":
    main(*sys.argv[1:])
