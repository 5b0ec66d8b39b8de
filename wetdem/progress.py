"""A one-line progress bar on stderr: simulated time, particle-steps/s and the ETA."""
import sys
import time


class Progress:
    def __init__(self, total_steps, dt, n_particles, enabled=True, stream=None):
        self.total, self.dt, self.n = total_steps, dt, n_particles
        self.enabled = enabled and total_steps > 0
        self.stream = stream or sys.stderr
        self.t0 = time.perf_counter()
        self.last = 0.0

    def update(self, done, force=False):
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self.last < 0.5 and done < self.total:
            return
        self.last = now
        elapsed = max(now - self.t0, 1e-9)
        rate = done * self.n / elapsed
        eta = (self.total - done) * elapsed / max(done, 1)
        width = 24
        filled = int(width * done / self.total)
        bar = "#" * filled + "-" * (width - filled)
        self.stream.write(f"\r[{bar}] t = {done * self.dt:.4g}/{self.total * self.dt:.4g} s  "
                          f"{rate / 1e6:.2f} M particle-steps/s  ETA {eta:5.0f} s ")
        self.stream.flush()

    def close(self):
        if self.enabled:
            self.update(self.total, force=True)
            self.stream.write("\n")
            self.stream.flush()
