"""Reliability (docs/reliability.md): bad input refused cleanly, restarts bit for bit, kill -9 at any
moment leaves a loadable checkpoint and readable outputs, write faults, escapes reported."""
import errno
import io
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np
import pytest
import xarray as xr
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import wetdem
from wetdem.io.atomic import TMP_PREFIX
from wetdem.io.checkpoint import load_checkpoint, save_checkpoint
from wetdem.scene import SCHEMA, Table, TableList
from wetdem.scene import dumps

from scenes import mtime, run_cli, small_scene, stopping_after_checkpoints

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODELS = os.path.join(ROOT, "models")


# ---- helpers ----------------------------------------------------------------------------------------
def engine_arrays(sim):
    """Every mutable engine array (stored order) and the time, for bit comparisons."""
    out = {"time": np.array(sim.time), "counters": sim.counters.copy()}
    for group, tup in (("P", sim.P), ("F", sim.F), ("walls", sim.walls), ("liquid", sim.liquid)):
        if tup is not None:
            for name in tup._fields:
                out[f"{group}.{name}"] = np.array(getattr(tup, name))
    m = sim.NL.start[-1]
    for name in sim.NL._fields:
        a = getattr(sim.NL, name)
        out[f"NL.{name}"] = np.array(a if name in ("start", "rev_start") else a[:m])
    return out


def assert_same_bits(a, b):
    assert a.keys() == b.keys()
    bad = [k for k in a if a[k].shape != b[k].shape or a[k].tobytes() != b[k].tobytes()]
    assert not bad, f"arrays differ: {bad}"


# ---- checkpoint and restart: the same bits ----------------------------------------------------------
RESTART_CASES = {
    "wet-box-walls": (lambda: wetdem.load_scene(os.path.join(MODELS, "box-wet.toml"),
                                               {"particles.count": 400, "simulation.progress": False}), 1),
    "dry-periodic-2-threads": (lambda: wetdem.load_scene(
        {"simulation": {"progress": False, "gravity": [0.0, 0.0, -9.81], "sort_interval": 3},
         "geometry": {"kind": "box", "lower": [0, 0, 0], "upper": [0.02, 0.02, 0.04], "periodic": [True, True, False]},
         "particles": {"count": 300, "radius_min": 0.9e-3, "radius_max": 1.2e-3}}), 2),
    "wet-sector-rough-walls": (lambda: wetdem.load_scene(os.path.join(MODELS, "split-bottom-mini.toml"),
                                                         {"particles.count": 300, "simulation.progress": False,
                                                          "particles.settle_max_time": 0.03}), 1),
}


@pytest.mark.parametrize("case", list(RESTART_CASES))
def test_restart_gives_identical_bits(case, tmp_path):
    """N + M steps in one go == N steps, checkpoint, a new Simulation from it, M steps (every array:
    particles in stored order, springs, bridges, films, walls, forces, neighbour list, counters, time)."""
    make, threads = RESTART_CASES[case]
    scene = make()
    n_steps, m_steps = 2500, 3000
    a = wetdem.Simulation(scene, threads=threads)
    a.advance(n_steps)
    path = str(tmp_path / "ck.npz")
    save_checkpoint(path, a)
    a.advance(m_steps)
    b = wetdem.Simulation(scene, threads=threads, restart=path)
    b.advance(m_steps)
    assert a.neighbor_builds > 10            # neighbour rebuilds (and re-sorts) happened on both sides of the cut
    assert_same_bits(engine_arrays(a), engine_arrays(b))
    assert a.liquid_balance() == b.liquid_balance()


