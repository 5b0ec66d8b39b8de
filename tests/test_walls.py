"""Cylinder walls (inside / outside), moving and spinning walls, against the analytic collision."""
import math

import pytest

import wetdem
from wetdem.species import restitution

from scenes import placed_scene

R = 1.1e-3
M = 2000.0 * 4.0 / 3.0 * math.pi * R ** 3


def one_particle(walls, pos, vel, friction=0.0, omega=(0, 0, 0)):
    return placed_scene([pos], [R], [vel], [omega], material={"friction": friction}, walls=walls,
                        steps_per_contact=200)


@pytest.mark.parametrize("inside", [True, False])
def test_radial_impact_on_cylinder_gives_wall_restitution(inside):
    rc = 0.02
    axis_point = [0.0, 0.0, 0.0]
    # start just clear of the surface, moving towards it along x
    x0 = rc - R - 2e-5 if inside else rc + R + 2e-5
    v0 = 0.1 if inside else -0.1
    sim = wetdem.Simulation(one_particle([{"type": "cylinder", "point": axis_point, "axis": [0, 0, 1],
                                           "radius": rc, "inside": inside}], (x0, 0, 0.01), (v0, 0, 0)))
    for _ in range(20000):
        sim.advance(1)
        if sim.n_wall_contacts() == 0 and sim.particles.velocities[0, 0] * v0 < 0:
            break
    e = -sim.particles.velocities[0, 0] / v0
    assert e == pytest.approx(restitution(110.0, 0.002, M), abs=2e-3)
    assert abs(sim.particles.velocities[0, 1]) < 1e-12


def test_spinning_cylinder_drags_particle_along_its_surface():
    """A particle pressed against the inside of a cylinder spinning at Ω picks up tangential velocity in
    the sense of the spin (friction), and no velocity from a non-spinning one."""
    rc = 0.02
    results = []
    for spin in (0.0, 5.0):
        walls = [{"type": "cylinder", "point": [0, 0, 0], "axis": [0, 0, 1], "radius": rc, "inside": True,
                  "angular_velocity": spin}]
        sim = wetdem.Simulation(one_particle(walls, (rc - R - 1e-6, 0, 0.01), (0.05, 0, 0), friction=0.5))
        sim.advance(3000)
        results.append(sim.particles.velocities[0, 1])
    assert results[0] == pytest.approx(0.0, abs=1e-12)
    assert results[1] > 1e-3          # surface moves along +y at x = rc for a spin +z
    assert results[1] < 5.0 * rc      # never faster than the surface


def test_plane_moving_within_itself_drags_but_keeps_the_list():
    """A floor translating along x drags a resting particle by friction; its surface does not move, so
    it triggers no neighbour rebuild."""
    walls = [{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "velocity": [0.2, 0, 0]}]
    scene = one_particle(walls, (0, 0, R - 1e-6), (0, 0, 0), friction=0.5)
    scene["simulation"]["gravity"] = [0, 0, -9.81]
    sim = wetdem.Simulation(scene)
    builds = sim.neighbor_builds
    x0 = sim.particles.positions[0, 0]
    sim.advance(20000)
    assert sim.particles.velocities[0, 0] > 0.01
    moved = sim.particles.positions[0, 0] - x0
    wall_moved = 0.2 * 20000 * sim.dt
    # rebuilds are paid for the particle's own displacement only, not for the wall's slide
    assert sim.neighbor_builds - builds <= moved / (0.5 * sim.skin) + 1
    assert wall_moved > 2 * moved
