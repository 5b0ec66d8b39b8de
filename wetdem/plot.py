"""The standard figures of a run as PNG files (``wetdem plot FILE.nc``, docs/fields.md "Figures").

A fields.nc of the split-bottom cell (rz bins) gives the surface ω/Ω profile with its erf fit
(wetdem.analysis: ``surface_fit`` and the file's top ``band_centre``/``band_width`` through
``erf_profile``), R_c(z) and W(z), maps over (r, z) of the fields in ``MAPS`` that the file holds, and
P(Z) per zone; a box's fields.nc (xz, or xyz through its middle y bin) its maps over (x, z) and P(Z); a
series.nc the liquid balance (films, bridges, total and the total's relative drift) and the bridge
counts over time. Empty bins are grey on the maps (``filled``).

Each figure goes to ``<stem>_<name>.png`` (stem: the file's name without .nc) in the output folder,
written atomically and tagged in its PNG text as ``Software: wetdem plot``; such a file is replaced by
the next ``wetdem plot``, any other file of that name is refused unless ``overwrite``. Lengths are drawn
in mm, everything else in the units of the variable's ``units`` attribute.

matplotlib (the ``plots`` extra) is imported inside the drawing functions only: wetdem imports without
it; the figures are drawn on Agg canvases (no screen, no pyplot state).
"""
import os
import re
import tomllib
from functools import partial

import numpy as np
import xarray as xr

from .analysis import erf_profile, surface_fit
from .errors import SceneError
from .io.atomic import atomic_path

MAPS = ("solid_fraction", "omega_ratio", "water_content", "coordination_number", "pressure")
LABELS = {"r": "distance from the axis r", "x": "x", "y": "y", "z": "height z",
          "solid_fraction": "solid fraction φ", "omega_ratio": "ω/Ω", "water_content": "water content",
          "coordination_number": "coordination number Z", "pressure": "pressure p",
          "band_centre": "band centre $R_c$", "band_width": "band width $W$",
          "contact_number_probability": "P(Z)", "contact_number": "contact number Z",
          "liquid_film": "films", "liquid_bridge": "bridges", "liquid_total": "total",
          "n_bridges": "bridges present", "bridges_formed": "formed (cumulative)",
          "bridges_ruptured": "ruptured (cumulative)", "time": "time t"}
COLORMAPS = {"solid_fraction": "viridis", "omega_ratio": "coolwarm", "water_content": "Blues",
             "coordination_number": "magma", "pressure": "cividis"}
MIN_SOLID_FRACTION = 0.05     # 1: a bin below it counts as empty in a file without particle_count
TAG = "wetdem plot"           # PNG text "Software" of the figures this module writes
MM = 1e3                      # mm per m
INSTALL = 'pip install -e ".[plots]"'


def filled(ds):
    """Booleans over the grid's dimensions: the bins that hold particles. The file's ``mask`` (1 where its
    per-particle ratios are defined: docs/fields.md, the mask rule) where it has one, else the bins with
    solid_fraction ≥ MIN_SOLID_FRACTION (dropping the kernel's tails above a free surface and bins no particle
    reached)."""
    if "mask" in ds:
        return ds["mask"] == 1
    return ds["solid_fraction"] >= MIN_SOLID_FRACTION


def _one_run(ds, path):
    """The Dataset of one run: its single ``bridge_volume`` entry dropped (a combined study's file is
    refused)."""
    if "bridge_volume" not in ds.dims:
        return ds
    if ds.sizes["bridge_volume"] != 1:
        raise SceneError("FILE", f"holds {ds.sizes['bridge_volume']} bridge volumes; wetdem plot draws one run's "
                         "fields.nc", path)
    return ds.isel(bridge_volume=0, drop=True)


REQUIRED = {"rz": ("r_bounds", "z_bounds", "contact_number_probability"),
            "xz": ("x_bounds", "z_bounds", "contact_number_probability"),
            "xyz": ("x_bounds", "y_bounds", "z_bounds", "contact_number_probability"),
            "series": ("liquid_film", "liquid_bridge", "liquid_total", "n_bridges", "bridges_formed",
                       "bridges_ruptured")}


def file_kind(ds, path):
    """``rz``, ``xz`` or ``xyz`` (a fields.nc and its grid) or ``series`` (a series.nc); any other file,
    or one without the variables its figures need, is refused naming them."""
    if "solid_fraction" in ds:
        kind = "rz" if "r" in ds.dims else ("xyz" if "y" in ds.dims else "xz")
    elif "liquid_total" in ds and "time" in ds.dims:
        kind = "series"
    else:
        raise SceneError("FILE", "is neither a wetdem fields.nc (solid_fraction) nor a series.nc (liquid_total over "
                         "time)", path)
    missing = [name for name in REQUIRED[kind] if name not in ds]
    if missing:
        raise SceneError("FILE", f"lacks {', '.join(missing)} of a wetdem {kind} file", path)
    return kind


