"""``wetdem run`` and ``wetdem run --resume DIR``: a run that survives being killed.

Order of work (docs/reliability.md):
1. the scene is validated (every key, and the optional libraries its outputs need; nothing is written
   before it passes); a scene file that is DIR's own scene.toml is refused;
2. DIR is probed without creating it: it (or, when it does not exist, its nearest existing parent) is
   writable and has enough free space for the checkpoints and outputs of this many particles (a clear
   error now, not after hours of work). An existing DIR is locked (DIR/.wetdem.lock, an exclusive flock
   held to the end) and refused when it holds an earlier run, unless ``--overwrite``;
3. the Simulation is built (dt against the stability bound, the cell against the neighbour cells;
   generation and settling); only then is a new DIR created and locked, and with ``--overwrite`` the
   earlier run's files removed (those a run makes, nothing else); stale temporary files are removed
   under the lock;
4. DIR/scene.toml and DIR/settled.npz are written; the run writes DIR/checkpoint.npz (and DIR/series.nc
   so far) at its start and every ``output.checkpoint_interval``; at its end the checkpoint with the
   recorders first, then series.nc and fields.nc, then the final checkpoint marked complete (a resume
   of a folder whose outputs failed just writes them). Every file goes through a temporary file and a
   rename.
On any error the one-line message also goes to DIR/error.txt when DIR exists (not when DIR was refused
as another run's; removed again by the next good run); bad input leaves no new folder. A run stopped by
a check (SimulationError, exit status 3) keeps series.nc up to the stop and the last checkpoint, which
passed every check; the message names it, its time and the likely causes. A run stopped by SIGINT, SIGTERM or SIGHUP
(wetdem.interrupt) checkpoints the step it reached and exits with 128 + the signal number.

``--resume DIR`` rebuilds the Simulation from the checkpoint (bit for bit, wetdem.io.checkpoint), restores
the recorders (series rows, field accumulators, VTK index) and runs the remaining steps: the outputs are
those of a run that was never interrupted.
"""
import copy
import errno
import fcntl
import io
import os
import shutil
import tempfile

import numpy as np

from .errors import OutFolderError, SceneError, SimulationError
from .interrupt import Interrupted, signal_name, stopping

ERROR_FILE = "error.txt"
LOCK_FILE = ".wetdem.lock"
PROBE = ".wetdem-write-test-"
RUN_FILES = ("fields.nc", "fields_windows.nc", "series.nc", "scene.toml", "checkpoint.npz", "settled.npz")   # and vtk/
VTK_FOLDER = "vtk"
BYTES_PER_PARTICLE = 6000          # checkpoint + its temporary copy + settled.npz, about (measured ~1.5 kB each)
SPARE_BYTES = 2 ** 20


def write_error_report(folder, message):
    """Best effort: DIR/error.txt with the one-line message, when DIR exists (bad input found before the
    folder was created leaves no folder at all) and can be written."""
    if not folder or not os.path.isdir(folder):
        return
    try:
        from .io.atomic import write_text
        write_text(os.path.join(folder, ERROR_FILE), message + "\n")
    except OSError:
        pass


def resume_hint(folder):
    """How to go on after the run in ``folder`` ended early: ``--resume`` when it holds a checkpoint,
    else that none was written."""
    path = os.path.join(folder or "", "checkpoint.npz")
    if folder and os.path.isfile(path):
        return f"wetdem run --resume {folder} continues from {path}"
    return "no checkpoint was written, so the run must start again"


def _free_bytes(folder):
    return shutil.disk_usage(folder).free


def _nearest_existing(path):
    """``path`` or its nearest existing parent."""
    path = os.path.abspath(path)
    while not os.path.exists(path):
        path = os.path.dirname(path)
    return path


