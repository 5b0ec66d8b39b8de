"""The numbers of one split-bottom study run (its study.nc and series.nc), shared by the studies' figure
scripts: the band (surface and per height), coordination in and outside the band, mu_eff and the shear rate
in the band, bridges per grain, the water content in and outside the band away from the walls, ruptures and
liquid moved per grain per unit strain, and the liquid balance.

    sys.path.insert(0, "studies"); from observables import load_runs, OBSERVABLES

and the statistics over seeds the figure scripts share: ``mean_se``, ``fmt`` and ``markdown_table``.
"""
import math
import os
import re

import numpy as np
import xarray as xr

from wetdem.analysis import band_mask

WALL_BINS = 2            # bins next to the cylinders and the bottom left out of the "away from the walls" zones

# name → (label, unit, scale, conditions it applies to: None = all, "wet" = not dry)
OBSERVABLES = {
    "surface_R_c": ("surface R_c", "mm", 1e3, None),
    "surface_W": ("surface W", "mm", 1e3, None),
    "R_c_z": ("R_c(z), RMS over heights", "mm", 1e3, None),
    "W_z": ("W(z), RMS over heights", "mm", 1e3, None),
    "Z_band": ("<Z> band", "1", 1.0, None),
    "Z_outside": ("<Z> outside", "1", 1.0, None),
    "P3_band": ("P(Z<=3) band", "1", 1.0, None),
    "P3_outside": ("P(Z<=3) outside", "1", 1.0, None),
    "mu_band": ("mu_eff band", "1", 1.0, None),
    "strain_rate_band": ("shear rate band", "1/s", 1.0, None),
    "bridges_per_grain": ("bridges per grain", "1", 1.0, "wet"),
    "water_band_interior": ("water band, away from walls", "%", 100.0, "wet"),
    "water_outside_interior": ("water outside, away from walls", "%", 100.0, "wet"),
    "ruptures_per_strain": ("ruptures per grain per unit strain", "1", 1.0, "wet"),
    "liquid_moved_per_strain": ("liquid moved per grain per unit strain", "nl", 1e12, "wet"),
    "liquid_drift": ("liquid balance |dV|/V", "1", 1.0, "migration"),
    "strain_band": ("strain in the band, whole run", "1", 1.0, None),
    "cohesion_band": ("cohesion number -p_cap/p_contact band", "1", 1.0, "wet"),
    "depletion_end": ("water band - outside, away from walls, last quarter", "%", 100.0, "wet"),
    "depletion_grain_end": ("the same, each grain's liquid at its centre", "%", 100.0, "wet"),
}

def fenistein_centre(height, split_radius):
    """Surface band centre R_c = R_s (1 − (H/R_s)^(5/2)) [m] (Fenistein & van Hecke, Nature 425 (2003) 256)."""
    return split_radius * (1.0 - (height / split_radius) ** 2.5)


def condition(ds):
    """'dry', 'fixed <V> nl' or 'migration <V> nl' (V the run's bridge volume, the matched one in migration)."""
    volume = float(ds["bridge_volume"]) * 1e12
    mode = str(ds["mode"].values)
    return "dry" if mode == "fixed" and volume == 0 else f"{mode} {volume:g} nl"


def interior(nr, nz):
    keep = np.ones((nr, nz), bool)
    keep[:WALL_BINS, :] = keep[-WALL_BINS:, :] = False
    keep[:, :WALL_BINS] = False
    return keep


def zones(ds):
    """The zones of a run's fields ``ds`` (one bridge volume, one run): the band and outside masks (r, z) of its
    fitted band, each bin's solid volume (the weight of the zone means), and the bins away from the walls."""
    r, z = ds["r"].values, ds["z"].values
    centre = ds["band_centre"].values
    band = band_mask(r, z, centre, ds["band_width"].values)
    outside = ~band & np.isfinite(centre)[None, :]
    weight = np.nan_to_num((ds["solid_fraction"] * ds["bin_volume"]).transpose("r", "z").values)
    return band, outside, weight, interior(len(r), len(z))