def test_restart_after_the_pair_arrays_grew(tmp_path):
    """A checkpoint of a wet run whose pair arrays grew past their first capacity resumes with every array
    indexed by pair at that capacity, the force pass's per-pair scratch (Liquid.pending) included, and goes
    on to the same bits."""
    scene = RESTART_CASES["wet-box-walls"][0]()
    a = wetdem.Simulation(scene)
    a.advance(500)
    a._grow(2 * len(a.NL.j))
    path = str(tmp_path / "ck.npz")
    save_checkpoint(path, a)
    b = wetdem.Simulation(scene, restart=path)
    assert len(b.NL.j) == len(a.NL.j) > 8 * len(a.P.radius) + 64
    assert len(b.liquid.pending) == len(b.NL.j) == len(b.NS.j)
    a.advance(500)
    b.advance(500)
    assert_same_bits(engine_arrays(a), engine_arrays(b))


def test_checkpoint_holds_no_scratch_and_resumes_without_it(tmp_path):
    """The pair loop's blocks are scratch of one force pass: a checkpoint leaves them out, and one written
    without them (by a version before them) resumes to the same bits."""
    scene = wetdem.load_scene(small_scene())
    a = wetdem.Simulation(scene)
    a.advance(300)
    path = str(tmp_path / "ck.npz")
    save_checkpoint(path, a)
    with np.load(path) as ck:
        assert not any(key.startswith(("raw.F.block",)) for key in ck.files)
        assert "raw.F.force" in ck.files
    b = wetdem.Simulation(scene, restart=path)
    a.advance(200)
    b.advance(200)
    assert_same_bits(engine_arrays(a), engine_arrays(b))


def test_checkpoint_is_also_a_start_state(tmp_path):
    """A checkpoint keeps the saved-state keys, so particles.start accepts it."""
    scene = wetdem.load_scene(small_scene())
    sim = wetdem.Simulation(scene)
    sim.advance(500)
    path = str(tmp_path / "ck.npz")
    save_checkpoint(path, sim)
    again = wetdem.Simulation(wetdem.load_scene(small_scene(), {"particles.start": path}))
    assert np.array_equal(again.particles.positions, sim.particles.positions)
    assert np.array_equal(again.particles.film_volumes, sim.particles.film_volumes)


def test_corrupt_checkpoint_is_refused_in_one_line(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "checkpoint.npz").write_bytes(b"PK\x03\x04 truncated")
    rc, _, err = run_cli(["run", "--resume", str(out)])
    assert rc == 2 and err.count("\n") == 1 and "--resume" in err and "unreadable" in err


# ---- wetdem run --resume after kill -9 ----------------------------------------------------------------
def _write_scene(path, **sim):
    path.write_text(dumps(small_scene(**sim)))
    return str(path)


def _run_args(scene, out, *extra):
    return [sys.executable, "-m", "wetdem.cli", "run", scene, "--out", str(out), "--quiet", *extra]


def _check_readable(folder):
    """Whatever a killed run left: a loadable checkpoint, netCDF files that open and read."""
    ck = os.path.join(folder, "checkpoint.npz")
    if os.path.exists(ck):
        load_checkpoint(ck)
    for name in os.listdir(folder):
        if name.endswith(".nc") and not name.startswith(TMP_PREFIX):
            with xr.open_dataset(os.path.join(folder, name)) as ds:
                ds.load()


def _same_outputs(ref, other):
    for name in ("series.nc", "fields.nc"):
        with xr.open_dataset(os.path.join(ref, name)) as a, xr.open_dataset(os.path.join(other, name)) as b:
            assert a.identical(b), name
    a, b = np.load(os.path.join(ref, "checkpoint.npz")), np.load(os.path.join(other, "checkpoint.npz"))
    for key in a.files:
        if key != "meta":
            assert a[key].tobytes() == b[key].tobytes(), key


