"""The study's time windows (wetdem.study.windows.LiquidWindows) and the band fit per window
(wetdem.analysis.surface_fit, docs/studies.md)."""
import math

import numpy as np
import pytest

import wetdem
from wetdem.analysis import surface_fit
from wetdem.fields import FieldRecorder
from wetdem.study.windows import LiquidWindows

from scenes import small_scene


def test_one_window_holds_the_flow_of_the_fields_over_the_same_snapshots():
    """A window spanning the fields' averaging window, sampled at the same steps: its solid fraction and
    ω/Ω are the fields' solid_fraction and angular_velocity / Ω in every valid bin (the same sums)."""
    data = small_scene()
    data["fields"] = {"coordinates": "rz", "start": 0.0, "end": 0.01, "mask_samples": 0.0, "mask_solid_fraction": 0.0}
    sim = wetdem.Simulation(wetdem.load_scene(data))
    fields = FieldRecorder(sim, 0.01)
    windows = LiquidWindows(sim, fields.grid, 0.01, 0.01, fields.interval_steps * sim.dt)
    sim.run(0.01, observers=[fields, windows])
    fields.finish(sim)
    ds = fields.dataset().isel(bridge_volume=0).transpose("r", "z", ...)
    assert windows.acc.samples(0) == fields.acc.samples() > 1
    omega = 0.37                                    # rad/s: any Ω (the box does not turn)
    solid, ratio = windows.flow(omega)
    assert solid.shape == ratio.shape == (1,) + ds["solid_fraction"].shape
    valid = ds["mask"].values == 1
    assert valid.sum() > 10
    np.testing.assert_allclose(solid[0], ds["solid_fraction"].values, rtol=1e-12, atol=0)
    np.testing.assert_allclose(ratio[0][valid] * omega, ds["angular_velocity"].values[valid], rtol=1e-12, atol=1e-300)
    assert np.all(np.isnan(windows.flow(0.0)[1]))


@pytest.mark.parametrize("centre, width", [(0.031, 0.004), (0.024, 0.007)])
def test_surface_fit_recovers_an_erf_profile_below_a_free_surface(centre, width):
    """ω/Ω = ½ + ½ erf((r − R_c)/W) below a surface at z = 20 mm (bulk solid fraction 0.6 with noise, empty
    above): the fit gives R_c and W, and the surface height, to within the bins' resolution."""
    rng = np.random.default_rng(4)
    r = np.linspace(0.0101, 0.0539, 21)
    z = np.linspace(0.0011, 0.0253, 12)
    phi = np.where(z[None, :] < 0.020, 0.6 + 0.01 * rng.standard_normal((len(r), len(z))), 0.0)
    erf = np.vectorize(math.erf)
    ratio = np.repeat((0.5 + 0.5 * erf((r - centre) / width))[:, None], len(z), axis=1)
    ratio = np.where(phi > 0, ratio + 0.005 * rng.standard_normal(ratio.shape), np.nan)
    h, profile, rc, w = surface_fit(ratio, phi, r, z)
    assert abs(h - 0.020) < z[1] - z[0]
    assert rc == pytest.approx(centre, abs=3e-4)
    assert w == pytest.approx(width, rel=0.05)
    assert profile.shape == r.shape