def probe_out(folder, need_bytes=0):
    """Prove before any work that the output folder can be written and has room, creating nothing: a
    folder that does not exist yet is probed in its nearest existing parent (it is created there once the
    Simulation is built, make_out)."""
    if os.path.exists(folder) and not os.path.isdir(folder):
        raise SceneError("--out", "is a file, not a folder", folder)
    where = _nearest_existing(folder)
    try:
        if not os.path.isdir(where):
            raise OSError(errno.ENOTDIR, os.strerror(errno.ENOTDIR), where)
        os.rmdir(tempfile.mkdtemp(prefix=PROBE, dir=where))
    except OSError as exc:
        raise SceneError("--out", f"cannot write there: {exc.strerror}", folder) from None
    check_space(where, need_bytes)


def make_out(folder):
    """Create the output folder (once the Simulation is built)."""
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as exc:
        raise SceneError("--out", f"cannot write there: {exc.strerror}", folder) from None


def check_space(folder, need_bytes):
    free = _free_bytes(folder)
    need = need_bytes + SPARE_BYTES
    if free < need:
        raise SceneError("--out", f"only {free / 1e6:.3g} MB free on that disk; this run needs about "
                         f"{need / 1e6:.3g} MB for its checkpoints and outputs", folder)


def run_files(folder):
    """The outputs of a wetdem run that ``folder`` holds (error.txt alone is no run: a refused run leaves it)."""
    found = [name for name in RUN_FILES if os.path.isfile(os.path.join(folder, name))]
    if os.path.isdir(os.path.join(folder, VTK_FOLDER)):
        found.append(VTK_FOLDER + "/")
    return found


def refuse_earlier_run(folder, overwrite):
    """OutFolderError when ``folder`` holds an earlier run and ``overwrite`` is not given."""
    found = run_files(folder)
    if found and not overwrite:
        also = f", or wetdem run --resume {folder} to continue it" if "checkpoint.npz" in found else ""
        raise OutFolderError("--out", f"{folder} holds an earlier wetdem run ({', '.join(found)}); pass "
                             f"--overwrite to replace it{also}")


def remove_earlier_run(folder):
    """``--overwrite``: remove the files a wetdem run makes in ``folder`` (and nothing else)."""
    from .io.vtk import is_output
    for name in RUN_FILES + (ERROR_FILE,):
        path = os.path.join(folder, name)
        if os.path.isfile(path):
            os.remove(path)
    vtk = os.path.join(folder, VTK_FOLDER)
    if os.path.isdir(vtk):
        for name in os.listdir(vtk):
            if is_output(name):
                os.remove(os.path.join(vtk, name))
        if not os.listdir(vtk):
            os.rmdir(vtk)


def require_libraries(scene):
    """Before any work: SceneError naming the key when the scene's outputs need an optional library that
    is not installed (VTK snapshots: the ``vtk`` extra)."""
    if scene["output"]["vtk_interval"] > 0:
        from .io.vtk import require_writer
        require_writer("output.vtk_interval")


def refuse_own_scene(scene_path, out):
    """OutFolderError when the scene file is DIR/scene.toml, which the run would overwrite."""
    own = os.path.join(out, "scene.toml")
    if os.path.isfile(scene_path) and os.path.isfile(own) and os.path.samefile(scene_path, own):
        raise OutFolderError("SCENE", f"{scene_path} is the scene.toml of the output folder {out}, which the "
                             f"run would overwrite; copy it elsewhere first, or continue that run with "
                             f"wetdem run --resume {out}")


class FolderLock:
    """An exclusive non-blocking flock on DIR/.wetdem.lock, held while a run writes into DIR. The file holds
    the holder's pid and is removed when the lock is let go; after a kill -9 the file stays but the
    kernel has released the lock, so the next run takes it."""

    def __init__(self, folder, key="--out"):
        self.folder = folder
        self.key = key
        self.path = os.path.join(folder, LOCK_FILE)
        self.fd = None

    @property
    def held(self):
        return self.fd is not None

    def acquire(self):
        """Take the lock, or OutFolderError naming the pid of the run that holds it."""
        while True:           # retried when the last holder removed the file between our open and flock
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise SceneError(self.key, f"cannot write there: {exc.strerror}", self.folder) from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                pid = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
                os.close(fd)
                raise OutFolderError(self.key, f"{self.folder} is in use by another wetdem run (pid {pid})") \
                    from None
            except OSError as exc:
                os.close(fd)
                raise SceneError(self.key, f"cannot lock {self.path}: {exc.strerror}") from None
            if self._names(fd):
                os.ftruncate(fd, 0)
                os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
                self.fd = fd
                return
            os.close(fd)

    def _names(self, fd):
        """Whether the locked file is still the one at ``self.path``."""
        try:
            here, there = os.fstat(fd), os.stat(self.path)
        except FileNotFoundError:
            return False
        return (here.st_dev, here.st_ino) == (there.st_dev, there.st_ino)

    def release(self):
        """Remove the lock file and let the lock go (nothing when not held)."""
        if self.fd is None:
            return
        try:
            os.remove(self.path)
        except OSError:
            pass
        os.close(self.fd)
        self.fd = None


