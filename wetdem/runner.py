"""``wetdem run`` and ``wetdem run --resume DIR``: a run that survives being killed.

Order of work (docs/reliability.md):
1. the scene is validated (every key; nothing is written before it passes);
2. the output folder is created and probed: writable, and enough free space for the checkpoints and
   outputs of this many particles (a clear error now, not after hours of work);
3. the Simulation is built (dt against the stability bound, the cell against the neighbour cells;
   generation and settling), then DIR/scene.toml and DIR/settled.npz are written;
4. the run writes DIR/checkpoint.npz (and DIR/series.nc so far) at its start and every
   ``output.checkpoint_interval``, and at its end series.nc, fields.nc and the final checkpoint (last, so
   a complete checkpoint means complete outputs). Every file goes through a temporary file and a rename.
On any error the one-line message also goes to DIR/error.txt when DIR exists (removed again by the next
good run); with bad input that is the only file the run leaves in DIR, and a DIR that did not exist is
not created. A run stopped by a check (SimulationError, exit status 3) keeps series.nc up to the stop
and the last checkpoint, which passed every check; the message names it, its time and the likely causes.

``--resume DIR`` rebuilds the Simulation from the checkpoint (bit for bit, wetdem.io.checkpoint), restores
the recorders (series rows, field accumulators, VTK index) and runs the remaining steps: the outputs are
those of a run that was never interrupted.
"""
import os
import shutil

import numpy as np

from .errors import SceneError, SimulationError

ERROR_FILE = "error.txt"
PROBE = ".wetdem-write-test"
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


def _free_bytes(folder):
    return shutil.disk_usage(folder).free


def prepare_out(folder, need_bytes=0):
    """Create the output folder and prove it is writable and has room before any work is spent."""
    if os.path.exists(folder) and not os.path.isdir(folder):
        raise SceneError("--out", "is a file, not a folder", folder)
    try:
        os.makedirs(folder, exist_ok=True)
        probe = os.path.join(folder, PROBE)
        with open(probe, "w") as fh:
            fh.write("ok")
        os.remove(probe)
    except OSError as exc:
        raise SceneError("--out", f"cannot write there: {exc.strerror}", folder) from None
    check_space(folder, need_bytes)


def check_space(folder, need_bytes):
    free = _free_bytes(folder)
    need = need_bytes + SPARE_BYTES
    if free < need:
        raise SceneError("--out", f"only {free / 1e6:.3g} MB free on that disk; this run needs about "
                         f"{need / 1e6:.3g} MB for its checkpoints and outputs", folder)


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


def _clear_error(folder):
    """Remove a previous error report and the temporary files a killed run left behind."""
    path = os.path.join(folder, ERROR_FILE)
    if os.path.exists(path):
        os.remove(path)
    for name in os.listdir(folder):
        if name.startswith(".tmp-"):
            try:
                os.remove(os.path.join(folder, name))
            except OSError:
                pass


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


class _SkipFirst:
    """A resumed run's observers: the call at its start is the checkpoint's moment, already recorded."""

    def __init__(self, observer):
        self.observer = observer
        self.first = True
        if getattr(observer, "interval_steps", 0):
            self.interval_steps = observer.interval_steps

    def __call__(self, sim):
        if self.first:
            self.first = False
            return
        self.observer(sim)


def _checkpoint_steps(scene, sim, run_steps):
    value = scene["output"]["checkpoint_interval"]
    if value == "auto":
        return max(1, int(round(run_steps / 10)))
    if value == 0:
        return 0
    return max(1, int(round(value / sim.dt)))


