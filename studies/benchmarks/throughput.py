"""Throughput of wetdem against LIGGGHTS and YADE, and the tables of docs/performance.md made from it.

    PYTHONPATH=. python studies/benchmarks/throughput.py run --tag TAG      # measure (about 70 min with 320 000)
    PYTHONPATH=. python studies/benchmarks/throughput.py memory --tag TAG   # peak memory, 1.28 M
    PYTHONPATH=. python studies/benchmarks/throughput.py table --tag TAG    # rewrite the docs tables
    PYTHONPATH=. python studies/benchmarks/throughput.py table --tag TAG --repeat 0 --print   # one repeat's tables

``run`` measures every (N, threads) case once per repeat, A B A B (wetdem dry, fixed-volume bridges,
migration, then the peers on the very same packing file), and appends one JSON row per run to
``throughput.jsonl``. Packings above 20 000 particles are tiled copies of the settled 20 000 packing
(``wetdem.bench.settled_packing``). ``table`` takes the medians of the rows of one tag and replaces the
text between ``<!-- throughput:NAME -->`` and ``<!-- /throughput:NAME -->`` in docs/performance.md.
"""
import argparse
import json
import os
import platform
import re
import statistics
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
ROWS_PATH = [os.path.join(HERE, "throughput.jsonl")]     # --rows replaces it
DOC = os.path.join(ROOT, "docs", "performance.md")
WETDEM_PARTICLE_STEPS = 4e7     # timed particle-steps per wetdem and LIGGGHTS run
YADE_PARTICLE_STEPS = 1e7       # YADE is about 6-9x slower: fewer steps keep its runs near 15 s
PEER_WARMUP = 200               # untimed steps before a peer's timed run (at most twice the timed ones)


def _append(row):
    with open(ROWS_PATH[0], "a") as fh:
        fh.write(json.dumps(row) + "\n")
    print(json.dumps(row), flush=True)


def _wetdem_run(n, threads, steps, packing, liquid):
    """One wetdem run in a fresh process (so the thread pool and caches start alike for every case)."""
    code = ("import json, sys; from wetdem.bench import measure; "
            "print(json.dumps(measure(int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), sys.argv[4], sys.argv[5])))")
    out = subprocess.run([sys.executable, "-c", code, str(n), str(threads), str(steps), packing, liquid],
                         capture_output=True, text=True, cwd=ROOT, env=dict(os.environ, PYTHONPATH=ROOT))
    if out.returncode:
        raise RuntimeError(out.stderr[-2000:])
    return json.loads(out.stdout.strip().splitlines()[-1])


def run(args):
    from wetdem.bench import _peer, interleaved, runs_of_case, settled_packing
    sizes = [int(s) for s in args.sizes.split(",")]
    threads = [int(t) for t in args.threads.split(",")]
    runs = runs_of_case([m for m in args.liquid.split(",") if m], [p for p in args.peers.split(",") if p])
    packings = {n: settled_packing(n, args.cache) for n in sizes}
    for rep, n, th, peer, liquid in interleaved(sizes, threads, runs, args.repeats):
        rep += args.first_repeat
        if peer is None:
            row = _wetdem_run(n, th, max(100, int(WETDEM_PARTICLE_STEPS / n)), packings[n], liquid)
        else:
            budget = YADE_PARTICLE_STEPS if peer == "yade" else WETDEM_PARTICLE_STEPS
            steps = max(30, int(budget / n))
            row = _peer(peer, packings[n], steps, th, liquid, warmup=min(PEER_WARMUP, 2 * steps))
        _append(dict(row, tag=args.tag, repeat=rep, host=platform.node()))


