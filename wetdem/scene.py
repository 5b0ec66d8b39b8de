"""Scene files (TOML or dict) → a validated, fully resolved Scene.

Every key is declared once in ``SCHEMA`` with its type, unit, default and range. Loading fills the
defaults, applies dotted overrides (``{"liquid.bridge_volume": 2e-11}``, the same as ``--set`` on the
command line) and refuses unknown keys (with the nearest valid key as a suggestion), wrong types and
impossible values with a :class:`~wetdem.errors.SceneError` that names the key and the value.
"""
from __future__ import annotations

import copy
import difflib
import math
import numbers
import os
import tomllib
from dataclasses import dataclass, field, replace

import numpy as np

from .capillary_laws import MODEL_IDS, RUPTURE_IDS
from .dialects import DIALECTS, resolved_switches
from .errors import SceneError
from .geometry.walls import WALL_KINDS, wall_tables
from .liquid_rules import FORMATION_ORDERS, FORMATION_RULES, RUPTURE_RULES, WALL_LIQUIDS


@dataclass(frozen=True)
class Key:
    """One scene key: ``kind`` is float, int, bool, str, choice, vec3, floats, ints, vec3s, strs or path."""

    kind: str
    unit: str = ""
    doc: str = ""
    default: object = None
    low: float | None = None          # inclusive lower bound
    high: float | None = None         # inclusive upper bound
    positive: bool = False            # strictly > 0
    choices: tuple = ()               # the valid names (a tuple, or a live dict whose keys are the names)
    auto: bool = False                # the string "auto" is accepted
    required: bool = False
    modes: tuple = ()                 # [liquid]: the liquid.mode values in which the key acts (empty: all)
    each: bool = False                # also a list, one value per analytic wall (wall order: wall_tables)


@dataclass(frozen=True)
class Table:
    keys: dict
    doc: str = ""


@dataclass(frozen=True)
class TableList:
    """A TOML array of tables (``[[species]]``, ``[[walls]]``)."""

    table: Table
    doc: str = ""


WET = ("fixed", "migration")      # the liquid modes with bridges

MATERIAL = Table({
    "name": Key("str", doc="species name, used by particles.species and wall species", default="default"),
    "density": Key("float", "kg/m^3", "particle density", 2000.0, positive=True),
    "stiffness_normal": Key("float", "N/m", "normal spring constant k_n", 110.0, positive=True),
    "stiffness_tangential": Key("float", "N/m", "tangential spring constant k_t", 12.0, low=0.0),
    "damping_normal": Key("float", "kg/s", "normal viscous damping gamma_n", 0.002, low=0.0),
    "damping_tangential": Key("float", "kg/s", "tangential viscous damping gamma_t", 0.0005, low=0.0),
    "friction": Key("float", "1", "Coulomb friction coefficient mu", 0.5, low=0.0),
}, "one material (species); pair values are the mean of the two species' values")

REGION = Table({
    "kind": Key("choice", doc="region shape", default="box", choices=("box", "annulus")),
    "lower": Key("vec3", "m", "box: lower corner"),
    "upper": Key("vec3", "m", "box: upper corner"),
    "center": Key("vec3", "m", "annulus: centre of its bottom face", [0.0, 0.0, 0.0]),
    "radius_inner": Key("float", "m", "annulus: inner radius", 0.0, low=0.0),
    "radius_outer": Key("float", "m", "annulus: outer radius", positive=True),
    "height": Key("float", "m", "annulus: height", positive=True),
})

WALL = Table({
    "type": Key("choice", doc="wall primitive", choices=tuple(WALL_KINDS), required=True),
    "point": Key("vec3", "m", "a point of the plane / of the cylinder axis", [0.0, 0.0, 0.0]),
    "normal": Key("vec3", "1", "plane: normal pointing into the granular side", [0.0, 0.0, 1.0]),
    "axis": Key("vec3", "1", "cylinder: axis direction", [0.0, 0.0, 1.0]),
    "radius": Key("float", "m", "cylinder radius", positive=True),
    "inside": Key("bool", doc="cylinder: particles are inside it (true) or outside (false)", default=True),
    "velocity": Key("vec3", "m/s", "translational wall velocity", [0.0, 0.0, 0.0]),
    "angular_velocity": Key("float", "rad/s",
                            "spin about the plane normal / cylinder axis through point", 0.0),
    "radius_min": Key("float", "m", "plane: contact only where the centre's distance from the normal through "
                      "point is at least this (a ring)", 0.0, low=0.0),
    "radius_max": Key("float", "m", "plane: ... and below this (a disc); default: unbounded",
                      positive=True),
    "species": Key("str", doc="wall material (a species name); default: the first species", default=""),
})

