"""Capillary bridge force laws, rupture distances, overlap rules and dialect conventions.

Every expected value is computed here, independently, from the published formula (the papers
cited in wetdem.capillary_laws), written in plain numpy: nothing is imported from wetdem to build an expectation.
"""
import dataclasses
import math

import numpy as np
import pytest

from wetdem import capillary as cap
from wetdem import capillary_laws as laws
from wetdem import dialects

from scenes import placed_scene

GAMMA = 0.0206          # N/m (the 2015 seed)
R0 = 1.1e-3             # m
MODELS = ["willett-numeric", "willett-analytic", "rabinovich", "lambert", "weigert", "soulie"]
DIALECTS = ["wetdem", "mercurydpm", "yade", "liggghts", "liggghts-manual"]


def law_angle(dialect, theta):
    """The contact angle [rad] a dialect's law sees for θ [rad]: LIGGGHTS 3.8 takes ½ θ_i θ_j (= ½ θ² here)."""
    return 0.5 * theta * theta if dialect == "liggghts" else theta


# ---------------------------------------------------------------------------------------------
# independent evaluations of the published formulas (theta in radians, R the effective radius)
# ---------------------------------------------------------------------------------------------
WILLETT_COEFFS = {   # f_i: rows k = 0, 1, 2(, 3); columns (a, b, c)
    "f1": np.array([[-0.44507, 0.050832, -1.1466], [-0.1119, -0.000411, -0.1490],
                    [-0.012101, -0.0036456, -0.01255], [-0.0005, -0.0003505, -0.00029076]]),
    "f2": np.array([[1.9222, -0.57473, -1.2918], [-0.0668, -0.1201, -0.22574],
                    [-0.0013375, -0.0068988, -0.01137]]),
    "f3": np.array([[1.268, -0.01396, -0.23566], [0.198, 0.092, -0.06418],
                    [0.02232, 0.02238, -0.009853], [0.0008585, 0.001318, -0.00053]]),
    "f4": np.array([[-0.010703, 0.073776, -0.34742], [0.03345, 0.04543, -0.09056],
                    [0.0018574, 0.004456, -0.006257]]),
}


def willett_f(name, V, R, th):
    L = np.log(V / R**3)
    c = WILLETT_COEFFS[name]
    return sum((c[k, 0] + c[k, 1] * th + c[k, 2] * th**2) * L**k for k in range(len(c)))


def ref_willett_numeric(s, V, R, g, th):
    f1, f2, f3, f4 = (willett_f(n, V, R, th) for n in ("f1", "f2", "f3", "f4"))
    sp = s / 2 * np.sqrt(R / V)
    lns = np.log(sp)
    return 2 * np.pi * R * g * np.exp(f1 - f2 * np.exp(f3 * lns + f4 * lns**2))


def ref_willett_analytic(s, V, R, g, th):
    sp = s / 2 * np.sqrt(R / V)
    return 2 * np.pi * R * g * np.cos(th) / (1 + 2.1 * sp + 10 * sp**2)


def ref_mercury_willett(s, V, R, g, th):
    sh = s * np.sqrt(R / V)
    return 2 * np.pi * R * g * np.cos(th) / (1 + (1.05 + 2.5 * sh) * sh)


def _rab_parts(s, V, R):
    H = s
    root = -1 + np.sqrt(1 + 2 * V / (np.pi * R * H**2))
    d_sp = H / 2 * root
    alpha = np.sqrt(H / R * root)
    return H, d_sp, alpha


def ref_rabinovich(s, V, R, g, th):
    H, d_sp, alpha = _rab_parts(s, V, R)
    return (2 * np.pi * R * g * np.cos(th) / (1 + H / (2 * d_sp))
            + 2 * np.pi * R * g * np.sin(alpha) * np.sin(th + alpha))


def ref_lambert(s, V, R, g, th):
    H, d_sp, _ = _rab_parts(s, V, R)
    return 2 * np.pi * R * g * np.cos(th) / (1 + H / (2 * d_sp))


