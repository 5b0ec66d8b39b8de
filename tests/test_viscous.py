"""The viscous (lubrication) forces of capillary bridges (liquid.viscosity; docs/liquid.md, "Viscous forces"):
Reynolds' squeeze film and Goldman's sliding sphere against their formulas, the gap held at s_min (or cut
off), the dialects' levers, the stress read-back, dissipation, and scenes without viscosity unchanged."""
import math
import os

import numpy as np
import pytest

import wetdem
from scenes import placed_scene
from wetdem.errors import SceneError
from wetdem.guard import mechanical_energy

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ETA = 1e-3              # Pa s (water)
R = 1.0e-3              # m, both spheres
R_EFF = R * R / (R + R)
SPEED = 0.01            # m/s, each sphere


def reynolds(eta, r_eff, v, s):
    """Squeeze film between two spheres (Reynolds lubrication): F = 6 pi eta R*^2 v / s [N], v the approach speed."""
    return 6.0 * math.pi * eta * r_eff ** 2 * v / s


def goldman(eta, r_eff, v, s):
    """Goldman, Cox & Brenner (1967), sliding: F = 6 pi eta R* (8/15 ln(R*/s) + 0.9588) v [N]."""
    return 6.0 * math.pi * eta * r_eff * (8.0 / 15.0 * math.log(r_eff / s) + 0.9588) * v


def pair(liquid=None, radii=(R, R), overlap=1e-6, speed=SPEED, contact=None, **sim):
    """Two kinematic spheres on the x axis, touching by ``overlap`` (so a bridge forms) and moving apart at
    ``speed`` each; fixed-volume bridges without capillary force (model none: the pair force is the viscous
    one), no contact force (contact.normal none), unless ``liquid`` / ``contact`` say otherwise."""
    r1, r2 = radii
    half = 0.5 * (r1 + r2 - overlap)
    table = {"mode": "fixed", "bridge_volume": 2e-11, "model": "none", "viscosity": ETA}
    table.update(liquid or {})
    scene = placed_scene([[-half, 0, 0], [half, 0, 0]], [r1, r2], [[-speed, 0, 0], [speed, 0, 0]],
                         contact=contact or {"normal": "none", "tangential": "none"}, liquid=table,
                         dt=sim.pop("dt", 1e-5), **sim)
    scene["particles"]["kinematic"] = [0, 1]
    return wetdem.Simulation(scene)


def gap_of(sim):
    x = sim.particles.positions
    r = sim.particles.radii
    return float(np.linalg.norm(x[1] - x[0]) - r[0] - r[1])


def separate_to(sim, gap):
    """Advance until the pair's gap reaches ``gap`` [m] (moving apart), then stop both."""
    while gap_of(sim) < gap:
        sim.advance(1)
    assert sim.n_bridges() == 1
    sim.particles.velocities = np.zeros((2, 3))


def test_squeeze_film_is_reynolds():
    """Two equal spheres approaching at a constant prescribed speed: the pair force at every gap is
    6 pi eta R*^2 v/s along the line of centres, pushing them apart (1e-9 relative), and opposite on the two."""
    sim = pair()
    separate_to(sim, 2e-4)
    sim.particles.velocities = [[SPEED, 0, 0], [-SPEED, 0, 0]]
    checked = 0
    while gap_of(sim) > 2e-6:
        sim.advance(1)
        s = gap_of(sim)
        f = sim.particles.forces
        expected = reynolds(ETA, R_EFF, 2 * SPEED, s)
        assert f[0, 0] == pytest.approx(-expected, rel=1e-9) and f[1, 0] == pytest.approx(expected, rel=1e-9)
        assert np.all(f[:, 1:] == 0.0) and f[0, 0] == -f[1, 0]
        checked += 1
    assert checked > 500


def test_separating_bridge_is_pulled_back():
    """Moving apart, the viscous force resists: it pulls the spheres together, the same size as approaching."""
    sim = pair()
    while gap_of(sim) < 5e-5:
        sim.advance(1)
    s, f = gap_of(sim), sim.particles.forces
    assert f[0, 0] == pytest.approx(reynolds(ETA, R_EFF, 2 * SPEED, s), rel=1e-9) and f[0, 0] > 0