SCHEMA = Table({
    "simulation": Table({
        "duration": Key("float", "s", "simulated time of sim.run()", 0.05, positive=True),
        "dt": Key("float", "s", "time step; auto = t_c/steps_per_contact", "auto", positive=True, auto=True),
        "steps_per_contact": Key("float", "1", "auto dt = t_c / this (25: the largest dt whose effect on the mini "
                                 "cell's observables stays within their seed-to-seed noise, docs/performance.md; "
                                 "50: the seed's t_c/50, 1.8-1.9 times slower)", 25.0, low=5.0),
        "gravity": Key("vec3", "m/s^2", "gravitational acceleration", [0.0, 0.0, -9.81]),
        "output_interval": Key("float", "s", "interval of series.nc rows", 1e-3, positive=True),
        "seed": Key("int", "1", "random seed (generation, jitter)", 1, low=0, high=2 ** 63 - 1),
        "threads": Key("int", "1", "numba threads; 0 = auto (one per 500 particles, up to all cores)", 0,
                       low=0, high=4096),
        "skin": Key("float", "m", "Verlet skin; auto = 0.1 mean diameter", "auto", positive=True, auto=True),
        "sort_interval": Key("int", "1", "neighbour rebuilds between spatial re-sorts (0 = never)", 10, low=0,
                             high=10 ** 9),
        "device": Key("choice", doc="where the time step runs: cpu (numba threads) or cuda (one NVIDIA GPU through "
                      "numba-cuda, the [cuda] extra; docs/gpu.md)", default="cpu", choices=("cpu", "cuda")),
        "progress": Key("bool", doc="show a progress bar on stderr", default=True),
        "max_overlap": Key("float", "1", "wetdem run stops (keeping the last checkpoint) when a touching pair "
                           "overlaps by more than this fraction of the smaller radius; 0 = no check", 0.5,
                           low=0.0),
        "max_energy_growth": Key("float", "1", "wetdem run stops (keeping the last checkpoint) when the total "
                                 "mechanical energy (kinetic, gravity, contact springs, capillary bridges) rises above "
                                 "its lowest value so far by more than this fraction of its scale (the energy at the "
                                 "start besides gravity plus the work to lift every particle by its diameter); only "
                                 "in scenes without energy input (no moving wall); 0 = no check", 0.05, low=0.0),
    }),
    "contact": Table({
        "normal": Key("choice", doc="normal contact law", default="linear", choices=("linear", "none")),
        "tangential": Key("choice", doc="tangential law; auto = coulomb unless every friction is 0",
                          default="auto", choices=("auto", "coulomb", "none")),
        "normal_tension": Key("bool", doc="the viscous normal force may pull (false: f_n clipped at 0); "
                              "auto: the liquid dialect's choice (true when dry)", default="auto", auto=True),
    }),
    "liquid": Table({
        "mode": Key("choice", doc="none: dry; fixed: every first contact gets a bridge of bridge_volume, no "
                    "films; migration: films on the particles feed the bridges", default="none",
                    choices=("none", "fixed", "migration")),
        "dialect": Key("choice", doc="conventions preset (wetdem.dialects)", default="wetdem",
                       choices=tuple(DIALECTS), modes=WET),
        # the live table: a law registered with capillary_laws.register_law is a choice too
        "model": Key("choice", doc="capillary force law (wetdem.capillary_laws)", default="willett-analytic",
                     choices=MODEL_IDS, modes=WET),
        "surface_tension": Key("float", "N/m", "liquid surface tension", 0.0206, positive=True, modes=WET),
        "contact_angle_deg": Key("float", "deg", "contact angle θ, in [0, 90)", 20.0, low=0.0, high=89.999,
                                 modes=WET),
        "bridge_volume": Key("float", "m^3", "fixed mode: volume of every bridge", positive=True,
                             modes=("fixed",)),
        "film_volume": Key("float", "m^3", "migration: initial film volume per particle", low=0.0,
                           modes=("migration",)),
        "water_content": Key("float", "1", "migration: initial film as liquid volume per solid volume "
                             "(instead of film_volume)", low=0.0, modes=("migration",)),
        "film_volumes": Key("floats", "m^3", "migration: initial film volume of each particle, in the particles' "
                            "order (instead of film_volume)", low=0.0, modes=("migration",)),
        "film_file": Key("path", doc="migration: a file of the initial film volume of each particle [m^3], in the "
                         "particles' order: .npy (one 1-D array) or text (one number per line); instead of "
                         "film_volume", modes=("migration",)),
        "max_bridge_volume": Key("float", "m^3", "V_max: largest bridge (migration)", positive=True,
                                 modes=("migration",)),
        "min_film_volume": Key("float", "m^3", "V_min: residual film never shared (migration)", 0.0, low=0.0,
                               modes=("migration",)),
        "rupture": Key("choice", doc="rupture distance; auto: the dialect's", default="auto",
                       choices=("auto", *RUPTURE_IDS), modes=WET),
        "formation": Key("choice", doc="formation rule of film-fed bridges; auto: the dialect's", default="auto",
                         choices=("auto", *FORMATION_RULES), modes=("migration",)),
        "formation_order": Key("choice", doc="batched or sequential formation from the films; auto: the "
                               "dialect's", default="auto", choices=("auto", *FORMATION_ORDERS),
                               modes=("migration",)),
        "rupture_rule": Key("choice", doc="where a ruptured bridge's liquid goes; auto: the dialect's",
                            default="auto", choices=("auto", *RUPTURE_RULES), modes=("migration",)),
        "bridge_fraction": Key("float", "1", "to-bridges: fraction χ of each half spread over the other bridges; "
                               "auto: the dialect's", "auto", low=0.0, high=1.0, auto=True, modes=("migration",)),
        "particle_conserve": Key("bool", doc="a ruptured bridge gives each particle back its own share (what it "
                                 "gave at formation and pushed in since) instead of half (YADE's "
                                 "LiqControl.particleconserve); with to-films, to-bridges, fill-deficits",
                                 default=False, modes=("migration",)),
        "walls": Key("choice", doc="liquid of the analytic walls, one name for all or a list with one per wall "
                     "(wall order: box faces x-, x+, y-, y+, z-, z+ that are not periodic, or the split-bottom "
                     "cell's disc, ring, inner, outer; then [[walls]]): none (no particle-wall bridges); dry "
                     "(bridges fed by the particle's film alone and returned whole to it; fixed mode: V_b); film "
                     "(the wall holds a film store, liquid.wall_film at start, that puts wall_offer into each new "
                     "bridge while it lasts and takes half of a ruptured bridge back); reservoir (as film, with a "
                     "store that never runs out: it holds the net liquid the wall took, negative when it gave)",
                     default="none", choices=tuple(WALL_LIQUIDS), modes=WET, each=True),
        "rough_walls": Key("choice", doc="liquid of the rough-wall particles of a rough split-bottom cell: film "
                           "(they carry films like the grains and follow the pair rules); dry (they hold no liquid: a "
                           "bridge with one is fed by the other particle alone and gives it all back at rupture)",
                           default="film", choices=("film", "dry"), modes=("migration",)),
        "wall_film": Key("float", "m^3", "the liquid a film wall holds at start, one value for all walls or a list "
                         "with one per wall (0 for the walls that are not film walls)", 0.0, low=0.0,
                         modes=("migration",), each=True),
        "wall_offer": Key("float", "m^3", "the liquid a film or reservoir wall puts into each bridge that forms on "
                          "it (a film wall: at most what it holds), one value for all walls or a list with one per "
                          "wall (0 for the walls that are neither)", low=0.0, modes=("migration",), each=True),
        "viscosity": Key("float", "Pa s", "dynamic viscosity eta of the liquid: each bridge (particle-wall: R = r_i) adds "
                         "the lubrication forces, normal -6 pi eta R^2 v_n/s and tangential -6 pi eta R (8/15 ln(R/s) "
                         "+ 0.9588) v_t with R = r_i r_j/(r_i + r_j) (docs/liquid.md, Viscous forces); 0 = none",
                         0.0, low=0.0, modes=WET),
        "evaporation_rate": Key("float", "1/s", "evaporation rate k: every film, bridge and film-wall store loses "
                                "volume as dV/dt = -k V (V e^(-k dt) per step), and the balance counts the "
                                "evaporated liquid (docs/liquid.md, Evaporation); 0 = none", 0.0, low=0.0,
                                modes=("migration",)),
        "viscous_min_gap": Key("float", "m", "smallest gap s_min of the viscous forces: below it and while touching "
                               "they take their value at s_min (the mercurydpm dialect: none there); auto = the "
                               "dialect's ratio times R of each pair (wetdem: 0.001 R)", "auto", positive=True,
                               auto=True, modes=WET),
    }),
    "material": MATERIAL,
    "species": TableList(MATERIAL, "several materials; replaces [material]"),
    "particles": Table({
        "positions": Key("vec3s", "m", "explicit particle centres"),
        "radii": Key("floats", "m", "explicit radii (one per position)"),
        "velocities": Key("vec3s", "m/s", "initial velocities (default 0)"),
        "angular_velocities": Key("vec3s", "rad/s", "initial angular velocities (default 0)"),
        "species": Key("strs", doc="species name per particle (or one name for all)"),
        "kinematic": Key("ints", "1", "indices of the particles that move at their initial velocity and spin "
                         "(particles.velocities, angular_velocities or the start state's; zero: held fixed) "
                         "whatever the forces on them", low=0),
        "count": Key("int", "1", "number of generated particles", low=1, high=10 ** 10),
        "radius_min": Key("float", "m", "generated radii: lower bound", positive=True),
        "radius_max": Key("float", "m", "generated radii: upper bound", positive=True),
        "region": REGION,
        "settle": Key("bool", doc="let generated particles settle before the run", default=False),
        "settle_kinetic_energy": Key("float", "J", "settled when the mean kinetic energy per particle "
                                     "falls below this; auto = 1e-6 m g d", "auto", positive=True, auto=True),
        "settle_max_time": Key("float", "s", "give up settling after this simulated time", 2.0, positive=True),
        "start": Key("path", doc="start from a saved state (.npz written by a run or by settling); "
                     "takes precedence over positions/count"),
    }),
    "geometry": Table({
        "kind": Key("choice", doc="domain", default="none", choices=("none", "box", "split-bottom")),
        "lower": Key("vec3", "m", "box lower corner"),
        "upper": Key("vec3", "m", "box upper corner"),
        "periodic": Key("bools3", doc="box: periodic along x, y, z", default=[False, False, False]),
        "wall_species": Key("str", doc="material of the walls (and of the rough-wall particles); default: the "
                            "first species", default=""),
        "inner_radius": Key("float", "m", "split-bottom: radius R_i of the inner (still) cylinder", positive=True),
        "outer_radius": Key("float", "m", "split-bottom: radius R_o of the outer (rotating) cylinder",
                            positive=True),
        "split_radius": Key("float", "m", "split-bottom: radius R_s of the split in the bottom; the ring "
                            "R_s < r < R_o rotates with the outer cylinder", positive=True),
        "height": Key("float", "m", "split-bottom: height of the cylinder walls (the rough layer covers them up "
                      "to here; generated particles fill up to here before settling)", positive=True),
        "sector_deg": Key("float", "deg", "split-bottom: angle α of the simulated sector (a divisor of 360; "
                          "360 = the full cell, otherwise angular-periodic seams at 0 and α)", 360.0, positive=True,
                          high=360.0),
        "rotation_rate": Key("float", "rev/s", "split-bottom: rotation rate Ω/2π of the outer ring and cylinder "
                             "(give this or rotation_rpm)", low=0.0),
        "rotation_rpm": Key("float", "1/min", "split-bottom: rotation rate in revolutions per minute (instead of "
                            "rotation_rate)", low=0.0),
        "walls": Key("choice", doc="split-bottom: smooth analytic walls, or rough ones (a layer of fixed particles "
                     "that moves with its wall, in front of the analytic wall)", default="smooth",
                     choices=("smooth", "rough")),
        "rough_radius": Key("float", "m", "split-bottom: radius of the rough-wall particles; auto = mean of "
                            "particles.radius_min and radius_max", "auto", positive=True, auto=True),
    }),
    "walls": TableList(WALL, "extra analytic walls"),
    "output": Table({
        "checkpoint": Key("bool", doc="write checkpoint.npz at the end of wetdem run", default=True),
        "checkpoint_interval": Key("float", "s", "simulated time between checkpoints during wetdem run (each "
                                   "rewrites checkpoint.npz and series.nc atomically; wetdem run --resume DIR "
                                   "continues from the last one); auto = a tenth of the duration; 0 = only at the "
                                   "end", "auto", low=0.0, auto=True),
        "fields": Key("bool", doc="write fields.nc (coarse-grained fields, see [fields]) at the end of wetdem run",
                      default=True),
        "vtk_interval": Key("float", "s", "interval of VTK particle snapshots DIR/vtk/particles_NNNN.vtp for "
                            "ParaView (0 = none; needs the vtk extra: pip install -e \".[vtk]\")", 0.0, low=0.0),
    }),
    "fields": Table({
        "coordinates": Key("choice", doc="bins: rz (cylindrical, averaged over the azimuth), xz (averaged over y) "
                           "or xyz; auto = rz for the split-bottom cell, else xz", default="auto",
                           choices=("auto", "rz", "xz", "xyz")),
        "method": Key("choice", doc="coarse-graining: centre (a particle in the bin of its centre), gaussian "
                      "(standard deviation width, cut at 3 width) or lucy (range 2 width)", default="gaussian",
                      choices=("centre", "gaussian", "lucy")),
        "width": Key("float", "m", "kernel width w; auto = the mean particle radius", "auto", positive=True,
                     auto=True),
        "bin_size": Key("float", "m", "bin edge, rounded so that whole bins fill each range; auto = the mean "
                        "particle diameter", "auto", positive=True, auto=True),
        "r_range": Key("floats", "m", "rz: [r_min, r_max]; default: [inner_radius, outer_radius] of the cell "
                       "(else 0 to the outermost particle)"),
        "x_range": Key("floats", "m", "[x_min, x_max]; default: the box (else the particles' extent)"),
        "y_range": Key("floats", "m", "[y_min, y_max]; default: the box (else the particles' extent)"),
        "z_range": Key("floats", "m", "[z_min, z_max]; default: the box, 0 to height in the cell (else the "
                       "particles' extent)"),
        "interval": Key("float", "s", "time between accumulated snapshots; auto = 10 contact times t_c (at most "
                        "simulation.output_interval)", "auto", positive=True, auto=True),
        "start": Key("float", "s", "start of the averaging window, from the start of the run; auto = half the "
                     "run's duration", "auto", low=0.0, auto=True),
        "end": Key("float", "s", "end of the averaging window, from the start of the run; auto = the end of the "
                   "run", "auto", positive=True, auto=True),
        "windows": Key("int", doc="time windows: K > 1 also writes fields_windows.nc, the fields of K equal "
                       "windows of [start, end] along a time dimension (fields.nc keeps the whole window)", default=1,
                       low=1, high=10000),
        "mask_solid_fraction": Key("float", "1", "the per-particle ratios (velocity, omega_ratio, water content, "
                                   "coordination, fabric, friction coefficient, ...) are NaN in bins of a lower solid "
                                   "fraction", 0.05, low=0.0, high=1.0),
        "mask_samples": Key("float", "1", "... or of fewer particle samples (kernel weights of the moving particles "
                            "summed over the snapshots: particle_count)", 10.0, low=0.0),
    }, "coarse-grained fields of wetdem run (fields.nc; docs/fields.md)"),
})


