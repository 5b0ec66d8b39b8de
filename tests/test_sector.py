"""The angular-periodic sector of the split-bottom cell: neighbours across the seams against brute force
over rotated images, and particles crossing a seam against the same particles in the full cell."""
import math

import numpy as np
import pytest

import wetdem

R_I, R_O, R_S = 0.02, 0.08, 0.05


def cell(sector_deg, particles, liquid=None, rpm=0.0, walls="smooth", gravity=(0.0, 0.0, -9.81), friction=0.5,
         height=0.05):
    scene = {
        "simulation": {"progress": False, "threads": 1, "gravity": list(gravity), "sort_interval": 3,
                       "steps_per_contact": 50},   # the step counts below are written for t_c/50
        "material": {"friction": friction},
        "geometry": {"kind": "split-bottom", "inner_radius": R_I, "outer_radius": R_O, "split_radius": R_S,
                     "height": height, "sector_deg": sector_deg, "rotation_rpm": rpm, "walls": walls},
        "particles": particles,
    }
    if liquid:
        scene["liquid"] = liquid
    return scene


def cluster(seed=1, drift=-1.0, n_side=(4, 4), spacing=2.05e-3, spin=20.0):
    """Two layers of spheres (r = 1 mm, the upper resting in the pockets of the lower) on the still bottom disc around
    ρ = 35 mm, just on the φ > 0 side of the seam at φ = 0, sliding towards it with a common drift [m/s]
    and random spins [rad/s], so that they cross the seam while they touch each other and the bottom."""
    rng = np.random.default_rng(seed)
    grid = np.stack(np.meshgrid(*[np.arange(k) - (k - 1) / 2 for k in n_side], indexing="ij"), -1).reshape(-1, 2)
    base = np.column_stack([grid * spacing + np.array([0.035, 0.5e-3 + spacing * n_side[1] / 2]),
                            np.full(len(grid), 1e-3)])
    pocket = math.sqrt(4e-6 - (spacing / 2) ** 2) - 1e-6   # height of a sphere resting on two neighbours
    top = base[grid[:, 1] < grid[:, 1].max()] + np.array([0.0, spacing / 2, pocket])
    pos = np.concatenate([base, top])
    vel = np.tile([0.0, drift, 0.0], (len(pos), 1))
    omega = rng.normal(0.0, spin, pos.shape)
    return {"positions": pos.tolist(), "radii": [1e-3] * len(pos), "velocities": vel.tolist(),
            "angular_velocities": omega.tolist()}


def turn(v, angle):
    c, s = math.cos(angle), math.sin(angle)
    out = np.array(v, float)
    out[..., 0], out[..., 1] = c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]
    return out


def unwrap(sector_pos, reference_pos, alpha):
    """Rotation k α (k = −1, 0, 1) of each sector particle that brings it closest to the reference one."""
    best = np.zeros(len(sector_pos), int)
    dist = np.full(len(sector_pos), np.inf)
    for k in (-1, 0, 1):
        d = np.linalg.norm(turn(sector_pos, k * alpha) - reference_pos, axis=1)
        better = d < dist
        best[better], dist[better] = k, d[better]
    return best


def brute_force_pairs(pos, radii, reach, alpha):
    """Every pair (i < j) closer than r_i + r_j + reach directly or through j's image turned by ±α."""
    found = set()
    n = len(pos)
    for k in (-1, 0, 1):
        img = turn(pos, k * alpha)
        d = np.linalg.norm(pos[:, None, :] - img[None, :, :], axis=2)
        cut = radii[:, None] + radii[None, :] + reach
        i, j = np.nonzero((d < cut) & (np.arange(n)[:, None] < np.arange(n)[None, :]))
        found |= set(zip(i.tolist(), j.tolist()))
    return found


