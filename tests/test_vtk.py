"""VTK particle snapshots: the .vtp file holds the particles and the contact/bridge lines of the state."""
import os
import xml.etree.ElementTree as ET

import numpy as np

import wetdem
from wetdem.io.vtk import VtkWriter, write_vtp

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _arrays(piece, section):
    out = {}
    for arr in piece.find(section).findall("DataArray"):
        comps = int(arr.get("NumberOfComponents", "1"))
        values = np.array(arr.text.split(), float)
        out[arr.get("Name")] = values.reshape(-1, comps) if comps > 1 else values
    return out


def test_vtp_snapshot_matches_the_simulation(tmp_path):
    scene = wetdem.load_scene(os.path.join(ROOT, "models", "box-wet.toml"),
                              {"particles.count": 200, "simulation.progress": False})
    sim = wetdem.Simulation(scene)
    sim.advance(3000)
    path = tmp_path / "p.vtp"
    write_vtp(str(path), sim)
    root = ET.parse(path).getroot()
    assert root.get("type") == "PolyData"
    piece = root.find("PolyData/Piece")
    n = len(sim.particles)
    assert int(piece.get("NumberOfPoints")) == n
    points = _arrays(piece, "Points")["Points"]
    np.testing.assert_array_equal(points, sim.particles.positions)       # user order, full precision
    point = _arrays(piece, "PointData")
    np.testing.assert_array_equal(point["radius"], sim.particles.radii)
    np.testing.assert_array_equal(point["velocity"], sim.particles.velocities)
    np.testing.assert_array_equal(point["film_volume"], sim.particles.film_volumes)
    # lines: every touching or bridged pair (no periodic images in this box), with its bridge volume
    pairs, touch, _, bridge, _ = sim.history_pairs()
    assert len(pairs) > 0 and np.any(bridge > 0)
    m = int(piece.get("NumberOfLines"))
    assert m == len(pairs)
    conn = _arrays(piece, "Lines")["connectivity"].astype(int).reshape(-1, 2)
    cells = _arrays(piece, "CellData")
    got = {tuple(sorted(p)): (t, b) for p, t, b in zip(conn, cells["touch"][n:], cells["bridge_volume"][n:])}
    want = {tuple(sorted(p)): (t, b) for p, t, b in zip(pairs, touch, bridge)}
    assert got == want
    assert np.all(cells["bridge_volume"][:n] == 0)


def test_writer_observer_writes_numbered_files_and_a_collection(tmp_path):
    scene = wetdem.load_scene(os.path.join(ROOT, "models", "box-settle.toml"),
                              {"particles.count": 100, "simulation.progress": False})
    sim = wetdem.Simulation(scene)
    writer = VtkWriter(str(tmp_path / "vtk"), 40)
    sim.run(100 * sim.dt, observers=[writer])
    names = sorted(os.listdir(tmp_path / "vtk"))
    # start (step 0), steps 40 and 80, and the end (step 100)
    assert names == ["particles.pvd"] + [f"particles_{k:04d}.vtp" for k in range(4)]
    pvd = ET.parse(tmp_path / "vtk" / "particles.pvd").getroot()
    times = [float(d.get("timestep")) for d in pvd.iter("DataSet")]
    np.testing.assert_allclose(times, np.array([0, 40, 80, 100]) * sim.dt)
