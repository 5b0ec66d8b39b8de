"""Fault injection: kill -9 `wetdem run` (and then each `wetdem run --resume`) at random moments while it
writes checkpoint.npz and series.nc every 40 steps; after every kill check what the folder holds (the
checkpoint loads, every .nc opens and reads, which temporary files were left), then resume to the end
and compare with a run that was never killed. Writes OUT/faults.json and prints a summary table.

    python studies/reliability/faults.py --kills 20
"""
import argparse
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path[:0] = [ROOT, os.path.join(ROOT, "tests")]

import test_reliability as T  # noqa: E402
from pathlib import Path  # noqa: E402

from wetdem.io.atomic import TMP_PREFIX  # noqa: E402


def _mtime(path):
    try:
        return os.stat(path).st_mtime_ns
    except FileNotFoundError:
        return None


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--kills", type=int, default=20)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--work", default="/tmp/wetdem-faults")
    args = ap.parse_args(argv)
    work = Path(args.work)
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    scene = T._write_scene(work / "scene.toml", duration=0.06, output_interval=0.0005)
    extra = ["--set", "output.checkpoint_interval=0.0005"]
    t0 = time.time()
    subprocess.run(T._run_args(scene, work / "ref", *extra), check=True, cwd=ROOT, capture_output=True)
    t_ref = time.time() - t0
    out = work / "killed"
    rng = random.Random(args.seed)
    rows = []
    argv = T._run_args(scene, out, *extra)
    for attempt in range(args.kills):
        before = _mtime(out / "checkpoint.npz")
        proc = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        t_start = time.time()
        while _mtime(out / "checkpoint.npz") == before and proc.poll() is None:   # until it writes one
            time.sleep(0.005)
        delay = rng.uniform(0.0, 1.0)
        time.sleep(delay)
        killed = proc.poll() is None
        if killed:
            proc.send_signal(signal.SIGKILL)
        proc.wait()
        names = sorted(os.listdir(out))
        tmp = [n for n in names if n.startswith(TMP_PREFIX)]
        row = {"attempt": attempt, "killed": killed, "after_s": round(time.time() - t_start, 3),
               "temporary_files_left": tmp, "files": [n for n in names if not n.startswith(TMP_PREFIX)]}
        try:
            T._check_readable(str(out))
            from wetdem.io.checkpoint import load_checkpoint
            meta = load_checkpoint(str(out / "checkpoint.npz"))["meta"]
            row.update(readable=True, checkpoint_step=meta["step_count"], complete=meta["complete"])
        except Exception as exc:     # noqa: BLE001 — this is what the campaign looks for
            row.update(readable=False, error=f"{type(exc).__name__}: {exc}")
        rows.append(row)
        print(row, flush=True)
        if row.get("complete"):
            break
        argv = [sys.executable, "-m", "wetdem.cli", "run", "--resume", str(out), "--quiet"]
    res = subprocess.run([sys.executable, "-m", "wetdem.cli", "run", "--resume", str(out), "--quiet"], cwd=ROOT,
                         capture_output=True, text=True)
    same = True
    try:
        T._same_outputs(str(work / "ref"), str(out))
    except AssertionError as exc:
        same = f"differs: {exc}"
    summary = {"kills": sum(r["killed"] for r in rows), "attempts": len(rows),
               "killed_mid_write": sum(bool(r["temporary_files_left"]) for r in rows),
               "readable_after_kill": sum(r["readable"] for r in rows), "final_resume_status": res.returncode,
               "identical_to_uninterrupted": same, "reference_wall_s": round(t_ref, 2),
               "temporary_files_after_resume": [n for n in os.listdir(out) if n.startswith(TMP_PREFIX)]}
    print(json.dumps(summary, indent=1))
    dest = os.path.join(ROOT, "studies", "reliability", "out")
    os.makedirs(dest, exist_ok=True)
    with open(os.path.join(dest, "faults.json"), "w") as fh:
        json.dump({"summary": summary, "rows": rows}, fh, indent=1)
    return 0 if (same is True and summary["readable_after_kill"] == len(rows) and res.returncode == 0) else 1


if __name__ == "__main__":
    sys.exit(main())