def test_regularised_below_the_smallest_gap():
    """liquid.viscous_min_gap: below s_min, and while the spheres touch, the force is the one at s_min."""
    s_min = 2e-5
    sim = pair({"viscous_min_gap": s_min})
    separate_to(sim, 6e-5)
    sim.particles.velocities = [[SPEED, 0, 0], [-SPEED, 0, 0]]
    held = reynolds(ETA, R_EFF, 2 * SPEED, s_min)
    seen = {"above": 0, "below": 0, "touching": 0}
    while gap_of(sim) > -2e-6:
        sim.advance(1)
        s, f = gap_of(sim), sim.particles.forces[0, 0]
        if s > s_min:
            seen["above"] += 1
            assert f == pytest.approx(-reynolds(ETA, R_EFF, 2 * SPEED, s), rel=1e-9)
        else:
            seen["below" if s > 0 else "touching"] += 1
            assert f == pytest.approx(-held, rel=1e-12)
    assert min(seen.values()) > 5
    assert sim.n_contacts() == 1 and sim.n_bridges() == 1


def test_default_smallest_gap_is_a_thousandth_of_the_reduced_radius():
    """liquid.viscous_min_gap = auto (wetdem): s_min = 1e-3 R*, so a touching bridge pulls back with
    6 pi eta R*^2 v / (1e-3 R*) at its first separating steps."""
    sim = pair(overlap=4e-6)
    sim.advance(1)
    assert gap_of(sim) < 0
    assert sim.particles.forces[0, 0] == pytest.approx(reynolds(ETA, R_EFF, 2 * SPEED, 1e-3 * R_EFF), rel=1e-12)


def spin_at_gap(liquid, gap, omega, radii=(R, R)):
    """A bridged pair stopped at ``gap``, then both spinning at ``omega`` about z (kinematic): a pure shear
    of the bridge at a fixed gap. Returns the simulation after one step."""
    sim = pair(liquid, radii=radii)
    separate_to(sim, gap)
    sim.particles.angular_velocities = [[0, 0, omega], [0, 0, omega]]
    sim.advance(1)
    return sim


def test_sheared_bridge_is_goldman():
    """Both spheres spinning the same way at a fixed gap: the surfaces slide past each other at (2r + s) w
    in the gap's middle; the force is Goldman's, tangential, opposite on the two, and the torque
    -(r + s/2) n x F_t on each opposes the spin."""
    omega = 20.0
    for target in (1e-5, 4e-5, 1.5e-4):
        sim = spin_at_gap({}, target, omega)
        s = gap_of(sim)
        f, tq = sim.particles.forces, sim.particles.torques
        slide = (2 * R + s) * omega
        expected = goldman(ETA, R_EFF, slide, s)
        # n = (x0 - x1)/|..| = -x; v_c = -(a w z) x n = +slide y; F_t on 0 = -c_t v_c
        assert f[0, 1] == pytest.approx(-expected, rel=1e-9) and f[1, 1] == -f[0, 1]
        assert abs(f[0, 0]) < 1e-12 * expected and f[0, 2] == 0.0
        lever = R + 0.5 * s
        assert tq[0, 2] == pytest.approx(-lever * expected, rel=1e-9) and tq[1, 2] == tq[0, 2]
        assert np.all(tq[:, :2] == 0.0)


