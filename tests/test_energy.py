"""Conservation laws of the integrator and the contact forces (docs/model.md).

- Undamped, frictionless spheres in a periodic box: kinetic + elastic energy (½ k_n δ², computed here
  from positions and radii by a brute-force minimum-image pair search) stays bounded.
- Friction on, no damping: the total energy (kinetic + normal spring + tangential spring) never grows.
- Linear momentum in a periodic box and angular momentum of a free cluster (about its centre of mass,
  particle spins included) are constant to round-off.

Why round-off for the momenta: every pair force is added to i and subtracted from j, and for the
tangential force both lever arms r − δ/2 end at the same contact point (|x_i − x_j| = r_i + r_j − δ),
so Σ (x × F + τ) = 0 at every force evaluation; the kick changes Σ m x × v + I ω by ½Δt Σ (x × F + τ)
and the drift x += Δt v leaves x × v unchanged. Nothing but rounding is left.
"""
import math

import numpy as np

import wetdem

from scenes import placed_scene

R = 0.0011
RHO = 2000.0
KN, KT = 110.0, 12.0
MASS = RHO * 4.0 / 3.0 * math.pi * R**3


def random_packing(n, box, radius, rng, periodic=True, min_gap=0.02):
    """Random sequential addition of n spheres without overlap (gap ≥ min_gap r) in a cube."""
    pos = np.empty((0, 3))
    while len(pos) < n:
        p = rng.uniform(0.0, box, 3)
        d = pos - p
        if periodic:
            d -= box * np.round(d / box)
        if len(pos) == 0 or (d**2).sum(axis=1).min() >= (2.0 * radius * (1.0 + min_gap)) ** 2:
            pos = np.vstack([pos, p])
    return pos


def elastic_energy(positions, radii, box=None, kn=KN):
    """Σ ½ k_n δ² over all touching pairs, brute force (minimum image when ``box`` is given)."""
    d = positions[:, None, :] - positions[None, :, :]
    if box is not None:
        d -= box * np.round(d / box)
    dist = np.sqrt((d**2).sum(axis=-1))
    overlap = (radii[:, None] + radii[None, :] - dist)[np.triu_indices(len(radii), 1)]
    overlap = overlap[overlap > 0.0]
    return 0.5 * kn * float((overlap**2).sum()), len(overlap)


def box_scene(pos, vel, box, friction, damping, omega=None):
    n = len(pos)
    return placed_scene(pos, [R] * n, vel, np.zeros((n, 3)) if omega is None else omega, dt="auto",
                        material={"density": RHO, "stiffness_normal": KN, "stiffness_tangential": KT if friction else 0.0,
                                  "damping_normal": 0.002 if damping else 0.0,
                                  "damping_tangential": 0.0005 if damping else 0.0, "friction": 0.5 if friction else 0.0},
                        contact={"tangential": "coulomb" if friction else "none", "normal_tension": True},
                        geometry={"kind": "box", "lower": [0.0, 0.0, 0.0], "upper": [box] * 3,
                                  "periodic": [True, True, True]})


N_GAS = 100
PHI = 0.3
BOX = (N_GAS * 4.0 / 3.0 * math.pi * R**3 / PHI) ** (1.0 / 3.0)     # 12.3 mm, 4.7 cells


def gas(seed, sigma=0.05):
    rng = np.random.default_rng(seed)
    pos = random_packing(N_GAS, BOX, R, rng)
    vel = rng.normal(0.0, sigma, (N_GAS, 3))
    return pos, vel, rng


def test_elastic_energy_bounded_periodic():
    """Undamped, frictionless, 100 spheres at φ = 0.3, 1e5 steps at t_c/50 (~8 touching pairs at any
    time, each touch lasting t_c = 50 steps: ~1.5e4 collisions; particles cross the periodic faces
    and are wrapped back at the rebuilds).

    Velocity Verlet is symplectic, so there is no secular drift for a smooth force; the linear spring
    has a kink at touch and release, which leaves a residual of a few 0.1 (ω dt)² (≈ 1e-3 at t_c/50)
    of a pair's normal energy per collision, of either sign depending on where in a step the contact
    starts and ends. ~1.5e4 such collisions of ~E/(3N) each add up as a random walk to ~2e-4 E. An
    inconsistent scheme (a force from the wrong positions, a pair missed or doubled across the
    periodic boundary, positions wrapped without their history) errs by O(ω dt) ≈ 6% per affected
    collision, which over this run is far beyond the bound 2e-3 used here."""
    pos, vel, _ = gas(7)
    sim = wetdem.Simulation(box_scene(pos, vel, BOX, friction=False, damping=False))
    assert elastic_energy(sim.particles.positions, sim.particles.radii, BOX)[0] == 0.0
    e0 = sim.kinetic_energy()
    energies, touching, wraps = [], [], 0
    previous = sim.particles.positions
    for _ in range(100):
        sim.advance(1000)
        x, r = sim.particles.positions, sim.particles.radii
        assert np.all((x >= -0.5 * BOX) & (x <= 1.5 * BOX))        # wrapped at rebuilds
        wraps += int((np.abs(x - previous) > 0.5 * BOX).sum())
        previous = x
        el, n_touch = elastic_energy(x, r, BOX)
        assert n_touch == sim.n_contacts()
        energies.append(sim.kinetic_energy() + el)
        touching.append(n_touch)
    rel = np.array(energies) / e0 - 1.0
    assert sum(touching) > 100                   # collisions did happen
    assert wraps > 10                            # and the periodic faces were crossed
    assert np.abs(rel).max() < 2e-3, rel
    # no trend: the energy of the last quarter is the energy of the first quarter
    assert abs(rel[-25:].mean() - rel[:25].mean()) < 1e-3, rel