def ref_weigert(s, V, R, g, th):
    a = s
    Ca = 1 + 6 * a / (2 * R)
    Ct = 1 + 1.1 * np.sin(th)
    beta = np.arcsin((V / (0.12 * Ca * Ct * (2 * R) ** 3)) ** 0.25)
    r1 = (2 * R * (1 - np.cos(beta)) + a) / (2 * np.cos(beta + th))
    r2 = R * np.sin(beta) + r1 * (np.sin(beta + th) - 1)
    Pk = g * (1 / r1 - 1 / r2)
    return np.pi / 4 * (2 * R) ** 2 * np.sin(beta) ** 2 * Pk + g * np.pi * 2 * R * np.sin(beta) * np.sin(beta + th)


def ref_soulie(s, V, ra, rb, g, th):
    R2 = np.maximum(ra, rb)
    Vs = V / R2**3
    A = -1.1 * Vs ** (-0.53)
    B = (-0.148 * np.log(Vs) - 0.96) * th**2 - 0.0082 * np.log(Vs) + 0.48
    C = 0.0018 * np.log(Vs) + 0.078
    return np.pi * g * np.sqrt(ra * rb) * (C + np.exp(A * s / R2 + B))


REF = {"willett-numeric": ref_willett_numeric, "willett-analytic": ref_willett_analytic,
       "rabinovich": ref_rabinovich, "lambert": ref_lambert, "weigert": ref_weigert}


def r_harm(ra, rb):
    return 2 * ra * rb / (ra + rb)


def ref_law(model, s, V, ra, rb, g, th, R):
    """Published law with effective radius R (soulie: raw radii ra, rb)."""
    if model == "soulie":
        return ref_soulie(s, V, ra, rb, g, th)
    return REF[model](s, V, R, g, th)


# parameter sets: (V [m^3], theta [deg], r1, r2)
CASES = [(2e-11, 20.0, 1.1e-3, 1.1e-3), (5e-12, 0.0, 1.0e-3, 1.4e-3), (7.42e-11, 10.0, 2.381e-3, 2.381e-3),
         (1e-10, 35.0, 1.5e-3, 0.9e-3), (2e-12, 45.0, 0.8e-3, 1.2e-3)]


# ---------------------------------------------------------------------------------------------
# each law against its formula
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("V,theta_deg,ra,rb", CASES)
def test_law_matches_published_formula(model, V, theta_deg, ra, rb):
    th = np.radians(theta_deg)
    sc = (1 + th / 2) * V ** (1 / 3)
    s = np.array([1e-3, 0.05, 0.2, 0.5, 0.9]) * sc
    got = cap.force(model, s, V, ra, rb, GAMMA, theta_deg, dialect="wetdem")
    want = ref_law(model, s, V, ra, rb, GAMMA, th, r_harm(ra, rb))
    assert np.all(np.isfinite(want)) and np.all(want > 0)
    np.testing.assert_allclose(got, want, rtol=1e-10)


@pytest.mark.parametrize("V,theta_deg,ra,rb", CASES)
def test_willett_analytic_is_the_mercurydpm_form(V, theta_deg, ra, rb):
    th = np.radians(theta_deg)
    R = r_harm(ra, rb)
    s = np.linspace(0, 2 * V ** (1 / 3), 41)
    got = cap.force("willett-analytic", s, V, ra, rb, GAMMA, theta_deg, dialect="mercurydpm")
    np.testing.assert_allclose(got, ref_mercury_willett(s, V, R, GAMMA, th), rtol=1e-12)
    # and the two written forms are one function
    np.testing.assert_allclose(ref_willett_analytic(s, V, R, GAMMA, th),
                               ref_mercury_willett(s, V, R, GAMMA, th), rtol=1e-13)


def test_soulie_yade_variant_uses_harmonic_radius_everywhere():
    V, ra, rb, th = 3e-11, 1.4e-3, 0.9e-3, 25.0
    Rh = r_harm(ra, rb)
    s = np.array([0.0, 1e-5, 5e-5])
    got = cap.force("soulie", s, V, ra, rb, GAMMA, th, dialect="yade")
    np.testing.assert_allclose(got, ref_soulie(s, V, Rh, Rh, GAMMA, np.radians(th)), rtol=1e-12)
    for d in ("liggghts", "liggghts-manual"):
        raw = cap.force("soulie", s, V, ra, rb, GAMMA, th, dialect=d)
        np.testing.assert_allclose(raw, ref_soulie(s, V, ra, rb, GAMMA, law_angle(d, np.radians(th))), rtol=1e-12)


