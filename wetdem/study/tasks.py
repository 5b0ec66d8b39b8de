"""The worker side of a study: ``settle_task`` and ``run_task``, each one dask task in a worker process
(docs/studies.md). A task never raises: its result dict says complete (``skipped`` when an identical
complete run was already there) or failed with the error.

A run writes what ``wetdem run`` writes, through the same recorders and writers (wetdem.io), then
study.nc (wetdem.study.dataset) and, last, done.json.
"""
import json
import os
import time
import tomllib
import traceback

from ..analysis import study_bridge_volume
from ..fields import FieldRecorder
from ..errors import OutFolderError, SceneError
from ..io.atomic import atomic_path, file_sha256, inputs_key, write_text
from ..io.checkpoint import SkipFirst, load_checkpoint, load_recorders, save_checkpoint
from ..io.fields_file import write_fields
from ..io.series import SeriesRecorder
from ..io.state_file import save_state
from ..scene import dumps, load_scene, setting_names
from ..simulation import Simulation
from .dataset import study_dataset
from .spec import THREAD_OVERRIDES, mode_overrides, settle_name
from .windows import LiquidWindows


PARTIAL = "partial.npz"     # a study run's checkpoint while it runs (removed once study.nc is written)


def _read_done(folder, scene, key):
    """The done.json record of the complete run in ``folder`` whose inputs are ``scene``'s (None when there
    is none). ``key(part)`` is the folder's key with ``part`` standing for the resolved scene: taken over the
    scene as a dict, so the order in which a scene file or a study gives its keys does not change it. A
    record made before keys were added to the scene matches the scene without the added keys, when they
    hold their defaults (its ``settings`` names the keys it knew). A record keyed over the scene's TOML text,
    whose order followed the order the keys were given in, is matched by that key and re-keyed (its old key
    kept as ``legacy_key``), so that a study whose keys were later given in another order finds it."""
    path = os.path.join(folder, "done.json")
    try:
        with open(path) as fh:
            done = json.load(fh)
    except (OSError, ValueError):
        return None
    if done.get("status") != "complete":
        return None
    for known in [None] if done.get("settings") is None else [None, done["settings"]]:
        text = dumps(scene.settings(folder, known))
        if done.get("key") == key(tomllib.loads(text)):
            return done
        if done.get("key") == key(text):
            done = dict(done, key=key(_scene_dict(scene, folder)), legacy_key=done["key"],
                        settings=setting_names(scene.settings(folder)))
            _write_done(folder, done)
            return done
    return None


def _scene_dict(scene, folder):
    """The resolved scene of a folder's key: its TOML read back (no None values, plain lists)."""
    return tomllib.loads(dumps(scene.settings(folder)))


def _write_done(folder, record):
    with atomic_path(os.path.join(folder, "done.json"), ".json") as tmp, open(tmp, "w") as fh:
        json.dump(record, fh, indent=1, default=float)


def _refuse_other_inputs(folder, name):
    """Raise if ``folder`` holds a complete run whose record does not match the inputs now (a changed setting
    or settling): a study never overwrites a complete run; the user moves it away to run it again."""
    try:
        with open(os.path.join(folder, "done.json")) as fh:
            done = json.load(fh)
    except (OSError, ValueError):
        return
    if done.get("status") == "complete":
        raise OutFolderError(name, f"{folder} holds a complete run made with other inputs (done.json key "
                             f"{done.get('key')}); it is kept as it is: move the folder away to run it again")


def _clear_done(folder):
    try:
        os.remove(os.path.join(folder, "done.json"))
    except FileNotFoundError:
        pass


def failure_result(name, exc):
    """The result dict of a task (or of a lost worker) that failed with ``exc``."""
    kind = type(exc).__name__
    return {"name": name, "status": "failed", "error": f"{kind}: {exc}",
            "traceback": "".join(traceback.format_exception(exc))}


def _start_threads():
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")


