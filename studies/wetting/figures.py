"""Figures and numbers of the wetting study (docs/studies.md), each point the mean over its seeds with the
seed standard error.

    wetdem study studies/wetting/study.toml            # and studies/wetting/dry-walls/study.toml
    python studies/wetting/figures.py [OUT ...]         # default: studies/results/wetting, .../wetting-dry-walls

Writes studies/wetting/figures/*.png and numbers.md (the tables quoted in docs/studies.md): every
observable of studies/observables.py per condition as mean ± standard error (n seeds); the liquid
depletion of the band (band minus outside, away from the walls) against strain and at the end of the runs
in units of its standard error (depletion.png); the surface velocity profiles (surface_profiles.png),
P(Z) in and outside the band (contact_number.png), R_c, W, mu_eff and the cohesion number against
bridge volume (against_volume.png), and the surface band per time window (band_in_time.png).
"""
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from observables import OBSERVABLES, load_runs, mean_se  # noqa: E402
from seed_figures import DPI, approach, band_in_time, common_outputs, depletion  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "..", "results")
DEFAULT = [os.path.join(RESULTS, "wetting"), os.path.join(RESULTS, "wetting-dry-walls")]
FIG = os.path.join(HERE, "figures")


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
    lines = depletion(table, FIG) + approach(table) + band_in_time(table, FIG)
    against_volume(table)
    common_outputs(table, FIG, lines)


if __name__ == "__main__":
    main(*sys.argv[1:])
