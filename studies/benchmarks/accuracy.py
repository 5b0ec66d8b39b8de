"""Accuracy against cost: time step, Verlet skin and coarse-graining width; and the stable time step.

    python studies/benchmarks/accuracy.py restitution      # e against the analytic value, dt = t_c/10 … t_c/100
    python studies/benchmarks/accuracy.py shear --start S   # mini shear cell: ω/Ω, R_c against a t_c/100 reference
    python studies/benchmarks/accuracy.py skin --start S    # mini shear cell: run time and builds per skin
    python studies/benchmarks/accuracy.py stability         # largest stable dt of a settled packing vs the bound

Each writes its rows to studies/benchmarks/accuracy.jsonl (one JSON object a line, with the date) and prints
them; ``pareto`` draws error against run time from those rows (matplotlib). S is a settled state of
models/split-bottom-mini.toml (its run's settled.npz).
"""
import argparse
import json
import math
import os
import sys
import time

import numpy as np

import wetdem
from wetdem.analysis import fit_band
from wetdem.fields import FieldRecorder
from wetdem.species import contact_time, restitution

HERE = os.path.dirname(os.path.abspath(__file__))
MINI = os.path.join(HERE, "..", "..", "models", "split-bottom-mini.toml")
OUT = os.path.join(HERE, "accuracy.jsonl")
SEED = dict(density=2000.0, stiffness_normal=110.0, stiffness_tangential=12.0, damping_normal=0.002,
            damping_tangential=0.0005, friction=0.5)
R = 1.1e-3


def record(row):
    row["when"] = time.strftime("%Y-%m-%d %H:%M")
    print(json.dumps(row), flush=True)
    with open(OUT, "a") as fh:
        fh.write(json.dumps(row) + "\n")


def restitution_vs_dt():
    """Head-on collision of two seed spheres at 0.1 m/s, averaged over 8 phases of the first contact
    within a step; e against exp(−γ_n t_c / (2 m_ij)) (tension allowed, as in the default dialect)."""
    mass = SEED["density"] * 4 / 3 * math.pi * R ** 3
    m_ij = mass / 2
    tc = contact_time(SEED["stiffness_normal"], SEED["damping_normal"], m_ij)
    e_exact = restitution(SEED["stiffness_normal"], SEED["damping_normal"], m_ij)
    for per_contact in (10, 20, 50, 100, 200):
        es = []
        t0 = time.perf_counter()
        for phase in np.linspace(0.0, 1.0, 8, endpoint=False):
            v = 0.05
            gap = (phase * tc / per_contact) * 2 * v     # the pair closes at 2v: first touch at that phase of a step
            scene = {"simulation": {"progress": False, "gravity": [0.0, 0.0, 0.0], "steps_per_contact": per_contact,
                                    "threads": 1},
                     "material": dict(SEED, friction=0.0),
                     "particles": {"positions": [[0.0, 0.0, 0.0], [2 * R + gap + 1e-12, 0.0, 0.0]], "radii": [R, R],
                                   "velocities": [[v, 0.0, 0.0], [-v, 0.0, 0.0]]}}
            sim = wetdem.Simulation(scene)
            sim.advance(int(3 * per_contact) + 5)
            vel = sim.particles.velocities
            es.append((vel[1, 0] - vel[0, 0]) / (2 * v))
        wall = time.perf_counter() - t0
        e = float(np.mean(es))
        record(dict(study="restitution", steps_per_contact=per_contact, dt=tc / per_contact, e=e, e_exact=e_exact,
                    relative_error=abs(e - e_exact) / e_exact, spread=float(np.std(es)) / e_exact,
                    steps_per_collision=per_contact, wall_s=wall))


def mini_from(start, overrides):
    base = {"particles.start": os.path.abspath(start), "particles.settle": False, "simulation.progress": False,
            "simulation.threads": 1}
    base.update(overrides)
    return wetdem.Simulation(wetdem.load_scene(MINI, base))


def shear_profile(sim, duration):
    """Run ``duration`` s of shear with the default fields over its second half; the surface R_c, W and
    the ω/Ω field."""
    rec = FieldRecorder(sim, duration=duration)
    t0 = time.perf_counter()
    sim.run(duration, observers=[rec], progress=False)
    wall = time.perf_counter() - t0
    rec.finish(sim)
    ds = rec.dataset()
    ratio = ds["omega_ratio"].squeeze().transpose("r", "z")
    centre, width = fit_band(ratio, ds["r"].values, ds["z"].values)
    return ratio.values, centre, width, ds["z"].values, wall


def shear_vs_dt(start, duration, per_contacts=(100, 20, 50)):
    """The mini cell sheared from the same settled state at dt = t_c/k: RMS of ω/Ω(r, z) and the surface
    R_c against the finest run (k = 100), and the run time."""
    results = {}
    for k in per_contacts:
        sim = mini_from(start, {"simulation.steps_per_contact": float(k)})
        ratio, centre, width, z, wall = shear_profile(sim, duration)
        results[k] = (ratio, centre, width, z, wall, sim.step_count, len(sim.particles))
    ref_ratio, ref_centre = results[max(per_contacts)][0], results[max(per_contacts)][1]
    for k in sorted(results):
        ratio, centre, width, z, wall, steps, n = results[k]
        both = np.isfinite(ratio) & np.isfinite(ref_ratio)
        rms = float(np.sqrt(np.mean((ratio[both] - ref_ratio[both]) ** 2)))
        fitted = np.isfinite(centre) & np.isfinite(ref_centre)
        top = int(np.nonzero(fitted)[0].max()) if fitted.any() else None
        record(dict(study="shear-dt", steps_per_contact=k, duration=duration, particles=n, steps=steps, wall_s=wall,
                    omega_ratio_rms_vs_finest=rms,
                    surface_centre=None if top is None else float(centre[top]),
                    surface_centre_finest=None if top is None else float(ref_centre[top]),
                    centre_rms_vs_finest=float(np.sqrt(np.mean((centre[fitted] - ref_centre[fitted]) ** 2)))
                    if fitted.any() else None))