def test_kill9_at_random_moments_then_resume(tmp_path):
    """kill -9 a run (and then its resumes) at random moments while it writes a checkpoint and series.nc
    every 40 steps: each time the checkpoint loads and every .nc reads; --resume then finishes the run
    with the same outputs as a run that was never killed."""
    scene = _write_scene(tmp_path / "scene.toml", duration=0.03, output_interval=0.0005)
    extra = ["--set", "output.checkpoint_interval=0.0005"]
    ref = tmp_path / "ref"
    subprocess.run(_run_args(scene, ref, *extra), check=True, cwd=ROOT, capture_output=True)
    out = tmp_path / "killed"
    rng = random.Random(11)
    kills, mid_write = 0, 0
    argv = _run_args(scene, out, *extra)
    for attempt in range(4):
        before = mtime(out / "checkpoint.npz")
        proc = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        t0 = time.time()
        while mtime(out / "checkpoint.npz") == before and proc.poll() is None and time.time() - t0 < 120:
            time.sleep(0.01)     # until this process has written a checkpoint, then a random moment
        time.sleep(rng.uniform(0.0, 0.6))
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
            kills += 1
        proc.wait()
        mid_write += any(n.startswith(TMP_PREFIX) for n in os.listdir(out))
        _check_readable(out)
        argv = [sys.executable, "-m", "wetdem.cli", "run", "--resume", str(out), "--quiet"]
    res = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert kills >= 1
    _same_outputs(ref, out)
    assert not [n for n in os.listdir(out) if n.startswith(TMP_PREFIX)]
    res = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True)     # a complete run: nothing to do
    assert res.returncode == 0 and "complete" in res.stdout


def test_resume_in_process_matches_uninterrupted(tmp_path):
    """An interrupted run (stopped by an error after its second checkpoint) resumes to the same outputs."""
    scene = _write_scene(tmp_path / "scene.toml", duration=0.01)
    sets = ["--set", "output.checkpoint_interval=0.002"]
    rc, _, err = run_cli(["run", scene, "--out", str(tmp_path / "ref"), "--quiet", *sets])
    assert rc == 0, err
    out = tmp_path / "cut"
    with stopping_after_checkpoints(2):
        rc, _, err = run_cli(["run", scene, "--out", str(out), "--quiet", *sets])
    assert rc == 130 and "--resume" in err
    assert not (out / "fields.nc").exists()
    rc, outtext, err = run_cli(["run", "--resume", str(out), "--quiet"])
    assert rc == 0, err
    assert "resumed" in outtext and not (out / "error.txt").exists()
    _same_outputs(tmp_path / "ref", out)


# ---- write faults ----------------------------------------------------------------------------------
def test_full_disk_during_a_checkpoint_keeps_the_previous_one(tmp_path, monkeypatch):
    scene = _write_scene(tmp_path / "scene.toml", duration=0.01)
    real = np.savez
    calls = []

    def savez(fh, **arrays):
        calls.append(1)
        if len(calls) == 3:
            fh.write(b"half a file")
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(fh, **arrays)
    monkeypatch.setattr(np, "savez", savez)
    out = tmp_path / "run"
    rc, _, err = run_cli(["run", scene, "--out", str(out), "--quiet", "--set", "output.checkpoint_interval=0.002"])
    assert rc == 4
    assert err.count("\n") == 1 and "checkpoint.npz" in err and "No space left" in err
    assert "Traceback" not in err
    ck = load_checkpoint(str(out / "checkpoint.npz"))           # the second checkpoint (the first after t = 0)
    assert ck["meta"]["step_count"] > 0 and not ck["meta"]["complete"]
    assert not [n for n in os.listdir(out) if n.startswith(TMP_PREFIX)]
    assert (out / "error.txt").read_text().strip() == err.strip()
    monkeypatch.setattr(np, "savez", real)
    rc, _, err = run_cli(["run", "--resume", str(out), "--quiet"])
    assert rc == 0, err
    assert load_checkpoint(str(out / "checkpoint.npz"))["meta"]["complete"]


def test_no_room_is_refused_before_the_work(tmp_path, monkeypatch):
    scene = _write_scene(tmp_path / "scene.toml")
    from wetdem import runner
    monkeypatch.setattr(runner, "_free_bytes", lambda folder: 200_000)
    out = tmp_path / "full"
    rc, _, err = run_cli(["run", scene, "--out", str(out), "--quiet"])
    assert rc == 2 and "--out" in err and "MB free" in err
    assert not out.exists()                     # refused before the work: no folder is created