def test_sliding_pair_against_the_formulas():
    """Unequal spheres sliding past each other while they separate and spin: the force on the first and the
    torques, against Reynolds along n and Goldman across it with the relative velocity at the middle of the
    gap, evaluated from the state at every step (1e-9)."""
    r1, r2 = 1.1e-3, 0.8e-3
    sim = pair(radii=(r1, r2))
    separate_to(sim, 1e-5)
    sim.particles.velocities = [[-0.002, 0.01, 0.003], [0.002, -0.006, 0.0]]
    sim.particles.angular_velocities = [[1.0, -4.0, 15.0], [0.0, 3.0, -9.0]]
    r_eff = r1 * r2 / (r1 + r2)
    for _ in range(200):
        sim.advance(1)
        x, v, w = sim.particles.positions, sim.particles.velocities, sim.particles.angular_velocities
        d = x[0] - x[1]
        dist = np.linalg.norm(d)
        n, s = d / dist, dist - r1 - r2
        a1, a2 = r1 + 0.5 * s, r2 + 0.5 * s
        vc = v[0] - v[1] - np.cross(a1 * w[0] + a2 * w[1], n)
        vn = vc @ n
        ft = -goldman(ETA, r_eff, 1.0, s) * (vc - vn * n)
        fn = -reynolds(ETA, r_eff, 1.0, s) * vn * n
        f, tq = sim.particles.forces, sim.particles.torques
        np.testing.assert_allclose(f[0], fn + ft, rtol=1e-9, atol=1e-12 * np.abs(fn + ft).max())
        np.testing.assert_allclose(f[1], -(fn + ft), rtol=1e-9, atol=1e-12 * np.abs(fn + ft).max())
        scale = np.abs(a1 * np.cross(n, ft)).max()
        np.testing.assert_allclose(tq[0], -a1 * np.cross(n, ft), rtol=1e-9, atol=1e-12 * scale)
        np.testing.assert_allclose(tq[1], -a2 * np.cross(n, ft), rtol=1e-9, atol=1e-12 * scale)
    assert s > 1.7e-5


def test_liggghts_dialect_levers_and_gap():
    """The liggghts dialect (cohesion easo/capillary/viscous): s_min = 1.01 R* (minSeparationDistanceRatio),
    larger than these gaps, so the coefficients are those at 1.01 R*; a stretched bridge's velocity and torque
    take the full radii as lever arms."""
    omega = 20.0
    sim = spin_at_gap({"dialect": "liggghts"}, 4e-5, omega)
    f, tq = sim.particles.forces, sim.particles.torques
    expected = goldman(ETA, R_EFF, 2 * R * omega, 1.01 * R_EFF)
    assert f[0, 1] == pytest.approx(-expected, rel=1e-9)
    assert tq[0, 2] == pytest.approx(-R * expected, rel=1e-9)
    sim = pair({"dialect": "liggghts"})
    while gap_of(sim) < 1e-4:
        sim.advance(1)
    assert sim.particles.forces[0, 0] == pytest.approx(reynolds(ETA, R_EFF, 2 * SPEED, 1.01 * R_EFF), rel=1e-9)


def test_mercurydpm_dialect_cuts_off():
    """The mercurydpm dialect (LiquidMigrationWilletViscous): no viscous force while touching nor within the
    limiting distance R*/100, Reynolds beyond it."""
    sim = pair({"dialect": "mercurydpm"})
    limit = 0.01 * R_EFF
    seen = [0, 0]
    while gap_of(sim) < 3 * limit:
        sim.advance(1)
        s, f = gap_of(sim), sim.particles.forces[0, 0]
        if s <= limit:
            assert f == 0.0
            seen[0] += 1
        else:
            assert f == pytest.approx(reynolds(ETA, R_EFF, 2 * SPEED, s), rel=1e-9)
            seen[1] += 1
    assert min(seen) > 5


def test_stress_read_back_includes_the_viscous_force():
    """wetdem.contact_forces (the stress fields' forces): a bridge's force is its capillary plus its viscous
    force, the one the engine applied (kinematic spheres: the same velocities)."""
    from wetdem.contact_forces import pair_forces
    from wetdem.state import periodic_arrays
    from wetdem.engine import FRICTION, TENSION
    sim = pair({"model": "willett-analytic"}, radii=(1.1e-3, 0.9e-3))
    separate_to(sim, 3e-5)
    sim.particles.velocities = [[0.003, 0.01, 0.0], [-0.004, 0.0, 0.002]]
    sim.particles.angular_velocities = [[0.0, 0.0, 5.0], [2.0, 0.0, 0.0]]
    sim.advance(3)
    n_pairs = sim.NL.start[-1]
    contact, capillary = np.zeros((n_pairs, 3)), np.zeros((n_pairs, 3))
    P, NL = sim.P, sim.NL
    pair_forces(P.pos, P.vel, P.omega, P.radius, P.species, NL.start, NL.j, NL.image, NL.touch, NL.xi, NL.bridge,
                sim.tables, sim.params[TENSION] != 0, sim.params[FRICTION] != 0, *periodic_arrays(sim.periodic),
                sim.liquid.lpar, sim.liquid.lint, contact, capillary)
    k = int(np.flatnonzero(NL.bridge[:n_pairs] > 0)[0])
    i = int(np.searchsorted(NL.start, k, side="right") - 1)
    force = sim.F.force.sum(axis=0)
    np.testing.assert_allclose(capillary[k], force[i], rtol=1e-12)
    assert abs(capillary[k, 1]) > 1e-3 * np.linalg.norm(capillary[k])      # a tangential part: the viscous one


