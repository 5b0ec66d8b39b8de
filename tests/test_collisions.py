"""Binary and oblique collisions against the analytic spring-dashpot solution, rigid-body impulse
theory and an independent ODE oracle (docs/model.md; Chung & Ooi, Granular Matter 13 (2011) 643,
tests 3-5).

Every expected value is derived here from the equations of motion, never taken from a wetdem run, and
the only wetdem functions used are the Simulation interface (and, once, the two formulas of
``wetdem.species`` that are themselves checked against the derivation below).

Linear spring-dashpot, overlap δ, reduced mass m_ij (m/2 for two equal spheres, m for a sphere on a
wall), f_n = k δ + γ dδ/dt:
    m_ij δ'' + γ δ' + k δ = 0,  δ(0) = 0,  δ'(0) = v0
    ⇒ δ(t) = (v0/ω) e^{−βt} sin ωt,   β = γ/(2 m_ij),   ω = sqrt(k/m_ij − β²)
    δ'(t) = v0 e^{−βt} (cos ωt − (β/ω) sin ωt).
The overlap returns to zero at t_c = π/ω, where δ'(t_c) = −v0 e^{−β t_c}: e = exp(−β t_c).

Numerical error expected of velocity Verlet with a dashpot evaluated at the half-step velocity and a
contact that starts and ends inside a step: O(β dt) from the dashpot (the force jumps to γ v0 at first
touch), O((ω dt)²) from the kinks of the force at touch and release. The tolerances below are
tol_e = 2 β dt + (ω dt)², which for the seed pair at dt = t_c/50 is 9e-3 (below the 1e-2 that docs/model.md promises).
"""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import wetdem
from wetdem.species import contact_time, restitution

from scenes import placed_scene

# seed material (docs/model.md), μ = 0.5
R = 0.0011
RHO = 2000.0
KN, KT, GN, GT, MU = 110.0, 12.0, 0.002, 0.0005, 0.5
MASS = RHO * 4.0 / 3.0 * math.pi * R**3
INERTIA = 0.4 * MASS * R**2


# ---------------------------------------------------------------------------------------------
# analytic spring-dashpot results (derivation in the module docstring)
# ---------------------------------------------------------------------------------------------
def beta_omega(k, g, mij):
    beta = g / (2.0 * mij)
    return beta, math.sqrt(k / mij - beta**2)


def t_contact(k, g, mij):
    return math.pi / beta_omega(k, g, mij)[1]


def e_tension(k, g, mij):
    beta, omega = beta_omega(k, g, mij)
    return math.exp(-beta * math.pi / omega)


def t_force_zero(k, g, mij):
    """Time t* at which f_n = k δ + γ δ' first vanishes (while the overlap still is > 0).

    k δ + γ δ' = v0 e^{−βt} [ (k − γβ)/ω sin ωt + γ cos ωt ] = 0  ⇒  tan ωt* = −γω/(k − γβ),
    the root in (π/2, π): ωt* = π − atan2(γω, k − γβ)."""
    beta, omega = beta_omega(k, g, mij)
    return (math.pi - math.atan2(g * omega, k - g * beta)) / omega


def e_clipped(k, g, mij):
    """Restitution when f_n is clipped at 0 (YADE; contact.normal_tension = false).

    Until t* the force is the unclipped one; at t* it reaches zero with δ > 0 and δ' < 0, and from
    then on k δ + γ δ' only decreases (δ falls, δ' is constant without force), so the force stays
    clipped at zero and the particles leave with δ'(t*): e = e^{−βt*} |cos ωt* − (β/ω) sin ωt*|."""
    beta, omega = beta_omega(k, g, mij)
    ts = t_force_zero(k, g, mij)
    return math.exp(-beta * ts) * abs(math.cos(omega * ts) - beta / omega * math.sin(omega * ts))


def e_clipped_ode(k, g, mij):
    """Independent check of ``e_clipped``: integrate m δ'' = −max(kδ + γδ', 0) numerically."""
    v0 = 1.0

    def rhs(t, y):
        return [y[1], -max(k * y[0] + g * y[1], 0.0) / mij]

    def force_zero(t, y):
        return k * y[0] + g * y[1]
    force_zero.terminal, force_zero.direction = True, -1

    def separated(t, y):
        return y[0]
    separated.terminal, separated.direction = True, -1
    sol = solve_ivp(rhs, (0.0, 3 * t_contact(k, g, mij)), [0.0, v0], method="DOP853", rtol=1e-12,
                    atol=1e-15, events=[force_zero, separated])
    assert sol.status == 1
    return -sol.y[1, -1] / v0


