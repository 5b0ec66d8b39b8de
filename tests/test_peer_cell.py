"""The split-bottom cell in the peers (wetdem/peers/cell.py, cell_liggghts.py, cell_yade.py): the whole cell
built from a sector, its wall meshes, the read-back of snapshots into wetdem's fields, the scenes each peer
refuses, and the study's [peers] table.

The replicated cell is checked against the sector it comes from (its touching pairs against wetdem's own
contact list, its fields against the sector's fields on the same bins); the peer runs themselves are skipped
where LIGGGHTS (Debian package ``liggghts``) or YADE (``yade``) is not installed.
"""
import json
import math
import os
import re
import shutil

import numpy as np
import pytest

import wetdem
from wetdem.errors import SceneError
from wetdem.fields import FieldAccumulator, fields_dataset, grid_for
from wetdem.io.state_file import load_state, save_state
from wetdem.peers import cell, cell_liggghts
from wetdem.state import NO_IMAGE

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MINI = os.path.join(ROOT, "models", "split-bottom-mini.toml")
SMALL = {"particles.count": 400, "liquid.mode": "none", "particles.settle_max_time": 0.1, "simulation.progress": False,
         "simulation.threads": 1}


@pytest.fixture(scope="module")
def settled(tmp_path_factory):
    """A small dry mini-cell sector, settled (walls at rest) and saved: (simulation, state file)."""
    with pytest.warns(UserWarning):
        sim = wetdem.Simulation(wetdem.load_scene(MINI, SMALL))
    path = tmp_path_factory.mktemp("cell") / "settled.npz"
    save_state(str(path), sim)
    return sim, path


def test_whole_cell_holds_the_sector_and_its_seam_contacts(settled):
    """8 turned copies of the 45° sector: the copy k is the sector turned by k·45°, the rough grains keep their
    wall's motion, and the touching pairs found by distance alone in the whole cell are 8 × the sector's
    touching pairs (those across the seams included) that hold a free grain."""
    _, path = settled
    state = load_state(str(path))
    alpha = math.radians(45.0)
    pos, vel, radii, kind = cell.full_cell(state, alpha)
    n = len(state["radii"])
    assert len(radii) == 8 * n
    c, s = math.cos(3 * alpha), math.sin(3 * alpha)
    x, y = state["positions"][:, 0], state["positions"][:, 1]
    np.testing.assert_allclose(pos[3 * n:4 * n, 0], c * x - s * y, rtol=0, atol=1e-15)
    np.testing.assert_allclose(pos[3 * n:4 * n, 2], state["positions"][:, 2], rtol=0, atol=0)
    carrier = np.tile(state["carrier"], 8)
    assert np.all((kind == cell.FREE) == (carrier < 0))
    assert np.all(kind[(carrier == 1) | (carrier == 3)] == cell.TURNING)
    assert np.all(kind[(carrier == 0) | (carrier == 2)] == cell.STILL)
    start, partner, _ = cell.touching_pairs(pos, radii)
    i = np.repeat(np.arange(len(radii)), np.diff(start))
    with_free = (kind[i] == cell.FREE) | (kind[partner] == cell.FREE)
    a, b = state["pairs"][state["pair_touch"] > 0].T                  # wetdem's list, seam images included
    sector = int(np.sum((state["carrier"][a] < 0) | (state["carrier"][b] < 0)))
    assert np.any(state["pair_image"][state["pair_touch"] > 0] != NO_IMAGE)       # some cross a seam
    assert sector > 100 and int(with_free.sum()) == 8 * sector


def test_meshes_follow_the_walls_within_their_sag(tmp_path):
    """Every vertex lies on its circle; the facets around keep the chords within MESH_SAG of the circle and
    are a multiple of 8; the disc's facets cover its area to the polygon's (1 − cos π/n) and none is thinner
    than MESH_ASPECT allows."""
    geo = {"inner_radius": 0.009, "split_radius": 0.0425, "outer_radius": 0.055, "height": 0.055}
    for radius in (0.009, 0.0425, 0.055):
        n = cell.facets_around(radius)
        assert n % 8 == 0 and radius * (1 - math.cos(math.pi / n)) <= cell.MESH_SAG
    disc = cell._annulus(geo["inner_radius"], geo["split_radius"])
    r = np.hypot(disc[..., 0], disc[..., 1])
    assert np.all(np.isclose(r, geo["inner_radius"]) | (r > geo["inner_radius"])) and r.max() <= geo["split_radius"] * (1 + 1e-12)
    area = 0.5 * np.linalg.norm(np.cross(disc[:, 1] - disc[:, 0], disc[:, 2] - disc[:, 0]), axis=1)
    n = cell.facets_around(geo["split_radius"])
    exact = math.pi * (geo["split_radius"] ** 2 - geo["inner_radius"] ** 2)
    assert area.sum() == pytest.approx(exact * math.sin(2 * math.pi / n) / (2 * math.pi / n), rel=1e-9)
    sides = np.linalg.norm(disc - np.roll(disc, 1, axis=1), axis=2)
    assert np.max(sides.max(axis=1) / sides.min(axis=1)) <= 1.05 * cell.MESH_ASPECT * math.sqrt(2)
    outer = cell._cylinder(geo["outer_radius"], geo["height"])
    np.testing.assert_allclose(np.hypot(outer[..., 0], outer[..., 1]), geo["outer_radius"], rtol=1e-12)
    cell_liggghts.write_meshes(tmp_path, cell.wall_facets(geo))
    assert sorted(p.name for p in tmp_path.glob("*.stl")) == ["disc.stl", "outer.stl", "ring.stl"]
    assert (tmp_path / "disc.stl").read_text().count("endfacet") == len(disc)


