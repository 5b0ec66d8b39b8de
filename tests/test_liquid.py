"""Liquid bridges and migration: rupture at s_c, formation rules, exact water balance."""
import math

import numpy as np
import pytest

import wetdem
from scenes import placed_scene, random_box_scene
from wetdem.dialects import get_dialect
from wetdem.errors import SceneError
from wetdem.liquid import largest_rupture_distance

R = 1.1e-3
THETA_DEG = 20.0


def lian(volume, theta_deg=THETA_DEG):
    """Lian, Thornton & Adams (1993): s_c = (1 + θ/2) V^(1/3), θ in radians (written independently)."""
    return (1.0 + math.radians(theta_deg) / 2.0) * volume ** (1.0 / 3.0)


def pair_scene(liquid, gap=-1e-6, velocities=((0, 0, 0), (0, 0, 0)), skin="auto"):
    return placed_scene([[0, 0, 0], [2 * R + gap, 0, 0]], [R, R], velocities, material={"friction": 0.0},
                        liquid=dict({"contact_angle_deg": THETA_DEG}, **liquid), skin=skin)


def test_rupture_exactly_at_lian_distance():
    v = 2e-11
    sim = wetdem.Simulation(pair_scene({"mode": "migration", "film_volume": v / 2, "max_bridge_volume": 4e-11}))
    sim.advance(1)
    assert sim.n_bridges() == 1
    assert sim.particles.film_volumes.sum() == 0.0
    sc = lian(v)
    for factor, alive in ((1 - 1e-6, True), (1 + 1e-6, False)):
        x = sim.particles.positions
        x[1, 0] = x[0, 0] + 2 * R + factor * sc
        sim.particles.positions = x          # rebuilds and evaluates the forces at the new gap
        assert (sim.n_bridges() == 1) is alive, factor
    np.testing.assert_allclose(sim.particles.film_volumes, [v / 2, v / 2], rtol=1e-15)
    assert sim.liquid_balance()["total"] == pytest.approx(v, rel=1e-15)


def test_bridge_pulls_and_hysteresis():
    """A bridge exists only after a first contact: particles close (gap < s_c) but never touching feel
    nothing; once touched they attract with the law's force until s_c."""
    liquid = {"mode": "fixed", "bridge_volume": 2e-11}
    near = wetdem.Simulation(pair_scene(liquid, gap=0.5 * lian(2e-11)))
    near.advance(20)
    assert near.n_bridges() == 0 and np.all(near.particles.velocities == 0)
    touched = wetdem.Simulation(pair_scene(liquid, gap=-1e-7))
    touched.advance(1)
    assert touched.n_bridges() == 1


def test_stretched_bridge_survives_many_rebuilds():
    """Particles separating slowly with a tiny skin: the list is rebuilt almost every step, the bridge
    stays until s_c and its liquid comes back whole."""
    v = 3e-11
    sim = wetdem.Simulation(pair_scene({"mode": "migration", "film_volume": v / 2, "max_bridge_volume": 4e-11},
                                       gap=-1e-6, velocities=((-0.15, 0, 0), (0.15, 0, 0)), skin=1e-6))
    builds0 = sim.neighbor_builds
    gaps_alive = []
    for _ in range(400):
        sim.advance(1)
        x = sim.particles.positions
        gap = x[1, 0] - x[0, 0] - 2 * R
        if sim.n_bridges():
            gaps_alive.append(gap)
    assert sim.neighbor_builds - builds0 > 20
    assert max(gaps_alive) > 0.9 * lian(v) and max(gaps_alive) < lian(v)
    assert sim.n_bridges() == 0
    assert sim.liquid_balance()["total"] == pytest.approx(v, rel=1e-14)