def _clear_stale(folder):
    """Under the folder's lock: remove a previous error report and the temporary files of a killed wetdem
    run (``.wetdem-tmp-*``; no other wetdem run writes here now, and nothing else is touched)."""
    from .io.atomic import TMP_PREFIX
    path = os.path.join(folder, ERROR_FILE)
    if os.path.exists(path):
        os.remove(path)
    for where in (folder, os.path.join(folder, VTK_FOLDER)):
        if os.path.isdir(where):
            for name in os.listdir(where):
                if name.startswith(TMP_PREFIX):
                    try:
                        os.remove(os.path.join(where, name))
                    except OSError:
                        pass


def _estimate_particles(scene):
    parts = scene["particles"]
    if parts["start"] is not None:
        try:
            with np.load(os.path.join(scene.base_dir, parts["start"]), allow_pickle=False) as data:
                return int(data["radii"].shape[0])
        except Exception:
            raise SceneError("particles.start", "is not a readable saved state (.npz)", parts["start"]) from None
    if parts["positions"] is not None:
        return len(parts["positions"])
    return int(parts["count"] or 0)


def _need_bytes(sim, fields):
    from .io.checkpoint import checkpoint_nbytes
    need = 3 * checkpoint_nbytes(sim)
    if fields is not None:
        need += 2 * fields.acc.acc.nbytes + 2 * fields.acc.hist.nbytes
    return need


class Checkpointer:
    """Observer: DIR/checkpoint.npz (with the recorders' state) and DIR/series.nc so far, at the start of
    the run and every ``interval_steps`` steps (the end is written by ``finish``). The guard's checks run
    first, so a checkpoint on disk always holds a state that passed them (``last_time``: its time)."""

    def __init__(self, folder, interval_steps, end_step, recorders, meta, scene_toml):
        self.folder = folder
        self.interval_steps = max(1, int(interval_steps))
        self.end_step = end_step
        self.recorders = recorders
        self.meta = meta
        self.scene_toml = scene_toml
        self.written = 0
        self._last = None
        self.last_time = None

    def __call__(self, sim):
        if sim.step_count == self._last or sim.step_count >= self.end_step:
            return
        guard = self.recorders["series"].guard
        if guard is not None:
            guard(sim)             # raises on an unstable state, which is then never checkpointed
        self._last = sim.step_count
        from .io.checkpoint import save_checkpoint
        save_checkpoint(os.path.join(self.folder, "checkpoint.npz"), sim, dict(self.meta, complete=False),
                        self.recorders)
        self.recorders["series"].write(os.path.join(self.folder, "series.nc"), self.scene_toml)
        self.written += 1
        self.last_time = sim.time


def stop_report(sim, out, checkpointer, resumed_time):
    """What to tell after a SimulationError in ``wetdem run``: the likely causes, where the last good
    checkpoint is (the last one written, or with none written yet the one a resumed run started from)
    and what to do with it."""
    from .guard import likely_causes
    path = os.path.join(out, "checkpoint.npz")
    when = checkpointer.last_time if checkpointer is not None and checkpointer.last_time is not None \
        else resumed_time
    if checkpointer is None:
        where = "no checkpoint was written (output.checkpoint_interval = 0)"
    elif when is None:
        where = "the start of the run failed the checks already, so no checkpoint was written"
    else:
        where = (f"the last good checkpoint is {path} (t = {when:.6g} s; it passed every check) and series.nc "
                 "holds the rows up to the stop; go on from it with a changed scene: wetdem run SCENE --out NEWDIR "
                 f"--set particles.start={path} (wetdem run --resume {out} would take the same steps and "
                 "stop again)")
    return f"{likely_causes(sim)}; {where}"


