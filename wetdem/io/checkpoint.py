"""Checkpoints (.npz, versioned): every mutable array of a Simulation, so that a restart continues
with the same bits as a run that never stopped.

A checkpoint holds
- the saved state of ``wetdem.io.state_file`` (user numbering: positions, velocities, spins, radii,
  species, pairs with every history field, films, wall contacts), so it also serves as ``particles.start``;
- ``raw.<group>.<field>``: the engine's arrays exactly as stored — particles in their current locality
  order (``ids``, ``pos_at_build`` included), the per-thread force and torque buffers and chunk bounds,
  the neighbour list (its first ``n_pairs`` entries, the capacity, the reverse index), the walls (points,
  points and spans at the last build, near marks, contact flags and springs), the liquid (films, wall
  bridges, event flags, the formed/ruptured tally), the counters (steps, neighbour builds — which decide
  the re-sort cadence), the per-chunk displacement maxima;
- ``meta`` (JSON): step count, start time, dt, thread count, the run's bookkeeping (``wetdem run``: first
  step of the timed run, its length, whether it completed), the resolved scene's TOML text;
- ``recorders`` (optional): the output observers' state (series rows, field accumulators, VTK index), as a
  pickle. Only ``wetdem run --resume`` unpickles it; ``particles.start`` never does. Resume only
  checkpoints you wrote.

There is no random state to save: nothing random happens after the particles are generated.
Neighbour-list scratch (the second list, the cell grid, wrap flags) is rebuilt from scratch at every
neighbour build and holds nothing between builds.
"""
import json
import pickle
import warnings

import numpy as np

from ..engine import balance_chunks, set_forces
from ..errors import SceneError
from .state_file import state_arrays, validate_state, write_npz

FORMAT = "wetdem-checkpoint"
VERSION = 3                 # the field recorder holds the stress and fabric channels and its time windows

# derived from the scene, rebuilt by Simulation; or scratch of one step (the event lists, the pair loop's
# blocks); or carried by the state arrays (evaporated: restored below, absent when nothing evaporated)
_SKIP = {"liquid": ("lpar", "lint", "counts", "found", "pending", "wall_liquid", "wall_offer",
                     "evaporated"), "F": ("rows", "block", "block_pairs")}


def _groups(sim):
    groups = [("P", sim.P), ("F", sim.F)]
    if sim.walls is not None:
        groups.append(("walls", sim.walls))
    if sim.liquid is not None:
        groups.append(("liquid", sim.liquid))
    return groups


def checkpoint_arrays(sim, meta=None, recorders=None):
    """The arrays of a checkpoint of ``sim`` (a dict for ``np.savez``)."""
    arrays = state_arrays(sim)
    for group, tup in _groups(sim):
        for name in tup._fields:
            if name not in _SKIP.get(group, ()):
                arrays[f"raw.{group}.{name}"] = np.asarray(getattr(tup, name))
    m = int(sim.NL.start[-1])
    for name in sim.NL._fields:
        arr = getattr(sim.NL, name)
        arrays[f"raw.NL.{name}"] = arr if name in ("start", "rev_start") else arr[:min(m, len(arr))]
    arrays["raw.counters"] = sim.counters
    arrays["raw.max_disp2"] = sim.max_disp2
    info = dict(meta or {})
    info.update(format=FORMAT, version=VERSION, step_count=int(sim.step_count), start_time=float(sim.start_time),
                dt=float(sim.dt), threads=int(sim.threads), n_chunks=int(sim.F.force.shape[0]),
                n_particles=int(len(sim.P.radius)), n_pairs=m, capacity=int(len(sim.NL.j)),
                step_count_settled=int(getattr(sim, "step_count_settled", -1)),
                settled_kinetic_energy=float(getattr(sim, "settled_kinetic_energy", 0.0)),
                settle_reached=getattr(sim, "settled", None),
                settle_threshold=float(getattr(sim, "settle_threshold", 0.0)))
    info.setdefault("scene", sim.scene.to_toml())
    arrays["checkpoint_format"] = np.array(FORMAT)
    arrays["meta"] = np.array(json.dumps(info))
    if recorders is not None:
        arrays["recorders"] = np.frombuffer(pickle.dumps(recorders, protocol=pickle.HIGHEST_PROTOCOL), np.uint8)
    return arrays


def save_checkpoint(path, sim, meta=None, recorders=None):
    """Write a checkpoint of ``sim`` to ``path`` atomically (temporary file, then rename)."""
    write_npz(path, checkpoint_arrays(sim, meta, recorders))