def test_reach_of_a_capped_dialect_is_its_cap():
    """The liggghts dialect caps s_c at 0.1 (r_i + r_j). With films whose Lian distance is four times the cap
    (the cap-share bridge holds 2 c v, c = 0.067, so its own is nearly twice the cap), the list reaches only
    the cap (plus the skin), and a pair separating through many rebuilds keeps its bridge until the cap,
    ruptures there and returns its liquid whole. A wall that forms bridges (no cap) takes the reach back to
    the uncapped distance of V_max, at the dialect's contact angle for the law."""
    cap = 0.1 * 2 * R
    v = (4 * cap / (1.0 + math.radians(THETA_DEG) / 2.0)) ** 3          # lian(v) = 4 cap
    sim = wetdem.Simulation(pair_scene({"mode": "migration", "dialect": "liggghts", "film_volume": v,
                                        "max_bridge_volume": v}, gap=-1e-6,
                                       velocities=((-0.15, 0, 0), (0.15, 0, 0)), skin=2e-5))
    assert sim.interaction_range == pytest.approx(cap, rel=1e-15)
    total = sim.liquid_balance()["total"]
    builds0 = sim.neighbor_builds
    gaps_alive = []
    for _ in range(100):
        sim.advance(1)
        x = sim.particles.positions
        if sim.n_bridges():
            gaps_alive.append(x[1, 0] - x[0, 0] - 2 * R)
    assert sim.neighbor_builds - builds0 > 8
    step = gaps_alive[-1] - gaps_alive[-2]                 # the gap's growth per step near the end
    assert cap - step < max(gaps_alive) < cap
    assert sim.n_bridges() == 0
    assert sim.liquid_balance()["total"] == pytest.approx(total, rel=1e-14)
    theta_law = get_dialect("liggghts").law_contact_angle(math.radians(THETA_DEG))
    assert largest_rupture_distance(sim.scene, np.array([R, R]), ["none", "film"]) == pytest.approx(
        (1.0 + theta_law / 2.0) * v ** (1.0 / 3.0), rel=1e-14)


def test_many_contacts_in_one_step_equal_split():
    """6 neighbours (octahedron: they do not touch each other) reach a central particle in the same
    step: equal-split gives each bridge (V_c − V_min)/6 + (V_n − V_min), capped at V_max."""
    directions = np.array([(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)], float)
    pos = np.vstack([[0, 0, 0], directions * (2 * R + 2e-5)])
    vel = np.vstack([[0, 0, 0], -directions * 0.05])
    vc, vn, vmin, vmax = 6e-11, 1e-12, 1e-13, 4e-11
    scene = placed_scene(pos, [R] * 7, vel, material={"friction": 0.0},
                         liquid={"mode": "migration", "film_volume": vn, "max_bridge_volume": vmax,
                                 "min_film_volume": vmin})
    sim = wetdem.Simulation(scene)
    films = np.full(7, vn)
    films[0] = vc
    sim.particles.film_volumes = films
    total = films.sum()
    for _ in range(100):
        sim.advance(1)
        if sim.n_bridges():
            break
    pairs, volumes = sim.bridges()
    assert len(pairs) == 6 and np.all(pairs.min(axis=1) == 0)
    expected = (vc - vmin) / 6 + (vn - vmin)
    np.testing.assert_allclose(volumes, min(expected, vmax), rtol=1e-12)
    assert sim.liquid_balance()["total"] == pytest.approx(total, rel=1e-14)
    assert sim.particles.film_volumes.min() >= vmin * (1 - 1e-12)


def test_equal_shares_never_leave_a_negative_film(tmp_path):
    """Six bridges formed at once share a film of 1.4302060167127722e-11 m³ equally (V_min = 0): six
    subtractions of a sixth leave −2.4e-27 by round-off unless the last share is held to what is left. The
    film must end at zero or above, and the state must save and load again (a negative film is refused)."""
    from wetdem.io.state_file import save_state
    directions = np.array([(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)], float)
    pos = np.vstack([[0, 0, 0], directions * (2 * R + 2e-5)])
    vel = np.vstack([[0, 0, 0], -directions * 0.05])
    vc = 1.4302060167127722e-11
    scene = placed_scene(pos, [R] * 7, vel, material={"friction": 0.0},
                         liquid={"mode": "migration", "film_volume": 0.0, "max_bridge_volume": 4e-11})
    sim = wetdem.Simulation(scene)
    sim.particles.film_volumes = np.array([vc] + [0.0] * 6)
    for _ in range(100):
        sim.advance(1)
        if sim.n_bridges():
            break
    assert sim.n_bridges() == 6
    assert sim.particles.film_volumes.min() >= 0.0
    assert sim.liquid_balance()["total"] == pytest.approx(vc, rel=1e-14)
    path = str(tmp_path / "state.npz")
    save_state(path, sim)
    again = wetdem.Simulation(dict(scene, particles={"start": path}))
    assert again.liquid_balance()["total"] == sim.liquid_balance()["total"]


