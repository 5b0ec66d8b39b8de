"""LiquidWindows: the observer of a study run that bins the liquid in consecutive time windows."""
import math

import numpy as np

from ..fields import FieldAccumulator


class LiquidWindows:
    """Observer: the fields' liquid, solid volume and contacts accumulated in consecutive time windows
    (one FieldAccumulator with a window each on the run's grid), for water content in the band vs outside
    over time."""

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