def on_wall(liquid=None, overlap=1e-6, wall_velocity=(0.0, 0.0, 0.0)):
    """A heavy free sphere (walls act on free particles only) touching the plane z = 0 by ``overlap`` (so a
    wall bridge forms), moving away at SPEED; the wall translates within itself at ``wall_velocity``.
    Fixed-volume bridges on a dry wall without capillary force (model none) and no contact force, unless
    ``liquid`` says otherwise."""
    table = {"mode": "fixed", "bridge_volume": 2e-11, "model": "none", "viscosity": ETA, "walls": "dry"}
    table.update(liquid or {})
    scene = placed_scene([[0, 0, R - overlap]], [R], [[0, 0, SPEED]], liquid=table, dt=1e-5,
                         material={"density": 1e6}, contact={"normal": "none", "tangential": "none"},
                         walls=[{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1],
                                 "velocity": list(wall_velocity)}])
    return wetdem.Simulation(scene)


def lift_to(sim, gap):
    """Advance until the sphere's gap to the wall reaches ``gap`` [m], then stop it."""
    while sim.particles.positions[0, 2] - R < gap:
        sim.advance(1)
    assert sim.liquid.wall_bridge[0, 0] > 0
    sim.particles.velocities = np.zeros((1, 3))


def pass_velocities(sim):
    """The velocity and spin the last force pass saw: the half-step ones, v - dt/2 F/m and w - dt/2 T/I (no
    gravity in these scenes)."""
    f, tq = sim.particles.forces[0], sim.particles.torques[0]
    return (sim.particles.velocities[0] - 0.5 * sim.dt * f * sim.P.inv_mass[0],
            sim.particles.angular_velocities[0] - 0.5 * sim.dt * tq * sim.P.inv_inertia[0])


def test_squeeze_film_on_a_wall_is_reynolds():
    """A sphere approaching a plane wall: the force at every gap is the sphere-plane Reynolds force
    6 pi eta R^2 v/s (R* = R) at the speed v of the pass, along the normal, pushing it off (1e-9)."""
    sim = on_wall()
    lift_to(sim, 2e-4)
    sim.particles.velocities = [[0, 0, -SPEED]]
    checked = 0
    while sim.particles.positions[0, 2] - R > 2e-6:
        sim.advance(1)
        s = sim.particles.positions[0, 2] - R
        f = sim.particles.forces[0]
        v, _ = pass_velocities(sim)
        assert f[2] == pytest.approx(reynolds(ETA, R, -v[2], s), rel=1e-9) and np.all(f[:2] == 0.0)
        checked += 1
    assert checked > 500


def test_wall_sliding_under_a_sphere_is_goldman():
    """A sphere at a fixed gap above a wall that slides at speed U: Goldman, Cox & Brenner's drag
    6 pi eta R (8/15 ln(R/s) + 0.9588) (U - v) along the wall's motion, and the torque -(R + s/2) n x F_t
    (1e-9), with the small normal Reynolds force of the pass's v_z; and a sphere sliding over a wall at rest,
    by the same formula with the relative speed."""
    speed = 0.02
    for target in (1e-5, 1e-4):
        for wall, sphere in ((speed, 0.0), (0.0, -speed)):
            sim = on_wall(wall_velocity=(wall, 0.0, 0.0))
            lift_to(sim, target)
            sim.particles.velocities = [[sphere, 0, 0]]
            sim.advance(1)
            s = sim.particles.positions[0, 2] - R
            f, tq = sim.particles.forces[0], sim.particles.torques[0]
            v, w = pass_velocities(sim)
            lever = R + 0.5 * s
            slip = wall - v[0] + lever * w[1]        # the wall's surface against the sphere's point at -lever z
            expected = goldman(ETA, R, slip, s)
            assert f[0] == pytest.approx(expected, rel=1e-9) and f[1] == 0.0
            assert f[2] == pytest.approx(reynolds(ETA, R, -v[2], s), rel=1e-9)      # the small v_z of the pass
            assert tq[1] == pytest.approx(-lever * expected, rel=1e-9) and tq[0] == 0.0 and tq[2] == 0.0