def shaken_wet_scene(dialect="wetdem", n=250, rules=None, threads=1):
    scene = random_box_scene(n=n, periodic=(True, True, False), phi=0.25, gravity=(0, 0, 0), threads=threads)
    liquid = dict({"mode": "migration", "dialect": dialect, "water_content": 0.02, "max_bridge_volume": 4e-11},
                  **(rules or {}))
    scene["liquid"] = {k: v for k, v in liquid.items() if v is not None}
    top = scene["geometry"]["upper"]
    scene["walls"] = [{"type": "plane", "point": [0, 0, top[2]], "normal": [0, 0, -1], "velocity": [0.2, 0, 0]},
                      {"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "velocity": [-0.2, 0, 0]}]
    scene["geometry"]["periodic"] = [True, True, True]
    return scene


def shake(sim, steps, every=500):
    rng = np.random.default_rng(7)
    totals = []
    while steps > 0:
        n = min(every, steps)
        sim.advance(n)
        steps -= n
        v = sim.particles.velocities
        sim.particles.velocities = v + rng.normal(0, 0.05, v.shape)
        totals.append(sim.liquid_balance()["total"])
    return np.array(totals)


CASES = [("wetdem", None), ("mercurydpm", None), ("yade", None), ("liggghts", None), ("liggghts-manual", None),
         ("wetdem", {"formation": "whole-film"}), ("wetdem", {"rupture_rule": "own-share"}),
         ("wetdem", {"rupture_rule": "to-bridges", "bridge_fraction": 0.5}),
         ("wetdem", {"rupture_rule": "fill-deficits", "min_film_volume": 1e-13}),
         ("yade", {"particle_conserve": True}), ("wetdem", {"formation": "cap-share"}),
         ("wetdem", {"walls": "dry"}), ("mercurydpm", {"walls": "dry"}),
         ("wetdem", {"walls": "film", "wall_film": 1e-9, "wall_offer": 1e-11}),
         ("yade", {"walls": "reservoir", "wall_offer": 1e-11}),
         ("wetdem", {"walls": ["reservoir", "film"], "wall_film": [0.0, 1e-9], "wall_offer": [2e-11, 1e-11],
                     "viscosity": 1e-3})]


@pytest.mark.parametrize("dialect, rules", CASES)
def test_balance_shaken_sheared(dialect, rules):
    sim = wetdem.Simulation(shaken_wet_scene(dialect, rules=rules))
    start = sim.liquid_balance()["total"]
    totals = shake(sim, 20000)
    formed, ruptured = sim.liquid.tally
    assert formed > 300 and ruptured > 100
    assert np.max(np.abs(totals - start)) <= 1e-12 * start
    assert sim.particles.film_volumes.min() >= 0.0
    pairs, volumes = sim.bridges()
    assert volumes.max() <= 4e-11 * (1 + 1e-12) or dialect == "yade"


@pytest.mark.slow
@pytest.mark.parametrize("dialect, rules", CASES)
def test_balance_shaken_sheared_long(dialect, rules):
    sim = wetdem.Simulation(shaken_wet_scene(dialect, rules=rules))
    start = sim.liquid_balance()["total"]
    totals = shake(sim, 100000, every=2000)
    formed, ruptured = sim.liquid.tally
    assert formed > 1000 and ruptured > 1000
    assert np.max(np.abs(totals - start)) <= 1e-12 * start


def test_evaporation_is_first_order_and_accounted(tmp_path):
    """liquid.evaporation_rate k: films, bridges and film-wall stores all lose volume as dV/dt = −k V while
    bridges form and rupture, so the liquid left is L0 e^(−k t) (1e-12) and films + bridges + stores +
    evaporated stays L0 (1e-12); a saved state and a checkpoint carry what evaporated, and k = 0 evaporates
    nothing."""
    k = 40.0        # 1/s
    rules = {"walls": "film", "wall_film": 1e-9, "wall_offer": 1e-11, "evaporation_rate": k}
    sim = wetdem.Simulation(shaken_wet_scene(rules=rules))
    start = sim.liquid_balance()["total"]
    assert sim.liquid_balance()["evaporated"] == 0.0
    totals = shake(sim, 10000)
    balance = sim.liquid_balance()
    formed, ruptured = sim.liquid.tally
    assert formed > 100 and ruptured > 50
    assert np.max(np.abs(totals - start)) <= 1e-12 * start
    left = balance["film"] + balance["bridge"] + balance["wall"]
    assert left == pytest.approx(start * math.exp(-k * sim.step_count * sim.dt), rel=1e-12)
    assert balance["evaporated"] == pytest.approx(start - left, rel=1e-12) and balance["evaporated"] > 0.5 * start
    from wetdem.io.state_file import save_state
    path = str(tmp_path / "state.npz")
    save_state(path, sim)
    again = wetdem.Simulation(dict(shaken_wet_scene(rules=rules), particles={"start": path}))
    assert again.liquid.evaporated[0] == sim.liquid.evaporated[0]
    from wetdem.io.checkpoint import load_checkpoint, save_checkpoint
    save_checkpoint(str(tmp_path / "checkpoint.npz"), sim)
    resumed = wetdem.Simulation(shaken_wet_scene(rules=rules), restart=load_checkpoint(str(tmp_path / "checkpoint.npz")))
    assert resumed.liquid.evaporated[0] == sim.liquid.evaporated[0]
    assert again.liquid_balance()["total"] == pytest.approx(start, rel=1e-12)
    still = wetdem.Simulation(shaken_wet_scene())
    shake(still, 500)
    assert still.liquid_balance()["evaporated"] == 0.0


def test_particles_without_film():
    sim = wetdem.Simulation(shaken_wet_scene())
    films = sim.particles.film_volumes
    films[::2] = 0.0
    sim.particles.film_volumes = films
    start = sim.liquid_balance()["total"]
    totals = shake(sim, 5000)
    assert np.max(np.abs(totals - start)) <= 1e-12 * start
    assert sim.particles.film_volumes.min() >= 0.0


@pytest.mark.parametrize("threads", [1, 2])
def test_event_pass_deterministic(threads):
    runs = []
    for _ in range(2):
        sim = wetdem.Simulation(shaken_wet_scene(threads=threads))
        shake(sim, 3000)
        runs.append((sim.particles.positions, sim.particles.film_volumes, sim.bridges()[1]))
    for a, b in zip(*runs):
        assert np.array_equal(a, b)


def test_fixed_mode_every_contact_gets_the_volume():
    sim = wetdem.Simulation(shaken_wet_scene(rules={"mode": "fixed", "bridge_volume": 1e-11,
                                                    "water_content": None, "max_bridge_volume": None}))
    shake(sim, 3000)
    _, volumes = sim.bridges()
    assert len(volumes) > 10 and np.all(volumes == 1e-11)
    assert sim.particles.film_volumes.sum() == 0.0


def test_fixed_mode_mercurydpm_is_wetdem_to_the_bit():
    """With Willett's closed form in fixed mode the mercurydpm dialect differs from wetdem only where fixed mode
    does not look (formation and rupture rules) or where the two give the same number (MercuryDPM's constant
    overlap force 2πRγ cos θ is the law's value at s = 0, wetdem's hold-law): a sheared, shaken wet box with
    many formations and ruptures ends in the same bits in both dialects."""
    rules = {"mode": "fixed", "bridge_volume": 1e-11, "water_content": None, "max_bridge_volume": None,
             "model": "willett-analytic"}
    states = []
    for dialect in ("wetdem", "mercurydpm"):
        sim = wetdem.Simulation(shaken_wet_scene(dialect, rules=rules))
        shake(sim, 2000)
        formed, ruptured = sim.liquid.tally
        assert formed > 50 and ruptured > 20, (dialect, formed, ruptured)
        pairs, volumes = sim.bridges()
        states.append((sim.particles.positions, sim.particles.velocities, sim.particles.angular_velocities,
                       pairs, volumes))
    for a, b in zip(*states):
        assert np.array_equal(a, b)


def test_dry_scene_has_no_liquid_state():
    sim = wetdem.Simulation(random_box_scene(n=100, phi=0.2) | {"particles": {"count": 100, "radius_min": 6e-4,
                                                                              "radius_max": 1.4e-3}})
    assert sim.liquid is None and sim.NL.bridge.shape == (0,)


def test_wet_wall_bridge_from_particle_film_only():
    """A particle bouncing off a wet wall: the bridge takes the particle's film (above V_min, up to V_max)
    and its rupture gives it all back."""
    v = 1e-11
    scene = placed_scene([[0, 0, R + 1e-5]], [R], [[0, 0, -0.3]], material={"friction": 0.0},
                         liquid={"mode": "migration", "film_volume": v, "max_bridge_volume": 4e-11, "walls": "dry"},
                         walls=[{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1]}])
    sim = wetdem.Simulation(scene)
    seen_bridge = False
    for _ in range(600):
        sim.advance(1)
        if sim.n_bridges():
            seen_bridge = True
            assert sim.particles.film_volumes[0] == 0.0
            assert sim.liquid.wall_bridge.sum() == v
    assert seen_bridge and sim.n_bridges() == 0
    assert sim.particles.film_volumes[0] == v
    assert sim.particles.velocities[0, 2] > 0      # it got away


def bounce_on_wall(walls, film, steps=600, **liquid):
    """A grain of film ``film`` dropped on a plane wall with liquid.walls = ``walls``: the simulation after
    it got away, and the largest wall-bridge volume and the films and wall store while the bridge lasted."""
    scene = placed_scene([[0, 0, R + 1e-5]], [R], [[0, 0, -0.3]], material={"friction": 0.0},
                         liquid=dict({"mode": "migration", "film_volume": film, "max_bridge_volume": 4e-11,
                                      "walls": walls}, **liquid),
                         walls=[{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1]}])
    sim = wetdem.Simulation(scene)
    during = None
    for _ in range(steps):
        sim.advance(1)
        if sim.n_bridges() and during is None:
            during = (float(sim.liquid.wall_bridge.sum()), float(sim.particles.film_volumes[0]),
                      float(sim.liquid.wall_store.sum()))
    assert during is not None and sim.n_bridges() == 0 and sim.particles.velocities[0, 2] > 0
    return sim, during


