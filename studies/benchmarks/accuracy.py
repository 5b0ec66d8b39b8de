"""Accuracy against cost: time step, Verlet skin and coarse-graining width; and the stable time step.

    python studies/benchmarks/accuracy.py restitution      # e against the analytic value, dt = t_c/10 … t_c/200,
                                                            # pair and wall
    python studies/benchmarks/accuracy.py rupture          # the gap a bridge reaches when it ruptures, against s_c
    python studies/benchmarks/accuracy.py shear --start S   # mini shear cell at t_c/10 … t_c/100 against t_c/100,
                                                            # 3 realisations at t_c/50 and t_c/100 (noise floor),
                                                            # and the cg-width rows from the t_c/50 ones
    python studies/benchmarks/accuracy.py cgwidth --start S # the coarse-graining kernels alone (3 runs at t_c/50)
    python studies/benchmarks/accuracy.py skin --start S    # mini shear cell: run time and builds per skin
    python studies/benchmarks/accuracy.py stability         # largest stable dt of a settled packing vs the bound
    python studies/benchmarks/accuracy.py pareto            # the figures, from the rows

Each writes its rows to studies/benchmarks/accuracy.jsonl (one JSON object a line, with the date) and prints
them; ``pareto`` draws docs/figures/accuracy-pareto.png and docs/figures/cg-width.png from those rows
(matplotlib; the shear rows of the current geometry only, ``geometry`` = GEOMETRY). S is a settled state of
models/split-bottom-mini.toml (its run's settled.npz). A further realisation is the same run from S with
every free centre moved by 10⁻¹² m: its difference from the first is chaos, not dt, and is the floor below
which differences between time steps mean nothing.
"""
import argparse
import itertools
import json
import math
import os
import sys
import tempfile
import time

import numpy as np

import wetdem
from wetdem.fields import FieldGrid, FieldRecorder
from wetdem.io.state_file import load_state, write_npz
from wetdem.species import contact_time, restitution

HERE = os.path.dirname(os.path.abspath(__file__))
MINI = os.path.join(HERE, "..", "..", "models", "split-bottom-mini.toml")
OUT = os.path.join(HERE, "accuracy.jsonl")
FIELDS_OUT = os.path.join(HERE, "out", "accuracy")   # fields.nc of each shear run (not in git)
SEED = dict(density=2000.0, stiffness_normal=110.0, stiffness_tangential=12.0, damping_normal=0.002,
            damping_tangential=0.0005, friction=0.5)
R = 1.1e-3
GEOMETRY = "split rows"        # rows made on the mini cell with the rough rows along the split (a24ac22)
PERTURBATION = 1e-12           # m, round-off shift of the free centres for a second realisation
BULK_FRACTION = 0.2            # bins compared between runs: solid fraction at least this
KERNELS = (("centre", 0.0), ("gaussian", 0.25), ("gaussian", 0.5), ("gaussian", 1.0), ("gaussian", 2.0),
           ("lucy", 0.5), ("lucy", 1.0))   # (fields.method, width in mean diameters)
DEFAULT_KERNEL = ("gaussian", 0.5)         # the scene's default: Gaussian, w = the mean radius
NARROWEST = ("centre", 0.0)
BAND_HEIGHTS_D = (0.5, 1.5, 3.5, 5.5, 7.5)   # heights [mean diameters] where cg-width compares R_c and W
REALISATIONS = {100: 3, 50: 3, 20: 1, 10: 1}   # shear runs per dt = t_c/k (realisations, see start_of)


def record(row):
    row["when"] = time.strftime("%Y-%m-%d %H:%M")
    print(json.dumps(row), flush=True)
    with open(OUT, "a") as fh:
        fh.write(json.dumps(row) + "\n")


PER_CONTACT = (10, 15, 20, 25, 30, 50, 100, 200)   # dt = t_c/k of the pair-level rows


