"""The client side of a study: the dask.distributed client, the progress line and ``run_study``.

dask is imported inside ``_client`` and ``run_study`` only: it is an optional dependency
(``pip install 'wetdem[cluster]'``), and ``wetdem study --list`` and a bad study file need none of it.
"""
import math
import os
import sys

import numpy as np

from ..errors import SceneError
from .combine import combine, write_summary
from .spec import plan, settle_name
from .tasks import failure_result, run_task, settle_task


class ProgressLine:
    """'runs 3/12 done, 1 failed, ETA 4 min' on stderr, rewritten in place on a terminal. The ETA is the
    mean wall time of the runs completed here times the rounds of ``workers`` runs left; a settling (one of
    ``settles``, the names of the settle tasks) is counted as done but is not a run's cost, and until a run
    has completed here the ETA is '?'."""

    def __init__(self, total, workers, stream=None, enabled=True, settles=()):
        self.total, self.workers = total, max(1, workers)
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.settles = frozenset(settles)
        self.done = self.failed = self.skipped = self.settled = 0
        self.walls = []
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()

    def update(self, result):
        self.done += 1
        if result.get("name") in self.settles:
            self.settled += 1
        if result.get("status") != "complete":
            self.failed += 1
        elif result.get("skipped"):
            self.skipped += 1
        elif result.get("wall_s") and result.get("name") not in self.settles:
            self.walls.append(float(result["wall_s"]))
        self.show(result)

    def eta(self):
        left = self.total - self.done
        if left == 0:
            return "0 s"
        runs_left = left - (len(self.settles) - self.settled)
        if not self.walls or runs_left <= 0:
            return "?"
        seconds = float(np.mean(self.walls)) * math.ceil(runs_left / self.workers)
        return f"{seconds / 60:.0f} min" if seconds >= 90 else f"{seconds:.0f} s"

    def show(self, result=None):
        if not self.enabled:
            return
        text = f"runs {self.done}/{self.total} done"
        if self.skipped:
            text += f" ({self.skipped} already complete)"
        text += f", {self.failed} failed, ETA {self.eta()}"
        if result is not None and result.get("status") != "complete":
            self.stream.write(("\n" if self.tty else "") + f"wetdem study: run {result.get('name')} failed: "
                              f"{result.get('error')}\n")
        self.stream.write(("\r" + text + " " * 8) if self.tty else text + "\n")
        self.stream.flush()

    def close(self):
        if self.enabled and self.tty:
            self.stream.write("\n")
            self.stream.flush()


def _client(scheduler, workers, threads=1):
    """A dask.distributed Client: to the given scheduler address, or to a new LocalCluster with
    ``workers`` worker processes of one dask thread each, whose numba may use ``threads`` threads
    (NUMBA_NUM_THREADS; the most any run of the study asks for)."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise SceneError("study", "needs dask.distributed: pip install 'wetdem[cluster]'") from None
    if scheduler:
        return Client(scheduler), None
    # the worker processes inherit this process's environment when numba starts in them, before dask sets
    # ``env``: both must agree, or numba refuses to change its thread count later
    os.environ["NUMBA_NUM_THREADS"] = str(threads)
    env = {"NUMBA_NUM_THREADS": str(threads), "OMP_NUM_THREADS": "1"}
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                           env=env, silence_logs=40)
    return Client(cluster), cluster


def _kept(study, runs, results):
    """The complete runs among ``runs`` (those an --only invocation left out) and their settlings, as the
    results of skipped runs, checked as a run would check them (same inputs, done.json and study.nc there);
    ``results``: this invocation's, for the settlings and matched runs it made. Nothing runs."""
    done = {res["name"]: res for res in results if res.get("status") == "complete"}
    kept = []
    for run in runs:
        settled = None
        if study["settle"]["enabled"]:
            name = settle_name(run["seed"])
            if name not in done:
                found = settle_task(study, run["seed"], check_only=True)
                if found is None:
                    continue
                done[name] = found
                kept.append(found)
            settled = done[name]
        matched = done.get(run["match"]) if run["match"] else None
        if run["match"] and matched is None:
            continue
        found = run_task(study, run, settled, matched, check_only=True)
        if found is not None and found.get("status") == "complete":
            done[run["name"]] = found
            kept.append(found)
    return kept