def test_film_wall_wets_a_dry_grain():
    """A dry grain on a film wall: the bridge takes wall_offer from the wall's store, and its rupture leaves
    half of it on the grain; the film, bridge and store volumes add up to the start's."""
    store, offer = 1e-9, 1e-11
    sim, (bridge, film, wall) = bounce_on_wall("film", 0.0, wall_film=store, wall_offer=offer)
    assert (bridge, film, wall) == (offer, 0.0, store - offer)
    assert sim.particles.film_volumes[0] == 0.5 * offer
    assert sim.liquid.wall_store[0] == pytest.approx(store - 0.5 * offer, rel=1e-15)
    balance = sim.liquid_balance()
    assert balance["wall"] == sim.liquid.wall_store[0] and balance["total"] == pytest.approx(store, rel=1e-15)


def test_film_wall_gives_at_most_what_it_holds_and_the_cap_scales_both_parts():
    """A film wall holding less than wall_offer gives what it holds; a bridge over V_max takes both parts
    scaled down in proportion."""
    sim, (bridge, film, wall) = bounce_on_wall("film", 1e-11, wall_film=3e-12, wall_offer=1e-11)
    assert bridge == pytest.approx(1.3e-11, rel=1e-15) and wall == 0.0
    sim, (bridge, film, wall) = bounce_on_wall("film", 3e-11, wall_film=1e-9, wall_offer=3e-11)
    assert bridge == pytest.approx(4e-11, rel=1e-15)            # V_max; half from each side
    assert film == pytest.approx(1e-11, rel=1e-12) and wall == pytest.approx(1e-9 - 2e-11, rel=1e-15)


