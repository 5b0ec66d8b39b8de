"""`wetdem run` and its output folder (docs/reliability.md, section 3): an earlier run is refused or
replaced, a live run locks the folder, only wetdem's own stale files are removed, the scene is never the
folder's scene.toml, signals stop the run at a safe point with a resumable checkpoint, a full disk is
reported as such without losing the run, and bad input leaves no new folder."""
import errno
import os
import random
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import xarray as xr

import wetdem
from wetdem import runner
from wetdem.io.atomic import TMP_PREFIX
from wetdem.io.checkpoint import load_checkpoint
from wetdem.scene import dumps

from scenes import mtime, run_cli, small_scene

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _scene(path, data=None, **sim):
    path.write_text(dumps(data or small_scene(**sim)))
    return str(path)


def _same_outputs(ref, other):
    """series.nc and fields.nc identical (values and attributes) to those of ``ref``."""
    for name in ("series.nc", "fields.nc"):
        with xr.open_dataset(os.path.join(ref, name)) as a, xr.open_dataset(os.path.join(other, name)) as b:
            assert a.identical(b), name


def _one_line(err):
    assert err.count("\n") == 1 and "Traceback" not in err, err


# ---- 1. a folder with an earlier run -------------------------------------------------------------------
def test_earlier_run_is_refused_and_overwrite_removes_only_its_files(tmp_path):
    scene = _scene(tmp_path / "scene.toml", duration=0.004)
    out = tmp_path / "run"
    out.mkdir()
    (out / "notes.txt").write_text("mine")                  # a user's file: no run, so the folder is fine
    rc, _, err = run_cli(["run", scene, "--out", str(out), "--quiet", "--set", "particles.settle=true",
                          "--set", "particles.settle_max_time=0.002"])
    assert rc == 0, err
    assert (out / "settled.npz").exists()
    before = {n: os.stat(out / n).st_mtime_ns for n in os.listdir(out)}
    rc, _, err = run_cli(["run", scene, "--out", str(out), "--quiet"])
    _one_line(err)
    assert rc == 2 and f"--out: {out} holds an earlier wetdem run" in err and "--overwrite" in err
    assert "settled.npz" in err and "--resume" in err
    assert {n: os.stat(out / n).st_mtime_ns for n in os.listdir(out)} == before     # untouched, no error.txt
    rc, _, err = run_cli(["run", scene, "--out", str(out), "--quiet", "--overwrite"])
    assert rc == 0, err
    assert sorted(os.listdir(out)) == ["checkpoint.npz", "fields.nc", "notes.txt", "scene.toml", "series.nc"]
    assert (out / "notes.txt").read_text() == "mine"
    rc, _, err = run_cli(["run", "--resume", str(out), "--overwrite"])
    assert rc == 2 and "--overwrite" in err


def test_overwrite_removes_the_vtk_files_only(tmp_path):
    scene = _scene(tmp_path / "scene.toml", duration=0.004)
    out = tmp_path / "run"
    rc, _, err = run_cli(["run", scene, "--out", str(out), "--quiet", "--set", "output.vtk_interval=0.002"])
    assert rc == 0, err
    (out / "vtk" / "camera.pvsm").write_text("a ParaView state of the user")
    rc, _, err = run_cli(["run", scene, "--out", str(out), "--quiet", "--overwrite"])
    assert rc == 0, err
    assert os.listdir(out / "vtk") == ["camera.pvsm"]


# ---- 2. two runs into one folder -----------------------------------------------------------------------
def test_a_locked_folder_is_refused(tmp_path):
    scene = _scene(tmp_path / "scene.toml", duration=0.004)
    out = tmp_path / "run"
    out.mkdir()
    (out / f"{TMP_PREFIX}live.nc").write_text("another run's temporary file")
    lock = runner.FolderLock(str(out))
    lock.acquire()
    try:
        rc, _, err = run_cli(["run", scene, "--out", str(out), "--quiet"])
        assert (rc, err) == (2, f"wetdem: error: --out: {out} is in use by another wetdem run (pid {os.getpid()})\n")
        rc, _, err = run_cli(["run", "--resume", str(out), "--quiet"])
        assert rc == 2 and "is in use by another wetdem run" in err
        assert set(os.listdir(out)) == {".wetdem.lock", f"{TMP_PREFIX}live.nc"}   # nothing touched
    finally:
        lock.release()
    rc, _, err = run_cli(["run", scene, "--out", str(out), "--quiet"])
    assert rc == 0, err
    assert not (out / ".wetdem.lock").exists() and not (out / f"{TMP_PREFIX}live.nc").exists()


