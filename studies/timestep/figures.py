"""The time-step error budget of the mini cell from the runs of studies/timestep/study.toml.

    python studies/timestep/figures.py [OUT]      # OUT: the study's run folder (default studies/runs/timestep)

For every condition (dry, fixed 20 nl, migration at the water content of the same seed's fixed run) and
resolution (dt = t_c/k) it takes the observables of each seed's run (``observables``), their mean and
seed-to-seed standard error (the noise floor: the standard error at the reference k = 50), and each
resolution's difference from the reference in units of the standard error of that difference,
z = (mean_k − mean_50) / sqrt(SE_k² + SE_50²). Writes studies/timestep/figures/budget.md (the tables),
budget.json (the numbers) and docs/figures/timestep-budget.png (|z| against cost). Runs still missing are
left out (the tables say how many seeds each entry has).
"""
import json
import math
import os
import re
import sys

import numpy as np
import xarray as xr

from wetdem.analysis import band_mask

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
DEFAULT_OUT = os.path.join(ROOT, "studies", "runs", "timestep")
FIG = os.path.join(HERE, "figures")
DOC_FIG = os.path.join(ROOT, "docs", "figures", "timestep-budget.png")
REFERENCE = 50.0
WALL_BINS = 2            # bins next to the cylinders and the bottom left out of the "away from the walls" zones
CONDITIONS = ("dry", "fixed 20 nl", "migration 20 nl")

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
}
PROFILES = ("R_c_z", "W_z")
CHECKS = ("liquid_drift",)      # a bound to hold at every dt, not an observable with seed noise: its largest value


def condition(ds):
    mode = str(ds["mode"].values)
    if mode == "migration":
        return "migration 20 nl"
    return "dry" if float(ds["bridge_volume"]) == 0 else "fixed 20 nl"


def interior(nr, nz):
    keep = np.ones((nr, nz), bool)
    keep[:WALL_BINS, :] = keep[-WALL_BINS:, :] = False
    keep[:, :WALL_BINS] = False
    return keep


def zone_mean(field, weight, mask):
    w = np.where(mask & np.isfinite(field), weight, 0.0)
    return float(np.sum(np.nan_to_num(field) * w) / np.sum(w)) if np.sum(w) > 0 else math.nan


def observables(folder):
    """The observables of one run (its study.nc and series.nc): a dict name → value (R_c_z and W_z also
    as the per-height arrays ``R_c_z_profile``, ``W_z_profile``), the condition and the resolution."""
    ds = xr.open_dataset(os.path.join(folder, "study.nc")).load().squeeze()
    ser = xr.open_dataset(os.path.join(folder, "series.nc"), decode_times=False).load()
    r, z = ds["r"].values, ds["z"].values
    centre, width = ds["band_centre"].values, ds["band_width"].values
    band = band_mask(r, z, centre, width)
    outside = ~band & np.isfinite(centre)[None, :]
    weight = np.nan_to_num((ds["solid_fraction"] * ds["bin_volume"]).transpose("r", "z").values)
    inner = interior(len(r), len(z))
    p = ds["contact_number_probability"]
    zc = ds["contact_number"].values
    out = {"surface_R_c": float(ds["surface_band_centre"]), "surface_W": float(ds["surface_band_width"]),
           "R_c_z_profile": centre, "W_z_profile": width}
    for zone in ("band", "outside"):
        prob = p.sel(zone=zone).values
        out[f"Z_{zone}"] = float(np.sum(prob * zc))
        out[f"P3_{zone}"] = float(np.sum(prob[zc <= 3]))
    field = {name: ds[name].transpose("r", "z").values for name in ("friction_coefficient", "shear_rate")}
    out["mu_band"] = zone_mean(field["friction_coefficient"], weight, band)
    rate = zone_mean(field["shear_rate"], weight, band)
    out["strain_rate_band"] = rate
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
        ruptures = float(ser["bridges_ruptured"].values[last][-1] - ser["bridges_ruptured"].values[last][0])
        strain = rate * (t[last][-1] - t[last][0])
        per_bridge = float(np.mean(ser["liquid_bridge"].values[last] / np.maximum(ser["n_bridges"].values[last], 1)))
        out["ruptures_per_strain"] = ruptures / n_free / strain
        out["liquid_moved_per_strain"] = out["ruptures_per_strain"] * per_bridge
    if cond == "migration 20 nl":
        total = ser["liquid_total"].values
        out["liquid_drift"] = float(np.max(np.abs(total - total[0])) / total[0])
    out["cost_s"] = float(ds["wall_time"])
    return out, cond, float(ds["steps_per_contact"]), int(ds["seed"])