def test_reservoir_wall_counts_what_it_gave():
    """A reservoir wall never runs out: its store starts at 0 and holds the net liquid it took (negative
    when it gave), so films + bridges + store stay the start's film."""
    v, offer = 1e-11, 2e-11
    sim, (bridge, film, wall) = bounce_on_wall("reservoir", v, wall_offer=offer)
    assert (bridge, film, wall) == (v + offer, 0.0, -offer)
    assert sim.particles.film_volumes[0] == pytest.approx(0.5 * (v + offer), rel=1e-15)
    assert sim.liquid.wall_store[0] == pytest.approx(0.5 * (v - offer), rel=1e-15)
    assert sim.liquid_balance()["total"] == pytest.approx(v, rel=1e-15)


def test_each_wall_has_its_own_liquid():
    """liquid.walls, wall_film and wall_offer as lists, one per wall: two dry grains dropped on a film floor
    (store 1e-9, offer 1e-11) and pushed up against a reservoir ceiling (offer 2e-11), and a third on a wall
    with no liquid; each wall gives and takes by its own rule, the none wall forms no bridge, and films,
    bridges and stores add up to the start's."""
    top = 10 * R
    walls = [{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1]},
             {"type": "plane", "point": [0, 0, top], "normal": [0, 0, -1]},
             {"type": "plane", "point": [20 * R, 0, 0], "normal": [-1, 0, 0]}]
    scene = placed_scene([[0, 0, R + 1e-5], [6 * R, 0, top - R - 1e-5], [20 * R - R - 1e-5, 0, 5 * R]], [R, R, R],
                         [[0, 0, -0.3], [0, 0, 0.3], [0.3, 0, 0]], material={"friction": 0.0},
                         liquid={"mode": "migration", "film_volume": 0.0, "max_bridge_volume": 4e-11,
                                 "walls": ["film", "reservoir", "none"], "wall_film": [1e-9, 0.0, 0.0],
                                 "wall_offer": [1e-11, 2e-11, 0.0]}, walls=walls)
    sim = wetdem.Simulation(scene)
    assert list(sim.liquid.wall_store) == [1e-9, 0.0, 0.0]
    seen = np.zeros(3)
    for _ in range(600):
        sim.advance(1)
        seen = np.maximum(seen, sim.liquid.wall_bridge.max(axis=0))
        assert sim.liquid_balance()["total"] == pytest.approx(1e-9, rel=1e-15)
    assert list(seen) == [1e-11, 2e-11, 0.0]
    assert sim.n_bridges() == 0 and np.all(sim.particles.velocities[:, :] * [[0, 0, 1], [0, 0, -1], [-1, 0, 0]]
                                           >= 0)
    assert sim.particles.film_volumes == pytest.approx([0.5e-11, 1e-11, 0.0], rel=1e-15)
    assert sim.liquid.wall_store == pytest.approx([1e-9 - 0.5e-11, -1e-11, 0.0], rel=1e-15)


