"""`wetdem plot` (wetdem.plot): the figures of a real small run's fields.nc (xz and xyz) and series.nc
and of a synthetic split-bottom fields.nc, each a valid PNG; the empty-bin mask with and without the
file's particle_count; the figures' names, the refusal of a file that is not ours, and the one-line
message without matplotlib."""
import os
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

pytest.importorskip("matplotlib")

from wetdem import plot
from wetdem.analysis import erf_profile
from wetdem.scene import dumps

from scenes import run_cli, small_scene

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _one_line(err):
    assert err.count("\n") == 1 and "Traceback" not in err, err


def _assert_png(path):
    import matplotlib.image
    with open(path, "rb") as fh:
        assert fh.read(8) == PNG_MAGIC, path
    image = matplotlib.image.imread(path)
    assert image.ndim == 3 and image.shape[0] > 200 and image.shape[1] > 200 and image.shape[2] in (3, 4), path
    assert image[..., :3].std() > 0.01, f"{path} is blank"
    assert plot.is_ours(path)


def _bounds(edges):
    return np.stack([edges[:-1], edges[1:]], axis=1)


def _cell(particle_count=False, pressure=False):
    """A synthetic rz fields Dataset of the split-bottom cell: 12 × 8 bins of 2 mm over r = 10..34 mm,
    z = 0..16 mm, packed (φ = 0.6) below z = 10 mm, the kernel's tail (φ = 0.01) in the bin row above,
    empty above that; ω/Ω an erf profile with R_c = 22 mm, W = 3 mm, the band fits the same at the
    packed heights. ``particle_count``: with the file's particle_count and mask (1 where φ ≥ 0.05 and at least 10
    samples, docs/fields.md) and the per-particle ratios NaN where it is 0."""
    r_edges, z_edges = np.linspace(0.010, 0.034, 13), np.linspace(0.0, 0.016, 9)
    r, z = 0.5 * (r_edges[1:] + r_edges[:-1]), 0.5 * (z_edges[1:] + z_edges[:-1])
    packed = z < 0.010
    phi = np.where(packed, 0.6, np.where(z < 0.012, 0.01, 0.0))[None, :].repeat(len(r), 0)
    count = np.where(packed, 50, np.where(z < 0.012, 2, 0))[None, :].repeat(len(r), 0)
    ratio = erf_profile(r, 0.022, 0.003)[:, None].repeat(len(z), 1)
    fields = {"solid_fraction": phi, "omega_ratio": ratio, "water_content": np.full_like(phi, 0.005),
              "coordination_number": np.where(packed, 5.0, 1.0)[None, :].repeat(len(r), 0)}
    if pressure:
        fields["pressure"] = 2000.0 * 9.81 * 0.6 * np.clip(0.010 - z, 0, None)[None, :].repeat(len(r), 0)
    valid = (phi >= 0.05) & (count >= 10)
    if particle_count:
        fields = {name: v if name in ("solid_fraction", "pressure") else np.where(valid, v, np.nan)
                  for name, v in fields.items()}
    units = {"pressure": "Pa"}
    data = {name: (("bridge_volume", "r", "z"), v[None], {"units": units.get(name, "1"), "long_name": name})
            for name, v in fields.items()}
    if particle_count:
        data["particle_count"] = (("bridge_volume", "r", "z"), count[None], {"units": "1"})
        data["mask"] = (("bridge_volume", "r", "z"), valid[None].astype(np.int8), {"units": "1"})
    data["band_centre"] = (("bridge_volume", "z"), np.where(packed, 0.022, np.nan)[None], {"units": "m"})
    data["band_width"] = (("bridge_volume", "z"), np.where(packed, 0.003, np.nan)[None], {"units": "m"})
    zc = np.arange(32)
    prob = np.zeros((3, 32))
    prob[:, 3:8] = [[0.1, 0.2, 0.4, 0.2, 0.1], [0.2, 0.3, 0.3, 0.1, 0.1], [0.05, 0.15, 0.5, 0.2, 0.1]]
    data["contact_number_probability"] = (("bridge_volume", "zone", "contact_number"), prob[None], {"units": "1"})
    data["r_bounds"] = (("r", "bnds"), _bounds(r_edges), {})
    data["z_bounds"] = (("z", "bnds"), _bounds(z_edges), {})
    coords = {"r": ("r", r, {"units": "m"}), "z": ("z", z, {"units": "m"}), "bridge_volume": [1e-11],
              "contact_number": ("contact_number", zc, {"units": "1"}), "zone": ["all", "band", "outside"]}
    return xr.Dataset(data, coords=coords, attrs={"averaging_window": "1 s to 2 s, 10 snapshots every 0.1 s",
                                                  "scene": dumps({"geometry": {"split_radius": 0.025}})})