# ---------------------------------------------------------------------------------------------
# limits at s -> 0 and continuity
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("V,theta_deg,ra,rb", CASES)
def test_willett_numeric_contact_limit(V, theta_deg, ra, rb):
    th = np.radians(theta_deg)
    R = r_harm(ra, rb)
    limit = 2 * np.pi * R * GAMMA * np.exp(willett_f("f1", V, R, th))
    assert cap.force("willett-numeric", 0.0, V, ra, rb, GAMMA, theta_deg) == pytest.approx(limit, rel=1e-12)
    assert cap.force("willett-numeric", 1e-9 * R, V, ra, rb, GAMMA, theta_deg) == pytest.approx(limit, rel=1e-6)


@pytest.mark.parametrize("V,theta_deg,ra,rb", CASES)
def test_rabinovich_and_lambert_contact_limits(V, theta_deg, ra, rb):
    th = np.radians(theta_deg)
    R = r_harm(ra, rb)
    f0 = 2 * np.pi * R * GAMMA * np.cos(th)
    # the first (Lambert) term -> 2 pi R gamma cos(theta)
    assert cap.force("lambert", 0.0, V, ra, rb, GAMMA, theta_deg) == pytest.approx(f0, rel=1e-12)
    assert cap.force("lambert", 1e-9 * R, V, ra, rb, GAMMA, theta_deg) == pytest.approx(f0, rel=1e-5)
    # full eq. 19: the filling angle at contact is alpha0 = (2V/(pi R^3))^(1/4), not 0
    a0 = (2 * V / (np.pi * R**3)) ** 0.25
    full0 = f0 + 2 * np.pi * R * GAMMA * np.sin(a0) * np.sin(th + a0)
    assert cap.force("rabinovich", 0.0, V, ra, rb, GAMMA, theta_deg) == pytest.approx(full0, rel=1e-12)
    assert cap.force("rabinovich", 1e-9 * R, V, ra, rb, GAMMA, theta_deg) == pytest.approx(full0, rel=1e-4)


def test_rabinovich_tends_to_2pi_r_gamma_cos_theta_for_small_bridges():
    R, th = 1e-3, np.radians(20.0)
    f0 = 2 * np.pi * R * GAMMA * np.cos(th)
    prev = np.inf
    for vstar in (1e-4, 1e-6, 1e-8, 1e-10):
        rel = cap.force("rabinovich", 0.0, vstar * R**3, R, R, GAMMA, 20.0) / f0 - 1
        assert 0 < rel < prev
        prev = rel
    assert prev < 2e-3


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("V,theta_deg,ra,rb", CASES[:3])
def test_laws_are_continuous_in_gap(model, V, theta_deg, ra, rb):
    sc = (1 + np.radians(theta_deg) / 2) * V ** (1 / 3)
    s = np.linspace(0.0, sc, 2001)           # the life of a bridge: 0 <= s < s_c
    f = cap.force(model, s, V, ra, rb, GAMMA, theta_deg)
    assert np.all(np.isfinite(f)) and np.all(f > 0)
    assert np.max(np.abs(np.diff(f))) < 5e-3 * f[0]
    assert np.all(np.diff(f) <= 1e-12 * f[0])          # attraction weakens with the gap
    # across contact (wetdem holds the law's s = 0 value while overlapping)
    fm = cap.force(model, [-1e-7, -1e-12, 0.0, 1e-12], V, ra, rb, GAMMA, theta_deg)
    np.testing.assert_allclose(fm, f[0], rtol=1e-6)


# ---------------------------------------------------------------------------------------------
# overlap rules and radius conventions per dialect
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("model", MODELS)
def test_overlap_rule_per_dialect(model):
    V, ra, rb, thd = 2e-11, 1.2e-3, 0.9e-3, 20.0
    th = np.radians(thd)
    overl = np.array([-1e-6, -1e-5, -1e-4])
    radius = {"wetdem": r_harm(ra, rb), "mercurydpm": r_harm(ra, rb), "yade": r_harm(ra, rb),
              "liggghts": np.sqrt(ra * rb), "liggghts-manual": np.sqrt(ra * rb)}
    for d in DIALECTS:
        got = cap.force(model, overl, V, ra, rb, GAMMA, thd, dialect=d)
        R = radius[d]
        if d in ("wetdem", "liggghts", "liggghts-manual"):          # the law held at its s = 0 value
            at0 = cap.force(model, 0.0, V, ra, rb, GAMMA, thd, dialect=d)
            np.testing.assert_allclose(got, at0, rtol=1e-14)
            if model not in ("willett-numeric", "soulie"):
                tiny = ref_law(model, 1e-12 * R, V, ra, rb, GAMMA, law_angle(d, th), R)
                np.testing.assert_allclose(got, tiny, rtol=1e-4)
        elif d == "mercurydpm":                  # constant 2 pi R gamma cos(theta)
            np.testing.assert_allclose(got, 2 * np.pi * R * GAMMA * np.cos(th), rtol=1e-14)
        else:                                     # yade: none
            assert np.all(got == 0.0)


