"""The time-step error budget of the mini cell from the runs of studies/timestep/study.toml.

    python studies/timestep/figures.py [OUT]      # OUT: the study's run folder (default studies/results/timestep)
    python studies/timestep/figures.py OUT --check K

For every condition (dry, fixed 20 nl, migration at the water content of the same seed's fixed run) and
resolution (dt = t_c/k) it takes the observables of each seed's run (``observables``) and
(``statistics``): the seed-to-seed scatter s pooled over the resolutions, the noise floor s/sqrt(n) of the
reference k = 50, each resolution's difference from the reference and its z = Δ / (s sqrt(1/n_k + 1/n_50)),
and the trend: the slope of the observable against dt/t_c with one offset per seed, and the shift from
t_c/50 it predicts at each k. Writes studies/timestep/figures/budget.md (the tables), budget.json (the
numbers) and docs/figures/timestep-budget.png. Runs still missing are left out (the tables count the
seeds), but a run folder without every resolution of the committed budget.json does not replace it. With ``--check K`` it compares the runs at t_c/K in OUT with the reference runs there, beside the
trend of the committed budget.json, and writes figures/check-spcK.md instead (``check``).
"""
import json
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from observables import OBSERVABLES, load_runs  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
DEFAULT_OUT = os.path.join(ROOT, "studies", "results", "timestep")
FIG = os.path.join(HERE, "figures")
DOC_FIG = os.path.join(ROOT, "docs", "figures", "timestep-budget.png")
REFERENCE = 50.0
RESOLUTIONS = (50.0, 30.0, 25.0, 20.0, 15.0, 10.0)     # the study's dt = t_c/k, reference first
CONDITIONS = ("dry", "fixed 20 nl", "migration 20 nl")

PROFILES = ("R_c_z", "W_z")
CHECKS = ("liquid_drift",)      # a bound to hold at every dt, not an observable with seed noise: its largest value


def load(root):
    """(condition, k, seed) → observables of every complete run."""
    return {(cond, float(c["steps_per_contact"]), int(c["seed"])): obs for obs, cond, c in load_runs(root)}


def statistics(data):
    """``data``: resolution k → {seed: value}. The seed-to-seed scatter pooled over the resolutions (each
    resolution's own mean removed: a dt effect moves the mean, not the scatter), the noise floor (its
    standard error for the reference's seeds), every resolution's difference from the reference and its z,
    and the trend: the slope b of value against dt/t_c = 1/k with a free offset per seed (the runs of one
    seed start from one filling), its t-value, and the shift b (1/k − 1/50) it predicts at each k."""
    data = {k: {s: v for s, v in d.items() if np.isfinite(v)} for k, d in data.items()}
    data = {k: d for k, d in data.items() if d}
    if REFERENCE not in data or len(data[REFERENCE]) < 2:
        return None
    means = {k: float(np.mean(list(d.values()))) for k, d in data.items()}
    dof = sum(len(d) - 1 for d in data.values())
    sd = math.sqrt(sum((v - means[k]) ** 2 for k, d in data.items() for v in d.values()) / dof) if dof else math.nan
    n_ref = len(data[REFERENCE])
    out = {"reference": means[REFERENCE], "sd": sd, "floor": sd / math.sqrt(n_ref), "n": {k: len(d) for k, d in data.items()},
           "diff": {}, "z": {}, "shift": {}}
    for k, d in data.items():
        out["diff"][k] = means[k] - means[REFERENCE]
        out["z"][k] = out["diff"][k] / (sd * math.sqrt(1 / len(d) + 1 / n_ref)) if k != REFERENCE and sd > 0 else math.nan
    seeds = sorted({s for d in data.values() for s in d})
    xs, ys = [], []
    for seed in seeds:
        pts = [(1.0 / k, d[seed]) for k, d in data.items() if seed in d]
        if len(pts) > 1:
            x, y = np.array(pts).T
            xs.append(x - x.mean())
            ys.append(y - y.mean())
    b = se_b = math.nan
    if xs:
        x, y = np.concatenate(xs), np.concatenate(ys)
        resid_dof = len(x) - len(xs) - 1
        if np.sum(x ** 2) > 0 and resid_dof > 0:
            b = float(np.sum(x * y) / np.sum(x ** 2))
            se_b = math.sqrt(float(np.sum((y - b * x) ** 2)) / resid_dof / float(np.sum(x ** 2)))
    out.update(slope=b, slope_se=se_b, t=b / se_b if se_b > 0 else math.nan)
    out["shift_se"] = {}
    for k in RESOLUTIONS:
        out["shift"][k] = b * (1.0 / k - 1.0 / REFERENCE)
        out["shift_se"][k] = se_b * abs(1.0 / k - 1.0 / REFERENCE)
    return out