def zone_mean(field, weight, mask):
    w = np.where(mask & np.isfinite(field), weight, 0.0)
    return float(np.sum(np.nan_to_num(field) * w) / np.sum(w)) if np.sum(w) > 0 else math.nan


def water_windows(ds, band, outside, weight, inner, name="water_content_window"):
    """The water content per time window (liquid over solid volume, each bin weighted by its solid volume
    over the fields window) in the band and outside it, away from the walls, their difference, and the
    windows' strain in the band (window centre × the band's shear rate): a dict of arrays. ``name``: the
    binning (water_content_grain_window: each grain's liquid at its centre); a window where it is NaN
    everywhere (recorded before that channel) is NaN."""
    values = ds[name].transpose("time_window", "r", "z").values
    unknown = np.isnan(values).all(axis=(1, 2))
    wc = np.nan_to_num(values)
    out = {}
    for zone, mask in (("band", band & inner), ("outside", outside & inner)):
        w = weight * mask
        out[zone] = np.where(unknown, np.nan, (wc * w[None]).sum(axis=(1, 2)) / w.sum())
    out["difference"] = out["band"] - out["outside"]
    out["time"] = ds["time_window"].values
    return out


def observables(folder):
    """The observables of one run (its study.nc and series.nc): a dict name → value (R_c_z and W_z also
    as the per-height arrays ``R_c_z_profile``, ``W_z_profile``), the condition and the resolution."""
    ds = xr.open_dataset(os.path.join(folder, "study.nc")).load().squeeze()
    ser = xr.open_dataset(os.path.join(folder, "series.nc"), decode_times=False).load()
    centre, width = ds["band_centre"].values, ds["band_width"].values
    band, outside, weight, inner = zones(ds)
    p = ds["contact_number_probability"]
    zc = ds["contact_number"].values
    out = {"surface_R_c": float(ds["surface_band_centre"]), "surface_W": float(ds["surface_band_width"]),
           "surface_height": float(ds["surface_height"]),
           "R_c_z_profile": centre, "W_z_profile": width}
    for zone in ("band", "outside"):
        prob = p.sel(zone=zone).values
        out[f"Z_{zone}"] = float(np.sum(prob * zc))
        out[f"P3_{zone}"] = float(np.sum(prob[zc <= 3]))
    field = {name: ds[name].transpose("r", "z").values for name in ("friction_coefficient", "shear_rate")}
    out["mu_band"] = zone_mean(field["friction_coefficient"], weight, band)
    rate = zone_mean(field["shear_rate"], weight, band)
    out["strain_rate_band"] = rate
    out["strain_band"] = rate * float(ds["simulated_time"])      # the fields window's rate over the whole run
    start, end = (float(v) for v in re.match(r"([0-9.eE+-]+) s to ([0-9.eE+-]+) s", ds.attrs["averaging_window"]).groups())
    t = ser["time"].values
    last = (t >= start - 1e-9) & (t <= end + 1e-9)         # the series rows of the fields window
    n_free = float(ds["n_free_particles"])
    cond = condition(ds)
    if cond != "dry":
        wet = ds["wet_coordination_number"].transpose("r", "z").values
        out["bridges_per_grain"] = zone_mean(wet, weight, np.ones_like(band))
        liquid = np.nan_to_num(ds["liquid_volume"].transpose("r", "z").values)
        solid = weight
        for zone, mask in (("band", band), ("outside", outside)):
            m = mask & inner
            out[f"water_{zone}_interior"] = float(liquid[m].sum() / solid[m].sum())
        pressure = {}
        for part in ("capillary", "contact"):
            sigma = ds[f"stress_{part}"].sel(tensor_component=["rr", "pp", "zz"]).mean("tensor_component")
            pressure[part] = zone_mean(sigma.transpose("r", "z").values, weight, band)
        out["cohesion_band"] = -pressure["capillary"] / pressure["contact"]
        windows = water_windows(ds, band, outside, weight, inner)
        quarter = max(1, len(windows["difference"]) // 4)
        out["depletion_end"] = float(np.mean(windows["difference"][-quarter:]))
        out["water_windows"] = windows
        if "water_content_grain_window" in ds:
            grain = water_windows(ds, band, outside, weight, inner, "water_content_grain_window")
            out["depletion_grain_end"] = float(np.mean(grain["difference"][-quarter:]))
            out["water_windows_grain"] = grain
        ruptures = float(ser["bridges_ruptured"].values[last][-1] - ser["bridges_ruptured"].values[last][0])
        strain = rate * (t[last][-1] - t[last][0])
        per_bridge = float(np.mean(ser["liquid_bridge"].values[last] / np.maximum(ser["n_bridges"].values[last], 1)))
        out["ruptures_per_strain"] = ruptures / n_free / strain
        out["liquid_moved_per_strain"] = out["ruptures_per_strain"] * per_bridge
    if cond.startswith("migration"):
        total = ser["liquid_total"].values
        out["liquid_drift"] = float(np.max(np.abs(total - total[0])) / total[0])
    if "surface_band_centre_window" in ds:
        out["band_windows"] = {"time": ds["time_window"].values, "R_c": ds["surface_band_centre_window"].values,
                               "W": ds["surface_band_width_window"].values}
    out["cost_s"] = float(ds["wall_time"])
    out["folder"] = folder
    coords = {name: ds[name].values.item() for name in ("dialect", "steps_per_contact", "seed") if name in ds.coords}
    return out, cond, coords


def load_runs(root):
    """The complete runs under a study's OUT: a list of (observables, condition, coordinates) (see
    ``observables``); settlings and runs without done.json are left out."""
    runs = []
    for name in sorted(os.listdir(root)):
        folder = os.path.join(root, name)
        if name.startswith("settle") or not os.path.isfile(os.path.join(folder, "done.json")):
            continue
        runs.append(observables(folder))
    return runs


def mean_se(values):
    """(mean, seed standard error, n) of the finite values, element-wise for arrays (SE nan for n = 1)."""
    v = np.asarray([x for x in values if x is not None and np.all(np.isfinite(x))], float)
    if len(v) == 0:
        return math.nan, math.nan, 0
    se = v.std(axis=0, ddof=1) / math.sqrt(len(v)) if len(v) > 1 else np.full(v.shape[1:], math.nan)
    return v.mean(axis=0), se, len(v)


def fmt(mean, se, n, scale, digits=3):
    """'mean ± SE (n)' (no ± for one seed, '–' for none), scaled by ``scale``."""
    if n == 0:
        return "–"
    text = f"{mean * scale:.{digits}g}"
    return text + (f" ± {se * scale:.2g}" if n > 1 else "") + f" ({n})"


def applies(name, cond):
    """Whether OBSERVABLES[name] applies to a condition label ('dry', 'fixed …', 'migration …')."""
    which = OBSERVABLES[name][3]
    return not (which == "wet" and cond == "dry" or which == "migration" and not cond.startswith("migration"))


def markdown_table(groups):
    """One row per observable, one column per group (label → list of observables dicts of its seeds,
    the label starting with the condition), mean ± SE (n seeds), and the wall time per run."""
    labels = list(groups)
    lines = ["| observable | " + " | ".join(labels) + " |", "|" + "---|" * (len(labels) + 1)]
    for name, (label, unit, scale, _) in OBSERVABLES.items():
        if not any(name in obs for runs in groups.values() for obs in runs):
            continue
        cells = [fmt(*mean_se([obs.get(name) for obs in groups[g]]), scale) if applies(name, g) else ""
                 for g in labels]
        lines.append(f"| {label} [{unit}] | " + " | ".join(cells) + " |")
    cost = [fmt(*mean_se([obs["cost_s"] / 60 for obs in groups[g]]), 1.0, 2) for g in labels]
    lines.append("| wall time per run [min] | " + " | ".join(cost) + " |")
    return "\n".join(lines)
