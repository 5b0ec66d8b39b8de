"""Figures and numbers of the code comparison (docs/studies.md): the same cell with the wetdem,
mercurydpm, yade and liggghts dialects — velocity profiles, contact-number probability, water content
(the three comparisons of Gladkyy, Roy, Weinhart, Luding, Schwarze, PARTICLES 2015).

    wetdem study studies/code-comparison/study.toml
    python studies/code-comparison/figures.py [studies/results/code-comparison.nc]

Writes studies/code-comparison/figures/*.png and numbers.md. The dry run of the wetting study
(studies/results/dry-wetdem/study.nc), when present, is drawn as a reference.
"""
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import xarray as xr

from wetdem.analysis import erf_profile

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT = os.path.join(HERE, "..", "results", "code-comparison.nc")
DRY = os.path.join(HERE, "..", "results", "dry-wetdem", "study.nc")
FIG = os.path.join(HERE, "figures")
DPI = 90
COLORS = {"wetdem": "black", "mercurydpm": "tab:blue", "yade": "tab:green", "liggghts": "tab:orange"}
MODES = {"fixed": "fixed volume, 20 nl", "migration": "migration, same water"}


def mean_z(p):
    p = np.asarray(p, float)
    return float(np.sum(p * np.arange(len(p)))) if np.all(np.isfinite(p)) else np.nan


def runs(ds):
    """{mode: [(dialect, run dataset)]} of the runs that were done."""
    out = {}
    for mode in ds["mode"].values:
        sub = ds.sel(mode=mode).isel(bridge_volume=0)
        out[str(mode)] = [(str(d), sub.sel(dialect=d)) for d in ds["dialect"].values
                          if np.isfinite(float(sub["wall_time"].sel(dialect=d)))]
    return out


def dry_reference():
    if not os.path.isfile(DRY):
        return None
    return xr.open_dataset(DRY).load().isel(mode=0, dialect=0, bridge_volume=0)


def profiles(ds, groups, dry):
    fig, axes = plt.subplots(1, len(groups), figsize=(4.0 * len(groups), 3.4), sharey=True, squeeze=False)
    r = ds["r"].values
    for ax, (mode, items) in zip(axes[0], groups.items()):
        if dry is not None:
            ax.plot(r * 1e3, dry["surface_omega_ratio"], "-", color="grey", lw=2, alpha=0.4, label="dry")
        for dialect, run in items:
            c = COLORS.get(dialect, "k")
            ax.plot(r * 1e3, run["surface_omega_ratio"], "o", ms=3, color=c, label=dialect)
            rc, w = float(run["surface_band_centre"]), float(run["surface_band_width"])
            if np.isfinite(rc):
                ax.plot(r * 1e3, erf_profile(r, rc, w), "-", lw=1, color=c)
        ax.axvline(42.5, color="grey", lw=0.6, ls=":")
        ax.set_title(MODES.get(mode, mode), fontsize=9)
        ax.set_xlabel("r [mm]")
    axes[0, 0].set_ylabel(r"$\omega/\Omega$ near the surface")
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(FIG, "profiles.png"), dpi=DPI)
    plt.close(fig)


def contact_numbers(ds, groups, dry):
    fig, axes = plt.subplots(1, len(groups), figsize=(4.0 * len(groups), 3.2), sharey=True, squeeze=False)
    zc = ds["contact_number"].values
    for ax, (mode, items) in zip(axes[0], groups.items()):
        if dry is not None:
            ax.plot(zc, dry["contact_number_probability"].sel(zone="band"), "-", color="grey", lw=2, alpha=0.4,
                    label="dry")
        for dialect, run in items:
            ax.plot(zc, run["contact_number_probability"].sel(zone="band"), "o-", ms=2.5, lw=1,
                    color=COLORS.get(dialect, "k"), label=dialect)
        ax.set_xlim(-0.5, 12.5)
        ax.set_xlabel("contact number Z (in the shear band)")
        ax.set_title(MODES.get(mode, mode), fontsize=9)
    axes[0, 0].set_ylabel("P(Z)")
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(FIG, "contact_number.png"), dpi=DPI)
    plt.close(fig)


