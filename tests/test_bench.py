"""The benchmark packings: a tiled packing is k x k copies of its source, contacts and springs included."""
import numpy as np

import wetdem
from wetdem.bench import bench_scene, tile_packing
from wetdem.io.state_file import save_state


def _settled_source(tmp_path):
    sim = wetdem.Simulation(bench_scene(400), threads=1)
    sim.advance(3000)
    geo = sim.scene["geometry"]
    path = tmp_path / "source.npz"
    save_state(path, sim)
    state = dict(np.load(path))
    state.update(box_lower=np.array(geo["lower"]), box_upper=np.array(geo["upper"]),
                 periodic=np.array(geo["periodic"]))
    np.savez(path, **state)
    return path


def _contact_gaps(sim):
    """Surface gaps of the touching pairs, from the positions by brute force (nearest periodic image)."""
    pos, radius = sim.particles.positions, sim.particles.radii
    geo = sim.scene["geometry"]
    box = np.asarray(geo["upper"]) - np.asarray(geo["lower"])
    d = pos[:, None, :2] - pos[None, :, :2]
    d -= box[:2] * np.round(d / box[:2])
    dist = np.sqrt((d ** 2).sum(axis=2) + (pos[:, None, 2] - pos[None, :, 2]) ** 2)
    gap = dist - radius[:, None] - radius[None, :]
    return np.sort(gap[np.triu_indices(len(radius), 1)][gap[np.triu_indices(len(radius), 1)] < 0])


def test_tiled_packing_repeats_contacts_and_springs(tmp_path):
    source = _settled_source(tmp_path)
    tile_packing(source, tmp_path / "tiled.npz", 2)
    one = wetdem.Simulation(bench_scene(400, start=source), threads=1)
    four = wetdem.Simulation(bench_scene(1600, start=tmp_path / "tiled.npz"), threads=1)
    assert len(four.particles) == 4 * len(one.particles)
    gaps_one, gaps_four = _contact_gaps(one), _contact_gaps(four)
    assert len(gaps_one) > 50
    assert np.allclose(np.sort(np.repeat(gaps_one, 4)), gaps_four, rtol=0, atol=1e-15)
    # every contact's spring came along: the summed |ξ| is four times the source's
    xi_one = np.abs(one.NL.xi[:one.NL.start[-1]]).sum()
    xi_four = np.abs(four.NL.xi[:four.NL.start[-1]]).sum()
    assert xi_one > 0 and np.isclose(xi_four, 4 * xi_one, rtol=1e-9)
