"""Validation (docs/reliability.md, section 1): bad states and scenes that cannot work are refused with one
line naming the key or array; nothing that is not finite is run on, reported as an escape, or saved."""
import os
import tomllib
import warnings

import numpy as np
import pytest
import xarray as xr

import wetdem
from wetdem.errors import SceneError, SimulationError
from wetdem.guard import Guard
from wetdem.io.checkpoint import load_checkpoint, save_checkpoint
from wetdem.io.state_file import save_state
from wetdem.scene import dumps
from scenes import run_cli, small_scene

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _one_line_refusal(argv, key, *texts):
    rc, out, err = run_cli(argv)
    assert rc == 2, (rc, err)
    assert err.startswith("wetdem: error: ") and err.count("\n") == 1 and "Traceback" not in err, err
    assert key in err and all(t in err for t in texts), err
    return err


def _scene_file(tmp_path, data, name="scene.toml"):
    path = tmp_path / name
    path.write_text(dumps(data))
    return str(path)


def _refused(data, key, *texts):
    with pytest.raises(SceneError) as info:
        wetdem.load_scene(data)
    text = str(info.value)
    assert text.startswith(key) and all(t in text for t in texts), text
    return text


# ---- 1. a state that is not finite ------------------------------------------------------------------------
INJECT = [("pos", "positions"), ("vel", "velocities"), ("omega", "angular velocities"),
          ("film", "film volumes")]


@pytest.fixture
def wet_sim():
    sim = wetdem.Simulation(wetdem.load_scene(small_scene()))
    sim.advance(50)
    return sim


def _poison(sim, array, value=np.nan):
    target = sim.liquid.film if array == "film" else getattr(sim.P, array)
    if target.ndim == 1:
        target[3] = value
    else:
        target[3, 0] = value


@pytest.mark.parametrize("array,text", INJECT)
def test_non_finite_state_is_an_error_at_the_guard_and_after_a_chunk(wet_sim, tmp_path, array, text):
    """NaN (or inf) in one particle's row: the guard raises (no 'left the domain'), the next compiled chunk
    raises, and neither save_state nor save_checkpoint writes a file."""
    _poison(wet_sim, array, np.nan if array != "vel" else np.inf)
    guard = Guard(wet_sim, stream=open(os.devnull, "w"))
    with pytest.raises(SimulationError, match=f"non-finite {text}"):
        guard(wet_sim)
    assert guard.n_outside == 0 and not guard.reported
    for save in (save_state, save_checkpoint):
        path = tmp_path / f"{save.__name__}.npz"
        with pytest.raises(SimulationError, match="non-finite"):
            save(str(path), wet_sim)
        assert not path.exists() and not [p for p in os.listdir(tmp_path) if p.startswith(".tmp-")]
    with pytest.raises(SimulationError, match="non-finite"):
        wet_sim.advance(1)


def test_nan_position_between_advance_calls(tmp_path):
    sim = wetdem.Simulation(wetdem.load_scene(small_scene()))
    sim.advance(20)
    sim.P.pos[3, 0] = np.nan
    with pytest.raises(SimulationError, match="non-finite positions of 1 particle"):
        sim.advance(20)


def test_nan_injected_into_wetdem_run_leaves_only_finite_checkpoints(tmp_path, monkeypatch):
    """A step that makes a position NaN (monkeypatched, after the chunk's own check, as a bug elsewhere
    would): exit status 3, one line naming the non-finite positions, and the checkpoint on disk is the last
    finite one, earlier than the injection."""
    real = wetdem.simulation.Simulation.advance
    injected = {}

    def advance(self, n_steps):
        real(self, n_steps)
        if self.step_count >= 400 and not injected:
            injected["time"] = self.time
            self.P.pos[5, 2] = np.nan

    monkeypatch.setattr(wetdem.simulation.Simulation, "advance", advance)
    scene = _scene_file(tmp_path, small_scene(duration=0.01, output_interval=0.0005))
    out = tmp_path / "run"
    rc, _, err = run_cli(["run", scene, "--out", str(out), "--quiet", "--set", "output.checkpoint_interval=0.001"])
    assert rc == 3 and err.count("\n") == 1 and "non-finite positions" in err, err
    assert "left the domain" not in err
    ckpt = load_checkpoint(str(out / "checkpoint.npz"))
    assert np.isfinite(ckpt["positions"]).all() and np.isfinite(ckpt["raw.P.pos"]).all()
    assert ckpt["time"] < injected["time"]


