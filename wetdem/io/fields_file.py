"""fields.nc: write the fields Dataset of a run (built by ``wetdem.fields.fields_dataset``, docs/fields.md).

Every field variable has the dimensions (bridge_volume, r, z) for a cylindrical grid, (bridge_volume, x,
z) or (bridge_volume, x, y, z) for a cartesian one; ``bridge_volume`` has length 1 so that the files of
a study combine with ``xarray.open_mfdataset(..., combine="by_coords")``. Written in the CF-1.8 form of
wetdem.io.cf (netCDF4), zlib-compressed, atomically. This module only writes: it knows nothing of how the
fields are computed.
"""
from .cf import write_netcdf


def write_fields(ds, path):
    """Write a fields Dataset to ``path`` (CF-1.8, netCDF4, zlib level 4), atomically; a failure raises
    OSError naming ``path`` (ENOSPC when the disk is full, whatever netCDF4 said:
    wetdem.io.atomic.write_failure)."""
    write_netcdf(ds, path, compress=True)