def test_a_second_run_while_the_first_writes_is_refused(tmp_path):
    """The real thing: a run in a subprocess, a second run into the same folder meanwhile."""
    scene = _scene(tmp_path / "scene.toml", duration=0.02, output_interval=0.0005)
    out = tmp_path / "run"
    first = subprocess.Popen([sys.executable, "-m", "wetdem.cli", "run", scene, "--out", str(out), "--quiet",
                              "--set", "output.checkpoint_interval=0.0005"], cwd=ROOT, stderr=subprocess.PIPE,
                             text=True)
    t0 = time.time()
    while not (out / "series.nc").exists() and first.poll() is None and time.time() - t0 < 60:
        time.sleep(0.01)
    rc, _, err = run_cli(["run", scene, "--out", str(out), "--quiet", "--overwrite"])
    running = first.poll() is None
    assert not (out / "error.txt").exists()          # the refused run wrote nothing there
    first.send_signal(signal.SIGTERM)               # the first run stops cleanly (it would go on to its end)
    assert first.wait(timeout=60) in (0, 128 + signal.SIGTERM), first.stderr.read()
    assert running and rc == 2, err
    assert err == f"wetdem: error: --out: {out} is in use by another wetdem run (pid {first.pid})\n"
    assert not (out / ".wetdem.lock").exists()


# ---- 3. temporary files ------------------------------------------------------------------------------
def test_only_wetdem_stale_temporary_files_are_removed(tmp_path):
    scene = _scene(tmp_path / "scene.toml", duration=0.004)
    out = tmp_path / "run"
    out.mkdir()
    (out / ".tmp-mine.txt").write_text("a user's file")
    (out / f"{TMP_PREFIX}stale.nc").write_text("left by a killed wetdem run")
    rc, _, err = run_cli(["run", scene, "--out", str(out), "--quiet"])
    assert rc == 0, err
    assert (out / ".tmp-mine.txt").read_text() == "a user's file"
    assert not (out / f"{TMP_PREFIX}stale.nc").exists()


