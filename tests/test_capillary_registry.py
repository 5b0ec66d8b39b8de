"""A capillary law added the documented way (docs/liquid.md, "Adding a capillary law": one kernel, one
table row) is a scene choice, is evaluated by the public API with a dialect's conventions, has its validity
checked, and is the force the engine puts on a bridge; a process with another set of laws never loads
kernels that numba cached without it; a law registered after the tables were compiled is refused.

Each part runs in a fresh process with its own numba cache folder (a registered law changes the cache
stamp of every kernel, and the tests must not leave the suite's cache to recompile)."""
import json
import math
import os
import subprocess
import sys
import textwrap

import pytest

TOY = textwrap.dedent('''
    import math
    from numba import njit
    from wetdem.capillary_laws import CapillaryLaw, Validity, register_law

    @njit(cache=True)
    def decaying(gap, volume, radius, surface_tension, theta):
        """F = 2 pi R gamma cos(theta) exp(-s/R)   [N], s >= 0."""
        return 2.0 * math.pi * radius * surface_tension * math.cos(theta) * math.exp(-gap / radius)

    register_law(CapillaryLaw("decaying", decaying, reference="an example",
                              validity=Validity(0.1, 50.0, False, "example thresholds")))
''')

ENGINE = textwrap.dedent('''
    import json
    import numpy as np
    import toy  # noqa: F401  (registers the law)
    import wetdem
    from wetdem import capillary, capillary_laws

    V, ra, rb, gamma, theta = 2e-11, 1.2e-3, 0.9e-3, 0.0206, 20.0
    out = {"choice": "decaying" in capillary_laws.MODEL_IDS,
           "public": capillary.force("decaying", [-1e-6, 0.0, 3e-4], V, ra, rb, gamma, theta).tolist(),
           "warnings": capillary.validity_warnings("decaying", 0.2 * 1e-9, 1e-3, 20.0)}
    sims = {}
    for liquid in ({"mode": "none"}, {"mode": "fixed", "bridge_volume": V, "model": "decaying",
                                      "contact_angle_deg": theta, "surface_tension": gamma}):
        scene = {"simulation": {"gravity": [0, 0, 0], "progress": False, "threads": 1},
                 "material": {"friction": 0.0}, "liquid": liquid,
                 "particles": {"positions": [[0, 0, 0], [ra + rb - 1e-7, 0, 0]], "radii": [ra, rb]}}
        sims[liquid["mode"]] = sim = wetdem.Simulation(scene)
        sim.advance(1)                                   # first contact: the bridge forms
    out["bridges"] = sims["fixed"].n_bridges()
    out["engine"] = []
    for gap in (-3e-6, 1.3e-4):                          # touching; stretched to 0.4 s_c (Lian)
        force = {}
        for mode, sim in sims.items():
            sim.particles.velocities = np.zeros((2, 3))
            sim.particles.positions = np.array([[0, 0, 0], [ra + rb + gap, 0, 0]])
            force[mode] = sim.particles.forces
        out["engine"].append(float(force["fixed"][0, 0] - force["none"][0, 0]))
    try:
        capillary_laws.register_law(capillary_laws.CapillaryLaw("late", toy.decaying, "-",
                                                                capillary_laws.LAWS["decaying"].validity))
        out["late"] = "registered"
    except RuntimeError as exc:
        out["late"] = str(exc)
    print(json.dumps(out))
''')

PUBLIC = textwrap.dedent('''
    import json, sys
    if sys.argv[1] == "with":
        import toy  # noqa: F401
    from wetdem import capillary, capillary_laws
    model = "decaying" if sys.argv[1] == "with" else "willett-analytic"
    print(json.dumps({"ids": len(capillary_laws.MODEL_IDS),
                      "force": capillary.force(model, 3e-4, 2e-11, 1.2e-3, 0.9e-3, 0.0206, 20.0)}))
''')


def expected(gap, ra=1.2e-3, rb=0.9e-3, gamma=0.0206, theta_deg=20.0):
    """The toy law as written above, independently: R = R_h (the wetdem dialect), the value at s = 0 held
    while the particles overlap (hold-law)."""
    r = 2 * ra * rb / (ra + rb)
    return 2 * math.pi * r * gamma * math.cos(math.radians(theta_deg)) * math.exp(-max(gap, 0.0) / r)


def _run(tmp_path, script, *args):
    (tmp_path / "toy.py").write_text(TOY)
    (tmp_path / "main.py").write_text(script)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"),
               PYTHONPATH=os.pathsep.join([str(tmp_path)] + sys.path))
    res = subprocess.run([sys.executable, str(tmp_path / "main.py"), *args], capture_output=True, text=True,
                         env=env, cwd=tmp_path, timeout=900)
    assert res.returncode == 0, res.stderr[-3000:]
    return json.loads(res.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_toy_law_runs_through_the_engine(tmp_path):
    out = _run(tmp_path, ENGINE)
    assert out["choice"]
    assert out["public"] == pytest.approx([expected(0.0), expected(0.0), expected(3e-4)], rel=1e-13)
    assert any("V/R^3" in w and "(wetdem threshold)" in w for w in out["warnings"])
    assert out["bridges"] == 1
    assert out["engine"] == pytest.approx([expected(-3e-6), expected(1.3e-4)], rel=1e-12)
    assert "register capillary laws before the first wet simulation" in out["late"]


def test_cache_of_other_laws_is_not_loaded(tmp_path):
    """A first process caches the public force kernel with the package's laws; a second one registers the
    toy law first and must get its force, not the cached kernel that knows no such law (which gives 0)."""
    first = _run(tmp_path, PUBLIC, "without")
    second = _run(tmp_path, PUBLIC, "with")
    assert second["ids"] == first["ids"] + 1
    assert second["force"] == pytest.approx(expected(3e-4), rel=1e-13)
