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
import os
import time

import numpy as np
from numba import njit

from .analysis import band_mask, fit_band, study_bridge_volume
from .errors import SceneError
from .io.fields_file import write_fields
from .contact_forces import pair_forces, wall_forces
from .engine import FRICTION, TENSION
from .state import NO_IMAGE, image_position, periodic_arrays

CART, CYL = 0, 1
CENTRE, GAUSSIAN, LUCY = 0, 1, 2
METHODS = {"centre": CENTRE, "gaussian": GAUSSIAN, "lucy": LUCY}
OPEN, MIRROR, PERIODIC = 0, 1, 2

# integer grid parameters
G_COORDS, G_METHOD, G_N, G_BLO, G_BHI, G_RES = 0, 1, 2, 5, 8, 11
N_GI = 14
# float grid parameters
F_LO, F_H, F_WIDTH, F_CUT, F_PLO, F_PLEN, F_STEP = 0, 3, 6, 7, 8, 11, 14
N_GF = 15

# accumulator channels acc[bin, channel] (sums over snapshots of Σ_p q_p w_pb). The particle channels are
# 0..N_PARTICLE_CHANNELS-1; a pair bridge deposits BRIDGE alone at its contact point; GRAIN_LIQUID is each
# grain's own liquid at its centre (film + its shares of its pair bridges + its wall bridges); the stress
# channels (STRESS_CONTACT, STRESS_CAPILLARY) are deposited along the branch lines of pairs and wall contacts.
# Tensors are six channels in the order of TENSOR_COMPONENTS: (00, 11, 22, 01, 02, 12) of the grid's axes.
(VOLUME, MASS, NUMBER, MOM0, MOM1, MOM2, ANG_MOM, INERTIA, FILM, CONTACTS, BRIDGES, DIAMETER) = range(12)
KINETIC = 12                # 6: Σ m v_a v_b
FABRIC_CONTACT = 18         # 6: Σ over a particle's touching contacts of n_a n_b
FABRIC_BRIDGE = 24          # 6: ... over its bridges
BRIDGE = 30
GRAIN_LIQUID = 31
N_PARTICLE_CHANNELS = 32
STRESS_CONTACT = 32         # 6: Σ f_a b_b over the branch line (elastic + dissipative + friction)
STRESS_CAPILLARY = 38       # 6: the same for bridge forces
N_CHANNELS = 44
N_CHANNELS_BEFORE_GRAIN_LIQUID = 43   # the layout of recorders pickled before GRAIN_LIQUID (their acc is widened)
TENSOR_COMPONENTS = {"rz": ("rr", "pp", "zz", "rp", "rz", "pz"), "xz": ("xx", "yy", "zz", "xy", "xz", "yz"),
                     "xyz": ("xx", "yy", "zz", "xy", "xz", "yz")}
# the channels by name (FieldAccumulator.channels): MOM0..2 are the momentum components along the grid's
# axes (r, phi, z on a cylindrical grid; x, y, z otherwise), ANG_MOM and INERTIA about the z axis; a tensor
# channel block by its name with the suffix _0 .. _5
CHANNEL_NAMES = ("volume", "mass", "number", "momentum_0", "momentum_1", "momentum_2", "angular_momentum",
                 "inertia", "film", "contacts", "bridges", "diameter") \
    + tuple(f"kinetic_{c}" for c in range(6)) + tuple(f"fabric_contact_{c}" for c in range(6)) \
    + tuple(f"fabric_bridge_{c}" for c in range(6)) + ("bridge", "grain_liquid") \
    + tuple(f"stress_contact_{c}" for c in range(6)) + tuple(f"stress_capillary_{c}" for c in range(6))
N_CLASSES = 32          # contact-number classes 0..31 (31 counts "31 or more")

GAUSS_CUT = 3.0         # Gaussian cut-off in standard deviations
AUTO_INTERVAL_CONTACT_TIMES = 10.0  # default snapshot interval: 10 t_c (at most simulation.output_interval)
LUCY_RANGE = 2.0        # Lucy range c in units of w
POINT_BUFFER = 4096      # rows of the stress points' buffer (fields.deposit_points): 480 kB
SIMPSON_INTERVAL = 1.25  # longest Simpson interval along a branch line, in kernel widths w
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
def _bins(kcount, kidx, wbin, gi, fb, fw):
    """The point's bins (``_weights``) as flat indices fb[:n] with their weights fw[:n], the bins that the
    edge rule drops and the zero weights left out; returns n."""
    n1, n2 = gi[G_N + 1], gi[G_N + 2]
    n = 0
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
                fb[n] = base + k2
                fw[n] = w
                n += 1
    return n


@njit(cache=True, inline="always")
def _add(vals, c_lo, c_hi, kcount, kidx, wbin, gi, acc, fb, fw):
    """acc[bin, c] += w · vals[c] for the channels c_lo..c_hi−1 over the point's bins."""
    for q in range(_bins(kcount, kidx, wbin, gi, fb, fw)):
        b, w = fb[q], fw[q]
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


@njit(cache=True, inline="always")
def _frame(x, y, gi):
    """(cos φ, sin φ) of the point's azimuth on a cylindrical grid (the r, φ axes there), (1, 0) otherwise."""
    if gi[G_COORDS] == CYL:
        rr = math.sqrt(x * x + y * y)
        if rr > 0.0:
            return x / rr, y / rr
    return 1.0, 0.0


@njit(cache=True, inline="always")
def _put_tensor(vals, c0, c, s, xx, yy, zz, xy, xz, yz, scale):
    """vals[c0:c0+6] = scale × the symmetric tensor (xx, yy, zz, xy, xz, yz) in the frame turned by the angle
    of cosine c and sine s about z: (rr, pp, zz, rp, rz, pz) on a cylindrical grid (c, s of the azimuth)."""
    vals[c0] = scale * (c * c * xx + 2.0 * c * s * xy + s * s * yy)
    vals[c0 + 1] = scale * (s * s * xx - 2.0 * c * s * xy + c * c * yy)
    vals[c0 + 2] = scale * zz
    vals[c0 + 3] = scale * (c * s * (yy - xx) + (c * c - s * s) * xy)
    vals[c0 + 4] = scale * (c * xz + s * yz)
    vals[c0 + 5] = scale * (c * yz - s * xz)


@njit(cache=True, inline="always")
def _add_dyad(fab, i, c0, n0, n1, n2):
    """fab[i, c0:c0+6] += the dyad n n (xx, yy, zz, xy, xz, yz)."""
    fab[i, c0] += n0 * n0
    fab[i, c0 + 1] += n1 * n1
    fab[i, c0 + 2] += n2 * n2
    fab[i, c0 + 3] += n0 * n1
    fab[i, c0 + 4] += n0 * n2
    fab[i, c0 + 5] += n1 * n2