def collision(per_contact, phase, wall):
    """e of one head-on collision at 0.1 m/s closing speed whose first touch falls at ``phase`` (0..1) of a
    step: two seed spheres, or one sphere on a plane wall of the same material (``wall``)."""
    v = 0.05 if not wall else 0.1
    m = SEED["density"] * 4 / 3 * math.pi * R ** 3
    tc = contact_time(SEED["stiffness_normal"], SEED["damping_normal"], m if wall else m / 2)
    gap = (phase * tc / per_contact) * (v if wall else 2 * v)
    scene = {"simulation": {"progress": False, "gravity": [0.0, 0.0, 0.0], "steps_per_contact": per_contact,
                            "threads": 1},
             "material": dict(SEED, friction=0.0)}
    if wall:
        scene["particles"] = {"positions": [[0.0, 0.0, R + gap + 1e-12]], "radii": [R],
                              "velocities": [[0.0, 0.0, -v]]}
        scene["walls"] = [{"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}]
    else:
        scene["particles"] = {"positions": [[0.0, 0.0, 0.0], [2 * R + gap + 1e-12, 0.0, 0.0]], "radii": [R, R],
                              "velocities": [[v, 0.0, 0.0], [-v, 0.0, 0.0]]}
    sim = wetdem.Simulation(scene)
    sim.advance(int(3 * per_contact) + 5)
    vel = sim.particles.velocities
    return vel[0, 2] / v if wall else (vel[1, 0] - vel[0, 0]) / (2 * v)


def restitution_vs_dt():
    """Head-on collisions, pair and wall, averaged over 8 phases of the first contact within a step; e
    against exp(−γ_n t_c / (2 m_ij)) with m_ij = m/2 for a pair and m on a wall (tension allowed, as in the
    default dialect)."""
    mass = SEED["density"] * 4 / 3 * math.pi * R ** 3
    for wall in (False, True):
        m_ij = mass if wall else mass / 2
        tc = contact_time(SEED["stiffness_normal"], SEED["damping_normal"], m_ij)
        e_exact = restitution(SEED["stiffness_normal"], SEED["damping_normal"], m_ij)
        for per_contact in PER_CONTACT:
            t0 = time.perf_counter()
            es = [collision(per_contact, phase, wall) for phase in np.linspace(0.0, 1.0, 8, endpoint=False)]
            wall_s = time.perf_counter() - t0
            e = float(np.mean(es))
            record(dict(study="restitution-wall" if wall else "restitution", steps_per_contact=per_contact,
                        dt=tc / per_contact, e=e, e_exact=e_exact, relative_error=abs(e - e_exact) / e_exact,
                        spread=float(np.std(es)) / e_exact, worst=float(np.max(np.abs(np.array(es) - e_exact))) / e_exact,
                        steps_per_collision=per_contact, wall_s=wall_s))


RUPTURE_SPEEDS = (0.002, 0.02, 0.2)   # m/s: the band's γ̇ d, ten times it, an impact while filling
RUPTURE_VOLUME = 2e-11                # m³, the fixed bridges of the studies


def pair_dt(per_contact):
    """dt = t_c/k of two seed spheres [s]."""
    mass = SEED["density"] * 4 / 3 * math.pi * R ** 3
    return contact_time(SEED["stiffness_normal"], SEED["damping_normal"], mass / 2) / per_contact


def rupture_gap(per_contact, speed, phase):
    """The gap [m] at which a fixed 20 nl bridge between two seed spheres is found ruptured, the pair
    pulled apart at ``speed`` (both kinematic: no force moves them), the rupture gap s_c lying at ``phase``
    (0..1) of a step's travel; and s_c. Steps to just before s_c, then one at a time."""
    from wetdem.capillary import rupture_distance
    sc = float(rupture_distance(RUPTURE_VOLUME, 20.0, R, R))
    dt = pair_dt(per_contact)
    n_before = max(0, int(sc / (speed * dt)) - 3)
    start = sc - (n_before + 3 + phase) * speed * dt      # s_c is crossed at that phase of the 4th step
    scene = {"simulation": {"progress": False, "gravity": [0.0, 0.0, 0.0], "steps_per_contact": per_contact,
                            "threads": 1},
             "material": dict(SEED, friction=0.0),
             "liquid": {"mode": "fixed", "bridge_volume": RUPTURE_VOLUME},
             "particles": {"positions": [[0.0, 0.0, 0.0], [2 * R - 1e-9, 0.0, 0.0]], "radii": [R, R],
                           "velocities": [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]], "kinematic": [0, 1]}}
    sim = wetdem.Simulation(scene)
    sim.advance(1)                                         # the bridge forms at the touching pair
    assert sim.n_bridges() == 1
    sim.particles.positions = np.array([[0.0, 0.0, 0.0], [2 * R + start - speed * dt, 0.0, 0.0]])
    sim.particles.velocities = np.array([[0.0, 0.0, 0.0], [speed, 0.0, 0.0]])
    sim.advance(n_before + 1)
    for _ in range(20):
        sim.advance(1)
        if sim.n_bridges() == 0:
            return float(sim.particles.positions[1, 0] - 2 * R), sc
    raise RuntimeError("the bridge did not rupture")


def rupture_vs_dt():
    """The gap a bridge reaches before it ruptures, against Lian's s_c, over dt and pulling speed (8 phases
    of s_c within a step): the overshoot is at most one step's travel v dt."""
    for per_contact in PER_CONTACT:
        for speed in RUPTURE_SPEEDS:
            gaps = [rupture_gap(per_contact, speed, phase) for phase in np.linspace(0.0, 1.0, 8, endpoint=False)]
            sc = gaps[0][1]
            over = np.array([g - sc for g, _ in gaps])
            dt = pair_dt(per_contact)
            record(dict(study="rupture", steps_per_contact=per_contact, speed=speed, dt=dt, s_c=sc,
                        overshoot_max=float(over.max()), overshoot_min=float(over.min()),
                        overshoot_max_rel=float(over.max() / sc), step_travel=speed * dt))


def mini_from(start, overrides):
    """The mini cell (models/split-bottom-mini.toml) started from the saved state ``start``, one thread,
    with the scene ``overrides`` (dotted keys)."""
    base = {"particles.start": os.path.abspath(start), "particles.settle": False, "simulation.progress": False,
            "simulation.threads": 1}
    base.update(overrides)
    return wetdem.Simulation(wetdem.load_scene(MINI, base))


def perturbed_start(start, seed):
    """A copy of the saved state ``start`` (in /tmp) with every free centre moved by PERTURBATION × ξ per
    axis, ξ standard normal from a fixed seed: a round-off difference from which a sheared packing's
    trajectory diverges chaotically (a second realisation of the same run)."""
    state = load_state(start)
    free = state["carrier"] < 0
    xi = np.random.default_rng(seed).standard_normal((int(free.sum()), 3))
    state["positions"] = state["positions"].copy()
    state["positions"][free] += PERTURBATION * xi
    path = os.path.join(tempfile.gettempdir(), f"wetdem-accuracy-perturbed-{seed}.npz")
    write_npz(path, state)
    return path


def kernel_recorder(sim, duration, base, method, width_d):
    """A FieldRecorder on the grid of ``base`` (same bins, edges and window) with another kernel; the
    width in mean diameters (the default grid's width is the mean radius)."""
    g = base.grid
    grid = FieldGrid(g.coordinates, g.ranges, g.bins, method, width_d * 2.0 * g.width, g.bounds)
    return FieldRecorder(sim, duration=duration, grid=grid)


def field_profile(rec):
    """ω/Ω(r, z), solid fraction φ(r, z), R_c(z) and W(z) of a finished recorder, its z bin centres and
    its accumulation seconds per snapshot."""
    ds = rec.dataset()
    return dict(ratio=ds["omega_ratio"].squeeze().transpose("r", "z").values,
                phi=ds["solid_fraction"].squeeze().transpose("r", "z").values,
                centre=ds["band_centre"].squeeze().values, width=ds["band_width"].squeeze().values,
                z=ds["z"].values, snapshots=rec.acc.n_snapshots, cost=rec.elapsed / max(rec.acc.n_snapshots, 1))


def shear_run(start, per_contact, duration, kernels=(), name=None):
    """``duration`` s of shear of the mini cell from ``start`` at dt = t_c/per_contact with the default
    fields (Gaussian, w = mean radius) over the second half, plus one recorder per (method, width in mean
    diameters) in ``kernels``; with a ``name`` each recorder's fields go to FIELDS_OUT/NAME-METHOD-W.nc.
    Returns the run time without the extra recorders' accumulation, the steps, the relative drift of the
    total liquid, the final free centres and a field_profile per kernel."""
    sim = mini_from(start, {"simulation.steps_per_contact": float(per_contact)})
    default = FieldRecorder(sim, duration=duration)
    recorders = {DEFAULT_KERNEL: default}
    recorders.update({k: kernel_recorder(sim, duration, default, *k) for k in kernels if k != DEFAULT_KERNEL})
    liquid0 = sim.liquid_balance()["total"]
    t0 = time.perf_counter()
    sim.run(duration, observers=list(recorders.values()), progress=False)
    wall = time.perf_counter() - t0 - sum(r.elapsed for k, r in recorders.items() if k != DEFAULT_KERNEL)
    for (method, width_d), rec in recorders.items():
        rec.finish(sim)
        if name:
            os.makedirs(FIELDS_OUT, exist_ok=True)
            rec.write(os.path.join(FIELDS_OUT, f"{name}-{method}-{width_d:g}.nc"))
    free = sim.particles.carriers < 0
    return dict(per_contact=per_contact, wall=wall, steps=sim.step_count, particles=len(sim.particles),
                diameter=2.0 * default.grid.width,
                liquid_drift=abs(sim.liquid_balance()["total"] - liquid0) / liquid0,
                positions=sim.particles.positions[free], fields={k: field_profile(r) for k, r in recorders.items()})


def start_of(start, realisation):
    """The start of a realisation: 0 the settled state itself, i > 0 its copy perturbed with seed i."""
    return start if realisation == 0 else perturbed_start(start, realisation)


def bulk(profile):
    """Bins compared between runs: solid fraction of ``profile`` at least BULK_FRACTION (leaves out the
    sparse grains above the surface and most wall bins, whose rough-wall grains are not in the fields)."""
    return profile["phi"] >= BULK_FRACTION


def bulk_heights(mask):
    """Heights compared between runs: at least half of the row's bins in the bulk ``mask``."""
    return mask.mean(axis=0) >= 0.5


def field_difference(a, b, name, mask):
    """RMS of field ``name`` of profile a minus profile b over ``mask`` (where both are finite)."""
    both = mask & np.isfinite(a[name]) & np.isfinite(b[name])
    return float(np.sqrt(np.mean((a[name][both] - b[name][both]) ** 2)))


def centre_difference(a, b, heights):
    """RMS of R_c(z) of profile a minus profile b over the ``heights`` (booleans) fitted in both [m]."""
    both = heights & np.isfinite(a["centre"]) & np.isfinite(b["centre"])
    return float(np.sqrt(np.mean((a["centre"][both] - b["centre"][both]) ** 2)))


def finite_list(values):
    """A float array as a JSON list, NaN (no fit) as None."""
    return [float(v) if np.isfinite(v) else None for v in values]


def surface_row(profiles, heights):
    """Index of the highest of the ``heights`` (booleans) whose erf fit exists in every profile (the
    surface R_c)."""
    fitted = heights & np.logical_and.reduce([np.isfinite(p["centre"]) for p in profiles])
    return int(np.nonzero(fitted)[0].max())


def divergence(run, ref):
    """RMS distance [m] between the final free centres of two runs from (nearly) the same start."""
    return float(np.sqrt(np.mean(np.sum((run["positions"] - ref["positions"]) ** 2, axis=1))))


def warm_up(start):
    """A few steps with every kernel, so that compiling (or loading from the numba cache) is not timed."""
    shear_run(start, 50, 0.002, KERNELS)


def shear_vs_dt(start, duration, realisations=REALISATIONS):
    """The mini cell sheared from one settled state at dt = t_c/k, ``realisations[k]`` runs each (the
    first from the state itself, the others from round-off perturbations of it, ``perturbed_start``); the
    t_c/50 runs also carry the kernels of KERNELS (``cgwidth_rows``). Per run: ω/Ω(r, z) RMS (bulk bins)
    and R_c(z) RMS against every other run at the finest k, the surface R_c, run time, liquid drift. Per k
    with several runs: the same differences between its runs, the noise floor ("shear-dt-floor")."""
    warm_up(start)
    runs = {(k, i): shear_run(start_of(start, i), k, duration, KERNELS if k == 50 else (), f"k{k}-r{i}")
            for k, n in realisations.items() for i in range(n)}
    profiles = {key: run["fields"][DEFAULT_KERNEL] for key, run in runs.items()}
    finest = max(realisations)
    mask = bulk(profiles[(finest, 0)])
    heights = bulk_heights(mask)
    top = surface_row(profiles.values(), heights)
    refs = [key for key in runs if key[0] == finest]
    for (k, i), run in runs.items():
        p = profiles[(k, i)]
        others = [profiles[ref] for ref in refs if ref != (k, i)]
        record(dict(study="shear-dt", geometry=GEOMETRY, steps_per_contact=k, realisation=i, duration=duration,
                    particles=run["particles"], steps=run["steps"], wall_s=run["wall"],
                    liquid_drift=run["liquid_drift"], surface_height=float(p["z"][top]),
                    surface_centre=float(p["centre"][top]),
                    omega_ratio_rms_vs_finest=[field_difference(p, q, "ratio", mask) for q in others],
                    centre_rms_vs_finest=[centre_difference(p, q, heights) for q in others],
                    position_rms_vs_first=divergence(run, runs[(k, 0)]) if i else None))
    for k, n in realisations.items():
        pairs = list(itertools.combinations([profiles[(k, i)] for i in range(n)], 2))
        if pairs:
            record(dict(study="shear-dt-floor", geometry=GEOMETRY, steps_per_contact=k, runs=n, duration=duration,
                        omega_ratio_rms=[field_difference(p, q, "ratio", mask) for p, q in pairs],
                        centre_rms=[centre_difference(p, q, heights) for p, q in pairs],
                        surface_centre=[float(profiles[(k, i)]["centre"][top]) for i in range(n)]))
    cgwidth_rows([runs[(50, i)] for i in range(realisations.get(50, 0))], duration)


def cg_width(start, duration, n=REALISATIONS[50]):
    """The coarse-graining kernels of KERNELS on n realisations of the t_c/50 run (``cgwidth_rows``)."""
    warm_up(start)
    cgwidth_rows([shear_run(start_of(start, i), 50, duration, KERNELS, f"k50-r{i}") for i in range(n)], duration)


def cgwidth_rows(runs, duration):
    """Per kernel of KERNELS over realisations of one run (at least two): the accumulation seconds per
    snapshot; the statistical error, the RMS difference of ω/Ω and φ between each pair of realisations over
    the bulk bins of the first one's default fields; the bias, R_c and W at the heights BAND_HEIGHTS_D
    (means over the realisations) and W² − W₀² against the centre binning of the same realisation (mean and
    standard deviation over the realisations); the surface R_c."""
    if len(runs) < 2:
        return
    mask = bulk(runs[0]["fields"][DEFAULT_KERNEL])
    diameter = runs[0]["diameter"]
    z = runs[0]["fields"][NARROWEST]["z"]
    levels = [int(np.argmin(np.abs(z - h * diameter))) for h in BAND_HEIGHTS_D]
    top = surface_row([run["fields"][kernel] for run in runs for kernel in KERNELS], bulk_heights(mask))
    for kernel in KERNELS:
        ps = [run["fields"][kernel] for run in runs]
        pairs = list(itertools.combinations(ps, 2))
        width = np.array([p["width"][levels] for p in ps])
        excess = width ** 2 - np.array([run["fields"][NARROWEST]["width"][levels] for run in runs]) ** 2
        record(dict(study="cg-width", geometry=GEOMETRY, method=kernel[0], width_diameters=kernel[1],
                    width=kernel[1] * diameter, steps_per_contact=runs[0]["per_contact"], duration=duration,
                    runs=len(runs), snapshots=ps[0]["snapshots"],
                    seconds_per_snapshot=float(np.mean([p["cost"] for p in ps])),
                    omega_ratio_rms_pairs=[field_difference(p, q, "ratio", mask) for p, q in pairs],
                    solid_fraction_rms_pairs=[field_difference(p, q, "phi", mask) for p, q in pairs],
                    heights=[float(z[k]) for k in levels],
                    band_centre=finite_list(np.mean([p["centre"][levels] for p in ps], axis=0)),
                    band_width=finite_list(width.mean(axis=0)),
                    band_width_std=finite_list(width.std(axis=0, ddof=1)),
                    width_sq_excess=finite_list(excess.mean(axis=0)),
                    width_sq_excess_std=finite_list(excess.std(axis=0, ddof=1)),
                    surface_height=float(z[top]), surface_centre=float(np.mean([p["centre"][top] for p in ps]))))


def skin_vs_cost(start, duration, skins=(0.05, 0.1, 0.2, 0.25)):
    """Run time, neighbour builds and list size of the mini cell per Verlet skin (in mean diameters; the
    45° sector of the wet mini cell allows up to about 0.27 d before a centre comes closer than two
    neighbour cells to its image)."""
    for skin_d in skins:
        sim = mini_from(start, {"simulation.skin": skin_d * 2.2e-3})
        builds0 = sim.neighbor_builds
        t0 = time.perf_counter()
        sim.run(duration, progress=False)
        wall = time.perf_counter() - t0
        record(dict(study="skin", skin_diameters=skin_d, duration=duration, wall_s=wall,
                    builds=sim.neighbor_builds - builds0, pairs=int(sim.NL.start[-1]), steps=sim.step_count,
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
    """docs/figures/accuracy-pareto.png (error against cost per dt) and docs/figures/cg-width.png (error
    against coarse-graining width) from the rows of accuracy.jsonl made on the current geometry."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    with open(OUT) as fh:
        rows = [json.loads(line) for line in fh]
    figures = os.path.join(HERE, "..", "..", "docs", "figures")
    dt_figure(plt, rows).savefig(os.path.join(figures, "accuracy-pareto.png"), dpi=110)
    width_figure(plt, [r for r in rows if r["study"] == "cg-width" and r.get("geometry") == GEOMETRY]) \
        .savefig(os.path.join(figures, "cg-width.png"), dpi=110)


def dt_figure(plt, rows):
    """Restitution error against steps per contact; ω/Ω and R_c(z) RMS against t_c/100 against the run
    time of the mini cell per dt (mean over the runs and their t_c/100 partners, bars min to max), with the
    noise floor (the differences between realisations at one dt) as bands."""
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    rest = [r for r in rows if r["study"] == "restitution"]
    axes[0].loglog([r["steps_per_collision"] for r in rest], [r["relative_error"] for r in rest], "o-")
    for r in rest:
        axes[0].annotate(f"t_c/{r['steps_per_contact']}", (r["steps_per_collision"], r["relative_error"]))
    axes[0].set_xlabel("steps per contact (cost)"), axes[0].set_ylabel("|e − e_exact| / e_exact")
    current = [r for r in rows if r.get("geometry") == GEOMETRY]
    shear = [r for r in current if r["study"] == "shear-dt"]
    finest = max(r["steps_per_contact"] for r in shear)
    ks = sorted({r["steps_per_contact"] for r in shear} - {finest})
    floors = [r for r in current if r["study"] == "shear-dt-floor"]
    for ax, key, floor_key, label, scale in (
            (axes[1], "omega_ratio_rms_vs_finest", "omega_ratio_rms", "RMS of ω/Ω vs t_c/100", 1.0),
            (axes[2], "centre_rms_vs_finest", "centre_rms", "RMS of R_c(z) vs t_c/100 [mm]", 1e3)):
        for n, floor in enumerate(sorted(floors, key=lambda r: r["steps_per_contact"])):
            values = scale * np.array(floor[floor_key])
            ax.axhspan(values.min(), values.max(), color=f"C{n + 1}", alpha=0.25,
                       label=f"noise floor: {floor['runs']} runs at t_c/{floor['steps_per_contact']}")
        for k in ks:
            runs = [r for r in shear if r["steps_per_contact"] == k]
            values = scale * np.array([v for r in runs for v in r[key]])
            wall = np.mean([r["wall_s"] for r in runs])
            ax.errorbar(wall, values.mean(), yerr=[[values.mean() - values.min()], [values.max() - values.mean()]],
                        fmt="s", color="C0", capsize=3)
            ax.annotate(f" t_c/{k}", (wall, values.mean()))
        ax.set_xscale("log"), ax.set_xlabel("run time [s] (shared machine)"), ax.set_ylabel(label)
        ax.set_ylim(bottom=0.0), ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    return fig


def kernel_sigma(row):
    """Standard deviation of a kernel along one resolved axis [m]: w for the Gaussian, c √(5/56) = 0.598 w
    for the two-dimensional Lucy of range c = 2w, 0 for centre binning."""
    return {"centre": 0.0, "gaussian": 1.0, "lucy": 2.0 * math.sqrt(5.0 / 56.0)}[row["method"]] * row["width"]


def width_excess_slope(rows):
    """Least-squares c of W² − W₀² = c σ² over the Gaussian cg-width rows and all their heights."""
    pts = [(kernel_sigma(r) ** 2, y) for r in rows if r["method"] == "gaussian" for y in r["width_sq_excess"]
           if y is not None]
    x, y = np.array(pts).T
    return float(np.sum(x * y) / np.sum(x * x))


def width_figure(plt, rows):
    """The RMS difference of ω/Ω and φ between realisations against the kernel width; W² − W₀² against σ²
    at the heights of the rows (W₀ of the centre binning) with the prediction 2σ² of an erf profile
    smoothed by a Gaussian; the accumulation cost per snapshot against the width."""
    fig, (a, b, c) = plt.subplots(1, 3, figsize=(13, 3.8))
    for method, marker in (("centre", "o"), ("gaussian", "s-"), ("lucy", "^--")):
        sel = [r for r in rows if r["method"] == method]
        w = [r["width_diameters"] for r in sel]
        a.plot(w, [np.mean(r["omega_ratio_rms_pairs"]) for r in sel], marker, color="C0", label=f"ω/Ω, {method}")
        a.plot(w, [np.mean(r["solid_fraction_rms_pairs"]) for r in sel], marker, color="C1", label=f"φ, {method}")
        c.plot(w, [1e3 * r["seconds_per_snapshot"] for r in sel], marker, label=method)
        for k, z in enumerate(sel[0]["heights"] if sel else ()):
            pts = [(kernel_sigma(r) ** 2, r["width_sq_excess"][k], r["width_sq_excess_std"][k]) for r in sel
                   if r["width_sq_excess"][k] is not None]
            b.errorbar([1e6 * x for x, _, _ in pts], [1e6 * y for _, y, _ in pts], yerr=[1e6 * e for _, _, e in pts],
                       fmt=marker, color=f"C{k}", capsize=2,
                       label=f"z = {1e3 * z:.1f} mm" if method == "gaussian" else None)
    sig2 = np.linspace(0.0, max(kernel_sigma(r) ** 2 for r in rows), 20)
    b.plot(1e6 * sig2, 2e6 * sig2, "k:", label="2σ² (erf smoothed by a Gaussian in r)")
    slope = width_excess_slope(rows)
    b.plot(1e6 * sig2, 1e6 * slope * sig2, "k--", label=f"{slope:.2f} σ² (fit, Gaussian)")
    a.set_xlabel("kernel width w [mean diameters]"), a.set_ylabel("RMS difference of two realisations")
    a.set_yscale("log"), a.legend(fontsize=6)
    b.set_xlabel("kernel variance per axis σ² [mm²]"), b.set_ylabel("W² − W²(centre) [mm²]")
    b.legend(fontsize=6)
    c.set_xlabel("kernel width w [mean diameters]"), c.set_ylabel("accumulation per snapshot [ms]")
    c.legend(fontsize=7)
    fig.tight_layout()
    return fig


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=("restitution", "rupture", "shear", "cgwidth", "skin", "stability", "pareto"))
    ap.add_argument("--start", help="settled state of the mini cell")
    ap.add_argument("--duration", type=float, default=1.0)
    ap.add_argument("--skins", default="0.05,0.1,0.2,0.25", help="skin: Verlet skins in mean diameters")
    args = ap.parse_args()
    if args.what in ("shear", "cgwidth", "skin") and not args.start:
        sys.exit("--start is required")
    {"restitution": restitution_vs_dt, "rupture": rupture_vs_dt, "stability": stability, "pareto": pareto}.get(args.what, lambda: None)()
    if args.what == "shear":
        shear_vs_dt(args.start, args.duration)
    if args.what == "cgwidth":
        cg_width(args.start, args.duration)
    if args.what == "skin":
        skin_vs_cost(args.start, args.duration, [float(v) for v in args.skins.split(",")])


if __name__ == "__main__":
    main()
