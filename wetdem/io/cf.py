"""The CF-1.8 form of every netCDF file wetdem writes (fields.nc, series.nc, study.nc, a study's combined
file), applied at write time to whatever variables a Dataset holds; the writers call ``write_netcdf``.

CF Conventions 1.8 (https://cfconventions.org/Data/cf-conventions/cf-conventions-1.8/cf-conventions.html),
checked with IOOS compliance-checker (``--test=cf:1.8``) and cfchecker (tests/test_cf.py, docs/fields.md):

- time (§4.4): a variable ``time`` in seconds from the start of the run (units "s" in the Dataset) is
  written with ``units = TIME_UNITS`` ("seconds since 1970-01-01 00:00:00": t = 0 is the epoch),
  ``calendar = "standard"`` and ``standard_name = "time"``; its bounds inherit them. The values stay the
  seconds; xarray decodes them to datetime64 (``decode_times=False`` keeps the float seconds).
- strings (§2.2): labels (object or unicode arrays: ``zone``, ``mode``, ...) become char arrays with a
  trailing dimension ``<name>_strlen`` and ``_Encoding = "utf-8"``, which xarray reads back as strings.
- integers (§2.2, no 64-bit or unsigned types in CF-1.8): int32 when every value fits, else float64
  (exact up to 2**53).
- missing data (§2.5.1, §7.1): no ``_FillValue`` on coordinates, bounds and non-float variables; float
  data variables keep xarray's NaN ``_FillValue``.
- global attributes (§2.6): ``Conventions = "CF-1.8"`` and a ``history`` naming wetdem and its version
  (no date, so that a re-run or a resumed run writes the same file).
"""
from importlib.metadata import PackageNotFoundError, version

import numpy as np

from .atomic import atomic_path, write_failure

CONVENTIONS = "CF-1.8"
TIME_UNITS = "seconds since 1970-01-01 00:00:00"
CALENDAR = "standard"
COMPRESSION = {"zlib": True, "complevel": 4}
_CF_INTEGERS = (np.int8, np.int16, np.int32)
_INT32 = np.iinfo(np.int32)


def _history():
    try:
        return f"created by wetdem {version('wetdem')}"
    except PackageNotFoundError:          # run from a source tree that is not installed
        return "created by wetdem"


def _integer_dtype(values):
    """int32 when every value of the integer array ``values`` fits, else float64."""
    if values.size == 0 or (int(values.min()) >= _INT32.min and int(values.max()) <= _INT32.max):
        return "int32"
    return "float64"


def encode(ds, compress=False):
    """(dataset, encoding) that ``Dataset.to_netcdf`` writes as CF-1.8 (the module docstring); ``ds`` is
    left as it is. ``compress``: zlib level 4 on the numeric data variables."""
    out = ds.copy(deep=False)
    bounds = {var.attrs["bounds"] for var in out.variables.values() if "bounds" in var.attrs}
    encoding = {}
    for name, var in out.variables.items():
        enc = {}
        kind = var.dtype.kind
        if name == "time" and var.attrs.get("units") == "s":
            var.attrs = dict(var.attrs, units=TIME_UNITS, calendar=CALENDAR, standard_name="time")
        if kind in "OUS":
            enc.update(dtype="S1", char_dim_name=f"{name}_strlen")
        elif kind in "iu" and var.dtype.type not in _CF_INTEGERS:
            enc["dtype"] = _integer_dtype(var.values)
        if name in out.coords or name in bounds or kind != "f":
            enc["_FillValue"] = None
        if compress and name in out.data_vars and kind in "fiu":
            enc.update(COMPRESSION)
        encoding[name] = enc
    out.attrs = dict(out.attrs, Conventions=CONVENTIONS)
    out.attrs.setdefault("history", _history())
    return out, encoding


def write_netcdf(ds, path, compress=False):
    """Write ``ds`` to ``path`` in the CF-1.8 form of ``encode`` (netCDF4), atomically; a failure raises
    OSError naming ``path`` (ENOSPC when the disk is full, whatever netCDF4 said:
    wetdem.io.atomic.write_failure)."""
    out, encoding = encode(ds, compress)
    try:
        with atomic_path(path, ".nc") as tmp:
            out.to_netcdf(tmp, engine="netcdf4", encoding=encoding)
    except (OSError, RuntimeError) as exc:       # netCDF4 raises RuntimeError for HDF5 write errors
        raise write_failure(exc, path, ds.nbytes) from None