def skin_vs_cost(start, duration, skins=(0.05, 0.1, 0.2, 0.25)):
    """Run time, neighbour builds and list size of the mini cell per Verlet skin (in mean diameters; the
    45° sector of the wet mini cell allows up to about 0.27 d before a centre comes closer than two
    neighbour cells to its image)."""
    for skin_d in skins:
        sim = mini_from(start, {"simulation.skin": skin_d * 2.2e-3})
        builds0 = int(sim.counters[1])
        t0 = time.perf_counter()
        sim.run(duration, progress=False)
        wall = time.perf_counter() - t0
        record(dict(study="skin", skin_diameters=skin_d, duration=duration, wall_s=wall,
                    builds=int(sim.counters[1]) - builds0, pairs=int(sim.NL.start[-1]), steps=sim.step_count,
                    liquid_total=sim.liquid_balance()["total"], particles=len(sim.particles)))


def stability():
    """A settled 2000-sphere packing (models/box-settle.toml, 0.2 s) continued with dt = t_c/k for k from
    1.5 to 8: kinetic energy after 4000 steps, and whether it blew up. For one linear spring, velocity
    Verlet is stable for ω dt < 2, i.e. dt < (2/π) t_c ≈ t_c/1.57; a packing's stiffest mode is higher."""
    from wetdem import engine
    base = wetdem.Simulation(wetdem.load_scene(os.path.join(HERE, "..", "..", "models", "box-settle.toml"),
                                               {"simulation.progress": False}))
    base.run(0.2)
    path = "/tmp/wetdem-stability-start.npz"
    from wetdem.io.state_file import save_state
    save_state(path, base)
    tc = base.contact_time
    for k in (1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 8.0, 50.0):
        scene = wetdem.load_scene(os.path.join(HERE, "..", "..", "models", "box-settle.toml"),
                                  {"simulation.progress": False, "particles.start": path})
        sim = wetdem.Simulation(scene)
        sim.dt = tc / k                    # past the scene check on purpose: this is the stress test
        sim.params[engine.DT] = sim.dt
        ke0 = sim.kinetic_energy()
        status = "stable"
        try:
            for _ in range(40):
                sim.advance(100)
                if sim.kinetic_energy() > 1e3 * max(ke0, 1e-12):
                    status = "energy growth"
                    break
        except wetdem.errors.SimulationError as exc:
            status = f"stopped: {exc}"
        ke = sim.kinetic_energy() if np.isfinite(sim.P.vel).all() else float("nan")
        record(dict(study="stability", steps_per_contact=k, dt=tc / k, linear_bound_dt=2 * tc / math.pi,
                    kinetic_energy_start=ke0, kinetic_energy_end=ke, status=status))


def pareto():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = [json.loads(line) for line in open(OUT)]
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.6))
    rest = [r for r in rows if r["study"] == "restitution"]
    a.loglog([r["steps_per_collision"] for r in rest], [r["relative_error"] for r in rest], "o-")
    for r in rest:
        a.annotate(f"t_c/{r['steps_per_contact']}", (r["steps_per_collision"], r["relative_error"]))
    a.set_xlabel("steps per contact (cost)"), a.set_ylabel("|e − e_exact| / e_exact")
    shear = [r for r in rows if r["study"] == "shear-dt" and r["steps_per_contact"] != 100]
    b.loglog([r["wall_s"] for r in shear], [r["omega_ratio_rms_vs_finest"] for r in shear], "s-")
    for r in shear:
        b.annotate(f"t_c/{r['steps_per_contact']}", (r["wall_s"], r["omega_ratio_rms_vs_finest"]))
    b.set_xlabel("run time [s]"), b.set_ylabel("RMS of ω/Ω vs t_c/100")
    fig.tight_layout()
    fig.savefig(os.path.join(HERE, "..", "..", "docs", "figures", "accuracy-pareto.png"), dpi=110)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=("restitution", "shear", "skin", "stability", "pareto"))
    ap.add_argument("--start", help="settled state of the mini cell")
    ap.add_argument("--duration", type=float, default=2.0)
    ap.add_argument("--skins", default="0.05,0.1,0.2,0.25", help="skin: Verlet skins in mean diameters")
    args = ap.parse_args()
    if args.what in ("shear", "skin") and not args.start:
        sys.exit("--start is required")
    {"restitution": restitution_vs_dt, "stability": stability, "pareto": pareto}.get(args.what, lambda: None)()
    if args.what == "shear":
        shear_vs_dt(args.start, args.duration)
    if args.what == "skin":
        skin_vs_cost(args.start, args.duration, [float(v) for v in args.skins.split(",")])


if __name__ == "__main__":
    main()
