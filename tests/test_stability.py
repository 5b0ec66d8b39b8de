"""Instability detection (docs/reliability.md section 4, docs/performance.md "Stress runs"): the guard's
energy test stops a run made unstable on purpose, stays quiet while a dry packing settles and while
capillary bridges pull particles together, and ``wetdem run`` names the last good checkpoint, from which
the run can go on."""
import numpy as np
import pytest
import xarray as xr

import wetdem
from wetdem import engine
from wetdem.errors import SimulationError
from wetdem.guard import Guard, energy_scale, mechanical_energy
from wetdem.io.checkpoint import load_checkpoint
from wetdem.scene import dumps

from scenes import run_cli

R = 1.1e-3


def stack(n_side=4, layers=4, squeeze=0.01, **simulation):
    """n_side² columns of ``layers`` seed spheres on the floor of a box, each contact squeezed by
    ``squeeze`` of the diameter (explicit positions: fast to build, at rest under gravity)."""
    d = 2 * R * (1 - squeeze)
    pos = [[R + 1e-4 + a * d, R + 1e-4 + b * d, R * (1 - squeeze) + c * d]
           for a in range(n_side) for b in range(n_side) for c in range(layers)]
    edge = 2 * R * n_side + 4e-4
    return {"simulation": dict({"progress": False, "threads": 1, "output_interval": 1e-4, "duration": 0.02},
                               **simulation),
            "particles": {"positions": pos, "radii": [R] * len(pos)},
            "geometry": {"kind": "box", "lower": [0.0, 0.0, 0.0], "upper": [edge, edge, 0.02]}}


def loose_box(n=200, phi=0.15, liquid=None):
    """n seed spheres (D = 2.2 mm ± 10 %) placed without overlap at solid fraction phi in a closed box,
    about to fall and settle under gravity."""
    edge = (n * np.pi / 6 * (2 * R) ** 3 / phi) ** (1 / 3)
    return {"simulation": {"progress": False, "threads": 1, "output_interval": 1e-3},
            "liquid": liquid or {"mode": "none"},
            "particles": {"count": n, "radius_min": 0.99e-3, "radius_max": 1.21e-3},
            "geometry": {"kind": "box", "lower": [0.0, 0.0, 0.0], "upper": [edge, edge, edge]}}


def force_dt(sim, per_contact):
    """dt = t_c / per_contact, past the scene check (which refuses dt > t_c/5) on purpose."""
    sim.dt = sim.contact_time / per_contact
    sim.params[engine.DT] = sim.dt


# ---- detection --------------------------------------------------------------------------------------
def test_energy_growth_stops_a_run_with_dt_above_the_bound():
    """dt = t_c/1.5 (above the Verlet bound t_c/1.57): the energy test stops the run within a few steps,
    before the lost-contact check of the engine, which is what stops it with the test off."""
    sim = wetdem.Simulation(wetdem.load_scene(stack()))
    force_dt(sim, 1.5)
    guard = Guard(sim)
    assert guard.energy_off is None and guard.energy_scale > 0
    with pytest.raises(SimulationError, match="mechanical energy rose.*simulation.max_energy_growth"):
        sim.run(observers=[guard])
    caught_at = sim.step_count
    assert caught_at <= 5 and guard.largest_energy_growth > guard.max_energy_growth

    sim = wetdem.Simulation(wetdem.load_scene(stack()))
    force_dt(sim, 1.5)
    guard = Guard(sim, max_energy_growth=0.0)
    assert guard.energy_off == "simulation.max_energy_growth = 0"
    with pytest.raises(SimulationError, match="missing after a neighbour rebuild"):
        sim.run(observers=[guard])
    assert sim.step_count > caught_at


def test_input_energy_is_caught_in_a_settled_stack():
    """At dt = t_c/50 the resting stack passes; energy put in from outside (every particle kicked
    upwards) is what the test reports."""
    sim = wetdem.Simulation(wetdem.load_scene(stack()))
    guard = Guard(sim)
    sim.run(0.005, observers=[guard])
    assert 0.0 <= guard.largest_energy_growth < 1e-3
    sim.particles.velocities = sim.particles.velocities + [0.0, 0.0, 0.05]
    with pytest.raises(SimulationError, match="mechanical energy rose"):
        sim.run(0.001, observers=[guard])


def test_dry_settling_is_no_false_alarm():
    """A loose packing falls and settles: E drops by most of its potential energy, never rises."""
    sim = wetdem.Simulation(wetdem.load_scene(loose_box()))
    guard = Guard(sim)
    e0 = mechanical_energy(sim)["total"]
    sim.run(0.06, observers=[guard])
    assert guard.energy_off is None and sim.n_contacts() > 20
    assert e0 - mechanical_energy(sim)["total"] > 0.2 * guard.energy_scale     # it did settle
    assert guard.largest_energy_growth < 0.1 * guard.max_energy_growth


def wet_pair(dialect="wetdem", damping=0.0):
    """Two seed spheres joined by a 20 nl bridge, flying apart at 2 × 0.02 m/s without gravity: the bridge
    stops them short of its rupture distance and pulls them back (kinetic energy from the well)."""
    return {"simulation": {"progress": False, "threads": 1, "gravity": [0.0, 0.0, 0.0], "output_interval": 1e-3,
                           "steps_per_contact": 50},      # the 1 % integration error below is at t_c/50
            "material": {"damping_normal": damping, "damping_tangential": 0.0, "friction": 0.0},
            "liquid": {"mode": "fixed", "bridge_volume": 2e-11, "dialect": dialect},
            "particles": {"positions": [[0.0, 0.0, 0.0], [2 * R - 2e-6, 0.0, 0.0]], "radii": [R, R],
                          "velocities": [[-0.02, 0.0, 0.0], [0.02, 0.0, 0.0]]}}