def _suggest(name, valid):
    close = difflib.get_close_matches(name, list(valid), n=1, cutoff=0.5)
    return f"; did you mean '{close[0]}'?" if close else f"; valid keys: {', '.join(sorted(valid))}"


def _is_number(v):
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


def _check_float(path, spec, v):
    if not _is_number(v):
        raise SceneError(path, f"must be a number [{spec.unit}]", v)
    v = float(v)
    if not math.isfinite(v):
        raise SceneError(path, "must be finite", v)
    if spec.positive and v <= 0:
        raise SceneError(path, f"must be > 0 [{spec.unit}]", v)
    if spec.low is not None and v < spec.low:
        raise SceneError(path, f"must be >= {spec.low} [{spec.unit}]", v)
    if spec.high is not None and v > spec.high:
        raise SceneError(path, f"must be <= {spec.high} [{spec.unit}]", v)
    return v


def _check_vec3(path, spec, v):
    if not isinstance(v, (list, tuple)) or len(v) != 3:
        raise SceneError(path, f"must be a list of 3 numbers [{spec.unit}]", v)
    return [_check_float(f"{path}[{i}]", Key("float", spec.unit), x) for i, x in enumerate(v)]


def _check_value(path, spec, v):
    if spec.each and isinstance(v, (list, tuple)):
        if not v:
            raise SceneError(path, "must be one value for every wall or a list with one per wall", v)
        one = replace(spec, each=False)
        return [_check_value(f"{path}[{i}]", one, x) for i, x in enumerate(v)]
    kind = spec.kind
    if spec.auto and v == "auto":
        return v
    if kind == "float":
        return _check_float(path, spec, v)
    if kind == "int":
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Integral):
            raise SceneError(path, "must be an integer", v)
        v = int(v)
        if spec.low is not None and v < spec.low:
            raise SceneError(path, f"must be >= {int(spec.low)}", v)
        if spec.high is not None and v > spec.high:
            raise SceneError(path, f"must be <= {int(spec.high)}", v)
        return v
    if kind == "bool":
        if not isinstance(v, bool):
            raise SceneError(path, "must be true or false", v)
        return v
    if kind in ("str", "path"):
        if not isinstance(v, str):
            raise SceneError(path, "must be a string", v)
        return v
    if kind == "choice":
        if not isinstance(v, str) or v not in spec.choices:
            raise SceneError(path, f"must be one of {', '.join(repr(c) for c in spec.choices)}", v)
        return v
    if kind == "vec3":
        return _check_vec3(path, spec, v)
    if kind == "bools3":
        if not isinstance(v, (list, tuple)) or len(v) != 3 or not all(isinstance(b, bool) for b in v):
            raise SceneError(path, "must be a list of 3 booleans", v)
        return list(v)
    if kind == "floats":
        if not isinstance(v, (list, tuple)) or not v:
            raise SceneError(path, f"must be a non-empty list of numbers [{spec.unit}]", v)
        return [_check_float(f"{path}[{i}]", Key("float", spec.unit, positive=spec.positive, low=spec.low), x)
                for i, x in enumerate(v)]
    if kind == "ints":
        if not isinstance(v, (list, tuple)):
            raise SceneError(path, "must be a list of integers", v)
        return [_check_value(f"{path}[{i}]", Key("int", spec.unit, low=spec.low), x) for i, x in enumerate(v)]
    if kind == "vec3s":
        if not isinstance(v, (list, tuple)) or not v:
            raise SceneError(path, f"must be a non-empty list of [x, y, z] [{spec.unit}]", v)
        return [_check_vec3(f"{path}[{i}]", spec, x) for i, x in enumerate(v)]
    if kind == "strs":
        if isinstance(v, str):
            return v
        if not isinstance(v, (list, tuple)) or not all(isinstance(s, str) for s in v):
            raise SceneError(path, "must be a name or a list of names", v)
        return list(v)
    raise AssertionError(kind)


