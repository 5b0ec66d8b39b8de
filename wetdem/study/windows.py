"""LiquidWindows: the observer of a study run that bins the liquid in consecutive time windows."""
import math

import numpy as np

from ..fields import FieldAccumulator, ratio_or_nan


class LiquidWindows:
    """Observer: the fields' liquid, solid volume, contacts and flow accumulated in consecutive time windows
    (one FieldAccumulator with a window each on the run's grid), for water content in the band vs outside
    and the band's position over time."""

    def __init__(self, sim, grid, duration, window, interval):
        self.interval_steps = max(1, round(interval / sim.dt))
        self.t0 = sim.time
        self.n = max(1, round(duration / window))
        self.window = duration / self.n
        self.acc = FieldAccumulator(grid, len(sim.P.radius), self.n)
        self._last = -1

    def __call__(self, sim):
        if sim.step_count % self.interval_steps or sim.step_count == self._last:
            return
        self._last = sim.step_count
        k = min(self.n - 1, max(0, math.floor((sim.time - self.t0) / self.window + 1e-9)))
        self.acc.add_simulation(sim, k)

    def arrays(self):
        """(times, solid volume, liquid volume, grains' own liquid, contacts, particles), the last five shaped
        (window, r, z), per snapshot averages (liquid volume: bridges at their contact points; grains' own
        liquid: film + shares at the grain's centre, wetdem.fields.GRAIN_LIQUID)."""
        chans = [self.acc.channels(k) for k in range(self.n)]

        def stack(name):
            return np.stack([ch[name][:, 0, :] for ch in chans])

        times = self.window * (np.arange(self.n) + 0.5)
        return (times, stack("volume"), stack("film") + stack("bridge"), stack("grain_liquid"), stack("contacts"),
                stack("number"))

    def flow(self, omega):
        """(solid fraction, ω/Ω), each shaped (window, r, z): the particle volume per bin volume and the
        angular velocity Σ m (x v_y − y v_x) / Σ m (x² + y²) over the cell's rotation rate ``omega`` = Ω
        [rad/s], per window (NaN where a bin holds no particle; all NaN when Ω = 0)."""
        bin_volume = self.acc.grid.bin_volume()[:, 0, :]
        solid, ratio = [], []
        for k in range(self.n):
            ch = self.acc.channels(k)
            inertia = ch["inertia"][:, 0, :]
            spin = ratio_or_nan(ch["angular_momentum"][:, 0, :], inertia)
            solid.append(ch["volume"][:, 0, :] / bin_volume)
            ratio.append(spin / omega if omega != 0.0 else np.full_like(spin, np.nan))
        return np.stack(solid), np.stack(ratio)
