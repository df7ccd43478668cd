"""`python -m bench [name ...]`: run every benchmark module (or the named ones) in turn.

Add a benchmark by writing bench/<name>.py with a `run()` function and listing it in MODULES.
The run ends with one summary line (targets, passed, failed) and exits 1 if a target was missed or
a benchmark crashed (after the others have run).
"""
import importlib
import sys
import traceback

from bench import VERDICTS

MODULES = (
    "kinematics",
    "dynamics",
    "optimize",
    "strength",
    "region",
    "workspace",
    "export_c",
    "plan",
    "calibrate",
    "pareto",
    "startup",
    "distributed",
    "regressor",
    "identify",
    "excite",
)


def main(argv):
    names = argv[1:] or list(MODULES)
    unknown = [n for n in names if n not in MODULES]
    if unknown:
        print(f"unknown benchmark {', '.join(unknown)}; expected one of {', '.join(MODULES)}", file=sys.stderr)
        return 2
    crashed = []
    for name in names:
        try:
            importlib.import_module(f"bench.{name}").run()
        except Exception:  # report and go on with the other benchmarks
            traceback.print_exc()
            crashed.append(name)
        print()
    if crashed:
        print(f"benchmarks that crashed: {', '.join(crashed)}", file=sys.stderr)
    failed = VERDICTS.count(False)
    print(f"bench: {len(VERDICTS)} targets, {len(VERDICTS) - failed} passed, {failed} failed"
          + (f", {len(crashed)} crashed" if crashed else ""))
    return 1 if failed or crashed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
