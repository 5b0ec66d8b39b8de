"""Command line: ``wetdem run | inspect | bench``.

Bad input ends with one line naming the key and a non-zero exit status, never a traceback.
"""
import argparse
import os
import sys

from .errors import SceneError, SimulationError


def _parse_sets(items):
    overrides = {}
    for item in items or ():
        if "=" not in item:
            raise SceneError(item, "--set takes key=value (for example liquid.bridge_volume=2e-11)")
        key, value = item.split("=", 1)
        overrides[key.strip()] = value.strip()
    return overrides


def _prepare_out(folder):
    """Create the output folder and prove it is writable before any work is spent."""
    try:
        os.makedirs(folder, exist_ok=True)
        probe = os.path.join(folder, ".wetdem-write-test")
        with open(probe, "w") as fh:
            fh.write("ok")
        os.remove(probe)
    except OSError as exc:
        raise SceneError("--out", f"cannot write there: {exc.strerror}", folder) from None


def cmd_run(args):
    from .io.series import SeriesRecorder
    from .io.state_file import save_state
    from .scene import load_scene
    from .simulation import Simulation

    scene = load_scene(args.scene, _parse_sets(args.set))
    _prepare_out(args.out)
    sim = Simulation(scene, threads=args.threads)
    if scene["particles"]["settle"]:
        save_state(os.path.join(args.out, "settled.npz"), sim)
    series = SeriesRecorder()
    duration = scene["simulation"]["duration"] if args.duration is None else args.duration
    observers = [series]
    fields = None
    if scene["output"]["fields"]:
        from .fields import FieldRecorder
        fields = FieldRecorder(sim, duration)
        observers.append(fields)
    if scene["output"]["vtk_interval"] > 0:
        from .io.vtk import VtkWriter
        observers.append(VtkWriter(os.path.join(args.out, "vtk"),
                                   round(scene["output"]["vtk_interval"] / sim.dt)))
    sim.run(duration, observers=observers, progress=False if args.quiet else None)
    toml = scene.to_toml()
    with open(os.path.join(args.out, "scene.toml"), "w") as fh:
        fh.write(toml)
    series.write(os.path.join(args.out, "series.nc"), toml)
    if fields is not None:
        fields.finish(sim)
        fields.write(os.path.join(args.out, "fields.nc"))
    if scene["output"]["checkpoint"]:
        save_state(os.path.join(args.out, "checkpoint.npz"), sim)
    written = ["series.nc", "scene.toml"] + (["fields.nc"] if fields is not None else []) \
        + (["settled.npz"] if scene["particles"]["settle"] else []) \
        + (["checkpoint.npz"] if scene["output"]["checkpoint"] else []) \
        + (["vtk/"] if scene["output"]["vtk_interval"] > 0 else [])
    print(f"wetdem: {len(sim.particles)} particles, t = {sim.time:.4g} s, {sim.step_count} steps "
          f"(dt = {sim.dt:.3g} s); outputs in {args.out}/ ({', '.join(written)})")
    return 0


def cmd_inspect(args):
    from .io.inspect import describe
    if not os.path.isfile(args.file):
        raise SceneError("FILE", "not found", args.file)
    print(describe(args.file))
    return 0


def cmd_bench(args):
    from .bench import main as bench_main
    return bench_main(args)


def build_parser():
    parser = argparse.ArgumentParser(prog="wetdem", description="DEM for weakly wetted granular materials")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a scene and write fields.nc, series.nc, scene.toml and a checkpoint")
    run.add_argument("scene", help="scene file (TOML)")
    run.add_argument("--out", required=True, help="output folder")
    run.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a scene key (repeatable)")
    run.add_argument("--duration", type=float, default=None, help="simulated time [s] (default: the scene's)")
    run.add_argument("--threads", type=int, default=None, help="numba threads (default: the scene's)")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.set_defaults(func=cmd_run)
    ins = sub.add_parser("inspect", help="summarise a wetdem netCDF file")
    ins.add_argument("file")
    ins.set_defaults(func=cmd_inspect)
    bench = sub.add_parser("bench", help="throughput on settled packings (particle-steps/s)")
    bench.add_argument("--sizes", default="5000,20000,80000", help="particle counts, comma separated")
    bench.add_argument("--threads", default="1,2", help="thread counts, comma separated")
    bench.add_argument("--steps", type=int, default=0, help="timed steps per run (default: about 4e7/N)")
    bench.add_argument("--repeats", type=int, default=3, help="repeats (medians are reported)")
    bench.add_argument("--cache", default=os.path.join("studies", "benchmarks", "out"),
                       help="folder for the settled packings")
    bench.add_argument("--peers", default="", help="also run these codes on the same packings: liggghts")
    bench.add_argument("--liquid", default="none", help="liquid modes to run: none,fixed,migration")
    bench.add_argument("--compile", action="store_true", help="also measure cold and cached compile time")
    bench.add_argument("--markdown", default="", help="write the table to this markdown file")
    bench.set_defaults(func=cmd_bench)
    return parser


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except SceneError as exc:
        print(f"wetdem: error: {exc}", file=sys.stderr)
        return 2
    except SimulationError as exc:
        print(f"wetdem: run stopped: {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        print("wetdem: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