def test_wall_radius_conventions():
    r, V, thd = 1.1e-3, 2e-11, 20.0
    th = np.radians(thd)
    s = np.array([0.0, 1e-5, 1e-4])
    # mercurydpm / wetdem: R = 2r (Derjaguin), yade and liggghts: R = r
    for d, R in (("wetdem", 2 * r), ("mercurydpm", 2 * r), ("yade", r), ("liggghts", r), ("liggghts-manual", r)):
        got = cap.force("willett-analytic", s, V, r, np.inf, GAMMA, thd, dialect=d)
        np.testing.assert_allclose(got, ref_willett_analytic(s, V, R, GAMMA, law_angle(d, th)), rtol=1e-12)
        # a wall on either side
        got2 = cap.force("willett-analytic", s, V, np.inf, r, GAMMA, thd, dialect=d)
        np.testing.assert_allclose(got2, got, rtol=1e-14)
    # mercurydpm overlap against a wall: constant 2 pi (2r) gamma cos(theta)
    assert cap.force("willett-analytic", -1e-5, V, r, np.inf, GAMMA, thd, dialect="mercurydpm") == \
        pytest.approx(2 * np.pi * 2 * r * GAMMA * np.cos(th), rel=1e-14)
    # soulie at a wall: equal spheres of the convention's radius
    for d, R in (("wetdem", 2 * r), ("liggghts", r), ("yade", r)):
        got = cap.force("soulie", s, V, r, np.inf, GAMMA, thd, dialect=d)
        np.testing.assert_allclose(got, ref_soulie(s, V, R, R, GAMMA, law_angle(d, th)), rtol=1e-12)


def test_effective_radius_kernel():
    ra, rb = 1.0e-3, 1.5e-3
    h, w, g = (laws.RADIUS_CONVENTIONS[k] for k in ("harmonic", "harmonic-wall-r", "geometric"))
    assert laws.effective_radius(ra, rb, h) == pytest.approx(2 * ra * rb / (ra + rb), rel=1e-15)
    assert laws.effective_radius(ra, rb, w) == pytest.approx(2 * ra * rb / (ra + rb), rel=1e-15)
    assert laws.effective_radius(ra, rb, g) == pytest.approx(math.sqrt(ra * rb), rel=1e-15)
    assert laws.effective_radius(ra, math.inf, h) == 2 * ra
    assert laws.effective_radius(ra, math.inf, w) == ra
    assert laws.effective_radius(ra, math.inf, g) == ra
    assert laws.effective_radius(math.inf, ra, h) == 2 * ra
    assert laws.effective_radius(ra, ra, h) == pytest.approx(ra, rel=1e-15)


def test_volume_zero_or_negative_gives_no_force():
    for m in MODELS + ["none"]:
        for d in DIALECTS:
            f = cap.force(m, [-1e-5, 0.0, 1e-5], [0.0, -1e-12, 0.0], 1e-3, 1e-3, GAMMA, 20.0, dialect=d)
            assert np.all(f == 0.0)
    assert np.all(cap.force("none", [-1e-5, 0, 1e-5], 2e-11, 1e-3, 1e-3, GAMMA, 20.0) == 0.0)


# ---------------------------------------------------------------------------------------------
# kernels used by the engine
# ---------------------------------------------------------------------------------------------
def test_registries():
    assert laws.MODEL_IDS == {"none": 0, "willett-numeric": 1, "willett-analytic": 2, "rabinovich": 3,
                             "lambert": 4, "weigert": 5, "soulie": 6}
    assert laws.RUPTURE_IDS == {"lian": 0, "willett-15": 1}
    assert laws.RADIUS_CONVENTIONS == {"harmonic": 0, "harmonic-wall-r": 1, "geometric": 2}
    assert laws.OVERLAP_MODES == {"hold-law": 0, "constant": 1, "none": 2}


