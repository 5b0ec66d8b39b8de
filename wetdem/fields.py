"""Coarse-grained fields: particle data → time-averaged fields on a grid of bins (docs/fields.md).

The coarse-graining of Weinhart, Thornton, Luding & Bokhove, Granular Matter 14 (2012) 289: a particle
quantity q_p spread by a normalised kernel W gives the density field q(x) = Σ_p q_p W(x − x_p). A bin b
stores its integral Q_b = Σ_p q_p w_pb with w_pb = ∫_b W(x − x_p) dx, so Σ_b Q_b = Σ_p q_p exactly (to
round-off) whenever the kernel's support lies in the grid — the bin weights of every particle sum to 1
by construction. Fields are ratios of time-averaged bin integrals (solid fraction Σ V_p w / V_b,
velocity Σ m v w / Σ m w, water content, coordination numbers).

Grids are uniform in (r, z) (cylindrical, averaged over the azimuth and the sector), (x, z) (averaged
over y) or (x, y, z). The kernel acts in the resolved directions only; in an averaged direction a
particle counts when its centre lies in the range. Kernels: ``centre`` (the particle's whole quantity in
the bin of its centre), ``gaussian`` (standard deviation w, a product of 1D Gaussians cut at 3w and
normalised over the cut support; bin integrals exact through erf) and ``lucy`` (the radial Lucy
polynomial of range c = 2w in the resolved directions; bin integrals by 3-point Gauss–Legendre
quadrature per axis, renormalised so the weights sum to 1).

An edge of the grid that is a wall (box faces, the cell's cylinders and bottom, the axis r = 0) mirrors
the kernel weight that falls behind it back into the grid (so mass and liquid stay exact at walls); a
periodic edge wraps it to the other side; any other edge is open (weight beyond it is dropped).

Accumulation is one compiled call per snapshot (``accumulate``); nothing per particle runs in Python.
The accumulator's channels are named (``FieldAccumulator.channels``); ``fields_dataset`` turns them into
the fields as an xarray Dataset (the contents of fields.nc, with the shear-band fit of wetdem.analysis),
which wetdem.io.fields_file writes.

Layers: this module uses wetdem.analysis (band fit, the study coordinate) and wetdem.io.fields_file (the
writer); neither imports it. xarray is imported inside ``fields_dataset`` only: ``load_scene`` imports
this module (``check_fields_table``), and xarray takes about a second to import.
"""
import math
import time

import numpy as np
from numba import njit

from .analysis import band_mask, fit_band, study_bridge_volume
from .errors import SceneError
from .io.fields_file import write_fields
from .state import NO_IMAGE, image_position

CART, CYL = 0, 1
CENTRE, GAUSSIAN, LUCY = 0, 1, 2
METHODS = {"centre": CENTRE, "gaussian": GAUSSIAN, "lucy": LUCY}
OPEN, MIRROR, PERIODIC = 0, 1, 2

# integer grid parameters
G_COORDS, G_METHOD, G_N, G_BLO, G_BHI, G_RES = 0, 1, 2, 5, 8, 11
N_GI = 14
# float grid parameters
F_LO, F_H, F_WIDTH, F_CUT, F_PLO, F_PLEN = 0, 3, 6, 7, 8, 11
N_GF = 14

# accumulator channels acc[bin, channel] (sums over snapshots of Σ_p q_p w_pb); the particle channels
# are 0..N_CHANNELS-1, a pair bridge deposits BRIDGE alone (the last channel)
VOLUME, MASS, NUMBER, MOM0, MOM1, MOM2, ANG_MOM, INERTIA, FILM, CONTACTS, BRIDGES, BRIDGE = range(12)
N_CHANNELS = 12
# the channels by name (FieldAccumulator.channels): MOM0..2 are the momentum components along the grid's
# axes (r, phi, z on a cylindrical grid; x, y, z otherwise), ANG_MOM and INERTIA about the z axis
CHANNEL_NAMES = ("volume", "mass", "number", "momentum_0", "momentum_1", "momentum_2", "angular_momentum",
                 "inertia", "film", "contacts", "bridges", "bridge")
N_CLASSES = 32          # contact-number classes 0..31 (31 counts "31 or more")

GAUSS_CUT = 3.0         # Gaussian cut-off in standard deviations
AUTO_INTERVAL_CONTACT_TIMES = 2.0   # default snapshot interval: 2 t_c (at most simulation.output_interval)
LUCY_RANGE = 2.0        # Lucy range c in units of w
_ERF_CUT = math.erf(GAUSS_CUT / math.sqrt(2.0))
_GL_X = (-math.sqrt(0.6), 0.0, math.sqrt(0.6))
_GL_W = (5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0)


# ---- compiled kernels ---------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def _to_grid(x, y, z, gi, gf, u):
    """Grid coordinates of a point: (r, ·, z) for a cylindrical grid (the azimuth is averaged, so it sits
    in the middle of its one bin), (x, y, z) wrapped into the periodic box for a cartesian grid."""
    if gi[G_COORDS] == CYL:
        u[0] = math.sqrt(x * x + y * y)
        u[1] = gf[F_LO + 1] + 0.5 * gf[F_H + 1]
        u[2] = z
    else:
        u[0] = x
        u[1] = y
        u[2] = z
        for a in range(3):
            length = gf[F_PLEN + a]
            if length > 0.0:
                u[a] -= length * math.floor((u[a] - gf[F_PLO + a]) / length)