def _units(var):
    """A variable's ``units`` attribute for an axis label, exponents raised (``kg m-3`` → kg m⁻³)."""
    return re.sub(r"([A-Za-z])(-?\d+)", r"\1$^{\2}$", str(var.attrs.get("units", "?")))


def _label(var, name=None):
    name = name or var.name
    return f"{LABELS.get(name, name)} [{_units(var)}]"


def _length(var):
    """Values [mm] and axis label of a length variable (units m)."""
    if var.attrs.get("units") != "m":
        raise SceneError(var.name, f"units must be m for a length axis (got {var.attrs.get('units')!r})")
    return np.asarray(var.values, float) * MM, f"{LABELS.get(var.name, var.name)} [mm]"


def _edges(ds, axis):
    """Bin edges [mm] along ``axis`` from its CF bounds."""
    bounds = np.asarray(ds[f"{axis}_bounds"].values, float)
    return np.append(bounds[:, 0], bounds[-1, 1]) * MM


def _scene(ds):
    """The scene attribute as a dict ({} when absent or unreadable)."""
    try:
        return tomllib.loads(ds.attrs.get("scene", ""))
    except tomllib.TOMLDecodeError:
        return {}


def _split_radius(ds):
    """R_s [mm] of the cell's scene, or None."""
    value = _scene(ds).get("geometry", {}).get("split_radius")
    return None if value is None else float(value) * MM


def _figure(width, height):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=(width, height), dpi=120, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _window(ds):
    return f"time average {ds.attrs['averaging_window']}" if "averaging_window" in ds.attrs else ""


def _plane(ds, kind):
    """(horizontal axis name, the Dataset on the (axis, z) plane, a note on the plane): xyz is cut at its
    middle y bin."""
    if kind == "rz":
        return "r", ds, "averaged over the azimuth"
    if kind == "xz":
        return "x", ds, "averaged over y"
    k = ds.sizes["y"] // 2
    return "x", ds.isel(y=k), f"slice at y = {float(ds['y'][k]) * MM:.3g} mm (middle bin)"


def draw_map(ds, kind, name):
    """A field over (r, z) or (x, z) with its colour bar; empty bins blank (grey); on ω/Ω the band
    R_c(z) ± W(z)."""
    axis, plane, note = _plane(ds, kind)
    keep = filled(plane).transpose(axis, "z").values
    values = np.where(keep, plane[name].transpose(axis, "z").values, np.nan)
    h, zed = _edges(plane, axis), _edges(plane, "z")
    rows = np.nonzero(keep.any(axis=0))[0]
    top = zed[rows.max() + 1] if rows.size else zed[-1]
    aspect = (top - zed[0]) / (h[-1] - h[0])
    fig = _figure(7.5, min(max(5.4 * aspect + 1.5, 3.0), 9.0))
    ax = fig.add_subplot()
    ax.set_facecolor("0.85")
    mesh = ax.pcolormesh(h, zed, np.ma.masked_invalid(values).T, cmap=COLORMAPS.get(name, "viridis"),
                         vmin=0.0 if name == "omega_ratio" else None, vmax=1.0 if name == "omega_ratio" else None)
    fig.colorbar(mesh, cax=ax.inset_axes([1.03, 0.0, 0.035, 1.0]), label=_label(plane[name]))
    if name == "omega_ratio" and "band_centre" in plane:
        z = plane["z"].values * MM
        centre, width = plane["band_centre"].values * MM, plane["band_width"].values * MM
        ax.plot(centre, z, "k-", lw=1.5, label="band centre $R_c(z)$")
        ax.plot(centre - width, z, "k--", lw=1, label="$R_c \\pm W$")
        ax.plot(centre + width, z, "k--", lw=1)
        ax.legend(loc="upper left", fontsize="small", framealpha=0.8)
    ax.set_xlim(h[0], h[-1])
    ax.set_ylim(zed[0], top)
    ax.set_aspect("equal")
    ax.set_xlabel(f"{LABELS[axis]} [mm]")
    ax.set_ylabel(f"{LABELS['z']} [mm]")
    ax.set_title(f"{LABELS.get(name, name)} over ({axis}, z), {note}; grey: no particles\n{_window(plane)}",
                 fontsize="medium")
    return fig