@pytest.mark.parametrize("model", MODELS)
def test_engine_bridge_force_agrees_with_the_law(model):
    """The engine's shortcut for touching bridges (C R where the overlap rule makes the force independent
    of V) gives the law's value for every dialect, overlap rule, volume and gap, walls included (the
    pair loop's own use of C is checked by test_pair_loop_applies_the_law)."""
    from wetdem.bridge_law import bridge_force, bridge_law, touching_bridge_force
    from wetdem.liquid import CONTACT_COEFF, CONVENTION, GAMMA as L_GAMMA, MODEL, N_LINT, N_LPAR, OVERLAP, \
        SOULIE_EFFECTIVE, THETA
    th = math.radians(15.0)
    shortcut = 0
    for d in DIALECTS:
        dl = dialects.get_dialect(d)
        for overlap in range(3):
            lpar, lint = np.zeros(N_LPAR), np.zeros(N_LINT, np.int64)
            lint[MODEL], lint[OVERLAP], lint[CONVENTION] = laws.MODEL_IDS[model], overlap, dl.radius_convention_id
            lint[SOULIE_EFFECTIVE] = int(dl.soulie_effective_radius)
            lpar[L_GAMMA], lpar[THETA] = GAMMA, th
            lpar[CONTACT_COEFF] = laws.contact_force_coefficient(lint[MODEL], overlap, GAMMA, th)
            shortcut += lpar[CONTACT_COEFF] > 0
            law = bridge_law(lpar, lint)
            for ra, rb in ((1.3e-3, 0.9e-3), (1.1e-3, math.inf)):
                R = laws.effective_radius(ra, rb, dl.radius_convention_id)
                a, b = (R, R) if dl.soulie_effective_radius else (ra, rb)
                for V in (1e-12, 3e-11, 2e-10):
                    for s in (-2e-5, -1e-9, 0.0, 3e-6):
                        expected = laws.capillary_force(lint[MODEL], overlap, s, V, R, a, b, GAMMA, th)
                        engine = touching_bridge_force if s < 0.0 else bridge_force   # as the wall loop
                        assert engine(ra, rb, s, V, law) == pytest.approx(expected, rel=1e-13, abs=0)
    assert shortcut > 0 or model not in ("willett-analytic", "lambert")


@pytest.mark.parametrize("model", MODELS)
def test_pair_loop_applies_the_law(model):
    """The force pass puts the law's bridge force on a bridged pair, touching (its C R shortcut or the
    law out of line, by overlap rule) and stretched (the law out of line), for every dialect: the force
    on particle 0 with the bridge less the force without it is the public law at that gap, and the
    pair's forces cancel."""
    import wetdem
    V, ra, rb, thd = 2e-11, 1.2e-3, 0.9e-3, 20.0
    stretched = 0.4 * (1 + math.radians(thd) / 2) * V ** (1 / 3)     # 0.4 s_c (Lian)
    for d in DIALECTS:
        sims = {}
        for liquid in ({"mode": "none"}, {"mode": "fixed", "bridge_volume": V, "model": model, "dialect": d,
                                          "contact_angle_deg": thd, "surface_tension": GAMMA}):
            scene = placed_scene([[0, 0, 0], [ra + rb - 1e-7, 0, 0]], [ra, rb], material={"friction": 0.0},
                                 liquid=liquid)
            sims[liquid["mode"]] = sim = wetdem.Simulation(scene)
            sim.advance(1)                     # first contact: the bridge forms
        assert sims["fixed"].n_bridges() == 1
        for gap in (-3e-6, stretched):
            force = {}
            for mode, sim in sims.items():
                sim.particles.velocities = np.zeros((2, 3))
                sim.particles.positions = np.array([[0, 0, 0], [ra + rb + gap, 0, 0]])   # forces at this gap
                force[mode] = sim.particles.forces
            expected = cap.force(model, gap, V, ra, rb, GAMMA, thd, dialect=d)
            pull = force["fixed"][0, 0] - force["none"][0, 0]
            assert pull == pytest.approx(expected, rel=1e-12, abs=1e-18), (d, gap)
            np.testing.assert_array_equal(force["fixed"][1], -force["fixed"][0])
        assert sims["fixed"].n_bridges() == 1


