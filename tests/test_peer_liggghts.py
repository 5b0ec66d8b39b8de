"""The LIGGGHTS peer runner (wetdem/peers/liggghts.py): contact law and liquid bridges.

Skipped when LIGGGHTS (Debian package ``liggghts``) is not installed; each start takes under a second.
"""
import math
import shutil

import numpy as np
import pytest

from wetdem.peers import liggghts as peer

pytestmark = pytest.mark.skipif(shutil.which("liggghts") is None, reason="LIGGGHTS not installed")


def test_restitution_is_absolute_damping(tmp_path):
    """Head-on pair and wall impact: e against the linear spring-dashpot with absolute damping."""
    res = peer.check_damping_convention(workdir=tmp_path)
    m = 2000.0 * 4.0 / 3.0 * math.pi * 1.1e-3 ** 3
    for case, mij in (("pair", m / 2), ("wall", m)):
        beta = 0.002 / (2 * mij)
        e_abs = math.exp(-beta * math.pi / math.sqrt(110.0 / mij - beta ** 2))
        assert res[case]["measured"] == pytest.approx(e_abs, rel=1e-3)      # t_c/500: 0.05 % off


def test_migration_bridge_is_what_liggghts_computes(tmp_path):
    """The migration scene's bridge (cohesion easo/capillary/viscous), read back on two separating spheres.

    The oracle is Soulié's law (wetdem.capillary_laws.soulie, its own test checks it against the paper) with
    what LIGGGHTS 3.8 computes rather than what its documentation page says, three differences measured
    here: the film is surfaceLiquidContent times the solid volume (the page: % of it); the bridge takes
    V_i (1 - sqrt(1 - r_j²/(r_i + r_j)²))/2 of each film (the page: 0.05 (V_i + V_j)); the contact angle
    in the law and the rupture distance is θ_i θ_j / 2 in radians (the page: the mean). The rupture is at
    Lian's distance for that volume and angle."""
    from wetdem.capillary_laws import soulie
    res = peer.check_capillary(workdir=tmp_path)
    liq, r = res["liquid"], res["radius"]
    film = liq["surface_liquid_content"] * 4.0 / 3.0 * math.pi * r ** 3
    assert res["film_volume"] == pytest.approx(film)
    volume = 2 * 0.5 * film * (1.0 - math.sqrt(1.0 - 0.25))
    theta = 0.5 * math.radians(liq["contact_angle_deg"]) ** 2
    gap, force = res["gap"], res["force"]
    expected = np.array([soulie(s, volume, r, r, liq["surface_tension"], theta) for s in gap])
    assert len(gap) > 500 and gap[0] < 1e-6
    assert np.allclose(force, expected, rtol=1e-8, atol=0)
    s_c = (1.0 + 0.5 * theta) * volume ** (1.0 / 3.0)
    assert gap[-1] < s_c <= res["first_gap_without_force"]
    # the documented volume and angle would give another force half way to rupture, and fail the test above
    mid = len(gap) // 2
    documented = soulie(gap[mid], 0.05 * 2 * film, r, r, liq["surface_tension"], math.radians(20.0))
    assert abs(documented / expected[mid] - 1) > 0.1
