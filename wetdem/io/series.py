"""series.nc: one row per output time (contacts, bridges, liquid balance, kinetic energy), written in the
CF-1.8 form of wetdem.io.cf."""
import numpy as np
import xarray as xr

from .cf import write_netcdf

COLUMNS = {
    # name: (units, long_name)
    "liquid_film": ("m3", "liquid volume held in particle films"),
    "liquid_bridge": ("m3", "liquid volume held in capillary bridges"),
    "liquid_wall": ("m3", "liquid held by the analytic walls (liquid.walls = film; reservoir: the net liquid the "
                    "walls took, negative when they gave)"),
    "liquid_evaporated": ("m3", "liquid evaporated since the simulation began (liquid.evaporation_rate)"),
    "liquid_total": ("m3", "total liquid volume (films + bridges + walls + evaporated): constant"),
    "n_contacts": ("1", "touching particle-particle pairs"),
    "n_wall_contacts": ("1", "touching particle-wall pairs"),
    "n_bridges": ("1", "capillary bridges (touching or stretched)"),
    "bridges_formed": ("1", "bridges formed since the simulation began (fixed mode: each created "
                       "liquid.bridge_volume of liquid)"),
    "bridges_ruptured": ("1", "bridges ruptured since the simulation began (fixed mode: each removed "
                         "liquid.bridge_volume of liquid)"),
    "kinetic_energy": ("J", "translational plus rotational kinetic energy"),
    "neighbor_builds": ("1", "neighbour-list builds so far"),
    "n_outside": ("1", "particles outside the domain (kept in the run; wetdem.guard)"),
    "liquid_outside": ("m3", "liquid on the particles outside the domain (films, wall bridges, half of each "
                       "bridge; still part of liquid_total)"),
}


class SeriesRecorder:
    """Observer that appends one row per call (the simulation calls it at every output time); with a
    ``guard`` (wetdem.guard.Guard) it runs the guard's checks first and reports its escape count."""

    def __init__(self, guard=None):
        self.rows = {name: [] for name in COLUMNS}
        self.time = []
        self.guard = guard

    def __call__(self, sim):
        if self.time and sim.time <= self.time[-1]:
            return
        if self.guard is not None:
            self.guard(sim)
        balance = sim.liquid_balance()
        self.time.append(sim.time)
        self.rows["liquid_film"].append(balance["film"])
        self.rows["liquid_bridge"].append(balance["bridge"])
        self.rows["liquid_wall"].append(balance["wall"])
        self.rows["liquid_evaporated"].append(balance["evaporated"])
        self.rows["liquid_total"].append(balance["total"])
        self.rows["n_contacts"].append(sim.n_contacts())
        self.rows["n_wall_contacts"].append(sim.n_wall_contacts())
        self.rows["n_bridges"].append(sim.n_bridges())
        tally = sim.liquid.tally if sim.wet else (0, 0)
        self.rows["bridges_formed"].append(int(tally[0]))
        self.rows["bridges_ruptured"].append(int(tally[1]))
        self.rows["kinetic_energy"].append(sim.kinetic_energy())
        self.rows["neighbor_builds"].append(sim.neighbor_builds)
        self.rows["n_outside"].append(0 if self.guard is None else self.guard.n_outside)
        self.rows["liquid_outside"].append(0.0 if self.guard is None else self.guard.liquid_outside)

    def __setstate__(self, state):
        """A recorder pickled in a checkpoint before a column was added: that run had none of it (zeros)."""
        self.__dict__.update(state)
        for name in COLUMNS:
            self.rows.setdefault(name, [0.0] * len(self.time))

    def dataset(self, scene_toml=""):
        data = {}
        for name, (units, long_name) in COLUMNS.items():
            values = np.asarray(self.rows[name])
            data[name] = ("time", values, {"units": units, "long_name": long_name})
        ds = xr.Dataset(data, coords={"time": ("time", np.asarray(self.time, float),
                                               {"units": "s", "long_name": "simulated time"})})
        ds.attrs.update(title="wetdem time series", Conventions="CF-1.8", scene=scene_toml)
        return ds

    def write(self, path, scene_toml=""):
        """Write series.nc atomically (temporary file, then rename); a failure raises OSError naming
        ``path`` (ENOSPC when the disk is full, whatever netCDF4 said: wetdem.io.atomic.write_failure)."""
        write_netcdf(self.dataset(scene_toml), path)
