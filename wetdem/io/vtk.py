"""VTK particle snapshots for ParaView: XML PolyData (.vtp), binary appended data compressed with zlib,
written by VTK's own vtkXMLPolyDataWriter (the optional ``vtk`` extra: ``pip install -e ".[vtk]"``).

Writer: Kitware's ``vtk`` wheel, the maintained one that writes PolyData as raw appended and compressed
data (meshio writes only .vtu, inline base64; pyevtk writes appended data uncompressed).

Points are the particle centres in the user's numbering, each also a vertex cell, with point data
``id``, ``radius`` [m], ``velocity`` [m/s], ``angular_velocity`` [rad/s], ``film_volume`` [m³],
``species`` and ``fixed`` (1 for a rough-wall particle). Every touching or bridged pair is a line cell
between its two centres, with cell data ``touch`` (1 in contact) and ``bridge_volume`` [m³] (the vertex
cells carry 0). A pair that meets through a periodic image (box wrap or sector seam) is left out: its
line would cross the domain. In ParaView: Glyph (sphere, scale by ``radius``, factor 2) on the points;
Extract Cells by Type (lines) or Threshold on ``bridge_volume`` for the bridges. A ``.pvd`` collection
(a few lines of XML, written here) lists the snapshots with their times.
"""
import errno
import os
from xml.sax.saxutils import quoteattr

import numpy as np

from ..errors import SceneError
from .atomic import TMP_PREFIX, atomic_path

NO_IMAGE = 13
INSTALL = 'pip install -e ".[vtk]" (or pip install vtk)'
FIRST_VTK_ERROR = 20000            # vtkErrorCode: codes below are the system's errno


def require_writer(key):
    """SceneError naming ``key`` when the VTK library is not installed (wetdem run checks this before any
    work when a scene asks for VTK output)."""
    try:
        import vtkmodules.vtkIOXML  # noqa: F401
    except ImportError:
        raise SceneError(key, f"VTK snapshots need the vtk package, which is not installed: {INSTALL}") from None


def particle_arrays(sim):
    """The snapshot's arrays: points and point data (user order), the pairs (M, 2) and their cell data."""
    P, NL = sim.P, sim.NL
    order = np.argsort(P.ids)
    n = len(order)
    n_pairs = int(NL.start[-1])
    i = np.repeat(np.arange(n), np.diff(NL.start))
    j = NL.j[:n_pairs].astype(np.int64)
    touch = NL.touch[:n_pairs].astype(np.uint8)
    bridge = NL.bridge[:n_pairs] if sim.wet else np.zeros(n_pairs)
    keep = ((touch == 1) | (bridge > 0.0)) & (NL.image[:n_pairs] == NO_IMAGE)
    pairs = np.stack([P.ids[i[keep]], P.ids[j[keep]]], axis=1)
    film = sim.liquid.film if sim.liquid is not None else np.zeros(n)
    point = dict(id=P.ids[order].astype(np.int64), radius=P.radius[order], velocity=P.vel[order],
                 angular_velocity=P.omega[order], film_volume=np.asarray(film)[order],
                 species=P.species[order].astype(np.int32), fixed=(P.inv_mass[order] == 0).astype(np.uint8))
    return P.pos[order], point, pairs, touch[keep], bridge[keep]


def _cells(connectivity, size):
    """A vtkCellArray of cells of ``size`` points each; ``connectivity`` (cells * size,) point indices."""
    from vtkmodules.util.numpy_support import numpy_to_vtkIdTypeArray
    from vtkmodules.vtkCommonDataModel import vtkCellArray
    cells = vtkCellArray()
    cells.SetData(numpy_to_vtkIdTypeArray(np.arange(0, len(connectivity) + 1, size, dtype=np.int64), deep=True),
                  numpy_to_vtkIdTypeArray(np.asarray(connectivity, np.int64), deep=True))
    return cells


def _add(data, name, values):
    """Add ``values`` (numpy, its dtype kept) to a vtkPointData or vtkCellData as the array ``name``."""
    from vtkmodules.util.numpy_support import numpy_to_vtk
    array = numpy_to_vtk(np.ascontiguousarray(values), deep=True)
    array.SetName(name)
    data.AddArray(array)