def checkpoint_nbytes(sim):
    """About how many bytes a checkpoint of ``sim`` takes (for the free-space check)."""
    total = 0
    for _, tup in _groups(sim):
        total += sum(np.asarray(a).nbytes for a in tup)
    m = int(sim.NL.start[-1])
    per_pair = sum(a.itemsize * (a.size // max(len(a), 1)) for a in sim.NL if len(a)) if m else 0
    return int(1.6 * total + 2 * m * per_pair + 65536)


def load_checkpoint(path):
    """Read a checkpoint: a dict of arrays plus ``meta`` (a dict). SceneError (key ``--resume``) when the
    file is not a readable wetdem checkpoint of a known version."""
    try:
        with np.load(path, allow_pickle=False) as data:
            out = {k: data[k] for k in data.files}
    except Exception as exc:      # a truncated or foreign file: zipfile, OSError, ValueError, EOFError ...
        raise SceneError("--resume", f"checkpoint is unreadable ({type(exc).__name__}: {exc})", path) from None
    if str(out.get("checkpoint_format", "")) != FORMAT or "meta" not in out:
        raise SceneError("--resume", "is a saved state, not a checkpoint (it lacks the engine arrays)", path)
    meta = json.loads(str(out["meta"]))
    if meta.get("version") != VERSION:
        raise SceneError("--resume", f"checkpoint version {meta.get('version')} is not {VERSION} (written by another "
                         "wetdem; its state can still start a new run: --set particles.start=PATH)", path)
    validate_state(out, "--resume", path)
    out["meta"] = meta
    return out


def load_recorders(ckpt):
    """The pickled observer state of a checkpoint (None when it has none)."""
    if "recorders" not in ckpt:
        return None
    return pickle.loads(ckpt["recorders"].tobytes())


def restore_checkpoint(sim, ckpt):
    """Overwrite the arrays of a freshly built ``sim`` (Simulation(scene, restart=ckpt)) with the
    checkpoint's, so that the next step is the one the checkpointed run would have taken."""
    meta = ckpt["meta"]
    n = len(sim.P.radius)
    if meta["n_particles"] != n:
        raise SceneError("--resume", f"the checkpoint has {meta['n_particles']} particles, the scene {n}")
    if meta["dt"] != sim.dt:
        raise SceneError("simulation.dt", f"the scene's time step differs from the checkpoint's ({meta['dt']!r} s)",
                         sim.dt)
    same_chunks = ckpt["raw.F.force"].shape == sim.F.force.shape
    for group, tup in _groups(sim):
        for name in tup._fields:
            key = f"raw.{group}.{name}"
            if name in _SKIP.get(group, ()) or (not same_chunks and group == "F"):
                continue
            if key not in ckpt:
                raise SceneError("--resume", f"the checkpoint lacks {key} (written by a different scene?)")
            dst, src = getattr(tup, name), ckpt[key]
            if src.shape != dst.shape or src.dtype != dst.dtype:
                raise SceneError("--resume", f"{key} has shape {src.shape} {src.dtype}, the scene needs "
                                 f"{dst.shape} {dst.dtype} (written by a different scene?)")
            dst[...] = src
    if not same_chunks:
        # another thread count: the summed force of the last step goes into chunk 0, which gives the same
        # next half kick; from the next force pass on the summation order (and so the bits) differ
        warnings.warn(f"checkpoint written with {ckpt['raw.F.force'].shape[0]} threads, resumed with "
                      f"{sim.F.force.shape[0]}: the run goes on correctly but not bit for bit", stacklevel=2)
        force, torque = ckpt["raw.F.force"].sum(axis=0), ckpt["raw.F.torque"].sum(axis=0)
    m, capacity = int(meta["n_pairs"]), int(meta["capacity"])
    capacity = max(capacity, m)
    sim.pair_lists(capacity)
    for name in sim.NL._fields:
        dst, src = getattr(sim.NL, name), ckpt[f"raw.NL.{name}"]
        if name in ("start", "rev_start"):
            if src.shape != dst.shape:
                raise SceneError("--resume", f"raw.NL.{name} has shape {src.shape}, the scene needs {dst.shape}")
            dst[:] = src
        elif len(dst):
            dst[:len(src)] = src
    balance_chunks(sim.NL, sim.F)     # the same bounds as saved when the chunks are; the rows with them
    if same_chunks:
        sim.max_disp2[:] = ckpt["raw.max_disp2"]
    else:
        set_forces(sim.F, force, torque)
    sim.counters[:] = ckpt["raw.counters"]
    if sim.liquid is not None and "evaporated" in ckpt:      # the state's array (written only when > 0)
        sim.liquid.evaporated[:] = ckpt["evaporated"]
    sim.step_count = int(meta["step_count"])
    sim.start_time = float(meta["start_time"])
    if meta.get("step_count_settled", -1) >= 0:
        sim.step_count_settled = int(meta["step_count_settled"])
        sim.settled_kinetic_energy = float(meta["settled_kinetic_energy"])
        sim.settled = meta.get("settle_reached")
        sim.settle_threshold = float(meta.get("settle_threshold", 0.0))


class SkipFirst:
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
