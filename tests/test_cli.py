"""`wetdem run` end to end: outputs exist, are readable, and the series matches the run."""
import os
import subprocess
import sys

import numpy as np
import xarray as xr

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_run_writes_series_scene_and_checkpoint(tmp_path):
    out = tmp_path / "run"
    res = subprocess.run([sys.executable, "-m", "wetdem.cli", "run", os.path.join(ROOT, "models", "box-settle.toml"),
                          "--out", str(out), "--set", "particles.count=300", "--set", "simulation.duration=0.01",
                          "--quiet"], capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    for name in ("series.nc", "scene.toml", "checkpoint.npz"):
        assert (out / name).exists()
    with xr.open_dataset(out / "series.nc", decode_times=False) as ds:     # time as seconds, not datetime64
        for name in ("liquid_film", "liquid_bridge", "liquid_total", "n_contacts", "kinetic_energy"):
            assert name in ds and "units" in ds[name].attrs
        assert ds["time"].attrs["units"] == "seconds since 1970-01-01 00:00:00"
        assert np.isclose(float(ds["time"][-1]), 0.01, rtol=1e-3)
        assert ds["kinetic_energy"].values[-1] > 0      # particles are falling
        assert "particles" in ds.attrs["scene"]
    state = np.load(out / "checkpoint.npz")
    assert state["positions"].shape == (300, 3)
    res = subprocess.run([sys.executable, "-m", "wetdem.cli", "inspect", str(out / "series.nc")],
                         capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0 and "kinetic_energy [J]" in res.stdout


def test_restart_from_saved_state_keeps_contacts(tmp_path):
    """A saved state is a valid start: positions, velocities and touching pairs come back."""
    import wetdem
    from wetdem.io.state_file import save_state
    scene = wetdem.load_scene(os.path.join(ROOT, "models", "box-settle.toml"),
                              {"particles.count": 300, "simulation.progress": False})
    sim = wetdem.Simulation(scene)
    sim.advance(4000)
    path = tmp_path / "state.npz"
    save_state(str(path), sim)
    again = wetdem.Simulation(wetdem.load_scene(os.path.join(ROOT, "models", "box-settle.toml"),
                                                {"particles.start": str(path), "simulation.progress": False}))
    assert np.array_equal(again.particles.positions, sim.particles.positions)
    assert again.time == sim.time
    pa, xa = sim.contact_pairs()
    pb, xb = again.contact_pairs()
    key = lambda pairs, xi: {tuple(sorted(p)): tuple(x if p[0] < p[1] else -x) for p, x in zip(pairs, xi)}  # noqa
    assert key(pa, xa) == key(pb, xb)


def test_bench_refuses_unknown_scenes_and_peers():
    """`wetdem bench` names the unknown scene or peer code and the known ones (exit 2, before any run)."""
    for option, value, known in (("--liquid", "none,wet", "migration-liggghts"), ("--peers", "lammps", "yade")):
        res = subprocess.run([sys.executable, "-m", "wetdem.cli", "bench", "--sizes", "5000", option, value],
                             capture_output=True, text=True, cwd=ROOT)
        assert res.returncode == 2
        assert option in res.stderr and value.split(",")[-1] in res.stderr and known in res.stderr
        assert "internal error" not in res.stderr
