"""The split-bottom cell as a whole: its scene checks, its filling, and (slow) the shear band of the mini
cell against the Fenistein–van Hecke form ω/Ω = ½ + ½ erf((r − R_c)/W)."""
import math
import os

import numpy as np
import pytest

import wetdem
from wetdem.errors import SceneError

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MINI = os.path.join(ROOT, "models", "split-bottom-mini.toml")


@pytest.mark.parametrize("key, value, words", [
    ("geometry.split_radius", 0.06, "below outer_radius"),
    ("geometry.split_radius", 0.005, "exceed inner_radius"),
    ("geometry.sector_deg", 50.0, "divide 360"),
    ("geometry.sector_deg", 10.0, "too narrow"),
    ("geometry.rotation_rate", 0.01, "exactly one"),
])
def test_bad_cell_keys_are_refused_by_name(key, value, words):
    with pytest.raises(SceneError) as err:
        wetdem.Simulation(wetdem.load_scene(MINI, {key: value, "particles.count": 100, "simulation.progress": False,
                                                   "particles.settle": False}))
    assert key in str(err.value) and words in str(err.value)


def test_filling_places_rough_layers_on_their_walls_without_overlap():
    sim = wetdem.Simulation(wetdem.load_scene(MINI, {"particles.count": 600, "particles.settle": False,
                                                     "simulation.progress": False}))
    geo = sim.scene["geometry"]
    pos, radii, carriers = sim.particles.positions, sim.particles.radii, sim.particles.carriers
    rho = np.hypot(pos[:, 0], pos[:, 1])
    phi = np.arctan2(pos[:, 1], pos[:, 0])
    assert np.all((phi >= 0) & (phi < math.radians(geo["sector_deg"])))
    r = radii[carriers >= 0]
    np.testing.assert_allclose(pos[carriers == 0, 2], r[:np.sum(carriers == 0)] * 0 + radii[carriers == 0])
    assert np.all(rho[carriers == 0] < geo["split_radius"]) and np.all(rho[carriers == 1] >= geo["split_radius"])
    np.testing.assert_allclose(rho[carriers == 2], geo["inner_radius"] + radii[carriers == 2])
    np.testing.assert_allclose(rho[carriers == 3], geo["outer_radius"] - radii[carriers == 3])
    free = carriers < 0
    assert free.sum() == 600
    from scipy.spatial import cKDTree
    tree = cKDTree(pos)
    for i, j in tree.query_pairs(2 * radii.max()):
        if free[i] or free[j]:
            assert np.linalg.norm(pos[i] - pos[j]) >= radii[i] + radii[j] - 1e-12


def surface_profile(sim, n_bins=20):
    """ω/Ω of the free particles in the top fifth of the packing, binned in r (from the particles)."""
    free = sim.particles.carriers < 0
    p, v = sim.particles.positions[free], sim.particles.velocities[free]
    rho = np.hypot(p[:, 0], p[:, 1])
    ratio = (p[:, 0] * v[:, 1] - p[:, 1] * v[:, 0]) / rho ** 2 / sim.cell_angular_velocity
    top = p[:, 2] > np.percentile(p[:, 2], 80)
    geo = sim.scene["geometry"]
    edges = np.linspace(geo["inner_radius"], geo["outer_radius"], n_bins + 1)
    idx = np.digitize(rho[top], edges) - 1
    centres = 0.5 * (edges[1:] + edges[:-1])
    mean = np.array([ratio[top][idx == b].mean() if np.any(idx == b) else np.nan for b in range(n_bins)])
    return centres, mean


@pytest.mark.slow
def test_mini_cell_develops_a_surface_shear_band():
    """After settling and 3 s of shear the surface flow of the mini cell is the erf profile: a band centre
    between the inner cylinder and the split, at rest next to the inner cylinder, co-rotating next to the
    outer one, and the profile close to the fitted erf."""
    from wetdem.analysis import erf_profile, fit_erf
    sim = wetdem.Simulation(wetdem.load_scene(MINI, {"simulation.progress": False}))
    sim.run(2.0)
    profiles = []
    for _ in range(10):
        sim.run(0.1)
        profiles.append(surface_profile(sim)[1])
    r, ratio = surface_profile(sim)[0], np.nanmean(profiles, axis=0)
    centre, width = fit_erf(r, ratio)
    geo = sim.scene["geometry"]
    assert geo["inner_radius"] < centre < geo["split_radius"]
    assert 0.0 < width < 0.5 * (geo["outer_radius"] - geo["inner_radius"])
    finite = np.isfinite(ratio)
    assert finite.sum() >= 10
    inner, outer = ratio[finite][0], ratio[finite][-1]   # next to the still inner and the turning outer cylinder
    assert abs(inner) < 0.1 and abs(outer - 1.0) < 0.1
    residual = ratio[finite] - erf_profile(r[finite], centre, width)
    assert np.sqrt(np.mean(residual ** 2)) < 0.1
    assert sim.liquid_balance()["total"] == pytest.approx(sim.scene["liquid"]["water_content"]
                                                         * np.sum(4 / 3 * np.pi * sim.particles.radii ** 3), rel=1e-12)


def test_settled_cell_restarts_at_another_liquid_setting(tmp_path):
    """Fill and settle a small dry cell, save it, and start a fixed-volume run from it: every existing
    contact gets its bridge, the rough walls stay rough, and the liquid is what the bridges hold."""
    from wetdem.io.state_file import save_state
    dry = wetdem.Simulation(wetdem.load_scene(MINI, {"particles.count": 400, "liquid.mode": "none",
                                                     "particles.settle_max_time": 0.15,
                                                     "simulation.progress": False}))
    path = tmp_path / "settled.npz"
    save_state(str(path), dry)
    wet = wetdem.Simulation(wetdem.load_scene(MINI, {"particles.start": str(path), "particles.settle": False,
                                                     "liquid.mode": "fixed", "liquid.bridge_volume": 2e-11,
                                                     "simulation.progress": False}))
    assert np.array_equal(wet.particles.carriers, dry.particles.carriers)
    assert np.array_equal(wet.particles.positions, dry.particles.positions)
    assert wet.n_contacts() == dry.n_contacts() > 0
    assert wet.n_bridges() == wet.n_contacts()
    assert wet.liquid_balance()["total"] == pytest.approx(2e-11 * wet.n_bridges(), rel=1e-12)
    wet.run(0.02)
    assert np.all(wet.particles.velocities[wet.particles.carriers == 0] == 0.0)
