"""Figures and numbers of the wetting study (docs/studies.md).

    wetdem study studies/wetting/study.toml
    python studies/wetting/figures.py [studies/results/wetting.nc]

Writes studies/wetting/figures/*.png and numbers.md (the tables quoted in docs/studies.md).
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
DEFAULT = os.path.join(HERE, "..", "results", "wetting.nc")
FIG = os.path.join(HERE, "figures")
DPI = 90


def label(v):
    return "dry" if v == 0 else f"{v * 1e12:g} nl"


def runs(ds, mode):
    """(bridge_volume, run dataset) of the runs of one mode that were done."""
    if mode not in ds["mode"].values:
        return []
    sub = ds.sel(mode=mode).isel(dialect=0)
    return [(float(v), sub.sel(bridge_volume=v)) for v in sub["bridge_volume"].values
            if np.isfinite(float(sub["wall_time"].sel(bridge_volume=v)))]


def mean_z(p):
    p = np.asarray(p, float)
    return float(np.sum(p * np.arange(len(p)))) if np.all(np.isfinite(p)) else np.nan


def profiles(ds, fixed, migr):
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    colors = plt.cm.viridis(np.linspace(0, 0.9, len(fixed)))
    r_mm = ds["r"].values * 1e3
    for (v, run), c in zip(fixed, colors):
        ax.plot(r_mm, run["surface_omega_ratio"], "o", ms=3, color=c, label=f"{label(v)}")
        rc, w = float(run["surface_band_centre"]), float(run["surface_band_width"])
        if np.isfinite(rc):
            ax.plot(r_mm, erf_profile(ds["r"].values, rc, w), "-", lw=1, color=c)
    for v, run in migr:
        ax.plot(r_mm, run["surface_omega_ratio"], "x--", ms=4, lw=0.8, color="crimson",
                alpha=0.5 + 0.5 * (v == migr[-1][0]), label=f"migration ({label(v)} water)")
    ax.axvline(42.5, color="grey", lw=0.6, ls=":")
    ax.text(42.8, 0.03, "split", color="grey", fontsize=8)
    ax.set_xlabel("r [mm]")
    ax.set_ylabel(r"$\omega/\Omega$ near the surface")
    ax.set_title("surface angular velocity (points) and erf fits (lines)")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(os.path.join(FIG, "surface_profiles.png"), dpi=DPI)
    plt.close(fig)


def band_vs_volume(fixed, migr):
    fig, axes = plt.subplots(1, 2, figsize=(7.6, 3.2))
    v = np.array([f[0] for f in fixed]) * 1e12
    rc = np.array([float(f[1]["surface_band_centre"]) for f in fixed]) * 1e3
    w = np.array([float(f[1]["surface_band_width"]) for f in fixed]) * 1e3
    vm = np.array([m[0] for m in migr]) * 1e12
    rcm = np.array([float(m[1]["surface_band_centre"]) for m in migr]) * 1e3
    wm = np.array([float(m[1]["surface_band_width"]) for m in migr]) * 1e3
    for ax, y, ym, name in ((axes[0], rc, rcm, "$R_c$ [mm]"), (axes[1], w, wm, "$W$ [mm]")):
        ax.plot(v, y, "o-", label="fixed volume")
        if len(vm):
            ax.plot(vm, ym, "s", color="crimson", label="migration (same water)")
        ax.set_xlabel("bridge volume [nl]")
        ax.set_ylabel(name)
        ax.set_xscale("symlog", linthresh=5)
        ax.grid(alpha=0.3)
    axes[0].axhline(42.5, color="grey", lw=0.6, ls=":")
    axes[0].legend(fontsize=7)
    fig.suptitle("surface band centre and width vs bridge volume", fontsize=10)
    fig.tight_layout()
    fig.savefig(os.path.join(FIG, "band_vs_volume.png"), dpi=DPI)
    plt.close(fig)


def contact_numbers(ds, fixed, migr):
    fig, axes = plt.subplots(1, 2, figsize=(7.6, 3.2), sharey=True)
    colors = plt.cm.viridis(np.linspace(0, 0.9, len(fixed)))
    zc = ds["contact_number"].values
    for ax, zone in zip(axes, ("band", "outside")):
        for (v, run), c in zip(fixed, colors):
            ax.plot(zc, run["contact_number_probability"].sel(zone=zone), "o-", ms=2.5, lw=1, color=c,
                    label=label(v))
        for v, run in migr:
            ax.plot(zc, run["contact_number_probability"].sel(zone=zone), "x--", ms=3, lw=0.8, color="crimson",
                    label=f"migr. {label(v)}")
        ax.set_xlim(-0.5, 12.5)
        ax.set_xlabel("contact number Z")
        ax.set_title(f"{zone} the shear band" if zone == "outside" else "in the shear band", fontsize=9)
    axes[0].set_ylabel("P(Z)")
    axes[1].legend(fontsize=6.5)
    fig.tight_layout()
    fig.savefig(os.path.join(FIG, "contact_number.png"), dpi=DPI)
    plt.close(fig)


def maps(ds, fixed, migr):
    cols = fixed + migr
    fig, axes = plt.subplots(2, len(cols), figsize=(1.55 * len(cols) + 1.2, 4.4), sharex=True, sharey=True,
                             squeeze=False)
    r = ds["r_bounds"].values
    z = ds["z_bounds"].values
    re = np.append(r[:, 0], r[-1, 1]) * 1e3
    ze = np.append(z[:, 0], z[-1, 1]) * 1e3
    for k, (v, run) in enumerate(cols):
        title = label(v) if k < len(fixed) else f"migr. {label(v)}"
        phi = run["solid_fraction"].transpose("r", "z").values
        mask = ~(phi > 0.1)
        zc = np.ma.masked_where(mask, run["coordination_number"].transpose("r", "z").values)
        mean = float(run["mean_water_content"])
        rel = run["water_content"].transpose("r", "z").values / mean if mean > 0 else np.full(phi.shape, np.nan)
        wc = np.ma.masked_where(mask | ~np.isfinite(rel), rel)
        m0 = axes[0, k].pcolormesh(re, ze, zc.T, vmin=0, vmax=7, cmap="magma")
        m1 = axes[1, k].pcolormesh(re, ze, wc.T, vmin=0.5, vmax=1.5, cmap="RdBu")
        axes[0, k].set_title(title + ("" if mean == 0 else f"\n{100 * mean:.2g} % water"), fontsize=8)
        for row in (0, 1):
            axes[row, k].plot(run["band_centre"].values * 1e3, ds["z"].values * 1e3, "k-", lw=0.7)
        axes[1, k].set_xlabel("r [mm]", fontsize=8)
    axes[0, 0].set_ylabel("z [mm]")
    axes[1, 0].set_ylabel("z [mm]")
    fig.colorbar(m0, ax=axes[0, :].tolist(), label="coordination Z", shrink=0.9)
    fig.colorbar(m1, ax=axes[1, :].tolist(), label="water content / run mean", shrink=0.9)
    fig.suptitle("coordination number (top) and water content relative to the run's mean (bottom) over (r, z); "
                 "line: band centre R_c(z)", fontsize=9)
    fig.savefig(os.path.join(FIG, "maps.png"), dpi=DPI)
    plt.close(fig)


def interior(ds, walls=2):
    """Bins at least ``walls`` bins away from the inner and outer cylinder and the bottom (their rough-wall
    particles carry films that feed the neighbouring grains' bridges in migration runs)."""
    nr, nz = len(ds["r"]), len(ds["z"])
    keep = np.ones((nr, nz), bool)
    keep[:walls, :] = keep[-walls:, :] = False
    keep[:, :walls] = False
    return keep


def zone_series(ds, run, walls=2):
    """Water content per time window in the band and outside it, all fitted heights or away from the walls
    (bins weighted by their solid volume over the fields window)."""
    from wetdem.analysis import band_mask
    r, z = ds["r"].values, ds["z"].values
    centre, width = run["band_centre"].values, run["band_width"].values
    band = band_mask(r, z, centre, width)
    out = ~band & np.isfinite(centre)[None, :]
    solid = np.nan_to_num((run["solid_fraction"] * ds["bin_volume"]).transpose("r", "z").values)
    wc = np.nan_to_num(run["water_content_window"].transpose("time_window", "r", "z").values)
    res = {}
    for name, mask in (("band", band), ("outside", out), ("band, interior", band & interior(ds, walls)),
                       ("outside, interior", out & interior(ds, walls))):
        w = solid * mask
        res[name] = (wc * w[None]).sum(axis=(1, 2)) / w.sum()
    return res


def migration_band(ds, fixed, migr):
    if not migr:
        return
    fig, axes = plt.subplots(1, len(migr), figsize=(3.8 * len(migr), 3.2), squeeze=False)
    t = ds["time_window"].values
    for ax, (v, run) in zip(axes[0], migr):
        zs = zone_series(ds, run)
        ax.plot(t, 100 * zs["band"], "o-", color="crimson", label="in the band")
        ax.plot(t, 100 * zs["outside"], "s-", color="navy", label="outside")
        ax.plot(t, 100 * zs["band, interior"], "o--", mfc="none", color="crimson", label="band, away from walls")
        ax.plot(t, 100 * zs["outside, interior"], "s--", mfc="none", color="navy", label="outside, away from walls")
        ax.set_xlabel("time of shear [s]")
        ax.set_ylabel("water content [%]")
        ax.set_title(f"migration, water of the {label(v)} fixed run", fontsize=9)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=6.5)
    fig.tight_layout()
    fig.savefig(os.path.join(FIG, "migration_band.png"), dpi=DPI)
    plt.close(fig)


