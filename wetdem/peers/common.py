"""What the peer runners share: the seed material, the time step, the linear spring-dashpot's contact
time and restitution (their oracles), wetdem's packing file, work folders and the bridge read-back."""
from __future__ import annotations

import argparse
import contextlib
import json
import math
import shutil
import tempfile
from pathlib import Path

import numpy as np

# The seed parameters of wetdem's benchmark scenes (SI units; wetdem.bench.SEED_MATERIAL).
SEED_MATERIAL = {
    "density": 2000.0,        # kg/m^3
    "kn": 110.0,              # N/m
    "kt": 12.0,               # N/m
    "gamman": 0.002,          # kg/s, absolute: f = -gamma_n v_n
    "gammat": 0.0005,         # kg/s, absolute: f = -gamma_t v_t
    "mu": 0.5,                # Coulomb friction (particle-particle and particle-wall)
    "gravity": 9.81,          # m/s^2, along -z
}

DT_FRACTION = 50              # dt = t_c / 50

def contact_time(radius, density=SEED_MATERIAL["density"], kn=SEED_MATERIAL["kn"],
                 gamman=SEED_MATERIAL["gamman"], wall=False):
    """t_c = pi / sqrt(k_n/m_ij - (gamma_n/(2 m_ij))^2) for two spheres of this radius
    (m_ij = m/2), or a sphere and a wall (m_ij = m) with ``wall=True``."""
    m = density * 4.0 / 3.0 * math.pi * radius ** 3
    mij = m if wall else 0.5 * m
    w2 = kn / mij - (gamman / (2.0 * mij)) ** 2
    if w2 <= 0:
        raise ValueError("overdamped contact: no contact time")
    return math.pi / math.sqrt(w2)


def restitution(radius, density=SEED_MATERIAL["density"], kn=SEED_MATERIAL["kn"],
                gamman=SEED_MATERIAL["gamman"], wall=False, mass_scaled=False):
    """Normal restitution of the linear spring-dashpot, e = exp(-beta t_c), beta =
    gamma_n/(2 m_ij) for absolute damping; with ``mass_scaled`` the damping force is
    m_ij*gamma_n*v_n (LIGGGHTS' default) and beta = gamma_n/2."""
    m = density * 4.0 / 3.0 * math.pi * radius ** 3
    mij = m if wall else 0.5 * m
    g = gamman * mij if mass_scaled else gamman
    beta = g / (2.0 * mij)
    w = math.sqrt(kn / mij - beta ** 2)
    return math.exp(-beta * math.pi / w)


def restitution_check(e_measured, radius, material, wall):
    """A measured restitution against the linear spring-dashpot's, with absolute and with mass-scaled
    damping: the dict of the three and whether it is the absolute one (within 1 %, and nearer to it)."""
    args = (radius, material["density"], material["kn"], material["gamman"])
    e_abs = restitution(*args, wall=wall)
    e_mass = restitution(*args, wall=wall, mass_scaled=True)
    return {"measured": e_measured, "absolute": e_abs, "mass_scaled": e_mass,
            "matches_absolute": abs(e_measured - e_abs) < 0.01 * e_abs
            and abs(e_measured - e_abs) < abs(e_measured - e_mass)}


def work_folder(workdir, prefix):
    """A context giving ``workdir`` as a Path (made if missing), or with ``workdir=None`` a temporary
    folder (name starting with ``prefix``) that is removed afterwards."""
    if workdir is not None:
        path = Path(workdir)
        path.mkdir(parents=True, exist_ok=True)
        return contextlib.nullcontext(path)
    return _temporary_folder(prefix)