def test_wall_store_travels_with_the_saved_state(tmp_path):
    """A saved state keeps the walls' liquid: a run from it continues with the same stores, and a scene
    whose walls hold no store refuses it (the liquid would be lost)."""
    from wetdem.io.state_file import save_state
    sim, _ = bounce_on_wall("film", 0.0, wall_film=1e-9, wall_offer=1e-11)
    path = str(tmp_path / "state.npz")
    save_state(path, sim)
    liquid = {"mode": "migration", "film_volume": 0.0, "max_bridge_volume": 4e-11}
    walls = [{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1]}]
    again = wetdem.Simulation({"simulation": {"progress": False, "gravity": [0, 0, 0]}, "material": {"friction": 0.0},
                               "particles": {"start": path},
                               "liquid": dict(liquid, walls="film", wall_film=1e-9, wall_offer=1e-11), "walls": walls})
    assert again.liquid.wall_store[0] == sim.liquid.wall_store[0]
    assert again.liquid_balance()["total"] == sim.liquid_balance()["total"]
    with pytest.raises(SceneError, match="particles.start.*walls hold liquid"):
        wetdem.Simulation({"simulation": {"progress": False, "gravity": [0, 0, 0]}, "material": {"friction": 0.0},
                           "particles": {"start": path}, "liquid": liquid, "walls": walls})


@pytest.mark.parametrize("threads", [1, 2])
def test_event_list_overflow_scans_to_the_same_bits(threads):
    """The force chunks list their flagged pairs for the event pass; when a list overflows the pass scans
    the whole neighbour list instead. A list of length 1 (overflowing in most steps with events) must give
    the same trajectory, films and bridges, bit for bit."""
    runs = []
    for length in (None, 1):
        sim = wetdem.Simulation(shaken_wet_scene(threads=threads))
        if length is not None:
            chunks = sim.liquid.found.shape[0]
            sim.liquid = sim.liquid._replace(found=np.zeros((chunks, length, 2), np.int64))
        shake(sim, 3000)
        assert sim.liquid.tally[0] > 100 and sim.liquid.tally[1] > 20
        runs.append((sim.particles.positions, sim.particles.film_volumes, sim.bridges()[1]))
    for a, b in zip(*runs):
        assert np.array_equal(a, b)


def test_wet_list_holds_bridges_and_pairs_within_the_skin():
    """After each build the wet list holds every bridged pair and every pair whose gap is within the skin
    (brute force over all pairs and their periodic images), and no bridgeless pair beyond it."""
    sim = wetdem.Simulation(shaken_wet_scene())
    skin = sim.params[wetdem.engine.SKIN]
    stretched = 0
    for _ in range(6):
        shake(sim, 300)
        status = wetdem.engine.rebuild(sim.P, sim.F, sim.NL, sim.NS, sim.grid, sim.scratch, sim.params,
                                       sim.counters, sim.walls, sim.periodic, sim.liquid)
        assert status == wetdem.engine.OK
        pos, radius = sim.P.pos, sim.P.radius
        n = len(radius)
        box = np.asarray(sim.scene["geometry"]["upper"]) - np.asarray(sim.scene["geometry"]["lower"])
        d = pos[:, None, :] - pos[None, :, :]
        d -= box * np.round(d / box)              # nearest image (the box is more than 2 reaches wide)
        gap = np.linalg.norm(d, axis=2) - radius[:, None] - radius[None, :]
        m = sim.NL.start[-1]
        i = np.repeat(np.arange(n), np.diff(sim.NL.start))
        listed = set(zip(i.tolist(), sim.NL.j[:m].tolist()))
        bridged = {p for p, v in zip(zip(i.tolist(), sim.NL.j[:m].tolist()), sim.NL.bridge[:m]) if v > 0}
        near = {(a, b) for a, b in zip(*np.nonzero(np.triu(gap < skin, 1)))}
        assert near <= listed
        assert listed - near <= bridged
        stretched += len(bridged - near)
    assert stretched > 0                                   # bridges beyond the skin were kept


