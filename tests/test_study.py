"""wetdem study: a tiny study end to end on a real dask LocalCluster (docs/studies.md).

Two bridge volumes of a thin mini cell (300 free particles, 0.1 s of shear after one shared settling), a
migration run matched to one of them, and a run that fails on purpose; then a re-run that skips what is
complete and redoes a run whose done.json is gone; a checkout without the settled filling, and complete runs
whose inputs changed (refused, kept). One LocalCluster serves the whole module (the numba
kernels load from the on-disk cache in its worker processes once).
"""
import json
import os
import shutil

import numpy as np
import pytest
import tomllib
import xarray as xr

from wetdem.cli import main
from wetdem.errors import SceneError
from wetdem.io.atomic import inputs_key
from wetdem.scene import dumps
from wetdem.study import ProgressLine, load_study, plan, run_study
from wetdem.study.cluster import _client, _late_runs

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MINI = os.path.join(ROOT, "models", "split-bottom-mini.toml")

TINY = f"""
[study]
name = "tiny"
scene = "{MINI}"
out = "runs"
duration = 0.1
workers = 2
window = 0.05
snapshot_interval = 0.01
set = {{ "particles.count" = 300, "particles.settle_max_time" = 0.25, "simulation.output_interval" = 0.01 }}

[settle]
enabled = true

[sweep]
bridge_volume = [5e-12, 2e-11]
dialect = ["wetdem"]

[migration]
match = [2e-11]
dialect = ["wetdem"]
set = {{ "simulation.threads" = 2 }}

[[run]]
name = "broken"
mode = "fixed"
set = {{ "liquid.mode" = "fixed", "liquid.bridge_volume" = -1.0 }}
"""


@pytest.fixture(scope="module")
def cluster():
    """The study's own LocalCluster (``_client``), two workers whose numba may use two threads; this
    process's NUMBA_NUM_THREADS, which ``_client`` sets for the workers it spawns, is put back."""
    saved = os.environ.get("NUMBA_NUM_THREADS")
    client, cl = _client(None, 2, threads=2)
    if saved is None:
        os.environ.pop("NUMBA_NUM_THREADS")
    else:
        os.environ["NUMBA_NUM_THREADS"] = saved
    client.close()
    yield cl
    cl.close()


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    folder = tmp_path_factory.mktemp("study")
    path = folder / "tiny.toml"
    path.write_text(TINY)
    return path


def test_plan_names_and_matching(tiny):
    runs = plan(load_study(str(tiny)))
    names = [r["name"] for r in runs]
    assert names == ["fixed-wetdem-5nl", "fixed-wetdem-20nl", "migration-wetdem-20nl", "broken"]
    migr = runs[2]
    assert migr["match"] == "fixed-wetdem-20nl"
    assert migr["overrides"]["liquid.max_bridge_volume"] == pytest.approx(4e-11)
    assert [r["threads"] for r in runs] == [1, 1, 2, 1]         # migration.set asks for two


def test_runs_with_threads_go_last_one_at_a_time(tiny):
    runs = plan(load_study(str(tiny)))
    assert _late_runs(runs) == {"migration-wetdem-20nl"}
    # a fixed run with two threads takes its migration run with it: that one must wait for it anyway
    runs[1]["threads"] = 2
    assert _late_runs(runs) == {"fixed-wetdem-20nl", "migration-wetdem-20nl"}


@pytest.mark.parametrize("threads", [0, 1.5, "2", True])
def test_study_threads_must_be_a_whole_number(tmp_path, threads):
    bad = tmp_path / "bad.toml"
    value = f'"{threads}"' if isinstance(threads, str) else str(threads).lower()
    bad.write_text(TINY.replace('"simulation.threads" = 2', f'"simulation.threads" = {value}'))
    with pytest.raises(SceneError, match="simulation.threads"):
        plan(load_study(str(bad)))


