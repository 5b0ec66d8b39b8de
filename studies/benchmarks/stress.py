"""Stress runs: what wetdem does with input that pushes the integration past its limits.

    PYTHONPATH=. python studies/benchmarks/stress.py [--n 800] [--only a1,e1]
    PYTHONPATH=. python studies/benchmarks/stress.py --cost --n 2000      # the guard's cost per call
    PYTHONPATH=. python studies/benchmarks/stress.py --margins            # the energy test's false-alarm margins

Every case starts from one settled dry packing of N seed spheres (wetdem.bench.bench_scene: a box periodic
in x and y with walls at the bottom and the top, gravity) and runs the way ``wetdem run`` runs it, with
the observers of the command (wetdem.io.series.SeriesRecorder with a wetdem.guard.Guard):

    a  very stiff contacts: k_n × 100 and × 10⁴ with dt = auto (dt follows t_c); a fixed dt of the seed
       scene with k_n × 100 and × 10⁴ (refused at input above t_c/5; × 10⁴ then forced through the Python
       API, dt = 2 t_c)
    b  very soft contacts: k_n / 10 and / 100 under gravity (the packing sinks into itself)
    c  large bridges: fixed volume 200 nl and 1000 nl per bridge, migration with water content 5 %
    d  an overlapping start: the settled packing squeezed vertically, heights × 0.85 and × 0.75
    e  dt above the bound t_c/1.57: t_c/1.5 (refused as simulation.dt, forced through the API), and t_c/2
    f  walls of a material 10³ and 10⁴ × stiffer than the grains (geometry.wall_species), dt = auto

For each case the row holds the parameters, the outcome (stable / stopped by which check / refused at
input), the message, the steps until the stop, the liquid drift, the largest overlap, the largest energy
growth, the wall time, and what ``wetdem run`` itself does with the scene (exit status and message; a
forced dt cannot be given to it). Rows go to studies/benchmarks/stress.jsonl.
"""
import argparse
import io
import json
import os
import tempfile
import time
import warnings
from contextlib import redirect_stderr, redirect_stdout

import numpy as np

import wetdem
from wetdem import cli, engine
from wetdem.bench import SEED_MATERIAL, bench_scene
from wetdem.errors import SceneError, SimulationError
from wetdem.guard import Guard, max_overlap_ratio
from wetdem.io.series import SeriesRecorder
from wetdem.io.state_file import load_state, save_state, write_npz
from wetdem.scene import dumps

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "stress.jsonl")
SETTLE_TIME = 0.15          # s of settling for the start packing
CHECKS = (("max_overlap", "simulation.max_overlap"), ("energy growth", "mechanical energy rose"),
          ("lost contact", "were missing after a neighbour rebuild"), ("non-finite", "non-finite"))


def settled_start(n, folder):
    """A settled packing of N seed spheres (SETTLE_TIME s under gravity), saved in ``folder``."""
    path = os.path.join(folder, f"packing-{n}.npz")
    sim = wetdem.Simulation(bench_scene(n), threads=1)
    sim.advance(int(round(SETTLE_TIME / sim.dt)))
    save_state(path, sim)
    return path


def scaled_start(start, factor, folder):
    """The saved state squeezed vertically: every height z (above the bottom wall at z = 0) times
    ``factor``, so that a pair stacked one above the other overlaps by (1 − factor) of its centre
    distance (x and y are kept: the box is periodic there)."""
    state = load_state(start)
    state["positions"][:, 2] *= factor
    path = os.path.join(folder, f"scaled-{factor}.npz")
    write_npz(path, state)
    return path


def scene_from(start, material=None, liquid=None, simulation=None):
    """The benchmark scene (its box sized for the start's particle count) from ``start`` with changed
    material, liquid and simulation keys."""
    scene = bench_scene(len(load_state(start)["radii"]), start=start)
    scene["material"] = dict(SEED_MATERIAL, **(material or {}))
    scene["liquid"] = dict(liquid or {"mode": "none"})
    scene["simulation"] = dict(scene["simulation"], duration=0.05, **(simulation or {}))
    return scene