# ---- 2. start states -------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def good_state(tmp_path_factory):
    sim = wetdem.Simulation(wetdem.load_scene(small_scene()))
    sim.advance(1500)
    path = tmp_path_factory.mktemp("state") / "good.npz"
    save_state(str(path), sim)
    with np.load(path) as data:
        state = {k: data[k] for k in data.files}
    assert len(state["pairs"]) > 0
    return state


def _set(name, index, value):
    def change(s):
        s[name] = s[name].copy()
        s[name][index] = value
    return change


CORRUPT = {
    "film NaN": (_set("film_volumes", 2, np.nan), "film_volumes", "not finite"),
    "film negative": (_set("film_volumes", 2, -1e-12), "film_volumes", ">= 0"),
    "radii missing": (lambda s: s.pop("radii"), "radii", "missing"),
    "positions missing": (lambda s: s.pop("positions"), "positions", "missing"),
    "pairs missing": (lambda s: s.pop("pairs"), "pairs", "missing"),
    "velocities short": (lambda s: s.update(velocities=s["velocities"][:-1]), "velocities", "shape"),
    "positions 2 columns": (lambda s: s.update(positions=s["positions"][:, :2]), "positions", "shape"),
    "radii 2-D": (lambda s: s.update(radii=s["radii"][:, None]), "radii", "shape"),
    "species float": (lambda s: s.update(species=s["species"].astype(float)), "species", "dtype"),
    "species row out of range": (_set("species", 7, 3), "species", "0..0"),
    "species row negative": (_set("species", 7, -1), "species", "0..0"),
    "position NaN": (_set("positions", (4, 1), np.nan), "positions", "not finite"),
    "velocity inf": (_set("velocities", (4, 1), np.inf), "velocities", "not finite"),
    "spin NaN": (_set("angular_velocities", (4, 1), np.nan), "angular_velocities", "not finite"),
    "radius NaN": (_set("radii", 4, np.nan), "radii", "not finite"),
    "radius 0": (_set("radii", 4, 0.0), "radii", "> 0"),
    "radius negative": (_set("radii", 4, -1e-3), "radii", "> 0"),
    "pair index = n": (lambda s: _set("pairs", (0, 1), len(s["radii"]))(s), "pairs", "0..107"),
    "pair index negative": (_set("pairs", (0, 0), -2), "pairs", "0..107"),
    "pair with itself": (lambda s: _set("pairs", (0, 1), s["pairs"][0, 0])(s), "pairs", "itself"),
    "pair springs short": (lambda s: s.update(pair_xi=s["pair_xi"][:-1]), "pair_xi", "pairs"),
    "bridge NaN": (_set("pair_bridge", 0, np.nan), "pair_bridge", "not finite"),
    "bridge negative": (_set("pair_bridge", 0, -1e-12), "pair_bridge", ">= 0"),
    "time NaN": (lambda s: s.update(time=np.float64(np.nan)), "time", "not finite"),
    "forces without torques": (lambda s: s.pop("torques"), "torques", "missing"),
}


@pytest.mark.parametrize("case", list(CORRUPT))
def test_corrupt_start_state_is_refused(good_state, tmp_path, case):
    change, array, text = CORRUPT[case]
    state = dict(good_state)
    change(state)
    path = tmp_path / "bad.npz"
    np.savez(path, **state)
    scene = wetdem.load_scene(small_scene(), {"particles.start": str(path)})
    with pytest.raises(SceneError) as info:
        wetdem.Simulation(scene)
    msg = str(info.value)
    assert msg.startswith(f"particles.start: {array}: ") and text in msg and str(path) in msg, msg


