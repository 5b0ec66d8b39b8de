"""fields.nc: the time-averaged coarse-grained fields of a run as a CF-style xarray Dataset.

Every field variable has the dimensions (bridge_volume, r, z) for a cylindrical grid, (bridge_volume, x,
z) or (bridge_volume, x, y, z) for a cartesian one; ``bridge_volume`` has length 1 so that the files of
a study combine with ``xarray.open_mfdataset(..., combine="by_coords")``. Written with the netCDF4 engine,
zlib-compressed, atomically.
"""
import numpy as np
import xarray as xr

from ..fields import (
    ANG_MOM,
    BRIDGE,
    BRIDGES,
    CONTACTS,
    FILM,
    INERTIA,
    MASS,
    MIRROR,
    MOM0,
    MOM1,
    MOM2,
    N_CLASSES,
    NUMBER,
    PERIODIC,
    VOLUME,
)
from .atomic import atomic_path, write_failure

BOUND_NAMES = {0: "open", MIRROR: "mirror", PERIODIC: "periodic"}
ZONES = ["all", "band", "outside"]


def _ratio(a, b):
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(b > 0, a / np.where(b > 0, b, 1.0), np.nan)


def fields_dataset(grid, acc, omega=0.0, t_start=0.0, t_end=0.0, interval=0.0, bridge_volume=0.0,
                   liquid_total=0.0, liquid_fixed=0.0, scene=""):
    """The Dataset of a FieldGrid and its FieldAccumulator (wetdem.fields). ``omega``: the cell's rotation
    rate Ω [rad/s] (0: no omega_ratio); ``t_start``, ``t_end``, ``interval`` [s]: the averaging window and
    the snapshot interval; ``bridge_volume`` [m³]: the study coordinate; ``liquid_total``, ``liquid_fixed``
    [m³]: the simulation's total liquid and the part on fixed particles (means over the snapshots);
    ``scene``: the resolved scene as TOML text."""
    from ..analysis import band_mask, fit_band
    names = grid.axis_names
    keep = [a for a in range(3) if grid.coordinates == "xyz" or a != 1]
    dims = ("bridge_volume",) + tuple(names[a] for a in keep)
    shape3 = tuple(grid.bins)

    def squeeze(arr3):
        arr = arr3 if grid.coordinates == "xyz" else arr3[:, 0, :]
        return arr[None, ...]

    ch = {c: squeeze(acc.channel(c)) for c in (VOLUME, MASS, NUMBER, MOM0, MOM1, MOM2, ANG_MOM, INERTIA, FILM,
                                                  BRIDGE, CONTACTS, BRIDGES)}
    vol = squeeze(grid.bin_volume())
    window = f"{t_start:.6g} s to {t_end:.6g} s, {acc.n_snapshots} snapshots every {interval:.4g} s"
    averaged = "phi: mean" if grid.coordinates == "rz" else ("y: mean" if grid.coordinates == "xz" else "")
    cell_methods = f"time: mean (interval: {interval:.4g} s) {averaged}".strip()
    data = {}

    def put(name, values, units, long_name, field=True, **extra):
        attrs = {"units": units, "long_name": long_name}
        if field:
            attrs["cell_methods"] = cell_methods
        attrs.update(extra)
        data[name] = (dims, values, attrs)

    put("solid_fraction", ch[VOLUME] / vol, "1", "solid volume fraction (particle volume per bin volume)")
    put("mass_density", ch[MASS] / vol, "kg m-3", "bulk mass density of the particles")
    put("number_density", ch[NUMBER] / vol, "m-3", "particle number density")
    comps = ("r", "phi", "z") if grid.coordinates == "rz" else ("x", "y", "z")
    for c, comp in zip((MOM0, MOM1, MOM2), comps):
        put(f"velocity_{comp}", _ratio(ch[c], ch[MASS]), "m s-1",
            f"{comp} component of the mass-weighted mean particle velocity (momentum / mass)")
    if grid.coordinates == "rz":
        spin = _ratio(ch[ANG_MOM], ch[INERTIA])
        put("angular_velocity", spin, "rad s-1",
            "angular velocity about the z axis, omega = sum m (x v_y - y v_x) / sum m (x^2 + y^2)")
        if omega != 0.0:
            put("omega_ratio", spin / omega, "1", "angular velocity over the cell's rotation rate, omega/Omega")
    liquid = ch[FILM] + ch[BRIDGE]
    put("water_content", _ratio(liquid, ch[VOLUME]), "1",
        "water content: film + bridge liquid volume per solid volume")
    put("water_content_film", _ratio(ch[FILM], ch[VOLUME]), "1", "film liquid volume per solid volume")
    put("water_content_bridge", _ratio(ch[BRIDGE], ch[VOLUME]), "1",
        "bridge liquid volume (at the contact points; particle-wall bridges with the particle) per solid volume")
    put("liquid_volume", liquid, "m3", "film + bridge liquid volume in the bin")
    put("liquid_volume_film", ch[FILM], "m3", "film liquid volume in the bin")
    put("liquid_volume_bridge", ch[BRIDGE], "m3", "bridge liquid volume in the bin")
    put("coordination_number", _ratio(ch[CONTACTS], ch[NUMBER]), "1",
        "touching particle-particle contacts per particle")
    put("wet_coordination_number", _ratio(ch[BRIDGES], ch[NUMBER]), "1",
        "particle-particle capillary bridges per particle (touching or separated)")

    coords = {}
    for a in keep:
        name = names[a]
        coords[name] = (name, grid.centres(a), {"units": "m", "long_name": {"r": "distance from the cell axis",
                                                                           "x": "x", "y": "y", "z": "height z"}[name]
                                                 + " (bin centre)", "bounds": f"{name}_bounds"})
        e = grid.edges(a)
        data[f"{name}_bounds"] = ((name, "bnds"), np.stack([e[:-1], e[1:]], axis=1), {})
    data["bin_volume"] = (dims[1:], vol[0], {"units": "m3", "long_name": "bin volume"
                                             + (" (annulus times sector angle / 2 pi)" if grid.coordinates == "rz"
                                                else "")})
    coords["bridge_volume"] = ("bridge_volume", [float(bridge_volume)],
                               {"units": "m3", "long_name": "study parameter: liquid per bridge (fixed mode) or "
                                "mean initial liquid per particle (migration mode); 0 when dry"})
    coords["contact_number"] = ("contact_number", np.arange(N_CLASSES),
                                {"units": "1", "long_name": f"contact number Z (the last class counts Z >= "
                                 f"{N_CLASSES - 1})"})
    coords["zone"] = ("zone", np.array(ZONES, dtype=object), {"long_name": "all particles; inside the shear band "
                      "|r - R_c(z)| < W(z); outside it (heights whose erf fit failed are in neither)"})
    coords["time"] = ((), 0.5 * (t_start + t_end), {"units": "s", "long_name": "middle of the averaging "
                                                                "window", "bounds": "time_bounds"})
    data["time_bounds"] = (("bnds",), np.array([t_start, t_end], float), {})

    # contact-number probability, in and outside the shear band
    hist = acc.hist.reshape(shape3 + (N_CLASSES,))
    hist = hist if grid.coordinates == "xyz" else hist[:, 0, :, :]
    in_band = np.zeros(hist.shape[:-1], bool)
    outside = np.zeros(hist.shape[:-1], bool)
    if "omega_ratio" in data:
        r, z = grid.centres(0), grid.centres(2)
        centre, width = fit_band(data["omega_ratio"][1][0], r, z)
        in_band = band_mask(r, z, centre, width)
        outside = ~in_band & np.isfinite(centre)[None, :]
        data["band_centre"] = (("bridge_volume", "z"), centre[None, :],
                               {"units": "m", "long_name": "shear-band centre R_c(z) of the erf fit "
                                "omega/Omega = 1/2 + 1/2 erf((r - R_c)/W)"})
        data["band_width"] = (("bridge_volume", "z"), width[None, :],
                              {"units": "m", "long_name": "shear-band width W(z) of the erf fit"})
    counts = np.stack([hist.reshape(-1, N_CLASSES).sum(axis=0), hist[in_band].sum(axis=0),
                       hist[outside].sum(axis=0)])
    total = counts.sum(axis=1, keepdims=True)
    prob = np.where(total > 0, counts / np.maximum(total, 1), np.nan)
    data["contact_number_probability"] = (("bridge_volume", "zone", "contact_number"), prob[None],
                                          {"units": "1", "long_name": "probability P(Z) that a particle has Z "
                                           "touching contacts", "cell_methods": "time: mean"})
    data["contact_number_count"] = (("bridge_volume", "zone", "contact_number"), counts[None].astype(np.int64),
                                    {"units": "1", "long_name": "particles with Z touching contacts, summed over "
                                     "the snapshots"})

    ds = xr.Dataset(data, coords=coords)
    bounds = grid.bounds
    ds.attrs.update(
        title="wetdem coarse-grained fields", Conventions="CF-1.8", source="wetdem",
        references="Weinhart, Thornton, Luding, Bokhove, Granular Matter 14 (2012) 289",
        coordinates_kind=grid.coordinates, coarse_graining=grid.method,
        kernel_width=grid.width, kernel_cutoff=grid.cutoff,
        edges=", ".join(f"{names[a]}: {BOUND_NAMES[int(bounds[a, 0])]}/{BOUND_NAMES[int(bounds[a, 1])]}"
                        for a in keep),
        averaging_window=window, n_snapshots=acc.n_snapshots, snapshot_interval=float(interval),
        cell_angular_velocity=float(omega),
        liquid_total_mean=float(liquid_total),
        liquid_fixed_mean=float(liquid_fixed),
        comment="fixed (rough-wall) particles are left out of every field; liquid_total_mean is the simulation's "
                "total liquid (mean over the snapshots), liquid_fixed_mean the part on fixed particles; the binned "
                "total is sum(liquid_volume)",
        scene=scene)
    return ds


def write_fields(ds, path):
    """Write a fields Dataset to ``path`` (netCDF4, zlib level 4), atomically; a failure raises OSError
    naming ``path`` (ENOSPC when the disk is full, whatever netCDF4 said: wetdem.io.atomic.write_failure)."""
    encoding = {name: {"zlib": True, "complevel": 4} for name in ds.data_vars if ds[name].dtype.kind in "fiu"}
    try:
        with atomic_path(path, ".nc") as tmp:
            ds.to_netcdf(tmp, engine="netcdf4", encoding=encoding)
    except (OSError, RuntimeError) as exc:       # netCDF4 raises RuntimeError for HDF5 write errors
        raise write_failure(exc, path, ds.nbytes) from None
