"""VTK particle snapshots: the .vtp file (binary, appended, zlib, written by VTK's vtkXMLPolyDataWriter)
holds the particles and the contact/bridge lines of the state; a run that asks for VTK output without the
library is refused before it starts."""
import errno
import os
import re
import sys
import xml.etree.ElementTree as ET
import zlib
from contextlib import contextmanager

import numpy as np
import pytest

import wetdem
from wetdem.io import vtk as vtk_io
from wetdem.io.vtk import VtkWriter, write_vtp
from wetdem.scene import dumps

from scenes import mtime, run_cli, small_scene, stopping_after_checkpoints

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")
def snapshot(tmp_path_factory):
    """A wet box after 3000 steps (bridges and contacts) and its snapshot file: (sim, path)."""
    scene = wetdem.load_scene(os.path.join(ROOT, "models", "box-wet.toml"),
                              {"particles.count": 200, "simulation.progress": False})
    sim = wetdem.Simulation(scene)
    sim.advance(3000)
    path = tmp_path_factory.mktemp("vtk") / "p.vtp"
    write_vtp(str(path), sim)
    return sim, path


def _read(path):
    """The file read back by VTK's own reader: (vtkPolyData, point arrays, cell arrays) as numpy."""
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader
    reader = vtkXMLPolyDataReader()
    reader.SetFileName(str(path))
    reader.Update()
    poly = reader.GetOutput()
    arrays = [{data.GetArrayName(k): vtk_to_numpy(data.GetArray(k)) for k in range(data.GetNumberOfArrays())}
              for data in (poly.GetPointData(), poly.GetCellData())]
    return poly, arrays[0], arrays[1]


def test_vtp_snapshot_matches_the_simulation(snapshot):
    sim, path = snapshot
    from vtkmodules.util.numpy_support import vtk_to_numpy
    poly, point, cells = _read(path)
    n = len(sim.particles)
    assert poly.GetNumberOfPoints() == n and poly.GetNumberOfVerts() == n
    np.testing.assert_array_equal(vtk_to_numpy(poly.GetPoints().GetData()), sim.particles.positions)  # user order, full precision
    np.testing.assert_array_equal(point["id"], np.arange(n))
    np.testing.assert_array_equal(point["radius"], sim.particles.radii)
    np.testing.assert_array_equal(point["velocity"], sim.particles.velocities)
    np.testing.assert_array_equal(point["film_volume"], sim.particles.film_volumes)
    np.testing.assert_array_equal(vtk_to_numpy(poly.GetVerts().GetConnectivityArray()), np.arange(n))
    # lines: every touching or bridged pair (no periodic images in this box), with its bridge volume
    pairs, touch, _, bridge, _ = sim.history_pairs()
    assert len(pairs) > 0 and np.any(bridge > 0)
    assert poly.GetNumberOfLines() == len(pairs)
    conn = vtk_to_numpy(poly.GetLines().GetConnectivityArray()).reshape(-1, 2)
    got = {tuple(sorted(p)): (t, b) for p, t, b in zip(conn, cells["touch"][n:], cells["bridge_volume"][n:])}
    want = {tuple(sorted(p)): (t, b) for p, t, b in zip(pairs, touch, bridge)}
    assert got == want
    assert np.all(cells["bridge_volume"][:n] == 0) and np.all(cells["touch"][:n] == 0)


def _appended(raw, offset, dtype):
    """Decode one array of a VTK file's raw appended data without VTK: at ``offset`` after the ``_``, a
    UInt64 header (blocks, block size, last block size, each block's compressed size), then the zlib blocks."""
    start = raw.index(b"<AppendedData")
    start = raw.index(b"_", start) + 1 + offset
    n_blocks = int(np.frombuffer(raw, np.uint64, 1, start)[0])
    sizes = np.frombuffer(raw, np.uint64, n_blocks, start + 24).astype(int)
    pos = start + 24 + 8 * n_blocks
    data = b""
    for size in sizes:
        data += zlib.decompress(raw[pos:pos + size])
        pos += size
    return np.frombuffer(data, dtype)