def _resolve_table(path, table, data):
    if not isinstance(data, dict):
        raise SceneError(path or "scene", "must be a table", data)
    out = {}
    for name, v in data.items():
        sub = f"{path}.{name}" if path else name
        if name not in table.keys:
            raise SceneError(sub, "unknown key" + _suggest(name, table.keys))
        spec = table.keys[name]
        if isinstance(spec, Table):
            out[name] = _resolve_table(sub, spec, v)
        elif isinstance(spec, TableList):
            if not isinstance(v, list):
                raise SceneError(sub, "must be a list of tables", v)
            out[name] = [_resolve_table(f"{sub}[{i}]", spec.table, t) for i, t in enumerate(v)]
        else:
            out[name] = _check_value(sub, spec, v)
    for name, spec in table.keys.items():
        if name in out:
            continue
        sub = f"{path}.{name}" if path else name
        if isinstance(spec, Table):
            out[name] = _resolve_table(sub, spec, {})
        elif isinstance(spec, TableList):
            out[name] = []
        elif spec.required:
            raise SceneError(sub, "is required")
        else:
            out[name] = copy.deepcopy(spec.default)
    return out


def parse_override_value(text):
    """A ``--set`` value: a TOML literal (number, bool, list, quoted string) or else a bare string."""
    if not isinstance(text, str):
        return text
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _apply_override(data, dotted, value):
    parts = dotted.split(".")
    node, table, path = data, SCHEMA, ""
    for part in parts[:-1]:
        path = f"{path}.{part}" if path else part
        spec = table.keys.get(part)
        if not isinstance(spec, Table):
            valid = [k for k, s in table.keys.items() if isinstance(s, Table)]
            raise SceneError(path, "is not a table of the scene" + _suggest(part, valid))
        table = spec
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise SceneError(path, "must be a table", node)
    if value is None:                    # None: back to the key's default (wetdem.study switches liquid modes)
        node.pop(parts[-1], None)
        return
    value = parse_override_value(value)
    spec = table.keys.get(parts[-1])
    if isinstance(spec, Key) and spec.kind == "path" and isinstance(value, str):
        value = os.path.abspath(value)   # a path given on the command line is relative to where it is typed
    node[parts[-1]] = value


