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


# wall order of the cell (the rough-wall particles name their carrier wall by this index)
BOTTOM_DISC, BOTTOM_RING, INNER_CYLINDER, OUTER_CYLINDER = range(4)


def cell_walls(geometry, species):
    """The four analytic walls of the cell as wall dicts (``wetdem.geometry.walls.wall_tables``)."""
    omega = angular_velocity(geometry)
    r_i, r_o, r_s = geometry["inner_radius"], geometry["outer_radius"], geometry["split_radius"]
    up = [0.0, 0.0, 1.0]
    common = dict(point=[0.0, 0.0, 0.0], velocity=[0.0, 0.0, 0.0], species=species, axis=up, normal=up)
    return [
        dict(common, name="disc", type="plane", angular_velocity=0.0, radius=None, inside=True, span=[0.0, r_s]),
        dict(common, name="ring", type="plane", angular_velocity=omega, radius=None, inside=True,
             span=[r_s, math.inf]),
        dict(common, name="inner", type="cylinder", angular_velocity=0.0, radius=r_i, inside=False,
             span=[0.0, math.inf]),
        dict(common, name="outer", type="cylinder", angular_velocity=omega, radius=r_o, inside=True,
             span=[0.0, math.inf]),
    ]


def sector_angle(geometry):
    """α [rad] of an angular-periodic sector, or None for the full cell."""
    alpha = geometry["sector_deg"]
    return None if alpha >= 360.0 else math.radians(alpha)


def check_geometry(geometry):
    """Consistency of the cell keys (R_i < R_s < R_o, α a divisor of 360°, one rotation rate)."""
    from ..errors import SceneError
    for key in ("inner_radius", "outer_radius", "split_radius", "height"):
        if geometry[key] is None:
            raise SceneError(f"geometry.{key}", "is required for the split-bottom cell")
    r_i, r_o, r_s = geometry["inner_radius"], geometry["outer_radius"], geometry["split_radius"]
    if not r_i < r_s:
        raise SceneError("geometry.split_radius", f"must exceed inner_radius ({r_i} m)", r_s)
    if not r_s < r_o:
        raise SceneError("geometry.split_radius", f"must be below outer_radius ({r_o} m)", r_s)
    sectors = 360.0 / geometry["sector_deg"]
    if abs(sectors - round(sectors)) > 1e-9:
        raise SceneError("geometry.sector_deg", "must divide 360 (e.g. 360, 180, 90, 45, 30)", geometry["sector_deg"])
    given = [k for k in ("rotation_rate", "rotation_rpm") if geometry[k] is not None]
    if len(given) != 1:
        raise SceneError("geometry.rotation_rate", "give exactly one of rotation_rate [rev/s] or rotation_rpm "
                         "[1/min]", given or None)


def check_sector_width(geometry, cell, smallest_radius):
    """No pair may meet both directly and through an image: for that, every particle must lie farther
    than two neighbour cells from its own image, |x − R(α) x| = 2 ρ sin(α/2) ≥ 2 cell, and the centres
    nearest the axis sit at ρ ≈ R_i + r_min (checked with 0.9 r_min, for the overlap with the wall)."""
    from ..errors import SceneError
    alpha = sector_angle(geometry)
    if alpha is None:
        return
    chord = 2.0 * (geometry["inner_radius"] + 0.9 * smallest_radius) * math.sin(min(alpha, math.pi) / 2.0)
    if chord < 2.0 * cell:
        raise SceneError("geometry.sector_deg", f"the sector is too narrow at the inner cylinder (a centre there "
                         f"lies {chord:.3g} m from its image, less than two neighbour cells, {2 * cell:.3g} m); "
                         "widen it or enlarge inner_radius", geometry["sector_deg"])