def test_vtp_is_binary_appended_and_zlib_compressed(snapshot):
    sim, path = snapshot
    raw = path.read_bytes()
    head = raw[:raw.index(b"<AppendedData")].decode("ascii")
    root = re.search(r"<VTKFile [^>]*>", head).group(0)
    for attr in ('type="PolyData"', 'byte_order="LittleEndian"', 'header_type="UInt64"',
                 'compressor="vtkZLibDataCompressor"'):
        assert attr in root, root
    assert b'<AppendedData encoding="raw">' in raw          # raw bytes, not base64
    arrays = {re.search(r'Name="([^"]+)"', a).group(1) if "Name=" in a else "?": a
              for a in re.findall(r"<DataArray [^>]*>", head)}
    assert all('format="appended"' in a for a in arrays.values())
    types = {name: re.search(r'type="([^"]+)"', a).group(1) for name, a in arrays.items()}
    assert {k: types[k] for k in ("id", "radius", "velocity", "species", "fixed", "touch", "bridge_volume")} \
        == dict(id="Int64", radius="Float64", velocity="Float64", species="Int32", fixed="UInt8", touch="UInt8",
                bridge_volume="Float64")
    # the bytes themselves: zlib blocks that hold the simulation's radii and velocities
    for name, want in (("radius", sim.particles.radii), ("velocity", sim.particles.velocities.ravel())):
        offset = int(re.search(r'offset="(\d+)"', arrays[name]).group(1))
        np.testing.assert_array_equal(_appended(raw, offset, "<f8"), want)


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


def test_a_failed_write_is_an_oserror_naming_the_file(snapshot, tmp_path, monkeypatch, capfd):
    sim, _ = snapshot

    @contextmanager
    def full_disk(path, suffix=""):
        yield "/dev/full"                  # every write there fails with ENOSPC
    monkeypatch.setattr(vtk_io, "atomic_path", full_disk)
    target = str(tmp_path / "p.vtp")
    with pytest.raises(OSError) as err:
        write_vtp(target, sim)
    assert err.value.errno == errno.ENOSPC and err.value.filename == target
    assert capfd.readouterr().err == ""       # VTK's own report is not printed


def _hide_vtk(monkeypatch):
    """As if the vtk package were not installed: its import fails."""
    monkeypatch.setitem(sys.modules, "vtkmodules.vtkIOXML", None)


def test_vtk_output_without_the_library_is_refused_before_the_run(tmp_path, monkeypatch):
    scene = tmp_path / "scene.toml"
    scene.write_text(dumps(small_scene(duration=0.004)))
    _hide_vtk(monkeypatch)
    out = tmp_path / "run"
    rc, _, err = run_cli(["run", str(scene), "--out", str(out), "--quiet", "--set", "output.vtk_interval=0.002"])
    assert rc == 2 and err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith("wetdem: error: output.vtk_interval: ") and 'pip install -e ".[vtk]"' in err
    assert not out.exists()                      # refused before any work: no folder
    rc, _, err = run_cli(["run", str(scene), "--out", str(out), "--quiet"])     # no VTK output: runs
    assert rc == 0, err


def test_resume_of_a_vtk_run_without_the_library_is_refused(tmp_path, monkeypatch):
    scene = tmp_path / "scene.toml"
    scene.write_text(dumps(small_scene(duration=0.004, output_interval=0.001)))
    out = tmp_path / "run"
    with stopping_after_checkpoints(1):
        rc, _, err = run_cli(["run", str(scene), "--out", str(out), "--quiet", "--set", "output.vtk_interval=0.002",
                              "--set", "output.checkpoint_interval=0.001"])
    assert rc == 130 and "--resume" in err, err
    before = mtime(out / "checkpoint.npz")
    _hide_vtk(monkeypatch)
    rc, _, err = run_cli(["run", "--resume", str(out), "--quiet"])
    assert rc == 2 and err.count("\n") == 1 and "output.vtk_interval: " in err and '".[vtk]"' in err, err
    assert mtime(out / "checkpoint.npz") == before