def load(root):
    runs = {}
    for name in sorted(os.listdir(root)):
        folder = os.path.join(root, name)
        if name.startswith("settle") or not os.path.isfile(os.path.join(folder, "done.json")):
            continue
        obs, cond, spc, seed = observables(folder)
        runs[(cond, spc, seed)] = obs
    return runs


def rms_profile(profiles):
    """The seed mean of per-height profiles, and their per-height standard error."""
    a = np.array(profiles)
    return np.nanmean(a, axis=0), np.nanstd(a, axis=0, ddof=1) / np.sqrt(np.sum(np.isfinite(a), axis=0))


def budget(runs):
    """Per (condition, resolution, observable): n, mean, SE; and z against the reference. The profiles
    R_c(z), W(z): z is the RMS over heights of the per-height z (heights fitted in every run)."""
    table = {}
    for cond in CONDITIONS:
        resolutions = sorted({k[1] for k in runs if k[0] == cond}, reverse=True)
        for spc in resolutions:
            seeds = [runs[k] for k in runs if k[0] == cond and k[1] == spc]
            ref = [runs[k] for k in runs if k[0] == cond and k[1] == REFERENCE]
            for name, (_, _, _, applies) in OBSERVABLES.items():
                if applies == "wet" and cond == "dry" or applies == "migration" and not cond.startswith("migration"):
                    continue
                row = {"n": len(seeds), "cost_s": float(np.mean([s["cost_s"] for s in seeds]))}
                if name in PROFILES:
                    mean, se = rms_profile([s[name + "_profile"] for s in seeds])
                    rmean, rse = rms_profile([s[name + "_profile"] for s in ref])
                    with np.errstate(invalid="ignore", divide="ignore"):
                        zs = (mean - rmean) / np.hypot(se, rse)
                    ok = np.isfinite(zs)
                    row.update(mean=float(np.sqrt(np.mean((mean - rmean)[ok] ** 2))) if ok.any() else math.nan,
                               se=float(np.sqrt(np.mean(rse[ok] ** 2))) if ok.any() else math.nan,
                               z=float(np.sqrt(np.mean(zs[ok] ** 2))) if ok.any() and len(seeds) > 1 else math.nan,
                               profile=mean.tolist(), profile_se=se.tolist())
                else:
                    vals = np.array([s.get(name, math.nan) for s in seeds], float)
                    rvals = np.array([s.get(name, math.nan) for s in ref], float)
                    se = float(np.std(vals, ddof=1) / math.sqrt(len(vals))) if len(vals) > 1 else math.nan
                    rse = float(np.std(rvals, ddof=1) / math.sqrt(len(rvals))) if len(rvals) > 1 else math.nan
                    diff = float(np.mean(vals) - np.mean(rvals))
                    row.update(mean=float(np.mean(vals)), se=se, diff=diff, max=float(np.max(vals)),
                               z=diff / math.hypot(se, rse) if spc != REFERENCE and se > 0 and rse > 0
                               and name not in CHECKS else math.nan)
                table[(cond, spc, name)] = row
    return table


def fmt(value, scale, digits=3):
    return "–" if value is None or not np.isfinite(value) else f"{value * scale:.{digits}g}"


def tables(table):
    lines = []
    for cond in CONDITIONS:
        resolutions = sorted({k[1] for k in table if k[0] == cond}, reverse=True)
        if not resolutions:
            continue
        lines += [f"### {cond}", "",
                  "| observable | unit | t_c/50: mean ± SE (seeds) | " + " | ".join(
                      f"t_c/{k:g}: Δ (z)" for k in resolutions if k != REFERENCE) + " |",
                  "|---|---|---|" + "---|" * (len(resolutions) - 1)]
        for name, (label, unit, scale, _) in OBSERVABLES.items():
            ref = table.get((cond, REFERENCE, name))
            if ref is None:
                continue
            if name in CHECKS:
                head = f"largest {fmt(ref['max'], scale, 2)} ({ref['n']})"
            elif name in PROFILES:
                head = f"SE {fmt(ref['se'], scale)} ({ref['n']})"
            else:
                head = f"{fmt(ref['mean'], scale)} ± {fmt(ref['se'], scale, 2)} ({ref['n']})"
            cells = []
            for k in resolutions:
                if k == REFERENCE:
                    continue
                row = table[(cond, k, name)]
                if name in CHECKS:
                    cells.append(f"largest {fmt(row['max'], scale, 2)} (n={row['n']})")
                    continue
                delta = row["mean"] if name in PROFILES else row["diff"]
                cells.append(f"{fmt(delta, scale, 2)} ({fmt(row['z'], 1.0, 2)}, n={row['n']})")
            lines.append(f"| {label} | {unit} | {head} | " + " | ".join(cells) + " |")
        cost = " | ".join(f"t_c/{k:g}: {table[(cond, k, 'surface_R_c')]['cost_s']:.0f} s" for k in resolutions)
        lines += ["", f"Mean wall time per run (3 s of shear, one thread): {cost}", ""]
    return "\n".join(lines)