def settle_task(study, seed=None, check_only=False):
    """Settle the scene once, dry, with the walls at rest; writes OUT/settle/settled.npz (in a study with
    seeds: one filling per seed, OUT/settle-s<seed>/settled.npz, from simulation.seed = seed). Returns a
    result dict (status complete or failed; with ``skipped`` when it was already there). ``check_only``:
    run nothing; the complete settling's result, or None when there is none."""
    if not check_only:
        _start_threads()
    name = settle_name(seed)
    try:
        folder = os.path.join(study["out"], name)
        over = dict(study["set"])
        over.update(mode_overrides("none"), **{"particles.settle": True})
        if seed is not None:
            over["simulation.seed"] = seed
        over.update(study["settle"]["set"])
        over.update(THREAD_OVERRIDES)
        scene = load_scene(study["scene"], over)

        def key_of(part):
            return inputs_key(name, part)
        key = key_of(_scene_dict(scene, folder))
        done = _read_done(folder, scene, key_of)
        path = os.path.join(folder, "settled.npz")
        if done is not None and os.path.isfile(path):
            return dict(done["result"], start=path, skipped=True)
        if check_only:
            return None
        names, identity, kept = setting_names(scene.settings(folder)), key, {}
        if done is not None:
            # the record matches but its filling is missing (a checkout without it): made again under the
            # record's keys (its own and the one its runs were keyed with), so that the complete runs made
            # from this settling stay complete; the new filling's bits may differ from the lost one's
            # (another CPU), its SHA-256 is recorded
            key, names, identity = done["key"], done.get("settings", names), done["result"].get("key", done["key"])
            kept = {k: done[k] for k in ("legacy_key",) if k in done}
        else:
            _refuse_other_inputs(folder, name)
        os.makedirs(folder, exist_ok=True)
        _clear_done(folder)
        t0 = time.perf_counter()
        sim = Simulation(scene, threads=1)
        save_state(path, sim)
        wall = time.perf_counter() - t0
        free = int((sim.P.inv_mass > 0).sum())
        result = {"name": name, "status": "complete", "key": identity, "start": path, "wall_s": wall,
                  "n_particles": len(sim.P.radius), "n_free": free, "simulated_s": sim.time,
                  "steps": int(sim.step_count), "kinetic_energy": sim.kinetic_energy(), "sha256": file_sha256(path)}
        _write_done(folder, {"name": name, "key": key, "status": "complete",
                             "result": dict(result, start=os.path.basename(path)),   # no machine paths kept
                             "settings": names, **kept})
        return dict(result, skipped=False)
    except Exception as exc:  # noqa: BLE001  (reported, never raised: the client shows it and goes on)
        return failure_result(name, exc)


def run_task(study, run, settled=None, matched=None, check_only=False):
    """One run of the study (in a worker process): returns a result dict (status complete, or failed with
    the error; ``skipped`` when an identical complete run was already there). Never raises. ``check_only``:
    run nothing; the identical complete run's result, or None when there is none."""
    if not check_only:
        _start_threads()
    name = run["name"]
    try:
        if settled is not None and settled.get("status") != "complete":
            raise RuntimeError("the shared settling failed: " + settled.get("error", "?"))
        over = dict(study["set"])
        if settled is not None:
            over.update({"particles.start": settled["start"], "particles.settle": False})
        over.update(run["overrides"])
        if run.get("match"):
            if matched is None or matched.get("status") != "complete":
                raise RuntimeError(f"the matched fixed run {run['match']} failed"
                                   + (f": {matched.get('error')}" if matched else ""))
            over["liquid.water_content"] = float(matched["water_content"])
        over.update(THREAD_OVERRIDES, **{"simulation.threads": run["threads"]})
        scene = load_scene(study["scene"], over)
        folder = os.path.join(study["out"], name)
        settle_key = None if settled is None else settled.get("key")

        def key_of(part):
            return inputs_key("run", part, study["duration"], study["window"], study["snapshot_interval"],
                              run.get("mode"), run.get("dialect"), run.get("bridge_volume"),
                              run.get("steps_per_contact"), run.get("seed"), settle_key)
        key = key_of(_scene_dict(scene, folder))
        done = _read_done(folder, scene, key_of)
        if done is not None and os.path.isfile(os.path.join(folder, "study.nc")):
            return dict(done["result"], skipped=True)
        if check_only:
            return None
        if done is None:        # (a complete record of these inputs without its study.nc is done again)
            _refuse_other_inputs(folder, name)
        os.makedirs(folder, exist_ok=True)
        _clear_done(folder)
        result = _simulate(study, run, scene, folder, key)
        if settled is not None and settled.get("sha256"):
            result["filling_sha256"] = settled["sha256"]
        _write_done(folder, {"name": name, "key": key, "status": "complete", "result": result,
                            "settings": setting_names(scene.settings(folder))})
        return dict(result, skipped=False)
    except Exception as exc:  # noqa: BLE001  (any failure of a run is its result)
        return failure_result(name, exc)


class _Checkpoints:
    """Observer: the run's state with its recorders in OUT/<run>/partial.npz every ``interval_steps`` steps
    of the shear (not at its start or end), so that a study stopped in the middle of a run continues it
    from there with the same bits; ``meta`` carries the wall time spent so far."""

    def __init__(self, path, interval_steps, start_step, end_step, recorders, meta, clock_start):
        self.path, self.interval_steps = path, max(1, int(interval_steps))
        self.start_step, self.end_step = start_step, end_step
        self.recorders, self.meta, self.clock_start = recorders, meta, clock_start
        self._last = start_step

    def __call__(self, sim):
        step = sim.step_count
        if (step - self.start_step) % self.interval_steps or step == self._last or step >= self.end_step:
            return
        self._last = step
        meta = dict(self.meta, wall_before=self.meta["wall_before"] + time.perf_counter() - self.clock_start)
        save_checkpoint(self.path, sim, meta, self.recorders)


