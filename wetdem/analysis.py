"""Analysis of a run: the erf fit of the split-bottom flow and the shear band, the surface flow and the
water content in and outside the band, and the run's liquid parameter (the study coordinate).

Fenistein & van Hecke, Nature 425 (2003) 256; Fenistein, van de Meent & van Hecke, PRL 92 (2004)
094301: the angular velocity of the split-bottom flow follows

    ω/Ω = ½ + ½ erf((r − R_c)/W)

with the band centre R_c and width W depending on the height z. ``fit_band`` fits it at every height
of an omega_ratio(r, z) field; the shear band is |r − R_c(z)| < W(z) (``band_mask``). ``surface_fit``
fits the surface flow (the profile just below the free surface); ``run_numbers`` and ``window_numbers``
give the headline numbers of a run's fields (water content and coordination in and outside the band) that
``wetdem study`` stores in study.nc (docs/studies.md).

Imports: numpy and math only at module level; scipy (erf, curve_fit) is imported where a fit runs, since
wetdem.fields imports this module and ``load_scene`` imports wetdem.fields (scipy.optimize takes seconds
to import).
"""
import math

import numpy as np


def erf_profile(r, centre, width):
    """ω/Ω = ½ + ½ erf((r − R_c)/W)."""
    from scipy.special import erf
    return 0.5 + 0.5 * erf((np.asarray(r, float) - centre) / width)


def fit_erf(r, ratio, min_points=4):
    """Least-squares fit (scipy.optimize.curve_fit) of ``erf_profile`` to ω/Ω samples at radii ``r``.

    Returns (R_c, W) [m], or (nan, nan) when there are fewer than ``min_points`` finite samples, the
    profile does not rise through ½ (no band to fit), or the fit fails. R_c is bounded to the sampled
    radii and W to (10⁻³, 10) × their span.
    """
    from scipy.optimize import curve_fit
    r = np.asarray(r, float)
    ratio = np.asarray(ratio, float)
    ok = np.isfinite(r) & np.isfinite(ratio)
    r, ratio = r[ok], ratio[ok]
    if len(r) < min_points or ratio.max() - ratio.min() < 0.2 or not ratio.min() < 0.5 < ratio.max():
        return math.nan, math.nan
    span = float(r.max() - r.min())
    order = np.argsort(r)
    r_sorted, y_sorted = r[order], ratio[order]
    crossing = int(np.argmax(y_sorted >= 0.5))
    guess = float(r_sorted[crossing]) if crossing > 0 else float(r_sorted.mean())
    p0 = (min(max(guess, r.min()), r.max()), 0.1 * span)
    try:
        (centre, width), _ = curve_fit(erf_profile, r, ratio, p0=p0,
                                       bounds=([r.min(), 1e-3 * span], [r.max(), 10.0 * span]))
    except (RuntimeError, ValueError):
        return math.nan, math.nan
    return float(centre), float(width)


def fit_band(omega_ratio, r, z, min_points=4):
    """R_c(z), W(z) [m] of the erf fit at every height of an ``omega_ratio`` field shaped (len(r), len(z))
    (NaN where a height has no usable profile). Accepts an xarray DataArray with dims r, z as well."""
    if hasattr(omega_ratio, "dims"):
        omega_ratio = omega_ratio.squeeze().transpose("r", "z").values
    values = np.asarray(omega_ratio, float)
    centre = np.full(len(z), np.nan)
    width = np.full(len(z), np.nan)
    for k in range(len(z)):
        centre[k], width[k] = fit_erf(r, values[:, k], min_points)
    return centre, width


def band_mask(r, z, centre, width):
    """(len(r), len(z)) booleans: the bin centre lies in the shear band |r − R_c(z)| < W(z) (False at
    heights without a fit)."""
    r = np.asarray(r, float)[:, None]
    centre = np.asarray(centre, float)[None, :]
    width = np.asarray(width, float)[None, :]
    with np.errstate(invalid="ignore"):
        return np.abs(r - centre) < width


