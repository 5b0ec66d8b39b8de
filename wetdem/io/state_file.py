"""Saved particle states (.npz): the start of other runs (a settled packing) and end-of-run checkpoints.

A state holds, in the user's particle numbering: positions, velocities, angular velocities, radii,
species (row into ``species_names``), the simulated time, the forces and torques of the last step, and
the contact history (touching pairs with
their tangential springs, particle-wall contacts with theirs), so a run started from it keeps its
static friction.
"""
import numpy as np

from ..errors import SceneError
from ..state import NO_IMAGE, inverse_image
from .atomic import atomic_path, write_failure

# the arrays of a saved state: shape (n: particles, m: pairs, None: any length), dtype kinds, required
ARRAYS = {
    "positions": (("n", 3), "f", True),
    "velocities": (("n", 3), "f", True),
    "angular_velocities": (("n", 3), "f", True),
    "radii": (("n",), "f", True),
    "species": (("n",), "iu", True),
    "species_names": ((None,), "U", True),
    "time": ((), "f", True),
    "pairs": (("m", 2), "iu", True),
    "pair_xi": (("m", 3), "f", True),
    "pair_touch": (("m",), "iub", False),
    "pair_bridge": (("m",), "f", False),
    "pair_share": (("m", 2), "f", False),
    "pair_image": (("m",), "iu", False),
    "carrier": (("n",), "iu", False),
    "forces": (("n", 3), "f", False),
    "torques": (("n", 3), "f", False),
    "film_volumes": (("n",), "f", False),
    "liquid_mode": ((), "U", False),
    "wall_touch": (("n", None), "iub", False),
    "wall_xi": (("n", None, 3), "f", False),
    "wall_bridge": (("n", None), "f", False),
    "wall_store": ((None,), "f", False),
    "evaporated": ((1,), "f", False),
}
NON_NEGATIVE = ("film_volumes", "pair_bridge", "pair_share", "wall_bridge")


def _check_shape(name, arr, sizes):
    """'' when ``arr`` has the dtype kind and shape of ARRAYS[name] (``sizes``: n, m), else what is wrong."""
    shape, kinds, _ = ARRAYS[name]
    if arr.dtype.kind not in kinds:
        return f"has dtype {arr.dtype}, needs {'/'.join({'f': 'float', 'i': 'int', 'u': 'unsigned', 'b': 'bool', 'U': 'str'}[k] for k in kinds)}"
    want = tuple(sizes.get(d, d) for d in shape)
    if len(arr.shape) != len(want) or any(w is not None and a != w for a, w in zip(arr.shape, want)):
        shown = "(" + ", ".join("any" if w is None else str(w) for w in want) + ("," if len(want) == 1 else "") + ")"
        return f"has shape {arr.shape}, needs {shown} for {sizes['n']} particles" + \
            (f" and {sizes['m']} pairs" if "m" in shape else "")
    return ""