def _write_dump(path, pos, vel, radii, kind, step=0, content=None):
    order = np.random.default_rng(0).permutation(len(radii))        # the reader sorts by id
    head = ["ITEM: TIMESTEP", str(step), "ITEM: NUMBER OF ATOMS", str(len(radii)), "ITEM: BOX BOUNDS ff ff ff",
            "-1 1", "-1 1", "-1 1", "ITEM: ATOMS id type x y z vx vy vz radius"
            + ("" if content is None else " f_surfaceLiquidContent")]
    extra = (lambda i: ()) if content is None else (lambda i: (content[i],))
    rows = [f"{i + 1} {kind[i]} " + " ".join(f"{v:.17g}" for v in (*pos[i], *vel[i], radii[i], *extra(i)))
            for i in order]
    path.write_text("\n".join(head + rows) + "\n")


def test_whole_cell_fields_are_the_sectors(settled, tmp_path):
    """A dump of the whole cell read back and binned on the sector's grid widened to 2π gives the sector's own
    fields (wetdem's accumulator on the simulation, with the same films): solid fraction, velocity, P(Z) and water
    content to round-off; the dump's liquid content per solid volume becomes each particle's liquid."""
    sim, path = settled
    state = load_state(str(path))
    rng = np.random.default_rng(3)
    state = dict(state, velocities=rng.normal(0.0, 0.01, state["velocities"].shape))
    sim.particles.velocities = state["velocities"]
    pos, vel, radii, kind = cell.full_cell(state, math.radians(45.0))
    content = np.tile(rng.uniform(0.0, 0.02, len(state["radii"])), 8)
    _write_dump(tmp_path / "dump.0.txt", pos, vel, radii, kind, content=content)
    step, d = cell_liggghts.read_dump(tmp_path / "dump.0.txt")
    assert step == 0 and np.array_equal(d["id"], np.arange(1, len(radii) + 1))
    np.testing.assert_array_equal(d["x"], pos)
    np.testing.assert_allclose(d["liquid"], content * 4.0 / 3.0 * math.pi * radii ** 3, rtol=1e-15)
    grid = grid_for(sim)
    whole = cell.cell_fields([d], cell.whole_turn_grid(grid), 2000.0, 0.1, 0.0, 1.0, 1.0)
    acc = FieldAccumulator(grid, len(sim.P.radius))
    acc.add_simulation(sim)
    own = fields_dataset(grid, acc, omega=0.1, t_start=0.0, t_end=1.0, interval=1.0)
    film = d["liquid"][:len(state["radii"])][sim.P.ids]        # the user's order → the stored order
    wet = FieldAccumulator(grid, len(sim.P.radius))
    wet.add(sim.P.pos, sim.P.vel, sim.P.radius, sim.P.inv_mass, film=film, start=sim.NL.start, partner=sim.NL.j,
            image=sim.NL.image, touch=sim.NL.touch, rotation=sim.periodic.rotation, shift=sim.periodic.shift)
    own["water_content"] = fields_dataset(grid, wet, omega=0.1, t_start=0.0, t_end=1.0, interval=1.0)["water_content"]
    assert np.nanmax(own["water_content"].values) > 0.005
    for name in ("solid_fraction", "velocity", "contact_number_probability", "water_content"):
        a, b = whole[name].values, own[name].values
        ok = np.isfinite(b)
        assert np.array_equal(np.isfinite(a), ok), name
        np.testing.assert_allclose(a[ok], b[ok], rtol=1e-9, atol=1e-12, err_msg=name)