def test_bad_study_key_names_the_key(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(TINY.replace("window = 0.05", "windw = 0.05"))
    with pytest.raises(SceneError, match="study.windw"):
        load_study(str(bad))
    assert main(["study", str(bad), "--list"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "study.windw" in err[0]


def test_eta_counts_runs_not_the_settling():
    """Five runs on two workers after one settling: a 9-minute settling says nothing of a 90-minute run, so
    the ETA waits for a run; then it is the rounds of two runs left times the run's wall time."""
    lines = []

    class Stream:
        def write(self, text):
            lines.append(text.strip())

        def flush(self):
            pass

    bar = ProgressLine(6, 2, Stream(), settles=["settle"])
    bar.update({"name": "settle", "status": "complete", "wall_s": 540.0})
    assert lines[-1] == "runs 1/6 done, 0 failed, ETA ?"
    bar.update({"name": "dry", "status": "complete", "wall_s": 5400.0})
    assert lines[-1] == "runs 2/6 done, 0 failed, ETA 180 min"          # 4 runs left: 2 rounds of 90 min
    bar.update({"name": "fixed", "status": "complete", "skipped": True})
    assert lines[-1] == "runs 3/6 done (1 already complete), 0 failed, ETA 180 min"
    bar.update({"name": "wet", "status": "failed", "error": "E"})
    assert lines[-1] == "runs 4/6 done (1 already complete), 1 failed, ETA 90 min"


def test_study_end_to_end(cluster, tiny, capsys):
    out = tiny.parent / "runs"
    rc = main(["study", str(tiny), "--scheduler", cluster.scheduler_address])
    captured = capsys.readouterr()
    assert rc == 1                                          # one run failed on purpose, the others went on
    assert "run broken failed: SceneError: liquid.bridge_volume" in captured.err
    assert "runs 5/5 done" in captured.err and "1 failed" in captured.err
    for name in ("settle", "fixed-wetdem-5nl", "fixed-wetdem-20nl", "migration-wetdem-20nl"):
        assert (out / name / "done.json").is_file(), name
    assert not (out / "broken" / "done.json").exists()
    for name in ("fields.nc", "series.nc", "scene.toml", "checkpoint.npz", "study.nc"):
        assert (out / "fixed-wetdem-20nl" / name).is_file()

    # the per-run study.nc files combine by coordinates; the study file stacks the modes
    with xr.open_mfdataset([out / "fixed-wetdem-5nl" / "study.nc", out / "fixed-wetdem-20nl" / "study.nc"],
                           combine="by_coords", data_vars="minimal", coords="minimal", compat="override",
                           preprocess=lambda d: d.assign_coords(r=np.round(d["r"].values, 12),
                                                                z=np.round(d["z"].values, 12))) as ds:
        assert list(ds["bridge_volume"].values) == pytest.approx([5e-12, 2e-11])
    with xr.open_dataset(out / "tiny.nc") as ds:
        assert list(ds["mode"].values) == ["fixed", "migration"]
        assert list(ds["dialect"].values) == ["wetdem"]
        assert list(ds["bridge_volume"].values) == pytest.approx([5e-12, 2e-11])
        assert ds["solid_fraction"].dims[:3] == ("mode", "dialect", "bridge_volume")
        fixed = ds.sel(mode="fixed", dialect="wetdem")
        assert np.all(np.isfinite(fixed["wall_time"].values))
        assert np.isnan(ds["wall_time"].sel(mode="migration", dialect="wetdem", bridge_volume=5e-12))
        # more liquid per bridge → more water; migration starts at the 20 nl run's water content
        wc = fixed["mean_water_content"].values
        assert 0 < wc[0] < wc[1]
        # the windows bin the liquid both ways (bridges at their middles; each grain's own liquid at its centre,
        # whose exact sums tests/test_fields.py checks): defined in the same bins, every window wet
        mid, grain = (fixed[n].sel(bridge_volume=2e-11) for n in ("water_content_window", "water_content_grain_window"))
        np.testing.assert_array_equal(np.isfinite(grain.values), np.isfinite(mid.values))
        assert np.all(grain.max(["r", "z"]).values > 0)
        # the band's surface fit per window (tests/test_windows.py checks the windows' flow and the fit)
        assert fixed["surface_band_centre_window"].dims == ("bridge_volume", "time_window")
        assert fixed["surface_band_width_window"].attrs["units"] == "m"
        done = json.loads((out / "fixed-wetdem-20nl" / "done.json").read_text())
        scene = tomllib.loads((out / "migration-wetdem-20nl" / "scene.toml").read_text())
        assert scene["liquid"]["water_content"] == pytest.approx(done["result"]["water_content"])
        # the two-thread run ran on two threads, after every one-thread run had ended
        assert scene["simulation"]["threads"] == 2
        assert tomllib.loads((out / "fixed-wetdem-5nl" / "scene.toml").read_text())["simulation"]["threads"] == 1
        migration = json.loads((out / "migration-wetdem-20nl" / "done.json").read_text())["result"]
        began = os.path.getmtime(out / "migration-wetdem-20nl" / "done.json") - migration["wall_s"]
        assert all(os.path.getmtime(out / name / "done.json") <= began
                   for name in ("fixed-wetdem-5nl", "fixed-wetdem-20nl"))
        p = ds["contact_number_probability"].sel(mode="fixed", dialect="wetdem", zone="all")
        assert np.allclose(p.sum("contact_number"), 1.0)

    # re-run: complete runs are skipped; a run without done.json (as if killed) is done again
    os.remove(out / "fixed-wetdem-5nl" / "done.json")
    results, combined = run_study(load_study(str(tiny)), scheduler=cluster.scheduler_address, progress=False)
    by = {r["name"]: r for r in results}
    assert by["settle"]["skipped"] and by["fixed-wetdem-20nl"]["skipped"] and by["migration-wetdem-20nl"]["skipped"]
    assert by["fixed-wetdem-5nl"]["status"] == "complete" and not by["fixed-wetdem-5nl"]["skipped"]
    assert by["broken"]["status"] == "failed" and "liquid.bridge_volume" in by["broken"]["error"]
    assert combined and os.path.isfile(combined)
    summary = json.loads((out / "summary-tiny.json").read_text())
    assert {r["name"] for r in summary["runs"]} == set(by)
    # --only runs one run again; the combined file and the summary still hold every complete run
    os.remove(out / "fixed-wetdem-5nl" / "done.json")
    results, combined = run_study(load_study(str(tiny)), scheduler=cluster.scheduler_address, progress=False,
                                  only=["fixed-wetdem-5nl"])
    by = {r["name"]: r for r in results}
    assert not by["fixed-wetdem-5nl"]["skipped"] and by["fixed-wetdem-20nl"]["skipped"] and "broken" not in by
    assert {r["name"] for r in json.loads((out / "summary-tiny.json").read_text())["runs"]} == set(by) == \
        {"settle", "fixed-wetdem-5nl", "fixed-wetdem-20nl", "migration-wetdem-20nl"}
    with xr.open_dataset(combined) as ds:
        assert list(ds["mode"].values) == ["fixed", "migration"]
        assert list(ds["bridge_volume"].values) == pytest.approx([5e-12, 2e-11])
    # what a study writes names its files relative to its folders: no path of this machine (committable)
    for name in ("summary-tiny.json", "tiny.nc", "settle/done.json", "fixed-wetdem-20nl/scene.toml",
                 "fixed-wetdem-20nl/series.nc", "fixed-wetdem-20nl/study.nc", "fixed-wetdem-20nl/done.json"):
        assert str(tiny.parent).encode() not in (out / name).read_bytes(), name

    # the whole study moved elsewhere (another checkout): its keys name files relative to the run folders,
    # so every complete run is still complete there
    moved = tiny.parent.parent / "moved"
    shutil.copytree(tiny.parent, moved)
    results, _ = run_study(load_study(str(moved / tiny.name)), scheduler=cluster.scheduler_address, progress=False)
    by = {r["name"]: r for r in results}
    assert all(by[n]["skipped"] for n in ("settle", "fixed-wetdem-5nl", "fixed-wetdem-20nl", "migration-wetdem-20nl"))
    assert by["settle"]["start"] == str(moved / "runs" / "settle" / "settled.npz")

    # a checkout without the filling (settled.npz): the settling is made again under its recorded key, with the
    # new file's SHA-256, and the runs made from it stay complete
    settle_done = json.loads((moved / "runs" / "settle" / "done.json").read_text())
    os.remove(moved / "runs" / "settle" / "settled.npz")
    results, _ = run_study(load_study(str(moved / tiny.name)), scheduler=cluster.scheduler_address, progress=False)
    by = {r["name"]: r for r in results}
    assert by["settle"]["status"] == "complete" and not by["settle"]["skipped"]
    remade = json.loads((moved / "runs" / "settle" / "done.json").read_text())
    assert remade["key"] == settle_done["key"] and remade["settings"] == settle_done["settings"]
    from wetdem.io.atomic import file_sha256
    assert remade["result"]["sha256"] == file_sha256(moved / "runs" / "settle" / "settled.npz")
    assert all(by[n]["skipped"] for n in ("fixed-wetdem-5nl", "fixed-wetdem-20nl", "migration-wetdem-20nl"))

    # inputs changed under complete runs: each is refused with one line naming its folder, and kept as it was
    kept = (moved / "runs" / "fixed-wetdem-20nl" / "study.nc").read_bytes()
    (moved / tiny.name).write_text((moved / tiny.name).read_text().replace("duration = 0.1", "duration = 0.12"))
    results, _ = run_study(load_study(str(moved / tiny.name)), scheduler=cluster.scheduler_address, progress=False)
    by = {r["name"]: r for r in results}
    for name in ("fixed-wetdem-5nl", "fixed-wetdem-20nl"):
        assert by[name]["status"] == "failed" and "holds a complete run made with other inputs" in by[name]["error"]
        assert name in by[name]["error"]
    assert (moved / "runs" / "fixed-wetdem-20nl" / "study.nc").read_bytes() == kept
    assert json.loads((moved / "runs" / "fixed-wetdem-20nl" / "done.json").read_text())["status"] == "complete"


SEEDS = TINY.split("[settle]")[0].replace('name = "tiny"', 'name = "seeds"').replace("duration = 0.1", "duration = 0.04") \
    .replace("workers = 2", "workers = 2\nseeds = [1, 2]") \
    .replace('"simulation.output_interval" = 0.01 }', '"simulation.output_interval" = 0.01, "fields.bin_size" = 0.0022, '
             '"fields.width" = 0.0011, "fields.z_range" = [0.0, 0.02] }') + """
[settle]
enabled = true

[sweep]
bridge_volume = [0.0]
steps_per_contact = [50, 25]
"""


def test_plan_seeds_and_resolutions(tiny):
    """Every run once per seed and resolution; migration takes the water content of the same seed's fixed
    run at the first (reference) resolution."""
    text = SEEDS.replace("bridge_volume = [0.0]", "bridge_volume = [0.0, 2e-11]") + "\n[migration]\nmatch = [2e-11]\n"
    path = tiny.parent / "seeds-plan.toml"
    path.write_text(text)
    runs = {r["name"]: r for r in plan(load_study(str(path)))}
    assert len(runs) == 2 * 2 * 3
    migr = runs["migration-wetdem-20nl-spc25-s2"]
    assert migr["match"] == "fixed-wetdem-20nl-spc50-s2"
    assert migr["overrides"]["simulation.seed"] == 2 and migr["overrides"]["simulation.steps_per_contact"] == 25
    assert (migr["seed"], migr["steps_per_contact"]) == (2, 25)
    for bad, key in (("seeds = [1, 2]", "seeds = [1, 1]"), ("seeds = [1, 2]", "seeds = [1.5]"),
                     ("steps_per_contact = [50, 25]", "steps_per_contact = [50, 2]"),
                     ('"fields.width" = 0.0011, ', "")):
        path.write_text(text.replace(bad, key))
        with pytest.raises(SceneError, match="sweep.steps_per_contact" if "steps" in key else "study.seeds"):
            load_study(str(path))


def test_study_seeds_end_to_end(cluster, tiny):
    """One settling per seed (independent fillings); the runs of a seed start from it at each resolution;
    the combined file has the seed and steps_per_contact dimensions."""
    path = tiny.parent / "seeds.toml"
    path.write_text(SEEDS.replace('out = "runs"', 'out = "runs-seeds"'))
    results, combined = run_study(load_study(str(path)), scheduler=cluster.scheduler_address, progress=False)
    assert all(r["status"] == "complete" for r in results), [r.get("error") for r in results]
    out = tiny.parent / "runs-seeds"
    starts = [np.load(out / f"settle-s{seed}" / "settled.npz")["positions"] for seed in (1, 2)]
    assert starts[0].shape != starts[1].shape or not np.allclose(starts[0], starts[1])   # independent fillings
    for seed in (1, 2):
        scenes = [tomllib.loads((out / f"dry-wetdem-spc{spc}-s{seed}" / "scene.toml").read_text()) for spc in (50, 25)]
        assert scenes[0]["particles"]["start"] == scenes[1]["particles"]["start"] != ""
        assert f"settle-s{seed}" in scenes[0]["particles"]["start"]
    with xr.open_dataset(combined) as ds:
        assert list(ds["seed"].values) == [1, 2]
        assert sorted(ds["steps_per_contact"].values) == [25, 50]
        steps = ds["n_steps"].sel(mode="fixed", dialect="wetdem", bridge_volume=0.0)
        assert np.all(np.abs(steps.sel(steps_per_contact=50).values - 2 * steps.sel(steps_per_contact=25).values) <= 1)
        assert ds["solid_fraction"].dims[:5] == ("mode", "dialect", "bridge_volume", "steps_per_contact", "seed")


def test_stopped_run_continues_from_its_checkpoint_with_the_same_bits(tmp_path, monkeypatch):
    """A run stopped after its first mid-run checkpoint (study.checkpoint_interval) continues from
    OUT/<run>/partial.npz when the study runs again: its outputs are those of a run never stopped, bit for
    bit, and the partial checkpoint is gone."""
    from wetdem.study import tasks
    path = tmp_path / "ck.toml"
    path.write_text(TINY.replace('name = "tiny"', 'name = "ck"')
                    .replace("duration = 0.1", "duration = 0.05\ncheckpoint_interval = 0.02"))
    study = load_study(str(path))
    run = next(r for r in plan(study) if r["name"] == "fixed-wetdem-20nl")
    settled = tasks.settle_task(study)
    assert settled["status"] == "complete"
    straight, stopped_study = dict(study, out=str(tmp_path / "a")), dict(study, out=str(tmp_path / "b"))
    assert tasks.run_task(straight, run, settled)["status"] == "complete"

    original = tasks._Checkpoints.__call__

    def stop_after_first(self, sim):
        original(self, sim)
        if os.path.isfile(self.path):
            raise RuntimeError("stopped on purpose")
    monkeypatch.setattr(tasks._Checkpoints, "__call__", stop_after_first)
    stopped = tasks.run_task(stopped_study, run, settled)
    assert stopped["status"] == "failed" and "stopped on purpose" in stopped["error"]
    partial = tmp_path / "b" / run["name"] / tasks.PARTIAL
    assert partial.is_file()
    monkeypatch.undo()
    resumed = tasks.run_task(stopped_study, run, settled)
    assert resumed["status"] == "complete" and not partial.exists()
    assert resumed["steps"] == round(0.05 / resumed["dt"])
    a, b = (tmp_path / d / run["name"] for d in ("a", "b"))
    with xr.open_dataset(a / "fields.nc") as fa, xr.open_dataset(b / "fields.nc") as fb:
        for name in ("solid_fraction", "velocity", "liquid_volume", "contact_number_probability", "stress"):
            assert np.array_equal(fa[name].values, fb[name].values, equal_nan=True), name
    with xr.open_dataset(a / "series.nc") as sa, xr.open_dataset(b / "series.nc") as sb:
        assert np.array_equal(sa["liquid_total"].values, sb["liquid_total"].values)
        assert np.array_equal(sa["kinetic_energy"].values, sb["kinetic_energy"].values)
    with np.load(a / "checkpoint.npz") as ca, np.load(b / "checkpoint.npz") as cb:
        assert np.array_equal(ca["positions"], cb["positions"]) and np.array_equal(ca["film_volumes"], cb["film_volumes"])


def test_done_record_made_before_a_key_was_added(tmp_path):
    """A run recorded before a scene key existed matches the key over its own setting names (the added key at
    its default left out); a key it has never seen that now differs from its default makes it stale."""
    from wetdem.scene import load_scene, setting_names
    from wetdem.study.tasks import _read_done
    scene = load_scene(MINI, {"liquid.mode": "fixed", "liquid.bridge_volume": 2e-11})
    names = setting_names(scene.settings(tmp_path))
    assert "liquid.viscosity" in names and scene["liquid"]["viscosity"] == 0.0
    older = [n for n in names if n != "liquid.viscosity"]
    full, without = scene.settings(tmp_path), scene.settings(tmp_path, older)
    assert "viscosity" in full["liquid"] and "viscosity" not in without["liquid"]
    given = {k: v for k, v in full["liquid"].items() if k != "viscosity" and v is not None}    # None: not given
    assert given == {k: v for k, v in without["liquid"].items() if v is not None}
    viscous = load_scene(MINI, {"liquid.mode": "fixed", "liquid.bridge_volume": 2e-11, "liquid.viscosity": 1e-3})
    assert viscous.settings(tmp_path, older)["liquid"]["viscosity"] == 1e-3

    def key(part):
        return inputs_key("run", part)
    old_key = key(tomllib.loads(dumps(without)))
    (tmp_path / "done.json").write_text(json.dumps({"status": "complete", "key": old_key, "settings": older}))
    assert _read_done(str(tmp_path), scene, key)["key"] == old_key
    (tmp_path / "done.json").write_text(json.dumps({"status": "complete", "key": old_key}))
    assert _read_done(str(tmp_path), scene, key) is None


def test_run_key_does_not_depend_on_the_order_keys_are_given_in(tmp_path):
    """The same resolved scene gives the same key whether its keys come in one order or another, or a key is
    given at its default or left out; a record keyed over the scene's TOML text (whose key order follows the
    order given) is found, re-keyed with its old key kept, and then found by the scene given the other way."""
    from wetdem.scene import SCHEMA, load_scene
    from wetdem.study.tasks import _read_done, _scene_dict
    skin = SCHEMA.keys["simulation"].keys["skin"].default      # not given by the mini cell's file
    wet = {"liquid.mode": "fixed", "liquid.bridge_volume": 2e-11}
    plain = load_scene(MINI, wet)
    pinned = load_scene(MINI, dict(wet, **{"simulation.skin": skin}))
    reversed_ = load_scene(MINI, {"simulation.skin": skin, "liquid.bridge_volume": 2e-11, "liquid.mode": "fixed"})
    text = dumps(plain.settings(tmp_path))
    assert text != dumps(pinned.settings(tmp_path))           # the TOML text follows the order given
    key = lambda part: inputs_key("run", part)                 # noqa: E731
    assert key(_scene_dict(plain, tmp_path)) == key(_scene_dict(pinned, tmp_path)) == key(_scene_dict(reversed_, tmp_path))
    assert key(_scene_dict(load_scene(MINI, dict(wet, **{"simulation.skin": 2e-4})), tmp_path)) \
        != key(_scene_dict(plain, tmp_path))
    (tmp_path / "done.json").write_text(json.dumps({"status": "complete", "key": key(text), "result": {}}))
    assert _read_done(str(tmp_path), pinned, key) is None     # the old key over another order: not found
    found = _read_done(str(tmp_path), plain, key)
    assert found["key"] == key(_scene_dict(plain, tmp_path)) and found["legacy_key"] == key(text)
    assert json.loads((tmp_path / "done.json").read_text()) == found
    assert _read_done(str(tmp_path), pinned, key) == found