@dataclass
class Scene:
    """A validated scene: ``data`` holds every key with its default filled in (SI units)."""

    data: dict
    source: str | None = None
    base_dir: str = "."
    overrides: dict = field(default_factory=dict)

    def __getitem__(self, name):
        return self.data[name]

    @property
    def species(self):
        """The list of species tables ([[species]] if given, else the single [material])."""
        return self.data["species"] or [self.data["material"]]

    def to_toml(self, relative_to=None):
        """The resolved scene as TOML text (written next to every run's outputs). With ``relative_to`` (a
        folder), the files it names (particles.start, liquid.film_file) are written relative to that folder
        where they can be (same drive), so a run folder moved together with those files stays valid."""
        return dumps(self._relative(relative_to))

    def settings(self, relative_to, known=None):
        """The resolved scene as the nested dict an output folder's key is made of: the files it names
        relative to ``relative_to`` (as in ``to_toml``), so the key does not depend on where the folders
        lie, and, with ``known`` (the ``setting_names`` of a recorded run), without the keys outside
        ``known`` that hold their default: a key added since then, at its default, keeps the behaviour the
        run had, so the run stays valid."""
        data = self._relative(relative_to)
        if known is None:
            return data
        known = set(known)
        return {name: ({k: v for k, v in value.items()
                        if f"{name}.{k}" in known or v != SCHEMA.keys[name].keys[k].default}
                       if isinstance(SCHEMA.keys.get(name), Table) else value)
                for name, value in data.items()}

    def _relative(self, relative_to):
        data = self.data
        if relative_to is None:
            return data
        for table, key in PATH_KEYS:
            given = data[table][key]
            if given is None:
                continue
            path = os.path.abspath(os.path.join(self.base_dir, given))
            try:
                given = os.path.relpath(path, os.path.abspath(relative_to))
            except ValueError:          # another drive: only the absolute path names it
                given = path
            data = dict(data, **{table: dict(data[table], **{key: given})})
        return data


def setting_names(settings):
    """The ``table.key`` names of the keys given in ``settings`` (a ``Scene.settings`` dict)."""
    return sorted(f"{name}.{k}" for name, value in settings.items() if isinstance(SCHEMA.keys.get(name), Table)
                  for k, v in value.items() if v is not None)


#: (table, key) of every file a scene names, relative to the scene's folder
PATH_KEYS = tuple((table, key) for table, spec in SCHEMA.keys.items() if isinstance(spec, Table)
                  for key, k in spec.keys.items() if isinstance(k, Key) and k.kind == "path")


def _plain(v):
    """``v`` without the keys whose value is None (they mean 'not given'), numpy scalars as Python ones."""
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items() if x is not None}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


def dumps(data):
    """TOML text for a nested dict (tomli_w); keys whose value is None are left out (they mean 'not
    given'), so ``tomllib.loads(dumps(d))`` gives ``d`` back without them."""
    import tomli_w
    return tomli_w.dumps(_plain(data))


BYTES_PER_PARTICLE = 2000     # memory of one particle in a Simulation: arrays, two neighbour lists, grid (about)


def check_duration(key, duration, dt):
    """SceneError naming ``key`` unless ``duration`` is at least one time step ``dt`` (else no step is run)."""
    if not duration >= dt:
        raise SceneError(key, f"must be at least one time step (dt = {dt:.6g} s); the run would take no step",
                         duration)


def _domain_depths(geo, pos):
    """(names, depths): for each boundary of the domain that stops particles, how far each centre lies inside
    it [m] (negative: outside) — the box faces of its non-periodic axes, or the split-bottom cell's bottom and
    cylinders; empty without geometry."""
    if geo["kind"] == "box":
        names, depths = [], []
        for a in range(3):
            if not geo["periodic"][a]:
                names += [f"the box face {'xyz'[a]} = {geo['lower'][a]:g}", f"the box face {'xyz'[a]} = {geo['upper'][a]:g}"]
                depths += [pos[:, a] - geo["lower"][a], geo["upper"][a] - pos[:, a]]
        return names, depths
    if geo["kind"] == "split-bottom":
        r = np.hypot(pos[:, 0], pos[:, 1])
        return (["the bottom z = 0", f"the inner cylinder r = {geo['inner_radius']:g}",
                 f"the outer cylinder r = {geo['outer_radius']:g}"],
                [pos[:, 2], r - geo["inner_radius"], geo["outer_radius"] - r])
    return [], []


def _check_inside(geo, pos, radii, limit):
    """Every explicit centre inside the domain (a periodic box along its periodic axes too; the cell's
    sector), none overlapping a boundary by more than ``limit`` of its radius (0: no overlap limit)."""
    where = "particles.positions"
    if geo["kind"] == "box":
        for a in range(3):
            if geo["periodic"][a]:
                bad = np.flatnonzero((pos[:, a] < geo["lower"][a]) | (pos[:, a] >= geo["upper"][a]))
                if len(bad):
                    raise SceneError(f"{where}[{bad[0]}]", f"outside the periodic box along {'xyz'[a]} "
                                     f"([{geo['lower'][a]:g}, {geo['upper'][a]:g}) m)", pos[bad[0]].tolist())
    if geo["kind"] == "split-bottom" and geo["sector_deg"] < 360.0:
        phi = np.degrees(np.arctan2(pos[:, 1], pos[:, 0]))
        bad = np.flatnonzero((phi < 0.0) | (phi >= geo["sector_deg"]))
        if len(bad):
            raise SceneError(f"{where}[{bad[0]}]", f"outside the sector 0 <= phi < geometry.sector_deg = "
                             f"{geo['sector_deg']:g} deg of the cell", pos[bad[0]].tolist())
    for name, depth in zip(*_domain_depths(geo, pos)):
        out = np.flatnonzero(depth < 0.0)
        if len(out):
            raise SceneError(f"{where}[{out[0]}]", f"the centre lies outside {name} m", pos[out[0]].tolist())
        ratio = (radii - depth) / radii
        over = np.flatnonzero(ratio > limit) if limit > 0 else []
        if len(over):
            i = over[0]
            raise SceneError(f"{where}[{i}]", f"overlaps {name} m by {ratio[i]:.3g} of its radius (limit "
                             f"simulation.max_overlap = {limit:g})")