def test_corrupt_start_state_through_the_command_line(good_state, tmp_path):
    state = dict(good_state, film_volumes=np.full_like(good_state["film_volumes"], np.nan))
    np.savez(tmp_path / "bad.npz", **state)
    (tmp_path / "junk.npz").write_bytes(b"not a zip file")
    scene = _scene_file(tmp_path, small_scene())
    for name, text in (("bad.npz", "film_volumes: "), ("junk.npz", "not a readable saved state")):
        _one_line_refusal(["run", scene, "--out", str(tmp_path / f"out-{name}"), "--quiet", "--set",
                           f"particles.start={tmp_path / name}"], "particles.start", text)


def test_good_state_still_starts(good_state, tmp_path):
    np.savez(tmp_path / "good.npz", **good_state)
    sim = wetdem.Simulation(wetdem.load_scene(small_scene(), {"particles.start": str(tmp_path / "good.npz")}))
    assert np.array_equal(sim.particles.positions, good_state["positions"])


# ---- 3. scenes that cannot work ---------------------------------------------------------------------------
def test_duration_shorter_than_a_step_is_refused(tmp_path):
    _refused(dict(small_scene(duration=1e-6), simulation=dict(small_scene()["simulation"], duration=1e-6, dt=1e-5)),
             "simulation.duration", "one time step", "dt = 1e-05 s")
    scene = _scene_file(tmp_path, small_scene(duration=1e-6))           # auto dt = t_c/25 = 2.4e-5 s
    _one_line_refusal(["run", scene, "--out", str(tmp_path / "a"), "--quiet"], "simulation.duration", "dt = 2.4")
    scene = _scene_file(tmp_path, small_scene(), "ok.toml")
    _one_line_refusal(["run", scene, "--out", str(tmp_path / "b"), "--quiet", "--duration", "1e-7"], "--duration",
                      "one time step")
    sim = wetdem.Simulation(wetdem.load_scene(small_scene(duration=1e-6)))
    with pytest.raises(SceneError, match="simulation.duration: must be at least one time step"):
        sim.run()
    with pytest.raises(SceneError, match="^duration: must be at least one time step"):
        sim.run(1e-7)
    with pytest.raises(SceneError, match="^duration"):
        sim.run(float("nan"))


def _two(distance, radii=(1e-3, 1e-3), **geometry):
    data = small_scene()
    data["particles"] = {"positions": [[0.01, 0.01, 0.01], [0.01 + distance, 0.01, 0.01]], "radii": list(radii)}
    data["geometry"].update(geometry)
    return data


def test_overlapping_or_coincident_positions_are_refused():
    _refused(_two(1.2e-3), "particles.positions[1]", "overlaps particles.positions[0] by 0.8 of the smaller radius",
             "limit simulation.max_overlap = 0.5")
    _refused(_two(0.0), "particles.positions[1]", "same centre as particles.positions[0]")
    data = _two(0.0)
    data["simulation"]["max_overlap"] = 0.0
    _refused(data, "particles.positions[1]", "same centre")              # no limit, but coincident
    data = _two(1.2e-3)
    data["simulation"]["max_overlap"] = 0.0
    wetdem.load_scene(data)                                             # the limit is off
    wetdem.load_scene(_two(1.2e-3, radii=(1e-3, 0.3e-3)))              # 0.1 mm of 0.3 mm: 0.33
    _refused(_two(1.0e-3, radii=(1e-3, 0.3e-3)), "particles.positions[1]", "by 1 of the smaller")
    data = small_scene()
    data["particles"]["positions"][12] = list(data["particles"]["positions"][3])
    _refused(data, "particles.positions[12]", "same centre as particles.positions[3]")
    wetdem.load_scene(small_scene())