@pytest.mark.skipif(shutil.which("liggghts") is None, reason="LIGGGHTS not installed")
def test_liggghts_runs_the_cell(settled, tmp_path):
    """LIGGGHTS runs the whole cell from the sector's state for a few steps and writes fields on the wetdem
    run's grid; a second call with the same inputs leaves the folder as it is, other inputs are refused."""
    _, path = settled
    over = dict(SMALL, **{"fields.start": 0.0004, "fields.end": 0.0008, "fields.interval": 0.0002})
    out = tmp_path / "lig"
    done = cell.run_cell(MINI, path, out, over, duration=0.0008)
    assert done["n_atoms"] == 8 * len(load_state(str(path))["radii"]) and done["snapshots"] >= 2
    assert json.loads((out / "done.json").read_text())["key"] == done["key"]
    import xarray as xr
    with xr.open_dataset(out / "fields.nc") as ds:
        sf = ds["solid_fraction"].values
        assert np.nanmax(sf) > 0.3 and ds.attrs["code"].startswith("LIGGGHTS")
    assert cell.run_cell(MINI, path, out, over, duration=0.0008) == done
    with pytest.raises(FileExistsError, match="other inputs"):
        cell.run_cell(MINI, path, out, over, duration=0.0006)


WET_LIGGGHTS = {"liquid.mode": "migration", "liquid.dialect": "liggghts", "liquid.model": "soulie",
                "liquid.water_content": 0.01, "liquid.max_bridge_volume": 1e-10}
FIXED_YADE = {"liquid.mode": "fixed", "liquid.dialect": "yade", "liquid.bridge_volume": 2e-11}


@pytest.mark.skipif(shutil.which("liggghts") is None, reason="LIGGGHTS not installed")
def test_liggghts_runs_the_migration_cell(settled, tmp_path):
    """LIGGGHTS runs the whole cell with easo films for a few steps: every atom starts with the scene's water
    content, the liquid read back from each dump (full precision) adds up to that content times the solid
    volume, and the water content binned from the dumps stays at that number (a few bridges rupture and re-share
    their liquid by r^3 within these steps)."""
    _, path = settled
    over = dict(SMALL, **WET_LIGGGHTS, **{"fields.start": 0.0004, "fields.end": 0.0008, "fields.interval": 0.0002})
    out = tmp_path / "wet"
    done = cell.run_cell(MINI, path, out, over, duration=0.0008, code="liggghts")
    assert done["liquid"] == "migration" and done["dialect"] == "liggghts"
    for dump in sorted(out.glob("dump.*.txt")):
        d = cell_liggghts.read_dump(dump)[1]
        assert d["liquid"].sum() == pytest.approx(0.01 * np.sum(4.0 / 3.0 * math.pi * d["radius"] ** 3), rel=1e-12)
    import xarray as xr
    with xr.open_dataset(out / "fields.nc") as ds:
        wc = ds["water_content"].values
    assert np.isfinite(wc).sum() > 10
    np.testing.assert_allclose(wc[np.isfinite(wc)], 0.01, rtol=1e-3)


@pytest.mark.skipif(shutil.which("yade") is None, reason="YADE not installed")
@pytest.mark.parametrize("liquid", [{}, FIXED_YADE], ids=["dry", "fixed"])
def test_yade_runs_the_cell(settled, tmp_path, liquid):
    """YADE runs the whole cell (facet walls, kinematic rough grains) for a few steps, dry and with fixed 20 nl
    bridges (bridges on the touching pairs), and writes fields on the wetdem run's grid; no free grain leaves
    the cell (the run raises if one does), the same inputs leave the folder as it is."""
    _, path = settled
    over = dict(SMALL, **liquid, **{"fields.start": 0.0004, "fields.end": 0.0008, "fields.interval": 0.0002})
    out = tmp_path / "yade"
    done = cell.run_cell(MINI, path, out, over, duration=0.0008, code="yade")
    assert done["n_atoms"] == 8 * len(load_state(str(path))["radii"]) and done["snapshots"] == 3
    assert (done["bridges_at_end"] > 100) == bool(liquid)
    import xarray as xr
    with xr.open_dataset(out / "fields.nc") as ds:
        assert np.nanmax(ds["solid_fraction"].values) > 0.3 and ds.attrs["code"].startswith("YADE")
        assert f'start = "{os.path.relpath(path, out)}"' in ds.attrs["scene"]        # no machine path
        assert str(path.parent) not in ds.attrs["scene"]
    assert str(tmp_path) not in (out / "done.json").read_text()
    assert cell.run_cell(MINI, path, out, over, duration=0.0008, code="yade") == done