@njit(cache=True, inline="always")
def _map_index(k, n, blo, bhi):
    """Bin index k (possibly outside 0..n-1) → the bin that receives its weight, or −1 (dropped)."""
    if k < 0:
        if blo == PERIODIC:
            k = ((k % n) + n) % n
        elif blo == MIRROR:
            k = -k - 1
        else:
            return -1
    if k >= n:
        if bhi == PERIODIC:
            k = k % n
        elif bhi == MIRROR:
            k = 2 * n - 1 - k
        else:
            return -1
    if k < 0 or k >= n:
        return -1
    return k


@njit(cache=True, inline="always")
def _lucy(rho, c):
    """Lucy polynomial (1 + 3ρ/c)(1 − ρ/c)³ for ρ < c (unnormalised; weights are renormalised)."""
    if rho >= c:
        return 0.0
    t = rho / c
    return (1.0 + 3.0 * t) * (1.0 - t) ** 3


@njit(cache=True, inline="always")
def _weights(u, gi, gf, kfirst, kcount, kidx, axw, wbin):
    """Bin weights w_pb of a point at grid coordinates u: along each axis the bins kfirst[a] ..
    kfirst[a] + kcount[a] − 1 (indices may lie outside the grid; kidx[a, m] is the bin that receives
    them after the edge rule, −1: dropped); the weights are wbin[:kcount[0], :kcount[1], :kcount[2]] and
    sum to 1 (before the edge rule)."""
    method = gi[G_METHOD]
    cut = gf[F_CUT]
    for a in range(3):
        lo, h = gf[F_LO + a], gf[F_H + a]
        n, blo, bhi = gi[G_N + a], gi[G_BLO + a], gi[G_BHI + a]
        if gi[G_RES + a] == 0 or method == CENTRE:
            k = int(math.floor((u[a] - lo) / h))
            kfirst[a] = k
            kcount[a] = 1
            kidx[a, 0] = _map_index(k, n, blo, bhi)
            axw[a, 0] = 1.0
            continue
        k0 = int(math.floor((u[a] - cut - lo) / h))
        k1 = int(math.floor((u[a] + cut - lo) / h))
        kfirst[a] = k0
        kcount[a] = k1 - k0 + 1
        for m in range(kcount[a]):
            kidx[a, m] = _map_index(k0 + m, n, blo, bhi)
        if method == GAUSSIAN:
            # ∫ over [left, right] of the Gaussian cut at ±cut: differences of erf at the clipped edges
            s = 1.0 / (math.sqrt(2.0) * gf[F_WIDTH])
            last = _ERF_CUT
            first = -_ERF_CUT
            prev = first
            for m in range(kcount[a]):
                if m == kcount[a] - 1:
                    cur = last
                else:
                    cur = math.erf((lo + (k0 + m + 1) * h - u[a]) * s)
                axw[a, m] = (cur - prev) / (last - first)
                prev = cur
    if method != LUCY:
        for m0 in range(kcount[0]):
            for m1 in range(kcount[1]):
                w01 = axw[0, m0] * axw[1, m1]
                for m2 in range(kcount[2]):
                    wbin[m0, m1, m2] = w01 * axw[2, m2]
        return
    # Lucy: tensor Gauss–Legendre nodes per bin along the resolved axes, then renormalise
    nq0 = 3 if gi[G_RES + 0] else 1
    nq1 = 3 if gi[G_RES + 1] else 1
    nq2 = 3 if gi[G_RES + 2] else 1
    h0, h1, h2 = gf[F_H + 0], gf[F_H + 1], gf[F_H + 2]
    total = 0.0
    for m0 in range(kcount[0]):
        c0 = gf[F_LO + 0] + (kfirst[0] + m0 + 0.5) * h0
        for m1 in range(kcount[1]):
            c1 = gf[F_LO + 1] + (kfirst[1] + m1 + 0.5) * h1
            for m2 in range(kcount[2]):
                c2 = gf[F_LO + 2] + (kfirst[2] + m2 + 0.5) * h2
                acc = 0.0
                for q0 in range(nq0):
                    d0 = c0 + 0.5 * h0 * _GL_X[q0] - u[0] if nq0 == 3 else 0.0
                    g0 = _GL_W[q0] if nq0 == 3 else 1.0
                    for q1 in range(nq1):
                        d1 = c1 + 0.5 * h1 * _GL_X[q1] - u[1] if nq1 == 3 else 0.0
                        g1 = _GL_W[q1] if nq1 == 3 else 1.0
                        for q2 in range(nq2):
                            d2 = c2 + 0.5 * h2 * _GL_X[q2] - u[2] if nq2 == 3 else 0.0
                            g2 = _GL_W[q2] if nq2 == 3 else 1.0
                            acc += g0 * g1 * g2 * _lucy(math.sqrt(d0 * d0 + d1 * d1 + d2 * d2), cut)
                wbin[m0, m1, m2] = acc
                total += acc
    if total > 0.0:
        inv = 1.0 / total
        for m0 in range(kcount[0]):
            for m1 in range(kcount[1]):
                for m2 in range(kcount[2]):
                    wbin[m0, m1, m2] *= inv
        return
    # a kernel narrower than the quadrature spacing: fall back to the centre bin
    for m0 in range(kcount[0]):
        for m1 in range(kcount[1]):
            for m2 in range(kcount[2]):
                wbin[m0, m1, m2] = 0.0
    c0 = int(math.floor((u[0] - gf[F_LO + 0]) / gf[F_H + 0])) - kfirst[0]
    c1 = int(math.floor((u[1] - gf[F_LO + 1]) / gf[F_H + 1])) - kfirst[1]
    c2 = int(math.floor((u[2] - gf[F_LO + 2]) / gf[F_H + 2])) - kfirst[2]
    wbin[c0, c1, c2] = 1.0