def memory(args):
    """Peak resident memory of a 1.28 M-particle dry and wet run, in a fresh process each."""
    from wetdem.bench import settled_packing
    n = 1_280_000
    packing = settled_packing(n, args.cache)
    code = ("import json, resource, sys, numba; from wetdem.bench import bench_scene, _memory_bytes; "
            "from wetdem.simulation import Simulation; numba.set_num_threads(2); "
            "sim = Simulation(bench_scene(int(sys.argv[1]), start=sys.argv[2], liquid=sys.argv[3]), threads=2); "
            "sim.advance(20); "
            "print(json.dumps(dict(arrays=_memory_bytes(sim), peak_rss=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024)))")
    for liquid in ("none", "fixed"):
        out = subprocess.run([sys.executable, "-c", code, str(n), packing, liquid], capture_output=True, text=True,
                             cwd=ROOT, env=dict(os.environ, PYTHONPATH=ROOT))
        if out.returncode:
            raise RuntimeError(out.stderr[-2000:])
        res = json.loads(out.stdout.strip().splitlines()[-1])
        _append(dict(code="wetdem-memory", liquid=liquid, n=n, threads=2, tag=args.tag,
                     bytes_per_particle=res["arrays"] / n, peak_rss_bytes=res["peak_rss"],
                     peak_rss_per_particle=res["peak_rss"] / n))


def _medians(tag, repeat=None):
    groups = {}
    with open(ROWS_PATH[0]) as fh:
        for line in fh:
            r = json.loads(line)
            if r.get("tag") == tag and "particle_steps_per_s" in r and repeat in (None, r["repeat"]):
                groups.setdefault((r["code"], r["n"], r["threads"]), []).append(r["particle_steps_per_s"])
    return {k: (statistics.median(v), len(v)) for k, v in groups.items()}


def _m(value):
    return f"{value / 1e6:.2f} M"


def tables(tag, repeat=None):
    """The markdown tables of one tag (of its repeat ``repeat`` only, if given): peers, wet against dry,
    threads and N scaling, memory."""
    med = _medians(tag, repeat)
    sizes = sorted({n for (_, n, _) in med})
    threads = sorted({t for (_, _, t) in med})
    get = lambda code, n, t: med.get((code, n, t), (None, 0))[0]
    peers = [p for p in ("liggghts", "yade") if any(k[0] == p for k in med)]
    head = "| N | threads | wetdem | " + " | ".join(peers) + " | " + " | ".join(f"wetdem/{p}" for p in peers) + " |"
    out = {"peers": [head, "|" + "---|" * (3 + 2 * len(peers))]}
    for n in sizes:
        for t in threads:
            w = get("wetdem", n, t)
            cells = [_m(get(p, n, t)) if get(p, n, t) else "–" for p in peers]
            ratios = [f"{w / get(p, n, t):.2f}" if w and get(p, n, t) else "–" for p in peers]
            out["peers"].append(f"| {n} | {t} | {_m(w) if w else '–'} | " + " | ".join(cells) + " | "
                                + " | ".join(ratios) + " |")
    out["wet"] = ["| N | threads | dry | fixed | migration | fixed/dry | migration/dry |", "|---|---|---|---|---|---|---|"]
    for n in sizes:
        for t in threads:
            d, f, m = get("wetdem", n, t), get("wetdem-fixed", n, t), get("wetdem-migration", n, t)
            if d and f and m:
                out["wet"].append(f"| {n} | {t} | {_m(d)} | {_m(f)} | {_m(m)} | {f / d:.2f} | {m / d:.2f} |")
    out["peers-wet"] = ["| N | threads | scene | peer | peer | wetdem, the peer's conventions | wetdem/peer | "
                        "wetdem, its own conventions | peer wet/dry | wetdem wet/dry (peer's conventions) |",
                        "|---|---|---|---|---|---|---|---|---|---|"]
    for n in sizes:
        for t in threads:
            for scene, peer, label in (("fixed", "yade", "YADE"), ("migration", "liggghts", "LIGGGHTS")):
                p, p_dry = get(f"{peer}-{scene}", n, t), get(peer, n, t)     # wetdem in the peer's dialect:
                w, w_own, w_dry = get(f"wetdem-{scene}-{peer}", n, t), get(f"wetdem-{scene}", n, t), get("wetdem", n, t)
                if not (p and w):
                    continue
                out["peers-wet"].append(
                    f"| {n} | {t} | {scene} | {label} | {_m(p)} | {_m(w)} | {w / p:.2f} | "
                    f"{_m(w_own) if w_own else '–'} | {f'{p / p_dry:.2f}' if p_dry else '–'} | "
                    f"{f'{w / w_dry:.2f}' if w_dry else '–'} |")
    out["scaling"] = ["| N | µs/particle-step, 1 thread | 2 threads | 2 threads / 1 thread (dry) | fixed | migration |",
                      "|---|---|---|---|---|---|"]
    for n in sizes:
        one, two = get("wetdem", n, 1), get("wetdem", n, 2)
        if one and two:
            wet = [f"{get(c, n, 2) / get(c, n, 1):.2f}" if get(c, n, 1) and get(c, n, 2) else "–"
                   for c in ("wetdem-fixed", "wetdem-migration")]
            out["scaling"].append(f"| {n} | {1e6 / one:.3f} | {1e6 / two:.3f} | {two / one:.2f} | {wet[0]} | {wet[1]} |")
    with open(ROWS_PATH[0]) as fh:
        rows = [json.loads(line) for line in fh]
    mem = [r for r in rows if r.get("tag") == tag and r["code"] == "wetdem-memory"]
    out["memory"] = ["| run | N | arrays, bytes/particle | peak resident memory | per particle | 10⁶ particles |",
                     "|---|---|---|---|---|---|"]
    for r in mem:
        out["memory"].append(f"| {'dry' if r['liquid'] == 'none' else 'fixed-volume bridges'} | {r['n']} | "
                             f"{r['bytes_per_particle']:.0f} | {r['peak_rss_bytes'] / 2**30:.2f} GiB | "
                             f"{r['peak_rss_per_particle']:.0f} B | {r['peak_rss_per_particle'] * 1e6 / 2**30:.2f} GiB |")
    return {name: "\n".join(lines) for name, lines in out.items()}


