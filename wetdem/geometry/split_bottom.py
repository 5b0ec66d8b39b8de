"""The split-bottom shear cell (Fenistein & van Hecke 2003): walls, rough layers, sector.

Inner cylinder R_i (still, particles outside it), outer cylinder R_o (rotating at Ω, particles inside),
bottom plane z = 0 split at R_s: the disc R_i < r < R_s stays still, the ring R_s < r < R_o rotates with
the outer cylinder. The axis is the z axis through the origin. A sector 0 ≤ φ < α of the cell is
simulated with angular-periodic seams (``wetdem.state.sector_periodic``) unless α = 360°.
"""
import math


def angular_velocity(geometry):
    """Ω [rad/s] of the rotating parts from ``rotation_rate`` [rev/s] or ``rotation_rpm`` [1/min]."""
    if geometry["rotation_rate"] is not None:
        return 2.0 * math.pi * geometry["rotation_rate"]
    return 2.0 * math.pi * geometry["rotation_rpm"] / 60.0