@njit(cache=True, inline="always")
def _add(vals, c_lo, c_hi, kcount, kidx, wbin, gi, acc):
    """acc[bin, c] += w · vals[c] for the channels c_lo..c_hi−1 over the point's bins."""
    n1, n2 = gi[G_N + 1], gi[G_N + 2]
    for m0 in range(kcount[0]):
        k0 = kidx[0, m0]
        if k0 < 0:
            continue
        for m1 in range(kcount[1]):
            k1 = kidx[1, m1]
            if k1 < 0:
                continue
            base = (k0 * n1 + k1) * n2
            for m2 in range(kcount[2]):
                k2 = kidx[2, m2]
                w = wbin[m0, m1, m2]
                if k2 < 0 or w == 0.0:
                    continue
                b = base + k2
                for c in range(c_lo, c_hi):
                    acc[b, c] += w * vals[c]


@njit(cache=True, inline="always")
def _centre_bin(u, gi, gf):
    """Flat index of the bin holding the point (edges mapped like the weights), or −1."""
    b = 0
    for a in range(3):
        n = gi[G_N + a]
        k = _map_index(int(math.floor((u[a] - gf[F_LO + a]) / gf[F_H + a])), n, gi[G_BLO + a], gi[G_BHI + a])
        if k < 0:
            return -1
        b = b * n + k
    return b


@njit(cache=True)
def accumulate(pos, vel, radius, inv_mass, film, wall_bridge, start, partner, image, touch, bridge,
               rotation, shift, gi, gf, acc, hist, zc, bc, vals, u, kfirst, kcount, kidx, axw, wbin):
    """Add one snapshot to the accumulators.

    Particles with inv_mass = 0 (fixed, rough-wall particles) are left out; a moving particle's contact
    and bridge counts include its pairs with fixed particles. Pair bridges (with at least one moving
    particle) put their liquid at the contact point x_i + n (r_i + s/2) (n the unit vector from i to j's
    image, s the surface gap); particle-wall bridges count with the particle. ``hist[bin, Z]`` counts the
    moving particles of contact number Z by the bin of their centre (for P(Z)).
    """
    n = radius.shape[0]
    for i in range(n):
        zc[i] = 0
        bc[i] = 0
    wet = bridge.shape[0] > 0
    for i in range(n):
        xi, yi, zi = pos[i, 0], pos[i, 1], pos[i, 2]
        ri = radius[i]
        for k in range(start[i], start[i + 1]):
            j = partner[k]
            if touch[k]:
                zc[i] += 1
                zc[j] += 1
            if not wet or bridge[k] <= 0.0:
                continue
            bc[i] += 1
            bc[j] += 1
            if inv_mass[i] == 0.0 and inv_mass[j] == 0.0:
                continue
            xj, yj, zj = image_position(pos, j, image[k], shift, rotation)
            dx, dy, dz = xj - xi, yj - yi, zj - zi
            dist = math.sqrt(dx * dx + dy * dy + dz * dz)
            t = (ri + 0.5 * (dist - ri - radius[j])) / dist if dist > 0.0 else 0.0
            _to_grid(xi + t * dx, yi + t * dy, zi + t * dz, gi, gf, u)
            _weights(u, gi, gf, kfirst, kcount, kidx, axw, wbin)
            vals[BRIDGE] = bridge[k]
            _add(vals, BRIDGE, BRIDGE + 1, kcount, kidx, wbin, gi, acc)
    cyl = gi[G_COORDS] == CYL
    n_walls = wall_bridge.shape[1]
    for i in range(n):
        if inv_mass[i] == 0.0:
            continue
        m = 1.0 / inv_mass[i]
        x, y = pos[i, 0], pos[i, 1]
        vx, vy, vz = vel[i, 0], vel[i, 1], vel[i, 2]
        r2 = x * x + y * y
        vals[VOLUME] = 4.0 / 3.0 * math.pi * radius[i] ** 3
        vals[MASS] = m
        vals[NUMBER] = 1.0
        if cyl:
            rr = math.sqrt(r2)
            if rr > 0.0:
                vals[MOM0] = m * (x * vx + y * vy) / rr
                vals[MOM1] = m * (x * vy - y * vx) / rr
            else:
                vals[MOM0] = 0.0
                vals[MOM1] = 0.0
        else:
            vals[MOM0] = m * vx
            vals[MOM1] = m * vy
        vals[MOM2] = m * vz
        vals[ANG_MOM] = m * (x * vy - y * vx)
        vals[INERTIA] = m * r2
        vals[FILM] = film[i]
        vals[CONTACTS] = zc[i]
        vals[BRIDGES] = bc[i]
        wb = 0.0
        for w in range(n_walls):
            wb += wall_bridge[i, w]
        vals[BRIDGE] = wb
        _to_grid(x, y, pos[i, 2], gi, gf, u)
        _weights(u, gi, gf, kfirst, kcount, kidx, axw, wbin)
        _add(vals, 0, N_CHANNELS, kcount, kidx, wbin, gi, acc)
        b = _centre_bin(u, gi, gf)
        if b >= 0:
            hist[b, min(zc[i], hist.shape[1] - 1)] += 1