def _state_problem(state):
    """'<array>: <what is wrong>' for the first problem of a loaded state, or '' when it is usable:
    required arrays present, dtypes and shapes against the particle and pair counts, every float finite,
    radii > 0, films and bridge volumes >= 0, species rows within species_names, pairs of two different
    particles within range, torques with forces, films in a migration state."""
    missing = [name for name, (_, _, required) in ARRAYS.items() if required and name not in state]
    if state.get("forces") is not None and "torques" not in state:
        missing.append("torques")
    if "liquid_mode" in state and str(state["liquid_mode"]) == "migration" and "film_volumes" not in state:
        missing.append("film_volumes")
    if missing:
        return f"{missing[0]}: missing (a saved state holds {', '.join(n for n, a in ARRAYS.items() if a[2])})"
    radii, pairs = np.asarray(state["radii"]), np.asarray(state["pairs"])
    if radii.ndim != 1:
        return f"radii: has shape {radii.shape}, needs one radius per particle (n,)"
    sizes = {"n": len(radii), "m": len(pairs) if pairs.ndim == 2 else -1}
    for name in ARRAYS:
        if name in state:
            problem = _check_shape(name, np.asarray(state[name]), sizes)
            if problem:
                return f"{name}: {problem}"
    for name, (_, kinds, _) in ARRAYS.items():
        if name in state and kinds == "f":
            bad = ~np.isfinite(state[name])
            if bad.any():
                return f"{name}: {int(bad.sum())} value(s) not finite (first at {np.argwhere(bad)[0].tolist()})"
    if not (radii > 0).all():
        return f"radii: must be > 0 [m] (radii[{int(np.argmin(radii))}] = {radii.min():g})"
    for name in NON_NEGATIVE:
        if name in state and np.size(state[name]) and np.min(state[name]) < 0:
            return f"{name}: must be >= 0 [m^3] (smallest {np.min(state[name]):g})"
    k = len(state["species_names"])
    species = state["species"]
    if len(species) and (species.min() < 0 or species.max() >= k):
        return f"species: rows must lie in 0..{k - 1} (species_names has {k}); found {int(species.min())}..{int(species.max())}"
    if len(pairs) and (pairs.min() < 0 or pairs.max() >= sizes["n"]):
        return f"pairs: indices must lie in 0..{sizes['n'] - 1}; found {int(pairs.min())}..{int(pairs.max())}"
    if len(pairs) and (pairs[:, 0] == pairs[:, 1]).any():
        return f"pairs: pair {int(np.argmax(pairs[:, 0] == pairs[:, 1]))} joins a particle to itself"
    if "carrier" in state and len(state["carrier"]) and state["carrier"].min() < -1:
        return f"carrier: must be -1 (free) or a wall index >= 0; found {int(state['carrier'].min())}"
    return ""


def validate_state(state, key, path):
    """SceneError(key, '<array>: <what is wrong>', path) unless ``state`` is a usable saved state."""
    problem = _state_problem(state)
    if problem:
        raise SceneError(key, problem, path)


def state_arrays(sim):
    """The arrays of a saved state (user numbering), as a dict for ``np.savez``; SimulationError when the
    state is not finite (nothing that is not finite is ever saved)."""
    from ..guard import finite_or_raise
    finite_or_raise(sim)
    parts = sim.particles
    pairs, touch, xi, bridge, share, image = sim.history_pairs(with_images=True)
    arrays = dict(positions=parts.positions, velocities=parts.velocities,
                  angular_velocities=parts.angular_velocities, radii=parts.radii, species=parts.species,
                  species_names=np.array(sim.species_names), time=np.float64(sim.time),
                  pairs=pairs.astype(np.int64), pair_touch=touch, pair_xi=xi, pair_bridge=bridge,
                  pair_share=share, pair_image=image, carrier=parts.carriers, forces=parts.forces, torques=parts.torques, film_volumes=parts.film_volumes,
                  liquid_mode=np.array(sim.scene["liquid"]["mode"]))
    order = np.argsort(sim.P.ids)
    if sim.walls is not None:
        arrays["wall_touch"] = sim.walls.touch[order]
        arrays["wall_xi"] = sim.walls.xi[order]
    if sim.wet:
        arrays["wall_bridge"] = sim.liquid.wall_bridge[order]
        arrays["wall_store"] = sim.liquid.wall_store
        if sim.liquid.evaporated[0] != 0.0:
            arrays["evaporated"] = sim.liquid.evaporated
    return arrays


def write_npz(path, arrays):
    """``np.savez`` to ``path`` through a temporary file and a rename; a failed write (a full disk) raises
    OSError naming ``path`` and leaves the previous file as it was."""
    try:
        with atomic_path(path, ".npz") as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, **arrays)
    except OSError as exc:
        raise write_failure(exc, path, sum(np.asarray(a).nbytes for a in arrays.values())) from None


def save_state(path, sim):
    """Write the current state of ``sim`` to ``path`` (atomically)."""
    write_npz(path, state_arrays(sim))


def load_state(path, key="particles.start"):
    """A saved state's arrays (a dict), validated (:func:`validate_state`); an unreadable or unusable file
    is a SceneError naming ``key`` and the path."""
    try:
        with np.load(path, allow_pickle=False) as data:
            state = {k: data[k] for k in data.files}
    except Exception as exc:      # not a zip, truncated, a pickled object array ...
        raise SceneError(key, f"is not a readable saved state (.npz): {type(exc).__name__}: {exc}", path) from None
    validate_state(state, key, path)
    return state