def table(args):
    if args.print:
        for name, body in tables(args.tag, args.repeat).items():
            print(f"<!-- {name} -->\n{body}\n")
        return
    text = open(DOC).read()
    for name, body in tables(args.tag, args.repeat).items():
        pattern = re.compile(rf"(<!-- throughput:{name} -->\n)(?:.*?\n)?(<!-- /throughput:{name} -->)", re.S)
        if not pattern.search(text):
            print(f"docs/performance.md has no <!-- throughput:{name} --> block; table:\n{body}\n")
            continue
        text = pattern.sub(lambda m: m.group(1) + body + "\n" + m.group(2), text)
    with open(DOC, "w") as fh:
        fh.write(text)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("what", choices=("run", "memory", "table"))
    ap.add_argument("--tag", required=True, help="label of this measurement's rows (e.g. the date)")
    ap.add_argument("--sizes", default="5000,20000,80000,320000")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--liquid", default="none,fixed,migration,fixed-yade,migration-liggghts",
                    help="scenes (wetdem.bench.LIQUID); each peer runs those of them it can (PEER_SCENES)")
    ap.add_argument("--peers", default="liggghts,yade")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--first-repeat", type=int, default=0,
                    help="number of the first repeat (a later sitting that adds repeats to a tag)")
    ap.add_argument("--cache", default=os.path.join(HERE, "out"))
    ap.add_argument("--repeat", type=int, default=None, help="table: only this repeat's rows (default: medians of all)")
    ap.add_argument("--print", action="store_true", help="table: print the tables instead of rewriting the docs")
    ap.add_argument("--rows", default=ROWS_PATH[0], help="JSON-lines file of the measured rows")
    args = ap.parse_args()
    ROWS_PATH[0] = args.rows
    {"run": run, "memory": memory, "table": table}[args.what](args)


if __name__ == "__main__":
    main()
