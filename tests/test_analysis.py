"""The erf fit of the split-bottom profile and the shear band (wetdem.analysis)."""
import math

import numpy as np
import pytest
from scipy.special import erf

from wetdem.analysis import band_mask, erf_profile, fit_band, fit_erf


def test_fit_recovers_known_centre_and_width_per_height():
    rng = np.random.default_rng(4)
    r = np.linspace(0.015, 0.11, 48)
    z = np.linspace(0.002, 0.038, 10)
    centre = 0.085 - 0.6 * z            # the band moves inward with height (Fenistein & van Hecke)
    width = 0.004 + 0.3 * z             # and widens
    ratio = 0.5 + 0.5 * erf((r[:, None] - centre[None, :]) / width[None, :])
    noisy = ratio + rng.normal(0.0, 0.01, ratio.shape)
    noisy[3, 4] = np.nan                # an empty bin
    got_c, got_w = fit_band(noisy, r, z)
    np.testing.assert_allclose(got_c, centre, atol=1e-3)
    np.testing.assert_allclose(got_w, width, rtol=0.1)
    exact_c, exact_w = fit_band(ratio, r, z)
    np.testing.assert_allclose(exact_c, centre, rtol=1e-6)
    np.testing.assert_allclose(exact_w, width, rtol=1e-5)


def test_fit_gives_nan_without_a_band():
    r = np.linspace(0.0, 1.0, 20)
    assert all(math.isnan(v) for v in fit_erf(r, np.full(20, 0.2)))          # flat
    assert all(math.isnan(v) for v in fit_erf(r[:3], [0.0, 0.5, 1.0]))       # too few points
    assert all(math.isnan(v) for v in fit_erf(r, np.linspace(0.6, 1.0, 20)))  # never below 1/2


def test_band_mask_is_the_band_around_the_centre():
    r = np.array([0.01, 0.02, 0.03, 0.04])
    z = np.array([0.0, 1.0, 2.0])
    mask = band_mask(r, z, np.array([0.02, 0.035, np.nan]), np.array([0.005, 0.011, 0.01]))
    expected = np.array([[False, False, False], [True, False, False], [False, True, False], [False, True, False]])
    np.testing.assert_array_equal(mask, expected)


def test_erf_profile_limits():
    assert erf_profile(-1e9, 0.0, 1.0) == pytest.approx(0.0)
    assert erf_profile(1e9, 0.0, 1.0) == pytest.approx(1.0)
    assert erf_profile(0.3, 0.3, 0.1) == pytest.approx(0.5)