def verdict(table):
    """Per resolution: the largest |z| over all conditions and observables, how many exceed 1 and 2, and
    χ² = Σ z² against its expectation (the number of z) under no dt effect."""
    out = {}
    for spc in sorted({k[1] for k in table if k[1] != REFERENCE}, reverse=True):
        zs = np.array([row["z"] for (c, k, n), row in table.items() if k == spc and n not in PROFILES
                       and np.isfinite(row["z"])])
        prof = np.array([row["z"] for (c, k, n), row in table.items() if k == spc and n in PROFILES
                         and np.isfinite(row["z"])])
        if not len(zs):
            continue
        out[spc] = {"n": len(zs), "max_abs_z": float(np.max(np.abs(zs))), "over_1": int(np.sum(np.abs(zs) > 1)),
                    "over_2": int(np.sum(np.abs(zs) > 2)), "chi2": float(np.sum(zs ** 2)),
                    "profiles_rms_z": prof.tolist()}
        try:
            from scipy.stats import chi2
            out[spc]["p_value"] = float(chi2.sf(out[spc]["chi2"], len(zs)))
        except ImportError:
            pass
    return out


def figure(table, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(CONDITIONS), figsize=(12, 3.8), sharey=True)
    for ax, cond in zip(axes, CONDITIONS):
        resolutions = sorted({k[1] for k in table if k[0] == cond and k[1] != REFERENCE}, reverse=True)
        for name, (label, _, _, _) in OBSERVABLES.items():
            pts = [(table[(cond, k, name)]["cost_s"], abs(table[(cond, k, name)]["z"])) for k in resolutions
                   if (cond, k, name) in table and np.isfinite(table[(cond, k, name)]["z"])]
            if pts:
                x, y = zip(*pts)
                ax.plot(x, y, "o-", ms=3, lw=0.8, label=label) if name not in CHECKS else None
        for k in resolutions:
            if (cond, k, "surface_R_c") in table:
                ax.annotate(f"t_c/{k:g}", (table[(cond, k, "surface_R_c")]["cost_s"], 0.02), fontsize=7,
                            rotation=90, va="bottom")
        ax.axhline(1.0, color="k", lw=0.8, ls="--")
        ax.axhline(2.0, color="k", lw=0.8, ls=":")
        ax.set_xlabel("wall time per run [s] (3 s of shear, one thread)")
        ax.set_title(cond, fontsize=10)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("|difference from t_c/50| / its standard error")
    axes[-1].legend(fontsize=6, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(root=DEFAULT_OUT):
    os.makedirs(FIG, exist_ok=True)
    runs = load(root)
    table = budget(runs)
    verdicts = verdict(table)
    text = tables(table) + "\n### Verdict per resolution\n\n| dt | z values | max abs z | abs z > 1 | abs z > 2 | χ² | p |\n" \
        "|---|---|---|---|---|---|---|\n" + "\n".join(
            f"| t_c/{k:g} | {v['n']} | {v['max_abs_z']:.2f} | {v['over_1']} | {v['over_2']} | {v['chi2']:.1f} | "
            f"{v.get('p_value', math.nan):.2g} |" for k, v in verdicts.items()) + "\n"
    with open(os.path.join(FIG, "budget.md"), "w") as fh:
        fh.write(text)
    with open(os.path.join(FIG, "budget.json"), "w") as fh:
        json.dump({"rows": [dict(condition=c, steps_per_contact=k, observable=n, **row)
                            for (c, k, n), row in table.items()], "verdict": verdicts}, fh, indent=1)
    figure(table, DOC_FIG)
    print(text)


if __name__ == "__main__":
    main(*sys.argv[1:])
