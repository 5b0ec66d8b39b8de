"""The end of a study: the runs' study.nc combined into OUT/<name>.nc, the summary and the results table."""
import json
import os

import numpy as np
import xarray as xr

from ..io.atomic import atomic_path
from ..io.fields_file import write_fields
from .dataset import DIALECT_LONG_NAME, MODE_LONG_NAME
from .spec import MODES


def combine(study, results):
    """Combine the runs' study.nc into OUT/<name>.nc: per mode with open_mfdataset(combine="by_coords"),
    then the modes stacked along ``mode`` (outer join). Returns the path (None when nothing to combine)."""
    groups = {}
    for res in results:
        groups.setdefault(res["mode"], []).append(os.path.join(study["out"], res["name"], "study.nc"))
    if not groups:
        return None
    first = min(groups[next(iter(groups))])
    with xr.open_dataset(first) as ref:
        grid = {name: ref[name].values.copy() for name in ("r", "z", "x", "y") if name in ref.coords}

    def snap(ds):
        """Give every run the first run's bin centres when they agree to round-off (the grid follows the
        packing's extent, which may differ in the last digit between runs from the same start)."""
        for name, values in grid.items():
            if name in ds.coords and ds[name].shape == values.shape and not np.array_equal(ds[name].values, values):
                if not np.allclose(ds[name].values, values, rtol=1e-9, atol=1e-12):
                    raise ValueError(f"{ds.encoding.get('source', 'a run')}: its {name} bins differ from those of "
                                     f"{first}; runs of a study must share one grid")
                ds = ds.assign_coords({name: values})
        return ds

    parts = []
    for mode in sorted(groups, key=lambda m: MODES.index(m) if m in MODES else 9):
        with xr.open_mfdataset(sorted(groups[mode]), combine="by_coords", data_vars="minimal", coords="minimal",
                               compat="override", combine_attrs="drop_conflicts", join="outer",
                               preprocess=snap) as ds:
            ds = ds.load()
            # string coordinates as objects: numpy's fixed-width strings would truncate on concatenation
            parts.append(ds.assign_coords(mode=ds["mode"].values.astype(object),
                                          dialect=ds["dialect"].values.astype(object)))
    ds = parts[0] if len(parts) == 1 else xr.concat(parts, dim="mode", data_vars="minimal", coords="minimal",
                                                    compat="override", join="outer",
                                                    combine_attrs="drop_conflicts")
    ds["mode"].attrs.update(long_name=MODE_LONG_NAME)
    ds["dialect"].attrs.update(long_name=DIALECT_LONG_NAME)
    ds.attrs.update(title=f"wetdem study {study['name']}", study=study["name"],
                    study_file=os.path.relpath(study["path"], study["out"]),     # relative: no machine paths
                    comment="runs combined with xarray.open_mfdataset(combine='by_coords') per mode, modes "
                            "stacked along 'mode' (NaN where a combination was not run); see docs/studies.md")
    for name in ("run", "liquid_mode_label", "scene", "liquid_total_mean", "liquid_fixed_mean", "averaging_window",
                 "n_snapshots"):
        ds.attrs.pop(name, None)
    path = os.path.join(study["out"], f"{study['name']}.nc")
    write_fields(ds, path)
    return path


def write_summary(study, results, combined):
    """OUT/summary-<name>.json: every result (cost, numbers, errors) and the combined file, the files named
    relative to OUT (so a committed summary holds no machine's paths)."""
    out = study["out"]

    def relative(path):
        return None if path is None else os.path.relpath(path, out)
    runs = [{k: (relative(v) if k == "start" else v) for k, v in r.items() if k != "traceback"} for r in results]
    with atomic_path(os.path.join(out, f"summary-{study['name']}.json"), ".json") as tmp, open(tmp, "w") as fh:
        json.dump({"study": study["name"], "combined": relative(combined), "runs": runs}, fh, indent=1,
                  default=float)


def format_table(results):
    """A plain-text table of the results (cost and the headline numbers)."""
    rows = [("run", "status", "wall s", "N free", "sim s", "R_c mm", "W mm", "<Z> band", "wc band", "wc out")]
    for r in results:
        if r.get("status") != "complete":
            rows.append((r["name"], "FAILED", r.get("error", "")[:60], "", "", "", "", "", "", ""))
            continue

        def f(key, scale=1.0, fmt="{:.1f}", r=r):
            v = r.get(key)
            return "" if v is None else fmt.format(v * scale)
        rows.append((r["name"], "skipped" if r.get("skipped") else "done", f("wall_s", fmt="{:.0f}"),
                     f("n_free", fmt="{:.0f}"), f("simulated_s", fmt="{:g}"), f("surface_band_centre", 1e3),
                     f("surface_band_width", 1e3), f("mean_contact_number_band", fmt="{:.2f}"),
                     f("water_content_band", fmt="{:.4f}"), f("water_content_outside", fmt="{:.4f}")))
    widths = [max(len(str(row[k])) for row in rows) for k in range(len(rows[0]))]
    return "\n".join("  ".join(str(c).ljust(w) for c, w in zip(row, widths)).rstrip() for row in rows)