@pytest.mark.parametrize("model", MODELS)
def test_kernels_agree_with_public_function(model):
    mid = laws.MODEL_IDS[model]
    V, ra, rb, thd = 3e-11, 1.3e-3, 0.9e-3, 15.0
    for d in DIALECTS:
        th = law_angle(d, math.radians(thd))
        dl = dialects.get_dialect(d)
        R = laws.effective_radius(ra, rb, dl.radius_convention_id)
        a, b = (R, R) if dl.soulie_effective_radius else (ra, rb)
        for s in (-2e-5, 0.0, 3e-6, 4e-5):
            k = laws.capillary_force(mid, dl.overlap_mode_id, s, V, R, a, b, GAMMA, th)
            assert k == cap.force(model, s, V, ra, rb, GAMMA, thd, dialect=d)
            if s >= 0:
                assert k == laws.bridge_force(mid, s, V, R, a, b, GAMMA, th)


# ---------------------------------------------------------------------------------------------
# rupture distances
# ---------------------------------------------------------------------------------------------
def test_rupture_distance_lian():
    V = np.array([1e-12, 2e-11, 2e-10])
    for thd in (0.0, 20.0, 45.0):
        th = np.radians(thd)
        np.testing.assert_allclose(cap.rupture_distance(V, thd), (1 + th / 2) * np.cbrt(V), rtol=1e-14)
        np.testing.assert_allclose(cap.rupture_distance(V, thd, criterion="lian"),
                                   (1 + th / 2) * np.cbrt(V), rtol=1e-14)
    assert laws.rupture_gap(laws.RUPTURE_IDS["lian"], 2e-11, math.radians(20), 1e-3) == \
        pytest.approx((1 + math.radians(20) / 2) * 2e-11 ** (1 / 3), rel=1e-14)


def test_rupture_distance_willett15():
    V, ra, rb, thd = 2e-11, 1.0e-3, 1.6e-3, 20.0
    th = np.radians(thd)
    R = r_harm(ra, rb)
    want = (1 + th / 2) * (np.cbrt(V) + 0.1 * np.cbrt(V) ** 2 / R)
    assert cap.rupture_distance(V, thd, ra, rb, criterion="willett-15") == pytest.approx(want, rel=1e-14)
    assert laws.rupture_gap(laws.RUPTURE_IDS["willett-15"], V, th, R) == pytest.approx(want, rel=1e-14)
    # yade dialect: willett-15 by default, wall R = r
    assert cap.rupture_distance(V, thd, ra, rb, dialect="yade") == pytest.approx(want, rel=1e-14)
    wall = (1 + th / 2) * (np.cbrt(V) + 0.1 * np.cbrt(V) ** 2 / ra)
    assert cap.rupture_distance(V, thd, ra, np.inf, dialect="yade") == pytest.approx(wall, rel=1e-14)
    with pytest.raises(ValueError, match="radius1 and radius2"):
        cap.rupture_distance(V, thd, criterion="willett-15")
    with pytest.raises(ValueError, match="radius1 and radius2"):
        cap.rupture_distance(V, thd, ra, criterion="willett-15")


def test_rupture_distance_liggghts_cap():
    thd = 20.0
    th = np.radians(thd)
    ra, rb = 1e-4, 1e-4                      # small grains: the 0.1 (r1 + r2) cap bites
    V = np.array([1e-16, 1e-13])
    for d in ("liggghts", "liggghts-manual"):
        lian = (1 + law_angle(d, th) / 2) * np.cbrt(V)
        got = cap.rupture_distance(V, thd, ra, rb, dialect=d)
        np.testing.assert_allclose(got, np.minimum(lian, 0.1 * (ra + rb)), rtol=1e-14)
        assert got[1] == pytest.approx(0.1 * (ra + rb)) and got[0] == pytest.approx(lian[0])
        with pytest.raises(ValueError):
            cap.rupture_distance(V, thd, dialect=d)
    lian = (1 + th / 2) * np.cbrt(V)
    assert laws.rupture_gap_capped(0, 1e-13, th, 1e-4, ra, rb, 0.1) == pytest.approx(0.1 * (ra + rb))
    assert laws.rupture_gap_capped(0, 1e-13, th, 1e-4, ra, rb, 0.0) == pytest.approx(lian[1])


def test_rupture_zero_volume():
    assert cap.rupture_distance(0.0, 20.0) == 0.0
    assert cap.rupture_distance(-1.0, 20.0, 1e-3, 1e-3, criterion="willett-15") == 0.0


