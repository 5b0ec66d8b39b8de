"""The pair loop of the force pass: contact forces (and the force of touching bridges with a constant C)
of a chunk's particles with their half-list partners, in blocks of touching pairs laid out for SIMD.

``pair_range`` scans a particle's pairs in list order. Each pair's inputs (d = x_i − x_j', |d|², radii,
relative velocity, spins, tangential spring, pair parameters) are written to the next column of the
chunk's block, and the column is kept when the pair touches: no branch on the touch test, which about a
third of the listed pairs fail at random. When the block is full, and at the end, ``_block_forces``
computes the forces of its columns in one loop without a branch or an indirect access, which LLVM
vectorises, and ``_add_block`` adds them to the particles in pair order. Every force is summed in the
order of a single pass over the list, so the bits are those of one pass.

The block is one float64 row of R·STRIDE values per chunk: row r of column t at r·STRIDE + t. The stride
is a constant, so LLVM sees that a column's loads and stores do not overlap and needs no alias check;
BLOCK + 24 rather than a power of two, since rows 4 KiB apart would fall into the same L1 sets.
"""
import numpy as np

from numba import njit

from .bridge_law import DRY, bridge_law, touching_needs_law
from .capillary_laws import effective_radius
from .contact.pair import sphere_contact
from .liquid import BREAK, FORM
from .state import NO_IMAGE

BLOCK = 512                         # touching pairs per block
STRIDE = BLOCK + 24
# inputs: d, |d|², r_i, r_j, v_i − v_j', ω_i, ω_j', ξ, k_n, γ_n, k_t, γ_t, μ, touching bridge with a constant C
# outputs: F (on i), m = n̂ × f_t, a_i, a_j, ξ'
(D0, D1, D2, DIST2, RI, RJ, V0, V1, V2, WI0, WI1, WI2, WJ0, WJ1, WJ2, SX, SY, SZ, KN, GN, KT, GT, MU, HELD,
 F0, F1, F2, M0, M1, M2, AI, AJ, XO0, XO1, XO2) = [np.uint64(r * STRIDE) for r in range(35)]
BLOCK_ROWS = 35
# rows of the block's pair indices (uint32): pair k, particle i, partner j, image code
PK, PI, PJ, PCODE = range(4)


def block_arrays(chunks):
    """The per-chunk blocks: (C, BLOCK_ROWS·STRIDE) float64 and (C, 4, BLOCK) uint32 (``Forces.block``,
    ``Forces.block_pairs``)."""
    return np.zeros((chunks, BLOCK_ROWS * STRIDE)), np.zeros((chunks, 4, BLOCK), np.uint32)


@njit(cache=True, inline="always")
def turn_xy(c, s, x, y):
    """(x, y) rotated about the z axis by the angle with cosine c and sine s."""
    return c * x - s * y, s * x + c * y