@njit(cache=True)
def accumulate(pos, vel, radius, inv_mass, film, wall_bridge, start, partner, image, touch, bridge, share,
               rotation, shift, gi, gf, acc, hist, zc, bc, held, fab, vir, n_stress, vals, u, kfirst, kcount, kidx,
               axw, wbin, fb, fw):
    """Add one snapshot's particle channels to the accumulators.

    Particles with inv_mass = 0 (fixed, rough-wall particles) are left out; a moving particle's contact
    and bridge counts and fabric include its pairs with fixed particles. Pair bridges (with at least one
    moving particle) put their liquid at the contact point x_i + n (r_i + s/2) (n the unit vector from i to
    j's image, s the surface gap); particle-wall bridges count with the particle. GRAIN_LIQUID puts each
    moving particle's own liquid at its centre: its film, its wall bridges and its shares of its pair bridges
    (``share`` (n_pairs, 2) m³, what i and j hold of each; ``held`` (n,) scratch for their sums), the way a
    code that stores liquid per particle reports it. ``hist[bin, Z]`` counts
    the moving particles of contact number Z by the bin of their centre (for P(Z)). ``fab`` (n, 12) is
    scratch for each particle's Σ n n over its contacts and its bridges (cartesian); ``vir`` (n, 12) the
    stress shares at the particle centres that ``accumulate_stress`` left (its first n_stress channels are
    deposited, fixed particles' included).
    """
    n = radius.shape[0]
    for i in range(n):
        zc[i] = 0
        bc[i] = 0
        held[i] = 0.0
        for c in range(12):
            fab[i, c] = 0.0
    wet = bridge.shape[0] > 0
    for i in range(n):
        xi, yi, zi = pos[i, 0], pos[i, 1], pos[i, 2]
        ri = radius[i]
        for k in range(start[i], start[i + 1]):
            bridged = wet and bridge[k] > 0.0
            if not touch[k] and not bridged:
                continue
            j = partner[k]
            xj, yj, zj = image_position(pos, j, image[k], shift, rotation)
            dx, dy, dz = xj - xi, yj - yi, zj - zi
            dist = math.sqrt(dx * dx + dy * dy + dz * dz)
            if dist == 0.0:
                continue
            n0, n1, n2 = dx / dist, dy / dist, dz / dist
            m0, m1 = n0, n1                     # n in j's own frame (turned back across a sector seam)
            if shift is not None and image[k] != NO_IMAGE:
                cr, sr = rotation[image[k], 0], rotation[image[k], 1]
                m0, m1 = cr * n0 + sr * n1, cr * n1 - sr * n0
            if touch[k]:
                zc[i] += 1
                zc[j] += 1
                _add_dyad(fab, i, 0, n0, n1, n2)
                _add_dyad(fab, j, 0, m0, m1, n2)
            if not bridged:
                continue
            bc[i] += 1
            bc[j] += 1
            held[i] += share[k, 0]
            held[j] += share[k, 1]
            _add_dyad(fab, i, 6, n0, n1, n2)
            _add_dyad(fab, j, 6, m0, m1, n2)
            if inv_mass[i] == 0.0 and inv_mass[j] == 0.0:
                continue
            t = ri + 0.5 * (dist - ri - radius[j])
            _to_grid(xi + t * n0, yi + t * n1, zi + t * n2, gi, gf, u)
            _weights(u, gi, gf, kfirst, kcount, kidx, axw, wbin)
            vals[BRIDGE] = bridge[k]
            _add(vals, BRIDGE, BRIDGE + 1, kcount, kidx, wbin, gi, acc, fb, fw)
    cyl = gi[G_COORDS] == CYL
    n_walls = wall_bridge.shape[1]
    for i in range(n):
        if inv_mass[i] == 0.0:
            loaded = False
            for c in range(12):
                loaded = loaded or vir[i, c] != 0.0
            if loaded:                          # a rough-wall particle's end of its lines
                cf, sf = _frame(pos[i, 0], pos[i, 1], gi)
                _put_dyads(vals, vir, i, 0, cf, sf, 1.0)
                _to_grid(pos[i, 0], pos[i, 1], pos[i, 2], gi, gf, u)
                _weights(u, gi, gf, kfirst, kcount, kidx, axw, wbin)
                _add(vals, STRESS_CONTACT, STRESS_CONTACT + n_stress, kcount, kidx, wbin, gi, acc, fb, fw)
            continue
        m = 1.0 / inv_mass[i]
        x, y = pos[i, 0], pos[i, 1]
        vx, vy, vz = vel[i, 0], vel[i, 1], vel[i, 2]
        r2 = x * x + y * y
        vals[VOLUME] = 4.0 / 3.0 * math.pi * radius[i] ** 3
        vals[MASS] = m
        vals[NUMBER] = 1.0
        c, s = _frame(x, y, gi)
        v0, v1 = c * vx + s * vy, c * vy - s * vx
        if cyl and r2 == 0.0:
            v0, v1 = 0.0, 0.0                   # on the axis: no radial or azimuthal component
        vals[MOM0] = m * v0
        vals[MOM1] = m * v1
        vals[MOM2] = m * vz
        vals[ANG_MOM] = m * (x * vy - y * vx)
        vals[INERTIA] = m * r2
        vals[FILM] = film[i]
        vals[CONTACTS] = zc[i]
        vals[BRIDGES] = bc[i]
        vals[DIAMETER] = 2.0 * radius[i]
        _put_tensor(vals, KINETIC, 1.0, 0.0, v0 * v0, v1 * v1, vz * vz, v0 * v1, v0 * vz, v1 * vz, m)
        _put_tensor(vals, FABRIC_CONTACT, c, s, fab[i, 0], fab[i, 1], fab[i, 2], fab[i, 3], fab[i, 4], fab[i, 5],
                    1.0)
        _put_tensor(vals, FABRIC_BRIDGE, c, s, fab[i, 6], fab[i, 7], fab[i, 8], fab[i, 9], fab[i, 10], fab[i, 11],
                    1.0)
        wb = 0.0
        for w in range(n_walls):
            wb += wall_bridge[i, w]
        vals[BRIDGE] = wb
        vals[GRAIN_LIQUID] = film[i] + held[i] + wb
        _put_dyads(vals, vir, i, 0, c, s, 1.0)
        _to_grid(x, y, pos[i, 2], gi, gf, u)
        _weights(u, gi, gf, kfirst, kcount, kidx, axw, wbin)
        _add(vals, 0, STRESS_CONTACT + n_stress, kcount, kidx, wbin, gi, acc, fb, fw)
        b = _centre_bin(u, gi, gf)
        if b >= 0:
            hist[b, min(zc[i], hist.shape[1] - 1)] += 1