def test_positions_outside_the_domain_are_refused():
    _refused(_two(3e-3, lower=[0.0, 0.0, 0.0], upper=[0.012, 0.02, 0.03]), "particles.positions[1]",
             "outside the box face x = 0.012")
    _refused(_two(2.5e-3, lower=[0.0, 0.0, 0.0], upper=[0.0130, 0.02, 0.03]), "particles.positions[1]",
             "overlaps the box face x = 0.013 m by 0.5", "max_overlap")
    wetdem.load_scene(_two(2.5e-3, lower=[0.0, 0.0, 0.0], upper=[0.0131, 0.02, 0.03]))   # 0.4 of its radius
    _refused(_two(3e-3, lower=[0.0, 0.0, 0.0], upper=[0.012, 0.02, 0.03], periodic=[True, False, False]),
             "particles.positions[1]", "outside the periodic box along x")
    data = _two(0.0095, lower=[0.0, 0.0, 0.0], upper=[0.02, 0.02, 0.03], periodic=[True, False, False])
    data["particles"]["positions"][0][0] = 0.0005                        # 1.0 mm apart across the seam
    _refused(data, "particles.positions[1]", "overlaps particles.positions[0] by 1 of the smaller radius")
    data["particles"]["positions"][1][0] = 0.017                         # 3.5 mm apart across the seam
    wetdem.load_scene(data)


CELL = {"kind": "split-bottom", "inner_radius": 0.008, "outer_radius": 0.055, "split_radius": 0.0425,
        "height": 0.02, "sector_deg": 45.0, "rotation_rpm": 1.0}


def test_positions_outside_the_cell_are_refused():
    def cell(*centres):
        data = small_scene()
        data["geometry"] = dict(CELL)
        data["particles"] = {"positions": [list(c) for c in centres], "radii": [1e-3] * len(centres)}
        return data

    inside = (0.03, 0.01, 0.005)
    wetdem.load_scene(cell(inside))
    _refused(cell(inside, (0.06, 0.001, 0.005)), "particles.positions[1]", "outer cylinder")
    _refused(cell(inside, (0.005, 0.001, 0.005)), "particles.positions[1]", "inner cylinder")
    _refused(cell(inside, (0.03, 0.01, -0.001)), "particles.positions[1]", "bottom")
    _refused(cell(inside, (0.01, 0.03, 0.005)), "particles.positions[1]", "outside the sector")
    _refused(cell(inside, (0.03, 0.01, 0.0004)), "particles.positions[1]", "overlaps the bottom z = 0 m by 0.6")


def test_memory_beyond_the_machine_is_refused(tmp_path, monkeypatch):
    scene = _scene_file(tmp_path, small_scene())
    err = _one_line_refusal(["run", scene, "--out", str(tmp_path / "a"), "--quiet", "--set", "fields.bin_size=1e-9"],
                            "fields.bin_size", "bytes", "PiB")
    assert not (tmp_path / "a").exists(), err          # refused before the run made its folder
    data = small_scene()
    data["particles"] = {"count": 10 ** 10, "radius_min": 1e-3, "radius_max": 1.2e-3}
    _refused(data, "particles.count", "10000000000 particles would take", "available")
    import wetdem.memory
    monkeypatch.setattr(wetdem.memory, "available_bytes", lambda: 1000)
    _one_line_refusal(["run", scene, "--out", str(tmp_path / "b"), "--quiet"], "fields.bin_size", "more than the 1e+03 B")


@pytest.mark.parametrize("key,value", [("simulation.seed", 2 ** 63), ("simulation.seed", 10 ** 30),
                                       ("simulation.threads", 10 ** 6), ("simulation.sort_interval", 10 ** 12),
                                       ("particles.count", 10 ** 11)])
