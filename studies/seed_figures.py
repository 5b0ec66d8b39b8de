"""The figures of a split-bottom study over seeds that the studies share (studies/wetting,
studies/code-comparison): each takes ``table`` (a label → the observables of its seeds, studies/observables.py)
and the folder to write to, and draws every curve as the mean over the seeds with the seed standard error.
"""
import math
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402

from observables import fmt, markdown_table, mean_se  # noqa: E402
from wetdem.analysis import erf_profile  # noqa: E402

DPI = 90


def depletion(table, folder):
    """The band-minus-outside water content (away from the walls) against strain, mean ± SE over seeds, binned
    two ways (bridges at their middles; each grain's liquid at its centre, where the runs have it), and a line
    per wet condition and binning: its end value (last quarter of the windows) in standard errors."""
    wet = {c: runs for c, runs in table.items() if not c.startswith("dry")}
    lines = []
    if not wet:
        return lines
    binnings = (("water_windows", "depletion_end", "bridges at their middles"),
                ("water_windows_grain", "depletion_grain_end", "each grain's liquid at its centre"))
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 4.0), sharey=True)
    colors = plt.cm.viridis(np.linspace(0, 0.9, max(len(wet), 1)))
    for ax, (key, end_key, label) in zip(axes, binnings):
        for (cond, runs), color in zip(wet.items(), colors):
            have = [obs for obs in runs if key in obs]
            if not have:
                continue
            windows = [obs[key] for obs in have]
            strain = np.mean([w["time"] * obs["strain_rate_band"] for w, obs in zip(windows, have)], axis=0)
            # window by window over the seeds that have it (a run resumed from a checkpoint made before the
            # per-grain channel has it only in the windows after the resume)
            per_window = [mean_se([w["difference"][k] for w in windows]) for k in range(len(strain))]
            mean, se, counts = (np.array(v, float) for v in zip(*per_window))
            if counts.max() == 0:
                continue
            style = "s--" if cond.startswith("migration") else "o-"
            n = f"{counts.min():.0f}" if counts.min() == counts.max() else f"{counts.min():.0f}–{counts.max():.0f}"
            ax.errorbar(strain, 100 * mean, yerr=np.where(counts > 1, 100 * se, np.nan), fmt=style, ms=3, lw=1,
                        capsize=2, color="crimson" if "dry walls" in cond else color, label=f"{cond} ({n})")
            end, end_se, n_end = mean_se([obs[end_key] for obs in have])
            sigmas = abs(end) / end_se if n_end > 1 and end_se > 0 else math.nan
            lines.append(f"- {cond}, {label}: band − outside, away from the walls, over the last quarter of the "
                         f"windows (strain {strain[-len(strain) // 4]:.1f}–{strain[-1]:.1f}): "
                         f"{fmt(end, end_se, n_end, 100.0)} % water content"
                         + ("" if not np.isfinite(sigmas) else f", {sigmas:.1f} standard errors"))
        ax.axhline(0, color="grey", lw=0.6)
        ax.set_xlabel("strain in the band γ")
        ax.set_title(label, fontsize=9)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("water content, band − outside [%]")
    fig.suptitle("liquid depletion of the shear band, away from the walls (mean ± SE over seeds)", fontsize=9)
    fig.tight_layout()
    fig.savefig(os.path.join(folder, "depletion.png"), dpi=DPI)
    plt.close(fig)
    return lines


def saturating(strain, start, end, scale):
    """Δ(γ) = Δ_∞ + (Δ_0 − Δ_∞) exp(−γ/γ_0): a depletion that approaches a steady value over γ_0 strain units,
    the shape of Mani et al.'s diffusion picture (PRL 108 (2012) 248001: liquid driven out of the band by the
    gradient of the rupture rate, a steady profile after tens of strain units)."""
    return end + (start - end) * np.exp(-strain / scale)


def approach(table):
    """A line per wet condition and binning: ``saturating`` fitted to each seed's band − outside windows
    (scipy.optimize.curve_fit), its Δ_∞ and γ_0 as mean ± SE over the seeds (a seed's windows are correlated in
    time, so the seeds, not the windows, give the error); γ_0 beyond the run's strain means still unsaturated."""
    from scipy.optimize import curve_fit
    lines = []
    for cond, runs in table.items():
        if cond.startswith("dry"):
            continue
        for key, label in (("water_windows", "bridges at their middles"),
                           ("water_windows_grain", "each grain's liquid at its centre")):
            fits = []
            for obs in runs:
                windows = obs.get(key)
                if windows is None or not np.all(np.isfinite(windows["difference"])):
                    continue
                strain = windows["time"] * obs["strain_rate_band"]
                d = windows["difference"]
                try:
                    p, _ = curve_fit(saturating, strain, d, p0=(d[0], d[-1], 0.3 * strain[-1]),
                                     bounds=([-1, -1, 0.1], [1, 1, 100 * strain[-1]]))
                except RuntimeError:
                    continue
                fits.append((p, strain[-1]))
            if not fits:
                continue
            end = mean_se([p[1] for p, _ in fits])
            scale = mean_se([p[2] for p, _ in fits])
            longest = max(g for _, g in fits)
            lines.append(f"- {cond}, {label}: Δ_∞ = {fmt(*end, 100.0)} % points, γ_0 = {fmt(*scale, 1.0)} strain "
                         "units" + (f" (beyond the runs' {longest:.0f}: not yet steady)" if scale[0] > longest else ""))
    return lines