def water(ds, groups):
    fig, axes = plt.subplots(1, 3, figsize=(11.0, 3.3))
    r = ds["r"].values * 1e3
    # radial water-content profile (solid-weighted over z), both modes
    for mode, ls in (("fixed", "--"), ("migration", "-")):
        for dialect, run in groups.get(mode, []):
            solid = (run["solid_fraction"] * ds["bin_volume"]).transpose("r", "z").fillna(0).values
            liquid = run["liquid_volume"].transpose("r", "z").fillna(0).values
            with np.errstate(invalid="ignore", divide="ignore"):
                prof = liquid.sum(axis=1) / solid.sum(axis=1)
            axes[0].plot(r, 100 * prof, ls, color=COLORS.get(dialect, "k"), lw=1,
                         label=f"{dialect} ({mode})")
    axes[0].set_xlabel("r [mm]")
    axes[0].set_ylabel("water content [%] (mean over z)")
    axes[0].legend(fontsize=6)
    t = ds["time_window"].values
    for dialect, run in groups.get("migration", []):
        c = COLORS.get(dialect, "k")
        axes[1].plot(t, 100 * run["water_content_band_window"], "o-", ms=3, color=c, label=f"{dialect} band")
        axes[1].plot(t, 100 * run["water_content_outside_window"], "s:", ms=3, color=c, label=f"{dialect} outside")
        axes[2].plot(t, 100 * (run["water_content_band_window"] - run["water_content_outside_window"]), "o-", ms=3,
                     color=c, label=dialect)
    axes[1].set_xlabel("time of shear [s]")
    axes[1].set_ylabel("water content [%] (migration)")
    axes[1].legend(fontsize=6, ncol=2)
    axes[2].axhline(0, color="grey", lw=0.6)
    axes[2].set_xlabel("time of shear [s]")
    axes[2].set_ylabel("band − outside [% points] (migration)")
    axes[2].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(FIG, "water_content.png"), dpi=DPI)
    plt.close(fig)


def interior_series(ds, run, walls=2):
    """Water content per time window in the band and outside it, bins at least ``walls`` bins from the
    cylinders and the bottom (whose rough-wall grains carry films), weighted by their solid volume."""
    from wetdem.analysis import band_mask
    r, z = ds["r"].values, ds["z"].values
    centre, width = run["band_centre"].values, run["band_width"].values
    band = band_mask(r, z, centre, width)
    out = ~band & np.isfinite(centre)[None, :]
    keep = np.ones(band.shape, bool)
    keep[:walls, :] = keep[-walls:, :] = False
    keep[:, :walls] = False
    solid = np.nan_to_num((run["solid_fraction"] * ds["bin_volume"]).transpose("r", "z").values)
    wc = np.nan_to_num(run["water_content_window"].transpose("time_window", "r", "z").values)
    res = {}
    for name, mask in (("band", band & keep), ("outside", out & keep)):
        w = solid * mask
        res[name] = (wc * w[None]).sum(axis=(1, 2)) / w.sum()
    return res


def numbers(ds, groups):
    lines = [("| dialect | mode | water content | film / bridge | R_c [mm] | W [mm] | <Z> band | <Z> outside | "
              "<B> (bridges/particle) | water band | water outside | wall s |"), "|" + "---|" * 12]
    for mode, items in groups.items():
        for dialect, run in items:
            p = run["contact_number_probability"]
            solid = float((run["solid_fraction"] * run["bin_volume"]).sum())
            film = float(run["liquid_volume_film"].sum()) / solid
            bridge = float(run["liquid_volume_bridge"].sum()) / solid
            nb = float((run["wet_coordination_number"] * run["number_density"] * run["bin_volume"]).sum()
                       / (run["number_density"] * run["bin_volume"]).sum())
            lines.append("| " + " | ".join([
                dialect, mode, f"{100 * float(run['mean_water_content']):.2f} %",
                f"{100 * film:.2f} / {100 * bridge:.2f} %",
                f"{1e3 * float(run['surface_band_centre']):.1f}", f"{1e3 * float(run['surface_band_width']):.1f}",
                f"{mean_z(p.sel(zone='band')):.2f}", f"{mean_z(p.sel(zone='outside')):.2f}", f"{nb:.2f}",
                f"{100 * float(run['water_content_band_mean']):.2f} %",
                f"{100 * float(run['water_content_outside_mean']):.2f} %", f"{float(run['wall_time']):.0f}"]) + " |")
    lines.append("")
    lines.append("Away from the walls (two bins from the cylinders and the bottom), water content in the band / outside,"
                 " first → last time window:")
    for mode, items in groups.items():
        for dialect, run in items:
            zs = interior_series(ds, run)
            lines.append(f"- {dialect} {mode}: band {100 * zs['band'][0]:.3f} → {100 * zs['band'][-1]:.3f} %, "
                         f"outside {100 * zs['outside'][0]:.3f} → {100 * zs['outside'][-1]:.3f} %")
    return "\n".join(lines)


def main(path=DEFAULT):
    os.makedirs(FIG, exist_ok=True)
    ds = xr.open_dataset(path).load()
    groups = runs(ds)
    dry = dry_reference()
    profiles(ds, groups, dry)
    contact_numbers(ds, groups, dry)
    water(ds, groups)
    table = numbers(ds, groups)
    with open(os.path.join(FIG, "numbers.md"), "w") as fh:
        fh.write(table + "\n")
    print(table)


if __name__ == "__main__":
    main(*sys.argv[1:])