def _checkpoint_steps(scene, sim, run_steps):
    value = scene["output"]["checkpoint_interval"]
    if value == "auto":
        return max(1, int(round(run_steps / 10)))
    if value == 0:
        return 0
    return max(1, int(round(value / sim.dt)))


def before_the_run(signum, resumed, out):
    """What to say about a signal that stopped ``wetdem run`` before its timed run began (every signal in
    the timed run is reported by _stopped): nothing new was checkpointed."""
    head = f"stopped by {signal_name(signum)} before the "
    if resumed:
        return head + f"resumed run began; the checkpoint is unchanged: {resume_hint(out)}"
    return head + ("timed run began (the scene was being built and settled); no checkpoint exists yet: start "
                   "the run again (the same wetdem run command)")


def run_scene(scene_path, out, sets=None, duration=None, threads=None, quiet=False, overwrite=False):
    """``wetdem run SCENE --out DIR``: validate, probe DIR, build, run with checkpoints, write outputs.
    ``overwrite``: replace an earlier run in DIR (its files only)."""
    from .scene import load_scene

    refuse_own_scene(scene_path, out)
    scene = load_scene(scene_path, sets)
    require_libraries(scene)
    if duration is not None and not (np.isfinite(duration) and duration > 0):
        raise SceneError("--duration", "must be a positive number of seconds", duration)
    if threads is not None and threads < 0:
        raise SceneError("--threads", "must be >= 0", threads)
    probe_out(out, BYTES_PER_PARTICLE * _estimate_particles(scene))
    lock = FolderLock(out)
    try:
        if os.path.isdir(out):
            lock.acquire()
            refuse_earlier_run(out, overwrite)
        sim, recorders, meta = _build(scene, out, duration, threads, overwrite, lock, quiet)
        return _run_to_end(sim, scene, out, recorders, meta, quiet, resumed=False)
    finally:
        lock.release()


def _build(scene, out, duration, threads, overwrite, lock, quiet):
    """The Simulation (generated and settled), then DIR (created, locked, an earlier run removed with
    ``overwrite``, stale files cleared) and the recorders; (sim, recorders, meta)."""
    from .guard import Guard
    from .io.series import SeriesRecorder
    from .simulation import Simulation
    try:
        sim = Simulation(scene, threads=threads, progress=False if quiet else None)
    except SimulationError as exc:
        raise SimulationError(f"{exc} (while the scene was built and settled, before the first checkpoint; "
                              "likely causes: particles placed overlapping, or contacts too stiff for "
                              "simulation.dt)") from None
    from .scene import check_duration
    check_duration("simulation.duration" if duration is None else "--duration",
                   scene["simulation"]["duration"] if duration is None else duration, sim.dt)
    duration = scene["simulation"]["duration"] if duration is None else duration
    run_steps = int(round(duration / sim.dt))
    series = SeriesRecorder(Guard(sim))
    fields = None
    if scene["output"]["fields"]:                # before DIR exists: its grid is refused when too large
        from .fields import FieldRecorder
        fields = FieldRecorder(sim, duration)
    if not lock.held:
        make_out(out)
        lock.acquire()
        refuse_earlier_run(out, overwrite)       # another run may have come and gone while this one was built
    if overwrite:
        remove_earlier_run(out)
    check_space(out, _need_bytes(sim, fields))
    _clear_stale(out)
    toml = scene.to_toml(relative_to=out)      # particles.start relative to DIR: the folder may move
    if fields is not None:
        fields.scene_toml = toml
    vtk = None
    if scene["output"]["vtk_interval"] > 0:
        from .io.vtk import VtkWriter
        vtk = VtkWriter(os.path.join(out, VTK_FOLDER), round(scene["output"]["vtk_interval"] / sim.dt))
    meta = dict(run_start_step=int(sim.step_count), run_steps=run_steps, duration=float(duration),
                settled=bool(scene["particles"]["settle"]), scene=toml,
                checkpoint_steps=_checkpoint_steps(scene, sim, run_steps))
    return sim, dict(series=series, fields=fields, vtk=vtk), meta


