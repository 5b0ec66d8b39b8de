"""Files: saved particle states (npz), series and fields (netCDF)."""
