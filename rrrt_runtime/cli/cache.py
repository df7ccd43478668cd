"""`rrrt cache`: where the compiled evaluators are cached, what is there, and clearing it."""
import argparse
import time

from ..present.text import table
from .common import Result, Subparsers, add_common_options

#: The one-line help of the command (rrrt --help lists it without importing the command's library).
HELP = "the compiled-evaluator cache: location and contents, or --clear"


def add_parser(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "cache", help=HELP,
        description="Show where rrrt caches its compiled evaluators ($RRRT_CACHE_DIR, default ~/.cache/rrrt) and "
                    "what is there: each library with its size, age and whether it is intact, the compiles that "
                    "failed (not retried until the marker is removed) and unfinished build folders. --clear "
                    "removes what rrrt put there and nothing else.")
    p.add_argument("--clear", action="store_true", help="remove rrrt's files from the cache")
    add_common_options(p)
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> Result:
    from ..compute.batch import cache_info, clear_cache

    removed = clear_cache() if args.clear else None
    info = cache_info()
    data = {**info, "removed": removed}
    where = info["location"] or "(none)"
    lines = [f"Compiled-evaluator cache: {where}" + (" (a private temporary cache: the configured one is unusable)"
                                                    if info["fallback"] else "")]
    if removed is not None:
        lines.append(f"Removed {removed} file(s) and build folder(s).")
    now = time.time()
    rows = [[e["name"], f"{e['size'] / 1024:.0f} KiB", _age(now - e["mtime"]), "yes" if e["valid"] else "NO (rebuilt on use)"]
            for e in info["entries"]]
    lines += ["", table(["library", "size", "age", "intact"], rows, "lrrl") if rows else "No compiled evaluators."]
    if info["failed"]:
        lines += ["", "Failed compiles (the interpreter is used; clear the cache to retry):"]
        lines += [f"  {f['name']}: {f['reason']}" for f in info["failed"]]
    if info["builds"]:
        lines += ["", f"Build folders (running or interrupted builds): {', '.join(b['name'] for b in info['builds'])}"]
    lines += ["", f"Total: {info['total_size'] / 1024 / 1024:.1f} MiB"]
    return Result(data, "\n".join(lines))


def _age(seconds: float) -> str:
    for unit, size in (("d", 86400), ("h", 3600), ("min", 60)):
        if seconds >= size:
            return f"{seconds / size:.0f} {unit}"
    return f"{seconds:.0f} s"