def split_rows(r_s, r, alpha):
    """Two rows of touching rough grains of radius r along the split, centres at ρ = R_s − r (disc) and
    R_s + r (ring), z = r: the ring's grains pass the disc's with their surfaces just touching at the
    split, so no free grain can drop between a still and a moving rough grain and be pinched there."""
    import numpy as np
    centres, carriers = [], []
    for rho, wall in ((r_s - r, BOTTOM_DISC), (r_s + r, BOTTOM_RING)):
        count = int(alpha / (2.0 * math.asin(min(1.0, r / rho))))
        step = alpha / count
        phi = (np.arange(count) + 0.5) * step
        centres.append(np.column_stack([rho * np.cos(phi), rho * np.sin(phi), np.full(count, r)]))
        carriers.append(np.full(count, wall, np.int32))
    return np.concatenate(centres), np.concatenate(carriers)


def fill(particles, geometry, seed):
    """Generated particles of the cell: the rough-wall layers (when geometry.walls = 'rough') and the
    free particles, all without overlap in the sector. Returns centres, radii, and the carrier wall of
    each particle (−1 for a free one)."""
    import numpy as np

    from ..errors import SceneError
    from ..generate import ANNULUS, insert
    r_i, r_o, r_s, top = (geometry["inner_radius"], geometry["outer_radius"], geometry["split_radius"],
                          geometry["height"])
    alpha = math.radians(geometry["sector_deg"])
    count = particles["count"]
    rng = np.random.default_rng(seed)
    radii = rng.uniform(particles["radius_min"], particles["radius_max"], count)
    pos = np.zeros((0, 3))
    fixed_radii = np.zeros(0)
    carrier = np.zeros(0, np.int32)
    origin = np.zeros(3)
    if geometry["walls"] == "rough":
        r = geometry["rough_radius"]
        if r == "auto":
            r = 0.5 * (particles["radius_min"] + particles["radius_max"])
        layers = [  # (r_in, r_out, z_top) of the thin annulus each layer fills
            (r_i, r_o, 2.0 * r),
            (r_i, r_i + 2.0 * r, top),
            (r_o - 2.0 * r, r_o, top),
        ]
        rows, row_carrier = split_rows(r_s, r, alpha)
        pos, fixed_radii, carrier = rows, np.full(len(rows), r), row_carrier
        for k, (a, b, z_top) in enumerate(layers):
            guess = int(2.0 * (alpha / 2.0) * (b * b - a * a) * z_top / (4.0 / 3.0 * math.pi * r ** 3)) + 16
            trial = np.concatenate([fixed_radii, np.full(guess, r)])
            start = np.zeros((len(trial), 3))
            start[:len(pos)] = pos
            placed, out = insert(trial, ANNULUS, origin, np.array([0.0, 0.0, z_top]), a, b, alpha, seed + 7 * k + 1,
                                 300, start, len(pos))
            new = out[len(pos):placed]
            rho = np.hypot(new[:, 0], new[:, 1])
            keep = np.ones(len(new), bool)
            if k == 0:   # the rows along the split are the only rough grains within r of it
                keep = np.abs(rho - r_s) >= r
                wall = np.where(rho < r_s, BOTTOM_DISC, BOTTOM_RING)[keep]
            else:
                wall = np.full(len(new), 1 + k)
            fixed_radii = np.concatenate([fixed_radii, trial[len(pos):placed][keep]])
            pos = np.concatenate([pos, new[keep]])
            carrier = np.concatenate([carrier, wall.astype(np.int32)])
    all_radii = np.concatenate([fixed_radii, radii])
    start = np.zeros((len(all_radii), 3))
    start[:len(pos)] = pos
    placed, out = insert(all_radii, ANNULUS, origin, np.array([0.0, 0.0, top]), r_i, r_o, alpha, int(seed), 2000,
                         start, len(pos))
    if placed < len(all_radii):
        raise SceneError("particles.count", f"only {placed - len(pos)} particles fit in the cell below "
                         f"geometry.height without overlap (raise the height or lower the count)", count)
    return out, all_radii, np.concatenate([carrier, np.full(count, -1, np.int32)])