def _overlapping_pairs(geo, pos, radii):
    """(i, j, overlap / smaller radius) of every pair of explicit particles that overlap (i < j, sorted),
    by a cKDTree search; a periodic box's axes wrap."""
    from scipy.spatial import cKDTree
    reach = 2.0 * float(radii.max())
    if geo["kind"] == "box" and any(geo["periodic"]):
        lower = np.array(geo["lower"], float)
        length = np.array(geo["upper"], float) - lower
        origin = np.where(geo["periodic"], lower, np.minimum(pos.min(axis=0), lower))
        span = pos.max(axis=0) - origin + 2.0 * reach + 1.0      # a non-periodic axis never wraps
        box = np.where(geo["periodic"], length, span)
        shifted = pos - origin
        tree = cKDTree(np.clip(shifted, 0.0, np.nextafter(box, 0.0)), boxsize=box)
    else:
        tree = cKDTree(pos)
    pairs = tree.query_pairs(reach, output_type="ndarray")
    if not len(pairs):
        return pairs, np.zeros(0)
    i, j = pairs[:, 0], pairs[:, 1]
    delta = np.abs(pos[i] - pos[j])
    if geo["kind"] == "box":
        length = np.array(geo["upper"], float) - np.array(geo["lower"], float)
        wrap = np.array(geo["periodic"], bool)
        delta[:, wrap] = np.minimum(delta[:, wrap], length[wrap] - delta[:, wrap])
    ratio = (radii[i] + radii[j] - np.linalg.norm(delta, axis=1)) / np.minimum(radii[i], radii[j])
    keep = ratio > 0.0
    order = np.lexsort((pairs[keep, 0], pairs[keep, 1]))
    return pairs[keep][order], ratio[keep][order]


def _check_positions(d):
    """Explicit particles.positions: inside the domain (:func:`_check_inside`), no two centres coincident,
    no pair overlapping by more than simulation.max_overlap of the smaller radius (0: only coincidence)."""
    geo, parts = d["geometry"], d["particles"]
    pos, radii = np.array(parts["positions"], float), np.array(parts["radii"], float)
    limit = d["simulation"]["max_overlap"]
    _check_inside(geo, pos, radii, limit)
    pairs, ratio = _overlapping_pairs(geo, pos, radii)
    for (i, j), x in zip(pairs, ratio):
        small = min(radii[i], radii[j])
        if x * small >= radii[i] + radii[j]:
            raise SceneError(f"particles.positions[{j}]", f"has the same centre as particles.positions[{i}]",
                             pos[j].tolist())
        if limit > 0 and x > limit:
            raise SceneError(f"particles.positions[{j}]", f"overlaps particles.positions[{i}] by {x:.3g} of the "
                             f"smaller radius (limit simulation.max_overlap = {limit:g})")


