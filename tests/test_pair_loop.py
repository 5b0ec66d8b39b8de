"""The pair loop's blocks of touching pairs (wetdem.pair_loop) against the same contact laws applied in one
plain pass over the list: the forces, torques, springs and contact flags to the last bit, over many blocks,
across the seams of a sector, with two species and touching bridges."""
import math

import numpy as np
import pytest

import wetdem
from wetdem import engine, pair_loop
from wetdem.bridge_law import bridge_law
from wetdem.capillary_laws import effective_radius
from wetdem.contact.pair import sphere_contact
from wetdem.liquid import liquid_arrays
from wetdem.state import NO_IMAGE, periodic_arrays


def packed_sector(liquid):
    """A 30° sector of the split-bottom cell filled with a jittered lattice of overlapping grains of two
    species, with random velocities and spins, so that most listed pairs touch and some cross a seam."""
    rng = np.random.default_rng(7)
    spacing, r = 1.9e-3, 1.0e-3
    cyl = []                                 # (ρ, arc length, z), then jittered by up to 0.1 mm
    for rho in np.arange(0.022, 0.078, spacing):
        for arc in np.arange(0.5, rho * math.radians(30.0) / spacing - 0.5) * spacing:
            for z in np.arange(0.0012, 0.009, spacing):
                cyl.append([rho, arc, z])
    rho, arc, z = (np.array(cyl) + rng.uniform(-1e-4, 1e-4, (len(cyl), 3))).T
    pos = np.column_stack([rho * np.cos(arc / rho), rho * np.sin(arc / rho), z])
    n = len(pos)
    scene = {
        "simulation": {"progress": False, "threads": 1, "gravity": [0.0, 0.0, 0.0]},
        "species": [{"name": "soft", "stiffness_normal": 60.0}, {"name": "hard", "stiffness_normal": 200.0}],
        "material": {"friction": 0.5},
        "geometry": {"kind": "split-bottom", "inner_radius": 0.02, "outer_radius": 0.08, "split_radius": 0.05,
                     "height": 0.01, "sector_deg": 30.0, "walls": "smooth", "rotation_rpm": 0.0},
        "particles": {"positions": pos.tolist(), "radii": rng.uniform(0.95 * r, 1.05 * r, n).tolist(),
                      "species": ["soft", "hard"] * (n // 2) + ["soft"] * (n % 2),
                      "velocities": rng.normal(0.0, 0.05, (n, 3)).tolist(),
                      "angular_velocities": rng.normal(0.0, 30.0, (n, 3)).tolist()},
    }
    if liquid:
        scene["liquid"] = {"mode": "fixed", "bridge_volume": 2e-11}
    return scene


def turn(c, s, x, y):
    return c * x - s * y, s * x + c * y


def one_pass(sim, touch, xi):
    """The pair forces in one plain pass over the list, in list order (updates touch and xi)."""
    P, NL, T = sim.P, sim.NL, sim.tables
    shift, rot = periodic_arrays(sim.periodic)
    dt, tension = sim.params[engine.DT], sim.params[engine.TENSION] != 0.0
    law = bridge_law(sim.liquid.lpar, sim.liquid.lint) if sim.liquid is not None else None
    n = P.pos.shape[0]
    f, tq = np.zeros((n, 3)), np.zeros((n, 3))
    for i in range(n):
        for k in range(NL.start[i], NL.start[i + 1]):
            j, code = NL.j[k], NL.image[k]
            xj, vj, wj = P.pos[j].copy(), P.vel[j].copy(), P.omega[j].copy()
            c, s = 1.0, 0.0
            if code != NO_IMAGE:
                c, s = rot[code]
                if s != 0.0:
                    for v in (xj, vj, wj):
                        v[0], v[1] = turn(c, s, v[0], v[1])
                xj += shift[code]
            d = P.pos[i] - xj
            dist2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
            ri, rj = P.radius[i], P.radius[j]
            if dist2 >= (ri + rj) * (ri + rj):
                touch[k] = 0
                xi[k] = 0.0
                continue
            si, sj = P.species[i], P.species[j]
            n0, n1, n2, fn, t0, t1, t2, m0, m1, m2, ai, aj, *spring = sphere_contact(
                d[0], d[1], d[2], dist2, ri + rj, ri, rj, *P.vel[i], *P.omega[i], *vj, *wj, T.kn[si, sj],
                T.gn[si, sj], T.kt[si, sj], T.gt[si, sj], T.mu[si, sj], tension, True, *xi[k], dt)
            F = np.array([fn * n0, fn * n1, fn * n2])
            if law is not None and NL.bridge[k] > 0.0 and law.contact > 0.0:
                F -= law.contact * effective_radius(ri, rj, law.convention) * np.array([n0, n1, n2])
            F += [t0, t1, t2]
            touch[k] = 1
            xi[k] = spring
            m = np.array([m0, m1, m2])
            tq[i] -= ai * m
            Fj = F.copy()
            if s != 0.0:
                m[0], m[1] = turn(c, -s, m[0], m[1])
                Fj[0], Fj[1] = turn(c, -s, Fj[0], Fj[1])
            tq[j] -= aj * m
            f[i] += F
            f[j] -= Fj
    return f, tq


@pytest.mark.parametrize("liquid", [False, True])
def test_blocks_give_the_forces_of_one_pass(liquid):
    sim = wetdem.Simulation(packed_sector(liquid))
    sim.advance(3)                           # springs and bridges in place
    P, NL, T = sim.P, sim.NL, sim.tables
    n = P.pos.shape[0]
    touch, xi = NL.touch.copy(), NL.xi.copy()
    f_ref, tq_ref = one_pass(sim, touch, xi)
    listed_pairs = NL.start[n]
    assert touch[:listed_pairs].sum() > 5 * pair_loop.BLOCK             # several blocks
    shift, rot = periodic_arrays(sim.periodic)
    codes = NL.image[:listed_pairs].astype(np.int64)
    across = (codes != NO_IMAGE) & (rot[np.minimum(codes, len(rot) - 1), 1] != 0.0)
    assert np.count_nonzero(across & (touch[:listed_pairs] == 1)) > 10          # pairs across a seam
    bridge, event, _, pending, lpar, lint, *_ = liquid_arrays(NL, sim.liquid)
    f, tq = np.zeros((n, 3)), np.zeros((n, 3))
    pair_loop.pair_range(0, n, P.pos, P.vel, P.omega, P.radius, P.species, NL.start, NL.j, NL.image, NL.touch,
                         NL.xi, T, f, tq, sim.params[engine.DT], sim.params[engine.TENSION] != 0.0, True, shift,
                         rot, bridge, event, pending, lpar, lint, sim.F.block[0], sim.F.block_pairs[0])
    np.testing.assert_array_equal(f, f_ref)
    np.testing.assert_array_equal(tq, tq_ref)
    np.testing.assert_array_equal(NL.touch[:listed_pairs], touch[:listed_pairs])
    np.testing.assert_array_equal(NL.xi[:listed_pairs], xi[:listed_pairs])
