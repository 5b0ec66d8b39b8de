"""Coarse-grained fields: integrals equal particle sums, lattices, P(Z), contact points, netCDF round trip.

Every expected value is computed here from the particle arrays (sums, brute-force distances, explicit
geometry), never copied from the code's output.
"""
import math
import os
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

import wetdem
from wetdem.errors import SceneError
from wetdem.fields import MIRROR, OPEN, PERIODIC, FieldAccumulator, FieldGrid, FieldRecorder, fields_dataset
from wetdem.io.cf import encode
from wetdem.io.fields_file import write_fields

from scenes import placed_scene, run_cli

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONTRACT = ("solid_fraction", "omega_ratio", "water_content", "water_content_film", "water_content_bridge",
            "liquid_volume", "coordination_number", "wet_coordination_number", "contact_number_probability")


def half_list(n, pairs):
    """CSR half list (i < j) of the given pairs, sorted, as sim.NL holds it; returns start, partner, order."""
    pairs = np.sort(np.asarray(pairs, np.int64).reshape(-1, 2), axis=1)
    order = np.lexsort((pairs[:, 1], pairs[:, 0]))
    pairs = pairs[order]
    start = np.zeros(n + 1, np.int64)
    start[1:] = np.cumsum(np.bincount(pairs[:, 0], minlength=n))
    return start, pairs[:, 1].astype(np.int32), pairs


def random_snapshot(n=400, seed=1, box=(0.0, 0.02), n_fixed=20, n_walls=2):
    """Random particles (some fixed), films, wall bridges and a random set of bridged / touching pairs."""
    rng = np.random.default_rng(seed)
    lo, hi = box
    pos = rng.uniform(lo, hi, (n, 3))
    radius = rng.uniform(0.4e-3, 0.6e-3, n)
    mass = 2000.0 * 4.0 / 3.0 * np.pi * radius ** 3
    inv_mass = 1.0 / mass
    inv_mass[rng.choice(n, n_fixed, replace=False)] = 0.0
    vel = rng.normal(0.0, 0.1, (n, 3))
    film = rng.uniform(0.0, 1e-11, n)
    wall_bridge = rng.uniform(0.0, 1e-12, (n, n_walls)) * (rng.random((n, n_walls)) < 0.2)
    # near pairs: every pair closer than 3 mm, a random half bridged, touching when overlapping
    d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
    i, j = np.nonzero(np.triu(d < 3e-3, 1))
    start, partner, pairs = half_list(n, np.stack([i, j], axis=1))
    dist = np.linalg.norm(pos[pairs[:, 0]] - pos[pairs[:, 1]], axis=1)
    touch = (dist < radius[pairs[:, 0]] + radius[pairs[:, 1]]).astype(np.uint8)
    bridge = np.where(rng.random(len(pairs)) < 0.5, rng.uniform(1e-12, 2e-11, len(pairs)), 0.0)
    return dict(pos=pos, vel=vel, radius=radius, inv_mass=inv_mass, film=film, wall_bridge=wall_bridge,
                start=start, partner=partner, touch=touch, bridge=bridge), pairs


def contact_points(s, pairs):
    """Independent contact points: on the line of centres at r_i + gap/2 from i."""
    pi, pj = s["pos"][pairs[:, 0]], s["pos"][pairs[:, 1]]
    ri, rj = s["radius"][pairs[:, 0]], s["radius"][pairs[:, 1]]
    d = pj - pi
    dist = np.linalg.norm(d, axis=1)
    return pi + d * ((ri + 0.5 * (dist - ri - rj)) / dist)[:, None]


def particle_sums(s, pairs, inside=None, bridge_inside=None):
    moving = s["inv_mass"] > 0
    sel = moving if inside is None else moving & inside
    m = 1.0 / np.where(moving, s["inv_mass"], 1.0)
    bridged = (s["bridge"] > 0) & (moving[pairs[:, 0]] | moving[pairs[:, 1]])
    if bridge_inside is not None:
        bridged &= bridge_inside
    return dict(volume=np.sum(4 / 3 * np.pi * s["radius"][sel] ** 3), mass=np.sum(m[sel]),
                momentum=np.sum(m[sel, None] * s["vel"][sel], axis=0),
                liquid=np.sum(s["film"][sel]) + np.sum(s["wall_bridge"][sel]) + np.sum(s["bridge"][bridged]))


def integrals(ds):
    vol = ds["bin_volume"]
    return dict(volume=float((ds["solid_fraction"] * vol).sum()), mass=float((ds["mass_density"] * vol).sum()),
                momentum=np.array([float((ds["momentum_density"].sel(component=c) * vol).sum()) for c in "xyz"]),
                liquid=float(ds["liquid_volume"].sum()))


def assert_sums(ds, expected, rtol=1e-12):
    got = integrals(ds)
    for key in ("volume", "mass", "liquid"):
        assert got[key] == pytest.approx(expected[key], rel=rtol, abs=0.0), key
    scale = np.abs(expected["momentum"]).max()
    np.testing.assert_allclose(got["momentum"], expected["momentum"], rtol=0, atol=rtol * scale * 10)


