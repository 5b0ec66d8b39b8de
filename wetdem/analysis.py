"""Analysis of coarse-grained fields: the erf fit of the split-bottom flow and the shear band.

Fenistein & van Hecke, Nature 425 (2003) 256; Fenistein, van de Meent & van Hecke, PRL 92 (2004)
094301: the angular velocity of the split-bottom flow follows

    ω/Ω = ½ + ½ erf((r − R_c)/W)

with the band centre R_c and width W depending on the height z. ``fit_band`` fits it at every height
of an omega_ratio(r, z) field; the shear band is |r − R_c(z)| < W(z) (``band_mask``).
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
