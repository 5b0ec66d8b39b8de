"""VTK particle snapshots for ParaView: XML PolyData (.vtp, ASCII), written with numpy alone.

Points are the particle centres in the user's numbering, each also a vertex cell, with point data
``id``, ``radius`` [m], ``velocity`` [m/s], ``angular_velocity`` [rad/s], ``film_volume`` [m³],
``species`` and ``fixed`` (1 for a rough-wall particle). Every touching or bridged pair is a line cell
between its two centres, with cell data ``touch`` (1 in contact) and ``bridge_volume`` [m³] (the vertex
cells carry 0). A pair that meets through a periodic image (box wrap or sector seam) is left out: its
line would cross the domain. In ParaView: Glyph (sphere, scale by ``radius``, factor 2) on the points;
Extract Cells by Type (lines) or Threshold on ``bridge_volume`` for the bridges. A ``.pvd`` collection
lists the snapshots with their times.
"""
import os
from xml.sax.saxutils import quoteattr

import numpy as np

from .atomic import TMP_PREFIX, atomic_path

NO_IMAGE = 13


def _array(name, values, fmt, kind, components=1):
    values = np.asarray(values)
    text = " ".join(fmt % v for v in values.ravel())
    return (f'<DataArray type="{kind}" Name={quoteattr(name)} NumberOfComponents="{components}" '
            f'format="ascii">{text}</DataArray>')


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
    point = dict(id=P.ids[order], radius=P.radius[order], velocity=P.vel[order],
                 angular_velocity=P.omega[order], film_volume=np.asarray(film)[order],
                 species=P.species[order], fixed=(P.inv_mass[order] == 0).astype(np.uint8))
    return P.pos[order], point, pairs, touch[keep], bridge[keep]


def vtp_text(sim):
    """The XML text of one .vtp snapshot of ``sim``."""
    pos, point, pairs, touch, bridge = particle_arrays(sim)
    n, m = len(pos), len(pairs)
    out = ['<?xml version="1.0"?>',
           '<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian" header_type="UInt64">',
           '<PolyData>',
           f'<Piece NumberOfPoints="{n}" NumberOfVerts="{n}" NumberOfLines="{m}" NumberOfStrips="0" '
           f'NumberOfPolys="0">',
           '<PointData Scalars="radius" Vectors="velocity">',
           _array("id", point["id"], "%d", "Int64"),
           _array("radius", point["radius"], "%.17g", "Float64"),
           _array("velocity", point["velocity"], "%.17g", "Float64", 3),
           _array("angular_velocity", point["angular_velocity"], "%.17g", "Float64", 3),
           _array("film_volume", point["film_volume"], "%.17g", "Float64"),
           _array("species", point["species"], "%d", "Int32"),
           _array("fixed", point["fixed"], "%d", "UInt8"),
           '</PointData>',
           '<CellData Scalars="bridge_volume">',
           _array("touch", np.concatenate([np.zeros(n, np.uint8), touch]), "%d", "UInt8"),
           _array("bridge_volume", np.concatenate([np.zeros(n), bridge]), "%.17g", "Float64"),
           '</CellData>',
           '<Points>', _array("Points", pos, "%.17g", "Float64", 3), '</Points>',
           '<Verts>', _array("connectivity", np.arange(n), "%d", "Int64"),
           _array("offsets", np.arange(1, n + 1), "%d", "Int64"), '</Verts>',
           '<Lines>', _array("connectivity", pairs, "%d", "Int64"),
           _array("offsets", 2 * np.arange(1, m + 1), "%d", "Int64"), '</Lines>',
           '</Piece>', '</PolyData>', '</VTKFile>', '']
    return "\n".join(out)


def write_vtp(path, sim):
    """Write one particle snapshot of ``sim`` to ``path`` (.vtp), atomically."""
    text = vtp_text(sim)
    with atomic_path(path, ".vtp") as tmp:
        with open(tmp, "w") as fh:
            fh.write(text)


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
