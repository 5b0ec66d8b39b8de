"""Several species: pair tables take the mean of the two materials; wall species; settling via the CLI."""
import math
import os
import subprocess
import sys

import numpy as np
import pytest

import wetdem
from wetdem.species import restitution

from scenes import placed_scene

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
R = 1.1e-3


def test_mixed_pair_uses_mean_material():
    species = [{"name": "soft", "stiffness_normal": 60.0, "damping_normal": 0.001, "density": 1500.0},
               {"name": "hard", "stiffness_normal": 200.0, "damping_normal": 0.005, "density": 2500.0}]
    scene = placed_scene([[0, 0, 0], [2 * R + 1e-5, 0, 0]], [R, R], [[0.05, 0, 0], [-0.05, 0, 0]],
                         species=species, contact={"tangential": "none"}, steps_per_contact=400)
    scene["particles"]["species"] = ["soft", "hard"]
    sim = wetdem.Simulation(scene)
    m1 = 1500.0 * 4 / 3 * math.pi * R ** 3
    m2 = 2500.0 * 4 / 3 * math.pi * R ** 3
    np.testing.assert_allclose(sim.particles.masses, [m1, m2], rtol=1e-14)
    sim.run(0.003)
    v = sim.particles.velocities[:, 0]
    e = (v[1] - v[0]) / 0.1
    expected = restitution(0.5 * (60.0 + 200.0), 0.5 * (0.001 + 0.005), m1 * m2 / (m1 + m2))
    assert e == pytest.approx(expected, abs=2e-3)
    # momentum of the unequal pair is conserved through the collision
    assert m1 * v[0] + m2 * v[1] == pytest.approx(m1 * 0.05 - m2 * 0.05, abs=1e-15)


def test_unknown_species_name_refused():
    scene = {"species": [{"name": "a"}], "particles": {"positions": [[0, 0, 0]], "radii": [R], "species": "b"}}
    with pytest.raises(wetdem.SceneError) as err:
        wetdem.load_scene(scene)
    assert err.value.key == "particles.species"


def test_cli_settle_writes_a_reusable_state(tmp_path):
    out = tmp_path / "settle"
    res = subprocess.run([sys.executable, "-m", "wetdem.cli", "run", os.path.join(ROOT, "models", "box-settle.toml"),
                          "--out", str(out), "--set", "particles.count=400", "--set", "particles.settle=true",
                          "--set", "particles.settle_max_time=0.3", "--set", "simulation.duration=0.002",
                          "--quiet"], capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    settled = np.load(out / "settled.npz")
    assert settled["positions"].shape == (400, 3)
    assert float(settled["time"]) >= 0.0
    again = wetdem.Simulation(wetdem.load_scene(os.path.join(ROOT, "models", "box-wet.toml"),
                                                {"particles.start": str(out / "settled.npz"),
                                                 "simulation.progress": False}))
    np.testing.assert_array_equal(again.particles.positions, settled["positions"])
    # the wetted start forms a bridge on every contact that already touches
    assert again.n_bridges() >= again.n_contacts() > 0


def test_stiff_wall_material_sets_the_time_step():
    """dt = t_c/k takes the shortest contact time, particle-wall contacts included: a wall of 10^4 times
    the grains' stiffness gives t_c = pi / sqrt(k_pw/m - (γ_pw/2m)^2) with the mean pair material and m_ij = m."""
    grains = {"name": "grains", "stiffness_normal": 110.0, "damping_normal": 0.002, "density": 2000.0}
    steel = {"name": "steel", "stiffness_normal": 1.1e6, "damping_normal": 0.002, "density": 7800.0}
    scene = {"simulation": {"gravity": [0, 0, -9.81], "progress": False, "threads": 1, "steps_per_contact": 50},
             "species": [grains, steel],
             "geometry": {"kind": "box", "lower": [0, 0, 0], "upper": [0.01, 0.01, 0.01], "wall_species": "steel"},
             "particles": {"positions": [[0.005, 0.005, R]], "radii": [R], "species": "grains"}}
    sim = wetdem.Simulation(scene)
    m = 2000.0 * 4 / 3 * math.pi * R ** 3
    k, g = 0.5 * (110.0 + 1.1e6), 0.002
    t_wall = math.pi / math.sqrt(k / m - (g / (2 * m)) ** 2)
    assert sim.contact_time == pytest.approx(t_wall, rel=1e-12)
    assert sim.dt == pytest.approx(t_wall / 50, rel=1e-12)
    sim.run(2000 * sim.dt)          # resting on the stiff floor: stable
    assert abs(sim.particles.positions[0, 2] - R) < 1e-3 * R
