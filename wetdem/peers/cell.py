"""The split-bottom cell of a wetdem run in a peer code (LIGGGHTS 3.8, YADE 2023.02a), binned by wetdem's fields code.

Neither peer has an angular-periodic sector, so the sector of a wetdem state (``settled.npz``) is repeated
360°/α times around the axis (``full_cell``): the whole cell holds the same filling, seam pairs included. The
walls are triangle meshes whose chords lie within MESH_SAG of the circles (``wall_facets``); the rough-wall
grains are particles of their own kinds, held still or turned with their wall (kinematic). How each code is set
up: ``wetdem.peers.cell_liggghts`` (dry, or easo liquid migration in the ``liggghts`` dialect) and
``wetdem.peers.cell_yade`` (dry, or fixed-volume bridges in the ``yade`` dialect). ``peer_liquid`` refuses, with
the key, a scene the peer does not compute.

The peer's snapshots of the fields window (every fields.interval) are read back and added to a
``wetdem.fields.FieldAccumulator`` on the wetdem run's own grid, its φ range widened to the whole turn
(``cell_fields``): the touching pairs come from the positions (centre distance < r_i + r_j, as wetdem's contact
count) and each particle's liquid (LIGGGHTS) is its film, so both codes' fields, bands and P(Z) come from one
binning.

    python -m wetdem.peers.cell --study STUDY.toml --code liggghts   # the runs the study's [peers] lists
    python -m wetdem.peers.cell --scene SCENE.toml --start SETTLED.npz --code yade --out OUT [--duration 1]

A run writes OUT/{the code's inputs and log, snapshots, fields.nc, done.json}; a folder whose done.json matches
the inputs is left as it is (resumable), any other is refused. A study's peer run repeats a completed wetdem run
of the study (its scene.toml, from its seed's settling, for the study's duration) and goes to
STUDY_OUT/peers/CODE-RUN; an interrupted one (no done.json) is started again.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from ..errors import SceneError
from ..study.spec import PEER_CODES as CODES      # the peer codes a study's [peers] table may name

FREE, STILL, TURNING = 1, 2, 3          # particle kinds (LIGGGHTS atom types)
MESH_SAG = 2e-6         # m, the largest gap between a mesh's chords and the cylinder or circle they stand for
MESH_ASPECT = 20.0      # the longest side of a facet in chords (LIGGGHTS refuses much thinner facets)


def full_cell(state, alpha):
    """The whole cell from a sector state (a wetdem state file's arrays): every particle repeated at the
    angles kα, k = 0 … 2π/α − 1, its position and velocity turned with it. Returns positions (N, 3) [m],
    velocities (N, 3) [m/s], radii (N,) [m] and LIGGGHTS types (N,): FREE, STILL (carrier: bottom disc or
    inner cylinder) or TURNING (ring or outer cylinder)."""
    from ..geometry.split_bottom import BOTTOM_RING, OUTER_CYLINDER
    copies = int(round(2.0 * math.pi / alpha))
    carrier = np.asarray(state["carrier"])
    kind = np.where(carrier < 0, FREE, np.where((carrier == BOTTOM_RING) | (carrier == OUTER_CYLINDER), TURNING, STILL))
    pos, vel = np.asarray(state["positions"], float), np.asarray(state["velocities"], float)
    out_pos, out_vel = [], []
    for k in range(copies):
        c, s = math.cos(k * alpha), math.sin(k * alpha)
        turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        out_pos.append(pos @ turn.T)
        out_vel.append(vel @ turn.T)
    return (np.concatenate(out_pos), np.concatenate(out_vel), np.tile(np.asarray(state["radii"], float), copies),
            np.tile(kind, copies).astype(np.int64))


def facets_around(radius):
    """Facets around the axis for a polygon of this radius whose chords sag by at most MESH_SAG (a multiple
    of 8, so that every 45° sector is meshed alike)."""
    n = math.pi / math.acos(1.0 - MESH_SAG / radius)
    return int(8 * math.ceil(n / 8))


def _ring_points(radius, n, z):
    phi = 2.0 * math.pi * np.arange(n + 1) / n
    return np.stack([radius * np.cos(phi), radius * np.sin(phi), np.full(n + 1, z)], axis=1)


def _strip(lower, upper):
    """Triangles joining two rows of points (n + 1 each, the last the first again)."""
    tri = []
    for k in range(len(lower) - 1):
        tri += [(lower[k], upper[k], upper[k + 1]), (lower[k], upper[k + 1], lower[k + 1])]
    return tri


def _annulus(r1, r2):
    """Triangles (M, 3, 3) of the annulus r1 < r < r2 at z = 0: facets_around(r2) around, cut into rings
    whose width is at most MESH_ASPECT chords at their inner radius."""
    n = facets_around(r2)
    radii = [r1]
    while radii[-1] < r2:
        radii.append(min(r2, radii[-1] * (1.0 + MESH_ASPECT * 2.0 * math.pi / n)))
    rows = [_ring_points(r, n, 0.0) for r in radii]
    return np.array([t for a, b in zip(rows[:-1], rows[1:]) for t in _strip(a, b)])


def _cylinder(r, height):
    """Triangles (M, 3, 3) of the cylinder of radius r from z = 0 to ``height``, facets_around(r) around, cut
    into rows at most MESH_ASPECT chords high."""
    n = facets_around(r)
    rows = int(math.ceil(height / (MESH_ASPECT * 2.0 * math.pi * r / n)))
    zs = np.linspace(0.0, height, rows + 1)
    points = [_ring_points(r, n, z) for z in zs]
    return np.array([t for a, b in zip(points[:-1], points[1:]) for t in _strip(a, b)])


def touching_pairs(pos, radii):
    """The touching pairs as a half list in CSR form (start (N+1,), partner, touch): centre distance < r_i + r_j
    (scipy's cKDTree within 2 max r, then the exact test)."""
    from scipy.spatial import cKDTree
    pairs = cKDTree(pos).query_pairs(2.0 * float(radii.max()), output_type="ndarray")
    d = np.linalg.norm(pos[pairs[:, 0]] - pos[pairs[:, 1]], axis=1)
    pairs = pairs[d < radii[pairs[:, 0]] + radii[pairs[:, 1]]]
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    start = np.zeros(len(pos) + 1, np.int64)
    np.add.at(start, pairs[:, 0] + 1, 1)
    return np.cumsum(start), pairs[:, 1].astype(np.int32), np.ones(len(pairs), np.uint8)


def whole_turn_grid(grid):
    """The same bins as a sector grid (``wetdem.fields.FieldGrid`` on r, φ, z) over φ = 0 … 2π."""
    from ..fields import FieldGrid
    ranges = grid.ranges.copy()
    ranges[1] = (0.0, 2.0 * math.pi)
    return FieldGrid(grid.coordinates, ranges, grid.bins, grid.method, grid.width, grid.bounds)


def wall_facets(geometry):
    """The cell's walls as triangles (M, 3, 3) [m] by name: ``disc`` (still, R_i < r < R_s at z = 0), ``ring``
    (turning, R_s < r < R_o), ``inner`` (still cylinder r = R_i) and ``outer`` (turning cylinder r = R_o), each
    from z = 0 to the cell's height."""
    r_i, r_s, r_o, h = (geometry[k] for k in ("inner_radius", "split_radius", "outer_radius", "height"))
    return {"disc": _annulus(r_i, r_s), "ring": _annulus(r_s, r_o), "inner": _cylinder(r_i, h),
            "outer": _cylinder(r_o, h)}


def cell_fields(snapshots, grid, density, omega, t_start, t_end, interval, scene_text="", mask=None):
    """The fields of a peer's snapshots on a whole-turn grid: a fields.nc Dataset (wetdem.fields.fields_dataset;
    ``snapshots``: dicts of x, v (N, 3), radius, type and optionally liquid (N,) [m^3], each particle's liquid;
    ``mask``: mask_solid_fraction and mask_samples, as the wetdem run's FieldRecorder has them)."""
    from ..fields import FieldAccumulator, fields_dataset
    acc = None
    for d in snapshots:
        free = d["type"] == FREE
        mass = density * 4.0 / 3.0 * math.pi * d["radius"] ** 3
        inv_mass = np.where(free, 1.0 / mass, 0.0)
        start, partner, touch = touching_pairs(d["x"], d["radius"])
        if acc is None:
            acc = FieldAccumulator(grid, len(d["radius"]))
        acc.add(d["x"], d["v"], d["radius"], inv_mass, film=d.get("liquid"), start=start, partner=partner,
                touch=touch)
    return fields_dataset(grid, acc, omega=omega, t_start=t_start, t_end=t_end, interval=interval, scene=scene_text,
                          **(mask or {}))


def _refuse(code, key, value, why):
    raise SceneError(key, f"{code} cannot run this: {why}", value)


def _all_none(value):
    return all(v == "none" for v in (value if isinstance(value, list) else [value]))


def peer_liquid(code, scene):
    """The liquid settings of ``scene`` in the peer ``code``: None (dry), LIGGGHTS' easo settings
    (wetdem.peers.liggghts.MIGRATION's keys) or YADE's fixed-volume ones (wetdem.peers.yade.FIXED's keys); a
    SceneError naming the key for what the peer does not compute as wetdem does."""
    from ..dialects import get_dialect
    liq = scene["liquid"]
    mode = liq["mode"]
    if mode == "none":
        return None
    wanted = {"liggghts": "migration", "yade": "fixed"}[code]
    if mode != wanted:
        _refuse(code, "liquid.mode", mode, {"liggghts": "its bridges are fed by films (easo): migration only",
                                            "yade": "the Debian build has no liquid migration (no LIQMIGRATION): "
                                                    "fixed only"}[code])
    if liq["dialect"] != code:
        _refuse(code, "liquid.dialect", liq["dialect"], f"compare it with a run of the {code} dialect")
    if not _all_none(liq["walls"]):
        _refuse(code, "liquid.walls", liq["walls"], "its walls form no bridges: use 'none'")
    for key in ("rupture", "formation", "formation_order", "rupture_rule", "bridge_fraction", "viscous_min_gap"):
        if key in liq and liq[key] not in (None, "auto"):
            _refuse(code, f"liquid.{key}", liq[key], "it computes the dialect's own ('auto')")
    if liq.get("evaporation_rate"):
        _refuse(code, "liquid.evaporation_rate", liq["evaporation_rate"], "it has no evaporation")
    theta = liq["contact_angle_deg"]
    if code == "yade":
        from .cell_yade import CAPILLARY_TYPES
        if liq["model"] not in CAPILLARY_TYPES:
            _refuse(code, "liquid.model", liq["model"], "checked laws: " + ", ".join(CAPILLARY_TYPES))
        if liq["viscosity"]:
            _refuse(code, "liquid.viscosity", liq["viscosity"], "ViscElCapMat has no lubrication force")
        return {"bridge_volume": liq["bridge_volume"], "surface_tension": liq["surface_tension"],
                "contact_angle_deg": theta, "model": CAPILLARY_TYPES[liq["model"]]}
    if liq["model"] != get_dialect(code).native_model:
        _refuse(code, "liquid.model", liq["model"], "easo's force is Soulié's law: use 'soulie'")
    if liq["water_content"] is None:
        _refuse(code, "liquid.water_content", None, "its films are one liquid content per solid volume: give "
                                                    "liquid.water_content instead of film volumes")
    if liq["rough_walls"] != "film":
        _refuse(code, "liquid.rough_walls", liq["rough_walls"], "its rough grains are atoms that carry films")
    if liq["min_film_volume"]:
        _refuse(code, "liquid.min_film_volume", liq["min_film_volume"], "its films have no residue")
    if liq["particle_conserve"]:
        _refuse(code, "liquid.particle_conserve", True, "it re-shares a ruptured bridge by r^3")
    from .liggghts import MIGRATION
    return dict(MIGRATION, surface_liquid_content=liq["water_content"], surface_tension=liq["surface_tension"],
                contact_angle_deg=theta, viscosity=liq["viscosity"],
                max_separation_ratio=1.0 + get_dialect(code).rupture_cap_ratio)


def run_cell(scene_path, start, out, overrides=None, duration=1.0, code="liggghts", binary=None, timeout=None,
             threads=1):
    """Run the cell of ``scene_path`` (with ``overrides``) from the sector state ``start`` in the peer ``code``
    for ``duration`` [s] of shear and write OUT/fields.nc on the wetdem run's grid (its fields window:
    fields.start … fields.end, snapshots every fields.interval). Returns the done.json record."""
    from .. import Simulation, load_scene
    from ..fields import FieldRecorder
    from ..geometry.split_bottom import angular_velocity, sector_angle
    from ..io.atomic import file_sha256, inputs_key
    from ..io.state_file import load_state
    if code not in CODES:
        raise ValueError(f"code {code!r}: the peers are " + ", ".join(CODES))
    overrides = dict(overrides or {}, **{"particles.start": os.path.abspath(start), "particles.settle": False,
                                         "simulation.progress": False, "simulation.threads": 1})
    scene = load_scene(scene_path, overrides)
    if scene["geometry"]["kind"] != "split-bottom":
        raise SceneError("geometry.kind", "the peers run the split-bottom cell", scene["geometry"]["kind"])
    liquid = peer_liquid(code, scene)
    out = Path(out)
    # the start named relative to OUT: no machine path in the key
    key = inputs_key(scene.settings(out.resolve()), file_sha256(start), duration, code)
    done_path = out / "done.json"
    if done_path.exists():
        done = json.loads(done_path.read_text())
        if done.get("key") == key:
            return done
        raise FileExistsError(f"{out}: holds a {done.get('code', 'peer')} cell run of other inputs (done.json); "
                              "give another OUT")
    if out.exists() and any(out.iterdir()):
        raise FileExistsError(f"{out}: not empty and no done.json (an interrupted run?); remove it or give another OUT")
    out.mkdir(parents=True, exist_ok=True)
    sim = Simulation(scene)
    geo, mat = scene["geometry"], scene["material"]
    omega = angular_velocity(geo)
    recorder = FieldRecorder(sim, duration)          # the wetdem run's fields window, interval and grid
    t_start, t_end = recorder.t_start - sim.time, recorder.t_end - sim.time
    dt = sim.dt
    steps_before = int(round(t_start / dt))
    dump_every = recorder.interval_steps
    steps_window = int(round(t_end / dt)) - steps_before
    snapshots = steps_window // dump_every + 1
    pos, vel, radii, kind = full_cell(load_state(os.path.abspath(start)), sector_angle(geo))
    facets = wall_facets(geo)
    gravity = -float(scene["simulation"]["gravity"][2])
    skin = 0.2 * float(np.mean(radii[kind == FREE]))
    t0 = time.perf_counter()
    if code == "liggghts":
        from . import cell_liggghts
        files, runs, version = cell_liggghts.run(out, pos, vel, radii, kind, facets, mat, liquid, dt, gravity, omega,
                                                 geo, steps_before, dump_every, steps_window, skin, binary, timeout)
        loop, threads = sum(r["loop_seconds"] for r in runs), 1
        read = lambda path: cell_liggghts.read_dump(path)[1]
        extra = {}
    else:
        from . import cell_yade
        from .common import SEED_MATERIAL
        from .yade import yade_material
        material = yade_material(dict(SEED_MATERIAL, kn=mat["stiffness_normal"], kt=mat["stiffness_tangential"],
                                      gamman=mat["damping_normal"], gammat=mat["damping_tangential"],
                                      mu=mat["friction"], density=mat["density"]))
        still = np.concatenate([facets["disc"], facets["inner"]])
        turning = np.concatenate([facets["ring"], facets["outer"]])
        files, res, version = cell_yade.run(out, pos, vel, radii, kind, still, turning, material, liquid, dt, gravity,
                                            omega, geo, steps_before, dump_every, snapshots, 0.5 * skin, threads,
                                            binary, timeout)
        loop, threads = res["loop_seconds"], res["threads"]
        read = lambda path: cell_yade.read_snapshot(path, radii, kind)
        extra = {"collider_runs": res["collider_runs"], "bridges_at_end": res["bridges"]}
    wall = time.perf_counter() - t0
    ds = cell_fields((read(p) for p in files), whole_turn_grid(recorder.grid), mat["density"], omega, t_start, t_end,
                     dump_every * dt, scene.to_toml(out.resolve()), recorder.mask)
    ds.attrs.update(code=version, source="wetdem/peers/cell.py")
    ds.to_netcdf(out / "fields.nc")
    steps = steps_before + steps_window
    done = {"key": key, "code": code, "version": version, "liquid": scene["liquid"]["mode"],
            "dialect": scene["liquid"]["dialect"] if liquid else None, "n_atoms": len(radii),
            "n_free": int(np.sum(kind == FREE)), "steps": steps, "dt": dt, "threads": threads, "loop_seconds": loop,
            "wall_seconds": wall, "particle_steps_per_s": len(radii) * steps / loop if loop > 0 else math.nan,
            "snapshots": len(files), "fields_window": [t_start, t_end], **extra}
    done_path.write_text(json.dumps(done, indent=1))
    return done


def study_runs(study_path, code, seed=None, run=None):
    """The peer runs a study's ``[peers]`` table asks of ``code``: a list of (run name, scene path, start state,
    duration, out folder), each repeating the completed wetdem run of that name and seed (its scene.toml, from its
    seed's settling) in STUDY_OUT/peers/CODE-RUN. ``seed``, ``run``: only that seed or run (name without seed)."""
    from ..study.spec import load_study, settle_name
    study = load_study(study_path)
    peers = study["peers"]
    if not peers or code not in peers["codes"]:
        raise SceneError(f"peers.{code}", f"{study_path} asks no runs of {code} (a [peers] table lists them)")
    seeds = peers["seeds"]
    if seed is not None:
        if seed not in seeds:
            raise SceneError("peers.seeds", f"--seed {seed} is not one of the peers' seeds {seeds}")
        seeds = [seed]
    names = peers["codes"][code]
    if run is not None:
        if run not in names:
            raise SceneError(f"peers.{code}", f"--run {run} is not one of its runs {names}")
        names = [run]
    out = []
    for s in seeds:
        suffix = "" if s is None else f"-s{s}"
        for name in names:
            folder = os.path.join(study["out"], name + suffix)
            scene = os.path.join(folder, "scene.toml")
            if not os.path.isfile(os.path.join(folder, "done.json")) or not os.path.isfile(scene):
                raise FileNotFoundError(f"{folder}: the wetdem run is not complete; run the study first "
                                        f"(wetdem study {study_path})")
            start = os.path.join(study["out"], settle_name(s), "settled.npz")
            out.append((name + suffix, scene, start, study["duration"],
                        os.path.join(study["out"], "peers", f"{code}-{name}{suffix}")))
    return out


def run_study(study_path, code, seed=None, run=None, threads=1, log=print):
    """Every peer run of ``study_runs`` not yet done, in order (an interrupted one is started again): a list of
    their done.json records."""
    records = []
    for name, scene, start, duration, out in study_runs(study_path, code, seed, run):
        if os.path.isdir(out) and not os.path.isfile(os.path.join(out, "done.json")):
            log(f"{out}: an interrupted run (no done.json); its files are removed and it starts again")
            shutil.rmtree(out)
        t0 = time.perf_counter()
        done = run_cell(scene, start, out, duration=duration, code=code, threads=threads)
        log(f"{code} {name}: done ({time.perf_counter() - t0:.0f} s; loop {done['loop_seconds']:.0f} s, "
            f"{done['particle_steps_per_s'] / 1e6:.2f} M particle-steps/s)")
        records.append(done)
    return records


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m wetdem.peers.cell", description=__doc__.split("\n\n")[0])
    ap.add_argument("--code", choices=CODES, required=True, help="the peer code")
    ap.add_argument("--study", help="a wetdem study file whose [peers] table lists the runs to repeat")
    ap.add_argument("--seed", type=int, help="with --study: only this seed")
    ap.add_argument("--run", help="with --study: only this run (its name without the seed)")
    ap.add_argument("--scene", help="the wetdem scene (TOML) of the cell (without --study)")
    ap.add_argument("--start", help="the sector state to start from, a wetdem settled.npz (without --study)")
    ap.add_argument("--duration", type=float, default=1.0, help="s of shear (without --study; default 1)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scene override (TOML value)")
    ap.add_argument("--out", help="output folder (without --study)")
    ap.add_argument("--threads", type=int, default=1, help="YADE's OpenMP threads (default 1)")
    args = ap.parse_args(argv)
    try:
        if args.study:
            if args.scene or args.start or args.out or args.set:
                ap.error("--study takes its scenes, starts and folders from the study: no --scene, --start, --out, --set")
            json.dump(run_study(args.study, args.code, args.seed, args.run, args.threads), sys.stdout, indent=1)
        elif args.scene and args.start and args.out:
            from ..scene import parse_override_value
            overrides = {}
            for item in args.set:
                key, sep, value = item.partition("=")
                if not sep:
                    ap.error(f"--set {item}: takes KEY=VALUE (for example geometry.rotation_rpm=3)")
                overrides[key] = parse_override_value(value)
            json.dump(run_cell(args.scene, args.start, args.out, overrides, args.duration, args.code,
                               threads=args.threads), sys.stdout, indent=1)
        else:
            ap.error("give --study, or --scene, --start and --out")
    except (SceneError, FileNotFoundError, FileExistsError) as exc:
        sys.exit(f"error: {exc}")
    print()


if __name__ == "__main__":
    main()