def tol_e(k, g, mij, dt):
    beta, omega = beta_omega(k, g, mij)
    return 2.0 * beta * dt + (omega * dt) ** 2


# ---------------------------------------------------------------------------------------------
# scenes
# ---------------------------------------------------------------------------------------------
def material(**changes):
    mat = {"density": RHO, "stiffness_normal": KN, "stiffness_tangential": KT, "damping_normal": GN,
           "damping_tangential": GT, "friction": MU}
    mat.update(changes)
    return mat


def base_scene(positions, velocities, dt="auto", steps_per_contact=50, tension=True, walls=(), **mat):
    n = len(positions)
    timing = {"dt": dt, "steps_per_contact": steps_per_contact} if dt == "auto" else {"dt": dt}
    return placed_scene(positions, [R] * n, velocities, np.zeros((n, 3)), material=material(**mat),
                        contact={"tangential": "auto", "normal_tension": tension}, geometry={"kind": "none"},
                        walls=list(walls), **timing)


WALL = {"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}
PHASES = (0.125, 0.375, 0.625, 0.875)   # where inside a step the first touch happens


def step_through_contact(sim, count, max_steps=100_000):
    """Advance one step at a time until a contact has come and gone; returns the number of steps at
    whose end the pair was in contact."""
    inside = 0
    for _ in range(max_steps):
        sim.advance(1)
        if count(sim):
            inside += 1
        elif inside:
            return inside
    raise AssertionError("the collision did not end")


def pair_collision(v=0.05, phase=0.5, steps_per_contact=50, tension=True, gn=GN):
    """Head-on collision of two equal spheres, approach speed 2v; the first touch happens ``phase``
    of a step after the 10th step. Returns (restitution, contact steps, dt)."""
    mij = MASS / 2.0
    dt = t_contact(KN, gn, mij) / steps_per_contact
    gap = 2.0 * v * (10.0 + phase) * dt
    sim = wetdem.Simulation(base_scene([[0, 0, 0], [2 * R + gap, 0, 0]], [[v, 0, 0], [-v, 0, 0]],
                                       steps_per_contact=steps_per_contact, tension=tension,
                                       damping_normal=gn))
    assert sim.dt == pytest.approx(dt, rel=1e-12)
    n = step_through_contact(sim, lambda s: s.n_contacts())
    vel = sim.particles.velocities
    assert np.abs(vel[:, 1:]).max() == 0.0
    assert vel[0, 0] == pytest.approx(-vel[1, 0], rel=1e-12)       # momentum
    return (vel[1, 0] - vel[0, 0]) / (2.0 * v), n, sim.dt


def wall_collision(v=0.05, phase=0.5, steps_per_contact=50, tension=True, gn=GN):
    """A sphere falling (without gravity) at speed v onto a plane wall; dt = t_c(wall)/steps."""
    dt = t_contact(KN, gn, MASS) / steps_per_contact
    gap = v * (10.0 + phase) * dt
    sim = wetdem.Simulation(base_scene([[0, 0, R + gap]], [[0, 0, -v]], dt=dt, tension=tension,
                                       walls=[WALL], damping_normal=gn))
    n = step_through_contact(sim, lambda s: s.n_wall_contacts())
    vel = sim.particles.velocities
    assert np.abs(vel[0, :2]).max() == 0.0
    assert np.abs(sim.particles.angular_velocities).max() == 0.0
    return vel[0, 2] / v, n, sim.dt


COLLIDE = {"pair": (pair_collision, MASS / 2.0), "wall": (wall_collision, MASS)}


# ---------------------------------------------------------------------------------------------
# normal collisions
# ---------------------------------------------------------------------------------------------
def test_species_formulas_and_auto_dt():
    for mij in (MASS / 2.0, MASS):
        assert contact_time(KN, GN, mij) == pytest.approx(t_contact(KN, GN, mij), rel=1e-12)
        assert restitution(KN, GN, mij) == pytest.approx(e_tension(KN, GN, mij), rel=1e-12)
    # undamped limit: half a period of sqrt(k/m_ij)
    assert contact_time(KN, 0.0, MASS) == pytest.approx(math.pi * math.sqrt(MASS / KN), rel=1e-12)
    sim = wetdem.Simulation(base_scene([[0, 0, 0], [0.01, 0, 0]], [[0, 0, 0], [0, 0, 0]]))
    assert sim.contact_time == pytest.approx(t_contact(KN, GN, MASS / 2.0), rel=1e-12)
    assert sim.dt == pytest.approx(sim.contact_time / 50.0, rel=1e-12)


@pytest.mark.parametrize("kind", ["pair", "wall"])
def test_normal_collision_default_dt(kind):
    """Restitution and contact duration at dt = t_c/50 against e = exp(−β t_c), t_c = π/ω."""
    collide, mij = COLLIDE[kind]
    tc, e = t_contact(KN, GN, mij), e_tension(KN, GN, mij)
    for phase in PHASES:
        e_sim, n, dt = collide(phase=phase)
        assert dt == pytest.approx(tc / 50.0, rel=1e-12)
        assert abs(e_sim - e) / e < tol_e(KN, GN, mij, dt), (phase, e_sim, e)
        # the contact flag is up at the end of n steps; the true contact covers t_c: n dt = t_c ± 2 dt
        assert abs(n * dt - tc) <= 2.0 * dt, (phase, n, tc / dt)


@pytest.mark.parametrize("kind", ["pair", "wall"])
def test_restitution_error_first_order_in_dt(kind):
    """|e_sim − e| (averaged over where in a step the first touch happens, which otherwise makes the
    O(dt) coefficient jump from one dt to the next) falls at least linearly with dt."""
    collide, mij = COLLIDE[kind]
    e = e_tension(KN, GN, mij)
    steps = np.array([20, 50, 100, 200])
    err = []
    for s in steps:
        err.append(abs(np.mean([collide(phase=p, steps_per_contact=int(s))[0] for p in PHASES]) - e) / e)
    slope = -np.polyfit(np.log(steps), np.log(err), 1)[0]
    assert slope >= 0.9, (err, slope)
    assert err[-1] < err[0] / 5.0, err


@pytest.mark.parametrize("v", [0.01, 0.1, 0.5])
def test_chung_ooi_3_normal_impact_on_wall(v):
    """Chung & Ooi test 3: normal impact of a sphere on a flat wall; the linear model's e is the same
    at every impact speed (at 0.5 m/s the overlap reaches 14% of r, with neighbour rebuilds during
    the contact)."""
    e = e_tension(KN, GN, MASS)
    dt = t_contact(KN, GN, MASS) / 50.0
    e_sim, n, _ = wall_collision(v=v)
    assert abs(e_sim - e) / e < tol_e(KN, GN, MASS, dt), (v, e_sim, e)


def test_clipped_dashpot_closed_form_matches_ode():
    for g, mij in ((GN, MASS / 2.0), (GN, MASS), (0.02, MASS / 2.0), (0.03, MASS / 2.0), (0.01, MASS)):
        assert e_clipped(KN, g, mij) == pytest.approx(e_clipped_ode(KN, g, mij), rel=1e-8)
        assert e_clipped(KN, g, mij) > e_tension(KN, g, mij)


@pytest.mark.parametrize("kind,gn", [("pair", GN), ("pair", 0.02), ("wall", 0.01)])
def test_normal_tension_false_gives_clipped_restitution(kind, gn):
    """normal_tension = false: e of the clipped dashpot. At the seed damping the two conventions
    differ by only 0.3% for a pair (0.16% on a wall, too close to resolve: a more damped wall case
    instead), so this runs at dt = t_c/200, where the tolerance is well below the gap."""
    collide, mij = COLLIDE[kind]
    steps = 200
    dt = t_contact(KN, gn, mij) / steps
    tol = tol_e(KN, gn, mij, dt)
    e_c, e_t = e_clipped(KN, gn, mij), e_tension(KN, gn, mij)
    assert abs(e_c - e_t) / e_c > 2.0 * tol          # the test can tell the two apart
    e_sim = np.mean([collide(phase=p, steps_per_contact=steps, tension=False, gn=gn)[0] for p in PHASES])
    assert abs(e_sim - e_c) / e_c < tol, (e_sim, e_c, e_t)
    e_sim_t = np.mean([collide(phase=p, steps_per_contact=steps, tension=True, gn=gn)[0] for p in PHASES])
    assert abs(e_sim_t - e_t) / e_t < tol, (e_sim_t, e_t)


# ---------------------------------------------------------------------------------------------
# oblique impacts on a wall: the independent ODE oracle
# ---------------------------------------------------------------------------------------------
def oblique_oracle(vn0, vt0, kn=KN, gn=GN, kt=KT, gt=GT, mu=MU, m=MASS, r=R, tension=True):
    """Planar oblique impact of a solid sphere on a flat wall, integrated with scipy.

    Unknowns: overlap δ, w = dδ/dt, tangential velocity v of the centre, spin ω (about the axis that
    the impact rolls the sphere around), tangential spring ξ. Contact point on the wall surface, so the
    lever arm is a = r − δ and the contact-point slip velocity u = v − a ω.
        m w' = −f_n,  f_n = k_n δ + γ_n w (may pull: the engine's default)
        m v' = f_t,   I ω' = −a f_t
        stick: f_t = −k_t ξ − γ_t u, ξ' = u, while |f_t| ≤ μ|f_n|
        slip:  f_t = σ μ|f_n|, the spring held on the Coulomb cone, ξ = −(f_t + γ_t u)/k_t.
    The continuous limit of the Cundall–Strack reset: a slip phase goes on while the trial force
    would outgrow the cone, −σ (k_t u + γ_t u') > d(μ|f_n|)/dt; at a switch (and at the zero of f_n,
    where |f_n| has a kink) the mode is decided afresh from the force and these rates. Integrated
    piecewise with DOP853 and events; separation at δ = 0. With ``tension`` false (f_n clipped at 0)
    every force vanishes at the zero of f_n and the sphere leaves with the velocities it has there.
    Returns rebound vn1, vt1, omega1."""
    inertia = 0.4 * m * r * r
    stick, slip = 0, 1
    omega_n = math.sqrt(kn / m)
    tc = math.pi / omega_n
    fscale = mu * (kn * vn0 / omega_n + gn * vn0) + (kt * tc + gt) * abs(vt0)
    tol = 1e-9 * fscale

    def fn_of(y):
        return kn * y[0] + gn * y[1]

    def ft_u(y, mode, sigma, sn):
        u = y[2] - (r - y[0]) * y[3]
        if mode == stick:
            return -kt * y[4] - gt * u, u
        return sigma * mu * sn * fn_of(y), u

    def rates(y, mode, sigma, sn):
        ft, u = ft_u(y, mode, sigma, sn)
        a = r - y[0]
        du = ft / m + y[1] * y[3] + a * a * ft / inertia
        dlimit = mu * sn * (kn * y[1] - gn * fn_of(y) / m)
        return u, du, dlimit

    def choose(y, sn):
        limit = mu * sn * fn_of(y)
        f, u = ft_u(y, stick, 0.0, sn)
        if abs(f) < limit - tol:
            return stick, 0.0
        if abs(f) > limit + tol:             # reset onto the cone, then ask whether it stays there
            s = math.copysign(1.0, f)
            y[4] = -(s * limit + gt * u) / kt
            u, du, dlimit = rates(y, slip, s, sn)
            return (slip, s) if -s * (kt * u + gt * du) > dlimit else (stick, 0.0)
        u, du, dlimit = rates(y, stick, 0.0, sn)
        df = -kt * u - gt * du
        s = math.copysign(1.0, f) if abs(f) > tol else math.copysign(1.0, df)
        return (slip, s) if s * df > dlimit else (stick, 0.0)

    t, y, sn = 0.0, np.array([0.0, vn0, vt0, 0.0, 0.0]), 1.0   # sn: sign of f_n (−1 once it pulls)
    mode, sigma = choose(y, sn)
    for _ in range(50):
        def rhs(t, y, mode=mode, sigma=sigma, sn=sn):
            ft, u = ft_u(y, mode, sigma, sn)
            return [y[1], -fn_of(y) / m, ft / m, -(r - y[0]) * ft / inertia, u if mode == stick else 0.0]

        def separated(t, y):
            return y[0]

        def force_zero(t, y, sn=sn):
            return fn_of(y) if sn > 0 else -1.0

        if mode == stick:
            def switch(t, y, sn=sn):
                return mu * sn * fn_of(y) - abs(ft_u(y, stick, 0.0, sn)[0])
        else:
            def switch(t, y, sigma=sigma, sn=sn):
                u, du, dlimit = rates(y, slip, sigma, sn)
                return -sigma * (kt * u + gt * du) - dlimit
        for ev in (separated, force_zero, switch):
            ev.terminal, ev.direction = True, -1
        sol = solve_ivp(rhs, (t, t + 3 * tc), y, method="DOP853", rtol=1e-10, atol=1e-16,
                        events=[separated, force_zero, switch], max_step=tc / 200)
        assert sol.status == 1, "oracle: no event"
        t, y = sol.t[-1], sol.y[:, -1].copy()
        hit = [k for k in range(3) if len(sol.t_events[k]) and sol.t_events[k][-1] == t]
        if 0 in hit:
            return {"vn1": -y[1], "vt1": y[2], "omega1": y[3], "t": t}
        if mode == slip:
            ft, u = ft_u(y, slip, sigma, sn)
            y[4] = -(ft + gt * u) / kt
        if 1 in hit and not tension:
            return {"vn1": -y[1], "vt1": y[2], "omega1": y[3], "t": t}
        if 1 in hit:
            sn = -1.0
            mode, sigma = choose(y, sn)
        elif mode == stick:
            mode, sigma = slip, math.copysign(1.0, ft_u(y, stick, 0.0, sn)[0])
        else:
            mode, sigma = stick, 0.0
    raise AssertionError("oracle: too many stick/slip switches")


def wall_impacts(vn0, vt0, dt=None, tension=True, **mat):
    """All impacts in one simulation: one sphere per case, 10 r apart along y (they never meet), each
    touching the wall 10.5 steps after the start. Returns the rebound velocities and spins."""
    vn0, vt0 = np.asarray(vn0, float), np.asarray(vt0, float)
    mat = {**material(), **mat}
    probe = wetdem.Simulation(base_scene([[0, 0, R + 1e-3]], [[0, 0, 0]], walls=[WALL], **mat))
    dt = probe.dt if dt is None else dt
    t_touch = 10.5 * dt
    pos = [[0.0, 10 * R * k, R + vn0[k] * t_touch] for k in range(len(vn0))]
    vel = [[vt0[k], 0.0, -vn0[k]] for k in range(len(vn0))]
    sim = wetdem.Simulation(base_scene(pos, vel, dt=dt, walls=[WALL], tension=tension, **mat))
    tc = t_contact(mat["stiffness_normal"], mat["damping_normal"], MASS)
    sim.advance(int((t_touch + 1.3 * tc) / dt))
    assert sim.n_wall_contacts() == 0
    v, w = sim.particles.velocities, sim.particles.angular_velocities
    assert np.abs(v[:, 1]).max() < 1e-15 and np.abs(w[:, [0, 2]]).max() < 1e-12
    return {"vn1": v[:, 2], "vt1": v[:, 0], "omega1": w[:, 1], "dt": dt}


OMEGA_T = math.sqrt(KT * (1.0 + MASS * R**2 / INERTIA) / MASS)   # = sqrt(3.5 k_t/m)
E_WALL = e_tension(KN, GN, MASS)
TAN_RIGID = 3.5 * MU * (1.0 + E_WALL)          # rigid-body gross-sliding threshold v_t0/v_n0
TAN_SPRING = MU * KN / KT                      # compliant threshold (see test_stick_slip_switch...)


T_STAR = t_force_zero(KN, GN, MASS)            # f_n = 0 (the dashpot starts to pull) on the wall
T_C_WALL = t_contact(KN, GN, MASS)


def budget_u(dt, tension=True):
    """First-order error budget of the rebound contact-point velocity u1, per unit u0, of the
    incremental tangential spring (sin(ω_t t) ≤ 1 taken as 1, then a 25% margin):
      - onset: ξ grows by a whole u dt in the first contact step although the touch happened
        part-way through it, a phase error ≤ ω_t dt of the tangential oscillation;
      - release: the Coulomb limit μ|f_n| collapses with f_n at t*, and the spring must let go there.
        The engine sees |f_n| only at step ends; at small angles the window in which μ|f_n| is below
        the spring force is shorter than a step (2e-6 s at 1°), and when the steps jump over it the
        pulling dashpot keeps μ|f_n| up until the overlap closes, so the spring is let go at t_c
        instead: ≤ ω_t max(dt, t_c − t*). With f_n clipped at 0 (no tension) the limit stays 0 after
        t*, and the release is within a step: ≤ ω_t dt."""
    hold = max(dt, T_C_WALL - T_STAR) if tension else dt
    return 1.25 * OMEGA_T * (dt + hold)


def compare_with_oracle(vn0, vt0, dt=None):
    """wetdem vs the oracle for every case: u1 within budget_u; the tangential impulse/(m v_t0) and
    the angular impulse/(m r v_t0) within a 3.5th of it (u changes 3.5 times faster than v_t for a
    given impulse); the normal restitution within tol_e. Returns wetdem's rebound and the
    tangential-impulse errors per unit v_t0."""
    eng = wall_impacts(vn0, vt0, dt=dt)
    dt = eng["dt"]
    bu = budget_u(dt)
    rows = []
    for k in range(len(vn0)):
        o = oblique_oracle(vn0[k], vt0[k])
        j_t = (eng["vt1"][k] - o["vt1"]) / vt0[k]
        j_r = INERTIA * (eng["omega1"][k] - o["omega1"]) / (MASS * R * vt0[k])
        du = ((eng["vt1"][k] - R * eng["omega1"][k]) - (o["vt1"] - R * o["omega1"])) / vt0[k]
        rows.append((vn0[k], vt0[k], j_t, j_r, du))
        assert abs(eng["vn1"][k] / vn0[k] - E_WALL) / E_WALL < tol_e(KN, GN, MASS, dt)
        assert abs(o["vn1"] / vn0[k] - E_WALL) < 1e-8
    rows = np.array(rows)
    assert np.abs(rows[:, 2]).max() < bu / 3.5, (rows, bu)      # tangential impulse
    assert np.abs(rows[:, 3]).max() < bu / 3.5, (rows, bu)      # angular impulse
    assert np.abs(rows[:, 4]).max() < bu, (rows, bu)            # contact-point velocity
    eng["j_t_error"] = rows[:, 2]
    return eng


def rigid_body_sliding(vn0, vt0):
    """Gross sliding, rigid-body impulses: J_n = m(1+e)v_n0, J_t = μ J_n, I Δω = r J_t:
    v_t1 = v_t0 − μ(1+e)v_n0, r ω1 = (5/2) μ (1+e) v_n0.

    One correction for the engine's Coulomb limit μ|f_n|: the dashpot pulls between t* and t_c, and
    there |f_n| = −f_n, so ∫|f_n| dt = ∫f_n dt + 2 m v_n0 (e_clip − e) (m w' = −f_n integrated from t*,
    where w = −e_clip v_n0, to t_c, where w = −e v_n0): J_t = μ m v_n0 (1 − e + 2 e_clip), 0.16% more.
    Returns (v_t1, ω1) with it and the plain μ(1+e)v_n0."""
    e_c = e_clipped(KN, GN, MASS)
    jt = MU * (1.0 - E_WALL + 2.0 * e_c) * vn0
    return vt0 - jt, 2.5 * jt / R, MU * (1.0 + E_WALL) * vn0


def check_rigid_sliding(eng, vn0, vt0, sliding):
    """Where gross sliding holds, wetdem agrees with the rigid-body impulses to 0.3% (impulse) and 1%
    (spin) of μ(1+e)v_n0: the lever arm r − δ takes ≤ (π/4) δ_max/r ≈ 0.3% off the spin at these
    speeds, the rest is discretisation."""
    vt1, w1, jt = rigid_body_sliding(vn0, vt0)
    s = np.asarray(sliding)
    assert s.any()
    assert np.all(np.abs(eng["vt1"][s] - vt1[s]) < 0.003 * jt[s]), (eng["vt1"][s], vt1[s])
    assert np.all(np.abs(R * (eng["omega1"][s] - w1[s])) < 0.01 * 2.5 * jt[s]), (eng["omega1"][s], w1[s])


def test_oracle_limits():
    """The oracle against what it must give in limits: frictionless, the tangential motion is
    untouched; gross sliding, J_t = μ ∫|f_n| exactly (rigid_body_sliding); always e on the normal."""
    vn0, vt0 = 0.04, 0.03
    o = oblique_oracle(vn0, vt0, mu=0.0)
    assert o["vt1"] == pytest.approx(vt0, rel=1e-10) and abs(o["omega1"]) < 1e-12
    assert o["vn1"] == pytest.approx(E_WALL * vn0, rel=1e-8)
    vn0, vt0 = 0.01, 0.1                               # tan θ = 10: gross sliding
    o = oblique_oracle(vn0, vt0)
    vt1, w1, jt = rigid_body_sliding(np.array([vn0]), np.array([vt0]))
    assert abs(o["vt1"] - vt1[0]) < 1e-7 * jt[0]
    assert abs(o["omega1"] - w1[0]) < 0.005 * w1[0]     # lever arm r − δ
    assert o["omega1"] < w1[0]


ANGLES = np.array([1, 5, 10, 20, 30, 40, 50, 60, 65, 70, 74, 76, 77, 78, 79, 80, 85, 89.0])


def test_chung_ooi_4_constant_speed_several_angles():
    """Chung & Ooi test 4: |V| = 0.05 m/s at incident angles θ from the normal (1° to 89°)."""
    V = 0.05
    vn0, vt0 = V * np.cos(np.radians(ANGLES)), V * np.sin(np.radians(ANGLES))
    eng = compare_with_oracle(vn0, vt0)
    check_rigid_sliding(eng, vn0, vt0, vt0 / vn0 > 1.02 * max(TAN_RIGID, TAN_SPRING))
    # the difference is a discretisation error: at dt/4 it is within the (smaller) budget again, and
    # where the release is resolved (10° to 70°) it has shrunk at least by half (first order: 4)
    fine = compare_with_oracle(vn0, vt0, dt=eng["dt"] / 4.0)
    mid = (ANGLES >= 10) & (ANGLES <= 70)
    assert np.abs(fine["j_t_error"][mid]).max() < 0.5 * np.abs(eng["j_t_error"][mid]).max()


def test_chung_ooi_5_constant_normal_speed_several_tangential_speeds():
    """Chung & Ooi test 5: v_n0 = 0.03 m/s, v_t0/v_n0 from 0.05 to 20."""
    ratios = np.array([0.05, 0.2, 0.5, 1.0, 2.0, 3.0, 3.5, 4.0, 4.4, 4.8, 5.5, 7.0, 10.0, 20.0])
    vn0 = np.full(len(ratios), 0.03)
    vt0 = ratios * vn0
    eng = compare_with_oracle(vn0, vt0)
    check_rigid_sliding(eng, vn0, vt0, ratios > 1.02 * max(TAN_RIGID, TAN_SPRING))
    # below the rigid-body threshold the contact point leaves rolling backwards or nearly rolling,
    # never with the forward slip of the sliding formula
    u1 = eng["vt1"] - R * eng["omega1"]
    u1_sliding = vt0 - 3.5 * MU * (1.0 + E_WALL) * vn0
    low = ratios < TAN_RIGID
    assert np.all(u1[low] > u1_sliding[low])


def test_stick_slip_switch_location():
    """Where gross sliding starts. Rigid-body theory: v_t0 > (7/2) μ (1+e) v_n0 (θ > 73.4° here).
    With the tangential spring the contact sticks first unless the trial force k_t u0 t outgrows the
    Coulomb limit μ k_n v_n0 t from the first instant, i.e. unless tan θ > μ k_n/k_t = 4.58 (77.7°);
    afterwards the slip goes on (for 3.5 k_t < k_n the limit's growth slows down faster than the
    trial force's). So gross sliding needs tan θ > max(μ k_n/k_t, (7/2) μ (1+e)), and in between
    the two angles the friction impulse stays below μ J_n although the rigid theory says sliding."""
    assert TAN_SPRING > TAN_RIGID
    th_c = math.degrees(math.atan(TAN_SPRING))
    V = 0.05
    angles = np.array([th_c - 6.0, th_c - 4.0, th_c - 2.5, th_c - 1.0, th_c + 0.5, th_c + 2.0])
    vn0, vt0 = V * np.cos(np.radians(angles)), V * np.sin(np.radians(angles))
    eng = wall_impacts(vn0, vt0)
    ratio = (vt0 - eng["vt1"]) / (MU * (vn0 + eng["vn1"]))        # J_t / (μ J_n)
    ratio_or = []
    for k in range(len(angles)):
        o = oblique_oracle(vn0[k], vt0[k])
        ratio_or.append((vt0[k] - o["vt1"]) / (MU * (vn0[k] + o["vn1"])))
    ratio_or = np.array(ratio_or)
    # the oracle itself: full sliding above th_c, partial sticking below, although above 73.4°
    assert np.all(ratio_or[angles > th_c] > 0.999)
    assert ratio_or[2] < 0.98 and angles[2] > math.degrees(math.atan(TAN_RIGID))
    # wetdem: the same switch (the tangential-impulse budget of compare_with_oracle, per μ J_n)
    bound = budget_u(eng["dt"]) / 3.5 * np.tan(np.radians(angles)) / (MU * (1.0 + E_WALL))
    assert np.all(np.abs(ratio - ratio_or) < bound), (ratio, ratio_or, bound)
    assert np.all(ratio[angles > th_c] > 0.995), ratio
    assert ratio[2] < 0.98, ratio


@pytest.mark.parametrize("tension", [True, False])
@pytest.mark.parametrize("gt", [0.0, GT])
def test_sticking_tangential_oscillation(gt, tension):
    """Sticking regime (θ = 1°): the contact point is tied to the wall by the spring k_t; with
    u = v − r ω, m v' = f_t and I ω' = −r f_t, u'' = −k_t (1/m + r²/I) u − γ_t (1/m + r²/I) u', a
    damped oscillator with ω_t = sqrt(k_t (1 + m r²/I)/m) = sqrt(3.5 k_t/m), β_t = 3.5 γ_t/(2m),
    u(0) = u0, ξ(0) = 0. The spring holds until the Coulomb limit μ|f_n| collapses with f_n, which
    happens at t* < t_c (the dashpot starts to pull); then it is let go. So
        u1 ≈ u0 e^{−β_t t*} (cos ω' t* − (β_t/ω') sin ω' t*),  ω' = sqrt(ω_t² − β_t²)
    (cos ω_t t_c would be −0.363, cos ω_t t* is −0.330: the last 1.8% of the contact matter), with
    f_n allowed to pull or clipped at 0 alike. Checked for the oracle (to 1% of u0: the lever arm
    r − δ and the short slip just before t* are left out of the formula) and for wetdem at the
    default dt and at dt/4 (within budget_u)."""
    V, th = 0.005, math.radians(1.0)
    vn0, vt0 = V * math.cos(th), V * math.sin(th)
    bt = 3.5 * gt / (2.0 * MASS)
    wd = math.sqrt(OMEGA_T**2 - bt**2)
    u_formula = vt0 * math.exp(-bt * T_STAR) * (math.cos(wd * T_STAR) - bt / wd * math.sin(wd * T_STAR))
    o = oblique_oracle(vn0, vt0, gt=gt, tension=tension)
    u_or = o["vt1"] - R * o["omega1"]
    assert abs(u_or - u_formula) < 0.01 * vt0, (u_or / vt0, u_formula / vt0)
    dt = None
    for _ in range(2):
        eng = wall_impacts([vn0], [vt0], dt=dt, tension=tension, damping_tangential=gt)
        dt = eng["dt"]
        u_eng = eng["vt1"][0] - R * eng["omega1"][0]
        assert abs(u_eng - u_or) < budget_u(dt, tension) * vt0, (dt, u_eng / vt0, u_or / vt0)
        assert u_eng < 0.0          # the contact point comes back: negative tangential restitution
        dt /= 4.0


def test_wall_lever_arm_at_large_overlap():
    """Gross sliding at v_n0 = 0.4 m/s, where the overlap reaches v_n0/sqrt(k/m) ≈ 0.12 r: the
    friction force acts at the contact point on the wall surface, lever arm r − δ, so the spin falls
    short of the rigid-body (5/2) μ (1+e) v_n0 / r by about ∫δ f_n dt / (r ∫f_n dt) ≈ (π/4) δ_max/r.
    wetdem against the oracle (which has the r − δ arm) to 1% of the spin, where the rigid-body value
    is more than 5% away; the centre's tangential velocity is unaffected (J_t = μ ∫|f_n| either way)."""
    vn0 = np.array([0.4, 0.4])
    vt0 = np.array([6.0, 10.0]) * vn0
    eng = wall_impacts(vn0, vt0)
    vt1_rigid, w1_rigid, jt = rigid_body_sliding(vn0, vt0)
    for k in range(len(vn0)):
        o = oblique_oracle(vn0[k], vt0[k])
        assert abs(o["omega1"] - w1_rigid[k]) > 0.05 * w1_rigid[k]
        assert abs(eng["omega1"][k] - o["omega1"]) < 0.01 * o["omega1"], (eng["omega1"][k], o["omega1"])
        assert abs(eng["vt1"][k] - o["vt1"]) < 0.005 * jt[k]
        assert abs(eng["vt1"][k] - vt1_rigid[k]) < 0.005 * jt[k]