# ---- the grid -----------------------------------------------------------------------------------------
class FieldGrid:
    """Uniform bins: ``coordinates`` "rz" (axes r, φ, z with one φ bin spanning the sector), "xz" (x, y, z
    with one y bin) or "xyz". ``ranges`` are three (low, high) pairs [m] (φ in rad for "rz"), ``bins``
    three counts, ``bounds`` three (low, high) edge kinds (OPEN, MIRROR, PERIODIC), ``wrap`` the periodic
    box (lower (3,), length (3,), 0 on a non-periodic axis) used to wrap centres (cartesian grids)."""

    def __init__(self, coordinates, ranges, bins, method="gaussian", width=None, bounds=None, wrap=None):
        if coordinates not in ("rz", "xz", "xyz"):
            raise ValueError(f"coordinates must be rz, xz or xyz, not {coordinates!r}")
        if method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)}, not {method!r}")
        self.coordinates, self.method = coordinates, method
        self.ranges = np.array(ranges, float).reshape(3, 2)
        self.bins = np.array(bins, np.int64).reshape(3)
        if coordinates != "xyz":
            self.bins[1] = 1
        if np.any(self.bins < 1) or np.any(self.ranges[:, 1] <= self.ranges[:, 0]):
            raise ValueError("every axis needs at least one bin and low < high")
        self.resolved = np.array([1, 0, 1] if coordinates != "xyz" else [1, 1, 1], np.int64)
        self.width = float(width) if width is not None else 0.0
        if method != "centre" and not self.width > 0.0:
            raise ValueError("a kernel needs a width > 0")
        self.cutoff = {"centre": 0.0, "gaussian": GAUSS_CUT * self.width, "lucy": LUCY_RANGE * self.width}[method]
        self.bounds = np.zeros((3, 2), np.int64) if bounds is None else np.array(bounds, np.int64).reshape(3, 2)
        self.bounds[~self.resolved.astype(bool)] = OPEN
        lower, length = (np.zeros(3), np.zeros(3)) if wrap is None else (np.asarray(wrap[0], float),
                                                                         np.asarray(wrap[1], float))
        if coordinates == "rz":
            length = np.zeros(3)
        self.h = (self.ranges[:, 1] - self.ranges[:, 0]) / self.bins
        gi = np.zeros(N_GI, np.int64)
        gi[G_COORDS] = CYL if coordinates == "rz" else CART
        gi[G_METHOD] = METHODS[method]
        gi[G_N:G_N + 3] = self.bins
        gi[G_BLO:G_BLO + 3] = self.bounds[:, 0]
        gi[G_BHI:G_BHI + 3] = self.bounds[:, 1]
        gi[G_RES:G_RES + 3] = self.resolved
        gf = np.zeros(N_GF)
        gf[F_LO:F_LO + 3] = self.ranges[:, 0]
        gf[F_H:F_H + 3] = self.h
        gf[F_WIDTH] = self.width
        gf[F_CUT] = self.cutoff
        gf[F_PLO:F_PLO + 3] = lower
        gf[F_PLEN:F_PLEN + 3] = length
        self.gi, self.gf = gi, gf
        self.kmax = np.array([int(math.ceil(2.0 * self.cutoff / self.h[a])) + 2 if self.resolved[a] and
                              method != "centre" else 1 for a in range(3)], np.int64)

    @property
    def n_bins(self):
        return int(np.prod(self.bins))

    @property
    def axis_names(self):
        return {"rz": ("r", "phi", "z"), "xz": ("x", "y", "z"), "xyz": ("x", "y", "z")}[self.coordinates]

    def edges(self, a):
        return self.ranges[a, 0] + self.h[a] * np.arange(self.bins[a] + 1)

    def centres(self, a):
        e = self.edges(a)
        return 0.5 * (e[1:] + e[:-1])

    def bin_volume(self):
        """(n0, n1, n2) bin volumes [m³]: annuli × sector/2π for "rz", boxes otherwise."""
        if self.coordinates == "rz":
            e = self.edges(0)
            ring = 0.5 * (e[1:] ** 2 - e[:-1] ** 2) * (self.ranges[1, 1] - self.ranges[1, 0])
            return ring[:, None, None] * np.full((1, 1, self.bins[2]), self.h[2])
        return np.full(tuple(self.bins), float(np.prod(self.h)))