def resume(out, threads=None, quiet=False):
    """``wetdem run --resume DIR``: continue the run in DIR from its last checkpoint to its end."""
    if not os.path.isdir(out):
        raise SceneError("--resume", "is not a folder", out)
    lock = FolderLock(out, "--resume")
    lock.acquire()
    try:
        built = _rebuild(out, threads, quiet)
        if built is None:
            return 0
        sim, scene, recorders, meta = built
        return _run_to_end(sim, scene, out, recorders, meta, quiet, resumed=True)
    finally:
        lock.release()


def _rebuild(out, threads, quiet):
    """The Simulation and recorders of the checkpoint in DIR, (sim, scene, recorders, meta); None (after
    saying so) when the run there is complete."""
    import tomllib
    from .io.checkpoint import load_checkpoint, load_recorders
    from .scene import load_scene
    from .simulation import Simulation

    path = os.path.join(out, "checkpoint.npz")
    if not os.path.isfile(path):
        raise SceneError("--resume", "holds no checkpoint.npz (the run was never checkpointed)", out)
    ckpt = load_checkpoint(path)
    meta = ckpt["meta"]
    if "run_steps" not in meta:
        raise SceneError("--resume", "the checkpoint was not written by wetdem run", path)
    if meta.get("complete"):
        print(f"wetdem: the run in {out}/ is complete (t = {meta['start_time'] + meta['step_count'] * meta['dt']:.4g} s); "
              "nothing to resume")
        return None
    data = tomllib.loads(meta["scene"])
    start = data.get("particles", {}).get("start")      # relative to DIR (or absolute)
    if start is not None and not os.path.isfile(os.path.join(out, start)):
        data["particles"]["start"] = os.path.abspath(path)   # the checkpoint supersedes the start state
    scene = load_scene(data, base_dir=out)
    require_libraries(scene)
    probe_out(out)
    recorders = load_recorders(ckpt)
    if recorders is None:
        raise SceneError("--resume", "the checkpoint holds no recorder state", path)
    sim = Simulation(scene, threads=meta["threads"] if threads is None else threads, restart=ckpt,
                     progress=False if quiet else None)
    check_space(out, _need_bytes(sim, recorders.get("fields")))
    _clear_stale(out)
    if recorders.get("vtk") is not None:
        recorders["vtk"].folder = os.path.join(out, VTK_FOLDER)
        os.makedirs(recorders["vtk"].folder, exist_ok=True)
    if recorders["series"].guard is not None:
        recorders["series"].guard.stream = None
    return sim, scene, recorders, meta


def _write_start(sim, scene, out, meta, resumed):
    """DIR/scene.toml (a resume writes it only when it is missing) and, after settling, DIR/settled.npz."""
    from .io.atomic import write_text
    from .io.state_file import save_state
    path = os.path.join(out, "scene.toml")
    if not resumed or not os.path.isfile(path):
        write_text(path, meta["scene"])
    if not resumed and scene["particles"]["settle"]:
        save_state(os.path.join(out, "settled.npz"), sim)


def _write_end(sim, scene, out, recorders, meta):
    """The end of the run: the checkpoint with the recorders first (a resume from it only writes the
    outputs), then series.nc and fields.nc, then the final checkpoint marked complete (or none, with
    output.checkpoint = false)."""
    from .io.checkpoint import save_checkpoint
    path = os.path.join(out, "checkpoint.npz")
    save_checkpoint(path, sim, dict(meta, complete=False), recorders)
    recorders["series"].write(os.path.join(out, "series.nc"), meta["scene"])
    if recorders["fields"] is not None:
        recorders["fields"].finish(sim)
        recorders["fields"].write(os.path.join(out, "fields.nc"))
    if scene["output"]["checkpoint"]:
        save_checkpoint(path, sim, dict(meta, complete=True))
    else:
        os.remove(path)


