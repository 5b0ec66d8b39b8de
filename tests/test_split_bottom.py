"""The split-bottom cell as a whole: its scene checks, its filling, and (slow) the shear band of the mini
cell against the Fenistein–van Hecke form ω/Ω = ½ + ½ erf((r − R_c)/W)."""
import math
import os
import warnings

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


def surface_sample(sim):
    """Radii ρ [m] and ω/Ω of the free particles in the top fifth of the packing (one snapshot)."""
    free = sim.particles.carriers < 0
    p, v = sim.particles.positions[free], sim.particles.velocities[free]
    rho = np.hypot(p[:, 0], p[:, 1])
    ratio = (p[:, 0] * v[:, 1] - p[:, 1] * v[:, 0]) / rho ** 2 / sim.cell_angular_velocity
    top = p[:, 2] > np.percentile(p[:, 2], 80)
    return rho[top], ratio[top]


def block_mean(values, n_blocks):
    """Mean of a time series of snapshot values and its standard error from ``n_blocks`` consecutive
    block means (blocks longer than the velocity correlation time are about independent). A bin that no
    grain visited is NaN."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)      # the mean of an empty bin
        blocks = np.array([np.nanmean(b, axis=0) for b in np.array_split(np.asarray(values), n_blocks)])
        return np.nanmean(values, axis=0), np.nanstd(blocks, axis=0, ddof=1) / np.sqrt(n_blocks)


@pytest.mark.slow
def test_mini_cell_develops_a_surface_shear_band():
    """After settling and 2 s of shear, the surface flow of the mini cell averaged over the next second
    (40 snapshots) is the Fenistein–van Hecke erf profile: the fitted band centre lies between the inner
    cylinder and the split, the erf describes the binned profile to a few per cent, and inside the band's
    inner flank (r < R_c − 2W) and outside its outer flank (r > R_c + 2W) the grains' mean ω/Ω is the erf's
    (about 0 and 1) within three standard errors of the measured noise (8 block means of the grains pooled
    over each zone) plus the erf's measured misfit (the rms residual of the binned profile). One bin holds
    one or two grains, whose rattling alone gives ω/Ω = ±0.3 in a snapshot; a zone pools 30–200."""
    from wetdem.analysis import erf_profile, fit_erf
    # at t_c/50, where the misfits below were measured (at t_c/30 seed 1's band is 10.6 mm wide and its outer
    # flank r > R_c + 2W lies beyond the outer cylinder)
    sim = wetdem.Simulation(wetdem.load_scene(MINI, {"simulation.progress": False, "simulation.steps_per_contact": 50}))
    sim.run(2.0)
    samples = []
    for _ in range(40):
        sim.run(0.025)
        samples.append(surface_sample(sim))
    geo = sim.scene["geometry"]
    edges = np.linspace(geo["inner_radius"], geo["outer_radius"], 21)
    centres = 0.5 * (edges[1:] + edges[:-1])

    def binned(rho, ratio):
        idx = np.digitize(rho, edges) - 1
        return [ratio[idx == b].mean() if np.any(idx == b) else np.nan for b in range(len(centres))]

    profile, _ = block_mean([binned(*s) for s in samples], 8)
    centre, width = fit_erf(centres, profile)
    assert geo["inner_radius"] < centre < geo["split_radius"]
    assert 0.0 < width < 0.5 * (geo["outer_radius"] - geo["inner_radius"])
    finite = np.isfinite(profile)
    assert finite.sum() >= 15      # the innermost bin, of one grain's width at r = R_i, may stay empty
    misfit = np.sqrt(np.mean((profile[finite] - erf_profile(centres[finite], centre, width)) ** 2))
    # measured for seeds 1 and 2 on one thread: 0.032 and 0.024, against a noise of 0.025 per bin
    assert misfit < 0.1
    for zone in (lambda rho: rho < centre - 2 * width, lambda rho: rho > centre + 2 * width):
        assert all(np.any(zone(rho)) for rho, _ in samples), "a flank of the band holds no grain"
        flow, flow_error = block_mean([ratio[zone(rho)].mean() for rho, ratio in samples], 8)
        model = np.mean([erf_profile(rho[zone(rho)], centre, width).mean() for rho, _ in samples])
        assert abs(flow - model) < 3 * flow_error + misfit, (flow, flow_error, model, misfit)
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
    # the same places up to the sector's image: a grain that crossed a seam since the dry run's last wrap
    # comes back wrapped into the sector (turned by 45°)
    (xw, yw, zw), (xd, yd, zd) = wet.particles.positions.T, dry.particles.positions.T
    assert np.array_equal(zw, zd)
    np.testing.assert_allclose(np.hypot(xw, yw), np.hypot(xd, yd), rtol=1e-14)
    alpha = np.radians(wet.scene["geometry"]["sector_deg"])
    turned = np.remainder(np.arctan2(yw, xw) - np.arctan2(yd, xd) + 0.5 * alpha, alpha) - 0.5 * alpha
    np.testing.assert_allclose(turned, 0.0, atol=1e-12)
    assert wet.n_contacts() == dry.n_contacts() > 0
    assert wet.n_bridges() == wet.n_contacts()
    assert wet.liquid_balance()["total"] == pytest.approx(2e-11 * wet.n_bridges(), rel=1e-12)
    wet.run(0.02)
    assert np.all(wet.particles.velocities[wet.particles.carriers == 0] == 0.0)


def test_dry_rough_walls_neither_give_nor_take_liquid(tmp_path):
    """liquid.rough_walls = "dry": the rough-wall particles start without films and never get any, although
    the free grains bridge to them (each such bridge is fed by the free grain and gives it everything back);
    the liquid total stays the free grains' films. The default ("film") wets the rough grains too, and a dry-
    rough run refuses a saved state whose rough grains hold film."""
    from wetdem.io.state_file import save_state
    over = {"particles.count": 400, "particles.settle_max_time": 0.1, "simulation.progress": False}
    sims = {}
    for rough in ("film", "dry"):
        sim = wetdem.Simulation(wetdem.load_scene(MINI, dict(over, **{"liquid.rough_walls": rough})))
        start = sim.liquid_balance()["total"]
        rough_rows = sim.particles.carriers >= 0
        films = []
        for _ in range(4):
            sim.run(0.02)
            films.append(sim.particles.film_volumes[rough_rows].sum())
        pairs, volumes = sim.bridges()
        to_rough = rough_rows[pairs].any(axis=1)
        assert to_rough.sum() > 10 and np.all(volumes[to_rough] > 0)
        assert sim.liquid_balance()["total"] == pytest.approx(start, rel=1e-12)
        sims[rough] = (sim, start, films)
    assert min(sims["film"][2]) > 0
    dry, start, films = sims["dry"]
    assert max(films) == 0.0
    free = dry.particles.carriers < 0
    radii = dry.particles.radii
    expected = dry.scene["liquid"]["water_content"] * np.sum(4 / 3 * np.pi * radii[free] ** 3)
    assert start == pytest.approx(expected, rel=1e-12)
    path = str(tmp_path / "film.npz")
    save_state(path, sims["film"][0])
    with pytest.raises(SceneError, match="liquid.rough_walls.*rough-wall particles hold"):
        wetdem.Simulation(wetdem.load_scene(MINI, dict(over, **{"liquid.rough_walls": "dry", "particles.start": path,
                                                               "particles.settle": False})))