def restore_history(sim, state):
    """Put a saved state's touching pairs into the neighbour list (particles still in user order), so
    the first build carries their springs over; restore particle-wall contacts likewise."""
    pairs = np.sort(state["pairs"], axis=1)
    flip = state["pairs"][:, 0] > state["pairs"][:, 1]
    m = len(pairs)
    image = state.get("pair_image", np.full(m, NO_IMAGE, np.int8)).astype(np.int8)
    xi = np.array(state["pair_xi"], float)
    if sim.rot is not None:   # a flipped pair's spring goes into the other particle's frame: −Rᵀ ξ
        c, s = sim.rot[image, 0], sim.rot[image, 1]
        turned = np.stack([c * xi[:, 0] + s * xi[:, 1], c * xi[:, 1] - s * xi[:, 0]], axis=1)
        xi[flip, :2] = turned[flip]
    xi[flip] *= -1.0
    image = np.where(flip, inverse_image(image), image).astype(np.int8)
    touch = state.get("pair_touch", np.ones(m, np.uint8))
    bridge = state.get("pair_bridge", np.zeros(m))
    share = state.get("pair_share", np.zeros((m, 2)))
    share = np.where(flip[:, None], share[:, ::-1], share)
    order = np.lexsort((pairs[:, 1], pairs[:, 0]))
    pairs, xi, touch, bridge, share, image = (pairs[order], xi[order], touch[order], bridge[order], share[order],
                                              image[order])
    n = len(sim.P.radius)
    if len(pairs) > len(sim.NL.j):
        sim._grow(len(pairs))
    counts = np.bincount(pairs[:, 0], minlength=n) if len(pairs) else np.zeros(n, np.int64)
    sim.NL.start[0] = 0
    sim.NL.start[1:] = np.cumsum(counts)
    sim.NL.j[:m] = pairs[:, 1]
    sim.NL.image[:m] = image
    sim.NL.touch[:m] = touch
    if sim.friction:
        sim.NL.xi[:m] = xi
    if sim.wet:
        sim.NL.bridge[:m] = bridge
        sim.NL.share[:m] = share
        if str(state.get("liquid_mode", "none")) == "migration" and sim.migrating:
            sim.liquid.film[:] = state["film_volumes"]   # a wet start keeps its films; a dry one takes the scene's
            held = float(sim.liquid.film[sim.liquid.dry == 1].sum())
            if held > 0.0:
                raise SceneError("liquid.rough_walls", f"is 'dry', but the saved state's rough-wall particles hold "
                                 f"{held:.3g} m^3 of film; start from a dry state or from a run with dry rough "
                                 "walls (refusing to drop the liquid)")
            if "wall_store" in state:                    # ... and its walls' liquid
                if state["wall_store"].shape == sim.liquid.wall_store.shape:
                    sim.liquid.wall_store[:] = state["wall_store"]
                elif np.any(state["wall_store"] != 0.0):
                    raise SceneError("particles.start", f"the saved state's {len(state['wall_store'])} walls hold "
                                     "liquid, but this scene has liquid.walls = "
                                     f"'{sim.scene['liquid']['walls']}' with {len(sim.liquid.wall_store)} wall "
                                     "stores; refusing to drop it")
            if "evaporated" in state:                    # ... and what evaporated before (the balance's)
                sim.liquid.evaporated[:] = state["evaporated"]
        if "wall_bridge" in state and state["wall_bridge"].shape == sim.liquid.wall_bridge.shape:
            sim.liquid.wall_bridge[:] = state["wall_bridge"]
    elif np.any(bridge > 0):
        raise SceneError("particles.start", "the saved state holds capillary bridges but this scene is dry "
                         "(liquid.mode = 'none'); refusing to drop their liquid")
    if sim.walls is not None and "wall_touch" in state and state["wall_touch"].shape == sim.walls.touch.shape:
        sim.walls.touch[:] = state["wall_touch"]
        sim.walls.xi[:] = state["wall_xi"]
    sim.start_time = float(state["time"])
