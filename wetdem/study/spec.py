"""The study file (docs/studies.md): its schema, ``load_study`` and ``plan`` (the runs of a study).

The dialect names are those of ``wetdem.dialects.DIALECTS``; the study modes are the liquid modes of the
scene schema (``liquid.mode``) besides "none" (a dry run is the fixed run of bridge volume 0).
"""
from __future__ import annotations

import os

from ..dialects import DIALECTS
from ..errors import SceneError
from ..scene import SCHEMA, keys_without_effect, load_scene, read_toml

# ---- the study file -----------------------------------------------------------------------------------
STUDY_KEYS = {
    "study": {"name", "scene", "out", "duration", "workers", "window", "snapshot_interval", "seeds", "set",
              "checkpoint_interval"},
    "settle": {"enabled", "set"},
    "sweep": {"bridge_volume", "dialect", "steps_per_contact", "set"},
    "migration": {"match", "dialect", "match_dialect", "max_bridge_volume_factor", "set"},
    "run": {"name", "mode", "set"},
    "peers": {"seeds", "liggghts", "yade"},
}
PEER_CODES = ("liggghts", "yade")
MODES = tuple(mode for mode in SCHEMA.keys["liquid"].keys["mode"].choices if mode != "none")
DIALECT_NAMES = tuple(DIALECTS)
THREAD_OVERRIDES = {"simulation.threads": 1, "simulation.progress": False}   # a run's threads: _run_threads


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


def _seeds(value, key):
    if not isinstance(value, list) or not value or any(isinstance(v, bool) or not isinstance(v, int) or v < 0
                                                       for v in value):
        raise SceneError(key, "must be a list of random seeds (integers >= 0), one filling each", value)
    if len(set(value)) != len(value):
        raise SceneError(key, "lists a seed twice", value)
    return list(value)


def _resolutions(value, key):
    low = SCHEMA.keys["simulation"].keys["steps_per_contact"].low
    if not isinstance(value, list) or not value:
        raise SceneError(key, "must be a list of time-step resolutions (steps per contact time t_c)", value)
    out = [_number(v, key, low=low) for v in value]
    if len(set(out)) != len(out):
        raise SceneError(key, "lists a resolution twice", value)
    return out


