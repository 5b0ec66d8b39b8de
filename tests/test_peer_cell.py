"""The split-bottom cell in LIGGGHTS (wetdem/peers/cell.py): the whole cell built from a sector, its wall
meshes, and the read-back of dumps into wetdem's fields.

The replicated cell is checked against the sector it comes from (its touching pairs against wetdem's own
contact list, its fields against the sector's fields on the same bins); the LIGGGHTS run itself is skipped
where LIGGGHTS (Debian package ``liggghts``) is not installed.
"""
import json
import math
import os
import shutil

import numpy as np
import pytest

import wetdem
from wetdem.fields import FieldAccumulator, fields_dataset, grid_for
from wetdem.io.state_file import load_state, save_state
from wetdem.peers import cell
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
    cell.write_meshes(tmp_path, geo)
    assert sorted(p.name for p in tmp_path.glob("*.stl")) == ["disc.stl", "outer.stl", "ring.stl"]
    assert (tmp_path / "disc.stl").read_text().count("endfacet") == len(disc)


def _write_dump(path, pos, vel, radii, kind, step=0):
    order = np.random.default_rng(0).permutation(len(radii))        # the reader sorts by id
    head = ["ITEM: TIMESTEP", str(step), "ITEM: NUMBER OF ATOMS", str(len(radii)), "ITEM: BOX BOUNDS ff ff ff",
            "-1 1", "-1 1", "-1 1", "ITEM: ATOMS id type x y z vx vy vz radius"]
    rows = [f"{i + 1} {kind[i]} " + " ".join(f"{v:.17g}" for v in (*pos[i], *vel[i], radii[i])) for i in order]
    path.write_text("\n".join(head + rows) + "\n")


def test_whole_cell_fields_are_the_sectors(settled, tmp_path):
    """A dump of the whole cell read back and binned on the sector's grid widened to 2π gives the sector's own
    fields (wetdem's accumulator on the simulation): solid fraction, velocity and P(Z) to round-off."""
    sim, path = settled
    state = load_state(str(path))
    rng = np.random.default_rng(3)
    state = dict(state, velocities=rng.normal(0.0, 0.01, state["velocities"].shape))
    sim.particles.velocities = state["velocities"]
    pos, vel, radii, kind = cell.full_cell(state, math.radians(45.0))
    _write_dump(tmp_path / "dump.0.txt", pos, vel, radii, kind)
    step, d = cell.read_dump(tmp_path / "dump.0.txt")
    assert step == 0 and np.array_equal(d["id"], np.arange(1, len(radii) + 1))
    np.testing.assert_array_equal(d["x"], pos)
    grid = grid_for(sim)
    whole = cell.cell_fields([tmp_path / "dump.0.txt"], cell.whole_turn_grid(grid), 2000.0, 0.1, 0.0, 1.0, 1.0)
    acc = FieldAccumulator(grid, len(sim.P.radius))
    acc.add_simulation(sim)
    own = fields_dataset(grid, acc, omega=0.1, t_start=0.0, t_end=1.0, interval=1.0)
    for name in ("solid_fraction", "velocity", "contact_number_probability"):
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
