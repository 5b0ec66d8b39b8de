"""study.nc: one run's fields with the study's length-1 dimensions, cost, numbers and windows."""
import math

import numpy as np

from ..analysis import run_numbers, surface_fit, window_numbers

MODE_LONG_NAME = ("fixed: fixed-volume bridges (bridge_volume 0 = dry); migration: films and bridges, initial "
                  "water content matched to the fixed run at bridge_volume")
DIALECT_LONG_NAME = "conventions preset (wetdem.dialects)"


SWEEP_COORDS = {
    "steps_per_contact": {"units": "1", "long_name": "time-step resolution: dt = t_c / steps_per_contact"},
    "seed": {"units": "1", "long_name": "random seed of the filling (simulation.seed of the settling)"},
}


def study_dataset(ds, windows, mode, dialect, coord, initial, cost, study_name, run_name, sweep_coords=None):
    """The per-run dataset of the study (study.nc): the fields ``ds`` with length-1 dims mode, dialect,
    bridge_volume (= ``coord``) and those of ``sweep_coords`` (a dict: steps_per_contact, seed; only in a
    study that sweeps them), the run's cost and summary numbers (wetdem.analysis.run_numbers), and the
    water-content windows of ``windows`` (a LiquidWindows). Returns (dataset, numbers), NaN numbers as
    None."""
    ds = ds.drop_vars("time", errors="ignore").load()
    for v in ds.data_vars:                    # their time average is the fields window (the averaging_window attr)
        ds[v].attrs.pop("cell_methods", None)
    numbers, in_band, outside, profile = run_numbers(ds)
    wb, wo = numbers["water_content_band"], numbers["water_content_outside"]
    h, rc, wd = numbers["surface_height"], numbers["surface_band_centre"], numbers["surface_band_width"]
    times, wsolid, wliquid, wgrain, wcontacts, wnumber = windows.arrays()
    wc_map, series, total, coord_band = window_numbers(wsolid, wliquid, wcontacts, wnumber, in_band, outside)
    grain_map, grain_series, _, _ = window_numbers(wsolid, wgrain, wcontacts, wnumber, in_band, outside)
    r, z = ds["r"].values, ds["z"].values
    surface_window = np.array([surface_fit(ratio, phi, r, z)[2:] for phi, ratio in
                               zip(*windows.flow(ds.attrs["cell_angular_velocity"]))]).reshape(len(times), 2)

    sweep_coords = sweep_coords or {}
    lead = ("mode", "dialect", "bridge_volume") + tuple(sweep_coords)
    out = ds.assign_coords(bridge_volume=[coord])
    out = out.expand_dims({name: [value] for name, value in sweep_coords.items()})
    out = out.expand_dims(mode=np.array([mode], dtype=object), dialect=np.array([dialect], dtype=object))
    keep_plain = [v for v in out.data_vars if "bridge_volume" not in ds[v].dims]
    for v in keep_plain:                                  # r/z-only variables stay without the lead dims
        out[v] = ds[v]
    for v in out.data_vars:
        if "bridge_volume" in out[v].dims:
            out[v] = out[v].transpose(*lead, ...)

    ones = (1,) * len(lead)

    def scalar(value, units, long_name):
        return (lead, np.full(ones, value, float), {"units": units, "long_name": long_name})

    extra = {
        "initial_liquid_per_particle": scalar(initial, "m3", "mean initial liquid per particle (migration: the "
                                              "film; fixed: the bridge volume; 0 dry)"),
        "wall_time": scalar(cost["wall_s"], "s", "wall-clock time of the run (set-up + shear + outputs)"),
        "n_particles": scalar(cost["n_particles"], "1", "particles (free + rough-wall)"),
        "n_free_particles": scalar(cost["n_free"], "1", "free (moving) particles"),
        "simulated_time": scalar(cost["simulated_s"], "s", "simulated shear time of the run"),
        "n_steps": scalar(cost["steps"], "1", "time steps"),
        "mean_water_content": scalar(numbers["water_content"], "1", "sum of binned liquid / binned solid volume "
                                     "(fields window)"),
        "water_content_band_mean": scalar(wb, "1", "liquid / solid volume in the shear band (fields window)"),
        "water_content_outside_mean": scalar(wo, "1", "liquid / solid volume outside the band (fields window)"),
        "water_content_grain_band_mean": scalar(numbers["water_content_grain_band"], "1", "the same in the band, "
                                                "each grain's own liquid at its centre (fields window)"),
        "water_content_grain_outside_mean": scalar(numbers["water_content_grain_outside"], "1", "the same outside "
                                                   "the band, each grain's own liquid at its centre"),
        "surface_height": scalar(h, "m", "surface height (r-averaged solid fraction at half its bulk value)"),
        "surface_band_centre": scalar(rc, "m", "R_c of the erf fit of the surface omega/Omega profile"),
        "surface_band_width": scalar(wd, "m", "W of the erf fit of the surface omega/Omega profile"),
        "surface_omega_ratio": (lead + ("r",), profile.reshape(ones + profile.shape),
                                {"units": "1", "long_name": "omega/Omega near the surface (1 to 3 bins below it)"}),
        "water_content_window": (lead + ("time_window", "r", "z"), wc_map.reshape(ones + wc_map.shape),
                                 {"units": "1", "long_name": "water content in consecutive time windows"}),
        "water_content_band_window": (lead + ("time_window",), series[:, 0].reshape(ones + (-1,)),
                                      {"units": "1", "long_name": "water content in the shear band (band of the "
                                       "fields window) per time window"}),
        "water_content_outside_window": (lead + ("time_window",), series[:, 1].reshape(ones + (-1,)),
                                         {"units": "1", "long_name": "water content outside the band per window"}),
        "water_content_grain_window": (lead + ("time_window", "r", "z"), grain_map.reshape(ones + grain_map.shape),
                                       {"units": "1", "long_name": "water content in consecutive time windows, each "
                                        "grain's own liquid (film + its shares of its bridges) at its centre"}),
        "water_content_grain_band_window": (lead + ("time_window",), grain_series[:, 0].reshape(ones + (-1,)),
                                            {"units": "1", "long_name": "the same in the shear band per window"}),
        "water_content_grain_outside_window": (lead + ("time_window",), grain_series[:, 1].reshape(ones + (-1,)),
                                               {"units": "1", "long_name": "the same outside the band per window"}),
        "water_content_all_window": (lead + ("time_window",), total.reshape(ones + (-1,)),
                                     {"units": "1", "long_name": "water content of all binned particles per window"}),
        "surface_band_centre_window": (lead + ("time_window",), surface_window[:, 0].reshape(ones + (-1,)),
                                       {"units": "m", "long_name": "R_c of the erf fit of the surface omega/Omega "
                                        "profile per time window"}),
        "surface_band_width_window": (lead + ("time_window",), surface_window[:, 1].reshape(ones + (-1,)),
                                      {"units": "m", "long_name": "W of the erf fit of the surface omega/Omega "
                                       "profile per time window"}),
        "coordination_band_window": (lead + ("time_window",), coord_band.reshape(ones + (-1,)),
                                     {"units": "1", "long_name": "coordination number in the band per window"}),
    }
    for name, spec in extra.items():
        out[name] = spec
    out = out.assign_coords(time_window=("time_window", times, {"units": "s", "long_name": "middle of the "
                                                                "time window, from the start of the shear"}))
    out["mode"].attrs.update(long_name=MODE_LONG_NAME)
    out["dialect"].attrs.update(long_name=DIALECT_LONG_NAME)
    for name in sweep_coords:
        out[name].attrs.update(SWEEP_COORDS[name])
    out["bridge_volume"].attrs.update(units="m3", long_name="bridge volume of the fixed-volume run (migration: of "
                                      "the fixed run whose water content it starts with)")
    out.attrs.update(study=study_name, run=run_name, liquid_mode_label=mode)
    return out, {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in numbers.items()}