def snapshot_dataset(grid, s, n_repeat=1, **kw):
    acc = FieldAccumulator(grid, len(s["radius"]))
    for _ in range(n_repeat):
        acc.add(s["pos"], s["vel"], s["radius"], s["inv_mass"], s["film"], s["wall_bridge"], s["start"],
                s["partner"], None, s["touch"], s["bridge"])
    return fields_dataset(grid, acc, **kw)


# ---- integrals = particle sums -------------------------------------------------------------------------
@pytest.mark.parametrize("coords", ["xyz", "xz"])
def test_centre_binning_integrals_equal_particle_sums(coords):
    s, pairs = random_snapshot()
    # a grid over part of the particles: only those (and contact points) inside count
    lo, hi = [0.003, 0.0, 0.002], [0.017, 0.02, 0.015]
    grid = FieldGrid(coords, list(zip(lo, hi)), [7, 5, 9], "centre")
    inside = np.all((s["pos"] >= lo) & (s["pos"] < hi), axis=1)
    cp = contact_points(s, pairs)
    cp_inside = np.all((cp >= lo) & (cp < hi), axis=1)
    assert 0 < inside.sum() < len(inside)
    ds = snapshot_dataset(grid, s, n_repeat=3)
    assert_sums(ds, particle_sums(s, pairs, inside, cp_inside))


@pytest.mark.parametrize("method", ["gaussian", "lucy"])
@pytest.mark.parametrize("coords", ["xyz", "xz"])
def test_kernel_integrals_equal_particle_sums_when_support_inside(method, coords):
    s, pairs = random_snapshot()
    width = 0.8e-3
    cut = 3 * width if method == "gaussian" else 2 * width
    grid = FieldGrid(coords, [(-0.005, 0.025)] * 3, [17, 13, 15], method, width)
    # every particle and contact point lies further than the cut-off from the open edges
    assert s["pos"].min() - cut > -0.005 and s["pos"].max() + cut < 0.025
    ds = snapshot_dataset(grid, s)
    assert_sums(ds, particle_sums(s, pairs))
    # and the kernel spreads: more bins are occupied than with centre binning
    centre = snapshot_dataset(FieldGrid(coords, [(-0.005, 0.025)] * 3, [17, 13, 15], "centre"), s)
    assert (ds["solid_fraction"] > 0).sum() > (centre["solid_fraction"] > 0).sum()


@pytest.mark.parametrize("method", ["gaussian", "lucy", "centre"])
def test_mirror_edges_keep_sums_exact_at_walls(method):
    """Particles touching the walls of the binned box: mirrored kernel weight keeps every sum exact; with
    open edges the kernel leaks out (so the comparison can fail)."""
    s, pairs = random_snapshot(box=(0.0005, 0.0195))
    box = [(0.0, 0.02)] * 3
    mirror = FieldGrid("xyz", box, [10, 10, 10], method, 1e-3, bounds=[[MIRROR, MIRROR]] * 3)
    assert_sums(snapshot_dataset(mirror, s), particle_sums(s, pairs))
    if method != "centre":
        open_grid = FieldGrid("xyz", box, [10, 10, 10], method, 1e-3, bounds=[[OPEN, OPEN]] * 3)
        leaked = integrals(snapshot_dataset(open_grid, s))
        assert leaked["volume"] < 0.99 * particle_sums(s, pairs)["volume"]


def test_periodic_edges_wrap_kernels_and_contact_points():
    """A periodic box: centres outside the box are wrapped, kernel weight across an edge goes to the other
    side, a bridge through the periodic image has its liquid at the wrapped contact point."""
    L = 0.02
    h = L / 10
    pos = np.array([[L - 0.3 * h, 0.5 * L, 0.5 * L], [0.3 * h, 0.5 * L, 0.5 * L], [L + 0.2 * h, 0.3 * L, 0.4 * L]])
    radius = np.array([0.4 * h, 0.4 * h, 0.3 * h])
    inv_mass = 1.0 / (2000.0 * 4 / 3 * np.pi * radius ** 3)
    vel = np.zeros((3, 3))
    film = np.array([1e-12, 2e-12, 3e-12])
    start = np.array([0, 1, 1, 1])
    partner = np.array([1], np.int32)
    image = np.array([(1 + 1) * 9 + (0 + 1) * 3 + (0 + 1)], np.int8)    # j seen from i shifted by +L in x
    bridge = np.array([5e-12])
    from wetdem.state import box_periodic
    per = box_periodic(np.zeros(3), np.array([L, L, L]), [1, 0, 0])
    wrap = (np.zeros(3), np.array([L, 0.0, 0.0]))
    for method in ("centre", "gaussian"):
        grid = FieldGrid("xyz", [(0.0, L)] * 3, [10, 10, 10], method, 0.5 * h,
                         bounds=[[PERIODIC, PERIODIC], [OPEN, OPEN], [OPEN, OPEN]], wrap=wrap)
        acc = FieldAccumulator(grid, 3)
        acc.add(pos, vel, radius, inv_mass, film, None, start, partner, image, np.ones(1, np.uint8), bridge,
                per.rotation, per.shift)
        ds = fields_dataset(grid, acc)
        assert float(ds["liquid_volume"].sum()) == pytest.approx(film.sum() + bridge.sum(), rel=1e-13)
        if method == "centre":
            # contact point: x_i + (r_i + gap/2) toward x_j + L → x = L − 0.3h + 0.3h = L → wraps to bin 0
            bv = ds["liquid_volume_bridge"].squeeze()
            xp = (L - 0.3 * h) + 0.3 * h
            k = int(math.floor((xp % L) / h))
            assert float(bv.isel(x=k, y=5, z=5)) == pytest.approx(bridge[0], rel=1e-13)
            film_bins = ds["liquid_volume_film"].squeeze()
            assert float(film_bins.isel(x=9, y=5, z=5)) == pytest.approx(film[0])
            assert float(film_bins.isel(x=0, y=5, z=5)) == pytest.approx(film[1])
            assert float(film_bins.isel(x=0, y=3, z=4)) == pytest.approx(film[2])   # wrapped from x = L + 0.2h