def _check_consistency(d, base_dir):
    sim, parts, geo = d["simulation"], d["particles"], d["geometry"]
    if isinstance(sim["dt"], float) and sim["dt"] >= sim["duration"] * 1e6:
        raise SceneError("simulation.dt", "is absurdly large compared with the duration", sim["dt"])
    if isinstance(sim["dt"], float):
        check_duration("simulation.duration", sim["duration"], sim["dt"])
    names = [s["name"] for s in (d["species"] or [d["material"]])]
    if len(set(names)) != len(names):
        raise SceneError("species", "names must be unique", names)
    started = parts["start"] is not None
    explicit = parts["positions"] is not None and not started
    generated = parts["count"] is not None and not started and not explicit
    if parts["positions"] is not None and parts["count"] is not None and not started:
        raise SceneError("particles", "give either positions (with radii) or count (with radius_min, radius_max)")
    if sum((explicit, generated, started)) != 1:
        raise SceneError("particles", "give exactly one of positions (with radii), count (with radius_min, "
                         "radius_max) or start")
    if explicit:
        n = len(parts["positions"])
        if parts["radii"] is None:
            raise SceneError("particles.radii", "is required with particles.positions")
        for key in ("radii", "velocities", "angular_velocities"):
            if parts[key] is not None and len(parts[key]) != n:
                raise SceneError(f"particles.{key}", f"must have one entry per position ({n})",
                                 f"{len(parts[key])} entries")
        for i, r in enumerate(parts["radii"]):
            if r <= 0:
                raise SceneError(f"particles.radii[{i}]", "must be > 0 [m]", r)
    if generated:
        for key in ("radius_min", "radius_max"):
            if parts[key] is None:
                raise SceneError(f"particles.{key}", "is required with particles.count")
        from .memory import check_fits
        check_fits("particles.count", parts["count"] * BYTES_PER_PARTICLE, f"{parts['count']} particles",
                   parts["count"])
        if parts["radius_min"] > parts["radius_max"]:
            raise SceneError("particles.radius_min", f"must not exceed radius_max ({parts['radius_max']})",
                             parts["radius_min"])
        reg = parts["region"]
        if reg["kind"] == "annulus":
            if reg["radius_outer"] is None or reg["height"] is None:
                raise SceneError("particles.region", "an annulus needs radius_outer and height")
            if reg["radius_inner"] >= reg["radius_outer"]:
                raise SceneError("particles.region.radius_inner", "must be < radius_outer", reg["radius_inner"])
    if started:
        path = os.path.join(base_dir, parts["start"])
        if not os.path.isfile(path):
            raise SceneError("particles.start", "file not found", parts["start"])
    film_file = d["liquid"]["film_file"]
    if film_file is not None and not os.path.isfile(os.path.join(base_dir, film_file)):
        raise SceneError("liquid.film_file", "file not found", film_file)
    kinematic = parts["kinematic"] or []
    if len(set(kinematic)) != len(kinematic):
        raise SceneError("particles.kinematic", "lists a particle twice", kinematic)
    if explicit and kinematic and max(kinematic) >= len(parts["positions"]):
        raise SceneError("particles.kinematic", f"indices must lie in 0..{len(parts['positions']) - 1} (one per "
                         "position)", max(kinematic))
    spec = parts["species"]
    if spec is not None:
        for s in ([spec] if isinstance(spec, str) else spec):
            if s not in names:
                raise SceneError("particles.species", f"unknown species; known: {', '.join(names)}", s)
        if explicit and not isinstance(spec, str) and len(spec) != len(parts["positions"]):
            raise SceneError("particles.species", "must be one name or one per position", len(spec))
    if geo["kind"] == "box":
        for key in ("lower", "upper"):
            if geo[key] is None:
                raise SceneError(f"geometry.{key}", "is required for a box")
        for a in range(3):
            if geo["upper"][a] <= geo["lower"][a]:
                raise SceneError(f"geometry.upper[{a}]", f"must exceed lower[{a}] = {geo['lower'][a]}",
                                 geo["upper"][a])
    elif any(geo["periodic"]):
        raise SceneError("geometry.periodic", "needs geometry.kind = 'box'", geo["periodic"])
    if geo["kind"] == "split-bottom":
        from .geometry.split_bottom import check_geometry
        check_geometry(geo)
        reg = parts["region"]
        if generated and (reg["kind"] != "box" or reg["lower"] is not None or reg["upper"] is not None):
            raise SceneError("particles.region", "the split-bottom cell is filled over its whole sector up to "
                             "geometry.height; leave the region out")
        if geo["sector_deg"] < 360.0:
            for i, w in enumerate(d["walls"]):
                symmetric = (w["type"] == "cylinder" and w["axis"][:2] == [0.0, 0.0] and w["point"][:2] == [0.0, 0.0]) or \
                            (w["type"] == "plane" and w["normal"][:2] == [0.0, 0.0] and w["velocity"][:2] == [0.0, 0.0])
                if not symmetric:
                    raise SceneError(f"walls[{i}]", "a sector cell accepts only walls symmetric about its z axis "
                                     "(planes normal to z, cylinders on the axis)")
    for key in ("wall_species",):
        if geo[key] and geo[key] not in names:
            raise SceneError(f"geometry.{key}", f"unknown species; known: {', '.join(names)}", geo[key])
    for i, w in enumerate(d["walls"]):
        if w["species"] and w["species"] not in names:
            raise SceneError(f"walls[{i}].species", f"unknown species; known: {', '.join(names)}", w["species"])
        if w["type"] == "cylinder" and w["radius"] is None:
            raise SceneError(f"walls[{i}].radius", "is required for a cylinder")
        vec = w["normal"] if w["type"] == "plane" else w["axis"]
        if sum(x * x for x in vec) == 0.0:
            raise SceneError(f"walls[{i}].{'normal' if w['type'] == 'plane' else 'axis'}",
                             "must not be the zero vector", vec)
    if explicit:
        _check_positions(d)


def keys_without_effect(mode):
    """The [liquid] keys that do nothing with ``liquid.mode = mode`` (their SCHEMA ``modes`` leave it out)."""
    return [name for name, spec in SCHEMA.keys["liquid"].keys.items() if spec.modes and mode not in spec.modes]


def check_mode_keys(table):
    """SceneError for a [liquid] key given a value other than its default when the chosen mode ignores it
    (a resolved scene, written back with every default, passes)."""
    mode = table["mode"]
    for name in keys_without_effect(mode):
        spec = SCHEMA.keys["liquid"].keys[name]
        if table[name] != spec.default:
            where = " or ".join(f"'{m}'" for m in spec.modes)
            raise SceneError(f"liquid.{name}", f"has no effect with liquid.mode = '{mode}' (it acts with "
                             f"liquid.mode = {where}: {spec.doc}); remove it", table[name])


def wall_liquids(scene):
    """The analytic walls (``wetdem.geometry.walls.wall_tables`` order) as four lists: their names, their
    liquid (liquid.walls), their film at start [m^3] (liquid.wall_film) and their offer [m^3]
    (liquid.wall_offer, 0 where not given); each key is one value for all walls or a list with one per wall
    (SceneError naming the key when a list's length is not the number of walls)."""
    names = [w["name"] for w in wall_tables(scene)]
    table = scene["liquid"]

    def each(key, default):
        value = table[key]
        if value is None:
            value = default
        if not isinstance(value, list):
            return [value] * len(names)
        if len(value) != len(names):
            raise SceneError(f"liquid.{key}", f"lists {len(value)} values for the scene's {len(names)} walls "
                             f"({', '.join(names) or 'none'}): give one per wall, or one value for all", value)
        return value
    return names, each("walls", "none"), each("wall_film", 0.0), each("wall_offer", 0.0)


def check_wall_liquid(scene):
    """liquid.walls, wall_film, wall_offer and rough_walls against the mode, the geometry and each other, wall
    by wall (SceneError naming the key, and the wall where the keys are lists)."""
    table, geo = scene["liquid"], scene["geometry"]
    if table["rough_walls"] == "dry" and not (geo["kind"] == "split-bottom" and geo["walls"] == "rough"):
        raise SceneError("liquid.rough_walls", "has no effect without rough-wall particles (geometry.kind = "
                         "'split-bottom' with geometry.walls = 'rough'); remove it", table["rough_walls"])
    names, kinds, films, offers = wall_liquids(scene)

    def key(name, w):
        value = table[name]
        return f"liquid.{name}[{w}]" if isinstance(value, list) else f"liquid.{name}"
    for w, (name, kind, film, offer) in enumerate(zip(names, kinds, films, offers)):
        wall = f" (wall {name})" if isinstance(table["walls"], list) else ""
        if kind in ("film", "reservoir"):
            if table["mode"] != "migration":
                raise SceneError(key("walls", w), f"'{kind}'{wall} needs films (liquid.mode = 'migration'); "
                                 "fixed-volume bridges take no liquid from a wall: use 'dry' or 'none'", kind)
            if table["wall_offer"] is None:
                raise SceneError("liquid.wall_offer", f"is required with liquid.walls = '{kind}'{wall}: the liquid "
                                 "[m^3] a wall puts into each bridge that forms on it")
            if offer <= 0.0:
                raise SceneError(key("wall_offer", w), f"must be > 0 for a {kind} wall{wall} [m^3]", offer)
        elif offer != 0.0:
            raise SceneError(key("wall_offer", w), f"has no effect with liquid.walls = '{kind}'{wall} (film or "
                             "reservoir walls only); remove it" + (" or give 0" if wall else ""), offer)
        if kind != "film" and film != 0.0:
            raise SceneError(key("wall_film", w), f"has no effect with liquid.walls = '{kind}'{wall} (film walls "
                             "only); remove it" + (" or give 0" if wall else ""), film)