def tangential_energy(sim, kt=KT):
    pairs, xi = sim.contact_pairs()
    return 0.5 * kt * float((xi**2).sum())


def test_friction_never_creates_energy():
    """Friction on (μ = 0.5, k_t = 12 N/m), no damping: Coulomb slip only dissipates, so the total
    energy kinetic (with spin) + ½ k_n δ² + ½ k_t |ξ|² must not grow, up to the same integration
    residual as in the elastic test (2e-3 of the energy at the previous sample, 200 steps ≈ 30
    collisions earlier, and of the initial energy). Since the tangential springs hold ≥ 0 energy,
    kinetic + normal elastic energy alone must stay below the initial energy as well."""
    pos, vel, _ = gas(11)
    sim = wetdem.Simulation(box_scene(pos, vel, BOX, friction=True, damping=False))
    e0 = sim.kinetic_energy()
    previous = e0
    spun = 0.0
    for _ in range(250):
        sim.advance(200)
        el, _ = elastic_energy(sim.particles.positions, sim.particles.radii, BOX)
        et = tangential_energy(sim)
        e = sim.kinetic_energy() + el + et
        assert e <= previous * (1.0 + 2e-3), (e / previous, e / e0)
        assert e - et <= e0 * (1.0 + 2e-3)
        previous = e
        spun = max(spun, float(np.abs(sim.particles.angular_velocities).max()))
    assert previous < 0.9 * e0            # the friction did act ...
    assert spun * R > 0.01                # ... and spun the particles up (m/s at the surface)


def test_linear_momentum_periodic_box():
    """Total momentum of a periodic granular gas with friction and damping (pairs through the
    periodic images included) stays at its initial, non-zero value to round-off."""
    pos, vel, rng = gas(3)
    vel += np.array([0.02, -0.01, 0.03])
    omega = rng.normal(0.0, 30.0, (N_GAS, 3))
    sim = wetdem.Simulation(box_scene(pos, vel, BOX, friction=True, damping=True, omega=omega))
    m = sim.particles.masses
    assert np.allclose(m, MASS, rtol=1e-12)
    p0 = (m[:, None] * sim.particles.velocities).sum(axis=0)
    scale = float((m * np.linalg.norm(sim.particles.velocities, axis=1)).sum())
    touched = 0
    for _ in range(20):
        sim.advance(1000)
        touched += sim.n_contacts()
        p = (m[:, None] * sim.particles.velocities).sum(axis=0)
        assert np.abs(p - p0).max() < 1e-12 * scale, (p - p0) / scale
    assert touched > 20
    assert sim.kinetic_energy() < 0.9 * 0.5 * float((m * (vel**2).sum(axis=1)).sum())   # it did collide


def test_angular_momentum_free_cluster():
    """40 spheres thrown together (converging velocities, random spins, friction and damping on,
    no walls, no gravity): L = Σ m (x − X) × (v − V) + I ω about the centre of mass X stays constant
    to round-off while the spheres collide, stick, slide, spin and fly apart again."""
    rng = np.random.default_rng(5)
    n, ball = 40, 0.009
    pos = random_packing(n, ball, R, rng, periodic=False)
    centre = pos.mean(axis=0)
    vel = -15.0 * (pos - centre) + rng.normal(0.0, 0.01, (n, 3)) + np.array([0.01, 0.0, -0.02])
    omega = rng.normal(0.0, 50.0, (n, 3))
    scene = box_scene(pos, vel, ball, friction=True, damping=True, omega=omega)
    scene["geometry"] = {"kind": "none"}
    sim = wetdem.Simulation(scene)
    m = sim.particles.masses
    inertia = 0.4 * m * sim.particles.radii**2

    def momenta():
        x, v, w = sim.particles.positions, sim.particles.velocities, sim.particles.angular_velocities
        big_x = (m[:, None] * x).sum(axis=0) / m.sum()
        big_v = (m[:, None] * v).sum(axis=0) / m.sum()
        orbital = (m[:, None] * np.cross(x - big_x, v - big_v)).sum(axis=0)
        spin = (inertia[:, None] * w).sum(axis=0)
        scale = float((m * np.linalg.norm(x - big_x, axis=1) * np.linalg.norm(v - big_v, axis=1)).sum()
                      + (inertia * np.linalg.norm(w, axis=1)).sum())
        return orbital + spin, spin, scale, (m[:, None] * v).sum(axis=0)

    l0, s0, scale, p0 = momenta()
    contacts, spin_exchanged = [], 0.0
    for _ in range(50):
        sim.advance(100)
        contacts.append(sim.n_contacts())
        l, s, _, p = momenta()
        spin_exchanged = max(spin_exchanged, float(np.abs(s - s0).max()))
        assert np.abs(l - l0).max() < 1e-12 * scale, (l - l0) / scale
        assert np.abs(p - p0).max() < 1e-12 * float((m * np.linalg.norm(vel, axis=1)).sum())
    assert max(contacts) >= 5 and sum(contacts) >= 30     # a real cluster collision
    # torques acted: spin and orbital angular momentum were exchanged (by far more than round-off)
    assert spin_exchanged > 0.05 * float((inertia * np.linalg.norm(omega, axis=1)).sum())