# ---- 4. the scene is the folder's scene.toml ------------------------------------------------------------
def test_the_folders_own_scene_is_refused(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    text = "# my comments\n" + dumps(small_scene(duration=0.004))
    (out / "scene.toml").write_text(text)
    rc, _, err = run_cli(["run", str(out / "scene.toml"), "--out", str(out), "--quiet"])
    _one_line(err)
    assert rc == 2 and "SCENE" in err and "copy it" in err and "--resume" in err
    assert (out / "scene.toml").read_text() == text and os.listdir(out) == ["scene.toml"]


# ---- 5. signals ---------------------------------------------------------------------------------------
def _kill_self_at(monkeypatch, cls, name, call, signum):
    """Make the ``call``-th call of cls.name send ``signum`` to this process first."""
    real = getattr(cls, name)
    calls = []

    def wrapped(*args, **kwargs):
        calls.append(1)
        if len(calls) == call:
            os.kill(os.getpid(), signum)
        return real(*args, **kwargs)
    monkeypatch.setattr(cls, name, wrapped)
    return lambda: monkeypatch.setattr(cls, name, real)


@pytest.mark.parametrize("where", ["advance", "to_netcdf"])
def test_signal_in_process_checkpoints_the_step_and_resumes_to_the_same_outputs(where, tmp_path, monkeypatch):
    """SIGTERM at an arbitrary step (after the 2nd compiled chunk, no periodic checkpoint), or SIGINT inside a
    netCDF write: exit 128 + signum, one line, a checkpoint of the step reached; --resume gives the outputs of
    a run never stopped."""
    scene = _scene(tmp_path / "scene.toml", duration=0.01, output_interval=0.004)
    sets = ["--set", "output.checkpoint_interval=" + ("0" if where == "advance" else "0.002")]
    rc, _, err = run_cli(["run", scene, "--out", str(tmp_path / "ref"), "--quiet", *sets])
    assert rc == 0, err
    if where == "advance":
        undo = _kill_self_at(monkeypatch, wetdem.Simulation, "advance", 2, signal.SIGTERM)
        signum = signal.SIGTERM
    else:
        undo = _kill_self_at(monkeypatch, xr.Dataset, "to_netcdf", 2, signal.SIGINT)
        signum = signal.SIGINT
    out = tmp_path / "cut"
    rc, _, err = run_cli(["run", scene, "--out", str(out), "--quiet", *sets])
    undo()
    _one_line(err)
    assert rc == 128 + signum, err
    assert err.startswith(f"wetdem: stopped by {signal.Signals(signum).name} at t = ")
    assert err.endswith(f"; checkpoint {out}/checkpoint.npz written; wetdem run --resume {out} continues\n")
    meta = load_checkpoint(str(out / "checkpoint.npz"))["meta"]
    assert not meta["complete"] and 0 < meta["step_count"] < meta["run_steps"]
    if where == "advance":
        assert meta["step_count"] % round(0.004 / meta["dt"]) != 0      # not an output step
    assert not [n for n in os.listdir(out) if n.startswith(TMP_PREFIX)] and not (out / ".wetdem.lock").exists()
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL          # the handlers are restored
    rc, text, err = run_cli(["run", "--resume", str(out), "--quiet"])
    assert rc == 0 and "resumed" in text, err
    _same_outputs(tmp_path / "ref", out)


def test_signal_before_the_timed_run_says_there_is_no_checkpoint(tmp_path, monkeypatch):
    scene = _scene(tmp_path / "scene.toml", duration=0.004)
    _kill_self_at(monkeypatch, wetdem.Simulation, "settle", 1, signal.SIGHUP)
    out = tmp_path / "new"
    rc, _, err = run_cli(["run", scene, "--out", str(out), "--quiet", "--set", "particles.settle=true"])
    _one_line(err)
    assert rc == 128 + signal.SIGHUP and "stopped by SIGHUP before the timed run" in err
    assert "no checkpoint exists yet" in err and not out.exists()


def test_library_use_keeps_the_default_signal_behaviour():
    """Simulation.run outside `wetdem run`: Ctrl-C raises KeyboardInterrupt at once, as in any Python code.
    Python's own handler is put in place for the test: a process a shell starts in the background (``cmd &``)
    inherits SIGINT ignored, and Python then leaves it so."""
    sim = wetdem.Simulation(wetdem.load_scene(small_scene(duration=0.004, output_interval=0.001)))
    seen = []

    def observer(s):
        seen.append(s.step_count)
        if len(seen) == 2:
            os.kill(os.getpid(), signal.SIGINT)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            sim.run(observers=[observer])
    finally:
        signal.signal(signal.SIGINT, previous)
    assert len(seen) == 2


SIGNALS = [signal.SIGINT, signal.SIGTERM, signal.SIGHUP]


def _outcome(err):
    """Where a signal landed, from the one line it left."""
    for text, name in (("before the", "start-up"), ("after the run had completed", "after the end"),
                       ("written; wetdem run --resume", "timed run")):
        if text in err:
            return name
    return err


def test_signals_at_random_moments_then_resume(tmp_path):
    """SIGINT, SIGTERM, SIGHUP at random moments of a run (and then of its resumes) that writes a checkpoint
    and series.nc every 41 steps: every other try from the process start (Python's imports, the build, the
    first writes), the others at a random moment after it wrote a checkpoint (computing or writing). Each
    try ends within 30 s with 128 + signum and one line, the folder stays resumable (no temporary file, no
    lock left), and the last resume gives the outputs of a run never stopped."""
    scene = _scene(tmp_path / "scene.toml", duration=0.02, output_interval=0.0005)
    sets = ["--set", "output.checkpoint_interval=0.0005"]
    rc, _, err = run_cli(["run", scene, "--out", str(tmp_path / "ref"), "--quiet", *sets])
    assert rc == 0, err
    out = tmp_path / "stopped"
    fresh = [sys.executable, "-m", "wetdem.cli", "run", scene, "--out", str(out), "--quiet", *sets]
    again = [sys.executable, "-m", "wetdem.cli", "run", "--resume", str(out), "--quiet"]
    rng = random.Random(7)
    outcomes = []
    for attempt in range(6):
        argv = again if (out / "checkpoint.npz").exists() else fresh
        signum = SIGNALS[attempt % 3]
        before = mtime(out / "checkpoint.npz")
        proc = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        if attempt % 2:         # in the timed run: once this process has written a checkpoint, a random moment
            t0 = time.time()
            while mtime(out / "checkpoint.npz") == before and proc.poll() is None and time.time() - t0 < 60:
                time.sleep(0.005)
            time.sleep(rng.uniform(0.0, 1.0))
        else:                   # from the start: mostly in Python's start-up, the build or the first writes
            time.sleep(rng.uniform(0.1, 3.0))
        proc.send_signal(signum)
        t0 = time.time()
        try:
            _, err = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            pytest.fail(f"try {attempt}: {signal.Signals(signum).name} did not end the run within 30 s")
        if proc.returncode == 0:
            outcomes.append("finished first")
            break
        assert proc.returncode == 128 + signum, err
        _one_line(err)
        assert err.startswith(f"wetdem: stopped by {signal.Signals(signum).name}"), err
        outcomes.append(f"{_outcome(err)} ({time.time() - t0:.2f} s)")
        if (out / "checkpoint.npz").exists():
            assert "--resume" in err
            load_checkpoint(str(out / "checkpoint.npz"))
        if out.exists():
            assert not [n for n in os.listdir(out) if n.startswith(TMP_PREFIX) or n == ".wetdem.lock"]
    print("signals:", outcomes)
    res = subprocess.run(again if (out / "checkpoint.npz").exists() else fresh, cwd=ROOT, capture_output=True,
                         text=True)
    assert res.returncode == 0, res.stderr
    assert sum("timed run" in o for o in outcomes) >= 2, outcomes
    _same_outputs(tmp_path / "ref", out)


# ---- 6. full disk ----------------------------------------------------------------------------------------
def _disk_fills(monkeypatch):
    """A list; once something is appended to it, shutil.disk_usage reports 1 kB free."""
    full = []
    real = shutil.disk_usage

    def usage(path):
        found = real(path)
        return found._replace(free=1000) if full else found
    monkeypatch.setattr(shutil, "disk_usage", usage)
    return full


@pytest.mark.parametrize("target,error", [("series", PermissionError(errno.EACCES, "Permission denied")),
                                          ("fields", RuntimeError("NetCDF: HDF error"))])
def test_full_disk_in_a_netcdf_write_is_named_and_the_run_is_kept(target, error, tmp_path, monkeypatch):
    """No periodic checkpoint: the netCDF write at the end fails on a full disk (as netCDF4 reports it). The
    message says "No space left on device" and promises --resume, the end checkpoint is there, and the
    resume just writes the outputs, identical to a run with room."""
    scene = _scene(tmp_path / "scene.toml", duration=0.006)
    sets = ["--set", "output.checkpoint_interval=0"]
    rc, _, err = run_cli(["run", scene, "--out", str(tmp_path / "ref"), "--quiet", *sets])
    assert rc == 0, err
    full = _disk_fills(monkeypatch)
    real = xr.Dataset.to_netcdf

    def to_netcdf(ds, path, *args, **kwargs):
        if ("fields" in ds.attrs["title"]) == (target == "fields"):
            full.append(1)
            raise error
        return real(ds, path, *args, **kwargs)
    monkeypatch.setattr(xr.Dataset, "to_netcdf", to_netcdf)
    out = tmp_path / "full"
    rc, _, err = run_cli(["run", scene, "--out", str(out), "--quiet", *sets])
    _one_line(err)
    assert rc == 4
    assert f"cannot write {out}/{target}.nc: No space left on device" in err
    assert f"wetdem run --resume {out} continues" in err
    meta = load_checkpoint(str(out / "checkpoint.npz"))["meta"]
    assert meta["step_count"] == meta["run_start_step"] + meta["run_steps"] and not meta["complete"]
    assert not [n for n in os.listdir(out) if n.startswith(TMP_PREFIX)]
    monkeypatch.undo()
    rc, text, err = run_cli(["run", "--resume", str(out), "--quiet"])
    assert rc == 0 and "resumed" in text, err
    _same_outputs(tmp_path / "ref", out)
    assert load_checkpoint(str(out / "checkpoint.npz"))["meta"]["complete"]


def test_full_disk_before_any_checkpoint_promises_no_resume(tmp_path, monkeypatch):
    """The first checkpoint (at the end, checkpoint_interval = 0) fails: the message says none was written."""
    scene = _scene(tmp_path / "scene.toml", duration=0.004)

    def savez(fh, **arrays):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(np, "savez", savez)
    out = tmp_path / "run"
    rc, _, err = run_cli(["run", scene, "--out", str(out), "--quiet", "--set", "output.checkpoint_interval=0"])
    _one_line(err)
    assert rc == 4 and "checkpoint.npz: No space left on device" in err
    assert "no checkpoint was written" in err and "--resume" not in err


# ---- 7. bad input leaves no folder ------------------------------------------------------------------------
def test_a_scene_refused_while_it_is_built_leaves_no_new_folder(tmp_path):
    data = small_scene()
    del data["geometry"]
    data["particles"] = {"count": 20, "radius_min": 1e-3, "radius_max": 1.2e-3}
    scene = _scene(tmp_path / "scene.toml", data)
    out = tmp_path / "new" / "run"
    rc, _, err = run_cli(["run", scene, "--out", str(out), "--quiet"])
    _one_line(err)
    assert rc == 2 and "particles.region" in err
    assert not (tmp_path / "new").exists()
