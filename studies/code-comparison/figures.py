"""Figures and numbers of the code comparison (docs/studies.md): the same cell with the wetdem,
mercurydpm, yade and liggghts dialects at 20 nl, fixed and migration — surface velocity profiles,
contact-number probability in and outside the band, and the water content of the band against strain (the
three comparisons of Gladkyy, Roy, Weinhart, Luding, Schwarze, PARTICLES 2015), each the mean over the
seeds with the seed standard error.

    wetdem study studies/code-comparison/study.toml
    python studies/code-comparison/figures.py [OUT]      # default: studies/results/wetting

Writes studies/code-comparison/figures/*.png and numbers.md (every observable of studies/observables.py
per dialect and mode, mean ± SE (n seeds)). The dry runs of the same fillings are drawn as the reference.
"""
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from observables import load_runs  # noqa: E402
from seed_figures import common_outputs, depletion  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT = os.path.join(HERE, "..", "results", "wetting")
FIG = os.path.join(HERE, "figures")
VOLUME = "20 nl"          # the study's bridge volume (migration: that of the matched wetdem fixed run)
DIALECTS = ("wetdem", "mercurydpm", "yade", "liggghts")


def groups(folder):
    """'dry', then '<mode> 20 nl <dialect>' for each mode and dialect → the observables of its seeds."""
    out = {}
    for obs, cond, coords in load_runs(folder):
        dialect = coords.get("dialect", "wetdem")
        if cond == "dry":
            out.setdefault("dry", []).append(obs)
        elif cond.endswith(VOLUME) and dialect in DIALECTS:
            out.setdefault(f"{cond} {dialect}", []).append(obs)
    order = ["dry"] + [f"{mode} {VOLUME} {d}" for mode in ("fixed", "migration") for d in DIALECTS]
    return {label: out[label] for label in order if label in out}


def main(folder=DEFAULT):
    os.makedirs(FIG, exist_ok=True)
    table = groups(folder)
    if not table:
        sys.exit(f"no complete runs under {folder}")
    lines = depletion(table, FIG)
    common_outputs(table, FIG, lines)


if __name__ == "__main__":
    main(*sys.argv[1:])