def draw_surface_profile(ds, kind):
    """ω/Ω against r just below the free surface (``surface_fit``: its depth-averaged profile and erf
    fit) and in the highest bin row that holds particles (``filled``) and has a band fit in the file (its
    band_centre, band_width)."""
    r, r_label = _length(ds["r"])
    om = ds["omega_ratio"].transpose("r", "z").values
    phi = ds["solid_fraction"].transpose("r", "z").values
    height, profile, centre, width = surface_fit(om, phi, ds["r"].values, ds["z"].values)
    fine = np.linspace(r[0], r[-1], 300)
    fig = _figure(7.0, 4.6)
    ax = fig.add_subplot()
    ax.plot(r, profile, "ko", label=f"surface profile (1–3 bins below h = {height * MM:.3g} mm)")
    if np.isfinite(centre):
        ax.plot(fine, erf_profile(fine / MM, centre, width), "k-",
                label=f"erf fit: $R_c$ = {centre * MM:.3g} mm, $W$ = {width * MM:.3g} mm")
    keep = filled(ds).transpose("r", "z").values
    fitted = np.nonzero(np.isfinite(ds["band_centre"].values) & keep.any(axis=0))[0]
    if fitted.size:
        k = fitted.max()
        c, w = float(ds["band_centre"][k]), float(ds["band_width"][k])
        ax.plot(r, np.where(keep[:, k], om[:, k], np.nan), "s", color="tab:blue", mfc="none",
                label=f"z = {float(ds['z'][k]) * MM:.3g} mm (highest filled bin row with a band fit)")
        ax.plot(fine, erf_profile(fine / MM, c, w), "--", color="tab:blue",
                label=f"its fit: $R_c$ = {c * MM:.3g} mm, $W$ = {w * MM:.3g} mm")
    split = _split_radius(ds)
    if split is not None:
        ax.axvline(split, color="0.5", lw=1, ls=":", label=f"split $R_s$ = {split:.3g} mm")
    ax.set_xlabel(r_label)
    ax.set_ylabel(_label(ds["omega_ratio"]))
    ax.set_ylim(-0.1, 1.15)
    ax.legend(loc="upper left", fontsize="small")
    ax.set_title("surface flow: ω/Ω = ½ + ½ erf((r − $R_c$)/$W$)\n" + _window(ds), fontsize="medium")
    return fig


def draw_band(ds, kind):
    """R_c(z) and W(z) of the file's erf fits (heights without a fit left out)."""
    z, z_label = _length(ds["z"])
    fig = _figure(8.0, 4.6)
    axes = fig.subplots(1, 2, sharey=True)
    for ax, name in zip(axes, ("band_centre", "band_width")):
        values, label = _length(ds[name])
        ax.plot(values, z, "o-")
        ax.set_xlabel(label)
        ax.grid(alpha=0.3)
    split = _split_radius(ds)
    if split is not None:
        axes[0].axvline(split, color="0.5", lw=1, ls=":", label=f"split $R_s$ = {split:.3g} mm")
        axes[0].legend(fontsize="small")
    axes[0].set_ylabel(z_label)
    ok = np.isfinite(ds["band_centre"].values)
    fig.suptitle(f"shear band of the erf fits (fitted at {int(ok.sum())} of {ok.size} heights)\n{_window(ds)}",
                 fontsize="medium")
    return fig


def draw_contact_numbers(ds, kind):
    """P(Z) of each zone that holds particles (all; in and outside the band in the cell), mean Z in the
    legend; Z up to the highest class with counts."""
    prob = ds["contact_number_probability"]
    zc = ds["contact_number"].values
    zones = [zone for zone in prob["zone"].values if np.all(np.isfinite(prob.sel(zone=zone).values))]
    used = np.nonzero(np.nansum(prob.values, axis=0) > 0)[0]
    last = int(zc[used.max()]) if used.size else int(zc[-1])
    fig = _figure(7.0, 4.6)
    ax = fig.add_subplot()
    for zone in zones:
        row = prob.sel(zone=zone).values
        ax.plot(zc, row, "o-", ms=4, label=f"{zone}: mean Z = {float(np.sum(row * zc)):.2f}")
    ax.set_xlim(-0.5, last + 0.5)
    ax.set_xlabel(_label(ds["contact_number"]))
    ax.set_ylabel(_label(prob))
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    ax.set_title(f"contact-number probability ({'band: |r − $R_c(z)$| < $W(z)$' if kind == 'rz' else 'all bins'})\n"
                 + _window(ds), fontsize="medium")
    return fig


