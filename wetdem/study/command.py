"""``wetdem study STUDY.toml``: the command (its arguments: wetdem.cli)."""
from .cluster import run_study
from .combine import format_table
from .spec import load_study, plan


def main(args):
    """``wetdem study STUDY.toml``: exit 0 when every run is complete, 1 when some failed."""
    study = load_study(args.study, out=args.out)
    if args.list:
        for run in plan(study):
            extra = f"  (water content of {run['match']})" if run["match"] else ""
            print(f"{run['name']}: " + " ".join(f"{k}={v}" for k, v in run["overrides"].items()) + extra)
        return 0
    only = [s.strip() for s in args.only.split(",") if s.strip()] if args.only else None
    results, combined = run_study(study, scheduler=args.scheduler, workers=args.workers, only=only,
                                  progress=not args.quiet)
    print(format_table(results))
    failed = [r for r in results if r.get("status") != "complete"]
    print(f"wetdem study {study['name']}: {len(results) - len(failed)} of {len(results)} runs complete"
          + (f", {len(failed)} failed" if failed else "") + (f"; combined: {combined}" if combined else ""))
    return 1 if failed else 0