def test_ints_above_their_bound_are_refused(key, value):
    table, name = key.split(".")
    data = small_scene()
    if key == "particles.count":
        data["particles"] = {"radius_min": 1e-3, "radius_max": 1.2e-3}
    data[table][name] = value
    _refused(data, key, "must be <=")


def test_largest_seed_is_accepted():
    data = small_scene()
    data["simulation"]["seed"] = 2 ** 63 - 1
    data["particles"] = {"count": 20, "radius_min": 1e-3, "radius_max": 1.2e-3}
    assert len(wetdem.Simulation(wetdem.load_scene(data)).particles) == 20


def test_scene_not_utf8_or_a_folder_is_refused(tmp_path):
    bad = tmp_path / "latin1.toml"
    bad.write_bytes(dumps(small_scene()).encode() + "# Grüße\n".encode("latin-1"))
    _one_line_refusal(["run", str(bad), "--out", str(tmp_path / "a"), "--quiet"], "scene", "UTF-8", str(bad))
    folder = tmp_path / "folder.toml"
    folder.mkdir()
    _one_line_refusal(["run", str(folder), "--out", str(tmp_path / "b"), "--quiet"], "scene", "is a folder",
                      str(folder))


# ---- 4. messages that mislead -----------------------------------------------------------------------------
def test_fixed_mode_reports_bridges_instead_of_drift(tmp_path):
    data = small_scene(duration=0.03)
    data["liquid"] = {"mode": "fixed", "bridge_volume": 1e-11}
    scene = _scene_file(tmp_path, data)
    rc, out, err = run_cli(["run", scene, "--out", str(tmp_path / "run"), "--quiet"])
    assert rc == 0, err
    assert "drifted" not in err, err
    assert "fixed-volume bridges: " in out and " formed (created " in out and "ruptured (removed" in out, out
    with xr.open_dataset(tmp_path / "run" / "series.nc") as ds:
        formed = int(ds["bridges_formed"][-1])
        assert formed > 0 and ds["bridges_formed"].attrs["units"] == "1"
    assert f"{formed} formed (created {formed * 1e-11:.3g} m^3)" in out


def test_migration_mode_still_warns_on_drift():
    import io
    sim = wetdem.Simulation(wetdem.load_scene(small_scene()))
    stream = io.StringIO()
    guard = Guard(sim, stream=stream)
    sim.liquid.film[0] *= 2.0
    guard(sim)
    assert "the liquid total drifted" in stream.getvalue()


KEYS_WITHOUT_EFFECT = [
    ("migration", {"bridge_volume": 1e-11}, "liquid.bridge_volume", "volume of every bridge"),
    ("fixed", {"bridge_volume": 1e-11, "film_volume": 1e-11}, "liquid.film_volume", "'migration'"),
    ("fixed", {"bridge_volume": 1e-11, "water_content": 0.01}, "liquid.water_content", "'migration'"),
    ("fixed", {"bridge_volume": 1e-11, "max_bridge_volume": 4e-11}, "liquid.max_bridge_volume", "V_max"),
    ("fixed", {"bridge_volume": 1e-11, "min_film_volume": 1e-13}, "liquid.min_film_volume", "V_min"),
    ("fixed", {"bridge_volume": 1e-11, "rupture_rule": "to-films"}, "liquid.rupture_rule", "'migration'"),
    ("fixed", {"bridge_volume": 1e-11, "evaporation_rate": 1.0}, "liquid.evaporation_rate", "dV/dt = -k V"),
    ("none", {"bridge_volume": 1e-11}, "liquid.bridge_volume", "'fixed'"),
    ("none", {"film_volume": 1e-11}, "liquid.film_volume", "'migration'"),
    ("none", {"model": "rabinovich"}, "liquid.model", "'fixed' or 'migration'"),
    ("none", {"dialect": "yade"}, "liquid.dialect", "conventions"),
    ("none", {"surface_tension": 0.07}, "liquid.surface_tension", "surface tension"),
    ("none", {"contact_angle_deg": 10.0}, "liquid.contact_angle_deg", "contact angle"),
    ("none", {"rupture": "lian"}, "liquid.rupture", "rupture distance"),
    ("none", {"formation": "whole-film"}, "liquid.formation", "formation"),
    ("none", {"walls": "dry"}, "liquid.walls", "analytic walls"),
    ("fixed", {"bridge_volume": 1e-11, "wall_offer": 1e-12}, "liquid.wall_offer", "each bridge"),
    ("fixed", {"bridge_volume": 1e-11, "wall_film": 1e-9}, "liquid.wall_film", "at start"),
    ("fixed", {"bridge_volume": 1e-11, "rough_walls": "dry"}, "liquid.rough_walls", "rough-wall particles"),
]