@njit(cache=True, inline="always")
def _dyads(d, f0, f1, f2, g0, g1, g2, bx, by, bz):
    """d[0:6] = sym(f ⊗ b), d[6:12] = sym(g ⊗ b) (xx, yy, zz, xy, xz, yz; cartesian)."""
    d[0], d[1], d[2] = f0 * bx, f1 * by, f2 * bz
    d[3], d[4], d[5] = 0.5 * (f0 * by + f1 * bx), 0.5 * (f0 * bz + f2 * bx), 0.5 * (f1 * bz + f2 * by)
    d[6], d[7], d[8] = g0 * bx, g1 * by, g2 * bz
    d[9], d[10], d[11] = 0.5 * (g0 * by + g1 * bx), 0.5 * (g0 * bz + g2 * bx), 0.5 * (g1 * bz + g2 * by)


@njit(cache=True, inline="always")
def _put_dyads(vals, d, q, off, c, s, scale):
    """The two cartesian tensors d[q, off:off+6], d[q, off+6:off+12] turned into the frame (c, s) and scaled,
    into the stress channels of vals."""
    _put_tensor(vals, STRESS_CONTACT, c, s, d[q, off], d[q, off + 1], d[q, off + 2], d[q, off + 3], d[q, off + 4],
                d[q, off + 5], scale)
    _put_tensor(vals, STRESS_CAPILLARY, c, s, d[q, off + 6], d[q, off + 7], d[q, off + 8], d[q, off + 9],
                d[q, off + 10], d[q, off + 11], scale)


@njit(cache=True, inline="always")
def _add_tensor(row, off, w, xx, yy, zz, xy, xz, yz):
    """row[off:off+6] += w × the six components, held in registers."""
    row[off] += w * xx
    row[off + 1] += w * yy
    row[off + 2] += w * zz
    row[off + 3] += w * xy
    row[off + 4] += w * xz
    row[off + 5] += w * yz


@njit(cache=True)
def deposit_points(points, n_points, n_stress, gi, gf, acc, vals, u, kfirst, kcount, kidx, axw, wbin, fb, fw):
    """Deposit the first n_points rows of ``points`` (x, y, z [m], then the two cartesian tensors of
    ``_dyads`` already weighted) into the first n_stress stress channels of acc (6: contact only, a dry
    scene; 12: with the capillary block), each in its point's frame with its point's kernel weights (the
    channels written out: faster than ``_add``'s loop over them)."""
    for p in range(n_points):
        c, s = _frame(points[p, 0], points[p, 1], gi)
        _put_dyads(vals, points, p, 3, c, s, 1.0)
        _to_grid(points[p, 0], points[p, 1], points[p, 2], gi, gf, u)
        _weights(u, gi, gf, kfirst, kcount, kidx, axw, wbin)
        v = vals[STRESS_CONTACT:STRESS_CONTACT + 12]
        v0, v1, v2, v3, v4, v5 = v[0], v[1], v[2], v[3], v[4], v[5]
        v6, v7, v8, v9, v10, v11 = v[6], v[7], v[8], v[9], v[10], v[11]
        for q in range(_bins(kcount, kidx, wbin, gi, fb, fw)):
            w = fw[q]
            row = acc[fb[q], STRESS_CONTACT:STRESS_CONTACT + 12]
            _add_tensor(row, 0, w, v0, v1, v2, v3, v4, v5)
            if n_stress == 12:
                _add_tensor(row, 6, w, v6, v7, v8, v9, v10, v11)


@njit(cache=True, inline="always")
def _point(points, n, x, y, z, d, weight):
    """points[n] = the point (x, y, z) carrying weight × d; returns n + 1."""
    points[n, 0], points[n, 1], points[n, 2] = x, y, z
    for c in range(12):
        points[n, 3 + c] = weight * d[c]
    return n + 1


@njit(cache=True, inline="always")
def _line_points(length, gi, gf):
    """How many points ``_line`` gives a branch line of ``length`` [m] (the Simpson intervals m, or the
    centre kernel's midpoints), and (smooth kernels) m."""
    if gi[G_METHOD] != CENTRE:
        m = 2 * max(1, int(math.ceil(length / (2.0 * SIMPSON_INTERVAL * gf[F_WIDTH]))))
        return m, m
    return 1 + int(length / gf[F_STEP]), 0


@njit(cache=True, inline="always")
def _line(ax, ay, az, bx, by, bz, length, d, vir, i, j, turn_c, turn_s, tmp, points, n, gi, gf):
    """Sample ∫₀¹ W(x − a − t b) dt for the tensors d (f ⊗ b, b the branch from the point a to a + b, of
    ``length``): the points are appended to ``points`` from row n on (``_point``; returns the new count).

    A smooth kernel (gaussian, lucy): the composite Simpson rule over m intervals no longer than
    SIMPSON_INTERVAL kernel widths (m even, 2 for a branch up to 2.5 widths long: touching grains with the
    default width), 1/(3m) at each end, 4/(3m) and 2/(3m) alternately
    between; the end points' shares go to the particles' virial sums vir[j] (at a; turned into j's frame by
    (turn_c, turn_s) across a sector seam) and vir[i] (at a + b), deposited with the particles' own weights
    (j < 0: a is a wall's contact point, a point of its own). The centre kernel, whose weights jump at bin
    edges: the midpoint rule with points at most F_STEP apart (FieldGrid.line_step). Every point's weights
    sum to 1, so the line's total is exact either way."""
    count, m = _line_points(length, gi, gf)
    if m > 0:
        end = 1.0 / (3.0 * m)
        for c in range(12):
            vir[i, c] += d[c] * end
        if j >= 0:
            _put_tensor(tmp, 0, turn_c, turn_s, d[0], d[1], d[2], d[3], d[4], d[5], end)
            _put_tensor(tmp, 6, turn_c, turn_s, d[6], d[7], d[8], d[9], d[10], d[11], end)
            for c in range(12):
                vir[j, c] += tmp[c]
        else:
            n = _point(points, n, ax, ay, az, d, end)
        for k in range(1, m):
            t = k / m
            n = _point(points, n, ax + t * bx, ay + t * by, az + t * bz, d, (4.0 if k % 2 else 2.0) * end)
        return n
    scale = 1.0 / count
    for k in range(count):
        t = (k + 0.5) * scale
        n = _point(points, n, ax + t * bx, ay + t * by, az + t * bz, d, scale)
    return n


