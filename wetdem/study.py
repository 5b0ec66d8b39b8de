"""Parameter studies on dask.distributed: ``wetdem study STUDY.toml`` (docs/studies.md).

A study is a sweep over bridge volume and dialect of one scene: fixed-volume runs (every contact gets a
bridge of V_b; V_b = 0 is the dry run), migration runs whose initial water content matches the measured
water content of a fixed run, and any explicit runs. Each run is one task on a dask.distributed cluster —
a LocalCluster on this machine by default (one single-threaded worker process per core), or an existing
cluster given by its scheduler address — and writes its own folder::

    OUT/settle/settled.npz, done.json         the shared settled start (when [settle] is on)
    OUT/<run>/fields.nc, series.nc, scene.toml, checkpoint.npz   as ``wetdem run``
    OUT/<run>/study.nc                          fields + run scalars + water-content windows, with
                                                length-1 dimensions mode, dialect, bridge_volume
    OUT/<run>/done.json                         written last: the run is complete

``done.json`` carries a key (a hash of the resolved scene and the study settings); a re-run skips every
run whose done.json holds the same key, and redoes any other (a run killed before done.json — or one
whose settings changed — is not complete). A run that fails is reported with its error; the others go
on. Finally the study.nc files are combined per mode with ``xarray.open_mfdataset(...,
combine="by_coords")`` (a hypercube over dialect × bridge_volume) and the modes are stacked on a
``mode`` dimension (outer join, NaN where a combination was not run) into ``OUT/<name>.nc``.

In a migration run the ``bridge_volume`` coordinate of study.nc is the bridge volume of the fixed run
whose water content it matches (so the runs stand side by side); the mean initial liquid per particle
(the coordinate of the run's own fields.nc, ``wetdem.fields.study_bridge_volume``) is the variable
``initial_liquid_per_particle``.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import time
import traceback

import numpy as np

from .errors import SceneError
from .scene import load_scene, read_toml

# ---- the study file -----------------------------------------------------------------------------------
STUDY_KEYS = {
    "study": {"name", "scene", "out", "duration", "workers", "window", "snapshot_interval", "set"},
    "settle": {"enabled", "set"},
    "sweep": {"bridge_volume", "dialect", "set"},
    "migration": {"match", "dialect", "match_dialect", "max_bridge_volume_factor", "set"},
    "run": {"name", "mode", "set"},
}
MODES = ("fixed", "migration")
DIALECT_NAMES = ("wetdem", "mercurydpm", "yade", "liggghts")
THREAD_OVERRIDES = {"simulation.threads": 1, "simulation.progress": False}


def _nl(volume):
    """A bridge volume as a short name part: 2e-11 → '20nl'."""
    return f"{volume * 1e12:g}nl"


def _check_keys(table, allowed, where):
    if not isinstance(table, dict):
        raise SceneError(where, "must be a table", table)
    for key in table:
        if key not in allowed:
            raise SceneError(f"{where}.{key}", "is not a study key (valid: " + ", ".join(sorted(allowed)) + ")")


def _number(value, key, positive=False, low=None):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SceneError(key, "must be a number", value)
    if positive and not value > 0:
        raise SceneError(key, "must be > 0", value)
    if low is not None and value < low:
        raise SceneError(key, f"must be >= {low}", value)
    return float(value)


def _overrides(table, key):
    table = table or {}
    if not isinstance(table, dict):
        raise SceneError(key, "must be a table of dotted scene keys, e.g. { \"fields.start\" = 1.0 }", table)
    return dict(table)


def _dialects(value, key):
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not value:
        raise SceneError(key, "must be a list of dialect names", value)
    for name in value:
        if name not in DIALECT_NAMES:
            raise SceneError(key, "unknown dialect (valid: " + ", ".join(DIALECT_NAMES) + ")", name)
    return list(value)


def _volumes(value, key, allow_zero=True):
    if not isinstance(value, list) or not value:
        raise SceneError(key, "must be a list of bridge volumes [m^3]", value)
    out = [_number(v, key, low=0.0) for v in value]
    if not allow_zero and any(v == 0 for v in out):
        raise SceneError(key, "must be > 0 [m^3]", value)
    if len(set(out)) != len(out):
        raise SceneError(key, "lists a volume twice", value)
    return out


def load_study(path, out=None):
    """Read and check a study file; returns a plain dict with every path made absolute. ``out`` replaces
    study.out (a path relative to the current directory)."""
    data = read_toml(path, "STUDY")
    for table in data:
        if table not in STUDY_KEYS:
            raise SceneError(table, "is not a study table (valid: " + ", ".join(STUDY_KEYS) + ")")
    base = os.path.dirname(os.path.abspath(path))
    st = data.get("study", {})
    _check_keys(st, STUDY_KEYS["study"], "study")
    if "scene" not in st:
        raise SceneError("study.scene", "is required (the scene file, relative to the study file)")
    scene = os.path.join(base, st["scene"])
    if not os.path.isfile(scene):
        raise SceneError("study.scene", "file not found", scene)
    name = st.get("name", os.path.splitext(os.path.basename(path))[0])
    if not isinstance(name, str) or not name or "/" in name:
        raise SceneError("study.name", "must be a non-empty name without '/'", name)
    study = {
        "name": name, "scene": scene, "path": os.path.abspath(path),
        "out": os.path.abspath(out) if out else os.path.normpath(os.path.join(base, st.get("out", "runs"))),
        "duration": _number(st.get("duration", 1.0), "study.duration", positive=True),
        "workers": int(_number(st.get("workers", 0), "study.workers", low=0)),
        "window": _number(st.get("window", 0.25), "study.window", positive=True),
        "snapshot_interval": _number(st.get("snapshot_interval", 0.01), "study.snapshot_interval", positive=True),
        "set": _overrides(st.get("set"), "study.set"),
    }
    se = data.get("settle", {})
    _check_keys(se, STUDY_KEYS["settle"], "settle")
    study["settle"] = {"enabled": bool(se.get("enabled", bool(se))), "set": _overrides(se.get("set"), "settle.set")}
    sw = data.get("sweep")
    if sw is not None:
        _check_keys(sw, STUDY_KEYS["sweep"], "sweep")
        if "bridge_volume" not in sw:
            raise SceneError("sweep.bridge_volume", "is required (a list of bridge volumes [m^3]; 0 = dry)")
        sw = {"bridge_volume": _volumes(sw["bridge_volume"], "sweep.bridge_volume"),
              "dialect": _dialects(sw.get("dialect", ["wetdem"]), "sweep.dialect"),
              "set": _overrides(sw.get("set"), "sweep.set")}
    study["sweep"] = sw
    mi = data.get("migration")
    if mi is not None:
        _check_keys(mi, STUDY_KEYS["migration"], "migration")
        if "match" not in mi:
            raise SceneError("migration.match", "is required (bridge volumes [m^3] of the fixed runs to match)")
        match_dialect = mi.get("match_dialect", "wetdem")
        _dialects([match_dialect], "migration.match_dialect")
        mi = {"match": _volumes(mi["match"], "migration.match", allow_zero=False),
              "dialect": _dialects(mi.get("dialect", ["wetdem"]), "migration.dialect"),
              "match_dialect": match_dialect,
              "max_bridge_volume_factor": _number(mi.get("max_bridge_volume_factor", 2.0),
                                                  "migration.max_bridge_volume_factor", positive=True),
              "set": _overrides(mi.get("set"), "migration.set")}
    study["migration"] = mi
    runs = data.get("run", [])
    if not isinstance(runs, list):
        raise SceneError("run", "must be an array of tables ([[run]])", runs)
    study["runs"] = []
    for k, run in enumerate(runs):
        _check_keys(run, STUDY_KEYS["run"], f"run[{k}]")
        if not isinstance(run.get("name"), str) or not run["name"] or "/" in run["name"]:
            raise SceneError(f"run[{k}].name", "is required (a folder name without '/')", run.get("name"))
        mode = run.get("mode")
        if mode is not None and mode not in MODES:
            raise SceneError(f"run[{k}].mode", "must be fixed or migration", mode)
        study["runs"].append({"name": run["name"], "mode": mode, "set": _overrides(run.get("set"), f"run[{k}].set")})
    return study


def plan(study):
    """The runs of a study, in submission order (fixed runs first, then migration runs, then explicit
    runs): dicts with name, mode (fixed/migration; None: from the scene), dialect, bridge_volume (the
    study coordinate; None: from the scene), overrides, and for migration runs ``match`` (the name of the
    fixed run whose water content they take) and ``max_bridge_volume``."""
    runs = []
    names = set()

    def add(run):
        if run["name"] in names or run["name"] == "settle":
            raise SceneError("run.name", "names a run twice (or is 'settle')", run["name"])
        names.add(run["name"])
        runs.append(run)

    def fixed_run(volume, dialect, extra):
        name = f"dry-{dialect}" if volume == 0 else f"fixed-{dialect}-{_nl(volume)}"
        over = mode_overrides("none") if volume == 0 else dict(mode_overrides("fixed"), **{
            "liquid.dialect": dialect, "liquid.bridge_volume": volume})
        over.update(extra)
        return {"name": name, "mode": "fixed", "dialect": dialect, "bridge_volume": volume, "overrides": over,
                "match": None}

    sw, mi = study["sweep"], study["migration"]
    if sw:
        for dialect in sw["dialect"]:
            for volume in sw["bridge_volume"]:
                add(fixed_run(volume, dialect, sw["set"]))
    if mi:
        for volume in mi["match"]:
            matched = f"fixed-{mi['match_dialect']}-{_nl(volume)}"
            if matched not in names:
                add(fixed_run(volume, mi["match_dialect"], sw["set"] if sw else {}))
            for dialect in mi["dialect"]:
                over = dict(mode_overrides("migration"), **{
                    "liquid.dialect": dialect, "liquid.max_bridge_volume": mi["max_bridge_volume_factor"] * volume})
                over.update(mi["set"])
                add({"name": f"migration-{dialect}-{_nl(volume)}", "mode": "migration", "dialect": dialect,
                     "bridge_volume": volume, "overrides": over, "match": matched})
    for run in study["runs"]:
        add({"name": run["name"], "mode": run["mode"], "dialect": None, "bridge_volume": None,
             "overrides": dict(run["set"]), "match": None})
    return runs


def mode_overrides(mode):
    """Overrides that switch the scene to ``liquid.mode = mode``: the mode, and the keys that mode ignores
    back to their defaults (None), so that a migration scene can be run fixed or dry."""
    from .liquid import keys_without_effect
    return {"liquid.mode": mode, **{f"liquid.{name}": None for name in keys_without_effect(mode)}}


# ---- one run, in a worker -----------------------------------------------------------------------------
def _key(*parts):
    h = hashlib.sha256()
    for part in parts:
        h.update(json.dumps(part, sort_keys=True, default=str).encode())
    return h.hexdigest()[:16]


def _read_done(folder, key):
    path = os.path.join(folder, "done.json")
    try:
        with open(path) as fh:
            done = json.load(fh)
    except (OSError, ValueError):
        return None
    if done.get("key") != key or done.get("status") != "complete":
        return None
    return done


def _write_done(folder, record):
    from .io.atomic import atomic_path
    with atomic_path(os.path.join(folder, "done.json"), ".json") as tmp, open(tmp, "w") as fh:
        json.dump(record, fh, indent=1, default=float)


def _clear_done(folder):
    try:
        os.remove(os.path.join(folder, "done.json"))
    except FileNotFoundError:
        pass


def _failure(name, exc):
    kind = type(exc).__name__
    return {"name": name, "status": "failed", "error": f"{kind}: {exc}",
            "traceback": "".join(traceback.format_exception(exc))}


def _start_threads():
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")


def settle_task(study):
    """Settle the scene once, dry, with the walls at rest; writes OUT/settle/settled.npz. Returns a result
    dict (status complete or failed; with ``skipped`` when it was already there)."""
    _start_threads()
    try:
        from .io.state_file import save_state
        from .simulation import Simulation
        folder = os.path.join(study["out"], "settle")
        over = dict(study["set"])
        over.update(mode_overrides("none"), **{"particles.settle": True})
        over.update(study["settle"]["set"])
        over.update(THREAD_OVERRIDES)
        scene = load_scene(study["scene"], over)
        key = _key("settle", scene.to_toml())
        done = _read_done(folder, key)
        path = os.path.join(folder, "settled.npz")
        if done is not None and os.path.isfile(path):
            return dict(done["result"], skipped=True)
        os.makedirs(folder, exist_ok=True)
        _clear_done(folder)
        t0 = time.perf_counter()
        sim = Simulation(scene, threads=1)
        save_state(path, sim)
        wall = time.perf_counter() - t0
        free = int((sim.P.inv_mass > 0).sum())
        result = {"name": "settle", "status": "complete", "key": key, "start": path, "wall_s": wall,
                  "n_particles": len(sim.P.radius), "n_free": free, "simulated_s": sim.time,
                  "steps": int(sim.step_count), "kinetic_energy": sim.kinetic_energy()}
        _write_done(folder, {"name": "settle", "key": key, "status": "complete", "result": result})
        return dict(result, skipped=False)
    except Exception as exc:  # noqa: BLE001  (reported, never raised: the client shows it and goes on)
        return _failure("settle", exc)


class LiquidWindows:
    """Observer: the fields' liquid, solid volume and contacts accumulated in consecutive time windows
    (one FieldAccumulator per window on the run's grid), for water content in the band vs outside over
    time."""

    def __init__(self, sim, grid, duration, window, interval):
        from .fields import FieldAccumulator
        self.interval_steps = max(1, round(interval / sim.dt))
        self.t0 = sim.time
        self.n = max(1, round(duration / window))
        self.window = duration / self.n
        self.accs = [FieldAccumulator(grid, len(sim.P.radius)) for _ in range(self.n)]
        self._last = -1

    def __call__(self, sim):
        if sim.step_count % self.interval_steps or sim.step_count == self._last:
            return
        self._last = sim.step_count
        k = min(self.n - 1, max(0, math.floor((sim.time - self.t0) / self.window + 1e-9)))
        self.accs[k].add_simulation(sim)

    def arrays(self):
        """(times, solid volume, liquid volume, contacts, particles), the last four shaped (window, r, z),
        per snapshot averages."""
        from .fields import BRIDGE, CONTACTS, FILM, NUMBER, VOLUME

        def ch(acc, c):
            return acc.channel(c)[:, 0, :]

        times = self.window * (np.arange(self.n) + 0.5)
        return (times, np.stack([ch(a, VOLUME) for a in self.accs]),
                np.stack([ch(a, FILM) + ch(a, BRIDGE) for a in self.accs]),
                np.stack([ch(a, CONTACTS) for a in self.accs]), np.stack([ch(a, NUMBER) for a in self.accs]))


def run_task(study, run, settled=None, matched=None):
    """One run of the study (in a worker process): returns a result dict (status complete, or failed with
    the error; ``skipped`` when an identical complete run was already there). Never raises."""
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
        over.update(THREAD_OVERRIDES)
        scene = load_scene(study["scene"], over)
        folder = os.path.join(study["out"], name)
        key = _key("run", scene.to_toml(), study["duration"], study["window"], study["snapshot_interval"],
                   run.get("mode"), run.get("dialect"), run.get("bridge_volume"),
                   None if settled is None else settled.get("key"))
        done = _read_done(folder, key)
        if done is not None and os.path.isfile(os.path.join(folder, "study.nc")):
            return dict(done["result"], skipped=True)
        os.makedirs(folder, exist_ok=True)
        _clear_done(folder)
        result = _simulate(study, run, scene, folder, key)
        _write_done(folder, {"name": name, "key": key, "status": "complete", "result": result})
        return dict(result, skipped=False)
    except Exception as exc:  # noqa: BLE001  (any failure of a run is its result)
        return _failure(name, exc)


def _simulate(study, run, scene, folder, key):
    from .fields import FieldRecorder, study_bridge_volume
    from .io.series import SeriesRecorder
    from .io.state_file import save_state
    from .simulation import Simulation
    t0 = time.perf_counter()
    sim = Simulation(scene, threads=1)
    t_setup = time.perf_counter() - t0
    duration = study["duration"]
    series = SeriesRecorder()
    fields = FieldRecorder(sim, duration)
    windows = LiquidWindows(sim, fields.grid, duration, study["window"], study["snapshot_interval"])
    t1 = time.perf_counter()
    sim.run(duration, observers=[series, fields, windows], progress=False)
    t_run = time.perf_counter() - t1
    toml = scene.to_toml()
    with open(os.path.join(folder, "scene.toml"), "w") as fh:
        fh.write(toml)
    series.write(os.path.join(folder, "series.nc"), toml)
    fields.finish(sim)
    ds = fields.dataset()
    from .io.fields_file import write_fields
    write_fields(ds, os.path.join(folder, "fields.nc"))
    if scene["output"]["checkpoint"]:
        save_state(os.path.join(folder, "checkpoint.npz"), sim)
    free = sim.P.inv_mass > 0
    mode = run.get("mode") or ("migration" if scene["liquid"]["mode"] == "migration" else "fixed")
    dialect = run.get("dialect") or scene["liquid"]["dialect"]
    coord = run.get("bridge_volume")
    initial = study_bridge_volume(scene, sim.P.radius[free])
    if coord is None:
        coord = initial
    cost = {"wall_s": time.perf_counter() - t0, "setup_s": t_setup, "run_s": t_run,
            "n_particles": len(sim.P.radius), "n_free": int(free.sum()), "simulated_s": float(duration),
            "steps": round(duration / sim.dt), "dt": float(sim.dt)}
    study_ds, numbers = _study_dataset(ds, windows, mode, dialect, float(coord), initial, cost, study["name"],
                                       run["name"])
    from .io.fields_file import write_fields as _write
    _write(study_ds, os.path.join(folder, "study.nc"))
    return dict({"name": run["name"], "status": "complete", "key": key, "mode": mode, "dialect": dialect,
                 "bridge_volume": float(coord), "initial_liquid_per_particle": initial,
                 "liquid_mode": scene["liquid"]["mode"]}, **cost, **numbers)


# ---- analysis of one run's fields ---------------------------------------------------------------------
def surface_fit(omega_ratio, solid_fraction, r, z, depth=(1.0, 3.0)):
    """The surface flow: the surface height h (where the r-averaged solid fraction falls to half its bulk
    value), the ω/Ω profile averaged (solid-fraction weighted) over depth[0]..depth[1] bin heights below
    it, and its erf fit. Returns (h, profile, R_c, W); NaNs when there is no profile."""
    from .analysis import fit_erf
    om = np.asarray(omega_ratio, float)
    phi = np.nan_to_num(np.asarray(solid_fraction, float))
    r, z = np.asarray(r, float), np.asarray(z, float)
    phi_z = phi.mean(axis=0)
    if not np.any(phi_z > 0):
        return math.nan, np.full(len(r), np.nan), math.nan, math.nan
    filled = phi_z > 0.05 * phi_z.max()
    top = np.max(np.nonzero(filled)[0])
    bulk = float(np.median(phi_z[: max(1, top // 2 + 1)]))
    above = np.nonzero(phi_z >= 0.5 * bulk)[0]
    k = int(above.max())
    if k + 1 < len(z) and phi_z[k] > phi_z[k + 1]:      # interpolate the half-bulk crossing
        frac = (phi_z[k] - 0.5 * bulk) / (phi_z[k] - phi_z[k + 1])
        h = float(z[k] + frac * (z[k + 1] - z[k]))
    else:
        h = float(z[k])
    dz = float(z[1] - z[0]) if len(z) > 1 else 1.0
    sel = (z > h - depth[1] * dz) & (z < h - depth[0] * dz)
    if not sel.any():
        sel = np.zeros(len(z), bool)
        sel[k] = True
    w = phi[:, sel]
    with np.errstate(invalid="ignore", divide="ignore"):
        profile = np.nansum(np.nan_to_num(om[:, sel]) * w, axis=1) / w.sum(axis=1)
    profile = np.where(w.sum(axis=1) > 0, profile, np.nan)
    centre, width = fit_erf(r, profile)
    return h, profile, centre, width


def zone_water_content(liquid, solid, in_band, outside):
    """Σ liquid / Σ solid volume over the band bins and over the outside bins (NaN when empty)."""
    def ratio(mask):
        s = float(solid[mask].sum())
        return float(liquid[mask].sum()) / s if s > 0 else math.nan
    return ratio(in_band), ratio(outside)


def _study_dataset(ds, windows, mode, dialect, coord, initial, cost, study_name, run_name):
    """The per-run dataset of the study: the fields with length-1 dims mode, dialect, bridge_volume, the
    run's cost and summary numbers, and the water-content windows."""
    from .analysis import band_mask
    ds = ds.drop_vars(["time", "time_bounds"], errors="ignore").load()
    r, z = ds["r"].values, ds["z"].values
    solid = (ds["solid_fraction"].isel(bridge_volume=0) * ds["bin_volume"]).transpose("r", "z").values
    liquid = ds["liquid_volume"].isel(bridge_volume=0).transpose("r", "z").values
    solid0, liquid0 = np.nan_to_num(solid), np.nan_to_num(liquid)
    numbers = {"water_content": float(liquid0.sum() / solid0.sum()) if solid0.sum() > 0 else math.nan}
    has_band = "band_centre" in ds
    if has_band:
        centre = ds["band_centre"].isel(bridge_volume=0).values
        width = ds["band_width"].isel(bridge_volume=0).values
        in_band = band_mask(r, z, centre, width)
        outside = ~in_band & np.isfinite(centre)[None, :]
    else:
        in_band = outside = np.zeros((len(r), len(z)), bool)
    wb, wo = zone_water_content(liquid0, solid0, in_band, outside)
    numbers.update(water_content_band=wb, water_content_outside=wo)
    if "omega_ratio" in ds:
        h, profile, rc, wd = surface_fit(ds["omega_ratio"].isel(bridge_volume=0).transpose("r", "z").values,
                                         ds["solid_fraction"].isel(bridge_volume=0).transpose("r", "z").values, r, z)
    else:
        h, profile, rc, wd = math.nan, np.full(len(r), np.nan), math.nan, math.nan
    numbers.update(surface_height=h, surface_band_centre=rc, surface_band_width=wd)
    prob = ds["contact_number_probability"].isel(bridge_volume=0).values
    zc = ds["contact_number"].values
    for k, zone in enumerate(ds["zone"].values):
        numbers[f"mean_contact_number_{zone}"] = float(np.sum(prob[k] * zc)) if np.all(np.isfinite(prob[k])) \
            else math.nan

    times, wsolid, wliquid, wcontacts, wnumber = windows.arrays()
    with np.errstate(invalid="ignore", divide="ignore"):
        wc_map = np.where(wsolid > 0, wliquid / np.where(wsolid > 0, wsolid, 1), np.nan)
    series = np.array([zone_water_content(wliquid[k], wsolid[k], in_band, outside) for k in range(len(times))]
                      ).reshape(len(times), 2)
    total = np.array([wliquid[k].sum() / wsolid[k].sum() if wsolid[k].sum() > 0 else np.nan
                      for k in range(len(times))])
    coord_band = np.array([float(wcontacts[k][in_band].sum() / wnumber[k][in_band].sum())
                           if wnumber[k][in_band].sum() > 0 else np.nan for k in range(len(times))])

    lead = ("mode", "dialect", "bridge_volume")
    out = ds.assign_coords(bridge_volume=[coord])
    out = out.expand_dims(mode=np.array([mode], dtype=object), dialect=np.array([dialect], dtype=object))
    keep_plain = [v for v in out.data_vars if "bridge_volume" not in ds[v].dims]
    for v in keep_plain:                                  # r/z-only variables stay without the lead dims
        out[v] = ds[v]
    for v in out.data_vars:
        if "bridge_volume" in out[v].dims:
            out[v] = out[v].transpose(*lead, ...)

    def scalar(value, units, long_name):
        return (lead, np.full((1, 1, 1), value, float), {"units": units, "long_name": long_name})

    extra = {
        "initial_liquid_per_particle": scalar(initial, "m3", "mean initial liquid per particle (migration: the "
                                              "film; fixed: the bridge volume; 0 dry)"),
        "wall_time": scalar(cost["wall_s"], "s", "wall-clock time of the run (set-up + shear + outputs)"),
        "n_particles": scalar(cost["n_particles"], "1", "particles (free + rough-wall)"),
        "n_free_particles": scalar(cost["n_free"], "1", "free (moving) particles"),
        "simulated_time": scalar(cost["simulated_s"], "s", "simulated shear time of the run"),
        "n_steps": scalar(cost["steps"], "1", "time steps"),
        "mean_water_content": scalar(numbers["water_content"], "1", "sum of binned liquid / binned solid volume "
                                     "(fields window)"),
        "water_content_band_mean": scalar(wb, "1", "liquid / solid volume in the shear band (fields window)"),
        "water_content_outside_mean": scalar(wo, "1", "liquid / solid volume outside the band (fields window)"),
        "surface_height": scalar(h, "m", "surface height (r-averaged solid fraction at half its bulk value)"),
        "surface_band_centre": scalar(rc, "m", "R_c of the erf fit of the surface omega/Omega profile"),
        "surface_band_width": scalar(wd, "m", "W of the erf fit of the surface omega/Omega profile"),
        "surface_omega_ratio": (lead + ("r",), profile[None, None, None, :],
                                {"units": "1", "long_name": "omega/Omega near the surface (1 to 3 bins below it)"}),
        "water_content_window": (lead + ("time_window", "r", "z"), wc_map[None, None, None],
                                 {"units": "1", "long_name": "water content in consecutive time windows"}),
        "water_content_band_window": (lead + ("time_window",), series[None, None, None, :, 0],
                                      {"units": "1", "long_name": "water content in the shear band (band of the "
                                       "fields window) per time window"}),
        "water_content_outside_window": (lead + ("time_window",), series[None, None, None, :, 1],
                                         {"units": "1", "long_name": "water content outside the band per window"}),
        "water_content_all_window": (lead + ("time_window",), total[None, None, None, :],
                                     {"units": "1", "long_name": "water content of all binned particles per window"}),
        "coordination_band_window": (lead + ("time_window",), coord_band[None, None, None, :],
                                     {"units": "1", "long_name": "coordination number in the band per window"}),
    }
    for name, spec in extra.items():
        out[name] = spec
    out = out.assign_coords(time_window=("time_window", times, {"units": "s", "long_name": "middle of the "
                                                                "time window, from the start of the shear"}))
    out["mode"].attrs.update(long_name="fixed: fixed-volume bridges (bridge_volume 0 = dry); migration: films "
                             "and bridges, initial water content matched to the fixed run at bridge_volume")
    out["dialect"].attrs.update(long_name="conventions preset (wetdem.dialects)")
    out["bridge_volume"].attrs.update(units="m3", long_name="bridge volume of the fixed-volume run (migration: of "
                                      "the fixed run whose water content it starts with)")
    out.attrs.update(study=study_name, run=run_name, liquid_mode_label=mode)
    return out, {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in numbers.items()}


# ---- the client side ----------------------------------------------------------------------------------
class ProgressLine:
    """'runs 3/12 done, 1 failed, ETA 4 min' on stderr, rewritten in place on a terminal."""

    def __init__(self, total, workers, stream=None, enabled=True):
        self.total, self.workers = total, max(1, workers)
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.t0 = time.perf_counter()
        self.done = self.failed = self.skipped = 0
        self.walls = []
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()

    def update(self, result):
        self.done += 1
        if result.get("status") != "complete":
            self.failed += 1
        elif result.get("skipped"):
            self.skipped += 1
        elif result.get("wall_s"):
            self.walls.append(float(result["wall_s"]))
        self.show(result)

    def eta(self):
        left = self.total - self.done
        if left == 0:
            return "0 s"
        if not self.walls:
            return "?"
        seconds = float(np.mean(self.walls)) * math.ceil(left / self.workers)
        return f"{seconds / 60:.0f} min" if seconds >= 90 else f"{seconds:.0f} s"

    def show(self, result=None):
        if not self.enabled:
            return
        text = f"runs {self.done}/{self.total} done"
        if self.skipped:
            text += f" ({self.skipped} already complete)"
        text += f", {self.failed} failed, ETA {self.eta()}"
        if result is not None and result.get("status") != "complete":
            self.stream.write(("\n" if self.tty else "") + f"wetdem study: run {result.get('name')} failed: "
                              f"{result.get('error')}\n")
        self.stream.write(("\r" + text + " " * 8) if self.tty else text + "\n")
        self.stream.flush()

    def close(self):
        if self.enabled and self.tty:
            self.stream.write("\n")
            self.stream.flush()


def _client(scheduler, workers):
    """A dask.distributed Client: to the given scheduler address, or to a new LocalCluster with
    ``workers`` single-threaded worker processes (NUMBA_NUM_THREADS=1 in each)."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise SceneError("study", "needs dask.distributed: pip install 'wetdem[cluster]'") from None
    if scheduler:
        return Client(scheduler), None
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    env = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                           env=env, silence_logs=40)
    return Client(cluster), cluster


def run_study(study, scheduler=None, workers=None, only=None, progress=True, stream=None):
    """Run (or complete) a study on dask.distributed; returns the list of result dicts (settle first) and
    writes the combined file. ``only``: run just these run names (and what they depend on)."""
    from dask.distributed import as_completed
    runs = plan(study)
    if only:
        wanted = set(only)
        unknown = wanted - {r["name"] for r in runs}
        if unknown:
            raise SceneError("--only", "names no run of the study (see --list)", ", ".join(sorted(unknown)))
        wanted |= {r["match"] for r in runs if r["name"] in wanted and r["match"]}
        runs = [r for r in runs if r["name"] in wanted]
    os.makedirs(study["out"], exist_ok=True)
    n_workers = workers or study["workers"] or min(len(runs) or 1, os.cpu_count() or 1)
    client, cluster = _client(scheduler, n_workers)
    stream = stream or sys.stderr
    results = []
    try:
        n_cluster = len(client.scheduler_info().get("workers", {})) or n_workers
        bar = ProgressLine(len(runs) + int(study["settle"]["enabled"]), n_cluster, stream, progress)
        futures = {}
        settle = None
        if study["settle"]["enabled"]:
            settle = client.submit(settle_task, study, key=f"{study['name']}-settle-{os.urandom(4).hex()}",
                                   pure=False)
            futures[settle] = "settle"
        by_name = {}
        for run in runs:
            matched = by_name.get(run["match"]) if run["match"] else None
            fut = client.submit(run_task, study, run, settle, matched, pure=False,
                                key=f"{study['name']}-{run['name']}-{os.urandom(4).hex()}",
                                priority=-len(by_name))
            by_name[run["name"]] = fut
            futures[fut] = run["name"]
        bar.show()
        for fut in as_completed(list(futures)):
            try:
                result = fut.result()
            except Exception as exc:  # noqa: BLE001  (a worker lost, or the result could not be read)
                result = _failure(futures[fut], exc)
            results.append(result)
            bar.update(result)
        bar.close()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    order = ["settle"] + [r["name"] for r in runs]
    results.sort(key=lambda res: order.index(res["name"]) if res["name"] in order else len(order))
    combined = combine(study, [r for r in results if r.get("status") == "complete" and r["name"] != "settle"])
    _write_summary(study, results, combined)
    return results, combined


def combine(study, results):
    """Combine the runs' study.nc into OUT/<name>.nc: per mode with open_mfdataset(combine="by_coords"),
    then the modes stacked along ``mode`` (outer join). Returns the path (None when nothing to combine)."""
    import xarray as xr

    from .io.fields_file import write_fields
    groups = {}
    for res in results:
        groups.setdefault(res["mode"], []).append(os.path.join(study["out"], res["name"], "study.nc"))
    if not groups:
        return None
    first = min(groups[next(iter(groups))])
    with xr.open_dataset(first) as ref:
        grid = {name: ref[name].values.copy() for name in ("r", "z", "x", "y") if name in ref.coords}

    def snap(ds):
        """Give every run the first run's bin centres when they agree to round-off (the grid follows the
        packing's extent, which may differ in the last digit between runs from the same start)."""
        for name, values in grid.items():
            if name in ds.coords and ds[name].shape == values.shape and not np.array_equal(ds[name].values, values):
                if not np.allclose(ds[name].values, values, rtol=1e-9, atol=1e-12):
                    raise ValueError(f"{ds.encoding.get('source', 'a run')}: its {name} bins differ from those of "
                                     f"{first}; runs of a study must share one grid")
                ds = ds.assign_coords({name: values})
        return ds

    parts = []
    for mode in sorted(groups, key=lambda m: MODES.index(m) if m in MODES else 9):
        with xr.open_mfdataset(sorted(groups[mode]), combine="by_coords", data_vars="minimal", coords="minimal",
                               compat="override", combine_attrs="drop_conflicts", join="outer",
                               preprocess=snap) as ds:
            ds = ds.load()
            # string coordinates as objects: numpy's fixed-width strings would truncate on concatenation
            parts.append(ds.assign_coords(mode=ds["mode"].values.astype(object),
                                          dialect=ds["dialect"].values.astype(object)))
    ds = parts[0] if len(parts) == 1 else xr.concat(parts, dim="mode", data_vars="minimal", coords="minimal",
                                                    compat="override", join="outer",
                                                    combine_attrs="drop_conflicts")
    ds["mode"].attrs.update(long_name="fixed: fixed-volume bridges (bridge_volume 0 = dry); migration: films and "
                            "bridges, initial water content matched to the fixed run at bridge_volume")
    ds["dialect"].attrs.update(long_name="conventions preset (wetdem.dialects)")
    ds.attrs.update(title=f"wetdem study {study['name']}", study=study["name"], study_file=study["path"],
                    comment="runs combined with xarray.open_mfdataset(combine='by_coords') per mode, modes "
                            "stacked along 'mode' (NaN where a combination was not run); see docs/studies.md")
    for name in ("run", "liquid_mode_label", "scene", "liquid_total_mean", "liquid_fixed_mean", "averaging_window",
                 "n_snapshots"):
        ds.attrs.pop(name, None)
    path = os.path.join(study["out"], f"{study['name']}.nc")
    write_fields(ds, path)
    return path


def _write_summary(study, results, combined):
    """OUT/summary.json: every result (cost, numbers, errors) and the combined file."""
    from .io.atomic import atomic_path
    with atomic_path(os.path.join(study["out"], f"summary-{study['name']}.json"), ".json") as tmp, \
            open(tmp, "w") as fh:
        json.dump({"study": study["name"], "combined": combined,
                   "runs": [{k: v for k, v in r.items() if k != "traceback"} for r in results]},
                  fh, indent=1, default=float)


def format_table(results):
    """A plain-text table of the results (cost and the headline numbers)."""
    rows = [("run", "status", "wall s", "N free", "sim s", "R_c mm", "W mm", "<Z> band", "wc band", "wc out")]
    for r in results:
        if r.get("status") != "complete":
            rows.append((r["name"], "FAILED", r.get("error", "")[:60], "", "", "", "", "", "", ""))
            continue

        def f(key, scale=1.0, fmt="{:.1f}", r=r):
            v = r.get(key)
            return "" if v is None else fmt.format(v * scale)
        rows.append((r["name"], "skipped" if r.get("skipped") else "done", f("wall_s", fmt="{:.0f}"),
                     f("n_free", fmt="{:.0f}"), f("simulated_s", fmt="{:g}"), f("surface_band_centre", 1e3),
                     f("surface_band_width", 1e3), f("mean_contact_number_band", fmt="{:.2f}"),
                     f("water_content_band", fmt="{:.4f}"), f("water_content_outside", fmt="{:.4f}")))
    widths = [max(len(str(row[k])) for row in rows) for k in range(len(rows[0]))]
    return "\n".join("  ".join(str(c).ljust(w) for c, w in zip(row, widths)).rstrip() for row in rows)


def main(args):
    """``wetdem study STUDY.toml``: exit 0 when every run is complete, 1 when some failed."""
    study = load_study(args.study, out=args.out)
    if args.list:
        for run in plan(study):
            extra = f"  (water content of {run['match']})" if run["match"] else ""
            print(f"{run['name']}: " + " ".join(f"{k}={v}" for k, v in run["overrides"].items()) + extra)
        return 0
    only = [s.strip() for s in args.only.split(",") if s.strip()] if args.only else None
    results, combined = run_study(study, scheduler=args.scheduler, workers=args.workers, only=only,
                                  progress=not args.quiet)
    print(format_table(results))
    failed = [r for r in results if r.get("status") != "complete"]
    print(f"wetdem study {study['name']}: {len(results) - len(failed)} of {len(results)} runs complete"
          + (f", {len(failed)} failed" if failed else "") + (f"; combined: {combined}" if combined else ""))
    return 1 if failed else 0
