"""Verlet list against a brute-force oracle (scipy cKDTree), across periodic boundaries and rebuilds."""
import numpy as np
import pytest
from scipy.spatial import cKDTree

import wetdem
from scenes import random_box_scene


def scene_without_none(scene):
    return scene


def brute_pairs(sim, extra):
    """All pairs with |x_i − x_j| < r_i + r_j + extra (minimum image along periodic axes)."""
    pos, r = sim.particles.positions, sim.particles.radii
    geo = sim.scene["geometry"]
    lower = np.array(geo["lower"])
    length = np.array(geo["upper"]) - lower
    per = np.array(geo["periodic"])
    x = pos - lower
    box = np.where(per, length, 1e3)
    x = np.where(per, np.mod(x, length), x + 1.0)
    tree = cKDTree(x, boxsize=box)
    cand = tree.query_pairs(2 * r.max() + extra, output_type="ndarray")
    d = x[cand[:, 0]] - x[cand[:, 1]]
    d -= np.where(per, np.round(d / length) * length, 0.0)
    dist = np.linalg.norm(d, axis=1)
    keep = dist < r[cand[:, 0]] + r[cand[:, 1]] + extra
    return {tuple(sorted(p)) for p in cand[keep]}


def as_set(pairs):
    return {tuple(sorted(p)) for p in pairs}


@pytest.mark.parametrize("periodic", [(False, False, False), (True, True, False), (True, True, True)])
def test_list_matches_brute_force_at_build(periodic):
    sim = wetdem.Simulation(scene_without_none(random_box_scene(n=400, periodic=periodic, phi=0.25)))
    listed = as_set(sim.neighbor_pairs())
    assert listed == brute_pairs(sim, sim.params[5])   # REACH: skin + interaction range
    assert len(listed) == len(sim.neighbor_pairs())    # each pair once


@pytest.mark.parametrize("periodic", [(False, False, False), (True, True, True)])
def test_contacts_match_brute_force_after_many_rebuilds(periodic):
    scene = scene_without_none(random_box_scene(n=400, periodic=periodic, phi=0.25, sort_interval=1))
    sim = wetdem.Simulation(scene)
    sim.particles.velocities = np.random.default_rng(1).normal(0, 0.05, (400, 3))
    builds = sim.neighbor_builds
    for _ in range(10):
        sim.advance(150)
        touching = brute_pairs(sim, 0.0)
        assert as_set(sim.contact_pairs()[0]) == touching
        assert touching <= as_set(sim.neighbor_pairs())
    assert sim.neighbor_builds - builds > 10


def test_history_survives_rebuilds_and_resorting():
    """The same dynamics with a huge skin (no rebuild) and a tiny skin with a re-sort at every rebuild."""
    base = scene_without_none(random_box_scene(n=200, phi=0.25, seed=5, gravity=(0.0, 0.0, -300.0)))
    runs = []
    for skin, interval in ((5e-3, 0), (2e-5, 1)):
        scene = dict(base, simulation=dict(base["simulation"], skin=skin, sort_interval=interval,
                                            steps_per_contact=50))     # round-off grows with dt: 1e-12 at t_c/50
        sim = wetdem.Simulation(scene)
        sim.particles.velocities = np.random.default_rng(2).normal(0, 0.1, (200, 3))
        sim.advance(3000)
        runs.append(sim)
    a, b = runs
    assert b.neighbor_builds > 100 * a.neighbor_builds
    assert a.n_contacts() > 100
    np.testing.assert_allclose(b.particles.positions, a.particles.positions, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.particles.angular_velocities, a.particles.angular_velocities, rtol=1e-6,
                               atol=1e-9)
    pa, xa = a.contact_pairs()
    pb, xb = b.contact_pairs()
    sa = {tuple(p): x * (1 if p[0] < p[1] else -1) for p, x in zip(pa, xa)}
    sb = {tuple(p): x * (1 if p[0] < p[1] else -1) for p, x in zip(pb, xb)}
    key = lambda p: tuple(sorted(p))  # noqa: E731
    sa = {key(p): v for p, v in sa.items()}
    sb = {key(p): v for p, v in sb.items()}
    assert sa.keys() == sb.keys()
    springs_a = np.array([sa[k] for k in sorted(sa)])
    springs_b = np.array([sb[k] for k in sorted(sa)])
    assert np.abs(springs_a).max() > 0
    np.testing.assert_allclose(springs_b, springs_a, rtol=0, atol=1e-12)


def _run_with_build_chunks(scene, chunks, steps):
    """Shake a one-thread run whose neighbour builds split the particles into ``chunks`` parallel
    chunks (the force pass stays one chunk); returns its build count and what the run ends with."""
    from test_liquid import shake
    sim = wetdem.Simulation(scene)
    sim.scratch = sim.scratch._replace(chunk=np.zeros(chunks, np.int64))
    shake(sim, steps, every=100)
    n_pairs = sim.NL.start[-1]
    out = [sim.particles.positions, sim.particles.velocities, sim.particles.angular_velocities,
           sim.NL.start.copy(), sim.NL.j[:n_pairs].copy(), sim.NL.image[:n_pairs].copy(),
           sim.NL.xi[:n_pairs].copy()]
    if sim.wet:
        out += [sim.particles.film_volumes, sim.NL.bridge[:n_pairs].copy(), sim.NL.share[:n_pairs].copy()]
    return sim.neighbor_builds, out


@pytest.mark.parametrize("where", ["periodic-wet", "sector-wet"])
def test_builds_split_into_chunks_give_the_same_bits(where):
    """The neighbour build, the history carry-over and the wet list's pruning run in parallel chunks of
    particles and close the chunks' regions up afterwards: any number of chunks must give the same list
    and so the same trajectory, bit for bit (periodic box with sheared walls and migration; a sector
    cell whose wet cluster crosses the seam)."""
    from test_liquid import shaken_wet_scene
    from test_sector import cell, cluster
    if where == "periodic-wet":
        scene, steps = shaken_wet_scene(), 1500
    else:
        scene = cell(90.0, cluster(), {"mode": "migration", "film_volume": 2e-12, "max_bridge_volume": 4e-12})
        steps = 600
    builds, reference = _run_with_build_chunks(scene, 1, steps)
    assert builds > 5
    for chunks in (2, 3, 5):
        _, result = _run_with_build_chunks(scene, chunks, steps)
        for a, b in zip(reference, result):
            assert np.array_equal(a, b)