def test_bridge_liquid_sits_at_the_contact_point():
    """Centre binning: the bridge liquid goes to the bin of x_i + n (r_i + s/2), not to either centre."""
    h = 1e-3
    pos = np.array([[0.5 * h, 0.5 * h, 0.5 * h], [3.3 * h, 0.5 * h, 0.5 * h]])
    # gap s = 2.8 h − 1.4 h = 1.4 h: the contact point x = 0.5 h + 1.2 h + 0.7 h = 2.4 h (bin 2), while the
    # surface of i (1.7 h) and the midpoint of the centres (1.9 h) lie in bin 1
    radius = np.array([1.2 * h, 0.2 * h])
    inv_mass = np.ones(2)
    grid = FieldGrid("xyz", [(0.0, 4 * h), (0.0, h), (0.0, h)], [4, 1, 1], "centre")
    acc = FieldAccumulator(grid, 2)
    acc.add(pos, np.zeros((2, 3)), radius, inv_mass, np.array([1.0, 2.0]), None, np.array([0, 1, 1]),
            np.array([1], np.int32), None, np.zeros(1, np.uint8), np.array([7.0]))
    ds = fields_dataset(grid, acc)
    np.testing.assert_array_equal(ds["liquid_volume_bridge"].values.ravel(), [0.0, 0.0, 7.0, 0.0])
    np.testing.assert_array_equal(ds["liquid_volume_film"].values.ravel(), [1.0, 0.0, 0.0, 2.0])
    np.testing.assert_array_equal(ds["wet_coordination_number"].values.ravel(), [1.0, np.nan, np.nan, 1.0])
    np.testing.assert_array_equal(ds["coordination_number"].values.ravel(), [0.0, np.nan, np.nan, 0.0])


def test_grain_liquid_puts_each_grains_own_liquid_at_its_centre():
    """Centre binning, random shares: each bin's grain liquid is Σ over the moving grains whose centre lies in it
    of film + wall bridges + the grain's shares of its bridges (a fixed grain's shares are left out), summed here
    by brute force; without shares each side holds half; a dry snapshot has none."""
    s, pairs = random_snapshot()
    rng = np.random.default_rng(7)
    part = rng.uniform(0.0, 1.0, len(pairs))
    share = np.stack([part * s["bridge"], (1.0 - part) * s["bridge"]], axis=1)
    grid = FieldGrid("xyz", [(0.0, 0.02)] * 3, [4, 3, 5], "centre")
    moving = s["inv_mass"] > 0

    def expected(sh):
        own = s["film"] + s["wall_bridge"].sum(axis=1)
        np.add.at(own, pairs[:, 0], sh[:, 0])
        np.add.at(own, pairs[:, 1], sh[:, 1])
        cell = np.minimum((s["pos"] / (0.02 / np.array([4, 3, 5]))).astype(int), [3, 2, 4])
        out = np.zeros((4, 3, 5))
        np.add.at(out, tuple(cell[moving].T), own[moving])
        return out

    for sh, given in ((share, share), (0.5 * s["bridge"][:, None] * np.ones(2), None)):
        acc = FieldAccumulator(grid, len(s["radius"]))
        acc.add(s["pos"], s["vel"], s["radius"], s["inv_mass"], s["film"], s["wall_bridge"], s["start"],
                s["partner"], None, s["touch"], s["bridge"], share=given)
        ds = fields_dataset(grid, acc)
        got = ds["liquid_volume_grain"].isel(bridge_volume=0).transpose("x", "y", "z").values
        np.testing.assert_allclose(got, expected(sh), rtol=1e-12, atol=0.0)
        # a fixed grain's share is what separates the two totals: the bridge liquid counts whole at the contact
        lost = share[:, 1][~moving[pairs[:, 1]]].sum() + share[:, 0][~moving[pairs[:, 0]]].sum() if given is share \
            else 0.5 * (s["bridge"][~moving[pairs[:, 1]]].sum() + s["bridge"][~moving[pairs[:, 0]]].sum())
        both_fixed = ~moving[pairs[:, 0]] & ~moving[pairs[:, 1]]
        lost -= s["bridge"][both_fixed].sum()       # a bridge between two fixed grains is in neither
        assert float(ds["liquid_volume_grain"].sum()) == pytest.approx(float(ds["liquid_volume"].sum()) - lost,
                                                                        rel=1e-12)
        assert lost > 0
    dry = FieldAccumulator(grid, len(s["radius"]))
    dry.add(s["pos"], s["vel"], s["radius"], s["inv_mass"])
    assert float(fields_dataset(grid, dry)["liquid_volume_grain"].sum()) == 0.0