def summarise_heights(per_height):
    """One row for a profile observable from its per-height statistics: root mean squares over the heights
    fitted in every run (floor, differences, z, trend shifts, t)."""
    rows = [st for st in per_height if st is not None and np.isfinite(st["sd"])]
    if not rows:
        return None
    rms = lambda values: float(np.sqrt(np.nanmean(np.square(values))))  # noqa: E731
    ks = rows[0]["n"].keys()
    return {"reference": math.nan, "floor": rms([r["floor"] for r in rows]), "n": rows[0]["n"],
            "diff": {k: rms([r["diff"][k] for r in rows]) for k in ks},
            "z": {k: rms([r["z"][k] for r in rows]) for k in ks},
            "shift": {k: rms([r["shift"][k] for r in rows]) for k in RESOLUTIONS},
            "shift_se": {k: rms([r["shift_se"][k] for r in rows]) for k in RESOLUTIONS},
            "t": rms([r["t"] for r in rows]), "heights": len(rows)}


def applies(name, cond):
    rule = OBSERVABLES[name][3]
    return not (rule == "wet" and cond == "dry" or rule == "migration" and not cond.startswith("migration"))


def budget(runs):
    """(condition, observable) → statistics of that observable over resolutions and seeds."""
    table = {}
    for cond in CONDITIONS:
        keys = [key for key in runs if key[0] == cond]
        if not keys:
            continue
        for name in OBSERVABLES:
            if not applies(name, cond):
                continue
            if name in PROFILES:
                nz = len(runs[keys[0]][name + "_profile"])
                st = summarise_heights([statistics(_by_k(runs, keys, lambda o, h=h: o[name + "_profile"][h]))
                                        for h in range(nz)])
            elif name in CHECKS:
                values = {k: max(runs[key][name] for key in keys if key[1] == k) for k in {key[1] for key in keys}}
                st = {"largest": values}
            else:
                st = statistics(_by_k(runs, keys, lambda o: o.get(name, math.nan)))
            if st is not None:
                table[(cond, name)] = st
    return table


def _by_k(runs, keys, get):
    data = {}
    for key in keys:
        data.setdefault(key[1], {})[key[2]] = float(get(runs[key]))
    return data


def fmt(value, scale, digits=3):
    return "–" if value is None or not np.isfinite(value) else f"{value * scale:.{digits}g}"


def tables(table, runs):
    lines = []
    for cond in CONDITIONS:
        resolutions = sorted({k[1] for k in runs if k[0] == cond}, reverse=True)
        others = [k for k in resolutions if k != REFERENCE]
        if REFERENCE not in resolutions:
            continue
        lines += [f"### {cond}", "",
                  "| observable | unit | t_c/50: mean ± noise floor | " + " | ".join(
                      f"t_c/{k:g}: Δ (z)" for k in others) + " | trend: shift at t_c/10 ± SE (t of the slope) |",
                  "|---|---|---|" + "---|" * len(others) + "---|"]
        for name, (label, unit, scale, _) in OBSERVABLES.items():
            st = table.get((cond, name))
            if st is None:
                continue
            if name in CHECKS:
                cells = [f"largest {fmt(st['largest'].get(k), scale, 2)}" for k in others]
                lines.append(f"| {label} | {unit} | largest {fmt(st['largest'][REFERENCE], scale, 2)} | "
                             + " | ".join(cells) + " | – |")
                continue
            head = (f"RMS floor {fmt(st['floor'], scale, 2)} ({st['heights']} heights)" if name in PROFILES
                    else f"{fmt(st['reference'], scale)} ± {fmt(st['floor'], scale, 2)}")
            cells = [f"{fmt(st['diff'].get(k, math.nan), scale, 2)} ({fmt(st['z'].get(k, math.nan), 1.0, 2)})"
                     for k in others]
            lines.append(f"| {label} | {unit} | {head} | " + " | ".join(cells)
                         + f" | {fmt(st['shift'][10.0], scale, 2)} ± {fmt(st['shift_se'][10.0], scale, 2)} "
                         f"({fmt(st['t'], 1.0, 2)}) |")
        seeds = " | ".join(f"t_c/{k:g}: {sum(1 for r in runs if r[0] == cond and r[1] == k)}" for k in resolutions)
        cost = " | ".join(f"t_c/{k:g}: {np.mean([o['cost_s'] for r, o in runs.items() if r[0] == cond and r[1] == k]):.0f} s"
                          for k in resolutions)
        lines += ["", f"Seeds: {seeds}. Mean wall time per run (3 s of shear, one thread): {cost}", ""]
    return "\n".join(lines)


