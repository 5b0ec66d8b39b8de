"""What field accumulation costs: the same run timed in alternating segments without (A) and with (B) a
FieldRecorder at the default cadence (one snapshot per ten contact times, 10 t_c = 500 steps, at most the
scene's output interval), medians reported.

    python studies/benchmarks/fields_cost.py [--n 5000] [--repeats 5] [--steps 1000] [--threads 1]
        [--cases dry:gaussian:xz,migration:gaussian:xz,...] [--output-interval S]
        [--out studies/benchmarks/fields-cost.jsonl]

The scene is the `wetdem bench` packing (settled, periodic in x and y, seed parameters); a case is
liquid mode : coarse-graining method : bins. Every segment advances the one simulation by the same
number of steps, A B A B ..., so drift in the state (and machine noise) hits both alike. The overhead is
(median B − median A) / median A, and the median of the paired ratios B_i / A_i − 1 (neighbouring
segments share the machine's load); the recorder's own time per snapshot (its compiled call, timed
inside the observer) and its share of the stepping time are reported too — on a shared machine that
direct share is the steadier number.
"""
import argparse
import json
import os
import statistics
import sys
import time
import warnings

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(os.path.dirname(HERE)))

from wetdem.bench import bench_scene, settled_packing  # noqa: E402


def run_case(n, liquid, method, coords, repeats, steps, threads, cache, output_interval=0.0):
    import wetdem
    from wetdem.fields import FieldRecorder
    scene = bench_scene(n, start=settled_packing(n, cache), liquid=liquid)
    scene["simulation"]["threads"] = threads
    if output_interval:
        scene["simulation"]["output_interval"] = output_interval
    scene["fields"] = {"method": method, "coordinates": coords, "start": 0.0, "end": 1e6}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sim = wetdem.Simulation(wetdem.load_scene(scene))
    rec = FieldRecorder(sim, duration=1e6)
    sim.run(steps * sim.dt, observers=[rec])         # warm-up: compile both paths, fill the list
    sim.run(steps * sim.dt)
    a, b, per_snapshot = [], [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        sim.run(steps * sim.dt)
        a.append(time.perf_counter() - t0)
        before, count = rec.elapsed, rec.acc.samples()
        t0 = time.perf_counter()
        sim.run(steps * sim.dt, observers=[rec])
        b.append(time.perf_counter() - t0)
        per_snapshot.append((rec.elapsed - before) / max(rec.acc.samples() - count, 1))
    ma, mb = statistics.median(a), statistics.median(b)
    return dict(n=n, liquid=liquid, method=method, coordinates=coords, threads=threads, steps=steps,
                repeats=repeats, interval_steps=rec.interval_steps, bins=int(rec.grid.n_bins),
                seconds_without=a, seconds_with=b, median_without=ma, median_with=mb,
                overhead=(mb - ma) / ma, paired_overhead=statistics.median(y / x for x, y in zip(a, b)) - 1.0,
                snapshot_seconds=statistics.median(per_snapshot),
                snapshot_share=statistics.median(per_snapshot) * steps / rec.interval_steps / ma,
                bridges_per_particle=sim.n_bridges() / n)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=5000)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--steps", type=int, default=1000)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--cases", default="none:gaussian:xz,migration:gaussian:xz,migration:centre:xz,"
                                      "migration:lucy:xz,migration:gaussian:xyz")
    p.add_argument("--cache", default=os.path.join(HERE, "out"))
    p.add_argument("--output-interval", type=float, default=0.0,
                   help="the scene's simulation.output_interval [s], which caps the default snapshot interval "
                        "(0: the bench scene's)")
    p.add_argument("--out", default="")
    args = p.parse_args(argv)
    rows = []
    for case in args.cases.split(","):
        liquid, method, coords = case.split(":")
        row = run_case(args.n, liquid, method, coords, args.repeats, args.steps, args.threads, args.cache,
                       args.output_interval)
        rows.append(row)
        print(json.dumps(row), flush=True)
        if args.out:
            with open(args.out, "a") as fh:
                fh.write(json.dumps(row) + "\n")
    print("\n| liquid | method | bins | snapshot every | without fields (s, median) | with fields (s, median) "
          "| overhead (medians) | overhead (paired) | accumulation per snapshot | its share of the run |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['liquid']} | {r['method']} | {r['coordinates']} ({r['bins']}) | {r['interval_steps']} steps "
              f"| {r['median_without']:.3f} | {r['median_with']:.3f} | {100 * r['overhead']:+.1f} % "
              f"| {100 * r['paired_overhead']:+.1f} % "
              f"| {1e3 * r['snapshot_seconds']:.2f} ms | {100 * r['snapshot_share']:.1f} % |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