@contextlib.contextmanager
def _temporary_folder(prefix):
    tmp = tempfile.mkdtemp(prefix=prefix)
    try:
        yield Path(tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def separating_pair(radii, speed, overlap):
    """Packing of two spheres of ``radii`` (r1, r2) [m] on the x axis of a periodic box, overlapping by
    ``overlap`` and moving apart at ``speed`` each, the second towards +x: the bridge read-backs
    (check_capillary in liggghts.py and yade.py)."""
    r1, r2 = radii
    c = 20.0 * max(r1, r2)
    half = 0.5 * (r1 + r2 - overlap)
    return {"positions": np.array([[c - half, c, c], [c + half, c, c]]),
            "radii": np.array([r1, r2], float),
            "velocities": np.array([[-speed, 0.0, 0.0], [speed, 0.0, 0.0]]),
            "box_lower": np.zeros(3), "box_upper": np.full(3, 2 * c),
            "periodic": np.array([True, True, True])}


def bridge_trace(gap, force):
    """The (gap, force) of the steps with the spheres apart, up to the first one without force, and that
    step's gap (None if the force lasted to the end): the bridge and its rupture."""
    apart = np.flatnonzero(gap > 0.0)
    zero = apart[force[apart] == 0.0]
    end = zero[0] if len(zero) else len(gap)
    keep = apart[apart < end]
    return gap[keep], force[keep], (float(gap[end]) if end < len(gap) else None)


def load_packing(packing_npz):
    """Read wetdem's packing file; returns a dict of numpy arrays."""
    with np.load(packing_npz) as f:
        pack = {k: np.asarray(f[k]) for k in f.files}
    for key in ("positions", "radii", "box_lower", "box_upper", "periodic"):
        if key not in pack:
            raise KeyError(f"{packing_npz}: missing array '{key}'")
    pos = np.asarray(pack["positions"], dtype=float).reshape(-1, 3)
    rad = np.asarray(pack["radii"], dtype=float).ravel()
    if len(pos) != len(rad):
        raise ValueError("positions and radii differ in length")
    pack["positions"], pack["radii"] = pos, rad
    pack["box_lower"] = np.asarray(pack["box_lower"], dtype=float).ravel()
    pack["box_upper"] = np.asarray(pack["box_upper"], dtype=float).ravel()
    pack["periodic"] = np.asarray(pack["periodic"], dtype=bool).ravel()
    return pack


def peer_parser(code, threads_help, skin_help, liquid_choices, liquid_help):
    """The command line both runners share: ``python -m wetdem.peers.CODE PACKING.npz --steps ... --threads
    ...`` or ``--check-damping``; each runner adds its own options to the returned parser."""
    p = argparse.ArgumentParser(description=f"Time wetdem's dry benchmark scene in {code} (particle-steps/s).")
    p.add_argument("packing", nargs="?", help="wetdem packing .npz")
    p.add_argument("--steps", type=int, default=2000, help="timed steps (default 2000)")
    p.add_argument("--threads", type=int, default=1, help=threads_help)
    p.add_argument("--warmup", type=int, default=200, help="untimed steps first (default 200)")
    p.add_argument("--skin", type=float, default=None, help=skin_help)
    p.add_argument("--workdir", default=None, help="keep the input, data and log files here")
    p.add_argument("--binary", default=None, help=f"{code} executable (default: the one on PATH)")
    p.add_argument("--liquid", default="none", choices=liquid_choices, help=liquid_help)
    p.add_argument("--check-damping", action="store_true",
                   help="run the restitution check of the damping convention and exit")
    return p


def peer_main(parser, argv, check_damping, run):
    """Parse ``argv``; print the damping check (exit 1 when it does not match absolute damping) or the
    timed run ``run(args)`` as JSON."""
    args = parser.parse_args(argv)
    if args.check_damping:
        res = check_damping(binary=args.binary, workdir=args.workdir)
        print(json.dumps(res, indent=2))
        return 0 if all(v["matches_absolute"] for v in res.values()) else 1
    if not args.packing:
        parser.error("a packing .npz is needed (or --check-damping)")
    print(json.dumps(run(args), indent=2))
    return 0
