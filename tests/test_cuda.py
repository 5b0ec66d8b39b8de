"""The CUDA driver (simulation.device = "cuda") against the CPU driver, under numba's CUDA simulator, dry and
with liquid.

The simulator runs kernels as Python threads and the shared physics functions as Python
(NUMBA_DISABLE_JIT=1), so the device runs go to a subprocess (tests/cuda_sim.py) and stay small: a few tens
of grains for 60 steps. Both drivers evaluate the same pairs with the same functions; they differ only in
the order in which a particle's pair forces are summed (per thread chunk on the CPU, own pairs then reverse
pairs on the device), a difference of one rounding per sum (~1e-16 relative). Over 60 steps of a few tens
of grains it stays far below 1e-12 of each array's largest value (measured after 150 steps of the seam
cluster: 1e-17 relative in positions, 2e-15 in velocities, 2e-14 in spins), the tolerance below, which
still fails on any wrong force (one step's wrong force changes velocities at 1e-3 relative).
"""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import wetdem
from wetdem.errors import SceneError

from scenes import random_box_scene
from test_sector import cell, cluster

pytest.importorskip("numba.cuda", reason="numba has no CUDA target here (numba-cuda, the [cuda] extra, brings it)")

HERE = os.path.dirname(os.path.abspath(__file__))
STEPS = 60


def seam_cluster():
    """Spinning spheres touching each other and the bottom wall slide across the seam of a 90° sector."""
    scene = cell(90.0, cluster(drift=-1.0))
    scene["simulation"]["steps_per_contact"] = 30
    return scene


def rough_spinning_cell():
    """The cluster on the rough bottom of a narrow cell whose outer ring and wall turn at 60 rpm (carrier
    particles moved with their walls, particle-wall springs)."""
    scene = cell(90.0, cluster(drift=-0.5), rpm=60.0, walls="rough", height=0.004)
    scene["geometry"].update({"inner_radius": 0.028, "outer_radius": 0.042, "split_radius": 0.035})
    return scene


def periodic_box():
    """A lattice of spheres with random velocities and spins in a box periodic along x and y, on a floor."""
    rng = np.random.default_rng(2)
    lattice = np.stack(np.meshgrid(np.arange(4), np.arange(4), np.arange(3), indexing="ij"), -1).reshape(-1, 3)
    edge = 4 * 2.02e-3
    n = len(lattice)
    return {"simulation": {"progress": False, "threads": 1, "gravity": [0.0, 0.0, -9.81]},
            "material": {"friction": 0.5},
            "geometry": {"kind": "box", "lower": [0.0, 0.0, 0.0], "upper": [edge, edge, 0.012],
                         "periodic": [True, True, False]},
            "particles": {"positions": (lattice * 2.02e-3 + 1.2e-3).tolist(),
                          "radii": rng.uniform(0.97e-3, 1.0e-3, n).tolist(),
                          "velocities": rng.normal(0.0, 0.2, (n, 3)).tolist(),
                          "angular_velocities": rng.normal(0.0, 50.0, (n, 3)).tolist()}}


def wet_seam_cluster():
    """The seam cluster with liquid migration: 10 nl films; the touching pairs form bridges at the first step
    (equal split), the pairs that part stretch theirs and rupture them."""
    scene = seam_cluster()
    scene["liquid"] = {"mode": "migration", "film_volume": 1e-11, "max_bridge_volume": 4e-11}
    return scene


def wet_periodic_box():
    """The periodic box with fixed 20 nl bridges."""
    scene = periodic_box()
    scene["liquid"] = {"mode": "fixed", "bridge_volume": 2e-11}
    return scene


def viscous_evaporating_box():
    """The periodic box lowered onto its floor, with liquid migration, bridges to the floor and lid fed by the
    films (liquid.walls = dry), the bridges' viscous forces (water, 1 mPa s) and evaporation at k = 20 /s."""
    scene = periodic_box()
    scene["particles"]["positions"] = (np.array(scene["particles"]["positions"]) - [0.0, 0.0, 2.5e-4]).tolist()
    scene["liquid"] = {"mode": "migration", "film_volume": 1e-11, "max_bridge_volume": 4e-11, "viscosity": 1e-3,
                       "evaporation_rate": 20.0, "walls": "dry"}
    return scene


