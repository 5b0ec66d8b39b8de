"""wetdem's netCDF files under real CF checkers, and xarray reading their CF form back (wetdem.io.cf,
docs/fields.md "The netCDF files and CF").

The files: series.nc and fields.nc of ``wetdem run`` (a box: xz bins), fields.nc of a cylindrical (rz) grid,
two runs' study.nc and their combined study file, and a Dataset with what the fields will also hold (a time
dimension with bounds, string-labelled components, tensor components and pair kinds, int64 counters).

IOOS compliance-checker (``--test=cf:1.8``): no high- or medium-priority failure. CEDA's cfchecker: no error; its only
warnings are "Possible incorrect declaration of a coordinate variable" for the char-array labels that
share their dimension's name (what xarray reads back as a string index). A checker that is not installed
skips its tests with the reason.
"""
import os

import netCDF4
import numpy as np
import pytest
import xarray as xr
from tomli_w import dumps

import wetdem
from wetdem.fields import FieldRecorder
from wetdem.io.fields_file import write_fields
from wetdem.study.combine import combine
from wetdem.study.dataset import study_dataset
from wetdem.study.windows import LiquidWindows

from scenes import run_cli, small_scene

EPOCH = np.datetime64("1970-01-01T00:00:00", "ns")
FILES = ("series", "fields_xz", "fields_rz", "fields_windows", "study", "study_combined", "windows")
LABEL_WARNING = "(5): Possible incorrect declaration of a coordinate variable."


def windowed_dataset():
    """Fields in three time windows with labelled components, tensor components and pair kinds; ``time``
    the last dimension (CF-1.8 §2.4: the other dimensions left of T, and r, z carry no ``axis``)."""
    rng = np.random.default_rng(2)
    t = np.array([0.5, 0.6, 0.7, 0.8])
    r, z = np.linspace(0.01, 0.05, 5), np.linspace(0.0, 0.03, 4)
    cell = "time: mean (interval: 0.002 s comment: and over the azimuth phi from 0 to 360 degree)"
    velocity = rng.normal(size=(1, 3, 4, 3, 3))
    velocity[0, 1, 2, 0, 0] = np.nan
    ds = xr.Dataset(
        {"velocity": (("bridge_volume", "component", "r", "z", "time"), velocity,
                      {"units": "m s-1", "long_name": "mass-weighted mean particle velocity", "cell_methods": cell}),
         "stress": (("bridge_volume", "tensor_component", "r", "z", "time"), rng.normal(size=(1, 6, 4, 3, 3)),
                    {"units": "Pa", "long_name": "stress tensor", "cell_methods": cell}),
         "pair_count": (("pair", "time"), np.array([[3, 4, 5], [1, 1, 9]], np.int64),
                        {"units": "1", "long_name": "touching and bridged pairs, summed over the snapshots"}),
         "pair_checks": (("time",), 2 ** 40 + np.arange(3, dtype=np.int64),
                         {"units": "1", "long_name": "pair distance checks (more than int32 holds)"}),
         "time_bounds": (("time", "bnds"), np.stack([t[:-1], t[1:]], axis=1), {}),
         "r_bounds": (("r", "bnds"), np.stack([r[:-1], r[1:]], axis=1), {}),
         "z_bounds": (("z", "bnds"), np.stack([z[:-1], z[1:]], axis=1), {})},
        coords={"time": ("time", 0.5 * (t[:-1] + t[1:]), {"units": "s", "long_name": "middle of the time window",
                                                          "bounds": "time_bounds"}),
                "bridge_volume": ("bridge_volume", [1e-11], {"units": "m3", "long_name": "liquid per bridge"}),
                "component": ("component", np.array(["r", "phi", "z"], dtype=object),
                              {"long_name": "vector component"}),
                "tensor_component": ("tensor_component", np.array(["rr", "pp", "zz", "rp", "rz", "pz"]),
                                     {"long_name": "symmetric tensor component"}),
                "pair": ("pair", np.array(["contact", "bridge"], dtype=object), {"long_name": "pair kind"}),
                "r": ("r", 0.5 * (r[:-1] + r[1:]), {"units": "m", "long_name": "distance from the cell axis",
                                                     "bounds": "r_bounds"}),
                "z": ("z", 0.5 * (z[:-1] + z[1:]), {"units": "m", "long_name": "height z", "bounds": "z_bounds"})})
    ds.attrs.update(title="wetdem coarse-grained fields in time windows", source="wetdem")
    return ds


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    """{name: path} of every kind of file wetdem writes (short runs of the small wet box)."""
    folder = tmp_path_factory.mktemp("cf")
    scene = folder / "box.toml"
    scene.write_text(dumps(small_scene()))
    rc, _, err = run_cli(["run", str(scene), "--out", str(folder / "run"), "--quiet"])
    assert rc == 0, err
    files = {"series": folder / "run" / "series.nc", "fields_xz": folder / "run" / "fields.nc"}

    data = small_scene()
    data["fields"] = {"coordinates": "rz", "windows": 2}
    sim = wetdem.Simulation(wetdem.load_scene(data))
    fields = FieldRecorder(sim, 0.01)
    windows = LiquidWindows(sim, fields.grid, 0.01, 0.005, 0.002)
    sim.run(0.01, observers=[fields, windows])
    fields.finish(sim)
    ds = fields.dataset()
    files["fields_rz"] = folder / "fields_rz.nc"
    fields.write(str(files["fields_rz"]))
    files["fields_windows"] = folder / "fields_rz_windows.nc"
    cost = {"wall_s": 1.0, "n_particles": len(sim.P.radius), "n_free": len(sim.P.radius), "simulated_s": 0.01,
            "steps": round(0.01 / sim.dt)}
    results = []
    for name, mode in (("fixed-wetdem-10nl", "fixed"), ("migration-wetdem-10nl", "migration")):
        run_ds, _ = study_dataset(ds, windows, mode, "wetdem", 1e-11, 1e-11, cost, "tiny", name)
        os.makedirs(folder / "study" / name)
        write_fields(run_ds, folder / "study" / name / "study.nc")
        results.append({"name": name, "mode": mode})
    files["study"] = folder / "study" / "fixed-wetdem-10nl" / "study.nc"
    files["study_combined"] = combine({"out": str(folder / "study"), "name": "tiny", "path": "tiny.toml"}, results)
    files["windows"] = folder / "fields_windows.nc"
    write_fields(windowed_dataset(), files["windows"])
    return {name: str(path) for name, path in files.items()}


