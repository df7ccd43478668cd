"""`python -m bench [name ...]`: run every benchmark module (or the named ones) in turn.

Add a benchmark by writing bench/<name>.py with a `run()` function and listing it in MODULES.
Targets missed are printed (PASS/FAIL) but do not change the exit status, since timings depend on
the machine; a benchmark that crashes does (exit 1, after the others have run).
"""
import importlib
import sys
import traceback

MODULES = (
    "kinematics",
    "dynamics",
    "optimize",
    "workspace",
    "export_c",
    "plan",
    "startup",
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
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