def test_stress_read_back_includes_the_viscous_wall_force():
    """wetdem.contact_forces.wall_forces: a wall bridge's force is its capillary plus its viscous force, the
    one the engine applied (read back at the pass's velocities)."""
    from wetdem.contact_forces import wall_forces
    from wetdem.engine import FRICTION, TENSION
    sim = on_wall({"model": "willett-analytic"})
    lift_to(sim, 3e-5)
    sim.particles.velocities = [[0.01, 0.0, -0.002]]
    sim.particles.angular_velocities = [[0.0, 4.0, 0.0]]
    sim.advance(2)
    P = sim.P
    shape = (len(P.radius), sim.walls.kind.shape[0], 3)
    contact, capillary, branch = np.zeros(shape), np.zeros(shape), np.zeros(shape)
    v, w = pass_velocities(sim)             # the read-back at the velocities the engine's pass saw
    wall_forces(P.pos, v[None, :], w[None, :], P.radius, P.species, sim.walls, sim.tables, sim.params[TENSION] != 0,
                sim.params[FRICTION] != 0, sim.liquid.wall_bridge, sim.liquid.lpar, sim.liquid.lint, contact,
                capillary, branch)
    np.testing.assert_allclose(capillary[0, 0], sim.F.force.sum(axis=0)[0], rtol=1e-12)
    assert abs(capillary[0, 0, 0]) > 1e-3 * np.linalg.norm(capillary[0, 0])   # a tangential part: the viscous one


def free_pair(viscosity, steps=4000, dt=2e-6):
    """Two free spheres that start touching, moving apart and sliding, one spinning: the bridge forms and is
    stretched (no capillary force: model none, so that they fly apart); the contact is elastic and
    frictionless (the spins change by the viscous torque alone). Returns the simulation and, from the first
    step with a gap on, every step's (mechanical energy, positions, velocities, spins, forces, torques)."""
    r1, r2 = 1.0e-3, 0.9e-3
    half = 0.5 * (r1 + r2 - 2e-6)
    scene = placed_scene([[-half, 0, 0], [half, 0, 0]], [r1, r2], [[-0.004, 0.003, 0.0], [0.005, -0.002, 0.001]],
                         [[0.0, 0.0, 30.0], [0.0, 0.0, 0.0]], dt=dt,
                         material={"damping_normal": 0.0, "friction": 0.0},
                         liquid={"mode": "fixed", "bridge_volume": 2e-11, "model": "none", "viscosity": viscosity})
    sim = wetdem.Simulation(scene)
    while gap_of(sim) <= 0.0:
        sim.advance(1)
    rows = []
    for _ in range(steps):
        p = sim.particles
        rows.append((mechanical_energy(sim)["total"], p.positions, p.velocities, p.angular_velocities, p.forces,
                     p.torques))
        sim.advance(1)
    assert sim.n_bridges() == 1 and gap_of(sim) > 0
    return sim, rows, (r1, r2)


def viscous_power(x, v, w, radii, eta):
    """The viscous forces' power on the pair [W] (Reynolds + Goldman at the gap's middle, the gap held at
    s_min = 1e-3 R*), ≤ 0."""
    r1, r2 = radii
    d = x[0] - x[1]
    dist = np.linalg.norm(d)
    n, s = d / dist, dist - r1 - r2
    r_eff = r1 * r2 / (r1 + r2)
    a1, a2 = r1 + 0.5 * s, r2 + 0.5 * s
    vc = v[0] - v[1] - np.cross(a1 * w[0] + a2 * w[1], n)
    vn = vc @ n
    vt = vc - vn * n
    s = max(s, 1e-3 * r_eff)
    return -(reynolds(eta, r_eff, 1.0, s) * vn * vn + goldman(eta, r_eff, 1.0, s) * (vt @ vt))