def which_check(message):
    """The check that a SimulationError message comes from."""
    for name, text in CHECKS:
        if text in message:
            return name
    return "other"


def liquid_drift(sim, start_total):
    """Relative error of the liquid balance (None when dry): migration, |V(t) − V(0)| / V(0); fixed
    volume (a new bridge brings V_b, a ruptured one takes it away), |V(t) − n_bridges V_b| / V(t)."""
    total = sim.liquid_balance()["total"]
    table = sim.scene["liquid"]
    if table["mode"] == "fixed":
        return abs(total - sim.n_bridges() * table["bridge_volume"]) / total
    return abs(total - start_total) / start_total if start_total > 0 else None


def run_api(scene, duration, dt_over_tc=None):
    """Build and run ``scene`` as wetdem run does (a SeriesRecorder with a Guard), optionally with
    dt = t_c / ``dt_over_tc`` forced past the scene check. Returns the row's measured part."""
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            sim = wetdem.Simulation(wetdem.load_scene(scene))
    except SceneError as exc:
        return dict(outcome="refused", check=exc.key, message=str(exc), wall_s=time.perf_counter() - t0)
    except SimulationError as exc:
        return dict(outcome="stopped while building", check=which_check(str(exc)), message=str(exc),
                    wall_s=time.perf_counter() - t0)
    if dt_over_tc is not None:
        sim.dt = sim.contact_time / dt_over_tc          # past the scene check on purpose: a stress test
        sim.params[engine.DT] = sim.dt
    guard = Guard(sim, stream=io.StringIO())
    series = SeriesRecorder(guard)
    first = sim.step_count
    row = dict(outcome="stable", check=None, message="")
    try:
        sim.run(duration, observers=[series], progress=False)
    except SimulationError as exc:
        row = dict(outcome="stopped", check=which_check(str(exc)), message=str(exc))
    finite = bool(np.isfinite(sim.P.pos).all() and np.isfinite(sim.P.vel).all())
    row.update(steps=int(sim.step_count - first), t_end=float(sim.time), dt=float(sim.dt),
               contact_time=float(sim.contact_time), particles=len(sim.particles), bridges=sim.n_bridges(),
               liquid_drift=liquid_drift(sim, guard.liquid0), largest_overlap=guard.largest_overlap,
               overlap_end=max_overlap_ratio(sim) if finite else None,
               largest_energy_growth=guard.largest_energy_growth, energy_test=guard.energy_off or "on",
               kinetic_energy_end=sim.kinetic_energy() if finite else None,
               warnings=sorted({str(w.message)[:160] for w in caught}), wall_s=time.perf_counter() - t0)
    return row


def run_command(scene, duration, folder):
    """``wetdem run`` on the scene (written as TOML), with a checkpoint every 0.01 s: exit status and
    the one-line message on stderr."""
    path = os.path.join(folder, "scene.toml")
    with open(path, "w") as fh:
        fh.write(dumps(dict(scene, output={"fields": False, "checkpoint_interval": 0.01})))
    err = io.StringIO()
    with redirect_stdout(io.StringIO()), redirect_stderr(err), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        status = cli.main(["run", path, "--out", os.path.join(folder, "out"), "--quiet", "--threads", "1",
                           "--duration", repr(duration)])
    lines = [line for line in err.getvalue().splitlines() if not line.startswith("wetdem: warning")]
    return dict(command_status=status, command_message=lines[-1] if lines else "")


