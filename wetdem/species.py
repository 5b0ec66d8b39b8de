"""Materials (species) → dense pair tables and the contact time that sets the automatic time step."""
import math

import numpy as np

from .errors import SceneError
from .state import PairTables

PAIR_KEYS = {"kn": "stiffness_normal", "kt": "stiffness_tangential", "gn": "damping_normal",
             "gt": "damping_tangential", "mu": "friction"}


def pair_tables(species):
    """(S, S) tables of k_n, k_t, γ_n, γ_t, μ; a pair of two species takes the mean of their values."""
    tables = {}
    for short, key in PAIR_KEYS.items():
        v = np.array([s[key] for s in species], float)
        tables[short] = 0.5 * (v[:, None] + v[None, :])
    return PairTables(**tables)


def contact_time(kn, gn, reduced_mass):
    """Duration of a linear spring-dashpot collision t_c = π / sqrt(k_n/m_ij − (γ_n/(2 m_ij))²) [s]."""
    w2 = kn / reduced_mass - (gn / (2.0 * reduced_mass)) ** 2
    if w2 <= 0.0:
        return math.inf
    return math.pi / math.sqrt(w2)


def restitution(kn, gn, reduced_mass):
    """Normal restitution coefficient e = exp(−γ_n t_c / (2 m_ij)) of the linear spring-dashpot."""
    return math.exp(-gn / (2.0 * reduced_mass) * contact_time(kn, gn, reduced_mass))


def shortest_contact_time(tables, species_of_particles, masses, wall_species=()):
    """The shortest t_c over the species pairs that occur, with the lightest particle of each species:
    particle pairs (m_ij = m_a m_b/(m_a + m_b)) and, for each wall species, particle-wall contacts (the wall
    of infinite mass: m_ij = m_a), so that a stiff wall material also limits the time step."""
    present = np.unique(species_of_particles)
    lightest = {s: masses[species_of_particles == s].min() for s in present}
    pairs = [(a, b, lightest[a] * lightest[b] / (lightest[a] + lightest[b])) for a in present for b in present]
    pairs += [(a, w, lightest[a]) for a in present for w in sorted(set(wall_species))]
    best = math.inf
    for a, b, m_ij in pairs:
        tc = contact_time(tables.kn[a, b], tables.gn[a, b], m_ij)
        if not math.isfinite(tc):
            raise SceneError("material.damping_normal", "overdamped: γ_n ≥ 2 sqrt(k_n m_ij), no collision "
                             "time exists", tables.gn[a, b])
        best = min(best, tc)
    return best