@njit(cache=True)
def _stress_points(pos, inv_mass, start, partner, image, contact, capillary, wall_contact, wall_capillary,
                   wall_branch, rotation, shift, gi, gf, vir, d, tmp, points, cursor):
    """Fill ``points`` with the lines from ``cursor`` (phase: 0 pairs, 1 walls, 2 done; particle; pair or
    wall slot) on, a line at a time, until the next line does not fit; returns the count (−rows: the next
    line alone needs more rows than the buffer has) and leaves the cursor at that line."""
    n = 0
    cap = points.shape[0]
    if cursor[0] == 0:
        for i in range(cursor[1], start.shape[0] - 1):
            xi, yi, zi = pos[i, 0], pos[i, 1], pos[i, 2]
            for k in range(max(start[i], cursor[2]) if i == cursor[1] else start[i], start[i + 1]):
                j = partner[k]
                if inv_mass[i] == 0.0 and inv_mass[j] == 0.0:
                    continue
                f0, f1, f2 = contact[k, 0], contact[k, 1], contact[k, 2]
                g0, g1, g2 = capillary[k, 0], capillary[k, 1], capillary[k, 2]
                if f0 == 0.0 and f1 == 0.0 and f2 == 0.0 and g0 == 0.0 and g1 == 0.0 and g2 == 0.0:
                    continue
                xj, yj, zj = image_position(pos, j, image[k], shift, rotation)
                bx, by, bz = xi - xj, yi - yj, zi - zj
                length = math.sqrt(bx * bx + by * by + bz * bz)
                count = _line_points(length, gi, gf)[0]
                if n + count > cap:
                    cursor[1], cursor[2] = i, k
                    return n if n > 0 else -count
                _dyads(d, f0, f1, f2, g0, g1, g2, bx, by, bz)
                n = _line(xj, yj, zj, bx, by, bz, length, d, vir, i, j, rotation[image[k], 0], rotation[image[k], 1],
                          tmp, points, n, gi, gf)
        cursor[0], cursor[1], cursor[2] = 1, 0, 0
    if cursor[0] == 1:
        for i in range(cursor[1], wall_branch.shape[0]):
            xi, yi, zi = pos[i, 0], pos[i, 1], pos[i, 2]
            for w in range(cursor[2] if i == cursor[1] else 0, wall_branch.shape[1]):
                bx, by, bz = wall_branch[i, w, 0], wall_branch[i, w, 1], wall_branch[i, w, 2]
                if bx == 0.0 and by == 0.0 and bz == 0.0:
                    continue
                length = math.sqrt(bx * bx + by * by + bz * bz)
                count = _line_points(length, gi, gf)[0] + 1
                if n + count > cap:
                    cursor[1], cursor[2] = i, w
                    return n if n > 0 else -count
                _dyads(d, wall_contact[i, w, 0], wall_contact[i, w, 1], wall_contact[i, w, 2],
                       wall_capillary[i, w, 0], wall_capillary[i, w, 1], wall_capillary[i, w, 2], bx, by, bz)
                n = _line(xi - bx, yi - by, zi - bz, bx, by, bz, length, d, vir, i, -1, 1.0, 0.0, tmp, points, n, gi,
                          gf)
        cursor[0] = 2
    return n