def test_bad_input_creates_no_folder(tmp_path):
    rc, _, err = run_cli(["run", _write_scene(tmp_path / "scene.toml"), "--out", str(tmp_path / "new"),
                          "--set", "material.density=-1"])
    assert rc == 2 and "material.density" in err and not (tmp_path / "new").exists()


def test_read_only_folder_is_refused(tmp_path):
    scene = _write_scene(tmp_path / "scene.toml")
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if os.access(locked, os.W_OK):
            pytest.skip("running as a user that may write anywhere")
        rc, _, err = run_cli(["run", scene, "--out", str(locked / "sub"), "--quiet"])
        assert rc == 2 and "cannot write there" in err and err.count("\n") == 1
    finally:
        locked.chmod(0o700)


def test_unwritable_folder_as_root_is_refused(tmp_path):
    """A file where the folder should be (works also as root)."""
    scene = _write_scene(tmp_path / "scene.toml")
    (tmp_path / "afile").write_text("x")
    rc, _, err = run_cli(["run", scene, "--out", str(tmp_path / "afile"), "--quiet"])
    assert rc == 2 and "--out" in err
    rc, _, err = run_cli(["run", scene, "--out", str(tmp_path / "afile" / "sub"), "--quiet"])
    assert rc == 2 and "--out" in err and "cannot write there" in err


# ---- escapes, overlaps -------------------------------------------------------------------------------
def test_escaped_particle_is_reported_with_its_liquid():
    """A particle thrown out of the open top of the cell is kept, reported once, its liquid counted."""
    from wetdem.guard import Guard
    from wetdem.io.series import SeriesRecorder
    scene = wetdem.load_scene({
        "simulation": {"progress": False, "duration": 0.05, "output_interval": 0.002},
        "liquid": {"mode": "migration", "film_volume": 1e-11, "max_bridge_volume": 4e-11},
        "particles": {"count": 60, "radius_min": 1e-3, "radius_max": 1.2e-3},
        "geometry": dict(CELL, height=0.01)})
    sim = wetdem.Simulation(scene)
    free = np.flatnonzero(sim.particles.carriers < 0)
    k = free[np.argmax(sim.particles.positions[free, 2])]
    vel = sim.particles.velocities
    vel[k] = [0.0, 0.0, 2.0]
    sim.particles.velocities = vel
    stream = io.StringIO()
    series = SeriesRecorder(Guard(sim, stream=stream))
    sim.run(observers=[series])
    ds = series.dataset()
    assert int(ds["n_outside"].max()) == 1 and len(sim.particles) == len(sim.particles.radii)
    assert stream.getvalue().count("left the domain") == 1 and f"ids {k}" in stream.getvalue()
    last = int(np.argmax(ds["n_outside"].values))
    assert float(ds["liquid_outside"][last]) == pytest.approx(sim.particles.film_volumes[k], rel=1e-12)
    total = ds["liquid_total"].values
    assert np.all(np.abs(total - total[0]) <= 1e-12 * total[0])    # its liquid stays in the balance


def test_excessive_overlap_stops_the_run(tmp_path):
    """Two particles thrown at each other at 6 m/s overlap by more than half a radius during the run (placed
    overlapping, they are refused before it: tests/test_validation.py)."""
    data = small_scene(output_interval=2e-5, duration=0.001)
    data["particles"] = {"positions": [[0.01, 0.01, 0.01], [0.0125, 0.01, 0.01]], "radii": [1e-3, 1e-3],
                         "velocities": [[3.0, 0.0, 0.0], [-3.0, 0.0, 0.0]]}
    scene = tmp_path / "scene.toml"
    scene.write_text(dumps(data))
    rc, _, err = run_cli(["run", str(scene), "--out", str(tmp_path / "run"), "--quiet"])
    assert rc == 3 and "simulation.max_overlap" in err and err.count("\n") == 1, err
    rc, _, err = run_cli(["run", str(scene), "--out", str(tmp_path / "run2"), "--quiet",
                          "--set", "simulation.max_overlap=0"])
    assert rc == 0, err