@pytest.mark.parametrize("code, over, key", [
    ("liggghts", FIXED_YADE, "liquid.mode"),
    ("yade", WET_LIGGGHTS, "liquid.mode"),
    ("liggghts", dict(WET_LIGGGHTS, **{"liquid.dialect": "wetdem"}), "liquid.dialect"),
    ("liggghts", dict(WET_LIGGGHTS, **{"liquid.model": "willett-analytic"}), "liquid.model"),
    ("liggghts", dict(WET_LIGGGHTS, **{"liquid.walls": "dry"}), "liquid.walls"),
    ("liggghts", dict(WET_LIGGGHTS, **{"liquid.rough_walls": "dry"}), "liquid.rough_walls"),
    ("liggghts", dict(WET_LIGGGHTS, **{"liquid.water_content": None, "liquid.film_volume": 1e-11}),
     "liquid.water_content"),
    ("liggghts", dict(WET_LIGGGHTS, **{"liquid.evaporation_rate": 0.1}), "liquid.evaporation_rate"),
    ("yade", dict(FIXED_YADE, **{"liquid.model": "rabinovich"}), "liquid.model"),
    ("yade", dict(FIXED_YADE, **{"liquid.viscosity": 1e-3}), "liquid.viscosity"),
    ("yade", dict(FIXED_YADE, **{"liquid.rupture": "lian"}), "liquid.rupture"),
])
def test_peers_refuse_what_they_do_not_compute(code, over, key):
    """A scene the peer would compute otherwise than wetdem is refused with one line naming the key."""
    scene = wetdem.load_scene(MINI, dict(SMALL, **over))
    with pytest.raises(SceneError, match=f"^{re.escape(key)}: {code} cannot run this"):
        cell.peer_liquid(code, scene)


def test_peer_liquid_settings():
    """The settings each peer gets: LIGGGHTS' liquid content is the water content, its interaction range 1 + the
    dialect's rupture cap; YADE gets the bridge volume and its name for Willett's law."""
    lig = cell.peer_liquid("liggghts", wetdem.load_scene(MINI, dict(SMALL, **WET_LIGGGHTS)))
    assert lig["surface_liquid_content"] == 0.01 and lig["max_separation_ratio"] == pytest.approx(1.1, rel=1e-15)
    yade = cell.peer_liquid("yade", wetdem.load_scene(MINI, dict(SMALL, **FIXED_YADE)))
    assert yade == {"bridge_volume": 2e-11, "surface_tension": 0.0206, "contact_angle_deg": 20.0,
                    "model": "Willett_analytic"}
    assert cell.peer_liquid("yade", wetdem.load_scene(MINI, SMALL)) is None


def _study(tmp_path, peers):
    text = (f'[study]\nname = "p"\nscene = "{MINI}"\nout = "out"\nduration = 0.1\nseeds = [1, 2]\n'
            '[study.set]\n"fields.bin_size" = 0.0022\n"fields.width" = 0.0011\n"fields.z_range" = [0.0, 0.0264]\n'
            '[sweep]\nbridge_volume = [0.0]\n' + peers)
    path = tmp_path / "study.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("peers, key", [
    ('[peers]\nyade = ["dry-mercurydpm"]\n', "peers.yade"),
    ('[peers]\nseeds = [3]\nyade = ["dry-wetdem"]\n', "peers.seeds"),
    ('[peers]\nseeds = [1]\n', "peers"),
    ('[peers]\nlammps = ["dry-wetdem"]\n', "peers.lammps"),
])
def test_study_peers_table_is_checked(tmp_path, peers, key):
    """The [peers] table names runs of the study, seeds it runs and known codes, or is refused by key."""
    from wetdem.study.spec import load_study
    with pytest.raises(SceneError, match=f"^{re.escape(key)}[:.]"):
        load_study(_study(tmp_path, peers))


def test_study_peer_runs_need_the_wetdem_run(tmp_path):
    """A study's peer runs repeat the completed wetdem runs: the default seed is the study's first, each goes to
    OUT/peers/CODE-RUN, and a run that is not complete yet is refused with the command that makes it."""
    from wetdem.study.spec import load_study
    path = _study(tmp_path, '[peers]\nliggghts = ["dry-wetdem"]\n')
    assert load_study(path)["peers"] == {"seeds": [1], "codes": {"liggghts": ["dry-wetdem"]}}
    with pytest.raises(FileNotFoundError, match="run the study first"):
        cell.study_runs(path, "liggghts")
    run = tmp_path / "out" / "dry-wetdem-s1"
    run.mkdir(parents=True)
    (run / "done.json").write_text("{}")
    (run / "scene.toml").write_text("")
    ((name, scene, start, duration, out),) = cell.study_runs(path, "liggghts")
    assert name == "dry-wetdem-s1" and duration == 0.1 and out.endswith(os.path.join("peers", "liggghts-dry-wetdem-s1"))
    assert start.endswith(os.path.join("settle-s1", "settled.npz"))
    with pytest.raises(SceneError, match="^peers.yade"):
        cell.study_runs(path, "yade")