@njit(cache=True)
def accumulate_stress(pos, inv_mass, start, partner, image, contact, capillary, wall_contact, wall_capillary,
                      wall_branch, rotation, shift, gi, gf, acc, vir, n_stress, d, tmp, points, vals, u, kfirst, kcount,
                      kidx, axw, wbin, fb, fw):
    """Add one snapshot's contact and capillary stress (Weinhart et al. 2012, eq. 27: the line-integral kernel):

        σ^c(x) = Σ_pairs f_ij ⊗ r_ij ∫₀¹ W(x − x_j − t r_ij) dt + Σ_walls f_iw ⊗ (x_i − x_c) ∫₀¹ W(x − x_c − t (x_i − x_c)) dt,

    f_ij the force on i from j (``contact``/``capillary`` (n_pairs, 3), wetdem.contact_forces), r_ij = x_i − x_j'
    with j's periodic image, x_c a wall contact point; compressive stress positive. A pair of two fixed
    particles is left out; a pair with one, and a fixed particle's wall contacts, count (the rough wall's
    load). Only the symmetric part of f ⊗ r is kept. ``vir`` (n, 12) receives the shares of the lines' end
    points at the particle centres (``_line``), which ``accumulate`` deposits; call this first. n_stress:
    12, or 6 where no bridge force can be (a dry scene: the capillary channels stay 0). The lines' points
    are gathered in ``points`` (B, 15) and deposited a buffer at a time (``deposit_points``); d (12,) and
    tmp (12,) are scratch."""
    for i in range(vir.shape[0]):
        for c in range(12):
            vir[i, c] = 0.0
    cursor = np.zeros(3, np.int64)
    while cursor[0] != 2:
        n = _stress_points(pos, inv_mass, start, partner, image, contact, capillary, wall_contact, wall_capillary,
                           wall_branch, rotation, shift, gi, gf, vir, d, tmp, points, cursor)
        if n < 0:       # one line longer than the buffer (a centre kernel over very fine bins)
            points = np.zeros((-n, points.shape[1]))
            continue
        deposit_points(points, n, n_stress, gi, gf, acc, vals, u, kfirst, kcount, kidx, axw, wbin, fb, fw)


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
        gf[F_STEP] = self.line_step()
        self.gi, self.gf = gi, gf
        self.kmax = np.array([int(math.ceil(2.0 * self.cutoff / self.h[a])) + 2 if self.resolved[a] and
                              method != "centre" else 1 for a in range(3)], np.int64)

    def line_step(self):
        """Spacing [m] of the points that sample a branch line with the centre kernel (``_line``; a smooth
        kernel uses Simpson's rule): 1/20 of the smallest resolved bin, as its weights jump at bin edges."""
        return float(self.h[self.resolved.astype(bool)].min()) / 20.0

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
    """Accumulator arrays of one grid (allocated once) and the compiled calls that add a snapshot.

    ``windows`` time windows each have their own sums: ``acc`` (windows, bins, N_CHANNELS), ``hist``
    (windows, bins, N_CLASSES), ``n_snapshots`` (windows,); a snapshot goes to the window it is added to,
    and the whole run's average is over all of them (``window=None``)."""

    def __init__(self, grid, n_particles, windows=1):
        self.grid = grid
        self.acc = np.zeros((windows, grid.n_bins, N_CHANNELS))
        self.hist = np.zeros((windows, grid.n_bins, N_CLASSES), np.int64)
        self.n_snapshots = np.zeros(windows, np.int64)
        self._allocate_scratch(n_particles)

    def _allocate_scratch(self, n_particles):
        """The per-snapshot work arrays (not part of the sums: a checkpoint leaves them out)."""
        grid = self.grid
        self.zc = np.zeros(n_particles, np.int32)
        self.bc = np.zeros(n_particles, np.int32)
        self._held = np.zeros(n_particles)
        self._fab = np.zeros((n_particles, 12))
        self._vir = np.zeros((n_particles, 12))
        self._stress_scratch = (np.zeros(12), np.zeros(12), np.zeros((POINT_BUFFER, 15)))
        self._vals = np.zeros(N_CHANNELS)
        self._u = np.zeros(3)
        self._kfirst = np.zeros(3, np.int64)
        self._kcount = np.zeros(3, np.int64)
        self._axw = np.zeros((3, int(grid.kmax.max())))
        self._kidx = np.zeros((3, int(grid.kmax.max())), np.int64)
        self._wbin = np.zeros(tuple(grid.kmax))
        self._fb = np.zeros(int(np.prod(grid.kmax)), np.int64)
        self._fw = np.zeros(int(np.prod(grid.kmax)))
        self._film0 = np.zeros(n_particles)
        self._walls0 = np.zeros((n_particles, 0))
        self._empty_f = np.zeros(0)
        self._no_shares = np.zeros((0, 2))
        self._identity = (np.tile([1.0, 0.0], (27, 1)), np.zeros((27, 3)))
        self._pair_f = (np.zeros((0, 3)), np.zeros((0, 3)))
        self._wall_f = (np.zeros((n_particles, 0, 3)),) * 3

    def __getstate__(self):
        return {"grid": self.grid, "acc": self.acc, "hist": self.hist, "n_snapshots": self.n_snapshots,
                "n_particles": len(self.zc)}

    def __setstate__(self, state):
        self.grid, self.acc, self.hist, self.n_snapshots = (state[k] for k in ("grid", "acc", "hist", "n_snapshots"))
        if self.acc.shape[-1] == N_CHANNELS_BEFORE_GRAIN_LIQUID:     # pickled before the GRAIN_LIQUID channel:
            old = self.acc                                           # NaN where snapshots went without it
            self.acc = np.insert(old, GRAIN_LIQUID, 0.0, axis=-1)
            self.acc[self.n_snapshots > 0, :, GRAIN_LIQUID] = np.nan
        self._allocate_scratch(state["n_particles"])

    @property
    def windows(self):
        return self.acc.shape[0]

    def _scratch(self):
        return (self._vals, self._u, self._kfirst, self._kcount, self._kidx, self._axw, self._wbin, self._fb,
                self._fw)

    def add(self, pos, vel, radius, inv_mass, film=None, wall_bridge=None, start=None, partner=None, image=None,
            touch=None, bridge=None, rotation=None, shift=None, contact=None, capillary=None, wall_contact=None,
            wall_capillary=None, wall_branch=None, share=None, window=0):
        """Add one snapshot given as arrays (pairs as a half list in CSR form, as ``sim.NL``; the bridges'
        volumes ``bridge`` (n_pairs,) and the parts of them i and j hold ``share`` (n_pairs, 2) [m³], halves
        when not given; the pairs' forces on i ``contact``, ``capillary`` (n_pairs, 3) [N] and the walls'
        ``wall_contact``, ``wall_capillary``, ``wall_branch`` (N, W, 3) as wetdem.contact_forces gives them:
        zero when not given)."""
        n = len(radius)
        if start is None:
            start = np.zeros(n + 1, np.int64)
            partner, image, touch = np.zeros(0, np.int32), np.zeros(0, np.int8), np.zeros(0, np.uint8)
        if image is None:
            image = np.full(len(partner), NO_IMAGE, np.int8)
        if touch is None:
            touch = np.zeros(len(partner), np.uint8)
        pos = np.ascontiguousarray(pos, float)
        inv_mass = np.asarray(inv_mass, float)
        start = np.asarray(start, np.int64)
        rotation = self._identity[0] if rotation is None else rotation
        shift = self._identity[1] if shift is None else shift
        acc, hist = self.acc[window], self.hist[window]
        n_pairs = int(start[-1])
        zero_pairs = np.zeros((n_pairs, 3))
        zero_walls = np.zeros((n, 0, 3) if wall_branch is None else np.shape(wall_branch))

        def given(a, zero):
            return zero if a is None else np.ascontiguousarray(a, float)
        walls = [given(a, zero_walls) for a in (wall_contact, wall_capillary, wall_branch)]
        n_stress = 6 if capillary is None and wall_capillary is None else 12
        accumulate_stress(pos, inv_mass, start, partner, image, given(contact, zero_pairs),
                          given(capillary, zero_pairs), *walls, rotation, shift, self.grid.gi, self.grid.gf, acc,
                          self._vir, n_stress, *self._stress_scratch, *self._scratch())
        accumulate(pos, np.ascontiguousarray(vel, float), np.asarray(radius, float), inv_mass,
                   self._film0 if film is None else np.asarray(film, float),
                   self._walls0 if wall_bridge is None else np.asarray(wall_bridge, float),
                   start, partner, image, touch, self._empty_f if bridge is None else np.asarray(bridge, float),
                   self._no_shares if bridge is None else (np.repeat(0.5 * np.asarray(bridge, float)[:, None], 2, 1)
                                                           if share is None else np.asarray(share, float)),
                   rotation, shift, self.grid.gi, self.grid.gf, acc, hist, self.zc, self.bc, self._held, self._fab,
                   self._vir, n_stress, *self._scratch())
        self.n_snapshots[window] += 1

    def add_simulation(self, sim, window=0):
        """Add the current state of a Simulation (its pair and wall forces from wetdem.contact_forces)."""
        P, NL = sim.P, sim.NL
        per = sim.periodic
        liquid = sim.liquid
        rotation = self._identity[0] if per is None else per.rotation
        shift = self._identity[1] if per is None else per.shift
        acc, hist = self.acc[window], self.hist[window]
        wall_bridge = self._walls0 if liquid is None else liquid.wall_bridge
        contact, capillary, walls = self._forces(sim, wall_bridge)
        n_stress = 12 if sim.wet else 6
        accumulate_stress(P.pos, P.inv_mass, NL.start, NL.j, NL.image, contact, capillary, *walls, rotation, shift,
                          self.grid.gi, self.grid.gf, acc, self._vir, n_stress, *self._stress_scratch,
                          *self._scratch())
        accumulate(P.pos, P.vel, P.radius, P.inv_mass, self._film0 if liquid is None else liquid.film,
                   wall_bridge, NL.start, NL.j, NL.image, NL.touch,
                   NL.bridge if sim.wet else self._empty_f, NL.share if sim.wet else self._no_shares, rotation,
                   shift, self.grid.gi, self.grid.gf, acc, hist, self.zc, self.bc, self._held, self._fab, self._vir,
                   n_stress, *self._scratch())
        self.n_snapshots[window] += 1

    def _forces(self, sim, wall_bridge):
        """The simulation's pair and wall forces (wetdem.contact_forces) in scratch arrays reused between
        snapshots (grown with the pair list)."""
        P, NL = sim.P, sim.NL
        if self._pair_f[0].shape[0] < NL.j.shape[0]:
            self._pair_f = (np.zeros((NL.j.shape[0], 3)), np.zeros((NL.j.shape[0], 3)))
        contact, capillary = self._pair_f
        liquid = sim.liquid
        lpar, lint = (None, None) if liquid is None else (liquid.lpar, liquid.lint)
        tension, friction = sim.params[TENSION] != 0.0, sim.params[FRICTION] != 0.0
        pair_forces(P.pos, P.vel, P.omega, P.radius, P.species, NL.start, NL.j, NL.image, NL.touch, NL.xi,
                    NL.bridge if sim.wet else self._empty_f, sim.tables, tension, friction,
                    *periodic_arrays(sim.periodic), lpar, lint, contact, capillary)
        if sim.walls is None:
            return contact, capillary, self._wall_f
        if self._wall_f[0].shape[1] != sim.walls.kind.shape[0]:
            self._wall_f = tuple(np.zeros((len(P.radius), sim.walls.kind.shape[0], 3)) for _ in range(3))
        wall_forces(P.pos, P.vel, P.omega, P.radius, P.species, sim.walls, sim.tables, tension, friction,
                    wall_bridge, lpar, lint, *self._wall_f)
        return contact, capillary, self._wall_f

    def _sums(self, window):
        if window is None:
            return self.acc.sum(axis=0), self.hist.sum(axis=0), int(self.n_snapshots.sum())
        return self.acc[window], self.hist[window], int(self.n_snapshots[window])

    def samples(self, window=None):
        """Snapshots added to ``window`` (None: all windows)."""
        return self._sums(window)[2]

    def channels(self, window=None):
        """Every channel's time average (per snapshot) by name (CHANNEL_NAMES), each shaped (n0, n1, n2), over
        one window or (None) over all."""
        acc, _, count = self._sums(window)
        shape = tuple(self.grid.bins)
        return {name: acc[:, c].reshape(shape) / max(count, 1) for c, name in enumerate(CHANNEL_NAMES)}

    def contact_histogram(self, window=None):
        """Counts of moving particles by bin of their centre and contact number Z, summed over the
        snapshots, shaped (n0, n1, n2, N_CLASSES)."""
        return self._sums(window)[1].reshape(tuple(self.grid.bins) + (N_CLASSES,))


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