#: the [liquid] keys that give the initial films in migration mode (exactly one of them)
FILM_KEYS = ("film_volume", "water_content", "film_volumes", "film_file")


def check_liquid_table(scene):
    """Consistency of [liquid] beyond the per-key checks (raises SceneError naming the key): no key the mode
    ignores, the volumes each mode needs."""
    table = scene["liquid"]
    mode = table["mode"]
    check_mode_keys(table)
    if mode == "none":
        return
    if table["viscous_min_gap"] != "auto" and table["viscosity"] == 0.0:
        raise SceneError("liquid.viscous_min_gap", "has no effect without viscous forces (liquid.viscosity = 0); "
                         "remove it or give liquid.viscosity [Pa s]", table["viscous_min_gap"])
    check_wall_liquid(scene)
    if mode == "fixed" and not table["bridge_volume"]:
        raise SceneError("liquid.bridge_volume", "must be > 0 [m^3] in fixed mode", table["bridge_volume"])
    if mode == "migration":
        given = [name for name in FILM_KEYS if table[name] is not None]
        if len(given) > 1:
            raise SceneError(f"liquid.{given[1]}", f"give one of {', '.join(FILM_KEYS)}, not both {given[0]} and "
                             f"{given[1]}")
        if not given:
            raise SceneError("liquid.film_volume", "migration mode needs film_volume [m^3], water_content [1], "
                             "film_volumes [m^3 each] or film_file")
        parts = scene["particles"]
        if table["film_volumes"] is not None and parts["positions"] is not None and parts["start"] is None \
                and len(table["film_volumes"]) != len(parts["positions"]):
            raise SceneError("liquid.film_volumes", f"must have one entry per position ({len(parts['positions'])})",
                             f"{len(table['film_volumes'])} entries")
        sw, dialect = resolved_switches(table)
        if not dialect.max_bridge_volume_factor and not table["max_bridge_volume"]:
            raise SceneError("liquid.max_bridge_volume", "must be > 0 [m^3] in migration mode",
                             table["max_bridge_volume"])
        if sw["formation"] == "cap-share" and sw["rupture_rule"] in ("to-bridges", "fill-deficits"):
            raise SceneError("liquid.rupture_rule", "cannot push liquid into other bridges with cap-share formation, "
                             "whose shares follow each particle's liquid (the pushed liquid would go straight back); "
                             "use to-films, own-share or proportional-exchange", sw["rupture_rule"])
        if table["particle_conserve"] and sw["rupture_rule"] == "proportional-exchange":
            raise SceneError("liquid.particle_conserve", "gives each particle its own share back, which "
                             "proportional-exchange replaces by the r³ split; use to-films, to-bridges or "
                             "fill-deficits", True)


def read_toml(path, key):
    """The TOML file at ``path`` as a dict; a missing file, a folder, an unreadable file, text that is not
    UTF-8 or not TOML is a SceneError naming ``key`` and the path."""
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise SceneError(key, "file not found", path) from None
    except IsADirectoryError:
        raise SceneError(key, "is a folder, not a TOML file", path) from None
    except OSError as exc:
        raise SceneError(key, f"cannot be read: {exc.strerror or exc}", path) from None
    except UnicodeDecodeError as exc:
        raise SceneError(key, f"is not UTF-8 text (byte {exc.start}: {exc.object[exc.start:exc.start + 1]!r})",
                         path) from None
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(key, f"is not valid TOML: {exc}", path) from None


def _leave_out_for_mode(data, overrides):
    """An override of liquid.mode (``--set liquid.mode=fixed`` on a migration scene): the [liquid] keys of
    the scene itself that the new mode ignores are left out, with one warning naming them; keys the
    overrides give themselves are checked as usual (a key without effect there is refused)."""
    mode = parse_override_value(overrides["liquid.mode"])
    table = data.get("liquid")
    if not isinstance(table, dict) or mode not in SCHEMA.keys["liquid"].keys["mode"].choices:
        return
    dropped = [name for name in keys_without_effect(mode) if name in table and f"liquid.{name}" not in overrides]
    for name in dropped:
        table.pop(name)
    if dropped:
        import warnings
        warnings.warn(f"liquid.mode = '{mode}' (an override): the scene's {', '.join('liquid.' + n for n in dropped)} "
                      "have no effect in that mode and are left out", stacklevel=3)


def load_scene(source, overrides=None, base_dir=None):
    """Load and validate a scene from a TOML path or a dict; ``overrides`` is a flat dict of dotted keys.
    Relative paths in the scene (particles.start) are relative to the scene file's folder; for a dict,
    to ``base_dir`` (default: the current folder; a Scene passed again keeps its own)."""
    if isinstance(source, Scene):
        base_dir = source.base_dir if base_dir is None else base_dir
        source = _plain(source.data)          # None: not given
    if isinstance(source, (str, os.PathLike)):
        path = os.fspath(source)
        data = read_toml(path, "scene")
        base_dir, name = os.path.dirname(os.path.abspath(path)), path
    elif isinstance(source, dict):
        data, name = copy.deepcopy(source), None
        base_dir = "." if base_dir is None else os.fspath(base_dir)
    else:
        raise SceneError("scene", "must be a TOML path or a dict", type(source).__name__)
    overrides = dict(overrides or {})
    if "liquid.mode" in overrides:
        _leave_out_for_mode(data, overrides)
    for dotted, value in overrides.items():
        _apply_override(data, dotted, value)
    resolved = _resolve_table("", SCHEMA, data)
    _check_consistency(resolved, base_dir)
    check_liquid_table(resolved)
    from .fields import check_fields_table
    check_fields_table(resolved)
    return Scene(resolved, name, base_dir, overrides)