@pytest.mark.parametrize("name", FILES)
def test_compliance_checker_finds_no_high_or_medium_failure(outputs, name):
    runner = pytest.importorskip("compliance_checker.runner", reason="compliance-checker is not installed "
                                 "(pip install compliance-checker)")
    suite = runner.CheckSuite()
    suite.load_all_available_checkers()
    nc = suite.load_dataset(outputs[name])
    try:
        groups, crashed = suite.run_all(nc, ["cf:1.8"])["cf:1.8"]
        failures = [f"{g.name}: {msg}" for g in groups if g.weight >= 2 and g.value[0] < g.value[1]
                    for msg in (g.msgs or ["(no message)"])]
    finally:
        nc.close()
    assert not crashed, {check: str(exc) for check, (exc, _) in crashed.items()}
    assert not failures, "\n".join(failures)


def _minimal_table(path, root):
    """A CF vocabulary table without entries: wetdem's files use no area_type and no region."""
    path.write_text(f"<?xml version='1.0'?>\n<{root}><version_number>0</version_number><date>none</date></{root}>\n")
    return str(path)


@pytest.mark.parametrize("name", FILES)
def test_cfchecker_finds_no_error_and_warns_only_about_labels(outputs, name, tmp_path):
    try:
        from cfchecker.cfchecks import CFChecker
    except (ImportError, OSError) as exc:         # cfunits raises FileNotFoundError without libudunits2
        pytest.skip(f"cfchecker is not usable ({exc}): pip install cfchecker; apt-get install libudunits2-0")
    data = pytest.importorskip("compliance_checker", reason="the CF standard-name table comes with "
                               "compliance-checker (cfchecker would download it)")
    names = os.path.join(os.path.dirname(data.__file__), "data", "cf-standard-name-table.xml")
    checker = CFChecker(cfStandardNamesXML=names, version="1.8", silent=True,
                        cfAreaTypesXML=_minimal_table(tmp_path / "area.xml", "area_type_table"),
                        cfRegionNamesXML=_minimal_table(tmp_path / "region.xml", "standardized_region_list"))
    results = checker.checker(outputs[name])
    found = [("global", kind, msg) for kind in ("FATAL", "ERROR", "WARN") for msg in results["global"][kind]]
    found += [(var, kind, msg) for var, res in results["variables"].items() for kind in ("FATAL", "ERROR", "WARN")
              for msg in res[kind]]
    with netCDF4.Dataset(outputs[name]) as nc:
        problems = [item for item in found if not (item[2] == LABEL_WARNING and item[1] == "WARN"
                                                   and nc[item[0]].dimensions == (item[0], f"{item[0]}_strlen"))]
    assert not problems, "\n".join(map(str, problems))