def verdict(table):
    """Per resolution: the z of every scalar observable (largest |z|, how many beyond 2, χ² = Σ z² and its
    p-value under no dt effect) and the trend's predicted shift in units of the noise floor (the largest,
    and which observable)."""
    from scipy.stats import chi2
    out = {}
    for k in RESOLUTIONS[1:]:
        zs, shifts = [], []
        for (cond, name), st in table.items():
            if name in CHECKS:
                continue
            if name not in PROFILES and np.isfinite(st["z"].get(k, math.nan)):
                zs.append(st["z"][k])
            if st["floor"] > 0 and np.isfinite(st["shift"][k]):
                shifts.append((abs(st["shift"][k]) / st["floor"], f"{cond}: {OBSERVABLES[name][0]}"))
        zs = np.array(zs)
        worst = max(shifts) if shifts else (math.nan, "")
        out[k] = {"n": len(zs), "max_abs_z": float(np.max(np.abs(zs))) if len(zs) else math.nan,
                  "over_2": int(np.sum(np.abs(zs) > 2)), "chi2": float(np.sum(zs ** 2)),
                  "p_value": float(chi2.sf(np.sum(zs ** 2), len(zs))) if len(zs) else math.nan,
                  "largest_shift_in_floors": worst[0], "largest_shift_of": worst[1],
                  "shifts_over_1_floor": int(sum(1 for v, _ in shifts if v > 1))}
    return out


def figure(table, path):
    """Per condition: each observable's trend shift |b (1/k − 1/50)| in units of its noise floor against
    the resolution, and its measured |z|."""
    import matplotlib
    import matplotlib.ticker
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(CONDITIONS), figsize=(12, 4.6), sharey=True)
    colours = plt.get_cmap("tab20")(np.linspace(0, 1, len(OBSERVABLES)))
    for ax, cond in zip(axes, CONDITIONS):
        ax.set_prop_cycle(color=colours)
        for name, (label, _, _, _) in OBSERVABLES.items():
            st = table.get((cond, name))
            if st is None or name in CHECKS or not st["floor"] > 0:
                continue
            ks = RESOLUTIONS[1:]
            line, = ax.plot(ks, [abs(st["shift"][k]) / st["floor"] for k in ks], "-", lw=0.9, label=label)
            measured = [k for k in ks if np.isfinite(st["z"].get(k, math.nan))]
            ax.plot(measured, [abs(st["z"][k]) for k in measured], "o", ms=3, color=line.get_color())
        ax.axhline(1.0, color="k", lw=0.8, ls="--")
        ax.set_xscale("log")
        ax.set_xticks(RESOLUTIONS)
        ax.set_xticklabels([f"t_c/{k:g}" for k in RESOLUTIONS])
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel("time step")
        ax.set_title(cond, fontsize=10)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("lines: trend shift from t_c/50 / noise floor\npoints: |measured difference| / its SE")
    handles, labels = axes[-1].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=7, loc="lower center", ncol=6, frameon=False)
    fig.tight_layout(rect=(0, 0.16, 1, 1))
    fig.savefig(path, dpi=130)
    plt.close(fig)