@pytest.mark.parametrize("mode,keys,key,text", KEYS_WITHOUT_EFFECT, ids=[f"{c[0]}-{c[2]}" for c in KEYS_WITHOUT_EFFECT])
def test_keys_without_effect_in_the_mode_are_refused(mode, keys, key, text):
    data = small_scene()
    data["liquid"] = dict(keys, mode=mode)
    if mode == "migration":
        data["liquid"].update(film_volume=1e-11, max_bridge_volume=4e-11)
    msg = _refused(data, key, f"has no effect with liquid.mode = '{mode}'", text, "remove it")
    assert msg.count("\n") == 0


WALL_LIQUID_ERRORS = [
    ({"mode": "fixed", "bridge_volume": 1e-11, "walls": "film"}, "liquid.walls", "needs films"),
    ({"mode": "migration", "walls": "reservoir"}, "liquid.wall_offer", "is required"),
    ({"mode": "migration", "walls": "dry", "wall_offer": 1e-11}, "liquid.wall_offer", "film or reservoir walls only"),
    ({"mode": "migration", "walls": "reservoir", "wall_offer": 1e-11, "wall_film": 1e-9}, "liquid.wall_film",
     "film walls only"),
    ({"mode": "migration", "walls": "film", "wall_offer": -1e-11}, "liquid.wall_offer", ">= 0"),
    ({"mode": "migration", "walls": "film", "wall_offer": 0.0}, "liquid.wall_offer", "must be > 0 for a film wall"),
    ({"mode": "migration", "walls": ["film"], "wall_offer": 1e-11}, "liquid.walls",
     "lists 1 values for the scene's 6 walls (x-, x+, y-, y+, z-, z+)"),
    ({"mode": "migration", "walls": ["film"] + ["dry"] * 5, "wall_offer": [1e-11] * 6}, "liquid.wall_offer[1]",
     "'dry' (wall x+) (film or reservoir walls only); remove it or give 0"),
    ({"mode": "migration", "walls": ["dry"] * 5 + ["film"], "wall_offer": [0.0] * 5 + [1e-11],
      "wall_film": [1e-9] + [0.0] * 5}, "liquid.wall_film[0]", "film walls only"),
    ({"mode": "migration", "walls": ["dry"] * 5 + ["film"], "wall_offer": [0.0] * 6}, "liquid.wall_offer[5]",
     "must be > 0 for a film wall (wall z+)"),
    ({"mode": "fixed", "bridge_volume": 1e-11, "walls": ["dry"] * 5 + ["film"]}, "liquid.walls[5]", "needs films"),
    ({"mode": "migration", "walls": ["dry", "wet"]}, "liquid.walls[1]", "must be one of"),
    ({"mode": "migration", "walls": []}, "liquid.walls", "one per wall"),
    ({"mode": "migration", "evaporation_rate": -1.0}, "liquid.evaporation_rate", "must be >= 0"),
    ({"mode": "migration", "rough_walls": "dry"}, "liquid.rough_walls", "without rough-wall particles"),
]