@pytest.mark.parametrize("sector_deg", [90.0, 30.0])
def test_neighbours_across_the_seam_match_brute_force(sector_deg):
    n = int(2000 * sector_deg / 90.0)
    parts = {"count": n, "radius_min": 0.8e-3, "radius_max": 1.2e-3}
    sim = wetdem.Simulation(cell(sector_deg, parts, gravity=(0.0, 0.0, -9.81), height=0.008))
    alpha = math.radians(sector_deg)
    sim.particles.velocities = np.random.default_rng(2).normal(0.0, 0.3, (n, 3))
    for _ in range(3):
        sim.advance(400)
        listed = {tuple(sorted(p)) for p in sim.neighbor_pairs().tolist()}
        # the list holds exactly the pairs within reach at its last build (positions then, wrapped)
        pos_build = sim.P.pos_at_build[np.argsort(sim.P.ids)]
        assert brute_force_pairs(pos_build, sim.particles.radii, sim.params[5], alpha) == listed
        assert any(sim.NL.image[:sim.NL.start[-1]] != 13), "no pair across the seam was tested"
        # and every pair touching now is among them
        assert brute_force_pairs(sim.particles.positions, sim.particles.radii, 0.0, alpha) <= listed


def seam_pairs(sim, values):
    n_pairs = sim.NL.start[-1]
    return values[:n_pairs][sim.NL.image[:n_pairs] != 13]


def same_contacts(full, sector, alpha):
    """The touching pairs of both runs agree, with their springs seen from the same particle (turned by
    the sector particle's wrap); returns how many touching pairs cross the seam."""
    k = unwrap(sector.particles.positions, full.particles.positions, alpha)
    full_pairs, full_xi = full.contact_pairs()
    sec_pairs, sec_xi = sector.contact_pairs()
    assert {tuple(sorted(p)) for p in full_pairs.tolist()} == {tuple(sorted(p)) for p in sec_pairs.tolist()}
    spring = {}
    for (a, b), x in zip(full_pairs.tolist(), full_xi):
        spring[(a, b)] = x
        spring[(b, a)] = -x
    for (a, b), x in zip(sec_pairs.tolist(), sec_xi):
        np.testing.assert_allclose(turn(x, k[a] * alpha), spring[(a, b)], atol=1e-12)
    return int(seam_pairs(sector, sector.NL.touch).sum())


@pytest.mark.parametrize("liquid", [None, {"mode": "migration", "film_volume": 2e-12, "max_bridge_volume": 4e-12}])
def test_cluster_crossing_the_seam_moves_as_in_the_full_cell(liquid):
    """The same cluster in the full cell and in a 90° sector whose seam it crosses: positions, velocities
    and spins agree after turning back by the particle's wraps; so do the contacts and their springs, the
    bridges and the films, and the liquid is conserved."""
    full = wetdem.Simulation(cell(360.0, cluster(), liquid))
    sector = wetdem.Simulation(cell(90.0, cluster(), liquid))
    alpha = math.radians(90.0)
    across_contacts = across_bridges = 0
    for _ in range(60):
        full.advance(10)
        sector.advance(10)
        across_contacts += same_contacts(full, sector, alpha)
        if liquid:
            across_bridges += int(np.count_nonzero(seam_pairs(sector, sector.NL.bridge) > 0.0))
            np.testing.assert_allclose(sector.particles.film_volumes, full.particles.film_volumes, rtol=1e-12,
                                       atol=1e-24)
            start_total = len(cluster()["radii"]) * 2e-12
            assert abs(sector.liquid_balance()["total"] - start_total) <= 1e-12 * start_total
    assert across_contacts > 0, "no contact crossed the seam"
    assert not liquid or across_bridges > 0, "no bridge crossed the seam"
    ref = full.particles.positions
    k = unwrap(sector.particles.positions, ref, alpha)
    assert set(k.tolist()) == {-1, 0}, "the cluster should straddle the seam at the end"
    back = np.stack([turn(sector.particles.positions[i], k[i] * alpha) for i in range(len(k))])
    assert np.max(np.abs(back - ref)) < 1e-9
    v_back = np.stack([turn(sector.particles.velocities[i], k[i] * alpha) for i in range(len(k))])
    w_back = np.stack([turn(sector.particles.angular_velocities[i], k[i] * alpha) for i in range(len(k))])
    assert np.max(np.abs(v_back - full.particles.velocities)) < 1e-7
    assert np.max(np.abs(w_back - full.particles.angular_velocities)) < 1e-4