def _series():
    """A synthetic series Dataset: liquid moving from films into bridges at a constant total."""
    t = np.linspace(0.0, 1.0, 21)
    bridge = 4e-8 * (1 - np.exp(-5 * t))
    formed = np.round(300 * t).astype(np.int64)
    data = {"liquid_film": ("time", 5e-8 - bridge, {"units": "m3"}), "liquid_bridge": ("time", bridge, {"units": "m3"}),
            "liquid_total": ("time", np.full_like(t, 5e-8), {"units": "m3"}),
            "n_bridges": ("time", formed - formed // 3, {"units": "1"}),
            "bridges_formed": ("time", formed, {"units": "1"}),
            "bridges_ruptured": ("time", formed // 3, {"units": "1"})}
    return xr.Dataset(data, coords={"time": ("time", t, {"units": "s"})})


# ---- the empty-bin mask ---------------------------------------------------------------------------------
def test_filled_masks_the_bins_without_particles():
    ds = _cell().isel(bridge_volume=0)
    keep = plot.filled(ds).transpose("r", "z").values
    z = ds["z"].values
    assert np.all(keep[:, z < 0.010]) and not np.any(keep[:, z > 0.010])     # the tail row (φ = 0.01) too


def test_filled_follows_the_files_mask():
    ds = _cell(particle_count=True).isel(bridge_volume=0)
    keep = plot.filled(ds).transpose("r", "z").values
    z = ds["z"].values
    assert np.all(keep[:, z < 0.010]) and not np.any(keep[:, z > 0.010])     # the tail row has 2 samples
    assert np.array_equal(keep, np.isfinite(ds["omega_ratio"].transpose("r", "z").values))


# ---- the figures ----------------------------------------------------------------------------------------
CELL_FIGURES = ["surface_profile", "band", "solid_fraction", "omega_ratio", "water_content", "coordination_number"]


@pytest.mark.parametrize("future", [False, True])
def test_synthetic_cell_gives_every_figure(tmp_path, future):
    path = tmp_path / "fields.nc"
    _cell(particle_count=future, pressure=future).to_netcdf(path)
    written = plot.plot_file(str(path))
    names = CELL_FIGURES + (["pressure"] if future else []) + ["contact_numbers"]
    assert written == [str(tmp_path / f"fields_{name}.png") for name in names]
    for target in written:
        _assert_png(target)


def test_a_study_file_with_several_bridge_volumes_is_refused(tmp_path):
    one = _cell()
    two = one.assign_coords(bridge_volume=[2e-11])
    path = tmp_path / "study.nc"
    xr.concat([one, two], dim="bridge_volume", data_vars="minimal").to_netcdf(path)
    rc, _, err = run_cli(["plot", str(path)])
    _one_line(err)
    assert rc == 2 and "holds 2 bridge volumes" in err


@pytest.fixture(scope="module")
def box_run(tmp_path_factory):
    """A small wet box run (fields over xz) and the same with xyz fields."""
    folder = tmp_path_factory.mktemp("plot")
    scene = folder / "scene.toml"
    scene.write_text(dumps(small_scene()))
    for name, grid in (("xz", "xz"), ("xyz", "xyz")):
        rc, _, err = run_cli(["run", str(scene), "--out", str(folder / name), "--quiet",
                              "--set", f"fields.coordinates={grid}"])
        assert rc == 0, err
    return folder


@pytest.mark.parametrize("grid", ["xz", "xyz"])
def test_real_box_fields_and_series(box_run, tmp_path, grid):
    fields, series = box_run / grid / "fields.nc", box_run / grid / "series.nc"
    rc, out, err = run_cli(["plot", str(fields), "--out", str(tmp_path / "figs")])
    assert rc == 0, err
    maps = ["solid_fraction", "water_content", "coordination_number", "pressure"]
    expected = [str(tmp_path / "figs" / f"fields_{name}.png") for name in maps + ["contact_numbers"]]
    assert out.split() == expected
    rc, out, err = run_cli(["plot", str(series)])                 # default: next to the file
    assert rc == 0, err
    assert out.split() == [str(box_run / grid / f"series_{name}.png") for name in ("liquid_balance", "bridges")]
    for target in expected + out.split():
        _assert_png(target)


# ---- files and messages ---------------------------------------------------------------------------------
def test_a_file_that_is_not_ours_is_refused_unless_overwrite(tmp_path):
    path = tmp_path / "series.nc"
    _series().to_netcdf(path)
    mine = tmp_path / "series_bridges.png"
    mine.write_bytes(b"my own figure")
    rc, _, err = run_cli(["plot", str(path)])
    _one_line(err)
    assert rc == 2 and str(mine) in err and "--overwrite" in err
    assert mine.read_bytes() == b"my own figure" and not (tmp_path / "series_liquid_balance.png").exists()
    rc, out, err = run_cli(["plot", str(path), "--overwrite"])
    assert rc == 0 and str(mine) in out.split(), err
    _assert_png(mine)
    before = {name: os.stat(tmp_path / name).st_ino for name in os.listdir(tmp_path)}
    rc, out, err = run_cli(["plot", str(path)])                   # its own figures are replaced
    assert rc == 0, err
    after = {name: os.stat(tmp_path / name).st_ino for name in os.listdir(tmp_path)}
    assert sorted(after) == sorted(before)                        # no temporary file left
    assert all(after[name] != before[name] for name in ("series_bridges.png", "series_liquid_balance.png"))


def test_unknown_and_missing_files_are_named(tmp_path):
    rc, _, err = run_cli(["plot", str(tmp_path / "none.nc")])
    _one_line(err)
    assert rc == 2 and "FILE: not found" in err
    other = tmp_path / "other.nc"
    xr.Dataset({"a": ("t", [1.0, 2.0])}).to_netcdf(other)
    rc, _, err = run_cli(["plot", str(other)])
    _one_line(err)
    assert rc == 2 and "neither a wetdem fields.nc" in err
    text = tmp_path / "notes.nc"
    text.write_text("not netCDF")
    rc, _, err = run_cli(["plot", str(text)])
    _one_line(err)
    assert rc == 2 and "cannot be read as netCDF" in err


def test_without_matplotlib_one_line_names_the_extra(tmp_path, monkeypatch):
    path = tmp_path / "fields.nc"
    _cell().to_netcdf(path)
    monkeypatch.setitem(sys.modules, "matplotlib", None)          # import matplotlib raises ImportError
    rc, _, err = run_cli(["plot", str(path)])
    _one_line(err)
    assert rc == 2 and 'pip install -e ".[plots]"' in err
    assert os.listdir(tmp_path) == ["fields.nc"]


def test_wetdem_imports_without_matplotlib():
    code = "import sys; sys.modules['matplotlib'] = None; import wetdem, wetdem.cli, wetdem.plot"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=os.environ)
    assert done.returncode == 0, done.stderr