# ---------------------------------------------------------------------------------------------
# vectorisation and names
# ---------------------------------------------------------------------------------------------
def test_broadcasting_and_scalars():
    s = np.linspace(0, 1e-4, 4)                      # (4,)
    V = np.array([[5e-12], [2e-11], [8e-11]])        # (3, 1)
    f = cap.force("willett-numeric", s, V, 1.1e-3, 1.1e-3, GAMMA, 20.0)
    assert f.shape == (3, 4)
    for i in range(3):
        for j in range(4):
            assert f[i, j] == cap.force("willett-numeric", s[j], V[i, 0], 1.1e-3, 1.1e-3, GAMMA, 20.0)
    one = cap.force("rabinovich", 1e-5, 2e-11, 1e-3, 1e-3, GAMMA, 20.0)
    assert isinstance(one, float)
    th = np.array([0.0, 10.0, 20.0, 40.0])
    r2 = np.array([1e-3, np.inf, 2e-3, 1e-3])
    f = cap.force("lambert", 1e-5, 2e-11, 1e-3, r2, GAMMA, th, dialect="mercurydpm")
    R = np.array([1e-3, 2e-3, 2e-3 * 2e-3 / 3e-3, 1e-3])   # R_h; wall: 2r
    np.testing.assert_allclose(f, ref_lambert(1e-5, 2e-11, R, GAMMA, np.radians(th)), rtol=1e-12)
    sc = cap.rupture_distance(np.array([1e-11, 2e-11]), np.array([[0.0], [30.0]]))
    assert sc.shape == (2, 2)
    assert isinstance(cap.rupture_distance(1e-11, 20.0), float)
    # lists are accepted
    assert cap.force("soulie", [0.0, 1e-5], [2e-11, 2e-11], 1e-3, 1e-3, GAMMA, 20.0).shape == (2,)


def test_bad_names_raise_value_error():
    with pytest.raises(ValueError, match=r"'willet'.*'willett-numeric'"):
        cap.force("willet", 0.0, 2e-11, 1e-3, 1e-3, GAMMA, 20.0)
    with pytest.raises(ValueError, match=r"'lammps'.*'wetdem'.*'liggghts'"):
        cap.force("willett-analytic", 0.0, 2e-11, 1e-3, 1e-3, GAMMA, 20.0, dialect="lammps")
    with pytest.raises(ValueError, match=r"'willett15'.*'lian'.*'willett-15'"):
        cap.rupture_distance(2e-11, 20.0, 1e-3, 1e-3, criterion="willett15")
    with pytest.raises(ValueError, match=r"'Yade'.*'yade'"):
        dialects.get_dialect("Yade")
    with pytest.raises(ValueError, match="radius convention"):
        dataclasses.replace(dialects.get_dialect("wetdem"), radius_convention="arithmetic")
    with pytest.raises(ValueError, match="overlap mode"):
        dataclasses.replace(dialects.get_dialect("wetdem"), overlap_mode="hold")
    with pytest.raises(ValueError):
        cap.validity_warnings("lian", 2e-11, 1e-3, 20.0)


# ---------------------------------------------------------------------------------------------
# validity ranges
# ---------------------------------------------------------------------------------------------
def test_validity_warnings():
    R = 1e-3
    assert cap.validity_warnings("willett-numeric", 0.01 * R**3, R, 20.0) == []
    w = cap.validity_warnings("willett-numeric", 0.2 * R**3, R, 20.0)
    assert len(w) == 1 and "V/R^3" in w[0] and "0.1" in w[0]
    w = cap.validity_warnings("willett-numeric", 0.01 * R**3, R, 60.0)
    assert len(w) == 1 and "50" in w[0]
    assert len(cap.validity_warnings("willett-numeric", 0.5 * R**3, R, 55.0)) == 2
    assert any("f4" in m for m in cap.validity_warnings("willett-numeric", 1e-10 * R**3, R, 0.0))
    assert cap.validity_warnings("weigert", 0.01 * R**3, R, 20.0) == []
    assert any("beta + theta" in m for m in cap.validity_warnings("weigert", 0.5 * R**3, R, 55.0))
    assert any("(wetdem threshold)" in m for m in cap.validity_warnings("soulie", 0.3 * R**3, R, 10.0))
    assert cap.validity_warnings("willett-analytic", np.array([1e-3, 0.5]) * R**3, R, 20.0) != []
    assert cap.validity_warnings("none", 1.0, R, 80.0) == []
    for m in MODELS:
        law = laws.LAWS[m]
        assert law.reference and law.validity.note and isinstance(law.validity.published, bool)