def test_a_recorder_pickled_before_the_grain_liquid_channel_reads_back_with_it_unknown():
    """An accumulator pickled with the older channel layout (no grain_liquid) reads back with every other channel
    where it was, grain_liquid NaN in the windows that had snapshots and 0 in those still to come."""
    import pickle

    from wetdem.fields import GRAIN_LIQUID, N_CHANNELS_BEFORE_GRAIN_LIQUID
    s, _ = random_snapshot(n=50)
    grid = FieldGrid("xyz", [(0.0, 0.02)] * 3, [2, 2, 2], "centre")
    acc = FieldAccumulator(grid, 50, windows=2)
    acc.add(s["pos"], s["vel"], s["radius"], s["inv_mass"], s["film"], window=0)
    state = acc.__getstate__()
    state["acc"] = np.delete(acc.acc, GRAIN_LIQUID, axis=-1)
    assert state["acc"].shape[-1] == N_CHANNELS_BEFORE_GRAIN_LIQUID
    old = FieldAccumulator.__new__(FieldAccumulator)
    old.__setstate__(pickle.loads(pickle.dumps(state)))
    assert old.acc.shape == acc.acc.shape
    others = np.delete(np.arange(acc.acc.shape[-1]), GRAIN_LIQUID)
    np.testing.assert_array_equal(old.acc[..., others], acc.acc[..., others])
    assert np.isnan(old.acc[0, :, GRAIN_LIQUID]).all() and (old.acc[1, :, GRAIN_LIQUID] == 0).all()
    old.add(s["pos"], s["vel"], s["radius"], s["inv_mass"], s["film"], window=1)
    np.testing.assert_allclose(old.acc[1, :, GRAIN_LIQUID].sum(), s["film"][s["inv_mass"] > 0].sum(), rtol=1e-12)