class FieldAccumulator:
    """Accumulator arrays of one grid (allocated once) and the compiled call that adds a snapshot."""

    def __init__(self, grid, n_particles):
        self.grid = grid
        self.acc = np.zeros((grid.n_bins, N_CHANNELS))
        self.hist = np.zeros((grid.n_bins, N_CLASSES), np.int64)
        self.zc = np.zeros(n_particles, np.int32)
        self.bc = np.zeros(n_particles, np.int32)
        self._vals = np.zeros(N_CHANNELS)
        self._u = np.zeros(3)
        self._kfirst = np.zeros(3, np.int64)
        self._kcount = np.zeros(3, np.int64)
        self._axw = np.zeros((3, int(grid.kmax.max())))
        self._kidx = np.zeros((3, int(grid.kmax.max())), np.int64)
        self._wbin = np.zeros(tuple(grid.kmax))
        self._film0 = np.zeros(n_particles)
        self._walls0 = np.zeros((n_particles, 0))
        self._empty_f = np.zeros(0)
        self._identity = (np.tile([1.0, 0.0], (27, 1)), np.zeros((27, 3)))
        self.n_snapshots = 0

    def add(self, pos, vel, radius, inv_mass, film=None, wall_bridge=None, start=None, partner=None, image=None,
            touch=None, bridge=None, rotation=None, shift=None):
        """Add one snapshot given as arrays (pairs as a half list in CSR form, as ``sim.NL``)."""
        n = len(radius)
        if start is None:
            start = np.zeros(n + 1, np.int64)
            partner, image, touch = np.zeros(0, np.int32), np.zeros(0, np.int8), np.zeros(0, np.uint8)
        if image is None:
            image = np.full(len(partner), NO_IMAGE, np.int8)
        if touch is None:
            touch = np.zeros(len(partner), np.uint8)
        accumulate(np.ascontiguousarray(pos, float), np.ascontiguousarray(vel, float), np.asarray(radius, float),
                   np.asarray(inv_mass, float), self._film0 if film is None else np.asarray(film, float),
                   self._walls0 if wall_bridge is None else np.asarray(wall_bridge, float),
                   np.asarray(start, np.int64), partner, image, touch,
                   self._empty_f if bridge is None else np.asarray(bridge, float),
                   self._identity[0] if rotation is None else rotation,
                   self._identity[1] if shift is None else shift,
                   self.grid.gi, self.grid.gf, self.acc, self.hist, self.zc, self.bc, self._vals, self._u,
                   self._kfirst, self._kcount, self._kidx, self._axw, self._wbin)
        self.n_snapshots += 1

    def add_simulation(self, sim):
        """Add the current state of a Simulation."""
        P, NL = sim.P, sim.NL
        per = sim.periodic
        liquid = sim.liquid
        accumulate(P.pos, P.vel, P.radius, P.inv_mass, self._film0 if liquid is None else liquid.film,
                   self._walls0 if liquid is None else liquid.wall_bridge, NL.start, NL.j, NL.image, NL.touch,
                   NL.bridge if sim.wet else self._empty_f,
                   self._identity[0] if per is None else per.rotation,
                   self._identity[1] if per is None else per.shift,
                   self.grid.gi, self.grid.gf, self.acc, self.hist, self.zc, self.bc, self._vals, self._u,
                   self._kfirst, self._kcount, self._kidx, self._axw, self._wbin)
        self.n_snapshots += 1

    def channel(self, c):
        """Time average (per snapshot) of a channel, shaped (n0, n1, n2)."""
        return self.acc[:, c].reshape(tuple(self.grid.bins)) / max(self.n_snapshots, 1)

    def channels(self):
        """Every channel's time average by name (CHANNEL_NAMES), each shaped (n0, n1, n2)."""
        return {name: self.channel(c) for c, name in enumerate(CHANNEL_NAMES)}

    def contact_histogram(self):
        """Counts of moving particles by bin of their centre and contact number Z, summed over the
        snapshots, shaped (n0, n1, n2, N_CLASSES)."""
        return self.hist.reshape(tuple(self.grid.bins) + (N_CLASSES,))


# ---- the scene's [fields] table → a grid --------------------------------------------------------------
def check_fields_table(data):
    """Consistency of [fields] (called by load_scene): ranges are [low, high] pairs, the window ordered."""
    table = data["fields"]
    for key in ("r_range", "x_range", "y_range", "z_range"):
        v = table[key]
        if v is None:
            continue
        if len(v) != 2 or not v[0] < v[1]:
            raise SceneError(f"fields.{key}", "must be [low, high] with low < high [m]", v)
    if table["r_range"] is not None and table["r_range"][0] < 0:
        raise SceneError("fields.r_range", "must start at r >= 0 [m]", table["r_range"])
    coords = table["coordinates"]
    if coords == "auto":
        coords = "rz" if data["geometry"]["kind"] == "split-bottom" else "xz"
    if coords == "rz" and table["y_range"] is not None:
        raise SceneError("fields.y_range", "has no meaning for rz bins (give r_range)", table["y_range"])
    if coords in ("xz", "xyz") and table["r_range"] is not None:
        raise SceneError("fields.r_range", f"needs rz bins (fields.coordinates = 'rz'; these are {coords})",
                         table["r_range"])
    if coords == "rz" and data["geometry"]["kind"] == "box" and any(data["geometry"]["periodic"]):
        raise SceneError("fields.coordinates", "'rz' bins cannot follow a periodic box; use 'xz' or 'xyz'", "rz")
    s, e = table["start"], table["end"]
    if s != "auto" and e != "auto" and not s < e:
        raise SceneError("fields.end", f"must be after fields.start ({s} s)", e)


def _axis_count(low, high, size):
    return max(1, int(round((high - low) / size)))