def run_scene(scene_path, out, sets=None, duration=None, threads=None, quiet=False):
    """``wetdem run SCENE --out DIR``: validate, probe DIR, build, run with checkpoints, write outputs."""
    from .io.atomic import write_text
    from .io.series import SeriesRecorder
    from .io.state_file import save_state
    from .guard import Guard
    from .scene import load_scene
    from .simulation import Simulation

    scene = load_scene(scene_path, sets)
    if duration is not None and not (np.isfinite(duration) and duration > 0):
        raise SceneError("--duration", "must be a positive number of seconds", duration)
    if threads is not None and threads < 0:
        raise SceneError("--threads", "must be >= 0", threads)
    prepare_out(out, BYTES_PER_PARTICLE * _estimate_particles(scene))
    try:
        sim = Simulation(scene, threads=threads, progress=False if quiet else None)
    except SimulationError as exc:
        raise SimulationError(f"{exc} (while the scene was built and settled, before the first checkpoint; "
                              "likely causes: particles placed overlapping, or contacts too stiff for "
                              "simulation.dt)") from None
    duration = scene["simulation"]["duration"] if duration is None else duration
    run_steps = int(round(duration / sim.dt))
    series = SeriesRecorder(Guard(sim))
    fields = None
    if scene["output"]["fields"]:
        from .fields import FieldRecorder
        fields = FieldRecorder(sim, duration)
    check_space(out, _need_bytes(sim, fields))
    _clear_error(out)
    toml = scene.to_toml(relative_to=out)      # particles.start relative to DIR: the folder may move
    if fields is not None:
        fields.scene_toml = toml
    write_text(os.path.join(out, "scene.toml"), toml)
    if scene["particles"]["settle"]:
        save_state(os.path.join(out, "settled.npz"), sim)
    vtk = None
    if scene["output"]["vtk_interval"] > 0:
        from .io.vtk import VtkWriter
        vtk = VtkWriter(os.path.join(out, "vtk"), round(scene["output"]["vtk_interval"] / sim.dt))
    meta = dict(run_start_step=int(sim.step_count), run_steps=run_steps, duration=float(duration),
                settled=bool(scene["particles"]["settle"]), scene=toml,
                checkpoint_steps=_checkpoint_steps(scene, sim, run_steps))
    recorders = dict(series=series, fields=fields, vtk=vtk)
    return _run_to_end(sim, scene, out, recorders, meta, quiet, resumed=False)


def resume(out, threads=None, quiet=False):
    """``wetdem run --resume DIR``: continue the run in DIR from its last checkpoint to its end."""
    import tomllib
    from .io.atomic import write_text
    from .io.checkpoint import load_checkpoint, load_recorders
    from .scene import load_scene
    from .simulation import Simulation

    if not os.path.isdir(out):
        raise SceneError("--resume", "is not a folder", out)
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
        return 0
    toml = meta["scene"]
    data = tomllib.loads(toml)
    start = data.get("particles", {}).get("start")      # relative to DIR (or absolute)
    if start is not None and not os.path.isfile(os.path.join(out, start)):
        data["particles"]["start"] = os.path.abspath(path)   # the checkpoint supersedes the start state
    scene = load_scene(data, base_dir=out)
    prepare_out(out)
    recorders = load_recorders(ckpt)
    if recorders is None:
        raise SceneError("--resume", "the checkpoint holds no recorder state", path)
    sim = Simulation(scene, threads=meta["threads"] if threads is None else threads, restart=ckpt,
                     progress=False if quiet else None)
    check_space(out, _need_bytes(sim, recorders.get("fields")))
    _clear_error(out)
    if not os.path.isfile(os.path.join(out, "scene.toml")):
        write_text(os.path.join(out, "scene.toml"), toml)
    if recorders.get("vtk") is not None:
        recorders["vtk"].folder = os.path.join(out, "vtk")
        os.makedirs(recorders["vtk"].folder, exist_ok=True)
    if recorders["series"].guard is not None:
        recorders["series"].guard.stream = None
    return _run_to_end(sim, scene, out, recorders, meta, quiet, resumed=True)


def _run_to_end(sim, scene, out, recorders, meta, quiet, resumed):
    from .io.checkpoint import save_checkpoint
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
        observers = [_SkipFirst(obs) for obs in observers]
    resumed_time = sim.time if resumed else None
    try:
        sim.run(remaining * sim.dt, observers=observers, progress=False if quiet else None)
    except SimulationError as exc:
        series.write(os.path.join(out, "series.nc"), toml)    # the rows up to the failure, for a look
        raise SimulationError(f"{exc}; {stop_report(sim, out, checkpointer, resumed_time)}") from None
    series.write(os.path.join(out, "series.nc"), toml)
    if fields is not None:
        fields.finish(sim)
        fields.write(os.path.join(out, "fields.nc"))
    ckpt_path = os.path.join(out, "checkpoint.npz")
    if scene["output"]["checkpoint"]:
        save_checkpoint(ckpt_path, sim, dict(meta, complete=True))
    elif os.path.exists(ckpt_path):
        os.remove(ckpt_path)
    written = ["series.nc", "scene.toml"] + (["fields.nc"] if fields is not None else []) \
        + (["settled.npz"] if meta.get("settled") else []) \
        + (["checkpoint.npz"] if scene["output"]["checkpoint"] else []) \
        + (["vtk/"] if vtk is not None else [])
    guard = series.guard
    note = ""
    if guard is not None and guard.reported:
        note = f"; {len(guard.reported)} particle(s) left the domain (kept; series.nc n_outside)"
    how = "resumed, " if resumed else ""
    print(f"wetdem: {len(sim.particles)} particles, t = {sim.time:.4g} s, {sim.step_count} steps "
          f"({how}dt = {sim.dt:.3g} s); outputs in {out}/ ({', '.join(written)}){note}")
    return 0