def _late_runs(runs):
    """The names of the runs that use more than one thread, and of the runs that take their water content
    from one of them: these run one at a time once every other run is done, so that the study never asks
    for more threads at once than its workers have cores (a worker process per core)."""
    late = set()
    for run in runs:            # plan order: a matched run comes before the runs that take its water content
        if run["threads"] > 1 or run["match"] in late:
            late.add(run["name"])
    return late


def _run_after(before, study, run, settled, matched):
    """``run_task`` once the tasks ``before`` are done (dask passes their results: a dependency only)."""
    return run_task(study, run, settled, matched)


def run_study(study, scheduler=None, workers=None, only=None, progress=True, stream=None):
    """Run (or complete) a study on dask.distributed; returns the list of result dicts (the settlings first) and
    writes the combined file. ``only``: run just these run names (and what they depend on); the combined file
    and the summary still hold every complete run of the study (``_kept``)."""
    from dask.distributed import as_completed
    every = runs = plan(study)
    if only:
        wanted = set(only)
        unknown = wanted - {r["name"] for r in runs}
        if unknown:
            raise SceneError("--only", "names no run of the study (see --list)", ", ".join(sorted(unknown)))
        wanted |= {r["match"] for r in runs if r["name"] in wanted and r["match"]}
        runs = [r for r in runs if r["name"] in wanted]
    os.makedirs(study["out"], exist_ok=True)
    n_workers = workers or study["workers"] or min(len(runs) or 1, os.cpu_count() or 1)
    client, cluster = _client(scheduler, n_workers, max((r["threads"] for r in runs), default=1))
    stream = stream or sys.stderr
    results = []
    try:
        n_cluster = len(client.scheduler_info().get("workers", {})) or n_workers
        seeds = sorted({r["seed"] for r in runs}, key=lambda seed: -1 if seed is None else seed)
        settles = [settle_name(seed) for seed in seeds] if study["settle"]["enabled"] else []
        bar = ProgressLine(len(runs) + len(settles), n_cluster, stream, progress, settles)
        futures = {}
        settle = {}
        for seed, name in zip(seeds, settles):
            settle[seed] = client.submit(settle_task, study, seed, pure=False,
                                         key=f"{study['name']}-{name}-{os.urandom(4).hex()}")
            futures[settle[seed]] = name
        by_name = {}
        late = _late_runs(runs)
        for run in [r for r in runs if r["name"] not in late] + [r for r in runs if r["name"] in late]:
            matched = by_name.get(run["match"]) if run["match"] else None
            key = f"{study['name']}-{run['name']}-{os.urandom(4).hex()}"
            if run["name"] in late:     # after every other run, and after the late run before it
                fut = client.submit(_run_after, list(by_name.values()), study, run, settle.get(run["seed"]),
                                    matched, pure=False, key=key)
            else:
                fut = client.submit(run_task, study, run, settle.get(run["seed"]), matched, pure=False, key=key,
                                    priority=-len(by_name))
            by_name[run["name"]] = fut
            futures[fut] = run["name"]
        bar.show()
        for fut in as_completed(list(futures)):
            try:
                result = fut.result()
            except Exception as exc:  # noqa: BLE001  (a worker lost, or the result could not be read)
                result = failure_result(futures[fut], exc)
            results.append(result)
            bar.update(result)
        bar.close()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    if only:
        results += _kept(study, [r for r in every if r not in runs], results)
        seeds = sorted({r["seed"] for r in every}, key=lambda seed: -1 if seed is None else seed)
        settles = [settle_name(seed) for seed in seeds] if study["settle"]["enabled"] else []
    order = settles + [r["name"] for r in every]
    results.sort(key=lambda res: order.index(res["name"]) if res["name"] in order else len(order))
    combined = combine(study, [r for r in results if r.get("status") == "complete" and r["name"] not in settles])
    write_summary(study, results, combined)
    return results, combined