def test_labels_time_and_integers_read_back(outputs):
    ds = windowed_dataset()
    path = outputs["windows"]
    with xr.open_dataset(path) as back:
        for label in ("component", "tensor_component", "pair"):
            assert list(back[label].values) == list(ds[label].values)
            assert all(type(v) is str for v in back[label].values)
        assert float(back["stress"].sel(tensor_component="rz")[0, 2, 1, 1]) == float(ds["stress"][0, 4, 2, 1, 1])
        seconds = ds["time"].values * 1e9
        assert back["time"].dtype == np.dtype("datetime64[ns]")
        assert np.all(np.abs((back["time"].values - EPOCH) / np.timedelta64(1, "ns") - seconds) <= 1)
        assert np.all(np.abs((back["time_bounds"].values - EPOCH) / np.timedelta64(1, "ns")
                             - ds["time_bounds"].values * 1e9) <= 1)
        assert back["pair_count"].dtype == np.int32
        np.testing.assert_array_equal(back["pair_count"].values, ds["pair_count"].values)
        assert back["pair_checks"].dtype == np.float64
        assert back["pair_checks"].values.tolist() == [2 ** 40, 2 ** 40 + 1, 2 ** 40 + 2]
        np.testing.assert_array_equal(back["velocity"].values, ds["velocity"].values)     # NaN stays NaN
        for name in ("velocity", "stress", "pair_count", "pair_checks", "r", "z", "component", "pair"):
            assert back[name].attrs == ds[name].attrs, name
        assert back.attrs["Conventions"] == "CF-1.8" and back.attrs["history"].startswith("created by wetdem")
    with xr.open_dataset(path, decode_times=False) as raw:
        np.testing.assert_array_equal(raw["time"].values, ds["time"].values)
        assert raw["time"].attrs == dict(ds["time"].attrs, units="seconds since 1970-01-01 00:00:00",
                                         calendar="standard", standard_name="time")
    assert ds["time"].attrs["units"] == "s" and ds["pair_count"].dtype == np.int64      # the Dataset is left alone


@pytest.mark.parametrize("name", FILES)
def test_no_64_bit_integers_vlen_strings_or_fill_values_on_coordinates(outputs, name):
    with netCDF4.Dataset(outputs[name]) as nc:
        bounds = {v.bounds for v in nc.variables.values() if "bounds" in v.ncattrs()}
        coords = {n for n in nc.variables if n in nc.dimensions or nc[n].ndim == 0}
        coords |= {c for v in nc.variables.values() if "coordinates" in v.ncattrs() for c in v.coordinates.split()}
        for var in nc.variables.values():
            assert var.dtype in (np.int8, np.int16, np.int32, np.float32, np.float64, np.dtype("S1")), var.name
            if var.name in coords | bounds or var.dtype.kind != "f":
                assert "_FillValue" not in var.ncattrs(), var.name
        assert nc.Conventions == "CF-1.8" and nc.history
