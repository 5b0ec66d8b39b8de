"""Command line: ``wetdem run | inspect | plot | bench | study``.

Bad input ends with one line naming the key and a non-zero exit status, never a traceback.
"""
import argparse
import os
import sys
import warnings

from . import interrupt
from .errors import SceneError, SimulationError


def _parse_sets(items):
    overrides = {}
    for item in items or ():
        if "=" not in item:
            raise SceneError(item, "--set takes key=value (for example liquid.bridge_volume=2e-11)")
        key, value = item.split("=", 1)
        overrides[key.strip()] = value.strip()
    return overrides


def cmd_run(args):
    from .runner import resume, run_scene
    interrupt.check()     # a signal while Python started (wetdem.interrupt.early) stops the run here
    if args.resume is not None:
        given = [name for name, v in (("SCENE", args.scene), ("--out", args.out), ("--set", args.set),
                                      ("--duration", args.duration), ("--overwrite", args.overwrite),
                                      ("--device", args.device)) if v]
        if given:
            raise SceneError(given[0], "does not go with --resume DIR (the scene, its overrides and the duration "
                             "come from the run's checkpoint)")
        return resume(args.resume, threads=args.threads, quiet=args.quiet)
    if args.scene is None:
        raise SceneError("SCENE", "wetdem run needs a scene file (or --resume DIR)")
    if args.out is None:
        raise SceneError("--out", "wetdem run needs an output folder: --out DIR")
    sets = _parse_sets(args.set)
    if args.device is not None:
        sets["simulation.device"] = args.device
    return run_scene(args.scene, args.out, sets, duration=args.duration, threads=args.threads,
                     quiet=args.quiet, overwrite=args.overwrite)


def cmd_inspect(args):
    from .io.inspect import describe
    if not os.path.isfile(args.file):
        raise SceneError("FILE", "not found", args.file)
    print(describe(args.file))
    return 0


def cmd_plot(args):
    from .plot import plot_file
    for path in plot_file(args.file, out=args.out, overwrite=args.overwrite):
        print(path)
    return 0


def cmd_bench(args):
    from .bench import main as bench_main
    return bench_main(args)


def cmd_study(args):
    from .study import main as study_main
    return study_main(args)


def build_parser():
    parser = argparse.ArgumentParser(prog="wetdem", description="DEM for weakly wetted granular materials")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a scene and write fields.nc, series.nc, scene.toml and a checkpoint")
    run.add_argument("scene", nargs="?", default=None, help="scene file (TOML)")
    run.add_argument("--out", default=None, help="output folder (required with SCENE)")
    run.add_argument("--resume", default=None, metavar="DIR",
                     help="continue the interrupted run in DIR from its last checkpoint (docs/reliability.md)")
    run.add_argument("--overwrite", action="store_true",
                     help="replace an earlier run in --out DIR (only the files a wetdem run makes are removed)")
    run.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a scene key (repeatable)")
    run.add_argument("--duration", type=float, default=None, help="simulated time [s] (default: the scene's)")
    run.add_argument("--threads", type=int, default=None, help="numba threads (default: the scene's)")
    run.add_argument("--device", choices=("cpu", "cuda"), default=None,
                     help="where the time step runs (simulation.device; default: the scene's)")
    run.add_argument("--quiet", action="store_true", help="no progress output (phases, bars) on stderr")
    run.set_defaults(func=cmd_run)
    ins = sub.add_parser("inspect", help="summarise a wetdem netCDF file")
    ins.add_argument("file")
    ins.set_defaults(func=cmd_inspect)
    plot = sub.add_parser("plot", help="the standard figures of a fields.nc or series.nc as PNG files (needs the "
                          "plots extra)")
    plot.add_argument("file")
    plot.add_argument("--out", default=None, metavar="DIR", help="folder for the PNG files (default: the file's)")
    plot.add_argument("--overwrite", action="store_true",
                      help="also replace files of the figures' names that wetdem plot did not write")
    plot.set_defaults(func=cmd_plot)
    bench = sub.add_parser("bench", help="throughput on settled packings (particle-steps/s)")
    bench.add_argument("--sizes", default="5000,20000,80000", help="particle counts, comma separated")
    bench.add_argument("--threads", default="1,2", help="thread counts, comma separated")
    bench.add_argument("--steps", type=int, default=0, help="timed steps per run (default: about 4e7/N)")
    bench.add_argument("--repeats", type=int, default=3, help="repeats (medians are reported)")
    bench.add_argument("--device", choices=("cpu", "cuda"), default="cpu",
                       help="where wetdem's runs take their steps (simulation.device)")
    bench.add_argument("--cache", default=os.path.join("studies", "benchmarks", "out"),
                       help="folder for the settled packings")
    bench.add_argument("--peers", default="", help="also run these codes on the same packings: liggghts, yade")
    bench.add_argument("--liquid", default="none", help="scenes to run (wetdem.bench.LIQUID): none, fixed, migration, "
                       "fixed-yade, migration-liggghts; each peer runs those it can")
    bench.add_argument("--compile", action="store_true", help="also measure cold and cached compile time")
    bench.add_argument("--markdown", default="", help="write the table to this markdown file")
    bench.set_defaults(func=cmd_bench)
    study = sub.add_parser("study", help="a sweep over bridge volume and dialect on dask.distributed (docs/studies.md)")
    study.add_argument("study", help="study file (TOML)")
    study.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="an existing dask scheduler (default: a LocalCluster on this machine)")
    study.add_argument("--workers", type=int, default=None, help="LocalCluster workers (default: the study's, "
                       "else one per core)")
    study.add_argument("--out", default=None, help="output folder (default: the study's study.out)")
    study.add_argument("--only", default="", help="run only these runs (comma separated names, see --list)")
    study.add_argument("--list", action="store_true", help="print the runs of the study and exit")
    study.add_argument("--quiet", action="store_true", help="no progress line")
    study.set_defaults(func=cmd_study)
    return parser


