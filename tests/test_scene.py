"""Scene loading: defaults, overrides, and clear refusals that name the key."""
import os
import subprocess
import sys

import numpy as np
import pytest

import wetdem
from wetdem.errors import SceneError

TWO = {"particles": {"positions": [[0.0, 0.0, 0.0], [0.0023, 0.0, 0.0]], "radii": [0.0011, 0.0011]}}
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


WET = {"mode": "migration", "max_bridge_volume": 4e-11}


def with_(**tables):
    scene = {k: dict(v) for k, v in TWO.items()}
    for k, v in tables.items():
        scene.setdefault(k, {}).update(v)
    return scene


def test_defaults_filled_and_round_trip_through_toml():
    import tomllib
    scene = wetdem.load_scene(TWO)
    assert scene["material"]["stiffness_normal"] == 110.0
    assert scene["simulation"]["dt"] == "auto"
    again = wetdem.load_scene(tomllib.loads(scene.to_toml()))
    assert again.data == scene.data


def test_dotted_overrides_parse_values():
    scene = wetdem.load_scene(TWO, {"material.friction": "0.3", "simulation.gravity": "[0, 0, -1]"})
    assert scene["material"]["friction"] == 0.3
    assert scene["simulation"]["gravity"] == [0.0, 0.0, -1.0]


@pytest.mark.parametrize("scene, key, fragment", [
    ({"materal": {}}, "materal", "did you mean 'material'"),
    (with_(material={"densty": 2000.0}), "material.densty", "did you mean 'density'"),
    (with_(material={"density": -1.0}), "material.density", "> 0"),
    (with_(material={"friction": "lots"}), "material.friction", "number"),
    (with_(simulation={"dt": 0.0}), "simulation.dt", "> 0"),
    (with_(simulation={"gravity": [0.0, -9.81]}), "simulation.gravity", "3 numbers"),
    (with_(geometry={"kind": "sphere"}), "geometry.kind", "one of"),
    (with_(geometry={"kind": "box", "lower": [0, 0, 0], "upper": [1, -1, 1]}), "geometry.upper[1]", "exceed"),
    ({"particles": {"positions": [[0, 0, 0]], "radii": [0.001, 0.002]}}, "particles.radii", "one entry"),
    ({"particles": {"count": 10, "radius_min": 0.002, "radius_max": 0.001}}, "particles.radius_min", "exceed"),
    ({"particles": {}}, "particles", "exactly one"),
    (with_() | {"walls": [{"type": "cylinder"}]}, "walls[0].radius", "required"),
    (with_(liquid=dict(WET, film_volumes=[1e-11, -1e-12])), "liquid.film_volumes[1]", ">= 0"),
    (with_(liquid=dict(WET, film_volumes=[1e-11])), "liquid.film_volumes", "one entry per position (2)"),
    (with_(liquid=dict(WET, film_volume=1e-11, film_volumes=[1e-11, 1e-11])), "liquid.film_volumes",
     "give one of"),
    (with_(liquid=dict(WET, film_file="no-such-file.npy")), "liquid.film_file", "file not found"),
    (with_(liquid={"mode": "migration", "max_bridge_volume": 4e-11}), "liquid.film_volume", "film_file"),
    (with_(liquid=dict(WET, film_volume=1e-11, particle_conserve=True, dialect="liggghts")),
     "liquid.particle_conserve", "proportional-exchange"),
    (with_(liquid=dict(WET, film_volume=1e-11, formation="cap-share", rupture_rule="fill-deficits")),
     "liquid.rupture_rule", "cap-share"),
    (with_(particles={"kinematic": [1, 1]}), "particles.kinematic", "twice"),
    (with_(particles={"kinematic": [2]}), "particles.kinematic", "0..1"),
    (with_(particles={"kinematic": [-1]}), "particles.kinematic[0]", ">= 0"),
    (with_(particles={"kinematic": [0.5]}), "particles.kinematic[0]", "integer"),
    (with_(particles={"kinematic": 0}), "particles.kinematic", "list of integers"),
])
def test_bad_input_names_the_key(scene, key, fragment):
    with pytest.raises(SceneError) as err:
        wetdem.load_scene(scene)
    assert err.value.key == key
    assert fragment in str(err.value)


def test_unstable_dt_refused():
    with pytest.raises(SceneError) as err:
        wetdem.Simulation(with_(simulation={"dt": 1e-3}))
    assert err.value.key == "simulation.dt"


