"""Scene loading: defaults, overrides, and clear refusals that name the key."""
import os
import subprocess
import sys

import pytest

import wetdem
from wetdem.errors import SceneError

TWO = {"particles": {"positions": [[0.0, 0.0, 0.0], [0.0023, 0.0, 0.0]], "radii": [0.0011, 0.0011]}}
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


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
