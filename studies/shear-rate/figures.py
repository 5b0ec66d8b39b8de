"""Is the mini cell's flow rate-independent between 1 and 3 rpm? Compares the runs of
studies/shear-rate/study.toml (3 rpm, fields over 0.5-1 s) with those of studies/shear-rate/1rpm/study.toml
(1 rpm, fields over 1.5-3 s: the same strain window), four seeds each, from the same settled packings.

    python studies/shear-rate/figures.py [OUT_3RPM] [OUT_1RPM]

OUT_1RPM may also be studies/results/timestep (its t_c/30 runs: other fillings). For every condition and
observable: the means at both rates and their difference Δ with its z: paired by seed where both rates
ran the same seeds (z = mean(d) / (sd(d)/sqrt(n)), d the per-seed differences), else Δ / sqrt(s₁²/n₁ +
s₃²/n₃). The shear rate in the band is divided by the rotation rate. Writes studies/shear-rate/figures/rate.md
and rate.json.
"""
import hashlib
import json
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from observables import OBSERVABLES, load_runs  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
RUNS = os.path.join(ROOT, "studies", "results")
RPM = {"1 rpm": 1.0, "3 rpm": 3.0}
SCALED = {"strain_rate_band": "per rpm", "ruptures_per_strain": None, "liquid_moved_per_strain": None}
SKIP = ("liquid_drift", "cost_s")


def by_rate(root_3, root_1):
    """rate → condition → observable → {seed: value} (of a timestep run folder: its t_c/30 runs only)."""
    out = {}
    for rate, root in (("3 rpm", root_3), ("1 rpm", root_1)):
        for obs, cond, coords in load_runs(root):
            if float(coords.get("steps_per_contact", 30.0)) != 30.0:
                continue
            for name, value in obs.items():
                if name in OBSERVABLES and name not in SKIP and np.ndim(value) == 0 and np.isfinite(value):
                    scale = 1.0 / RPM[rate] if SCALED.get(name) == "per rpm" else 1.0
                    seeds = out.setdefault(rate, {}).setdefault(cond, {}).setdefault(name, {})
                    seeds[int(coords.get("seed", len(seeds) + 1))] = value * scale
    return out


def same_fillings(root_3, root_1):
    """Whether every seed's settled packing is the same file in both run folders."""
    def packings(root):
        out = {}
        for name in sorted(os.listdir(root)):
            path = os.path.join(root, name, "settled.npz")
            if name.startswith("settle") and os.path.isfile(path):
                with open(path, "rb") as fh:
                    out[name] = hashlib.sha256(fh.read()).hexdigest()
        return out
    first, second = packings(root_3), packings(root_1)
    return bool(first) and first == second


def compare(one, three, paired):
    """The statistics of one observable at the two rates ({seed: value} each), paired by seed if the runs of
    a seed started from one packing; None below two seeds."""
    a, b = np.array(list(one.values())), np.array(list(three.values()))
    if len(a) < 2 or len(b) < 2:
        return None
    paired = paired and sorted(one) == sorted(three)
    if paired:
        d = np.array([three[s] - one[s] for s in sorted(one)])
        se = float(d.std(ddof=1) / math.sqrt(len(d)))
    else:
        se = math.sqrt(a.var(ddof=1) / len(a) + b.var(ddof=1) / len(b))
    diff = float(b.mean() - a.mean())
    return {"1 rpm": float(a.mean()), "1 rpm se": float(a.std(ddof=1) / math.sqrt(len(a))),
            "3 rpm": float(b.mean()), "3 rpm se": float(b.std(ddof=1) / math.sqrt(len(b))),
            "diff": diff, "diff se": se, "paired": paired, "z": diff / se if se > 0 else math.nan,
            "n": [len(a), len(b)]}


def main(root_3=os.path.join(RUNS, "shear-rate"), root_1=os.path.join(RUNS, "shear-rate-1rpm")):
    data = by_rate(root_3, root_1)
    paired = same_fillings(root_3, root_1)
    table = {}
    lines = ["# The mini cell at 1 and 3 rpm over the same strain window", "",
             f"1 rpm runs: {os.path.relpath(root_1, ROOT)} ("
             + ("the same fillings, paired by seed" if paired else "other fillings") + "). Mean ± seed standard error; Δ = 3 rpm − 1 rpm ± its "
             "standard error, z = Δ / that. The shear "
             "rate is divided by the rotation rate in rpm.", ""]
    for cond in sorted(data.get("3 rpm", {})):
        lines += [f"## {cond}", "", "| observable | unit | 1 rpm | 3 rpm | Δ | z |", "|---|---|---|---|---|---|"]
        for name, (label, unit, scale, _) in OBSERVABLES.items():
            one, three = data.get("1 rpm", {}).get(cond, {}).get(name), data["3 rpm"][cond].get(name)
            if one is None or three is None:
                continue
            st = compare(one, three, paired)
            if st is None:
                continue
            table.setdefault(cond, {})[name] = st
            if SCALED.get(name) == "per rpm":
                unit = f"{unit} per rpm"
            lines.append(f"| {label} | {unit} | {st['1 rpm'] * scale:.4g} ± {st['1 rpm se'] * scale:.2g} | "
                         f"{st['3 rpm'] * scale:.4g} ± {st['3 rpm se'] * scale:.2g} | "
                         f"{st['diff'] * scale:+.3g} ± {st['diff se'] * scale:.2g} | "
                         f"{st['z']:+.2f} |")
        zs = [st["z"] for st in table.get(cond, {}).values() if np.isfinite(st["z"])]
        if zs:
            chi2 = float(np.sum(np.square(zs)))
            lines += ["", f"{len(zs)} observables: Σz² = {chi2:.1f}, largest |z| = {max(abs(z) for z in zs):.2f}", ""]
    os.makedirs(os.path.join(HERE, "figures"), exist_ok=True)
    with open(os.path.join(HERE, "figures", "rate.md"), "w") as fh:
        fh.write("\n".join(lines) + "\n")
    with open(os.path.join(HERE, "figures", "rate.json"), "w") as fh:
        json.dump(table, fh, indent=1)
    print("\n".join(lines))


if __name__ == "__main__":
    main(*sys.argv[1:])