def _guard_failure(guard, sim):
    """None when ``sim`` passes the guard's checks, else what fails. The checks run on a copy (its warnings
    muted), so the guard's record (lowest energy, escapes reported) stays that of a run never stopped here."""
    if guard is None:
        return None
    probe = copy.deepcopy(guard)
    probe.stream = io.StringIO()
    try:
        probe(sim)
    except SimulationError as exc:
        return str(exc)
    return None


def _stopped(signum, sim, out, recorders, meta, complete):
    """After a signal in the timed run: a checkpoint of the step reached (every observer has seen it; only
    when it passes the guard's checks) and series.nc so far; the Interrupted with the one-line message."""
    from .io.checkpoint import save_checkpoint
    stopping()
    head = f"stopped by {signal_name(signum)} at t = {sim.time:.6g} s"
    if complete:
        return Interrupted(signum, f"{head}, after the run had completed; its outputs in {out}/ are complete")
    path = os.path.join(out, "checkpoint.npz")
    failure = _guard_failure(recorders["series"].guard, sim)
    if failure is None:
        save_checkpoint(path, sim, dict(meta, complete=False), recorders)
    recorders["series"].write(os.path.join(out, "series.nc"), meta["scene"])
    if failure is None:
        return Interrupted(signum, f"{head}; checkpoint {path} written; wetdem run --resume {out} continues")
    return Interrupted(signum, f"{head}; that state fails the checks ({failure}), so it was not checkpointed; "
                       f"{resume_hint(out)}")


def _run_to_end(sim, scene, out, recorders, meta, quiet, resumed):
    """Write the start files, run the remaining steps with the observers (and the checkpointer), write the
    end files. From the first file to the last this is one deferred section (wetdem.interrupt): a signal
    is acted on at the run loop's safe points, or after the end files."""
    from . import interrupt
    series, fields, vtk = recorders["series"], recorders["fields"], recorders["vtk"]
    toml = meta["scene"]
    end_step = meta["run_start_step"] + meta["run_steps"]
    remaining = end_step - sim.step_count
    observers = [obs for obs in (series, fields, vtk) if obs is not None]
    checkpointer = None
    if meta["checkpoint_steps"] > 0:
        checkpointer = Checkpointer(out, meta["checkpoint_steps"], end_step, recorders, meta, toml)
        observers.append(checkpointer)
    if resumed:
        from .io.checkpoint import SkipFirst
        observers = [SkipFirst(obs) for obs in observers]
    resumed_time = sim.time if resumed else None
    complete = False
    try:
        with interrupt.deferred():
            _write_start(sim, scene, out, meta, resumed)
            if remaining > 0:
                sim.run(remaining * sim.dt, observers=observers, progress=False if quiet else None)
            _write_end(sim, scene, out, recorders, meta)
            complete = True
    except SimulationError as exc:
        stopping()
        series.write(os.path.join(out, "series.nc"), toml)    # the rows up to the failure, for a look
        raise SimulationError(f"{exc}; {stop_report(sim, out, checkpointer, resumed_time)}") from None
    except Interrupted as exc:
        raise _stopped(exc.signum, sim, out, recorders, meta, complete) from None
    written = ["series.nc", "scene.toml"] + (["fields.nc"] if fields is not None else []) \
        + (["fields_windows.nc"] if fields is not None and fields.acc.windows > 1 else []) \
        + (["settled.npz"] if meta.get("settled") else []) \
        + (["checkpoint.npz"] if scene["output"]["checkpoint"] else []) \
        + (["vtk/"] if vtk is not None else [])
    guard = series.guard
    note = ""
    if guard is not None and guard.reported:
        note = f"; {len(guard.reported)} particle(s) left the domain (kept; series.nc n_outside)"
    from .guard import bridge_report
    from .simulation import settle_note
    note += "".join(f"; {text}" for text in (bridge_report(sim, guard), settle_note(sim)) if text)
    how = "resumed, " if resumed else ""
    print(f"wetdem: {len(sim.particles)} particles, t = {sim.time:.4g} s, {sim.step_count} steps "
          f"({how}dt = {sim.dt:.3g} s); outputs in {out}/ ({', '.join(written)}){note}")
    return 0