def _report(args, message, into_folder=True):
    """The one-line message on stderr, and (wetdem run, ``into_folder``) in DIR/error.txt."""
    print(message, file=sys.stderr)
    if into_folder and getattr(args, "func", None) is cmd_run:
        from .runner import write_error_report
        write_error_report(args.resume or args.out, message)


def _resume_hint(args):
    from .runner import resume_hint
    return resume_hint(args.resume or args.out) if getattr(args, "func", None) is cmd_run else "start again"


def _before_the_run(args, signum):
    if getattr(args, "func", None) is not cmd_run:
        return f"stopped by {interrupt.signal_name(signum)}"
    from .runner import before_the_run
    return before_the_run(signum, args.resume is not None, args.resume or args.out)


def _fail(args, exc):
    """Report an exception that ended a command in one line; its exit status."""
    from .errors import OutFolderError
    if isinstance(exc, SceneError):
        _report(args, f"wetdem: error: {exc}", into_folder=not isinstance(exc, OutFolderError))
        return 2
    if isinstance(exc, SimulationError):
        _report(args, f"wetdem: run stopped: {exc}")      # wetdem.runner adds the causes and the checkpoint
        return 3
    if isinstance(exc, OSError):
        where = f" {exc.filename}" if exc.filename else ""
        _report(args, f"wetdem: error: cannot write{where}: {exc.strerror or exc} (earlier complete files are "
                f"kept; {_resume_hint(args)})")
        return 4
    if isinstance(exc, interrupt.Interrupted):     # in the timed run, wetdem.runner says what it checkpointed
        _report(args, f"wetdem: {exc.message or _before_the_run(args, exc.signum)}")
        return 128 + exc.signum
    if isinstance(exc, KeyboardInterrupt):
        _report(args, f"wetdem: interrupted ({_resume_hint(args)})")
        return 130
    if isinstance(exc, Exception) and not os.environ.get("WETDEM_TRACEBACK"):
        # a bug, not bad input: one line, the traceback with WETDEM_TRACEBACK=1
        _report(args, f"wetdem: internal error: {type(exc).__name__}: {exc} (set WETDEM_TRACEBACK=1 for the "
                "traceback; please report it)")
        return 70
    raise exc


def _call(args):
    """Run the command; every failure becomes one line and an exit status. Once a failure is being
    reported, a signal no longer breaks in (wetdem.interrupt.stopping)."""
    try:
        try:
            return args.func(args)
        except BaseException as exc:
            interrupt.stopping()
            return _fail(args, exc)
    except interrupt.Interrupted as exc:      # a signal in the moment before stopping() took effect
        interrupt.stopping()
        return _fail(args, exc)


def _warning_line(message, category, filename, lineno, file=None, line=None):
    """A warning as one line on stderr (``wetdem: warning: ...``), not Python's two-line form."""
    print(f"wetdem: warning: {message}", file=sys.stderr if file is None else file)


def main(argv=None):
    """``wetdem`` on ``argv``; ``wetdem run`` stops at a safe point on SIGINT, SIGTERM and SIGHUP
    (wetdem.interrupt; the previous handlers are back when it returns). Warnings are one line each."""
    parser = build_parser()
    args = parser.parse_args(argv)
    shown = warnings.showwarning
    warnings.showwarning = _warning_line
    try:
        if args.func is not cmd_run:
            return _call(args)
        with interrupt.installed():
            return _call(args)
    finally:
        warnings.showwarning = shown


if __name__ == "__main__":
    sys.exit(main())