def windows_path(path):
    """The time-window file written beside a fields file: DIR/fields.nc → DIR/fields_windows.nc."""
    root, ext = os.path.splitext(path)
    return f"{root}_windows{ext or '.nc'}"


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
        self.acc = FieldAccumulator(self.grid, len(sim.P.radius), table["windows"])
        interval = table["interval"]
        if interval == "auto":
            interval = min(AUTO_INTERVAL_CONTACT_TIMES * sim.contact_time, sim.scene["simulation"]["output_interval"])
        self.interval_steps = max(1, int(round(interval / sim.dt)))
        self.dt = sim.dt
        t0 = sim.time
        self.t_start = t0 + (0.5 * duration if table["start"] == "auto" else table["start"])
        self.t_end = t0 + (duration if table["end"] == "auto" else table["end"])
        self.omega = float(sim.cell_angular_velocity)
        self.mask = {"mask_solid_fraction": table["mask_solid_fraction"], "mask_samples": table["mask_samples"]}
        wet = sim.scene["liquid"]["mode"] != "none"
        self.liquid = {"surface_tension": sim.scene["liquid"]["surface_tension"] if wet else 0.0,
                       "contact_angle": math.radians(sim.scene["liquid"]["contact_angle_deg"])}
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

    def window_of(self, t):
        """The time window (0 .. windows − 1) that a snapshot at simulated time t [s] belongs to."""
        length = (self.t_end - self.t_start) / self.acc.windows
        return min(self.acc.windows - 1, max(0, int(math.floor((t - self.t_start) / length + 1e-9))))

    def snapshot(self, sim):
        t0 = time.perf_counter()
        self.acc.add_simulation(sim, self.window_of(sim.time))
        self.elapsed += time.perf_counter() - t0
        self._last = sim.step_count
        self.times.append(sim.time)
        balance = sim.liquid_balance()
        self.liquid_total += balance["film"] + balance["bridge"]      # what lies on the particles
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
        if self.acc.samples() == 0:
            self.snapshot(sim)

    def dataset(self, window=None):
        """The fields as a Dataset (``fields_dataset``) over the whole window or one time window."""
        n = max(self.acc.samples(), 1)
        t_start, t_end = self.t_start, self.t_end
        if window is not None:
            length = (self.t_end - self.t_start) / self.acc.windows
            t_start, t_end = self.t_start + window * length, self.t_start + (window + 1) * length
        return fields_dataset(self.grid, self.acc, omega=self.omega, t_start=t_start, t_end=t_end,
                              interval=self.interval_steps * self.dt, bridge_volume=self.bridge_volume,
                              liquid_total=self.liquid_total / n, liquid_fixed=self.liquid_fixed / n,
                              scene=self.scene_toml, window=window, **self.mask, **self.liquid)

    def windows_dataset(self):
        """The fields of every time window along a ``time`` dimension (with ``time_bounds``): what
        fields_windows.nc holds; None with one window."""
        import xarray as xr

        if self.acc.windows == 1:
            return None
        parts = [self.dataset(w) for w in range(self.acc.windows)]
        fixed = {"bin_volume"} | {name for name in parts[0].data_vars if name.endswith("_bounds")}
        ds = xr.concat([p.drop_vars(fixed) for p in parts], dim="time", data_vars="all", coords="minimal",
                       compat="override", combine_attrs="override")
        ds = ds.assign({name: parts[0][name] for name in fixed})
        length = (self.t_end - self.t_start) / self.acc.windows
        edges = self.t_start + length * np.arange(self.acc.windows + 1)
        ds["time"].attrs.update(long_name="middle of the time window", bounds="time_bounds")
        ds["time_bounds"] = (("time", "bnds"), np.stack([edges[:-1], edges[1:]], axis=1), {})
        ds["snapshot_count"] = ("time", self.acc.n_snapshots.astype(np.int32), {"units": "1", "long_name":
                                "snapshots averaged in the window"})
        ds.attrs.update(averaging_window=f"{self.acc.windows} windows of {length:.6g} s from {self.t_start:.6g} s "
                        f"to {self.t_end:.6g} s", n_snapshots=self.acc.samples())
        return ds.transpose(..., "time", "bnds", missing_dims="ignore")     # CF §2.4: other dimensions left of T

    def write(self, path):
        """Write the fields to ``path`` (fields.nc) and, with time windows, fields_windows.nc beside it;
        returns the whole window's Dataset."""
        ds = self.dataset()
        write_fields(ds, path)
        windows = self.windows_dataset()
        if windows is not None:
            write_fields(windows, windows_path(path))
        return ds


# ---- the fields as a Dataset (fields.nc) --------------------------------------------------------------
BOUND_NAMES = {0: "open", MIRROR: "mirror", PERIODIC: "periodic"}
ZONES = ["all", "band", "outside"]