def grid_for(sim):
    """The FieldGrid of a simulation's scene: [fields] keys, with "auto" resolved from the geometry
    (about one mean particle diameter per bin, over the cell's R_i..R_o × from the bottom to one bin above
    the highest free particle, or the box)."""
    scene = sim.scene
    table, geo = scene["fields"], scene["geometry"]
    moving = sim.P.inv_mass > 0
    radii = sim.P.radius[moving] if moving.any() else sim.P.radius
    mean_r = float(np.mean(radii))
    width = mean_r if table["width"] == "auto" else table["width"]
    size = 2.0 * mean_r if table["bin_size"] == "auto" else table["bin_size"]
    coords = table["coordinates"]
    if coords == "auto":
        coords = "rz" if geo["kind"] == "split-bottom" else "xz"
    pos = sim.P.pos[moving] if moving.any() else sim.P.pos
    pad = float(np.max(radii))
    low, high = pos.min(axis=0) - pad, pos.max(axis=0) + pad
    walls = {}                      # (axis, side) → wall position of the geometry
    wrap = None
    periodic = [False, False, False]
    if geo["kind"] == "box":
        lower, upper = np.array(geo["lower"], float), np.array(geo["upper"], float)
        periodic = list(geo["periodic"])
        low, high = lower.copy(), upper.copy()
        for a in range(3):
            if not periodic[a]:
                walls[(a, 0)], walls[(a, 1)] = lower[a], upper[a]
        wrap = (lower, np.where(periodic, upper - lower, 0.0))
    if coords == "rz":
        if geo["kind"] == "split-bottom":
            r_lo, r_hi = geo["inner_radius"], geo["outer_radius"]
            # up to a whole number of bins just above the packing (the same grid for runs from one start)
            z_lo, z_hi = 0.0, min(geo["height"], size * math.ceil((float(high[2]) + size) / size))
            walls = {(0, 0): r_lo, (0, 1): r_hi, (2, 0): 0.0}
            sector = math.radians(geo["sector_deg"])
        else:
            r_xy = np.hypot(pos[:, 0], pos[:, 1])
            r_lo, r_hi = 0.0, float(r_xy.max() + pad)
            z_lo, z_hi = low[2], high[2]
            walls = {(0, 0): 0.0} | ({(2, 0): walls[(2, 0)], (2, 1): walls[(2, 1)]} if (2, 0) in walls else {})
            sector = 2.0 * math.pi
        r_lo, r_hi = table["r_range"] or (r_lo, r_hi)
        z_lo, z_hi = table["z_range"] or (z_lo, z_hi)
        ranges = [(r_lo, r_hi), (0.0, sector), (z_lo, z_hi)]
        wrap = None
        periodic = [False, False, False]
    else:
        if geo["kind"] == "split-bottom":
            r_o = geo["outer_radius"]
            low[:2], high[:2] = -r_o, r_o
            low[2], high[2] = 0.0, min(geo["height"], size * math.ceil((float(high[2]) + size) / size))
            walls = {(2, 0): 0.0}
        ranges = [list(table["x_range"] or (low[0], high[0])), list(table["y_range"] or (low[1], high[1])),
                  list(table["z_range"] or (low[2], high[2]))]
    bins = [_axis_count(lo, hi, size) for lo, hi in ranges]
    bounds = np.zeros((3, 2), np.int64)
    for a in range(3):
        for side in (0, 1):
            edge = ranges[a][side]
            if periodic[a] and np.isclose(ranges[a][0], wrap[0][a]) and np.isclose(ranges[a][1],
                                                                                    wrap[0][a] + wrap[1][a]):
                bounds[a, side] = PERIODIC
            elif (a, side) in walls and np.isclose(edge, walls[(a, side)], rtol=0.0, atol=1e-12 + 1e-9 * abs(edge)):
                bounds[a, side] = MIRROR
    grid = FieldGrid(coords, ranges, bins, table["method"], width, bounds, wrap)
    check_grid_memory(grid, table)
    return grid


def check_grid_memory(grid, table):
    """SceneError before the accumulators are allocated when they would not fit in memory: the bins
    (fields.bin_size) or the kernel's bin window (fields.width against the bin size)."""
    from .memory import check_fits
    bins = 8 * (N_CHANNELS + N_CLASSES) * math.prod(int(b) for b in grid.bins)
    window = 8 * math.prod(int(k) for k in grid.kmax)
    if bins >= window:
        check_fits("fields.bin_size", 2 * bins, f"{math.prod(int(b) for b in grid.bins)} bins", table["bin_size"])
    else:
        check_fits("fields.width", 2 * window, f"a kernel window of {math.prod(int(k) for k in grid.kmax)} bins",
                   table["width"])


class FieldRecorder:
    """Observer that accumulates the fields every ``interval_steps`` steps inside a time window.

    The window [start, end] is measured from the simulated time at construction (the start of the run);
    defaults: the second half of ``duration``. Use as ``sim.run(duration, observers=[rec])`` — the
    simulation stops its compiled chunks at multiples of ``interval_steps`` — then ``rec.write(path)``.
    ``bridge_volume`` [m³]: the value of the length-1 study dimension of the fields; default the scene's
    liquid parameter (wetdem.analysis.study_bridge_volume).
    """

    def __init__(self, sim, duration=None, grid=None, bridge_volume=None):
        table = sim.scene["fields"]
        duration = sim.scene["simulation"]["duration"] if duration is None else duration
        self.grid = grid if grid is not None else grid_for(sim)
        self.acc = FieldAccumulator(self.grid, len(sim.P.radius))
        interval = table["interval"]
        if interval == "auto":
            interval = min(AUTO_INTERVAL_CONTACT_TIMES * sim.contact_time, sim.scene["simulation"]["output_interval"])
        self.interval_steps = max(1, int(round(interval / sim.dt)))
        self.dt = sim.dt
        t0 = sim.time
        self.t_start = t0 + (0.5 * duration if table["start"] == "auto" else table["start"])
        self.t_end = t0 + (duration if table["end"] == "auto" else table["end"])
        self.omega = float(sim.cell_angular_velocity)
        self.scene_toml = sim.scene.to_toml()
        self.bridge_volume = study_bridge_volume(sim.scene, sim.P.radius[sim.P.inv_mass > 0]) \
            if bridge_volume is None else float(bridge_volume)
        self.liquid_total = 0.0           # Σ over snapshots of the simulation's total liquid
        self.liquid_fixed = 0.0           # ... of the liquid left out (fixed particles' films, their bridges)
        self.times = []
        self.elapsed = 0.0                # wall seconds spent accumulating
        self._last = -1

    def __call__(self, sim):
        if sim.step_count % self.interval_steps or sim.step_count == self._last:
            return
        tol = 0.5 * self.dt
        if sim.time < self.t_start - tol or sim.time > self.t_end + tol:
            return
        self.snapshot(sim)

    def snapshot(self, sim):
        t0 = time.perf_counter()
        self.acc.add_simulation(sim)
        self.elapsed += time.perf_counter() - t0
        self._last = sim.step_count
        self.times.append(sim.time)
        balance = sim.liquid_balance()
        self.liquid_total += balance["total"]
        if sim.wet:
            fixed = sim.P.inv_mass == 0
            if fixed.any():
                n_pairs = sim.NL.start[-1]
                i = np.repeat(np.arange(len(fixed)), np.diff(sim.NL.start))
                both = fixed[i] & fixed[sim.NL.j[:n_pairs]]
                self.liquid_fixed += float(sim.liquid.film[fixed].sum() + sim.liquid.wall_bridge[fixed].sum()
                                           + sim.NL.bridge[:n_pairs][both].sum())

    def finish(self, sim):
        """At the end of a run: when the window held no cadence step, use the final state."""
        if self.acc.n_snapshots == 0:
            self.snapshot(sim)

    def dataset(self):
        """The fields as a Dataset (``fields_dataset``)."""
        n = max(self.acc.n_snapshots, 1)
        return fields_dataset(self.grid, self.acc, omega=self.omega, t_start=self.t_start, t_end=self.t_end,
                              interval=self.interval_steps * self.dt, bridge_volume=self.bridge_volume,
                              liquid_total=self.liquid_total / n, liquid_fixed=self.liquid_fixed / n,
                              scene=self.scene_toml)

    def write(self, path):
        """Write the fields to ``path`` (fields.nc)."""
        write_fields(self.dataset(), path)


