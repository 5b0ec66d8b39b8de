"""Progress output (wetdem.progress): a phase per line when stderr is not a terminal, no carriage
returns, an ETA from the measured speed of the recent chunks, silence with --quiet."""
import os
import re
import subprocess
import sys

import pytest

import wetdem
from wetdem import progress
from wetdem.progress import Phase, Progress, RateMeter, Reporter, format_seconds

from test_reliability import run_cli

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BOX = os.path.join(ROOT, "models", "box-settle.toml")
TINY = ["--set", "particles.count=300", "--set", "simulation.duration=0.01", "--set", "particles.settle=true",
        "--set", "particles.settle_max_time=0.02"]


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


class Lines:
    """A non-terminal stream that keeps what was written."""

    def __init__(self):
        self.text = ""

    def write(self, s):
        self.text += s

    def flush(self):
        pass

    def isatty(self):
        return False


def test_eta_from_the_recent_chunks_not_the_compile_time():
    """A first chunk that took 60 s (compiling), then 100 steps a second: the ETA is the remaining steps
    at 100 steps/s (90 s), not scaled by the compile time (the old bar said 9000 * 69 / 1000 = 621 s);
    a 20 s stall mid-run (an observer compiling) does not move it; a slower machine later does."""
    clock, out = FakeClock(), Lines()
    bar = Progress(10_000, 1e-5, 300, reporter=Reporter(True, out, clock=clock, line_interval=1e9))
    clock.t = 60.0
    bar.update(100)
    assert bar.eta() is None                      # one sample: no speed yet
    for k in range(2, 11):
        clock.t += 1.0
        bar.update(100 * k)
    assert bar.eta() == pytest.approx(90.0)
    clock.t += 20.0
    bar.update(1100)
    assert bar.eta() == pytest.approx(89.0)
    for k in range(40):                           # now 50 steps/s for 40 s: the 30 s window follows
        clock.t += 1.0
        bar.update(1100 + 50 * (k + 1))
    assert bar.eta() == pytest.approx((10_000 - 3100) / 50.0)
    bar.close()
    lines = out.text.splitlines()
    assert "\r" not in out.text
    assert lines[0].startswith("wetdem: running: 0.1 s simulated, 10000 steps, 300 particles")
    assert "ETA 1 min 38 s" in lines[1]           # the first line with an ETA: 9 800 steps at 100/s
    assert lines[-1].startswith("wetdem: running: done") and len(lines) == 3


def test_rate_meter_window_and_formatting():
    clock = FakeClock()
    meter = RateMeter(window=10.0, clock=clock)
    assert meter.rate() is None and meter.eta(10) is None
    for k in range(30):
        clock.t = float(k)
        meter.add(2 * k)
    assert meter.rate() == pytest.approx(2.0) and len(meter.samples) <= 12
    assert meter.eta(100) == pytest.approx((100 - 58) / 2.0)
    assert [format_seconds(s) for s in (3.21, 45, 245, 7380)] == ["3.2 s", "45 s", "4 min 05 s", "2 h 03 min"]


def test_disabled_reporter_writes_nothing():
    out = Lines()
    r = Reporter(False, out)
    with r.step("compiling kernels"):
        pass
    bar = Phase(r, "settling", 1.0, str)
    bar.update(0.5)
    bar.close()
    assert out.text == ""


def test_wetdem_run_to_a_pipe_names_each_phase_in_plain_lines(tmp_path):
    """stderr a pipe (not a terminal): one line at the start of each phase naming it, one at its end, an
    ETA in seconds that is not absurd, no carriage return; --quiet: no progress (a warning stays)."""
    res = subprocess.run([sys.executable, "-m", "wetdem.cli", "run", BOX, "--out", str(tmp_path / "run"), *TINY],
                         capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    err = res.stderr
    assert "\r" not in err
    lines = err.splitlines()
    assert all(line.startswith("wetdem: ") for line in lines), err
    for phase in ("filling", "compiling kernels (first run only; cached afterwards)", "settling", "running"):
        assert sum(line.startswith(f"wetdem: {phase}") for line in lines) >= 1, (phase, err)
    for phase in ("settling", "running"):
        assert sum(line.startswith(f"wetdem: {phase}: done") for line in lines) == 1, (phase, err)
    assert len(lines) <= 12, err
    order = [next(i for i, line in enumerate(lines) if line.startswith(f"wetdem: {p}"))
             for p in ("filling", "compiling", "settling", "running")]
    assert order == sorted(order)
    res = subprocess.run([sys.executable, "-m", "wetdem.cli", "run", BOX, "--out", str(tmp_path / "quiet"), *TINY,
                          "--quiet"], capture_output=True, text=True, cwd=ROOT)
    # --quiet silences the progress; warnings stay (this tiny scene does not settle in its 0.02 s)
    assert res.returncode == 0 and all(line.startswith("wetdem: warning: ") for line in res.stderr.splitlines())


def _seconds(text):
    total = 0.0
    for value, unit in re.findall(r"([\d.]+) (h|min|s)\b", text):
        total += float(value) * {"h": 3600, "min": 60, "s": 1}[unit]
    return total


def test_every_eta_of_a_run_is_sane(tmp_path, monkeypatch):
    """A progress line at every chunk (LINE_INTERVAL = 0): each ETA is within a few seconds of the time
    the run still took (a tiny run: the speed is known after two chunks)."""
    monkeypatch.setattr(progress, "LINE_INTERVAL", 0.0)
    rc, _, err = run_cli(["run", BOX, "--out", str(tmp_path / "run"), *TINY, "--set", "simulation.duration=0.05"])
    assert rc == 0, err
    assert "\r" not in err
    running = [line for line in err.splitlines() if line.startswith("wetdem: running")]
    took = _seconds(running[-1].split(" in ")[-1])
    etas = [_seconds(line.split("ETA ")[1]) for line in running if "ETA " in line]
    assert etas, err
    assert all(eta <= took + 5.0 for eta in etas), (took, etas)


def test_library_simulation_names_shearing_and_stays_quiet_without_progress(capsys):
    scene = wetdem.load_scene(os.path.join(ROOT, "models", "split-bottom-mini.toml"),
                              {"particles.count": 300, "particles.settle_max_time": 0.01,
                               "simulation.progress": False})
    sim = wetdem.Simulation(scene)
    sim.run(0.002)
    assert capsys.readouterr().err == ""
    sim.run(0.002, progress=True)
    err = capsys.readouterr().err
    assert "wetdem: shearing:" in err and "\r" not in err