# ---------------------------------------------------------------------------------------------
# dialect presets
# ---------------------------------------------------------------------------------------------
def test_dialect_presets():
    assert set(dialects.DIALECTS) == set(DIALECTS)
    w, m, y, l, lm = (dialects.get_dialect(n) for n in DIALECTS)
    assert (w.radius_convention, w.overlap_mode, w.rupture_criterion, w.normal_tension) == \
        ("harmonic", "hold-law", "lian", True)
    assert (m.radius_convention, m.overlap_mode, m.rupture_criterion, m.formation_rule,
            m.formation_order, m.rupture_rule, m.rupture_bridge_fraction) == \
        ("harmonic", "constant", "lian", "whole-film", "sequential", "to-bridges", 1.0)
    assert (y.radius_convention, y.overlap_mode, y.rupture_criterion, y.normal_tension,
            y.rupture_rule, y.soulie_effective_radius) == \
        ("harmonic-wall-r", "none", "willett-15", False, "fill-deficits", True)
    assert y.max_bridge_volume(1e-3, 2e-3, default=5.0) == pytest.approx(0.03 * 1e-9)
    assert w.max_bridge_volume(1e-3, 2e-3, default=5.0) == 5.0
    assert y.event_order == "rupture-first" and w.event_order == m.event_order == l.event_order == "form-first"
    assert (l.radius_convention, l.overlap_mode, l.rupture_cap_ratio, l.formation_rule, l.rupture_rule,
            l.contact_angle_rule, l.force_at_formation) == \
        ("geometric", "hold-law", 0.1, "cap-share", "proportional-exchange", "half-product", True)
    assert (lm.radius_convention, lm.overlap_mode, lm.rupture_cap_ratio, lm.formation_rule, lm.bridge_volume_fraction,
            lm.contact_angle_rule, lm.force_at_formation) == \
        ("geometric", "hold-law", 0.1, "film-fraction", 0.05, "as-given", False)
    with pytest.raises(dataclasses.FrozenInstanceError):
        w.overlap_mode = "none"
    for d in (w, m, y, l, lm):
        assert d.source and dialects.get_dialect(d) is d
        assert set(d.as_dict()) == {f.name for f in dataclasses.fields(d)}
    with pytest.raises(ValueError, match="overlap mode"):
        dataclasses.replace(w, overlap_mode="sometimes")
    with pytest.raises(ValueError, match="rupture rule"):
        dataclasses.replace(w, rupture_rule="evaporate")
    # a Dialect instance is accepted where a name is
    custom = dataclasses.replace(w, name="custom", overlap_mode="none")
    assert cap.force("lambert", -1e-5, 2e-11, 1e-3, 1e-3, GAMMA, 20.0, dialect=custom) == 0.0


def test_docs_list_every_registered_law_rupture_and_dialect():
    """docs/liquid.md describes every row of the tables (a paragraph per law, a validity row, a rupture
    row, a dialect bullet), and nothing that is not registered: the docs' lists follow the tables."""
    import os
    import re
    text = open(os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "docs",
                             "liquid.md"), encoding="utf-8").read()
    laws_section = text[text.index("### The laws"):text.index("### Validity ranges")]
    validity_section = text[text.index("### Validity ranges"):text.index("### Radius conventions")]
    described = set(re.findall(r"^\*\*([a-z-]+)\.\*\*", laws_section, re.M))
    assert described == set(laws.LAWS) - {"none"}
    assert set(re.findall(r"^\| ([a-z-]+) \|", validity_section, re.M)) - {"law"} == set(laws.LAWS) - {"none"}
    ruptures = text[text.index("### Rupture criteria"):text.index("### Dialects")]
    assert set(re.findall(r"^\| `([a-z0-9-]+)`", ruptures, re.M)) == set(laws.RUPTURES)
    dialect_section = text[text.index("### Dialects"):text.index("### For engine developers")]
    assert set(re.findall(r"^- \*\*([a-z-]+)\*\*:", dialect_section, re.M)) == set(dialects.DIALECTS)
