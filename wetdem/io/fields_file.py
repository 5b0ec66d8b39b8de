"""fields.nc: write the fields Dataset of a run (built by ``wetdem.fields.fields_dataset``, docs/fields.md).

Every field variable has the dimensions (bridge_volume, r, z) for a cylindrical grid, (bridge_volume, x,
z) or (bridge_volume, x, y, z) for a cartesian one; ``bridge_volume`` has length 1 so that the files of
a study combine with ``xarray.open_mfdataset(..., combine="by_coords")``. Written with the netCDF4 engine,
zlib-compressed, atomically. This module only writes: it knows nothing of how the fields are computed.
"""
from .atomic import atomic_path, write_failure


def write_fields(ds, path):
    """Write a fields Dataset to ``path`` (netCDF4, zlib level 4), atomically; a failure raises OSError
    naming ``path`` (ENOSPC when the disk is full, whatever netCDF4 said: wetdem.io.atomic.write_failure)."""
    encoding = {name: {"zlib": True, "complevel": 4} for name in ds.data_vars if ds[name].dtype.kind in "fiu"}
    try:
        with atomic_path(path, ".nc") as tmp:
            ds.to_netcdf(tmp, engine="netcdf4", encoding=encoding)
    except (OSError, RuntimeError) as exc:       # netCDF4 raises RuntimeError for HDF5 write errors
        raise write_failure(exc, path, ds.nbytes) from None