def polydata(sim):
    """The vtkPolyData of one snapshot of ``sim``: n points, n vertex cells, then the pair lines."""
    from vtkmodules.util.numpy_support import numpy_to_vtk
    from vtkmodules.vtkCommonCore import vtkPoints
    from vtkmodules.vtkCommonDataModel import vtkPolyData
    pos, point, pairs, touch, bridge = particle_arrays(sim)
    n = len(pos)
    poly = vtkPolyData()
    points = vtkPoints()
    points.SetData(numpy_to_vtk(np.ascontiguousarray(pos), deep=True))
    poly.SetPoints(points)
    poly.SetVerts(_cells(np.arange(n), 1))
    poly.SetLines(_cells(pairs.ravel(), 2))
    for name, values in point.items():
        _add(poly.GetPointData(), name, values)
    poly.GetPointData().SetActiveScalars("radius")
    poly.GetPointData().SetActiveVectors("velocity")
    _add(poly.GetCellData(), "touch", np.concatenate([np.zeros(n, np.uint8), touch]))
    _add(poly.GetCellData(), "bridge_volume", np.concatenate([np.zeros(n), bridge]))
    poly.GetCellData().SetActiveScalars("bridge_volume")
    return poly


def write_vtp(path, sim):
    """Write one particle snapshot of ``sim`` to ``path`` (.vtp: binary, appended, zlib), atomically; a
    failed write is an OSError naming ``path``."""
    from vtkmodules.vtkCommonCore import vtkObject
    from vtkmodules.vtkIOXML import vtkXMLPolyDataWriter
    writer = vtkXMLPolyDataWriter()
    writer.SetInputData(polydata(sim))
    writer.SetDataModeToAppended()
    writer.EncodeAppendedDataOff()                # raw bytes, not base64
    writer.SetCompressorTypeToZLib()
    writer.SetHeaderTypeToUInt64()
    with atomic_path(path, ".vtp") as tmp:
        writer.SetFileName(tmp)
        shown = vtkObject.GetGlobalWarningDisplay()
        vtkObject.GlobalWarningDisplayOff()       # a failure is raised below, not printed by VTK
        try:
            written = writer.Write()
        finally:
            vtkObject.SetGlobalWarningDisplay(shown)
        if not written:
            code = writer.GetErrorCode()
            if 0 < code < FIRST_VTK_ERROR:
                raise OSError(code, os.strerror(code), path)
            raise OSError(errno.EIO, f"vtkXMLPolyDataWriter failed (VTK error code {code})", path)


def write_pvd(path, entries):
    """A ParaView collection: ``entries`` are (time [s], file name relative to the .pvd)."""
    lines = ['<?xml version="1.0"?>', '<VTKFile type="Collection" version="1.0" byte_order="LittleEndian">',
             '<Collection>']
    lines += [f'<DataSet timestep="{t:.17g}" group="" part="0" file={quoteattr(f)}/>' for t, f in entries]
    lines += ['</Collection>', '</VTKFile>', '']
    with atomic_path(path, ".pvd") as tmp:
        with open(tmp, "w") as fh:
            fh.write("\n".join(lines))


def is_output(name):
    """Whether a file name in a VTK folder is one VtkWriter makes (snapshots, the collection, a temporary file)."""
    return name == "particles.pvd" or (name.startswith("particles_") and name.endswith(".vtp")) \
        or name.startswith(TMP_PREFIX)


class VtkWriter:
    """Observer writing FOLDER/particles_NNNN.vtp every ``interval_steps`` steps (and at the start and
    the end of the run), keeping FOLDER/particles.pvd up to date."""

    def __init__(self, folder, interval_steps):
        self.folder = folder
        self.interval_steps = max(1, int(interval_steps))
        self.entries = []
        self._last = None
        os.makedirs(folder, exist_ok=True)

    def __call__(self, sim):
        if sim.step_count == self._last:
            return
        self._last = sim.step_count
        name = f"particles_{len(self.entries):04d}.vtp"
        write_vtp(os.path.join(self.folder, name), sim)
        self.entries.append((sim.time, name))
        write_pvd(os.path.join(self.folder, "particles.pvd"), self.entries)