def test_cli_bad_input_one_line_no_traceback(tmp_path):
    scene = tmp_path / "bad.toml"
    scene.write_text('[material]\ndensity = -5.0\n[particles]\npositions = [[0.0, 0.0, 0.0]]\nradii = [0.001]\n')
    out = tmp_path / "out"
    res = subprocess.run([sys.executable, "-m", "wetdem.cli", "run", str(scene), "--out", str(out)],
                         capture_output=True, text=True, cwd=ROOT)
    assert res.returncode != 0
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "material.density" in lines[0] and "Traceback" not in res.stderr
    assert not out.exists()


def test_cli_unknown_set_key(tmp_path):
    res = subprocess.run([sys.executable, "-m", "wetdem.cli", "run", os.path.join(ROOT, "models", "box-settle.toml"),
                          "--out", str(tmp_path / "o"), "--set", "material.fricton=0.1"],
                         capture_output=True, text=True, cwd=ROOT)
    assert res.returncode != 0
    assert "material.fricton" in res.stderr and "friction" in res.stderr and "Traceback" not in res.stderr


def _film_scene(**liquid):
    return with_(liquid=dict(WET, **liquid), simulation={"progress": False, "gravity": [0.0, 0.0, 0.0]})


def test_films_per_particle_from_the_scene_or_a_file(tmp_path):
    """liquid.film_volumes gives each particle its film; liquid.film_file the same from a .npy or a text file
    (relative to the scene's folder, and written relative to a run folder in the resolved scene)."""
    films = [1.5e-11, 4e-12]
    assert np.array_equal(wetdem.Simulation(_film_scene(film_volumes=films)).particles.film_volumes, films)
    np.save(tmp_path / "films.npy", np.array(films))
    (tmp_path / "films.txt").write_text("1.5e-11\n4e-12\n")
    for name in ("films.npy", "films.txt"):
        scene = wetdem.load_scene(_film_scene(film_file=name), base_dir=tmp_path)
        assert np.array_equal(wetdem.Simulation(scene).particles.film_volumes, films)
        import tomllib
        written = tomllib.loads(scene.to_toml(relative_to=tmp_path / "run"))["liquid"]["film_file"]
        assert os.path.normpath(os.path.join(tmp_path, "run", written)) == str(tmp_path / name)


@pytest.mark.parametrize("text, fragment", [("1e-11\n", "one film volume per particle (2)"),
                                            ("1e-11\nnan\n", "entry 1 is nan"),
                                            ("1e-11\n-2e-12\n", "entry 1 is -2e-12"),
                                            ("1e-11 2e-11\n3e-11 4e-11\n", "1-D"),
                                            ("wet\n", "cannot be read")])
def test_bad_film_file_names_the_key(tmp_path, text, fragment):
    (tmp_path / "films.txt").write_text(text)
    with pytest.raises(SceneError) as err:
        wetdem.Simulation(wetdem.load_scene(_film_scene(film_file="films.txt"), base_dir=tmp_path))
    assert err.value.key == "liquid.film_file" and fragment in str(err.value)


def test_kinematic_particles_move_at_their_velocity_whatever_the_force():
    """A free sphere hits a held one (particles.kinematic, zero velocity) and a moving kinematic one: the
    kinematic ones keep their velocity and spin exactly although forces act on them; the free one bounces."""
    r = 1.1e-3
    scene = {"simulation": {"progress": False, "gravity": [0.0, 0.0, 0.0]},
             "particles": {"positions": [[0, 0, 0], [2 * r + 1e-5, 0, 0], [0, 3 * r, 0], [2 * r + 2e-5, 3 * r, 0]],
                           "radii": [r] * 4,
                           "velocities": [[0, 0, 0], [-0.1, 0, 0], [0.02, 0, 0], [-0.1, 0, 0]],
                           "angular_velocities": [[0, 0, 0], [0, 0, 0], [0, 0, 30.0], [0, 0, 0]],
                           "kinematic": [0, 2]}}
    sim = wetdem.Simulation(scene)
    start = sim.particles.positions
    pushed = 0.0
    for _ in range(400):
        sim.advance(1)
        pushed = max(pushed, abs(sim.particles.forces[0, 0]), abs(sim.particles.forces[2, 0]))
    v, w, x = sim.particles.velocities, sim.particles.angular_velocities, sim.particles.positions
    assert pushed > 1e-3                                          # they were hit
    assert np.array_equal(v[0], [0, 0, 0]) and np.array_equal(x[0], start[0])
    assert np.array_equal(v[2], [0.02, 0, 0]) and np.array_equal(w[2], [0, 0, 30.0])
    assert x[2, 0] == pytest.approx(start[2, 0] + 0.02 * 400 * sim.dt, rel=1e-12)
    assert v[1, 0] > 0 and v[3, 0] > 0                            # the free ones bounced back
    from wetdem.guard import energy_input
    assert "kinematic particle moves" in energy_input(sim)       # its work is not tracked: no energy test