def _check_one_grid(study):
    """Runs from independent fillings must share one fields grid (they are combined bin by bin): the keys
    whose "auto" follows the packing (the mean radius, the packing's height) must be given."""
    scene = load_scene(study["scene"], study["set"])
    table = scene["fields"]
    missing = [f"fields.{key}" for key in ("bin_size", "width") if table[key] == "auto"]
    if scene["geometry"]["kind"] == "split-bottom" and not table["z_range"]:
        missing.append("fields.z_range")
    if missing:
        raise SceneError("study.seeds", "independent fillings need one fields grid for all runs: give "
                         + ", ".join(missing) + " in study.set (or the scene)")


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
        "checkpoint_interval": _number(st.get("checkpoint_interval", 1.0), "study.checkpoint_interval", low=0.0),
        "seeds": _seeds(st["seeds"], "study.seeds") if "seeds" in st else None,
        "set": _overrides(st.get("set"), "study.set"),
    }
    se = data.get("settle", {})
    _check_keys(se, STUDY_KEYS["settle"], "settle")
    if study["seeds"]:
        _check_one_grid(study)
    study["settle"] = {"enabled": bool(se.get("enabled", bool(se))), "set": _overrides(se.get("set"), "settle.set")}
    sw = data.get("sweep")
    if sw is not None:
        _check_keys(sw, STUDY_KEYS["sweep"], "sweep")
        if "bridge_volume" not in sw:
            raise SceneError("sweep.bridge_volume", "is required (a list of bridge volumes [m^3]; 0 = dry)")
        sw = {"bridge_volume": _volumes(sw["bridge_volume"], "sweep.bridge_volume"),
              "dialect": _dialects(sw.get("dialect", ["wetdem"]), "sweep.dialect"),
              "steps_per_contact": (_resolutions(sw["steps_per_contact"], "sweep.steps_per_contact")
                                    if "steps_per_contact" in sw else None),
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
    study["peers"] = _peers(data.get("peers"), study)
    return study


def _peers(table, study):
    """The [peers] table: the study's runs (names without the seed) each peer code repeats, and for which seeds
    (default: the study's first); None without the table (wetdem.peers.cell runs them)."""
    if table is None:
        return None
    _check_keys(table, STUDY_KEYS["peers"], "peers")
    if study["seeds"]:
        seeds = _seeds(table.get("seeds", study["seeds"][:1]), "peers.seeds")
        for seed in seeds:
            if seed not in study["seeds"]:
                raise SceneError("peers.seeds", f"holds a seed the study does not run (its seeds: {study['seeds']})",
                                 seed)
    elif "seeds" in table:
        raise SceneError("peers.seeds", "the study has no study.seeds: it runs one filling", table["seeds"])
    else:
        seeds = [None]
    known = sorted({run["name"] if run["seed"] is None else run["name"].removesuffix(f"-s{run['seed']}")
                    for run in plan(study)})
    codes = {}
    for code in PEER_CODES:
        names = table.get(code)
        if names is None:
            continue
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            raise SceneError(f"peers.{code}", "must be a list of the study's run names (without the seed)", names)
        for name in names:
            if name not in known:
                raise SceneError(f"peers.{code}", "is not a run of the study (its runs: " + ", ".join(known) + ")",
                                 name)
        codes[code] = list(names)
    if not codes:
        raise SceneError("peers", "lists no runs: give liggghts = [...] or yade = [...]")
    return {"seeds": seeds, "codes": codes}


def _spc(value):
    """A resolution as a short name part: 30.0 → 'spc30'."""
    return f"spc{value:g}"


def settle_name(seed):
    """The folder of a settled start: 'settle', or 'settle-s<seed>' in a study with seeds."""
    return "settle" if seed is None else f"settle-s{seed}"


def plan(study):
    """The runs of a study, in submission order (per resolution of sweep.steps_per_contact and per seed:
    fixed runs, then migration runs; then the explicit runs of every seed): dicts with name, mode
    (fixed/migration; None: from the scene), dialect, bridge_volume (the study coordinate; None: from the
    scene), steps_per_contact (None: the scene's), seed (None: the scene's, one shared settling), overrides, and for migration runs ``match``
    (the name of the fixed run whose water content they take: the same seed's, at the first resolution
    of sweep.steps_per_contact) and ``max_bridge_volume``, and threads (``_run_threads``)."""
    runs = []
    names = set()

    def add(run):
        if run["name"] in names or run["name"].startswith("settle"):
            raise SceneError("run.name", "names a run twice (or starts with 'settle')", run["name"])
        names.add(run["name"])
        run["threads"] = _run_threads(run["overrides"], study["set"])
        runs.append(run)

    sw, mi = study["sweep"], study["migration"]
    resolutions = (sw or {}).get("steps_per_contact") or [None]

    def suffix(spc, seed):
        return ("" if spc is None else "-" + _spc(spc)) + ("" if seed is None else f"-s{seed}")

    def with_coords(run, spc, seed):
        run["name"] += suffix(spc, seed)
        run.update(steps_per_contact=spc, seed=seed)
        if spc is not None:
            run["overrides"]["simulation.steps_per_contact"] = spc
        if seed is not None:
            run["overrides"]["simulation.seed"] = seed
        return run

    def fixed_run(volume, dialect, extra, spc, seed):
        name = f"dry-{dialect}" if volume == 0 else f"fixed-{dialect}-{_nl(volume)}"
        over = mode_overrides("none") if volume == 0 else dict(mode_overrides("fixed"), **{
            "liquid.dialect": dialect, "liquid.bridge_volume": volume})
        over.update(extra)
        return with_coords({"name": name, "mode": "fixed", "dialect": dialect, "bridge_volume": volume,
                            "overrides": over, "match": None}, spc, seed)

    seeds = study["seeds"] or [None]
    for spc in resolutions:                  # the first resolution of every seed first: the reference runs
        for seed in seeds:
            if sw:
                for dialect in sw["dialect"]:
                    for volume in sw["bridge_volume"]:
                        add(fixed_run(volume, dialect, sw["set"], spc, seed))
            for volume in mi["match"] if mi else []:
                matched = f"fixed-{mi['match_dialect']}-{_nl(volume)}" + suffix(resolutions[0], seed)
                if matched not in names:
                    add(fixed_run(volume, mi["match_dialect"], sw["set"] if sw else {}, resolutions[0], seed))
                for dialect in mi["dialect"]:
                    over = dict(mode_overrides("migration"), **{
                        "liquid.dialect": dialect, "liquid.max_bridge_volume": mi["max_bridge_volume_factor"] * volume})
                    over.update(mi["set"])
                    add(with_coords({"name": f"migration-{dialect}-{_nl(volume)}", "mode": "migration",
                                     "dialect": dialect, "bridge_volume": volume, "overrides": over,
                                     "match": matched}, spc, seed))
    for seed in seeds:
        for run in study["runs"]:
            add(with_coords({"name": run["name"], "mode": run["mode"], "dialect": None, "bridge_volume": None,
                             "overrides": dict(run["set"]), "match": None}, None, seed))
    return runs


def _run_threads(overrides, common):
    """The threads of a run: ``simulation.threads`` of its own overrides (sweep.set, migration.set, run.set),
    else of study.set, else 1. A whole number >= 1: "auto" (0) would make the run's bits depend on the
    machine it lands on."""
    threads = overrides.get("simulation.threads", common.get("simulation.threads", 1))
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise SceneError("simulation.threads", "of a study run must be a whole number >= 1 (a run's bits depend "
                         "on its thread count)", threads)
    return threads


def mode_overrides(mode):
    """Overrides that switch the scene to ``liquid.mode = mode``: the mode, and the keys that mode ignores
    back to their defaults (None), so that a migration scene can be run fixed or dry."""
    return {"liquid.mode": mode, **{f"liquid.{name}": None for name in keys_without_effect(mode)}}