def test_sector_image_bridge_uses_the_rotated_partner():
    """A bridge across the seam of a 90° sector: j's image is j rotated by +α; the contact point's radius
    decides the (r, z) bin."""
    from wetdem.state import ROTATE_ON, sector_periodic
    alpha = math.pi / 2
    per = sector_periodic(alpha)
    ri, rj = 1.0e-3, 1.5e-3
    pi = np.array([0.02 * math.cos(alpha - 0.02), 0.02 * math.sin(alpha - 0.02), 0.005])
    pj = np.array([0.026 * math.cos(0.03), 0.026 * math.sin(0.03), 0.006])
    cj = np.array([math.cos(alpha) * pj[0] - math.sin(alpha) * pj[1], math.sin(alpha) * pj[0] + math.cos(alpha) * pj[1],
                   pj[2]])
    d = cj - pi
    dist = np.linalg.norm(d)
    point = pi + d / dist * (ri + 0.5 * (dist - ri - rj))
    grid = FieldGrid("rz", [(0.01, 0.04), (0.0, alpha), (0.0, 0.01)], [30, 1, 10], "centre")
    acc = FieldAccumulator(grid, 2)
    acc.add(np.array([pi, pj]), np.zeros((2, 3)), np.array([ri, rj]), np.ones(2), np.zeros(2), None,
            np.array([0, 1, 1]), np.array([1], np.int32), np.array([ROTATE_ON], np.int8), np.zeros(1, np.uint8),
            np.array([3.0]), per.rotation, per.shift)
    ds = fields_dataset(grid, acc)
    bv = ds["liquid_volume_bridge"].squeeze()
    kr = int((math.hypot(point[0], point[1]) - 0.01) // 1e-3)
    kz = int(point[2] // 1e-3)
    assert float(bv.isel(r=kr, z=kz)) == 3.0
    assert float(bv.sum()) == 3.0


# ---- cylindrical bins ----------------------------------------------------------------------------------
def annulus_particles(n, r_in, r_out, height, alpha, seed=2):
    rng = np.random.default_rng(seed)
    r = np.sqrt(rng.uniform(r_in ** 2, r_out ** 2, n))
    phi = rng.uniform(0, alpha, n)
    z = rng.uniform(0, height, n)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


@pytest.mark.parametrize("method", ["centre", "gaussian", "lucy"])
def test_cylindrical_bins_integrals_and_rigid_rotation(method):
    alpha = math.radians(90.0)
    w = 1e-3
    pos = annulus_particles(600, 0.03, 0.07, 0.02, alpha)
    n = len(pos)
    radius = np.full(n, 0.8e-3)
    inv_mass = 1.0 / (2000.0 * 4 / 3 * np.pi * radius ** 3)
    omega0 = 0.7
    vel = np.stack([-omega0 * pos[:, 1], omega0 * pos[:, 0], np.full(n, 0.01)], axis=1)
    film = np.full(n, 2e-12)
    grid = FieldGrid("rz", [(0.02, 0.08), (0.0, alpha), (-0.01, 0.03)], [30, 1, 20], method, w)
    acc = FieldAccumulator(grid, n)
    acc.add(pos, vel, radius, inv_mass, film)
    ds = fields_dataset(grid, acc, omega=omega0)
    # bin volumes: annuli times α/2π, summing to the sector's volume
    assert float(ds["bin_volume"].sum()) == pytest.approx(0.5 * alpha * (0.08 ** 2 - 0.02 ** 2) * 0.04, rel=1e-13)
    e = np.linspace(0.02, 0.08, 31)
    np.testing.assert_allclose(ds["bin_volume"].isel(z=0).values, 0.5 * alpha * (e[1:] ** 2 - e[:-1] ** 2) * 0.002)
    vol = ds["bin_volume"]
    assert float((ds["solid_fraction"] * vol).sum()) == pytest.approx(n * 4 / 3 * np.pi * 0.8e-3 ** 3, rel=1e-12)
    assert float(ds["liquid_volume"].sum()) == pytest.approx(film.sum(), rel=1e-12)
    m = 1.0 / inv_mass
    assert float((ds["momentum_density"].sel(component="z") * vol).sum()) == pytest.approx(
        np.sum(m * 0.01), rel=1e-12)
    # rigid rotation: omega = Ω everywhere there are particles, v_r = 0
    occupied = ds["mass_density"] > 0
    np.testing.assert_allclose(ds["omega_ratio"].where(occupied).values[occupied.values], 1.0, rtol=1e-12)
    np.testing.assert_allclose(ds["velocity"].sel(component="r").where(occupied).values[occupied.values], 0.0, atol=1e-15)
    if method == "centre":
        # v_phi of a bin = mass-weighted mean of omega0 r_p over its particles
        r_p = np.hypot(pos[:, 0], pos[:, 1])
        k = ((r_p - 0.02) // 0.002).astype(int), ((pos[:, 2] + 0.01) // 0.002).astype(int)
        sel = (k[0] == 10) & (k[1] == 8)
        expected = np.sum(m[sel] * omega0 * r_p[sel]) / np.sum(m[sel])
        assert float(ds["velocity"].sel(component="phi").squeeze().isel(r=10, z=8)) == pytest.approx(expected, rel=1e-12)
        phi_expected = np.sum(4 / 3 * np.pi * radius[sel] ** 3) / (0.5 * alpha * (e[11] ** 2 - e[10] ** 2) * 0.002)
        assert float(ds["solid_fraction"].squeeze().isel(r=10, z=8)) == pytest.approx(phi_expected, rel=1e-12)


# ---- coordination number, P(Z) ---------------------------------------------------------------------------
def lattice(kind, cells, r):
    """Touching simple-cubic or FCC lattice (nearest neighbours at 2r(1 − 1e-6): they overlap a little)."""
    d = 2 * r * (1 - 1e-6)
    if kind == "sc":
        a, basis = d, [(0, 0, 0)]
    else:
        a, basis = d * math.sqrt(2), [(0, 0, 0), (0.5, 0.5, 0), (0.5, 0, 0.5), (0, 0.5, 0.5)]
    pts = [(np.array(c) + b) * a for c in np.ndindex(cells, cells, cells) for b in basis]
    return np.array(pts), a * cells


@pytest.mark.parametrize("kind, z_bulk", [("sc", 6), ("fcc", 12)])
def test_coordination_number_of_a_touching_lattice(kind, z_bulk):
    r = 1e-3
    pos, edge = lattice(kind, 6, r)
    n = len(pos)
    scene = placed_scene(pos, [r] * n)
    sim = wetdem.Simulation(wetdem.load_scene(scene))
    # brute force: pairs closer than 2r
    dist = np.linalg.norm(pos[:, None] - pos[None], axis=2)
    z_brute = ((dist < 2 * r) & ~np.eye(n, dtype=bool)).sum(axis=1)
    assert sim.n_contacts() == z_brute.sum() // 2
    lo, hi = pos.min() - r, pos.max() + r
    bins = 4
    grid = FieldGrid("xyz", [(lo, hi)] * 3, [bins] * 3, "centre")
    acc = FieldAccumulator(grid, n)
    acc.add_simulation(sim)
    ds = fields_dataset(grid, acc)
    # per-bin mean of the brute-force Z by centre bin (user order = stored order before any re-sort: use ids)
    user_pos = sim.particles.positions
    k = np.floor((user_pos - lo) / ((hi - lo) / bins)).astype(int)
    flat = (k[:, 0] * bins + k[:, 1]) * bins + k[:, 2]
    expected = np.bincount(flat, weights=z_brute, minlength=bins ** 3) / np.bincount(flat, minlength=bins ** 3)
    np.testing.assert_allclose(ds["coordination_number"].values.ravel(), expected, rtol=1e-13)
    # particles whose neighbours are all inside the lattice have the lattice's Z
    interior = np.all((pos > pos.min() + 0.1 * r) & (pos < pos.max() - 0.1 * r), axis=1)
    assert np.all(z_brute[interior] == z_bulk)
    # P(Z) over all particles: the brute-force histogram, summing to 1
    p = ds["contact_number_probability"].sel(zone="all").squeeze().values
    assert p.sum() == pytest.approx(1.0, abs=1e-14)
    np.testing.assert_allclose(p[:13], np.bincount(z_brute, minlength=13)[:13] / n, rtol=1e-13)
    assert np.isnan(ds["contact_number_probability"].sel(zone="band")).all()    # no band in a box


def test_contact_number_probability_in_and_outside_the_band():
    """A synthetic split-bottom profile ω/Ω = ½ + ½ erf((r − R_c)/W): the band found by the fit, and P(Z)
    split into band + outside = all (every height fits), each summing to 1."""
    alpha = math.radians(30.0)
    rng = np.random.default_rng(5)
    pos = annulus_particles(4000, 0.015, 0.11, 0.03, alpha, seed=5)
    n = len(pos)
    r_p = np.hypot(pos[:, 0], pos[:, 1])
    r_c, width = 0.06, 0.01
    from scipy.special import erf
    ratio = 0.5 + 0.5 * erf((r_p - r_c) / width)
    omega_cell = 0.3
    vel = np.stack([-omega_cell * ratio * pos[:, 1], omega_cell * ratio * pos[:, 0], np.zeros(n)], axis=1)
    radius = np.full(n, 1e-3)
    # random contact numbers through a random pair list
    pairs = np.unique(np.sort(rng.integers(0, n, (6000, 2)), axis=1), axis=0)
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    start, partner, pairs = half_list(n, pairs)
    touch = (rng.random(len(pairs)) < 0.7).astype(np.uint8)
    z_p = np.bincount(pairs[touch == 1].ravel(), minlength=n)
    grid = FieldGrid("rz", [(0.015, 0.11), (0.0, alpha), (0.0, 0.03)], [19, 1, 3], "centre")
    acc = FieldAccumulator(grid, n)
    film = rng.uniform(0.0, 1e-11, n)
    acc.add(pos, vel, radius, np.ones(n), film, None, start, partner, None, touch)
    ds = fields_dataset(grid, acc, omega=omega_cell)
    centre = ds["band_centre"].squeeze().values
    fitted_w = ds["band_width"].squeeze().values
    np.testing.assert_allclose(centre, r_c, atol=0.003)
    np.testing.assert_allclose(fitted_w, width, rtol=0.3)
    counts = ds["contact_number_count"].squeeze()
    np.testing.assert_array_equal(counts.sel(zone="band") + counts.sel(zone="outside"), counts.sel(zone="all"))
    np.testing.assert_array_equal(counts.sel(zone="all")[:20], np.bincount(z_p, minlength=20)[:20])
    # band particles: centre bin's r within the fitted band at the bin's height
    kr = ((r_p - 0.015) // 0.005).astype(int)
    kz = (pos[:, 2] // 0.01).astype(int)
    r_bin = 0.015 + 0.005 * (kr + 0.5)
    in_band = np.abs(r_bin - centre[kz]) < fitted_w[kz]
    np.testing.assert_array_equal(counts.sel(zone="band")[:20], np.bincount(z_p[in_band], minlength=20)[:20])
    for zone in ("all", "band", "outside"):
        assert float(ds["contact_number_probability"].sel(zone=zone).sum()) == pytest.approx(1.0, abs=1e-14)
    # the run's numbers: the grains' liquid over their volume in and outside the band; NaN when it is unknown
    from wetdem.analysis import run_numbers
    numbers = run_numbers(ds)[0]
    volume = 4 / 3 * np.pi * radius ** 3
    for zone, sel in (("band", in_band), ("outside", ~in_band)):
        assert numbers[f"water_content_grain_{zone}"] == pytest.approx(film[sel].sum() / volume[sel].sum(), rel=1e-12)
    unknown = ds.assign(liquid_volume_grain=ds["liquid_volume_grain"] * np.nan)
    assert np.isnan(run_numbers(unknown)[0]["water_content_grain_band"])


# ---- the recorder in a simulation ------------------------------------------------------------------------
def wet_scene(**fields):
    return wetdem.load_scene(os.path.join(ROOT, "models", "box-wet.toml"),
                             {"particles.count": 300, "simulation.progress": False,
                              **{f"fields.{k}": v for k, v in fields.items()}})


def test_recorder_in_a_wet_run_conserves_liquid_and_counts_snapshots():
    sim = wetdem.Simulation(wet_scene(interval=2e-4))
    sim.advance(3000)                     # let contacts and bridges form
    duration = 0.004
    rec = FieldRecorder(sim, duration)
    s0 = sim.step_count
    sim.run(duration, observers=[rec])
    n_steps = int(round(duration / sim.dt))
    t0 = sim.start_time + s0 * sim.dt
    expected = [s for s in range(s0, s0 + n_steps + 1) if s % rec.interval_steps == 0
                and t0 + 0.5 * duration - 0.5 * sim.dt <= sim.start_time + s * sim.dt <= t0 + duration + 0.5 * sim.dt]
    assert rec.acc.samples() == len(expected) > 3
    ds = rec.dataset()
    assert sim.n_bridges() > 0
    # liquid: the binned total equals the simulation's total (films + bridges; mirror walls, no fixed particles)
    total = sim.liquid_balance()["total"]
    assert float(ds["liquid_volume"].sum()) == pytest.approx(total, rel=1e-12)
    assert ds.attrs["liquid_total_mean"] == pytest.approx(total, rel=1e-12)
    assert float(ds["liquid_volume_bridge"].sum()) > 0
    # each grain's own liquid binned at its centre: the same total (no fixed particles hold a share)
    assert float(ds["liquid_volume_grain"].sum()) == pytest.approx(total, rel=1e-12)
    # mass, one snapshot of the final state: Σ ρ V_b = Σ m and momentum Σ ρ v V_b = Σ m v
    acc = FieldAccumulator(rec.grid, len(sim.particles))
    acc.add_simulation(sim)
    one = fields_dataset(rec.grid, acc)
    masses = sim.particles.masses
    vol = one["bin_volume"]
    assert float((one["mass_density"] * vol).sum()) == pytest.approx(masses.sum(), rel=1e-12)
    mv = masses[:, None] * sim.particles.velocities
    for a, c in enumerate("xyz"):
        assert float((one["momentum_density"].sel(component=c) * vol).sum()) == pytest.approx(
            mv[:, a].sum(), rel=1e-9, abs=1e-12 * np.abs(mv).sum())
    # bridges per particle: mean wet coordination number over all particles = 2 × bridges / N
    n_pp_bridges = len(sim.bridges()[0])
    wet_z = float((one["wet_coordination_number"] * one["number_density"] * vol).fillna(0).sum())
    assert wet_z == pytest.approx(2 * n_pp_bridges, rel=1e-12)


def test_netcdf_round_trip_keeps_values_units_and_attributes(tmp_path):
    sim = wetdem.Simulation(wet_scene(method="lucy", interval=2e-4))
    sim.advance(2000)
    rec = FieldRecorder(sim, 0.002)
    sim.run(0.002, observers=[rec])
    ds = rec.dataset()
    path = tmp_path / "fields.nc"
    write_fields(ds, path)
    with xr.open_dataset(path, decode_times=False) as back:
        xr.testing.assert_identical(back, encode(ds)[0])            # the CF form of wetdem.io.cf (tests/test_cf.py)
        for name in CONTRACT:
            if name == "omega_ratio":
                continue                        # a box has no cell rotation
            assert name in back, name
            assert back[name].attrs["units"] and back[name].attrs["long_name"], name
        assert back["contact_number_probability"].dims == ("bridge_volume", "zone", "contact_number")
        assert back["solid_fraction"].encoding.get("zlib") is True
        assert back.attrs["scene"] == sim.scene.to_toml()
        assert back["bridge_volume"].values.tolist() == [1e-11]         # box-wet: film_volume 10 nl per particle
        assert back["x"].attrs["bounds"] == "x_bounds"
        assert "time: mean" in back["water_content"].attrs["cell_methods"]
        np.testing.assert_array_equal(back["x_bounds"].values[:, 0], rec.grid.edges(0)[:-1])


def test_study_files_combine_along_bridge_volume(tmp_path):
    for k, v in enumerate((1e-11, 2e-11)):
        sim = wetdem.Simulation(wetdem.load_scene(os.path.join(ROOT, "models", "box-wet.toml"),
                                                  {"particles.count": 100, "simulation.progress": False,
                                                   "liquid.film_volume": v}))
        rec = FieldRecorder(sim, 0.001)
        sim.run(0.001, observers=[rec])
        rec.write(str(tmp_path / f"run{k}.nc"))
    parts = [xr.open_dataset(tmp_path / f"run{k}.nc") for k in range(2)]
    both = xr.combine_by_coords(parts, data_vars="minimal", compat="no_conflicts",
                                   combine_attrs="drop_conflicts")
    np.testing.assert_array_equal(both["bridge_volume"].values, [1e-11, 2e-11])
    assert both["solid_fraction"].shape[0] == 2
    for p in parts:
        p.close()


def test_fields_table_is_validated():
    base = os.path.join(ROOT, "models", "box-settle.toml")
    for key, value, name in [("fields.r_range", "[0.01]", "fields.r_range"),
                             ("fields.x_range", "[0.02, 0.01]", "fields.x_range"),
                             ("fields.method", "box", "fields.method"),
                             ("fields.width", "-1.0", "fields.width"),
                             ("fields.start", "0.1", "fields.end"),
                             ("fields.r_range", "[0.0, 0.02]", "fields.r_range"),
                             ("output.vtk_interval", "-1.0", "output.vtk_interval")]:
        overrides = {key: value}
        if key == "fields.start":
            overrides["fields.end"] = "0.05"
        with pytest.raises(SceneError) as err:
            wetdem.load_scene(base, overrides)
        assert name in str(err.value)


def test_wetdem_run_writes_fields_and_inspect_summarises_them(tmp_path):
    out = tmp_path / "run"
    res = subprocess.run([sys.executable, "-m", "wetdem.cli", "run", os.path.join(ROOT, "models", "box-wet.toml"),
                          "--out", str(out), "--set", "particles.count=200", "--set", "simulation.duration=0.01",
                          "--set", "simulation.dt=2e-5",       # divides the VTK interval: frames at 0, 5 and 10 ms
                          "--set", "output.vtk_interval=0.005", "--quiet"], capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    assert (out / "fields.nc").exists() and (out / "vtk" / "particles.pvd").exists()
    assert sorted(os.listdir(out / "vtk")) == ["particles.pvd", "particles_0000.vtp", "particles_0001.vtp",
                                               "particles_0002.vtp"]
    with xr.open_dataset(out / "fields.nc") as ds:
        assert ds.attrs["n_snapshots"] > 0
        assert ds.attrs["coordinates_kind"] == "xz" and ds.attrs["coarse_graining"] == "gaussian"
        assert ds.attrs["averaging_window"].startswith("0.005 s to 0.01 s")
        assert float(ds["liquid_volume"].sum()) == pytest.approx(ds.attrs["liquid_total_mean"], rel=1e-12)
    res = subprocess.run([sys.executable, "-m", "wetdem.cli", "inspect", str(out / "fields.nc")],
                         capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    for text in ("solid_fraction [1]", "liquid balance: binned", "P(Z): all: mean Z", "liquid.mode = 'migration'",
                 "time average: 0.005 s to 0.01 s"):
        assert text in res.stdout, text


def test_default_grid_of_the_split_bottom_cell():
    """Without running the cell: rz bins over R_i..R_o × 0..(one bin above the packing), the sector's angle, about one mean
    diameter per bin, mirror edges at the cylinders and the bottom, an open top; fixed particles ignored."""
    from types import SimpleNamespace

    from wetdem.fields import grid_for
    scene = wetdem.load_scene({"geometry": {"kind": "split-bottom", "inner_radius": 0.0147, "outer_radius": 0.11,
                                            "split_radius": 0.085, "height": 0.04, "sector_deg": 30.0,
                                            "rotation_rate": 0.01},
                               "particles": {"positions": [[0.05, 0.001, 0.01], [0.06, 0.002, 0.02]],
                                             "radii": [1.1e-3, 1.1e-3]}})
    fake = SimpleNamespace(scene=scene, P=SimpleNamespace(pos=np.array([[0.05, 0.001, 0.01], [0.06, 0.002, 0.02],
                                                                         [0.0148, 0.0, 0.001]]),
                                                          radius=np.array([1.0e-3, 1.2e-3, 5e-3]),
                                                          inv_mass=np.array([1.0, 1.0, 0.0])))
    grid = grid_for(fake)
    assert grid.coordinates == "rz" and grid.method == "gaussian"
    top = 11 * 2.2e-3     # whole bins, one above the highest free particle (0.0212 m), below the wall height
    np.testing.assert_allclose(grid.ranges, [[0.0147, 0.11], [0.0, math.radians(30.0)], [0.0, top]])
    np.testing.assert_array_equal(grid.bins, [round((0.11 - 0.0147) / 2.2e-3), 1, round(top / 2.2e-3)])
    assert grid.width == pytest.approx(1.1e-3)                   # the mean radius of the moving particles
    assert grid.bounds[0].tolist() == [MIRROR, MIRROR] and grid.bounds[2].tolist() == [MIRROR, OPEN]
    assert float(grid.bin_volume().sum()) == pytest.approx(math.radians(30.0) / 2 * (0.11 ** 2 - 0.0147 ** 2) * top)


def test_time_windows_split_the_whole_average(tmp_path):
    """fields.windows = 3: fields_windows.nc holds three consecutive windows of [start, end] along ``time`` with
    bounds; the snapshot-weighted mean of the windows' linear fields (liquid volume, momentum density, contact and
    capillary stress) is the whole window of fields.nc, and each window's liquid is the simulation's total."""
    out = tmp_path / "run"
    rc, _, err = run_cli(["run", os.path.join(ROOT, "models", "box-wet.toml"), "--out", str(out), "--set",
                          "particles.count=200", "--set", "simulation.duration=0.02", "--set", "fields.windows=3",
                          "--set", "fields.interval=0.0005", "--quiet"])
    assert rc == 0, err
    with xr.open_dataset(out / "fields.nc", decode_times=False) as whole, \
            xr.open_dataset(out / "fields_windows.nc", decode_times=False) as parts:
        assert parts.sizes["time"] == 3
        bounds = parts["time_bounds"].values
        np.testing.assert_allclose(bounds[:, 0], [0.01, 0.01 + 0.01 / 3, 0.01 + 0.02 / 3], rtol=1e-12)
        np.testing.assert_allclose(bounds[1:, 0], bounds[:-1, 1], rtol=1e-12)
        np.testing.assert_allclose(parts["time"].values, bounds.mean(axis=1), rtol=1e-12)
        assert int(parts["snapshot_count"].sum()) == whole.attrs["n_snapshots"] > 6
        weights = parts["snapshot_count"] / parts["snapshot_count"].sum()
        for name in ("liquid_volume", "momentum_density", "stress_contact", "stress_capillary"):
            np.testing.assert_allclose((parts[name] * weights).sum("time").values, whole[name].values, rtol=1e-9,
                                       atol=1e-12 * float(np.abs(whole[name]).max()))
        total = float(whole.attrs["liquid_total_mean"])
        np.testing.assert_allclose(parts["liquid_volume"].sum(dim=["x", "z"]).squeeze().values, total, rtol=1e-12)