# ---- the fields as a Dataset (fields.nc) --------------------------------------------------------------
BOUND_NAMES = {0: "open", MIRROR: "mirror", PERIODIC: "periodic"}
ZONES = ["all", "band", "outside"]


def _ratio(a, b):
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(b > 0, a / np.where(b > 0, b, 1.0), np.nan)


def fields_dataset(grid, acc, omega=0.0, t_start=0.0, t_end=0.0, interval=0.0, bridge_volume=0.0,
                   liquid_total=0.0, liquid_fixed=0.0, scene=""):
    """The fields of a FieldGrid and its FieldAccumulator (its named channels and contact histogram) as a
    Dataset, what fields.nc holds; on a cylindrical grid with ``omega`` the shear band of
    wetdem.analysis.fit_band (band_centre, band_width, and P(Z) in and outside it).

    ``omega``: the cell's rotation rate Ω [rad/s] (0: no omega_ratio); ``t_start``, ``t_end``,
    ``interval`` [s]: the averaging window and the snapshot interval; ``bridge_volume`` [m³]: the study
    coordinate; ``liquid_total``, ``liquid_fixed`` [m³]: the simulation's total liquid and the part on
    fixed particles (means over the snapshots); ``scene``: the resolved scene as TOML text."""
    import xarray as xr        # here, not at the top: see the module docstring

    names = grid.axis_names
    keep = [a for a in range(3) if grid.coordinates == "xyz" or a != 1]
    dims = ("bridge_volume",) + tuple(names[a] for a in keep)

    def squeeze(arr3):
        arr = arr3 if grid.coordinates == "xyz" else arr3[:, 0, :]
        return arr[None, ...]

    ch = {name: squeeze(values) for name, values in acc.channels().items()}
    vol = squeeze(grid.bin_volume())
    window = f"{t_start:.6g} s to {t_end:.6g} s, {acc.n_snapshots} snapshots every {interval:.4g} s"
    lo, hi = grid.ranges[1]           # the averaged axis: no dimension of the fields, so named in a CF comment
    averaged = {"rz": f" comment: and over the azimuth phi from {math.degrees(lo):.6g} to {math.degrees(hi):.6g} "
                      "degree", "xz": f" comment: and over y from {lo:.6g} to {hi:.6g} m", "xyz": ""}[grid.coordinates]
    cell_methods = f"time: mean (interval: {interval:.4g} s{averaged})"
    data = {}

    def put(name, values, units, long_name, field=True, **extra):
        attrs = {"units": units, "long_name": long_name}
        if field:
            attrs["cell_methods"] = cell_methods
        attrs.update(extra)
        data[name] = (dims, values, attrs)

    put("solid_fraction", ch["volume"] / vol, "1", "solid volume fraction (particle volume per bin volume)")
    put("mass_density", ch["mass"] / vol, "kg m-3", "bulk mass density of the particles")
    put("number_density", ch["number"] / vol, "m-3", "particle number density")
    comps = ("r", "phi", "z") if grid.coordinates == "rz" else ("x", "y", "z")
    for a, comp in enumerate(comps):
        put(f"velocity_{comp}", _ratio(ch[f"momentum_{a}"], ch["mass"]), "m s-1",
            f"{comp} component of the mass-weighted mean particle velocity (momentum / mass)")
    if grid.coordinates == "rz":
        spin = _ratio(ch["angular_momentum"], ch["inertia"])
        put("angular_velocity", spin, "rad s-1",
            "angular velocity about the z axis, omega = sum m (x v_y - y v_x) / sum m (x^2 + y^2)")
        if omega != 0.0:
            put("omega_ratio", spin / omega, "1", "angular velocity over the cell's rotation rate, omega/Omega")
    liquid = ch["film"] + ch["bridge"]
    put("water_content", _ratio(liquid, ch["volume"]), "1",
        "water content: film + bridge liquid volume per solid volume")
    put("water_content_film", _ratio(ch["film"], ch["volume"]), "1", "film liquid volume per solid volume")
    put("water_content_bridge", _ratio(ch["bridge"], ch["volume"]), "1",
        "bridge liquid volume (at the contact points; particle-wall bridges with the particle) per solid volume")
    put("liquid_volume", liquid, "m3", "film + bridge liquid volume in the bin")
    put("liquid_volume_film", ch["film"], "m3", "film liquid volume in the bin")
    put("liquid_volume_bridge", ch["bridge"], "m3", "bridge liquid volume in the bin")
    put("coordination_number", _ratio(ch["contacts"], ch["number"]), "1",
        "touching particle-particle contacts per particle")
    put("wet_coordination_number", _ratio(ch["bridges"], ch["number"]), "1",
        "particle-particle capillary bridges per particle (touching or separated)")

    coords = {}
    for a in keep:
        name = names[a]
        coords[name] = (name, grid.centres(a), {"units": "m", "long_name": {"r": "distance from the cell axis",
                                                                           "x": "x", "y": "y", "z": "height z"}[name]
                                                 + " (bin centre)", "bounds": f"{name}_bounds"})
        e = grid.edges(a)
        data[f"{name}_bounds"] = ((name, "bnds"), np.stack([e[:-1], e[1:]], axis=1), {})
    data["bin_volume"] = (dims[1:], vol[0], {"units": "m3", "long_name": "bin volume"
                                             + (" (annulus times sector angle / 2 pi)" if grid.coordinates == "rz"
                                                else "")})
    coords["bridge_volume"] = ("bridge_volume", [float(bridge_volume)],
                               {"units": "m3", "long_name": "study parameter: liquid per bridge (fixed mode) or "
                                "mean initial liquid per particle (migration mode); 0 when dry"})
    coords["contact_number"] = ("contact_number", np.arange(N_CLASSES),
                                {"units": "1", "long_name": f"contact number Z (the last class counts Z >= "
                                 f"{N_CLASSES - 1})"})
    coords["zone"] = ("zone", np.array(ZONES, dtype=object), {"long_name": "all particles; inside the shear band "
                      "|r - R_c(z)| < W(z); outside it (heights whose erf fit failed are in neither)"})
    coords["time"] = ((), 0.5 * (t_start + t_end), {"units": "s", "long_name": "middle of the averaging "
                                                                "window", "bounds": "time_bounds"})
    data["time_bounds"] = (("bnds",), np.array([t_start, t_end], float), {})

    # contact-number probability, in and outside the shear band
    hist = acc.contact_histogram()
    hist = hist if grid.coordinates == "xyz" else hist[:, 0, :, :]
    in_band = np.zeros(hist.shape[:-1], bool)
    outside = np.zeros(hist.shape[:-1], bool)
    if "omega_ratio" in data:
        r, z = grid.centres(0), grid.centres(2)
        centre, width = fit_band(data["omega_ratio"][1][0], r, z)
        in_band = band_mask(r, z, centre, width)
        outside = ~in_band & np.isfinite(centre)[None, :]
        data["band_centre"] = (("bridge_volume", "z"), centre[None, :],
                               {"units": "m", "long_name": "shear-band centre R_c(z) of the erf fit "
                                "omega/Omega = 1/2 + 1/2 erf((r - R_c)/W)"})
        data["band_width"] = (("bridge_volume", "z"), width[None, :],
                              {"units": "m", "long_name": "shear-band width W(z) of the erf fit"})
    counts = np.stack([hist.reshape(-1, N_CLASSES).sum(axis=0), hist[in_band].sum(axis=0),
                       hist[outside].sum(axis=0)])
    total = counts.sum(axis=1, keepdims=True)
    prob = np.where(total > 0, counts / np.maximum(total, 1), np.nan)
    data["contact_number_probability"] = (("bridge_volume", "zone", "contact_number"), prob[None],
                                          {"units": "1", "long_name": "probability P(Z) that a particle has Z "
                                           "touching contacts", "cell_methods": "time: mean"})
    data["contact_number_count"] = (("bridge_volume", "zone", "contact_number"), counts[None].astype(np.int64),
                                    {"units": "1", "long_name": "particles with Z touching contacts, summed over "
                                     "the snapshots"})

    ds = xr.Dataset(data, coords=coords)
    bounds = grid.bounds
    ds.attrs.update(
        title="wetdem coarse-grained fields", Conventions="CF-1.8", source="wetdem",
        references="Weinhart, Thornton, Luding, Bokhove, Granular Matter 14 (2012) 289",
        coordinates_kind=grid.coordinates, coarse_graining=grid.method,
        kernel_width=grid.width, kernel_cutoff=grid.cutoff,
        edges=", ".join(f"{names[a]}: {BOUND_NAMES[int(bounds[a, 0])]}/{BOUND_NAMES[int(bounds[a, 1])]}"
                        for a in keep),
        averaging_window=window, n_snapshots=acc.n_snapshots, snapshot_interval=float(interval),
        cell_angular_velocity=float(omega),
        liquid_total_mean=float(liquid_total),
        liquid_fixed_mean=float(liquid_fixed),
        comment="fixed (rough-wall) particles are left out of every field; liquid_total_mean is the simulation's "
                "total liquid (mean over the snapshots), liquid_fixed_mean the part on fixed particles; the binned "
                "total is sum(liquid_volume)",
        scene=scene)
    return ds