def draw_liquid_balance(ds, kind):
    """Films, bridges and their total over time, and the total's relative drift (V(t) − V(0))/V(0)."""
    t = ds["time"].values
    fig = _figure(7.0, 6.0)
    top, bottom = fig.subplots(2, 1, sharex=True)
    for name, style in (("liquid_film", "-"), ("liquid_bridge", "-"), ("liquid_total", "k--")):
        top.plot(t, ds[name].values, style, label=LABELS[name])
    top.set_ylabel(f"liquid volume [{_units(ds['liquid_total'])}]")
    top.legend(fontsize="small")
    top.grid(alpha=0.3)
    total = ds["liquid_total"].values
    title = "liquid balance"
    if total.size and total[0] != 0:
        drift = (total - total[0]) / total[0]
        bottom.plot(t, drift, "k-")
        title += f" (largest |drift| {np.abs(drift).max():.3g})"
    else:
        bottom.text(0.5, 0.5, "no liquid at the first output", ha="center", va="center", transform=bottom.transAxes)
    bottom.set_ylabel("relative drift of the total [1]")
    bottom.set_xlabel(_label(ds["time"]))
    bottom.grid(alpha=0.3)
    fig.suptitle(title, fontsize="medium")
    return fig


def draw_bridges(ds, kind):
    """The bridges at each output time, and those formed and ruptured since the start."""
    t = ds["time"].values
    fig = _figure(7.0, 6.0)
    top, bottom = fig.subplots(2, 1, sharex=True)
    top.plot(t, ds["n_bridges"].values, "k-")
    top.set_ylabel(_label(ds["n_bridges"], "n_bridges"))
    for name in ("bridges_formed", "bridges_ruptured"):
        bottom.plot(t, ds[name].values, label=LABELS[name])
    bottom.set_ylabel(f"bridges [{_units(ds['bridges_formed'])}]")
    bottom.set_xlabel(_label(ds["time"]))
    bottom.legend(fontsize="small")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    fig.suptitle("capillary bridges", fontsize="medium")
    return fig


def figures(ds, kind):
    """[(name, draw)] of the figures a file of this kind gets; ``draw(ds, kind)`` returns the Figure."""
    if kind == "series":
        return [("liquid_balance", draw_liquid_balance), ("bridges", draw_bridges)]
    out = []
    if "omega_ratio" in ds and "band_centre" in ds:
        out += [("surface_profile", draw_surface_profile), ("band", draw_band)]
    out += [(name, partial(draw_map, name=name)) for name in MAPS if name in ds]
    return out + [("contact_numbers", draw_contact_numbers)]


def is_ours(path):
    """True when ``path`` is a PNG that wetdem plot wrote (its text ``Software`` is TAG)."""
    from PIL import Image, UnidentifiedImageError      # pillow: a dependency of matplotlib
    try:
        with Image.open(path) as image:
            return image.format == "PNG" and image.text.get("Software") == TAG
    except (OSError, UnidentifiedImageError):
        return False


def _require_matplotlib():
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise SceneError("matplotlib", f"not installed; wetdem plot needs it: {INSTALL}") from None


def plot_file(path, out=None, overwrite=False):
    """Draw the figures of a fields.nc or series.nc into ``out`` (default: the file's folder; created
    when missing) as ``<stem>_<name>.png``; returns the paths written. A target that exists and is not
    a figure of wetdem plot is refused before anything is drawn, unless ``overwrite``."""
    _require_matplotlib()
    if not os.path.isfile(path):
        raise SceneError("FILE", "not found", path)
    try:
        with xr.open_dataset(path, decode_times=False) as ds:      # times in seconds (docs/fields.md, CF)
            ds = ds.load()
    except (OSError, ValueError):
        raise SceneError("FILE", "cannot be read as netCDF", path) from None
    ds = _one_run(ds, path)
    kind = file_kind(ds, path)
    folder = out if out is not None else (os.path.dirname(os.path.abspath(path)))
    stem = os.path.splitext(os.path.basename(path))[0]
    todo = [(os.path.join(folder, f"{stem}_{name}.png"), draw) for name, draw in figures(ds, kind)]
    foreign = [target for target, _ in todo if os.path.exists(target) and not is_ours(target)]
    if foreign and not overwrite:
        more = f" (and {len(foreign) - 1} more)" if len(foreign) > 1 else ""
        raise SceneError(foreign[0], f"exists and is not a figure of wetdem plot{more}; replace it with --overwrite "
                         "or write elsewhere with --out DIR")
    os.makedirs(folder, exist_ok=True)
    written = []
    for target, draw in todo:
        fig = draw(ds, kind)
        with atomic_path(target, ".png") as tmp:
            fig.savefig(tmp, format="png", metadata={"Software": TAG, "Source": os.path.abspath(path)})
        written.append(target)
    return written