def numbers(fixed, migr):
    lines = [("| run | bridge volume | water content | R_c [mm] | W [mm] | <Z> all | <Z> band | <Z> outside | "
              "water band | water outside | wall s | N free | shear s |"), "|" + "---|" * 13]
    for mode, items in (("fixed", fixed), ("migration", migr)):
        for v, run in items:
            p = run["contact_number_probability"]
            name = ("dry" if v == 0 else f"fixed {label(v)}") if mode == "fixed" else f"migration ({label(v)})"
            lines.append("| " + " | ".join([
                name, label(v), f"{100 * float(run['mean_water_content']):.2f} %",
                f"{1e3 * float(run['surface_band_centre']):.1f}", f"{1e3 * float(run['surface_band_width']):.1f}",
                f"{mean_z(p.sel(zone='all')):.2f}", f"{mean_z(p.sel(zone='band')):.2f}",
                f"{mean_z(p.sel(zone='outside')):.2f}",
                f"{100 * float(run['water_content_band_mean']):.2f} %",
                f"{100 * float(run['water_content_outside_mean']):.2f} %",
                f"{float(run['wall_time']):.0f}", f"{float(run['n_free_particles']):.0f}",
                f"{float(run['simulated_time']):g}"]) + " |")
    return "\n".join(lines)


def main(path=DEFAULT):
    os.makedirs(FIG, exist_ok=True)
    ds = xr.open_dataset(path).load()
    fixed, migr = runs(ds, "fixed"), runs(ds, "migration")
    profiles(ds, fixed, migr)
    band_vs_volume(fixed, migr)
    contact_numbers(ds, fixed, migr)
    maps(ds, fixed, migr)
    migration_band(ds, fixed, migr)
    table = numbers(fixed, migr)
    extra = []
    dt = float(ds["time_window"].values[1] - ds["time_window"].values[0])
    for mode, items in (("fixed", fixed[1:]), ("migration", migr)):
        for v, run in items:
            zs = zone_series(ds, run)
            extra.append(f"- {mode} ({label(v)}), water content first → last {dt:g} s window: " + "; ".join(
                f"{name} {100 * zs[name][0]:.3f} → {100 * zs[name][-1]:.3f} %" for name in zs))
    with open(os.path.join(FIG, "numbers.md"), "w") as fh:
        fh.write(table + "\n\n" + "\n".join(extra) + "\n")
    print(table)
    print("\n".join(extra))


if __name__ == "__main__":
    main(*sys.argv[1:])