@pytest.mark.parametrize("liquid,key,text", WALL_LIQUID_ERRORS, ids=[c[1] + "-" + c[2] for c in WALL_LIQUID_ERRORS])
def test_wall_liquid_keys_are_checked(liquid, key, text):
    data = small_scene()
    data["liquid"] = dict(liquid)
    if liquid["mode"] == "migration":
        data["liquid"].update(film_volume=1e-11, max_bridge_volume=4e-11)
    assert _refused(data, key, text).count("\n") == 0


@pytest.mark.parametrize("liquid", [{"mode": "none"}, {"mode": "fixed", "bridge_volume": 1e-11},
                                    {"mode": "migration", "water_content": 0.01, "max_bridge_volume": 4e-11},
                                    {"mode": "none", "model": "willett-analytic", "walls": "none"},
                                    {"mode": "migration", "water_content": 0.01, "max_bridge_volume": 4e-11,
                                     "walls": "film", "wall_film": 1e-9, "wall_offer": 1e-11}])
def test_resolved_scene_written_back_loads_again(liquid):
    """A resolved scene holds every key with its default (what --resume reads): not refused."""
    data = small_scene()
    data["liquid"] = liquid
    scene = wetdem.load_scene(data)
    again = wetdem.load_scene(tomllib.loads(scene.to_toml()))
    assert again.data == scene.data


def test_model_and_study_files_load():
    """Every models/*.toml, and every run of every studies/**/study.toml (its scene with the run's mode
    switched by wetdem.study.mode_overrides)."""
    from wetdem.study import load_study, plan
    models = sorted(os.listdir(os.path.join(ROOT, "models")))
    for name in models:
        wetdem.load_scene(os.path.join(ROOT, "models", name))
    studies = [os.path.join(d, f) for d, _, files in os.walk(os.path.join(ROOT, "studies")) for f in files
               if f == "study.toml"]
    runs = 0
    for path in studies:
        study = load_study(path)
        for run in plan(study):
            over = dict(study["set"], **run["overrides"])
            if run.get("match"):
                over["liquid.water_content"] = 0.01
            wetdem.load_scene(study["scene"], over)
            runs += 1
    assert len(models) == 4 and len(studies) == 9 and runs > 10


def test_unsettled_packing_is_reported(tmp_path):
    data = small_scene(duration=0.002)
    data["particles"] = {"count": 40, "radius_min": 1e-3, "radius_max": 1.2e-3, "settle": True,
                         "settle_max_time": 1e-3}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sim = wetdem.Simulation(wetdem.load_scene(data))
    assert sim.settled is False
    text = [str(w.message) for w in caught if "settle" in str(w.message)]
    assert len(text) == 1 and text[0].startswith("particles.settle_max_time: settling stopped") \
        and "not settled" in text[0] and "\n" not in text[0], text
    rc, out, err = run_cli(["run", _scene_file(tmp_path, data), "--out", str(tmp_path / "run"), "--quiet"])
    assert rc == 0 and "not settled" in out and "particles.settle_max_time" in out, (out, err)
    assert wetdem.Simulation(wetdem.load_scene(small_scene())).settled is None


def test_mode_override_leaves_out_the_scene_keys_of_the_old_mode():
    """--set liquid.mode=fixed on a migration scene: the scene's migration keys are left out with one
    warning naming them; a migration key given by the overrides themselves is still refused."""
    mini = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "models",
                        "split-bottom-mini.toml")
    with pytest.warns(UserWarning, match=r"liquid.water_content, liquid.max_bridge_volume have no effect"):
        scene = wetdem.load_scene(mini, {"liquid.mode": "fixed", "liquid.bridge_volume": 2e-11})
    assert scene["liquid"]["water_content"] is None and scene["liquid"]["bridge_volume"] == 2e-11
    with pytest.raises(SceneError, match="liquid.water_content: has no effect with liquid.mode = 'fixed'"), \
            pytest.warns(UserWarning, match="liquid.max_bridge_volume have no effect"):
        wetdem.load_scene(mini, {"liquid.mode": "fixed", "liquid.bridge_volume": 2e-11, "liquid.water_content": 0.01})
