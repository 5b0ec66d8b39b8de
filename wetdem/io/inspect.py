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


def _fields_lines(ds):
    """What a fields.nc holds beyond its variables: the grid, the window, the liquid balance, P(Z), the band."""
    a = ds.attrs
    out = []
    axes = [d for d in ("r", "x", "y", "z") if d in ds.dims]
    spacing = ", ".join(f"{d}: {ds.sizes[d]} bins of {float(ds[f'{d}_bounds'][0, 1] - ds[f'{d}_bounds'][0, 0]):.4g} m "
                        f"over {float(ds[f'{d}_bounds'][0, 0]):.4g} .. {float(ds[f'{d}_bounds'][-1, 1]):.4g} m"
                        for d in axes)
    out.append(f"grid: {a.get('coordinates_kind', '?')} ({spacing})")
    method = a.get("coarse_graining", "?")
    if method != "centre":
        out.append(f"coarse-graining: {method}, width w = {a.get('kernel_width', float('nan')):.4g} m, cut-off "
                   f"{a.get('kernel_cutoff', float('nan')):.4g} m; edges {a.get('edges', '?')}")
    else:
        out.append(f"coarse-graining: centre binning; edges {a.get('edges', '?')}")
    out.append(f"time average: {a.get('averaging_window', '?')}")
    if "mask" in ds:
        valid = int(ds["mask"].sum())
        out.append(f"mask: {valid} of {ds['mask'].size} bins valid ({ds['mask'].attrs.get('long_name', '')})")
    if "liquid_volume" in ds:
        binned = float(ds["liquid_volume"].sum())
        film = float(ds["liquid_volume_film"].sum()) if "liquid_volume_film" in ds else float("nan")
        bridge = float(ds["liquid_volume_bridge"].sum()) if "liquid_volume_bridge" in ds else float("nan")
        total = float(a.get("liquid_total_mean", float("nan")))
        fixed = float(a.get("liquid_fixed_mean", 0.0))
        line = f"liquid balance: binned {binned:.6g} m3 (films {film:.6g}, bridges {bridge:.6g})"
        if total > 0:
            line += (f"; simulation total {total:.6g} m3 (on fixed particles {fixed:.3g}); binned / (total - fixed)"
                     f" = {binned / max(total - fixed, 1e-300):.9f}")
        else:
            line += "; dry (no liquid)"
        out.append(line)
    if "contact_number_probability" in ds:
        p = ds["contact_number_probability"].squeeze("bridge_volume", drop=True) \
            if "bridge_volume" in ds["contact_number_probability"].dims else ds["contact_number_probability"]
        zc = ds["contact_number"].values
        parts = []
        zones = p["zone"].values if "band_centre" in ds else ["all"]
        for zone in zones:
            row = p.sel(zone=zone).values
            if np.all(np.isfinite(row)):
                parts.append(f"{zone}: mean Z {float(np.sum(row * zc)):.3f}, sum P {float(row.sum()):.6f}")
            else:
                parts.append(f"{zone}: no particles")
        out.append("P(Z): " + "; ".join(parts))
    if "band_centre" in ds:
        c, w = ds["band_centre"].values.ravel(), ds["band_width"].values.ravel()
        ok = np.isfinite(c)
        if ok.any():
            out.append(f"shear band (erf fit at {int(ok.sum())} of {len(c)} heights): R_c {np.nanmin(c):.4g} .. "
                       f"{np.nanmax(c):.4g} m, W {np.nanmin(w):.4g} .. {np.nanmax(w):.4g} m")
        else:
            out.append("shear band: no height gave an erf fit")
    return out


LABELLED = ("pair", "component", "tensor_component")      # dimensions whose labels get a range each


def _range(values):
    values = np.asarray(values, float)
    finite = values[np.isfinite(values)]
    return f"{finite.min():.4g} .. {finite.max():.4g}" if finite.size else "no finite values"


def _variable_line(name, var):
    """One variable: units, dimensions and range, by label along a component / tensor_component / pair
    dimension."""
    head = f"  {name} [{var.attrs.get('units', '?')}] ({', '.join(var.dims)}): "
    labelled = [d for d in LABELLED if d in var.dims]
    if not labelled:
        return head + _range(var.values) + f"  — {var.attrs.get('long_name', '')}"
    stacked = var.stack(label=labelled)
    parts = [f"{'/'.join(str(v) for v in (key if isinstance(key, tuple) else (key,)))} "
             f"{_range(stacked.isel(label=k).values)}" for k, key in enumerate(stacked["label"].values)]
    return head + "; ".join(parts) + f"  — {var.attrs.get('long_name', '')}"


def describe(path):
    with xr.open_dataset(path, decode_times=False) as ds:      # times in seconds, as wetdem writes them
        out = [f"{path}: {ds.attrs.get('title', 'netCDF dataset')}"]
        out.append("dimensions: " + ", ".join(f"{k} = {v}" for k, v in ds.sizes.items()))
        if "solid_fraction" in ds:
            out.extend(_fields_lines(ds))
        out.append("variables:")
        for name, var in ds.data_vars.items():
            if name.endswith("_bounds"):
                continue
            out.append(_variable_line(name, var))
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