def cases(start, folder):
    """(name, what, parameters, scene, duration [s], forced dt as t_c/k or None)."""
    kn = SEED_MATERIAL["stiffness_normal"]
    seed = wetdem.Simulation(wetdem.load_scene(scene_from(start)))
    stiff = scene_from(start, {"stiffness_normal": 1e4 * kn})
    stiff_tc = wetdem.Simulation(wetdem.load_scene(stiff)).contact_time
    yield "a1", "stiff k_n x100, dt auto", {"stiffness_normal": 100 * kn}, \
        scene_from(start, {"stiffness_normal": 100 * kn}), 0.01, None
    yield "a2", "stiff k_n x1e4, dt auto", {"stiffness_normal": 1e4 * kn}, stiff, 0.001, None
    for name, factor in (("a3", 100), ("a4", 1e4)):
        yield name, f"stiff k_n x{factor:g}, the seed's dt fixed", {"stiffness_normal": factor * kn, "dt": seed.dt}, \
            scene_from(start, {"stiffness_normal": factor * kn}, simulation={"dt": seed.dt}), 0.01, None
    yield "a5", "stiff k_n x1e4, the seed's dt forced (API)", {"stiffness_normal": 1e4 * kn, "dt": seed.dt}, \
        stiff, 0.01, stiff_tc / seed.dt
    for name, factor in (("b1", 10), ("b2", 100)):
        yield name, f"soft k_n /{factor}, dt auto", {"stiffness_normal": kn / factor}, \
            scene_from(start, {"stiffness_normal": kn / factor}), 0.3, None
    for name, volume in (("c1", 2e-10), ("c2", 1e-9)):
        yield name, f"fixed bridges {volume * 1e12:.0f} nl", {"bridge_volume": volume}, \
            scene_from(start, liquid={"mode": "fixed", "bridge_volume": volume}), 0.05, None
    wet = {"mode": "migration", "water_content": 0.05, "max_bridge_volume": 1e-9}
    yield "c3", "migration, water content 5 %, V_max 1000 nl", wet, scene_from(start, liquid=wet), 0.05, None
    for name, factor in (("d1", 0.85), ("d2", 0.75)):
        yield name, f"overlapping start: heights x{factor}", {"z_scale": factor}, \
            scene_from(scaled_start(start, factor, folder)), 0.05, None
    yield "e1", "dt = t_c/1.5 as simulation.dt", {"dt_over_tc": 1.5}, \
        scene_from(start, simulation={"dt": seed.contact_time / 1.5}), 0.05, None
    for name, k in (("e2", 1.5), ("e3", 2.0)):
        yield name, f"dt = t_c/{k:g} forced (API)", {"dt_over_tc": k}, scene_from(start), 0.05, k
    for name, factor in (("f1", 1e3), ("f2", 1e4)):
        steel = dict(SEED_MATERIAL, name="steel", stiffness_normal=factor * kn)
        walls = dict(scene_from(start), species=[dict(SEED_MATERIAL, name="default"), steel])
        del walls["material"]
        walls["geometry"] = dict(walls["geometry"], wall_species="steel")
        yield name, f"box walls of k_n x{factor:g} (geometry.wall_species), dt auto", \
            {"wall stiffness_normal": factor * kn}, walls, 0.05, None


def guard_cost(start, repeats=15):
    """Wall time of one Guard call with the energy test and without it (max_energy_growth = 0), against the
    steps between two calls at the default output interval (1e-3 s): interleaved A B A B on the same state,
    medians; dry and wet (migration, 1.8 ‰ water, V_max 40 nl)."""
    wet = {"mode": "migration", "water_content": 0.0018, "max_bridge_volume": 4e-11}
    for name, liquid in (("dry", None), ("wet", wet)):
        sim = wetdem.Simulation(wetdem.load_scene(scene_from(start, liquid=liquid)))
        guards = {"energy on": Guard(sim, stream=io.StringIO()),
                  "energy off": Guard(sim, stream=io.StringIO(), max_energy_growth=0.0)}
        steps = int(round(1e-3 / sim.dt))
        chunk, calls = [], {k: [] for k in guards}
        for _ in range(repeats):
            t0 = time.perf_counter()
            sim.advance(steps)
            chunk.append(time.perf_counter() - t0)
            for key, guard in guards.items():
                guard.last_step = -1                      # call it again at this step
                t0 = time.perf_counter()
                guard(sim)
                calls[key].append(time.perf_counter() - t0)
        row = dict(case=f"cost-{name}", n=len(sim.particles), pairs=int(sim.NL.start[-1]), bridges=sim.n_bridges(),
                   steps_per_call=steps, chunk_ms=1e3 * float(np.median(chunk)))
        for key, times in calls.items():
            row[f"guard_ms {key}"] = 1e3 * float(np.median(times))
            row[f"share {key}"] = float(np.median(times) / np.median(chunk))
        record(row)