def check(root, k):
    """The runs at t_c/k in ``root`` against the reference runs there, beside the trend of the committed
    budget (figures/budget.json, fitted over its resolutions). Per observable: the measured difference Δ
    from t_c/50 and its z (seed scatter pooled over these two resolutions), Δ in units of the budget's noise
    floor, the shift at k, b (1/k − 1/50) in floors, of the budget's trend, of these runs' own (paired by
    seed, with its t) and of the two slopes combined (weighted by 1/SE²; scalar observables); then, over the
    scalar observables, χ² = Σ z² with its p-value, and how far these runs' reference means lie from the
    budget's (in floors: 0 when the code gives the same trajectories)."""
    from scipy.stats import chi2
    runs = {key: obs for key, obs in load(root).items() if key[1] in (REFERENCE, k)}
    table = budget(runs)
    with open(os.path.join(FIG, "budget.json")) as fh:
        committed = {(r["condition"], r["observable"]): r for r in json.load(fh)["rows"]}
    first = RESOLUTIONS[1]
    step = 1.0 / k - 1.0 / REFERENCE
    lever = step / (1.0 / first - 1.0 / REFERENCE)         # the budget's shift at ``first`` scaled to k
    lines = [f"| condition | observable | unit | Δ at t_c/{k:g} (z) | Δ / budget floor | trend shift / floor: "
             f"budget | these runs (t) | combined | reference − budget's reference [floors] |",
             "|---|---|---|---|---|---|---|---|---|"]
    zs, trend_shifts, combined_shifts, refs = [], [], [], []
    for (cond, name), st in table.items():
        old = committed.get((cond, name))
        if name in CHECKS or old is None or not old["floor"] > 0:
            continue
        label, unit, scale, _ = OBSERVABLES[name]
        trend = abs(old["shift"][str(first)]) * lever / old["floor"]
        trend_shifts.append((trend, f"{cond}: {label}"))
        own = abs(st["shift"][k]) / old["floor"]
        ref = combined = math.nan
        if name not in PROFILES:
            zs.append(st["z"][k])
            ref = (st["reference"] - old["reference"]) / old["floor"]
            refs.append(abs(ref))
            w_old, w_new = old["slope_se"] ** -2, st["slope_se"] ** -2
            combined = abs(old["slope"] * w_old + st["slope"] * w_new) / (w_old + w_new) * step / old["floor"]
            combined_shifts.append((combined, f"{cond}: {label}"))
        lines.append(f"| {cond} | {label} | {unit} | {fmt(st['diff'][k], scale, 2)} ({fmt(st['z'][k], 1.0, 2)}) | "
                     f"{fmt(abs(st['diff'][k]) / old['floor'], 1.0, 2)} | {trend:.2f} | {own:.2f} "
                     f"({fmt(st['t'], 1.0, 2)}) | {fmt(combined, 1.0, 2)} | {fmt(ref, 1.0, 2)} |")
    zs = np.array(zs)
    worst, worst_combined = max(trend_shifts), max(combined_shifts)
    lines += ["", f"Scalar observables: {len(zs)}; largest |z| {np.max(np.abs(zs)):.2f}, |z| > 2: "
              f"{int(np.sum(np.abs(zs) > 2))}, χ² = {np.sum(zs ** 2):.1f} (p = {chi2.sf(np.sum(zs ** 2), len(zs)):.2g}); "
              f"largest trend shift at t_c/{k:g}: budget {worst[0]:.2f} floors ({worst[1]}), combined "
              f"{worst_combined[0]:.2f} floors ({worst_combined[1]}); largest |reference − budget's reference|: "
              f"{max(refs):.2g} floors.", ""]
    for cond in CONDITIONS:
        costs = {kk: np.mean([o["cost_s"] for r, o in runs.items() if r[0] == cond and r[1] == kk]) for kk in (REFERENCE, k)}
        lines.append(f"{cond}: mean wall time per run (3 s of shear, one thread) t_c/50 {costs[REFERENCE]:.0f} s, "
                     f"t_c/{k:g} {costs[k]:.0f} s.")
    text = "\n".join(lines) + "\n"
    with open(os.path.join(FIG, f"check-spc{k:g}.md"), "w") as fh:
        fh.write(text)
    print(text)


def main(root=DEFAULT_OUT):
    os.makedirs(FIG, exist_ok=True)
    runs = load(root)
    committed = os.path.join(FIG, "budget.json")
    if os.path.isfile(committed):
        with open(committed) as fh:
            had = {float(k) for k in json.load(fh)["verdict"]}
        missing = sorted(had - {key[1] for key in runs}, reverse=True)
        if missing:
            sys.exit(f"figures.py: {root} has no runs at t_c/{', t_c/'.join(f'{k:g}' for k in missing)}, which "
                     f"{committed} was made with; it is kept (compare one resolution with --check K)")
    table = budget(runs)
    verdicts = verdict(table)
    text = tables(table, runs) + "\n### Verdict per resolution\n\n| dt | z values | largest abs z | abs z > 2 | χ² | p | " \
        "largest trend shift / floor | of | shifts > 1 floor |\n|---|---|---|---|---|---|---|---|---|\n" + "\n".join(
            f"| t_c/{k:g} | {v['n']} | {v['max_abs_z']:.2f} | {v['over_2']} | {v['chi2']:.1f} | {v['p_value']:.2g} | "
            f"{v['largest_shift_in_floors']:.2f} | {v['largest_shift_of']} | {v['shifts_over_1_floor']} |"
            for k, v in verdicts.items()) + "\n"
    with open(os.path.join(FIG, "budget.md"), "w") as fh:
        fh.write(text)
    with open(os.path.join(FIG, "budget.json"), "w") as fh:
        json.dump({"rows": [dict(condition=c, observable=n, **{key: ({str(k): v for k, v in val.items()}
                                                                     if isinstance(val, dict) else val)
                                                                for key, val in st.items()})
                            for (c, n), st in table.items()],
                   "verdict": {str(k): v for k, v in verdicts.items()}}, fh, indent=1)
    figure(table, DOC_FIG)
    print(text)


if __name__ == "__main__":
    if "--check" in sys.argv:
        at = sys.argv.index("--check")
        check(sys.argv[1] if at > 1 else DEFAULT_OUT, float(sys.argv[at + 1]))
    else:
        main(*sys.argv[1:])