def test_viscous_force_dissipates_its_work():
    """A free bridged pair flying apart and sliding, one sphere spinning: the viscous forces are the only ones,
    and they take energy at every step. The kinetic energy (with the spins) lost is the work of the applied
    forces and torques, sum of ½(F_n + F_n+1)·Δx and ½(τ_n + τ_n+1)·ω_n+½ Δt (with Verlet's end term, to 1e-8),
    and it is ∫F·v dt of Reynolds' and Goldman's forces along the trajectory (to 2e-3: the force pass sees the
    half-step velocities, a lag of Δt/2 against the drag time m/c); without viscosity nothing is lost."""
    sim, rows, radii = free_pair(ETA)
    dt = sim.dt
    energy = np.array([r[0] for r in rows])
    lost = energy[-1] - energy[0]
    assert lost < 0 and np.all(np.diff(energy) < 0)
    mass, inertia = 1.0 / sim.P.inv_mass[np.argsort(sim.P.ids)], 1.0 / sim.P.inv_inertia[np.argsort(sim.P.ids)]
    work = 0.0
    for (_, x0, v0, w0, f0, t0), (_, x1, v1, w1, f1, t1) in zip(rows[:-1], rows[1:]):
        spin_half = w0 + 0.5 * dt * t0 / inertia[:, None]
        work += np.sum(0.5 * (f0 + f1) * (x1 - x0)) + np.sum(0.5 * (t0 + t1) * spin_half) * dt
    ends = [np.sum(np.sum(rows[k][4] ** 2, axis=1) / mass + np.sum(rows[k][5] ** 2, axis=1) / inertia)
            for k in (0, -1)]
    work += (ends[1] - ends[0]) * dt * dt / 8.0
    assert lost == pytest.approx(work, rel=1e-8)
    power = np.array([viscous_power(x, v, w, radii, ETA) for _, x, v, w, _, _ in rows])
    assert np.all(power < 0)
    dissipated = float(np.sum(0.5 * (power[1:] + power[:-1])) * dt)
    assert lost == pytest.approx(dissipated, rel=2e-3)
    assert abs(rows[-1][3][1, 2]) > 0.1                     # the torque spins the second sphere up
    _, still, _ = free_pair(0.0, steps=500)
    assert still[-1][0] == still[0][0]


def cluster_scene(liquid, threads=1, n=40, seed=7):
    """A loose cluster of wet spheres flying into each other (bridges form and rupture), no walls."""
    rng = np.random.default_rng(seed)
    pos = (np.array([[x, y, z] for x in range(4) for y in range(5) for z in range(2)], float) * 2.4e-3)[:n]
    pos += rng.uniform(-5e-5, 5e-5, pos.shape)
    vel = rng.normal(0.0, 0.05, pos.shape) - 0.02 * (pos - pos.mean(axis=0)) / 2.4e-3
    table = {"mode": "migration", "film_volume": 1e-11, "max_bridge_volume": 4e-11}
    table.update(liquid)
    return placed_scene(pos, rng.uniform(0.95e-3, 1.05e-3, n), vel, rng.normal(0, 20.0, pos.shape), liquid=table,
                        threads=threads, steps_per_contact=50)      # the step counts below are written for t_c/50


def run_cluster(scene, steps=3000, threads=1):
    sim = wetdem.Simulation(scene, threads=threads)
    sim.advance(steps)
    return sim


def state_bytes(sim):
    return b"".join(a.tobytes() for a in (sim.particles.positions, sim.particles.velocities,
                                          sim.particles.angular_velocities, sim.particles.film_volumes))


def test_zero_viscosity_changes_no_bit():
    """liquid.viscosity = 0 is the key left out: the same trajectory, bit for bit (no viscous code runs)."""
    a = run_cluster(cluster_scene({}))
    b = run_cluster(cluster_scene({"viscosity": 0.0}))
    assert state_bytes(a) == state_bytes(b)
    assert a.liquid.tally[0] > 10 and a.liquid.tally[1] > 0        # bridges formed and ruptured


@pytest.mark.parametrize("threads", [1, 2])
def test_viscous_run_is_deterministic_and_conserves_liquid(threads):
    """With viscosity: the same bits twice for a thread count; the liquid is conserved; the viscosity slows the
    cluster down (its kinetic energy is below the inviscid one's)."""
    scene = cluster_scene({"viscosity": 0.05})
    a, b = run_cluster(scene, threads=threads), run_cluster(scene, threads=threads)
    assert state_bytes(a) == state_bytes(b)
    start = wetdem.Simulation(scene, threads=threads).liquid_balance()["total"]
    assert a.liquid_balance()["total"] == pytest.approx(start, rel=1e-12)
    assert a.liquid.tally[0] > 10
    inviscid = run_cluster(cluster_scene({}), threads=threads)
    assert a.kinetic_energy() < inviscid.kinetic_energy()