@pytest.mark.parametrize("dialect", ["wetdem", "mercurydpm"])
def test_capillary_potential_balances_the_bridge_pull(dialect):
    """Undamped pair in its bridge: the kinetic energy swings between 0 and its start value as the bridge
    stops the pair and pulls it back; E with the bridge potential U = −∫ F ds stays constant (to the
    integration error, 1 %), E without it rises by about the whole swing, far beyond the guard's
    tolerance — which is why the guard must count the bridges."""
    sim = wetdem.Simulation(wetdem.load_scene(wet_pair(dialect)))
    guard = Guard(sim)
    assert sim.n_bridges() == 1
    kinetic0 = sim.kinetic_energy()
    parts = [mechanical_energy(sim)]
    for _ in range(60):
        sim.run(0.002, observers=[guard])
        parts.append(mechanical_energy(sim))
    kinetic = np.array([p["kinetic"] for p in parts])
    total = np.array([p["total"] for p in parts])
    without = total - np.array([p["capillary"] for p in parts])
    assert sim.n_bridges() == 1 and kinetic.min() < 0.01 * kinetic0 and kinetic[-20:].max() > 0.9 * kinetic0
    assert np.ptp(total) < 0.01 * kinetic0
    rise_without = np.max(without - np.minimum.accumulate(without)) / energy_scale(sim, parts[0])
    assert rise_without > 5 * guard.max_energy_growth
    assert guard.largest_energy_growth < 0.1 * guard.max_energy_growth


def test_wet_settling_with_migration_is_no_false_alarm():
    """A loose wet packing (migration, 10 nl films) settles; bridges form on every first contact."""
    sim = wetdem.Simulation(wetdem.load_scene(loose_box(liquid={"mode": "migration", "film_volume": 1e-11,
                                                                "max_bridge_volume": 4e-11})))
    guard = Guard(sim)
    sim.run(0.06, observers=[guard])
    assert sim.n_bridges() > 50 and mechanical_energy(sim)["capillary"] < 0.0
    assert guard.largest_energy_growth < 0.1 * guard.max_energy_growth
    assert guard.largest_drift < 1e-12


def test_moving_walls_turn_the_energy_test_off():
    scene = stack()
    scene["walls"] = [{"type": "plane", "point": [0.0, 0.0, 0.015], "normal": [0.0, 0.0, -1.0],
                       "velocity": [0.0, 0.0, -0.01]}]
    guard = Guard(wetdem.Simulation(wetdem.load_scene(scene)))
    assert guard.energy_scale is None and "wall moves" in guard.energy_off


# ---- wetdem run: the message, the last good checkpoint, going on from it ----------------------------
@pytest.fixture
def fake_contact_time(monkeypatch):
    """wetdem believes t_c is 3.5× longer than it is, so dt = t_c/5 passes the scene check but is
    t_c/1.43 in truth (above the bound t_c/1.57)."""
    from wetdem import simulation
    real = simulation.shortest_contact_time
    monkeypatch.setattr(simulation, "shortest_contact_time", lambda *args: 3.5 * real(*args))
    return monkeypatch


def test_stop_names_the_last_good_checkpoint_and_the_run_goes_on_from_it(tmp_path, fake_contact_time):
    data = stack(steps_per_contact=5.0, duration=0.01, output_interval=1e-9)
    data["output"] = {"fields": False, "checkpoint_interval": 1e-9}       # a checkpoint every step
    scene = tmp_path / "scene.toml"
    scene.write_text(dumps(data))
    out = tmp_path / "run"
    rc, _, err = run_cli(["run", str(scene), "--out", str(out), "--quiet"])
    assert rc == 3 and err.count("\n") == 1, err
    ckpt = load_checkpoint(str(out / "checkpoint.npz"))
    meta = ckpt["meta"]
    t_ckpt = meta["start_time"] + meta["step_count"] * meta["dt"]
    assert "mechanical energy rose" in err and "t_c/" in err and "t_c/1.57" in err
    assert f"{out / 'checkpoint.npz'} (t = {t_ckpt:.6g} s" in err
    assert f"--set particles.start={out / 'checkpoint.npz'}" in err and "--resume" in err
    assert meta["step_count"] >= 1 and not meta["complete"]
    with xr.open_dataset(out / "series.nc", decode_times=False) as series:      # a row every step up to the stop
        assert series.sizes["time"] == meta["step_count"] + 1
        assert float(series["time"][-1]) == pytest.approx(t_ckpt, rel=1e-9)
    assert (out / "error.txt").read_text().strip() == err.strip()

    rc, _, again = run_cli(["run", "--resume", str(out), "--quiet"])          # the same steps, the same stop
    assert rc == 3 and again.split("; likely")[0] == err.split("; likely")[0]

    fake_contact_time.undo()                          # the honest t_c: dt = t_c/50 from the checkpoint
    rc, text, err = run_cli(["run", str(scene), "--out", str(tmp_path / "fixed"), "--quiet",
                             "--set", f"particles.start={out / 'checkpoint.npz'}",
                             "--set", "simulation.steps_per_contact=50", "--set", "simulation.output_interval=0.001",
                             "--set", "output.checkpoint_interval=0.005"])
    assert rc == 0, err
    assert load_checkpoint(str(tmp_path / "fixed" / "checkpoint.npz"))["meta"]["complete"]