def _partial_checkpoint(path, key):
    """The checkpoint a stopped run of this key left in ``path`` (None when there is none, or it belongs to
    other inputs, or cannot be read: the run then starts from the beginning)."""
    if not os.path.isfile(path):
        return None
    try:
        ckpt = load_checkpoint(path)
    except SceneError:
        return None
    return ckpt if ckpt["meta"].get("study_key") == key else None


def _simulate(study, run, scene, folder, key):
    """Run the scene for the study's duration with the series and fields recorders and LiquidWindows,
    checkpointing to OUT/<run>/partial.npz every ``study.checkpoint_interval`` (and continuing from that
    file when a stopped run left one); write the outputs of ``wetdem run`` (scene.toml, series.nc,
    fields.nc, checkpoint.npz: the final state, when output.checkpoint is on) and study.nc. Returns the
    result dict."""
    t0 = time.perf_counter()
    duration = study["duration"]
    partial = os.path.join(folder, PARTIAL)
    ckpt = _partial_checkpoint(partial, key)
    sim = Simulation(scene, threads=run["threads"], restart=ckpt)
    if sim.threads != run["threads"]:       # Simulation caps the threads at numba's: the bits would differ
        raise SceneError("simulation.threads", f"asks for {run['threads']} threads; numba in this worker has "
                         f"{sim.threads} (start the workers with NUMBA_NUM_THREADS >= {run['threads']})")
    free = sim.P.inv_mass > 0
    initial = study_bridge_volume(scene, sim.P.radius[free])
    if ckpt is None:
        fields = FieldRecorder(sim, duration, bridge_volume=initial)
        recorders = {"series": SeriesRecorder(), "fields": fields,
                     "windows": LiquidWindows(sim, fields.grid, duration, study["window"], study["snapshot_interval"])}
        meta = {"study_key": key, "run_start_step": int(sim.step_count), "wall_before": 0.0}
    else:
        recorders = load_recorders(ckpt)
        meta = {k: ckpt["meta"][k] for k in ("study_key", "run_start_step", "wall_before")}
    series, fields, windows = recorders["series"], recorders["fields"], recorders["windows"]
    t_setup = time.perf_counter() - t0
    end_step = meta["run_start_step"] + round(duration / sim.dt)
    observers = [series, fields, windows]
    if ckpt is not None:
        observers = [SkipFirst(obs) for obs in observers]
    every = round(study["checkpoint_interval"] / sim.dt)
    if every > 0:
        observers.append(_Checkpoints(partial, every, meta["run_start_step"], end_step, recorders, meta, t0))
    t1 = time.perf_counter()
    sim.run((end_step - sim.step_count) * sim.dt, observers=observers, progress=False)
    t_run = time.perf_counter() - t1
    toml = scene.to_toml(relative_to=folder)       # the files it names relative to the run's folder
    write_text(os.path.join(folder, "scene.toml"), toml)
    series.write(os.path.join(folder, "series.nc"), toml)
    fields.finish(sim)
    fields.scene_toml = toml
    ds = fields.write(os.path.join(folder, "fields.nc"))
    if scene["output"]["checkpoint"]:
        save_state(os.path.join(folder, "checkpoint.npz"), sim)
    mode = run.get("mode") or ("migration" if scene["liquid"]["mode"] == "migration" else "fixed")
    dialect = run.get("dialect") or scene["liquid"]["dialect"]
    coord = run.get("bridge_volume")
    if coord is None:
        coord = initial
    cost = {"wall_s": meta["wall_before"] + time.perf_counter() - t0, "setup_s": t_setup, "run_s": t_run,
            "n_particles": len(sim.P.radius), "n_free": int(free.sum()), "simulated_s": float(duration),
            "steps": round(duration / sim.dt), "dt": float(sim.dt)}
    sweep_coords = {}
    if (study["sweep"] or {}).get("steps_per_contact"):
        sweep_coords["steps_per_contact"] = float(scene["simulation"]["steps_per_contact"])
    if study["seeds"]:
        sweep_coords["seed"] = int(scene["simulation"]["seed"])
    study_ds, numbers = study_dataset(ds, windows, mode, dialect, float(coord), initial, cost, study["name"],
                                      run["name"], sweep_coords)
    write_fields(study_ds, os.path.join(folder, "study.nc"))
    if os.path.isfile(partial):
        os.remove(partial)
    return dict({"name": run["name"], "status": "complete", "key": key, "mode": mode, "dialect": dialect,
                 "bridge_volume": float(coord), "initial_liquid_per_particle": initial,
                 "liquid_mode": scene["liquid"]["mode"]}, **cost, **numbers)