def surface_profiles(table, folder):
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
    fig.savefig(os.path.join(folder, "surface_profiles.png"), dpi=DPI)
    plt.close(fig)


def contact_numbers(table, folder):
    """P(Z) in and outside the band per condition, mean ± SE over seeds (at the study's 3 rpm: the band's
    P(Z) depends on the rate, docs/studies.md; studies/wetting/contacts has the 1 rpm runs)."""
    fig, axes = plt.subplots(1, 2, figsize=(7.6, 3.2), sharey=True)
    colors = plt.cm.viridis(np.linspace(0, 0.9, max(len(table), 1)))
    for ax, zone in zip(axes, ("band", "outside")):
        for (cond, runs), color in zip(table.items(), colors):
            probabilities = []
            for obs in runs:
                with xr.open_dataset(os.path.join(obs["folder"], "study.nc")) as ds:
                    z = ds["contact_number"].values
                    probabilities.append(ds["contact_number_probability"].sel(zone=zone).values.ravel())
            mean, se, n = mean_se(probabilities)
            ax.errorbar(z, mean, yerr=None if n < 2 else se, fmt="o-", ms=2.5, lw=1, capsize=1.5, color=color,
                        label=f"{cond} ({n})")
        ax.set_xlim(-0.5, 12.5)
        ax.set_xlabel("contact number Z")
        ax.set_title(("in" if zone == "band" else "outside") + " the shear band", fontsize=9)
    axes[0].set_ylabel("P(Z)")
    axes[1].legend(fontsize=6.5)
    fig.tight_layout()
    fig.savefig(os.path.join(folder, "contact_number.png"), dpi=DPI)
    plt.close(fig)


def band_in_time(table, folder):
    """The surface band's R_c and W per time window against strain (mean ± SE over the seeds that have the
    windows), and a line per condition: how far the first window lies from the second half of the run, and
    the drift between the two halves after it (each seed's second-half mean minus its first-half mean, mean ±
    SE over the seeds): a drift within its error means the band is steady after the first window."""
    lines = []
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 3.8))
    colors = plt.cm.viridis(np.linspace(0, 0.9, max(len(table), 1)))
    for (cond, runs), color in zip(table.items(), colors):
        have = [obs for obs in runs if "band_windows" in obs]
        if not have:
            continue
        strain = np.mean([obs["band_windows"]["time"] * obs["strain_rate_band"] for obs in have], axis=0)
        half = len(strain) // 2
        for ax, key in zip(axes, ("R_c", "W")):
            series = [obs["band_windows"][key] for obs in have]
            mean, se, n = mean_se(series)
            if n == 0:
                continue
            ax.errorbar(strain, 1e3 * mean, yerr=None if n < 2 else 1e3 * se, fmt="o-", ms=3, lw=1, capsize=2,
                        color=color, label=f"{cond} ({n})")
            first = mean_se([v[0] - np.nanmean(v[half:]) for v in series])
            drift = mean_se([np.nanmean(v[half:]) - np.nanmean(v[1:half]) for v in series])
            scatter = ""
            if n == 1:      # one run: the drift against the scatter of its windows about each half's mean
                a, b = series[0][1:half], series[0][half:]
                se = math.sqrt(np.nanvar(a, ddof=1) / np.isfinite(a).sum() + np.nanvar(b, ddof=1) / np.isfinite(b).sum())
                scatter = f" (± {1e3 * se:.2g} from the scatter of the windows about their half's mean)"
            lines.append(f"- {cond}, surface {key}: the first window (strain 0–{strain[0] * 2:.1f}) "
                         f"{fmt(*first, 1e3)} mm from the second half's mean; drift from the first half "
                         f"(after it) to the second: {fmt(*drift, 1e3)} mm{scatter}")
    for ax, label in zip(axes, ("surface $R_c$ [mm]", "surface $W$ [mm]")):
        ax.set_xlabel("strain in the band γ")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    if axes[0].get_legend_handles_labels()[0]:
        axes[0].legend(fontsize=7)
    fig.suptitle("the surface band per time window (erf fit of each window's ω/Ω; mean ± SE over seeds)", fontsize=9)
    fig.tight_layout()
    fig.savefig(os.path.join(folder, "band_in_time.png"), dpi=DPI)
    plt.close(fig)
    return lines


def common_outputs(table, folder, lines):
    """What every split-bottom study draws and writes: the surface profiles and P(Z) figures, and
    ``folder``/numbers.md (the observables' table, then ``lines``), also printed."""
    surface_profiles(table, folder)
    contact_numbers(table, folder)
    text = markdown_table(table) + "\n\n" + "\n".join(lines)
    with open(os.path.join(folder, "numbers.md"), "w") as fh:
        fh.write(text + "\n")
    print(text)