@njit(cache=True, error_model="numpy")
def pair_range(i0, i1, pos, vel, omega, radius, species, start, partner, image, touch, xi, T, f, tq, dt, tension,
               friction, shift, rot, bridge, event, pending, lpar, lint, b, bp):
    """Contact forces of particles i0 ≤ i < i1 with their half-list partners j > i (written to i and j).
    A periodic image of j is x_j' = R x_j + t (R about the z axis; a translation t in a box, a rotation
    by ±α across a sector seam): the pair is evaluated with j's position, velocity and spin in that
    image, and j receives the reaction turned back, −Rᵀ F. In a wet scene, touching bridges with a
    constant C are done here too; the pairs that hold other bridge work (``engine._bridge_range``) are
    listed as (k, i) in pending[start[i0]:], in pair order (returns how many). ``b``, ``bp``: the chunk's
    block (module docstring).

    The loop holds no tuple of arrays and no call: numba reference-counts every array taken out of a
    tuple and every array passed into a function, and a call, even one rarely made, keeps its array fields
    live through the loop. The indices are unsigned, so numba adds no negative-index wrap to an array
    access, and the numpy error model adds no zero-division branch to a division."""
    kn_t, kt_t, gn_t, gt_t, mu_t = T.kn, T.kt, T.gn, T.gt, T.mu
    single = kn_t.shape[0] == 1
    law = DRY
    if lpar is not None:
        law = bridge_law(lpar, lint)
    contact, convention = law.contact, law.convention
    general = touching_needs_law(law)
    listed = np.uint64(0)
    first = np.uint64(start[i0])        # this chunk's rows of pending
    nt = np.uint64(0)
    for i in range(np.uint64(i0), np.uint64(i1)):
        k0, k1 = np.uint64(start[i]), np.uint64(start[i + np.uint64(1)])
        if nt + (k1 - k0) > np.uint64(BLOCK):
            _flush(nt, b, bp, xi, f, tq, dt, tension, friction, shift, rot, bridge, contact, convention, kn_t,
                   gn_t, kt_t, gt_t, mu_t)
            nt = np.uint64(0)
        x0, x1, x2 = pos[i, 0], pos[i, 1], pos[i, 2]
        ri = radius[i]
        vi0, vi1, vi2 = vel[i, 0], vel[i, 1], vel[i, 2]
        wi0, wi1, wi2 = omega[i, 0], omega[i, 1], omega[i, 2]
        si = np.uint32(species[i])
        for k in range(k0, k1):
            j = np.uint32(partner[k])
            xj0, xj1, xj2 = pos[j, 0], pos[j, 1], pos[j, 2]
            vj0, vj1, vj2 = vel[j, 0], vel[j, 1], vel[j, 2]
            wj0, wj1, wj2 = omega[j, 0], omega[j, 1], omega[j, 2]
            code = np.uint32(NO_IMAGE)
            if shift is not None:
                code = np.uint32(image[k])
                if code != NO_IMAGE:
                    cr, sr = rot[code, 0], rot[code, 1]
                    if sr != 0.0:
                        xj0, xj1 = turn_xy(cr, sr, xj0, xj1)
                        vj0, vj1 = turn_xy(cr, sr, vj0, vj1)
                        wj0, wj1 = turn_xy(cr, sr, wj0, wj1)
                    xj0 += shift[code, 0]
                    xj1 += shift[code, 1]
                    xj2 += shift[code, 2]
            d0 = x0 - xj0
            d1 = x1 - xj1
            d2 = x2 - xj2
            dist2 = d0 * d0 + d1 * d1 + d2 * d2
            rj = radius[j]
            rsum = ri + rj
            touching = dist2 < rsum * rsum
            was = touch[k] != 0
            touch[k] = touching
            if friction:
                if was and not touching:
                    xi[k, 0] = 0.0
                    xi[k, 1] = 0.0
                    xi[k, 2] = 0.0
                b[SX + nt], b[SY + nt], b[SZ + nt] = xi[k, 0], xi[k, 1], xi[k, 2]
            if bridge is not None:
                volume = bridge[k]
                bridged = volume > 0.0
                held = touching and bridged and contact > 0.0      # its force is C R (touching_bridge_force)
                b[HELD + nt] = 1.0 if held else 0.0
                formed = touching and not bridged and not was
                if formed:
                    event[k] = FORM
                if pending is not None:     # bridge work for engine._bridge_range: written always, kept if any
                    pending[first + listed, 0] = k
                    pending[first + listed, 1] = i
                    listed += np.uint64((not touching and bridged and event[k] != BREAK)    # a stretched bridge
                                        or (touching and bridged and not contact > 0.0 and general) or formed)
            b[D0 + nt], b[D1 + nt], b[D2 + nt], b[DIST2 + nt] = d0, d1, d2, dist2
            b[RI + nt], b[RJ + nt] = ri, rj
            b[V0 + nt], b[V1 + nt], b[V2 + nt] = vi0 - vj0, vi1 - vj1, vi2 - vj2
            b[WI0 + nt], b[WI1 + nt], b[WI2 + nt] = wi0, wi1, wi2
            b[WJ0 + nt], b[WJ1 + nt], b[WJ2 + nt] = wj0, wj1, wj2
            if not single:
                sj = np.uint32(species[j])
                b[KN + nt], b[GN + nt], b[KT + nt] = kn_t[si, sj], gn_t[si, sj], kt_t[si, sj]
                b[GT + nt], b[MU + nt] = gt_t[si, sj], mu_t[si, sj]
            bp[PK, nt], bp[PI, nt], bp[PJ, nt], bp[PCODE, nt] = k, i, j, code
            nt += np.uint64(touching)
    _flush(nt, b, bp, xi, f, tq, dt, tension, friction, shift, rot, bridge, contact, convention, kn_t, gn_t,
           kt_t, gt_t, mu_t)
    return int(listed)


