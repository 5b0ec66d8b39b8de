"""The YADE peer runner (wetdem/peers/yade.py): contact law and walls.

Skipped when YADE (Debian package ``yade``) is not installed.  Each YADE start costs a second or
two; the whole file runs in about ten seconds.
"""
import math
import shutil

import numpy as np
import pytest

from wetdem.peers import yade as peer

pytestmark = pytest.mark.skipif(shutil.which("yade") is None, reason="YADE not installed")


def test_restitution_and_pair_values(tmp_path):
    """Head-on pair and floor impact: e against the analytic spring-dashpot values."""
    res = peer.check_damping_convention(workdir=tmp_path)
    for case, wall in (("pair", False), ("wall", True)):
        r = res[case]
        # independent oracle: linear spring-dashpot with absolute damping, m_ij = m/2 or m
        m = 2000.0 * 4.0 / 3.0 * math.pi * 1.1e-3 ** 3
        mij = m if wall else m / 2
        beta = 0.002 / (2 * mij)
        e_abs = math.exp(-beta * math.pi / math.sqrt(110.0 / mij - beta ** 2))
        assert r["measured"] == pytest.approx(e_abs, rel=0.01)
        # YADE clips f_n at zero: closer still to that solution (time discretisation t_c/500)
        assert r["measured"] == pytest.approx(r["clipped"], rel=1e-3)
        phys = r["pair_phys"][0]
        assert phys["kn"] == pytest.approx(110.0)
        assert phys["ks"] == pytest.approx(12.0)
        assert phys["cn"] == pytest.approx(0.002)
        assert phys["cs"] == pytest.approx(0.0005)
        assert phys["mu"] == pytest.approx(0.5)
    assert res["pair"]["absolute"] == pytest.approx(0.88077, abs=1e-5)


def test_floor_holds_particles_resting_on_it(tmp_path):
    """A layer resting on the floor from the start (periodic x, y): none falls through.

    Guards the collider set-up: with YADE's default sortAxis the first collision pass misses
    half of such sphere-floor contacts in a periodic cell."""
    r, k, n_side = 1.1e-3, 110.0, 5
    m = 2000.0 * 4.0 / 3.0 * math.pi * r ** 3
    edge = n_side * 2.5 * r
    g = (np.arange(n_side) + 0.5) * 2.5 * r
    x, y = np.meshgrid(g, g)
    z = np.full(x.size, r - m * 9.81 / k)                  # static overlap with the floor
    packing = tmp_path / "layer.npz"
    np.savez(packing, positions=np.column_stack([x.ravel(), y.ravel(), z]),
             radii=np.full(x.size, r), box_lower=np.zeros(3),
             box_upper=np.array([edge, edge, 10 * r]), periodic=np.array([True, True, False]))
    res = peer.run_yade(packing, 2000, warmup=0, workdir=tmp_path / "run")
    assert res["code"] == "yade" and res["n"] == n_side ** 2 and res["steps"] == 2000
    assert res["wall_contacts"] == n_side ** 2 and res["contacts_per_particle"] == 0
    assert res["particle_steps_per_s"] > 0


def test_fixed_bridge_is_the_yade_dialect(tmp_path):
    """The fixed-volume scene's bridge (ViscElCapMat, 20 nl, Willett analytic), read back from YADE on two
    separating spheres: force at every gap and rupture distance against wetdem's yade dialect."""
    from wetdem import capillary
    res = peer.check_capillary(workdir=tmp_path)
    liq, r = res["liquid"], res["radius"]
    gap, force = res["gap"], res["force"]
    s_c = capillary.rupture_distance(liq["bridge_volume"], liq["contact_angle_deg"], r, r, dialect="yade")
    assert len(gap) > 1000 and gap[0] < 1e-6 and gap[-1] > 0.99 * s_c    # the whole bridge, contact to rupture
    expected = capillary.force("willett-analytic", gap, liq["bridge_volume"], r, r, liq["surface_tension"],
                               liq["contact_angle_deg"], dialect="yade")
    assert np.allclose(force, expected, rtol=1e-9, atol=0)
    # the first step without force lies past s_c (willett-15), the last with force before it
    assert gap[-1] < s_c <= res["first_gap_without_force"]
