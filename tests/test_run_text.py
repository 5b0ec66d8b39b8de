"""A run folder's text files: scene.toml in UTF-8 with any Unicode (TOML by tomli_w, read back by
tomllib), and particles.start relative to the folder, so a moved folder still resumes and reruns."""
import os
import shutil
import tomllib

import numpy as np
import pytest
import xarray as xr

import wetdem
from wetdem.io.state_file import save_state
from wetdem.scene import dumps

from scenes import run_cli, small_scene, stopping_after_checkpoints

NAME = "🧪 ü 漢"          # outside the Basic Multilingual Plane, Latin-1 and CJK


def unicode_scene():
    data = small_scene()
    data["species"] = [{"name": NAME, "friction": 0.4}, {"name": "plain \"quoted\" \\ tab\t"}]
    data["particles"]["species"] = NAME
    data["geometry"]["wall_species"] = "plain \"quoted\" \\ tab\t"
    return data


def _same_outputs(ref, other):
    """The same series, fields and final state; the scene text differs only in particles.start, which
    each names relative to its own folder."""
    for name in ("series.nc", "fields.nc"):
        with xr.open_dataset(os.path.join(ref, name)) as a, xr.open_dataset(os.path.join(other, name)) as b:
            sa, sb = (tomllib.loads(ds.attrs.pop("scene")) for ds in (a, b))
            sa["particles"].pop("start"), sb["particles"].pop("start")
            assert sa == sb and a.identical(b), name
    a, b = np.load(os.path.join(ref, "checkpoint.npz")), np.load(os.path.join(other, "checkpoint.npz"))
    for key in a.files:
        if key != "meta":
            assert a[key].tobytes() == b[key].tobytes(), key


def test_unicode_strings_round_trip_through_scene_toml():
    scene = wetdem.load_scene(unicode_scene())
    text = scene.to_toml()
    assert NAME in text and "\\ud83e" not in text.lower()        # the character itself, no surrogate escape
    back = tomllib.loads(text)
    assert back["species"][0]["name"] == NAME
    assert wetdem.load_scene(back).data == scene.data
    assert tomllib.loads(dumps({"a": {"b": None, "c": "x"}, "d": None})) == {"a": {"c": "x"}}   # None: left out


def _interrupted_run(scene_path, out, *sets):
    """wetdem run stopped (as if killed) after its first checkpoint."""
    with stopping_after_checkpoints(1):
        rc, _, err = run_cli(["run", str(scene_path), "--out", str(out), "--quiet",
                              "--set", "output.checkpoint_interval=0.002", *sets])
    assert rc == 130, err


def test_unicode_scene_runs_and_resumes(tmp_path):
    scene_path = tmp_path / "scene.toml"
    scene_path.write_text(dumps(unicode_scene()), encoding="utf-8")
    out = tmp_path / "run"
    _interrupted_run(scene_path, out)
    assert tomllib.loads((out / "scene.toml").read_text(encoding="utf-8"))["species"][0]["name"] == NAME
    rc, text, err = run_cli(["run", "--resume", str(out), "--quiet"])
    assert rc == 0, err
    assert "resumed" in text


def test_moved_run_folder_resumes_and_reruns(tmp_path):
    """tmp/a/{start.npz, run/} moved to tmp/b: the run resumes from its new place, with the same outputs
    as a run never interrupted, and its scene.toml reruns there."""
    a = tmp_path / "a"
    a.mkdir()
    sim = wetdem.Simulation(wetdem.load_scene(small_scene()))
    sim.advance(300)
    save_state(str(a / "start.npz"), sim)
    scene_path = tmp_path / "scene.toml"
    scene_path.write_text(dumps(small_scene()), encoding="utf-8")
    start = ["--set", f"particles.start={a / 'start.npz'}"]
    rc, _, err = run_cli(["run", str(scene_path), "--out", str(tmp_path / "ref"), "--quiet",
                          "--set", "output.checkpoint_interval=0.002", *start])
    assert rc == 0, err
    _interrupted_run(scene_path, a / "run", *start)
    assert tomllib.loads((a / "run" / "scene.toml").read_text())["particles"]["start"] == os.path.join("..", "start.npz")
    b = tmp_path / "b"
    shutil.move(str(a), str(b))
    rc, text, err = run_cli(["run", "--resume", str(b / "run"), "--quiet"])
    assert rc == 0, err
    _same_outputs(tmp_path / "ref", b / "run")
    rc, _, err = run_cli(["run", str(b / "run" / "scene.toml"), "--out", str(b / "again"), "--quiet"])
    assert rc == 0, err
    assert np.array_equal(np.load(b / "again" / "checkpoint.npz")["positions"],
                          np.load(tmp_path / "ref" / "checkpoint.npz")["positions"])


def test_load_scene_takes_a_base_folder_for_dicts(tmp_path):
    sim = wetdem.Simulation(wetdem.load_scene(small_scene()))
    save_state(str(tmp_path / "start.npz"), sim)
    data = dict(small_scene(), particles={"start": "start.npz"})
    with pytest.raises(wetdem.SceneError):
        wetdem.load_scene(data)                      # relative to the current folder: not there
    scene = wetdem.load_scene(data, base_dir=tmp_path)
    assert wetdem.load_scene(scene).base_dir == str(tmp_path)     # a Scene passed again keeps its folder
    assert tomllib.loads(scene.to_toml(relative_to=tmp_path / "run"))["particles"]["start"] == \
        os.path.join("..", "start.npz")