@njit(cache=True, inline="always")
def _flush(nt, b, bp, xi, f, tq, dt, tension, friction, shift, rot, bridge, contact, convention, kn_t, gn_t,
           kt_t, gt_t, mu_t):
    """The forces of the block's nt touching pairs, added to the particles."""
    _block_forces(nt, b, dt, tension, friction, bridge is not None, contact, convention, kn_t.shape[0] == 1,
                  kn_t[0, 0], gn_t[0, 0], kt_t[0, 0], gt_t[0, 0], mu_t[0, 0])
    _add_block(nt, b, bp, xi, f, tq, friction, shift, rot)


@njit(cache=True, inline="always")
def _block_forces(nt, b, dt, tension, friction, wet, contact, convention, single, kn, gn, kt, gt, mu):
    """Columns 0 ≤ t < nt of the block: the pair's force on i, F = f_n n̂ (− C R n̂ for a touching bridge with
    a constant C) + f_t, the lever m, a_i, a_j and the updated spring ξ' (``contact.pair.sphere_contact``).
    One species: the pair parameters are the arguments, else the block's rows."""
    for t in range(np.uint64(nt)):
        ri, rj = b[RI + t], b[RJ + t]
        n0, n1, n2, fn, t0, t1, t2, m0, m1, m2, ai, aj, sx, sy, sz = sphere_contact(
            b[D0 + t], b[D1 + t], b[D2 + t], b[DIST2 + t], ri + rj, ri, rj, b[V0 + t], b[V1 + t], b[V2 + t],
            b[WI0 + t], b[WI1 + t], b[WI2 + t], 0.0, 0.0, 0.0, b[WJ0 + t], b[WJ1 + t], b[WJ2 + t],
            kn if single else b[KN + t], gn if single else b[GN + t], kt if single else b[KT + t],
            gt if single else b[GT + t], mu if single else b[MU + t], tension, friction, b[SX + t], b[SY + t],
            b[SZ + t], dt)
        g0, g1, g2 = fn * n0, fn * n1, fn * n2
        if wet:
            fc = contact * effective_radius(ri, rj, convention)
            held = b[HELD + t] > 0.0
            g0 = g0 - fc * n0 if held else g0
            g1 = g1 - fc * n1 if held else g1
            g2 = g2 - fc * n2 if held else g2
        # every store unconditional (a store under a condition does not vectorise); without friction
        # t = m = 0 and ξ' = ξ, and _add_block reads none of them
        b[F0 + t] = g0 + t0 if friction else g0
        b[F1 + t] = g1 + t1 if friction else g1
        b[F2 + t] = g2 + t2 if friction else g2
        b[M0 + t], b[M1 + t], b[M2 + t] = m0, m1, m2
        b[AI + t], b[AJ + t] = ai, aj
        b[XO0 + t], b[XO1 + t], b[XO2 + t] = sx, sy, sz


@njit(cache=True, inline="always")
def _add_block(nt, b, bp, xi, f, tq, friction, shift, rot):
    """The block's forces onto f and tq of i and, turned back into j's frame, of j, and ξ' into xi, in
    column (pair) order."""
    for t in range(np.uint64(nt)):
        k, i, j = np.uint64(bp[PK, t]), np.uint64(bp[PI, t]), np.uint64(bp[PJ, t])
        turned = False
        cr, sr = 1.0, 0.0
        if shift is not None:
            code = np.uint64(bp[PCODE, t])
            if code != NO_IMAGE:
                cr, sr = rot[code, 0], rot[code, 1]
                turned = sr != 0.0
        g0, g1, g2 = b[F0 + t], b[F1 + t], b[F2 + t]
        if friction:
            xi[k, 0], xi[k, 1], xi[k, 2] = b[XO0 + t], b[XO1 + t], b[XO2 + t]
            m0, m1, m2 = b[M0 + t], b[M1 + t], b[M2 + t]
            ai, aj = b[AI + t], b[AJ + t]
            tq[i, 0] -= ai * m0
            tq[i, 1] -= ai * m1
            tq[i, 2] -= ai * m2
            if turned:
                m0, m1 = turn_xy(cr, -sr, m0, m1)
            tq[j, 0] -= aj * m0
            tq[j, 1] -= aj * m1
            tq[j, 2] -= aj * m2
        f[i, 0] += g0
        f[i, 1] += g1
        f[i, 2] += g2
        if turned:
            g0, g1 = turn_xy(cr, -sr, g0, g1)
        f[j, 0] -= g0
        f[j, 1] -= g1
        f[j, 2] -= g2