def false_alarm_margins():
    """How far E rises where nothing is unstable (largest E − min E over the scale S, the guard's measure):
    the undamped stack of tests/test_stability.py (squeezed by 1 and 10 % of the diameter, with and without
    gravity) at dt = t_c/k; and the undamped wet pair held by its bridge (every law with the wetdem dialect,
    every dialect with willett-analytic): the spread of E over the swing of its kinetic energy."""
    import sys
    sys.path.insert(0, os.path.join(HERE, "..", "..", "tests"))
    from test_stability import force_dt, stack, wet_pair
    from wetdem.guard import mechanical_energy
    for squeeze in (0.01, 0.1):
        for gravity in ([0.0, 0.0, -9.81], [0.0, 0.0, 0.0]):
            for k in (2.5, 5.0, 50.0):
                scene = stack(squeeze=squeeze, duration=0.05, gravity=gravity)
                scene["material"] = {"damping_normal": 0.0, "damping_tangential": 0.0}
                sim = wetdem.Simulation(wetdem.load_scene(scene))
                force_dt(sim, k)
                guard = Guard(sim, max_overlap=0.0, max_energy_growth=1e9, stream=io.StringIO())
                try:
                    sim.run(observers=[guard])
                    stop = None
                except SimulationError as exc:
                    stop = which_check(str(exc))
                record(dict(case="margin-stack", squeeze=squeeze, gravity=gravity[2], dt_over_tc=k,
                            steps=sim.step_count, largest_energy_growth=guard.largest_energy_growth, stopped_by=stop))
    laws = [("wetdem", m) for m in ("willett-analytic", "willett-numeric", "rabinovich", "lambert", "weigert", "soulie")]
    laws += [(d, "willett-analytic") for d in ("mercurydpm", "yade", "liggghts")]
    for dialect, model in laws:
        scene = wet_pair(dialect)
        scene["liquid"]["model"] = model
        sim = wetdem.Simulation(wetdem.load_scene(scene))
        parts = [mechanical_energy(sim)]
        for _ in range(400):
            sim.advance(50)
            parts.append(mechanical_energy(sim))
        kinetic = [p["kinetic"] for p in parts]
        total = [p["total"] for p in parts]
        swing = max(kinetic) - min(kinetic)
        record(dict(case="margin-wet-pair", dialect=dialect, model=model, bridges=sim.n_bridges(),
                    kinetic_swing=swing, energy_spread_over_swing=(max(total) - min(total)) / swing))


def record(row):
    row["when"] = time.strftime("%Y-%m-%d %H:%M")
    print(json.dumps(row), flush=True)
    with open(OUT, "a") as fh:
        fh.write(json.dumps(row) + "\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=800, help="particles of the start packing")
    ap.add_argument("--only", default="", help="run only these cases (comma separated, e.g. a1,e2)")
    ap.add_argument("--cost", action="store_true", help="measure the guard's cost per call instead")
    ap.add_argument("--margins", action="store_true", help="measure the energy test's false-alarm margins instead")
    args = ap.parse_args()
    only = {c for c in args.only.split(",") if c}
    if args.margins:
        false_alarm_margins()
        return
    with tempfile.TemporaryDirectory() as folder:
        start = settled_start(args.n, folder)
        if args.cost:
            guard_cost(start)
            return
        for name, what, params, scene, duration, forced in cases(start, folder):
            if only and name not in only:
                continue
            row = dict(case=name, what=what, parameters=params, n=args.n, duration=duration)
            row.update(run_api(scene, duration, forced))
            if forced is None:
                with tempfile.TemporaryDirectory() as run_folder:
                    row.update(run_command(scene, duration, run_folder))
            else:
                row.update(command_status=None, command_message="a forced dt cannot be given to wetdem run")
            record(row)


if __name__ == "__main__":
    main()