def surface_fit(omega_ratio, solid_fraction, r, z, depth=(1.0, 3.0)):
    """The surface flow: the surface height h (where the r-averaged solid fraction falls to half its bulk
    value), the ω/Ω profile averaged (solid-fraction weighted) over depth[0]..depth[1] bin heights below
    it, and its erf fit. Returns (h, profile, R_c, W); NaNs when there is no profile."""
    om = np.asarray(omega_ratio, float)
    phi = np.nan_to_num(np.asarray(solid_fraction, float))
    r, z = np.asarray(r, float), np.asarray(z, float)
    phi_z = phi.mean(axis=0)
    if not np.any(phi_z > 0):
        return math.nan, np.full(len(r), np.nan), math.nan, math.nan
    filled = phi_z > 0.05 * phi_z.max()
    top = np.max(np.nonzero(filled)[0])
    bulk = float(np.median(phi_z[: max(1, top // 2 + 1)]))
    above = np.nonzero(phi_z >= 0.5 * bulk)[0]
    k = int(above.max())
    if k + 1 < len(z) and phi_z[k] > phi_z[k + 1]:      # interpolate the half-bulk crossing
        frac = (phi_z[k] - 0.5 * bulk) / (phi_z[k] - phi_z[k + 1])
        h = float(z[k] + frac * (z[k + 1] - z[k]))
    else:
        h = float(z[k])
    dz = float(z[1] - z[0]) if len(z) > 1 else 1.0
    sel = (z > h - depth[1] * dz) & (z < h - depth[0] * dz)
    if not sel.any():
        sel = np.zeros(len(z), bool)
        sel[k] = True
    w = phi[:, sel]
    with np.errstate(invalid="ignore", divide="ignore"):
        profile = np.nansum(np.nan_to_num(om[:, sel]) * w, axis=1) / w.sum(axis=1)
    profile = np.where(w.sum(axis=1) > 0, profile, np.nan)
    centre, width = fit_erf(r, profile)
    return h, profile, centre, width


def zone_water_content(liquid, solid, in_band, outside):
    """Σ liquid / Σ solid volume over the band bins and over the outside bins (NaN when empty)."""
    def ratio(mask):
        s = float(solid[mask].sum())
        return float(liquid[mask].sum()) / s if s > 0 else math.nan
    return ratio(in_band), ratio(outside)


def run_numbers(ds):
    """The headline numbers of one run's fields (a fields.nc Dataset with an (r, z) grid; its first
    ``bridge_volume`` entry). Returns (numbers, in_band, outside, profile):

    numbers: water_content (Σ binned liquid / Σ binned solid volume), water_content_band and
    water_content_outside (the same over the band bins of the fields' band_centre/band_width and over the
    bins outside it), water_content_grain_band and water_content_grain_outside (the same with the grains' own
    liquid at their centres, liquid_volume_grain; NaN in fields without it or with it unknown, NaN in every
    bin), surface_height, surface_band_centre, surface_band_width (``surface_fit``) and
    mean_contact_number_<zone> (the mean of each zone's P(Z); NaN for an empty zone);
    in_band, outside: the (r, z) masks of the zones (False everywhere without a band);
    profile: the surface ω/Ω profile over r (NaN without omega_ratio).
    """
    r, z = ds["r"].values, ds["z"].values
    solid = (ds["solid_fraction"].isel(bridge_volume=0) * ds["bin_volume"]).transpose("r", "z").values
    liquid = ds["liquid_volume"].isel(bridge_volume=0).transpose("r", "z").values
    solid0, liquid0 = np.nan_to_num(solid), np.nan_to_num(liquid)
    numbers = {"water_content": float(liquid0.sum() / solid0.sum()) if solid0.sum() > 0 else math.nan}
    if "band_centre" in ds:
        centre = ds["band_centre"].isel(bridge_volume=0).values
        width = ds["band_width"].isel(bridge_volume=0).values
        in_band = band_mask(r, z, centre, width)
        outside = ~in_band & np.isfinite(centre)[None, :]
    else:
        in_band = outside = np.zeros((len(r), len(z)), bool)
    wb, wo = zone_water_content(liquid0, solid0, in_band, outside)
    numbers.update(water_content_band=wb, water_content_outside=wo)
    grain = ds["liquid_volume_grain"].isel(bridge_volume=0).transpose("r", "z").values \
        if "liquid_volume_grain" in ds else None
    if grain is not None and not np.isnan(grain).all():
        wb, wo = zone_water_content(np.nan_to_num(grain), solid0, in_band, outside)
    else:
        wb = wo = math.nan
    numbers.update(water_content_grain_band=wb, water_content_grain_outside=wo)
    if "omega_ratio" in ds:
        h, profile, rc, wd = surface_fit(ds["omega_ratio"].isel(bridge_volume=0).transpose("r", "z").values,
                                         ds["solid_fraction"].isel(bridge_volume=0).transpose("r", "z").values, r, z)
    else:
        h, profile, rc, wd = math.nan, np.full(len(r), np.nan), math.nan, math.nan
    numbers.update(surface_height=h, surface_band_centre=rc, surface_band_width=wd)
    prob = ds["contact_number_probability"].isel(bridge_volume=0).values
    zc = ds["contact_number"].values
    for k, zone in enumerate(ds["zone"].values):
        numbers[f"mean_contact_number_{zone}"] = float(np.sum(prob[k] * zc)) if np.all(np.isfinite(prob[k])) \
            else math.nan
    return numbers, in_band, outside, profile


def window_numbers(solid, liquid, contacts, number, in_band, outside):
    """Water content and coordination per time window: the solid and liquid volumes, contacts and
    particles per bin shaped (window, r, z) and the zone masks (r, z) → (water-content map (window, r, z),
    band and outside water content (window, 2), water content of all binned particles (window,),
    coordination number in the band (window,)); NaN where a window or zone is empty."""
    n = len(solid)
    with np.errstate(invalid="ignore", divide="ignore"):
        wc_map = np.where(solid > 0, liquid / np.where(solid > 0, solid, 1), np.nan)
    zones = np.array([zone_water_content(liquid[k], solid[k], in_band, outside) for k in range(n)]).reshape(n, 2)
    total = np.array([liquid[k].sum() / solid[k].sum() if solid[k].sum() > 0 else np.nan for k in range(n)])
    coord_band = np.array([float(contacts[k][in_band].sum() / number[k][in_band].sum())
                           if number[k][in_band].sum() > 0 else np.nan for k in range(n)])
    return wc_map, zones, total, coord_band


def study_bridge_volume(scene, radii):
    """A run's liquid parameter as one number [m³], the value of the length-1 ``bridge_volume`` dimension
    of its fields (the study coordinate): liquid.bridge_volume in fixed mode; in migration mode the mean
    initial liquid per particle (film_volume, or water_content × the mean volume of ``radii``, the moving
    particles); 0 when dry. The scene's parameter, not a measured mean."""
    liquid = scene["liquid"]
    if liquid["mode"] == "fixed":
        return float(liquid["bridge_volume"])
    if liquid["mode"] == "migration":
        if liquid["water_content"] is not None:
            return float(liquid["water_content"] * np.mean(4.0 / 3.0 * np.pi * np.asarray(radii) ** 3))
        return float(liquid["film_volume"] or 0.0)
    return 0.0
