"""A readable summary of a wetdem netCDF file (``wetdem inspect``)."""
import tomllib

import numpy as np
import xarray as xr

KEY_PARAMETERS = ("simulation.duration", "simulation.dt", "geometry.kind", "liquid.mode", "liquid.dialect",
                  "liquid.model", "liquid.bridge_volume", "material.friction")


def _scene_lines(text):
    try:
        scene = tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        return ["  (scene attribute is not valid TOML)"]
    lines = []
    for dotted in KEY_PARAMETERS:
        node = scene
        for part in dotted.split("."):
            node = node.get(part) if isinstance(node, dict) else None
        if node is not None:
            lines.append(f"  {dotted} = {node!r}")
    parts = scene.get("particles", {})
    if "count" in parts:
        lines.append(f"  particles.count = {parts['count']}")
    return lines


def describe(path):
    with xr.open_dataset(path) as ds:
        out = [f"{path}: {ds.attrs.get('title', 'netCDF dataset')}"]
        out.append("dimensions: " + ", ".join(f"{k} = {v}" for k, v in ds.sizes.items()))
        out.append("variables:")
        for name, var in ds.data_vars.items():
            values = np.asarray(var.values, float)
            finite = values[np.isfinite(values)]
            rng = f"{finite.min():.4g} .. {finite.max():.4g}" if finite.size else "no finite values"
            out.append(f"  {name} [{var.attrs.get('units', '?')}] ({', '.join(var.dims)}): {rng}"
                       f"  — {var.attrs.get('long_name', '')}")
        if "liquid_total" in ds:
            total = ds["liquid_total"].values
            if total.size:
                drift = (total.max() - total.min()) / max(abs(total[0]), 1e-300)
                out.append(f"liquid balance: total {total[0]:.6g} m3 at start, {total[-1]:.6g} m3 at end, "
                           f"relative spread {drift:.3g}")
        if "scene" in ds.attrs:
            out.append("scene:")
            out.extend(_scene_lines(ds.attrs["scene"]))
        return "\n".join(out)