# ---- bad input ----------------------------------------------------------------------------------------
def _bad_values(spec):
    """Values that a key of this kind must refuse."""
    common = [{"nested": 1}]
    kind = spec.kind
    if kind == "float":
        out = ["abc", True, [1.0], float("nan"), float("inf"), -float("inf")]
        if spec.positive:
            out += [0.0, -1e-3]
        if spec.low is not None:
            out.append(spec.low - 1.0 - abs(spec.low))
        if spec.high is not None:
            out.append(spec.high + 1.0 + abs(spec.high))
        if spec.auto:
            out.append("automatic")
    elif kind == "int":
        out = [1.5, "x", True]
        if spec.low is not None:
            out.append(int(spec.low) - 1)
        if spec.high is not None:
            out.append(int(spec.high) + 1)
    elif kind == "bool":
        out = [1, "true", 0.0]
        if spec.auto:
            out.append("autox")
    elif kind in ("str", "path"):
        out = [1, True, [1]]
    elif kind == "choice":
        out = ["no-such-choice", 1, [next(iter(spec.choices))]]
    elif kind == "vec3":
        out = [[1.0, 2.0], "x", [1.0, "a", 2.0], [float("nan"), 0.0, 0.0], 1.0]
    elif kind == "bools3":
        out = [[True], [1, 0, 0], "x"]
    elif kind == "floats":
        out = [[], "x", ["a"], [float("nan")]]
    elif kind == "ints":
        out = ["x", 3, [1.5], ["a"], [True]]
        if spec.low is not None:
            out.append([int(spec.low) - 1])
    elif kind == "vec3s":
        out = [[], "x", [[1.0, 2.0]], [["a", 0.0, 0.0]]]
    elif kind == "strs":
        out = [1, [1]]
    else:
        raise AssertionError(kind)
    return out + common


def _key_paths(table, prefix=""):
    """(printed path, path into the dict, Key) for every key of the schema."""
    for name, spec in table.keys.items():
        path = f"{prefix}.{name}" if prefix else name
        if isinstance(spec, Table):
            yield from _key_paths(spec, path)
        elif isinstance(spec, TableList):
            for sub, subspec in spec.table.keys.items():
                yield f"{path}[0].{sub}", (path, 0, sub), subspec
        else:
            yield path, tuple(path.split(".")), spec


KEYS = list(_key_paths(SCHEMA))
TABLES = ["", "simulation", "contact", "liquid", "material", "particles", "geometry", "output", "fields"]