def ratio_or_nan(a, b):
    """a/b elementwise where b > 0, NaN where b ≤ 0 (an empty bin), without a division warning."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(b > 0, a / np.where(b > 0, b, 1.0), np.nan)


def _gradient(values, x, axis):
    """∂values/∂x along ``axis`` on bin centres x (central differences, one-sided at the ends; NaN where a
    neighbour is NaN; 0 along an axis of one bin)."""
    if values.shape[axis] < 2:
        return np.zeros_like(values)
    return np.gradient(values, x, axis=axis)


def fields_dataset(grid, acc, omega=0.0, t_start=0.0, t_end=0.0, interval=0.0, bridge_volume=0.0,
                   liquid_total=0.0, liquid_fixed=0.0, scene="", window=None, mask_solid_fraction=0.0,
                   mask_samples=0.0, surface_tension=0.0, contact_angle=0.0):
    """The fields of a FieldGrid and its FieldAccumulator (its named channels and contact histogram, over
    time window ``window`` or, None, over all) as a Dataset, what fields.nc holds; on a cylindrical grid with
    ``omega`` the shear band of wetdem.analysis.fit_band (band_centre, band_width, and P(Z) in and outside it).

    ``omega``: the cell's rotation rate Ω [rad/s] (0: no omega_ratio); ``t_start``, ``t_end``,
    ``interval`` [s]: the averaging window and the snapshot interval; ``bridge_volume`` [m³]: the study
    coordinate; ``liquid_total``, ``liquid_fixed`` [m³]: the simulation's total liquid and the part on
    fixed particles (means over the snapshots); ``scene``: the resolved scene as TOML text;
    ``mask_solid_fraction`` [1], ``mask_samples`` [1]: the mask rule (the per-particle ratios are NaN in a
    bin whose solid fraction or particle samples are below them); ``surface_tension`` [N/m] and
    ``contact_angle`` [rad]: the liquid's, for the cohesion number (none when the surface tension is 0)."""
    import xarray as xr        # here, not at the top: see the module docstring

    names = grid.axis_names
    keep = [a for a in range(3) if grid.coordinates == "xyz" or a != 1]
    dims = ("bridge_volume",) + tuple(names[a] for a in keep)
    cyl = grid.coordinates == "rz"

    def squeeze(arr3):
        arr = arr3 if grid.coordinates == "xyz" else arr3[..., 0, :]
        return arr[None, ...]

    n_snapshots = acc.samples(window)
    ch = {name: squeeze(values) for name, values in acc.channels(window).items()}
    vol = squeeze(grid.bin_volume())
    window_text = f"{t_start:.6g} s to {t_end:.6g} s, {n_snapshots} snapshots every {interval:.4g} s"
    lo, hi = grid.ranges[1]           # the averaged axis: no dimension of the fields, so named in a CF comment
    averaged = {"rz": f" comment: and over the azimuth phi from {math.degrees(lo):.6g} to {math.degrees(hi):.6g} "
                      "degree", "xz": f" comment: and over y from {lo:.6g} to {hi:.6g} m", "xyz": ""}[grid.coordinates]
    cell_methods = f"time: mean (interval: {interval:.4g} s{averaged})"
    data = {}
    labels = TENSOR_COMPONENTS[grid.coordinates]
    tdims = (dims[0], "tensor_component") + dims[1:]
    vdims = (dims[0], "component") + dims[1:]

    def put(name, values, units, long_name, field=True, shape=dims, **extra):
        attrs = {"units": units, "long_name": long_name}
        if field:
            attrs["cell_methods"] = cell_methods
        attrs.update(extra)
        data[name] = (shape, values, attrs)

    def tensor(name):
        return np.stack([ch[f"{name}_{c}"] for c in range(6)], axis=1)

    count = ch["number"] * n_snapshots
    solid = ch["volume"] / vol
    valid = (solid >= mask_solid_fraction) & (count >= mask_samples) & (count > 0)
    mask_rule = (f"NaN where solid_fraction < {mask_solid_fraction:g} or particle_count < {mask_samples:g} "
                 "(fields.mask_solid_fraction, fields.mask_samples)")

    def masked(values):
        return np.where(valid if values.ndim == len(dims) else valid[:, None], values, np.nan)

    def ratio(name, values, units, long_name, shape=dims):
        put(name, masked(values), units, long_name, shape=shape, comment=mask_rule)

    put("particle_count", count, "1", "particle samples in the bin: the kernel weights of the moving particles "
        "summed over the snapshots", field=False)
    put("mask", valid.astype(np.int8), "1", "1 where the per-particle ratios are defined (" + mask_rule + ")",
        field=False, flag_values=np.array([0, 1], np.int8), flag_meanings="masked valid")
    put("solid_fraction", solid, "1", "solid volume fraction (particle volume per bin volume)")
    put("mass_density", ch["mass"] / vol, "kg m-3", "bulk mass density of the particles")
    put("number_density", ch["number"] / vol, "m-3", "particle number density")
    comps = ("r", "phi", "z") if cyl else ("x", "y", "z")
    mom = np.stack([ch[f"momentum_{a}"] for a in range(3)], axis=1)
    put("momentum_density", mom / vol[:, None], "kg m-2 s-1", "momentum density sum m v W, components "
        + ", ".join(comps), shape=vdims)
    velocity = ratio_or_nan(mom, ch["mass"][:, None])
    ratio("velocity", velocity, "m s-1", "mass-weighted mean particle velocity (momentum / mass), components "
          + ", ".join(comps), shape=vdims)
    if cyl:
        spin = ratio_or_nan(ch["angular_momentum"], ch["inertia"])
        ratio("angular_velocity", spin, "rad s-1",
              "angular velocity about the z axis, omega = sum m (x v_y - y v_x) / sum m (x^2 + y^2)")
        if omega != 0.0:
            ratio("omega_ratio", spin / omega, "1", "angular velocity over the cell's rotation rate, omega/Omega")
    # kinetic stress: <sum m v v w>/V - rho V V (velocity fluctuations about the bin's mean, in space and time)
    moving = ch["mass"] > 0
    mean_flow = np.where(moving[:, None], velocity, 0.0)
    pairs = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)]
    reynolds = np.stack([mom[:, a] * mean_flow[:, b] for a, b in pairs], axis=1)
    kinetic = (tensor("kinetic") - reynolds) / vol[:, None]
    contact = tensor("stress_contact") / vol[:, None]
    capillary = tensor("stress_capillary") / vol[:, None]
    total = kinetic + contact + capillary
    stress_note = ("compressive stress positive; components " + ", ".join(labels) + " (symmetric part)")
    put("stress_kinetic", kinetic, "Pa", "kinetic stress sum m v' v' W (v' the velocity less the bin's mean)",
        shape=tdims, comment=stress_note)
    put("stress_contact", contact, "Pa", "contact stress of the elastic, dissipative and friction forces "
        "(line-integral kernel between the centres, and to the contact point of a wall)", shape=tdims,
        comment=stress_note)
    put("stress_capillary", capillary, "Pa", "stress of the bridge forces, capillary and viscous (line-integral "
        "kernel)", shape=tdims, comment=stress_note)
    put("stress", total, "Pa", "total stress: kinetic + contact + capillary", shape=tdims, comment=stress_note)
    temperature = ratio_or_nan(kinetic[:, 0] + kinetic[:, 1] + kinetic[:, 2], 3.0 * ch["mass"] / vol)
    ratio("granular_temperature", temperature, "m2 s-2", "granular temperature T = tr(stress_kinetic) / (3 rho)")
    pressure = (total[:, 0] + total[:, 1] + total[:, 2]) / 3.0
    put("pressure", pressure, "Pa", "pressure P = tr(stress) / 3 (compressive positive)")
    if cyl:
        tau = np.hypot(total[:, 3], total[:, 5])
        tau_text = "shear stress on the azimuthal flow, tau = sqrt(stress_rp^2 + stress_pz^2)"
    else:
        dev = total[:, :3] - pressure[:, None]
        tau = np.sqrt(0.5 * (dev ** 2).sum(axis=1) + (total[:, 3:] ** 2).sum(axis=1))
        tau_text = "shear stress tau = sqrt(J2), J2 the second invariant of the deviatoric stress"
    put("shear_stress", tau, "Pa", tau_text)
    positive = pressure > 0
    ratio("friction_coefficient", np.where(positive, tau / np.where(positive, pressure, 1.0), np.nan), "1",
          "effective friction coefficient mu = shear_stress / pressure")
    centres = {a: grid.centres(a) for a in keep}
    axis_of = {a: 1 + m for m, a in enumerate(keep)}        # array axis of grid axis a
    if cyl:
        spin_masked = masked(spin)
        r = centres[0][None, :, None]
        shear = np.hypot(r * _gradient(spin_masked, centres[0], 1), r * _gradient(spin_masked, centres[2], 2))
        rate_text = "shear rate of the azimuthal flow, sqrt((r d omega/dr)^2 + (r d omega/dz)^2)"
    else:
        v = masked(velocity)
        grad = np.zeros((3, 3) + v[:, 0].shape)
        for a in keep:
            for b in range(3):
                grad[b, a] = _gradient(v[:, b], centres[a], axis_of[a])
        strain = 0.5 * (grad + np.swapaxes(grad, 0, 1))
        strain -= np.eye(3)[:, :, None, None, *([None] * (len(dims) - 2))] * (np.trace(strain) / 3.0)
        shear = np.sqrt(2.0 * (strain ** 2).sum(axis=(0, 1)))
        rate_text = "shear rate sqrt(2 D':D'), D' the deviatoric part of the symmetric velocity gradient"
    put("shear_rate", shear, "s-1", rate_text + " (coarse-grained velocity, central differences)")
    diameter = ratio_or_nan(ch["diameter"], ch["number"])
    grain_density = ratio_or_nan(ch["mass"], ch["volume"])
    root = np.sqrt(np.where(positive, pressure, np.nan) / grain_density)
    ratio("inertial_number", shear * diameter / root, "1",
          "inertial number I = shear_rate d / sqrt(P / rho_p), d the mean particle diameter, rho_p the particles' "
          "density")
    if surface_tension > 0.0:
        ratio("cohesion_number", math.pi * surface_tension * math.cos(contact_angle) / (np.where(positive,
              pressure, np.nan) * diameter), "1", "capillary cohesion number f_c / (P d^2), f_c = 2 pi gamma R cos "
              "theta the largest bridge force between spheres of radius R = d/2")
    fabric = np.stack([tensor("fabric_contact"), tensor("fabric_bridge")], axis=1) / np.where(
        ch["number"] > 0, ch["number"], 1.0)[:, None, None]
    ratio("fabric", fabric, "1", "fabric tensor: sum over a particle's touching contacts (pair = contact) or its "
          "bridges (pair = bridge) of n n, averaged per particle (trace: the coordination number)",
          shape=(dims[0], "pair", "tensor_component") + dims[1:])
    liquid = ch["film"] + ch["bridge"]
    ratio("water_content", ratio_or_nan(liquid, ch["volume"]), "1",
          "water content: film + bridge liquid volume per solid volume")
    ratio("water_content_film", ratio_or_nan(ch["film"], ch["volume"]), "1", "film liquid volume per solid volume")
    ratio("water_content_bridge", ratio_or_nan(ch["bridge"], ch["volume"]), "1",
          "bridge liquid volume (at the contact points; particle-wall bridges with the particle) per solid volume")
    put("liquid_volume", liquid, "m3", "film + bridge liquid volume in the bin")
    put("liquid_volume_film", ch["film"], "m3", "film liquid volume in the bin")
    put("liquid_volume_bridge", ch["bridge"], "m3", "bridge liquid volume in the bin")
    ratio("water_content_grain", ratio_or_nan(ch["grain_liquid"], ch["volume"]), "1",
          "water content with each grain's own liquid (film + its shares of its bridges + its wall bridges) at its "
          "centre, per solid volume")
    put("liquid_volume_grain", ch["grain_liquid"], "m3",
        "each grain's own liquid (film + its shares of its bridges + its wall bridges) binned at its centre")
    ratio("coordination_number", ratio_or_nan(ch["contacts"], ch["number"]), "1",
          "touching particle-particle contacts per particle")
    ratio("wet_coordination_number", ratio_or_nan(ch["bridges"], ch["number"]), "1",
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
    coords["component"] = ("component", np.array(comps, dtype=object), {"long_name": "vector component"})
    coords["tensor_component"] = ("tensor_component", np.array(labels, dtype=object),
                                  {"long_name": "tensor component (" + ("r, p = phi, z" if cyl else "x, y, z") + ")"})
    coords["pair"] = ("pair", np.array(["contact", "bridge"], dtype=object),
                      {"long_name": "pairs of the fabric: touching contacts, capillary bridges"})
    coords["contact_number"] = ("contact_number", np.arange(N_CLASSES),
                                {"units": "1", "long_name": f"contact number Z (the last class counts Z >= "
                                 f"{N_CLASSES - 1})"})
    coords["zone"] = ("zone", np.array(ZONES, dtype=object), {"long_name": "all particles; inside the shear band "
                      "|r - R_c(z)| < W(z); outside it (heights whose erf fit failed are in neither)"})
    coords["time"] = ((), 0.5 * (t_start + t_end), {"units": "s", "long_name": f"middle of the averaging window "
                                                                f"{t_start:.6g} s to {t_end:.6g} s"})

    # contact-number probability, in and outside the shear band
    hist = acc.contact_histogram(window)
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
        averaging_window=window_text, n_snapshots=n_snapshots, snapshot_interval=float(interval),
        cell_angular_velocity=float(omega),
        liquid_total_mean=float(liquid_total),
        liquid_fixed_mean=float(liquid_fixed),
        comment="fixed (rough-wall) particles are left out of every field; liquid_total_mean is the particles' "
                "liquid, films and bridges (mean over the snapshots; not the walls' stores), liquid_fixed_mean "
                "the part on fixed particles; the binned total is sum(liquid_volume)",
        scene=scene)
    return ds