def liq_control(films, bridges, formed, ruptured, vmax, conserve=False):
    """One step of YADE's LiqControl (the liquid migration of Mani, Kadau & Herrmann 2013 as YADE orders it),
    written from its description: the bridges that ruptured give their liquid back (each side half of it, or
    with ``conserve`` its own share); each particle's film is split equally over the bridges it forms in the
    step, the two offers scaled to ``vmax``, the films paying after all offers; then each particle that lost a
    bridge pushes its whole film into its bridges with room below ``vmax``, in proportion to the room.
    ``films``: {particle: m³}; ``bridges``: {(p, q): [V, share p, share q]}. Returns the new (films, bridges)."""
    films = dict(films)
    bridges = {pair: list(b) for pair, b in bridges.items()}
    for pair in ruptured:
        v, sp, sq = bridges.pop(pair)
        films[pair[0]] += sp if conserve else v / 2
        films[pair[1]] += sq if conserve else v / 2
    new = [p for pair in formed for p in pair]
    pay = dict.fromkeys(films, 0.0)
    for p, q in formed:
        op, oq = films[p] / new.count(p), films[q] / new.count(q)
        scale = min(1.0, vmax / (op + oq))
        bridges[(p, q)] = [(op + oq) * scale, op * scale, oq * scale]
        pay[p] += op * scale
        pay[q] += oq * scale
    films = {p: f - pay[p] for p, f in films.items()}
    for p in sorted({p for pair in ruptured for p in pair}):
        rooms = {pair: vmax - b[0] for pair, b in bridges.items() if p in pair and b[0] < vmax}
        total = sum(rooms.values())
        if total == 0.0 or films[p] <= 0.0:
            continue
        level = min(1.0, films[p] / total)
        for pair, room in rooms.items():
            bridges[pair][0] += room * level
            bridges[pair][1 + pair.index(p)] += room * level
        films[p] -= total * level
    return films, bridges


@pytest.mark.parametrize("conserve", [False, True])
def test_yade_orders_a_rupture_and_a_formation_of_one_step_as_liqcontrol(conserve):
    """Three kinematic spheres on a line: A pulls away from B (their bridge formed at the start) while C comes
    in, so that A-B ruptures in the very step C touches B. The yade dialect gives what LiqControl gives (the
    oracle above): the rupture's liquid back to the films first, then the new bridge from them, then B's film
    pushed into it; the other order (form first, then rupture, wetdem's) would leave other films."""
    vmax, speed, dt = 0.03 * R ** 3, 0.2, 2e-6
    films = {0: vmax, 1: vmax / 3, 2: 2 * vmax / 3}                  # A, B, C; A + B > V_max
    liquid = {"mode": "migration", "dialect": "yade", "film_volumes": list(films.values()),
              "particle_conserve": conserve}
    v_ab = vmax                                                       # both offers scaled to V_max
    theta = math.radians(THETA_DEG)
    s_c = (1 + theta / 2) * (v_ab ** (1 / 3) + 0.1 * v_ab ** (2 / 3) / R)  # Willett eq. 15, R_h = R
    n = math.floor(s_c / (speed * dt)) + 2                             # the step in which A-B ruptures ...
    overlap = (n - 0.5) * speed * dt - s_c                             # ... half a step past s_c (> 0)
    gap_c = (n - 0.5) * speed * dt                                     # C touches B in step n
    scene = placed_scene([[-(2 * R - overlap), 0, 0], [0, 0, 0], [2 * R + gap_c, 0, 0]], [R] * 3,
                         [[-speed, 0, 0], [0, 0, 0], [-speed, 0, 0]], material={"friction": 0.0}, dt=dt,
                         liquid=liquid)
    scene["particles"]["kinematic"] = [0, 1, 2]
    sim = wetdem.Simulation(scene)
    f0, b0 = liq_control(films, {}, [(0, 1)], [], vmax, conserve)
    np.testing.assert_allclose(b0[(0, 1)], [vmax, 0.75 * vmax, 0.25 * vmax], rtol=1e-15)
    sim.advance(n - 1)
    pairs, volumes = sim.bridges()
    assert pairs.tolist() == [[0, 1]] and volumes == pytest.approx([v_ab], rel=1e-14)
    sim.advance(1)
    expected_films, expected = liq_control(f0, b0, [(1, 2)], [(0, 1)], vmax, conserve)
    pairs, _, _, volumes, share = sim.history_pairs()
    flip = pairs[0, 0] > pairs[0, 1]
    assert sorted(pairs[0]) == [1, 2] and len(pairs) == 1
    assert volumes == pytest.approx([expected[(1, 2)][0]], rel=1e-12)
    np.testing.assert_allclose(share[0][::-1] if flip else share[0], expected[(1, 2)][1:], rtol=1e-12)
    np.testing.assert_allclose(sim.particles.film_volumes, [expected_films[p] for p in range(3)], rtol=1e-12,
                               atol=1e-25)
    assert sim.liquid_balance()["total"] == pytest.approx(sum(films.values()), rel=1e-14)
    # the case tells the rules apart: particleconserve returns other parts than halves, and without it forming
    # B-C from B's film before the rupture returns (wetdem's order) leaves B and C other films
    other, _ = liq_control(f0, b0, [(1, 2)], [(0, 1)], vmax, not conserve)
    assert abs(other[0] - expected_films[0]) > 0.1 * sum(films.values())
    if not conserve:
        mid_films, mid = liq_control(f0, b0, [(1, 2)], [], vmax)
        form_first, _ = liq_control(mid_films, mid, [], [(0, 1)], vmax)
        assert min(abs(form_first[p] - expected_films[p]) for p in (1, 2)) > 0.05 * sum(films.values())