def test_restart_with_viscosity_gives_identical_bits(tmp_path):
    """The split-bottom sector (angular-periodic seams: turned images) with viscous bridges: N + M steps ==
    N steps, checkpoint, restart, M steps, every engine array bit for bit."""
    from test_reliability import assert_same_bits, engine_arrays
    from wetdem.io.checkpoint import save_checkpoint
    scene = wetdem.load_scene(os.path.join(ROOT, "models", "split-bottom-mini.toml"),
                              {"particles.count": 300, "simulation.progress": False,
                               "particles.settle_max_time": 0.03, "liquid.viscosity": 0.01})
    a = wetdem.Simulation(scene)
    a.advance(1500)
    path = str(tmp_path / "ck.npz")
    save_checkpoint(path, a)
    a.advance(1500)
    b = wetdem.Simulation(scene, restart=path)
    b.advance(1500)
    assert a.n_bridges() > 20
    assert_same_bits(engine_arrays(a), engine_arrays(b))


@pytest.mark.parametrize("value, text", [(-1e-3, "must be >= 0.0 [Pa s]"), (float("nan"), "must be finite"),
                                         (float("inf"), "must be finite"), ("thick", "must be a number")])
def test_bad_viscosity_is_refused_naming_the_key(value, text):
    with pytest.raises(SceneError) as err:
        wetdem.load_scene(cluster_scene({"viscosity": value}))
    assert "liquid.viscosity" in str(err.value) and text in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("table, key, text", [
    ({"viscosity": 1e-3, "viscous_min_gap": 0.0}, "liquid.viscous_min_gap", "must be > 0 [m]"),
    ({"viscosity": 1e-3, "viscous_min_gap": -1e-6}, "liquid.viscous_min_gap", "must be > 0 [m]"),
    ({"viscosity": 1e-3, "viscous_min_gap": float("inf")}, "liquid.viscous_min_gap", "must be finite"),
    ({"viscous_min_gap": 1e-6}, "liquid.viscous_min_gap", "has no effect without viscous forces"),
])
def test_bad_smallest_gap_is_refused_naming_the_key(table, key, text):
    with pytest.raises(SceneError) as err:
        wetdem.load_scene(cluster_scene(table))
    assert key in str(err.value) and text in str(err.value) and "\n" not in str(err.value)


def test_viscosity_of_a_dry_scene_is_refused():
    scene = cluster_scene({})
    scene["liquid"] = {"mode": "none", "viscosity": 1e-3}
    with pytest.raises(SceneError, match="liquid.viscosity.*has no effect with liquid.mode = 'none'"):
        wetdem.load_scene(scene)


def test_keys_are_documented_with_units():
    from wetdem.scene import SCHEMA
    keys = SCHEMA.keys["liquid"].keys
    assert keys["viscosity"].unit == "Pa s" and keys["viscosity"].default == 0.0
    assert keys["viscous_min_gap"].unit == "m" and keys["viscous_min_gap"].default == "auto"
    text = open(os.path.join(ROOT, "docs", "liquid.md"), encoding="utf-8").read()
    section = text[text.index("## Viscous forces"):]
    for needle in ("`viscosity`", "`viscous_min_gap`", "Pa s", "Goldman", "Reynolds"):
        assert needle in section


def test_dialects_name_their_viscous_model():
    from wetdem.dialects import DIALECTS
    assert {name: d.viscous_model for name, d in DIALECTS.items()} == {
        "wetdem": "lubrication", "mercurydpm": "lubrication", "yade": "none", "liggghts": "lubrication",
        "liggghts-manual": "lubrication"}
    assert (DIALECTS["mercurydpm"].viscous_gap_rule, DIALECTS["mercurydpm"].viscous_min_gap_ratio) == ("cutoff", 0.01)
    assert (DIALECTS["liggghts"].viscous_min_gap_ratio, DIALECTS["liggghts"].viscous_lever) == (1.01, "radius")
