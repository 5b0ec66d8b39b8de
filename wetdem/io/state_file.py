"""Saved particle states (.npz): the start of other runs (a settled packing) and end-of-run checkpoints.

A state holds, in the user's particle numbering: positions, velocities, angular velocities, radii,
species (row into ``species_names``), the simulated time, the forces and torques of the last step, and
the contact history (touching pairs with
their tangential springs, particle-wall contacts with theirs), so a run started from it keeps its
static friction.
"""
import numpy as np

from ..state import NO_IMAGE, inverse_image
from .atomic import atomic_path, write_failure


def state_arrays(sim):
    """The arrays of a saved state (user numbering), as a dict for ``np.savez``."""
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


def load_state(path):
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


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
        if str(state.get("liquid_mode", "none")) == "migration" and sim.liquid.lint[0] == 2:
            sim.liquid.film[:] = state["film_volumes"]   # a wet start keeps its films; a dry one takes the scene's
        if "wall_bridge" in state and state["wall_bridge"].shape == sim.liquid.wall_bridge.shape:
            sim.liquid.wall_bridge[:] = state["wall_bridge"]
    elif np.any(bridge > 0):
        from ..errors import SceneError
        raise SceneError("particles.start", "the saved state holds capillary bridges but this scene is dry "
                         "(liquid.mode = 'none'); refusing to drop their liquid")
    if sim.walls is not None and "wall_touch" in state and state["wall_touch"].shape == sim.walls.touch.shape:
        sim.walls.touch[:] = state["wall_touch"]
        sim.walls.xi[:] = state["wall_xi"]
    sim.start_time = float(state["time"])