def test_rotating_ring_drags_a_resting_particle_and_the_disc_does_not():
    """Smooth walls: a sphere resting on the ring (r > R_s) feels friction along the ring's surface
    velocity Ω ẑ × r at its contact point and picks up speed in that direction; one resting on the
    still disc (r < R_s) stays at rest."""
    rpm = 60.0
    on_ring = [0.065, 0.0, 1e-3 - 1e-6]
    on_disc = [0.035, 0.0, 1e-3 - 1e-6]
    sim = wetdem.Simulation(cell(360.0, {"positions": [on_ring, on_disc], "radii": [1e-3, 1e-3]}, rpm=rpm))
    sim.advance(200)
    v = sim.particles.velocities
    omega = 2 * math.pi * rpm / 60.0
    assert v[0, 1] > 0.0 and abs(v[0, 1]) > 100 * abs(v[0, 0]), "the ring should drag along +φ (here +y)"
    assert v[0, 1] < omega * 0.065
    np.testing.assert_allclose(v[1, :2], 0.0, atol=1e-12)
    # the Coulomb-limited drag starts with the sliding acceleration μ g (sphere: the rolling part
    # takes over as it spins up, Δv = (2/7) v_wall at the end of sliding)
    assert 0.0 < v[0, 1] <= 0.5 * 9.81 * sim.time * 1.05


def test_rough_ring_carries_particles_and_the_rough_disc_holds_them():
    """Rough walls: particles settled on the rough bottom co-rotate with the ring (ω/Ω → 1 for
    r > R_s + a few d) and stay at rest on the still disc (ω/Ω → 0 for r < R_s − a few d)."""
    parts = {"count": 150, "radius_min": 0.9e-3, "radius_max": 1.1e-3}
    scene = cell(90.0, parts, rpm=30.0, walls="rough", height=0.006)
    sim = wetdem.Simulation(scene)
    carriers = sim.particles.carriers
    assert set(np.unique(carriers).tolist()) == {-1, 0, 1, 2, 3}
    assert np.all(sim.P.inv_mass[sim.P.carrier >= 0] == 0.0)
    sim.run(0.6)
    free = carriers < 0
    pos, vel = sim.particles.positions[free], sim.particles.velocities[free]
    rho = np.hypot(pos[:, 0], pos[:, 1])
    omega_particle = (pos[:, 0] * vel[:, 1] - pos[:, 1] * vel[:, 0]) / rho ** 2
    ratio = omega_particle / (2 * math.pi * 30.0 / 60.0)
    low = pos[:, 2] < 3e-3
    outer = low & (rho > R_S + 4e-3) & (rho < R_O - 4e-3)
    inner = low & (rho < R_S - 4e-3) & (rho > R_I + 4e-3)
    assert outer.sum() >= 5 and inner.sum() >= 5
    assert np.median(ratio[outer]) > 0.9
    assert np.median(np.abs(ratio[inner])) < 0.1


def test_restart_in_a_sector_continues_the_same_trajectory(tmp_path):
    """A state saved while contacts and bridges straddle the seam restarts with its springs in the right
    frames (flipped pairs turned into the other particle's frame): the continued run follows the
    uninterrupted one, and the liquid comes back whole."""
    from wetdem.io.state_file import save_state
    liquid = {"mode": "migration", "film_volume": 2e-12, "max_bridge_volume": 4e-12}
    straight = wetdem.Simulation(cell(90.0, cluster(), liquid))
    straight.advance(420)
    first = wetdem.Simulation(cell(90.0, cluster(), liquid))
    first.advance(200)
    assert seam_pairs(first, first.NL.touch).sum() > 0, "no contact across the seam at the save"
    path = tmp_path / "state.npz"
    save_state(str(path), first)
    resumed_scene = cell(90.0, {"start": str(path)}, liquid)
    resumed = wetdem.Simulation(resumed_scene)
    assert resumed.liquid_balance()["total"] == pytest.approx(first.liquid_balance()["total"], rel=1e-15)
    resumed.advance(220)
    k = unwrap(resumed.particles.positions, straight.particles.positions, math.radians(90.0))
    assert np.all(k == 0)
    np.testing.assert_allclose(resumed.particles.positions, straight.particles.positions, rtol=0, atol=1e-10)
    np.testing.assert_allclose(resumed.particles.film_volumes, straight.particles.film_volumes, rtol=1e-9, atol=1e-22)