def test_liggghts_pair_shares_the_liquid_as_liggghts_38():
    """Two unequal kinematic spheres with unequal films pulled apart in the liggghts dialect, against LIGGGHTS
    3.8's rules written out (docs/peers.md): the bridge holds ½ L_i (1 − sqrt(1 − r_j²/(r_i + r_j)²)) of each
    particle's liquid L, pulls with Soulié's law at angle ½ θ² already in the first force evaluation, leaves
    each particle's liquid (film + share) as it was while it lasts, ruptures at Lian's distance for that
    volume and angle, and gives each particle r³/(r_i³ + r_j³) of it less what it put in."""
    from wetdem.capillary_laws import soulie
    r1, r2, speed, overlap = 1.1e-3, 0.8e-3, 0.05, 1e-6
    liquid = np.array([0.0018, 0.003]) * 4.0 / 3.0 * math.pi * np.array([r1, r2]) ** 3
    half = 0.5 * (r1 + r2 - overlap)
    scene = placed_scene([[-half, 0, 0], [half, 0, 0]], [r1, r2], [[-speed, 0, 0], [speed, 0, 0]],
                         material={"friction": 0.0},
                         liquid={"mode": "migration", "dialect": "liggghts", "model": "soulie",
                                 "film_volumes": liquid.tolist(), "max_bridge_volume": 4e-11})
    scene["particles"]["kinematic"] = [0, 1]
    sim = wetdem.Simulation(scene)
    shares = 0.5 * liquid * (1 - np.sqrt(1 - (np.array([r2, r1]) / (r1 + r2)) ** 2))
    volume, theta = shares.sum(), 0.5 * math.radians(THETA_DEG) ** 2
    _, volumes = sim.bridges()
    assert volumes == pytest.approx([volume], rel=1e-14)
    contact = 110.0 * overlap - 0.002 * 2 * speed               # k_n δ − γ_n v_n on the first sphere, outwards
    assert sim.particles.forces[0, 0] == pytest.approx(soulie(0.0, volume, r1, r2, 0.0206, theta) - contact,
                                                       rel=1e-12)
    s_c = (1 + theta / 2) * volume ** (1 / 3)
    gaps = []
    while sim.n_bridges():
        _, _, _, _, share = sim.history_pairs()
        np.testing.assert_allclose(sim.particles.film_volumes + share[0], liquid, rtol=1e-14)
        x = sim.particles.positions
        gaps.append(x[1, 0] - x[0, 0] - r1 - r2)
        sim.advance(1)
    x = sim.particles.positions
    assert gaps[-1] < s_c <= x[1, 0] - x[0, 0] - r1 - r2
    split = np.array([r1 ** 3, r2 ** 3]) / (r1 ** 3 + r2 ** 3)
    np.testing.assert_allclose(sim.particles.film_volumes, liquid - shares + split * volume, rtol=1e-14)