def _base_scene():
    data = small_scene()
    data["walls"] = [{"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}]
    return data


def _apply(data, where, value):
    if len(where) == 3 and isinstance(where[1], int):            # an element of [[species]] / [[walls]]
        table, _, sub = where
        item = {"type": "plane"} if table == "walls" else {"name": "other"}
        if sub in item and table == "walls":
            item = {}
        item[sub] = value
        data[table] = [item]
        return
    node = data
    for part in where[:-1]:
        node = node.setdefault(part, {})
    node[where[-1]] = value


mutation = st.one_of(
    st.sampled_from(KEYS).flatmap(lambda k: st.tuples(st.just("value"), st.just(k), st.sampled_from(_bad_values(k[2])))),
    st.tuples(st.just("unknown"), st.sampled_from(TABLES),
              st.from_regex(r"\A[a-z][a-z_]{2,14}\Z", fullmatch=True)),
)


def _refused_cleanly(data, expected_key, tmp):
    scene = os.path.join(tmp, "scene.toml")
    with open(scene, "w") as fh:
        fh.write(dumps(data))
    out = os.path.join(tmp, "out")
    os.mkdir(out)                       # an existing folder gets error.txt (a new one is not even created)
    rc, stdout, err = run_cli(["run", scene, "--out", out, "--quiet"])
    assert rc == 2, (rc, err)
    assert err.startswith("wetdem: error: ") and err.count("\n") == 1, err
    assert expected_key in err, (expected_key, err)
    assert "Traceback" not in err and stdout == ""
    assert set(os.listdir(out)) == {"error.txt"}, os.listdir(out)
    with open(os.path.join(out, "error.txt")) as fh:
        assert fh.read() == err
    return err


@settings(max_examples=150, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutation)
def test_malformed_scenes_are_refused_cleanly(m):
    """Any one key of the schema given a value of the wrong type, unit range or kind, or an unknown key in
    any table: exit status 2, one line naming the key (and the value), nothing in the output folder but
    error.txt."""
    data = _base_scene()
    if m[0] == "value":
        (printed, where, _), value = m[1], m[2]
        _apply(data, where, value)
        expected = printed
    else:
        table, name = m[1], m[2]
        valid = SCHEMA.keys if not table else SCHEMA.keys[table].keys
        if name in valid:
            return
        (data if not table else data.setdefault(table, {}))[name] = 1.0
        expected = f"{table}.{name}" if table else name
    tmp = tempfile.mkdtemp()
    try:
        err = _refused_cleanly(data, expected, tmp)
        if m[0] == "unknown":
            assert "unknown key" in err
    finally:
        shutil.rmtree(tmp)


CELL = {"kind": "split-bottom", "inner_radius": 0.008, "outer_radius": 0.055, "split_radius": 0.0425,
        "height": 0.02, "sector_deg": 45.0, "rotation_rpm": 1.0}
FILL = {"count": 50, "radius_min": 1e-3, "radius_max": 1.2e-3}
SIM = {"progress": False, "duration": 0.01}
ONE = {"positions": [[0.01, 0.01, 0.01]], "radii": [1e-3]}
CONSISTENCY = [
    # (name, tables that replace those of the base scene, key the message must name, text it must hold)
    ("R_i >= R_s", {"geometry": dict(CELL, inner_radius=0.05), "particles": FILL}, "geometry.split_radius",
     "inner_radius"),
    ("R_s >= R_o", {"geometry": dict(CELL, split_radius=0.06), "particles": FILL}, "geometry.split_radius",
     "outer_radius"),
    ("sector not a divisor", {"geometry": dict(CELL, sector_deg=50.0), "particles": FILL}, "geometry.sector_deg",
     "360"),
    ("two rotation rates", {"geometry": dict(CELL, rotation_rate=0.1), "particles": FILL}, "geometry.rotation_rate",
     "exactly one"),
    ("no V_max in migration", {"liquid": {"mode": "migration", "film_volume": 1e-11}}, "liquid.max_bridge_volume",
     "> 0"),
    ("V_max = 0", {"liquid": {"mode": "migration", "film_volume": 1e-11, "max_bridge_volume": 0.0}},
     "liquid.max_bridge_volume", "> 0"),
    ("theta = 90", {"liquid": {"mode": "fixed", "bridge_volume": 1e-11, "contact_angle_deg": 90.0}},
     "liquid.contact_angle_deg", "<= 89.999"),
    ("theta < 0", {"liquid": {"mode": "fixed", "bridge_volume": 1e-11, "contact_angle_deg": -5.0}},
     "liquid.contact_angle_deg", ">= 0"),
    ("film and water content", {"liquid": {"mode": "migration", "film_volume": 1e-11, "water_content": 0.01,
                                           "max_bridge_volume": 4e-11}}, "liquid.water_content", "not both"),
    ("fixed without volume", {"liquid": {"mode": "fixed"}}, "liquid.bridge_volume", "fixed mode"),
    ("dt above stability", {"simulation": dict(SIM, dt=1e-3)}, "simulation.dt", "t_c/5"),
    ("dt absurd", {"simulation": dict(SIM, dt=1e5)}, "simulation.dt", "absurdly"),
    ("box upper <= lower", {"geometry": {"kind": "box", "lower": [0.0, 0.0, 0.0], "upper": [0.02, 0.0, 0.03]}},
     "geometry.upper[1]", "lower"),
    ("periodic without box", {"geometry": {"kind": "none", "periodic": [True, False, False]}}, "geometry.periodic",
     "box"),
    ("radius_min > radius_max", {"particles": {"count": 10, "radius_min": 2e-3, "radius_max": 1e-3}},
     "particles.radius_min", "radius_max"),
    ("radii count", {"particles": dict(ONE, radii=[1e-3, 1e-3])}, "particles.radii", "one entry per position"),
    ("positions and count", {"particles": dict(ONE, count=3)}, "particles", "either"),
    ("missing start file", {"particles": {"start": "no-such-state.npz"}}, "particles.start", "not found"),
    ("unknown species", {"particles": dict(ONE, species="sand")}, "particles.species", "unknown species"),
    ("duplicate species", {"species": [{"name": "a"}, {"name": "a"}]}, "species", "unique"),
    ("negative checkpoint interval", {"output": {"checkpoint_interval": -1.0}}, "output.checkpoint_interval",
     ">= 0"),
    ("negative overlap limit", {"simulation": dict(SIM, max_overlap=-0.1)}, "simulation.max_overlap", ">= 0"),
    ("negative energy growth limit", {"simulation": dict(SIM, max_energy_growth=-0.1)},
     "simulation.max_energy_growth", ">= 0"),
    ("misspelt key", {"simulation": dict(SIM, duraton=1.0)}, "simulation.duraton", "did you mean 'duration'"),
    ("misspelt table", {"liquids": {"mode": "fixed"}}, "liquids", "did you mean 'liquid'"),
]


@pytest.mark.parametrize("name,tables,key,text", CONSISTENCY, ids=[c[0] for c in CONSISTENCY])
def test_inconsistent_scenes_are_refused_cleanly(name, tables, key, text, tmp_path):
    data = dict(small_scene(), **tables)
    err = _refused_cleanly(data, key, str(tmp_path))
    assert text in err, err


def test_bad_command_lines_in_a_subprocess(tmp_path):
    """The real command: one line on stderr, status 2, no traceback."""
    scene = _write_scene(tmp_path / "scene.toml")
    cases = [
        (["run", scene, "--out", str(tmp_path / "a"), "--set", "liquid.contact_angle_deg=95"], "liquid.contact_angle_deg"),
        (["run", scene, "--out", str(tmp_path / "b"), "--set", "nonsense"], "nonsense"),
        (["run", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "c")], "scene"),
        (["run", scene], "--out"),
        (["run", "--resume", str(tmp_path / "nowhere")], "--resume"),
        (["run", scene, "--resume", str(tmp_path)], "SCENE"),
    ]
    for argv, key in cases:
        res = subprocess.run([sys.executable, "-m", "wetdem.cli", *argv, "--quiet"], capture_output=True, text=True,
                             cwd=ROOT)
        assert res.returncode == 2, (argv, res.stderr)
        assert res.stderr.count("\n") == 1 and key in res.stderr and "Traceback" not in res.stderr, res.stderr


# ---- long run (short version) -------------------------------------------------------------------------
@pytest.mark.slow
def test_long_wet_sheared_run_keeps_liquid_and_particles(tmp_path):
    """studies/reliability/long_run.py with 10⁵ steps (the study runs 10⁶): liquid total within 1e-12
    relative, no particle lost, none outside."""
    res = subprocess.run([sys.executable, os.path.join(ROOT, "studies", "reliability", "long_run.py"),
                          "--steps", "100000", "--out", str(tmp_path)], capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0, res.stdout + res.stderr
    summary = json.loads((tmp_path / "long_run_100000.json").read_text())
    assert summary["max_relative_deviation"] <= 1e-12
    assert summary["particle_count_min"] == summary["particles"] and summary["max_outside"] == 0