def run_on_simulator(tmp_path, scene, steps, repeats=1, resume=False):
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(scene))
    out = tmp_path / "device.npz"
    env = dict(os.environ, NUMBA_ENABLE_CUDASIM="1", NUMBA_DISABLE_JIT="1")
    done = subprocess.run([sys.executable, os.path.join(HERE, "cuda_sim.py"), str(path), str(steps), str(out),
                           str(repeats), str(int(resume))], env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-3000:]
    return dict(np.load(out))


def run_on_cpu(scene, steps):
    sim = wetdem.Simulation(scene)
    sim.advance(steps)
    return sim


def assert_same_trajectory(cpu, device):
    view = cpu.particles
    assert device["contacts0"] == cpu.n_contacts() > 0
    assert device["builds0"] == cpu.neighbor_builds
    for name, values in (("pos", view.positions), ("vel", view.velocities), ("omega", view.angular_velocities)):
        np.testing.assert_allclose(device[name + "0"], values, rtol=0, atol=1e-12 * np.abs(values).max(), err_msg=name)


def test_device_follows_the_cpu_across_a_seam_and_resumes_bit_for_bit(tmp_path):
    """Seams, plane walls, friction: the same contacts, builds and trajectory as the CPU; a device run
    checkpointed halfway and resumed in a new Simulation ends with the same bits as the straight one."""
    scene = seam_cluster()
    device = run_on_simulator(tmp_path, scene, STEPS, resume=True)
    assert_same_trajectory(run_on_cpu(scene, STEPS), device)
    for name in ("pos", "vel", "omega"):
        assert np.array_equal(device[name + "resumed"], device[name + "0"]), name


def test_device_follows_the_cpu_in_a_periodic_box(tmp_path):
    """Periodic images along x and y, a floor, friction: the same contacts, builds and trajectory as the CPU."""
    scene = periodic_box()
    assert_same_trajectory(run_on_cpu(scene, STEPS), run_on_simulator(tmp_path, scene, STEPS))


@pytest.mark.slow
def test_device_follows_the_cpu_with_rough_moving_walls_and_repeats_its_bits(tmp_path):
    """Rough walls moved with a spinning ring (carrier particles): the CPU trajectory, and the same bits from
    two device runs."""
    scene = rough_spinning_cell()
    device = run_on_simulator(tmp_path, scene, STEPS, repeats=2)
    assert_same_trajectory(run_on_cpu(scene, STEPS), device)
    for name in ("pos", "vel", "omega"):
        assert np.array_equal(device[name + "0"], device[name + "1"])


@pytest.mark.parametrize("build", [wet_seam_cluster, wet_periodic_box, viscous_evaporating_box])
def test_device_follows_the_cpu_with_bridges_and_keeps_the_liquid(tmp_path, build):
    """Migration across a seam, fixed bridges in a periodic box, migration there with viscous bridges and
    evaporation: the same trajectory, the same bridges, formations and ruptures and the same films as the
    CPU, and the liquid to round-off: the start's total, evaporated liquid included (migration), V_b per
    bridge (fixed)."""
    scene = build()
    cpu = wetdem.Simulation(scene)
    total = cpu.liquid_balance()["total"]
    cpu.advance(STEPS)
    device = run_on_simulator(tmp_path, scene, STEPS)
    assert_same_trajectory(cpu, device)
    assert device["bridges0"] == cpu.n_bridges() > 0
    assert device["tally0"].tolist() == cpu.liquid.tally.tolist()
    if scene["liquid"].get("evaporation_rate"):
        assert cpu.liquid.evaporated[0] > 0.0
    np.testing.assert_allclose(device["film0"], cpu.particles.film_volumes, rtol=0,
                               atol=1e-12 * max(np.abs(cpu.particles.film_volumes).max(), 1e-30))
    # migration moves the liquid of the start; fixed mode puts V_b into every bridge and tracks nothing else
    expected = total if scene["liquid"]["mode"] == "migration" else scene["liquid"]["bridge_volume"] * cpu.n_bridges()
    assert abs(float(device["liquid0"]) - expected) <= 1e-13 * expected


def test_device_without_a_gpu_is_refused():
    from numba import cuda
    if cuda.is_available():
        pytest.skip("a CUDA device (or the simulator) is available here")
    scene = random_box_scene(30)
    scene["simulation"]["device"] = "cuda"
    with pytest.raises(SceneError, match="simulation.device.*no CUDA GPU"):
        wetdem.Simulation(scene)
