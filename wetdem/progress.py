"""Progress on stderr, phase by phase: filling, compiling kernels, settling, running (shearing).

Each phase says its name when it starts and what it took when it ends. A phase with progress (settling,
the run) shows it: on a terminal as a live bar (tqdm), redrawn at most twice a second; when stderr is not
a terminal (a log file, a pipe, a batch job) as plain lines, one at its start, one when its first
measured ETA is known, then at most one every ``LINE_INTERVAL`` seconds, and one at its end — never a
carriage return. The ETA comes from the speed of the chunks in the last ``RATE_WINDOW`` seconds, measured
from the end of the phase's first chunk (so a first call that compiled, or filled a cache, does not count).
A disabled Reporter (``simulation.progress = false``, ``wetdem run --quiet``) writes nothing at all.
"""
import contextlib
import sys
import time
from collections import deque

LINE_INTERVAL = 15.0       # s between plain progress lines when stderr is not a terminal
REDRAW_INTERVAL = 0.5      # s between redraws of a terminal bar
RATE_WINDOW = 30.0         # s of recent chunks the speed (and the ETA) is measured over
PREFIX = "wetdem: "


def format_seconds(s):
    """``45 s``, ``4 min 05 s``, ``2 h 03 min``."""
    s = max(0.0, float(s))
    if s < 59.5:
        return f"{s:.0f} s" if s >= 9.5 else f"{s:.1f} s"
    if s < 3600 - 0.5:
        m, sec = divmod(int(round(s)), 60)
        return f"{m} min {sec:02d} s"
    h, rest = divmod(int(round(s)), 3600)
    return f"{h} h {rest // 60:02d} min"


class RateMeter:
    """Speed from recent samples ``(clock, done)``: the intervals between the samples of the last
    ``window`` seconds (at least the last two samples). The first sample is the reference, so the time
    before it (the first chunk, with its compilation) never enters the speed; nor does an interval that
    took more than ``OUTLIER`` times the (lower) median time per unit of the window — a kernel that an
    observer compiles on its first call mid-run, a stall of the machine."""

    OUTLIER = 5.0

    def __init__(self, window=RATE_WINDOW, clock=time.monotonic):
        self.window, self.clock = window, clock
        self.samples = deque()

    def add(self, done, now=None):
        now = self.clock() if now is None else now
        self.samples.append((now, done))
        while len(self.samples) > 2 and now - self.samples[1][0] >= self.window:
            self.samples.popleft()

    def rate(self):
        """Units of ``done`` per second, or None before two samples a measurable time apart."""
        steps = [(t1 - t0, d1 - d0) for (t0, d0), (t1, d1) in zip(self.samples, list(self.samples)[1:])
                 if d1 > d0]
        if not steps:
            return None
        per_unit = sorted(dt / dd for dt, dd in steps)
        limit = self.OUTLIER * per_unit[(len(per_unit) - 1) // 2]
        kept = [(dt, dd) for dt, dd in steps if dt / dd <= limit]
        seconds = sum(dt for dt, _ in kept)
        if seconds <= 0.0:
            return None
        return sum(dd for _, dd in kept) / seconds

    def eta(self, total):
        """Seconds until ``done`` reaches ``total`` at the recent speed, or None when not yet known."""
        rate = self.rate()
        if rate is None:
            return None
        return max(0.0, (total - self.samples[-1][1]) / rate)


class Reporter:
    """Where the phase lines and bars go. ``stream``: default sys.stderr (looked up now); ``tty``: default
    ``stream.isatty()``; ``clock``: a monotonic clock in seconds (tests pass a fake one)."""

    def __init__(self, enabled=True, stream=None, tty=None, clock=time.monotonic, line_interval=None):
        self.enabled = bool(enabled)
        self.stream = stream if stream is not None else sys.stderr
        if tty is None:
            try:
                tty = bool(self.stream.isatty())
            except (AttributeError, ValueError):
                tty = False
        self.tty = tty
        self.clock = clock
        self.line_interval = LINE_INTERVAL if line_interval is None else line_interval

    def line(self, text):
        """One line (no carriage return), when enabled."""
        if self.enabled:
            self.stream.write(PREFIX + text + "\n")
            self.stream.flush()

    @contextlib.contextmanager
    def step(self, name, detail="", report_after=1.0):
        """A phase without progress: its name (and ``detail``) at the start, and its wall time at the end
        when that exceeded ``report_after`` seconds."""
        self.line(f"{name}{': ' + detail if detail else ''}")
        t0 = self.clock()
        yield
        took = self.clock() - t0
        if took > report_after:
            self.line(f"{name.split(' (')[0]}: done in {format_seconds(took)}")

    def phase(self, name, total, describe, start_text="", unit_rate=None):
        """A phase with progress from 0 to ``total`` (see Phase)."""
        return Phase(self, name, total, describe, start_text, unit_rate)


class Phase:
    """Progress of one phase. ``describe(done)``: where it stands (``t = 0.2/1 s``); ``unit_rate(rate)``:
    the speed in words (``0.85 M particle-steps/s``), from ``done`` per second. ``update(done, extra)``
    takes every sample (cheap) and draws at most as often as the Reporter allows."""

    def __init__(self, reporter, name, total, describe, start_text="", unit_rate=None):
        self.r, self.name, self.total = reporter, name, total
        self.describe, self.unit_rate = describe, unit_rate
        self.enabled = reporter.enabled and total > 0
        self.meter = RateMeter(clock=reporter.clock)
        self.t0 = reporter.clock()
        self.done = 0
        self.extra = ""
        self._last_line = None
        self._eta_told = False
        self._bar = None
        if not self.enabled:
            return
        if reporter.tty:
            from tqdm import tqdm
            self._bar = tqdm(total=total, desc=f"{PREFIX}{name}", file=reporter.stream, leave=True,
                             dynamic_ncols=True, mininterval=REDRAW_INTERVAL,
                             bar_format="{desc}: {percentage:3.0f}%|{bar}| {elapsed}{postfix}")
        else:
            reporter.line(f"{name}{': ' + start_text if start_text else ''}")
            self._last_line = reporter.clock()

    def eta(self):
        return self.meter.eta(self.total)

    def status(self):
        """``t = 0.2/1 s, 0.85 M particle-steps/s, ETA 1 min 04 s`` (the parts known so far)."""
        parts = [self.describe(self.done)]
        if self.extra:
            parts.append(self.extra)
        rate = self.meter.rate()
        if rate is not None and self.unit_rate is not None:
            parts.append(self.unit_rate(rate))
        eta = self.eta()
        if eta is not None and self.done < self.total:
            parts.append(f"ETA {format_seconds(eta)}")
        return ", ".join(parts)

    def update(self, done, extra=None):
        self.done = done
        if extra is not None:
            self.extra = extra
        now = self.r.clock()
        self.meter.add(done, now)
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.n = min(done, self.total)
            self._bar.set_postfix_str(self.status(), refresh=False)
            self._bar.update(0)          # redraws when mininterval has passed
            return
        first_eta = not self._eta_told and self.eta() is not None
        if (first_eta or now - self._last_line >= self.r.line_interval) and done < self.total:
            self._eta_told = self._eta_told or first_eta
            self._last_line = now
            self.r.line(f"{self.name}: {100.0 * done / self.total:.0f} %, {self.status()}")

    def close(self, summary=""):
        """End the phase: the bar at its final state, and a line with what it took."""
        if not self.enabled:
            return
        took = self.r.clock() - self.t0
        if self._bar is not None:
            self._bar.n = min(self.done, self.total)
            self._bar.set_postfix_str(self.describe(self.done) + (f", {self.extra}" if self.extra else ""),
                                      refresh=False)
            self._bar.refresh()
            self._bar.close()
            self._bar = None
        text = summary or self.describe(self.done)
        self.r.line(f"{self.name}: done, {text}, in {format_seconds(took)}")


class Progress(Phase):
    """The run's phase: simulated time of ``total_steps`` steps of ``dt`` and particle-steps per second."""

    def __init__(self, total_steps, dt, n_particles, enabled=True, stream=None, name="running", reporter=None):
        reporter = reporter or Reporter(enabled, stream)
        self.dt, self.n = dt, n_particles
        total_time = total_steps * dt
        super().__init__(reporter, name, total_steps,
                         lambda done: f"t = {done * dt:.3g}/{total_time:.3g} s",
                         f"{total_time:.3g} s simulated, {total_steps} steps, {n_particles} particles",
                         lambda rate: f"{rate * n_particles / 1e6:.3g} M particle-steps/s")


class SettleProgress(Phase):
    """Settling: simulated time against particles.settle_max_time (the ETA is an upper bound: it may
    settle sooner) and the kinetic energy per moving particle against the threshold."""

    def __init__(self, reporter, max_time, threshold, n_moving, t0):
        self.threshold, self.n_moving, self.sim_t0 = threshold, max(1, int(n_moving)), t0
        self.energy = None
        super().__init__(reporter, "settling", max_time, lambda done: f"t = {done:.3g}/{max_time:.3g} s",
                         f"until the kinetic energy per particle falls below {threshold:.3g} J, at most "
                         f"{max_time:.3g} s simulated")

    def status(self):
        return super().status().replace("ETA ", "ETA at most ")

    def update_from(self, sim):
        """One sample from the simulation: its time and kinetic energy."""
        if not self.enabled:
            return
        self.energy = sim.kinetic_energy() / self.n_moving
        self.update(sim.time - self.sim_t0, f"KE/particle {self.energy:.3g} J (target {self.threshold:.3g} J)")

    def close(self, summary=""):
        if self.energy is not None and not summary:
            how = "settled" if self.energy < self.threshold else "stopped at settle_max_time, not settled"
            summary = f"{how} at t = {self.done:.3g} s (kinetic energy {self.energy:.3g} J per particle)"
        super().close(summary)
