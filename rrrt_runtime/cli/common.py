"""What every command shares: the Result type, output helpers, argument types and the robot and
trajectory options.

Conventions every command follows:
- every command's default robot is the preset robot.DEFAULT_PRESET; every shipped robot is SI;
- angles at the command line are in degrees, in (-180, 180]; lengths in the robot's unit (m for
  every shipped robot); every number printed names its unit, every CSV column too (core.csvfile);
- `--json` prints exactly one JSON document on stdout (non-finite numbers become null, with a
  flag saying why); the text output is for people and may change;
- a user error (any RRRTError) prints `rrrt: error: <what was wrong and what was expected>` on
  stderr and exits with status 2, stdout stays empty; warnings and progress go to stderr (bars
  on a terminal only: cli.progress), progress not at all with --quiet;
- output files are checked before any work and never overwritten unless `--force` is given
  (`refuse_overwrite`); they are written whole or not at all (`files.atomic_write`).
"""
import argparse
import math
import re
import sys
import tempfile
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn, TextIO, cast

import numpy as np
from numpy.typing import ArrayLike

from ..core import defaults
from ..core.errors import InputError, RRRTError
from ..core.types import FloatArray, StrPath

if TYPE_CHECKING:
    from ..model.robot import Robot
    from ..model.trajectory import Trajectory

PROG = "rrrt"
#: What a command's add_parser(subparsers) adds its parser to.
Subparsers = argparse._SubParsersAction


@dataclass
class Result:
    """What a command produced: `data` for --json (a JSON-ready dict), `text` for people."""

    data: dict
    text: str


# --- output helpers -------------------------------------------------------------------------------

def to_stderr(line: str, stream: TextIO | None = None) -> None:
    """Print a line on stderr (or `stream`). A stream that is closed or cannot be written (a full
    disk) must neither stop the command nor, as print(file=None) would, send the line into stdout."""
    stream = sys.stderr if stream is None else stream
    if stream is None:
        return
    bars = sys.modules.get("tqdm")  # imported once a progress bar is drawn (cli.progress)
    try:
        if bars is not None:  # above the bars, which are drawn again below it
            bars.tqdm.write(line, file=stream)
        else:
            print(line, file=stream, flush=True)
    except OSError:
        pass


def warn(message: str) -> None:
    to_stderr(f"{PROG}: warning: {message}")


def note(message: str) -> None:
    """A line about long work (core.progress: the current Progress's note; none with --quiet)."""
    from ..core.progress import current

    current().note(message)


def jsonable(obj: object) -> object:
    """A copy of obj that json.dumps accepts: NumPy values converted, nan/inf replaced by None.

    Producers should add a flag beside a value that can be non-finite (e.g. "cond_infinite");
    this is the last line of defence so that no NaN ever reaches stdout.
    """
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, ArrayFile):
        obj = obj.read()
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind == "f" and np.all(np.isfinite(obj)):
            return obj.tolist()  # the common case, without a Python-level walk
        return jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, Path):
        return str(obj)
    return obj


class ArrayFile:
    """A float array kept in an anonymous temporary file (gone once closed, even after a kill), filled
    a chunk of samples at a time (`append`) and streamed back by write_json the same way, so that a
    document of many large arrays never holds them in memory. `name` is for messages."""

    shape: tuple[int, ...]

    def __init__(self, name: str) -> None:
        self.name, self.shape, self.rows = name, (), 0
        try:
            self._file = tempfile.TemporaryFile()
        except OSError as exc:
            raise self._error(exc) from None

    def _error(self, exc: OSError) -> RRRTError:
        return RRRTError(f"cannot keep the {self.name} output in a temporary file in {tempfile.gettempdir()} "
                         f"({exc.strerror or exc}); free some space there or set TMPDIR to another directory")

    def append(self, values: ArrayLike) -> None:
        """Add samples: an array (samples, *shape), every call of the same shape per sample."""
        values = np.ascontiguousarray(values, dtype=float)
        self.shape = values.shape[1:]
        try:
            self._file.write(values.data)
        except OSError as exc:
            raise self._error(exc) from None
        self.rows += len(values)

    def chunks(self, rows: int) -> Iterator[FloatArray]:
        """The array, `rows` samples at a time."""
        self._file.seek(0)
        size = 8 * math.prod(self.shape)
        for start in range(0, self.rows, rows):
            yield np.frombuffer(self._file.read(size * min(rows, self.rows - start))).reshape(-1, *self.shape)

    def read(self) -> FloatArray:
        """The whole array."""
        return np.concatenate([*self.chunks(max(1, self.rows)), np.empty((0, *self.shape))])


#: Values of a NumPy array formatted at a time by write_json.
JSON_CHUNK_VALUES = 1 << 16


def write_json(obj: object, out: TextIO, indent: str = "") -> None:
    """Write jsonable(obj) as one strict JSON document (no NaN) to the text stream `out`.

    The layout is json.dumps(..., indent=2)'s, except that a NumPy array of numbers (or an
    ArrayFile) has one row (sample) per line, without spaces inside the row, and is formatted a
    chunk of rows at a time by orjson (shortest round-trip floats, as repr's, at a tenth of json's
    cost; nan and inf become null, as in jsonable): a large output never exists as one string or as
    a list of Python floats, so memory stays bounded whatever the number of samples.
    """
    import json  # here: commands without --json do not pay for its import

    if isinstance(obj, dict) and obj:
        inner = indent + "  "
        out.write("{")
        for i, (key, value) in enumerate(obj.items()):
            out.write(("," if i else "") + "\n" + inner + json.dumps(str(key)) + ": ")
            write_json(value, out, inner)
        out.write("\n" + indent + "}")
    elif isinstance(obj, np.ndarray) and obj.ndim and len(obj) and obj.dtype.kind in "biuf":
        step = _json_rows(obj.shape[1:])
        _write_rows((obj[start:start + step] for start in range(0, len(obj), step)), obj.ndim, out, indent)
    elif isinstance(obj, ArrayFile) and obj.rows:
        _write_rows(obj.chunks(_json_rows(obj.shape)), 1 + len(obj.shape), out, indent)
    else:
        out.write(json.dumps(jsonable(obj), indent=2, allow_nan=False).replace("\n", "\n" + indent))


def _json_rows(shape: tuple[int, ...]) -> int:
    """Rows of a shape formatted at a time: about JSON_CHUNK_VALUES values."""
    return max(1, JSON_CHUNK_VALUES // max(1, math.prod(shape)))


def _write_rows(chunks: Iterable[np.ndarray], ndim: int, out: TextIO, indent: str) -> None:
    """The JSON array of the rows of `chunks` (arrays of ndim dimensions), one row per line."""
    import orjson

    inner = indent + "  "
    # Rows are separated in orjson's text by the only "," with ndim - 1 brackets either side.
    separator = ("]" * (ndim - 1) + "," + "[" * (ndim - 1)).encode()
    between = separator.replace(b",", b",\n" + inner.encode())
    out.write("[")
    for i, chunk in enumerate(chunks):
        # orjson takes C-contiguous arrays; float32 would print in its own shortest form, not as the double
        chunk = np.ascontiguousarray(chunk, dtype=float if chunk.dtype.kind == "f" else None)
        text = orjson.dumps(chunk, option=orjson.OPT_SERIALIZE_NUMPY)[1:-1].replace(separator, between)
        out.write(("," if i else "") + "\n" + inner + text.decode("ascii"))
    out.write("\n" + indent + "]")


def refuse_overwrite(path: StrPath, force: bool) -> Path:
    """`path` as a Path, checked before any work (files.check_output): an existing file is
    refused unless --force was given, and so is a name that cannot be written."""
    from ..core.files import check_output

    return check_output(path, overwrite=force)


def checked_animation_path(path: Path, force: bool) -> Path:
    """--animate FILE.gif, checked before any work: a .gif, not existing unless --force."""
    if path.suffix.lower() != ".gif":
        raise InputError(f"--animate {path}: an animation is written as GIF; expected a file name ending in .gif")
    return refuse_overwrite(path, force)


def check_outputs(args: argparse.Namespace, figure_names: Sequence[str]
                  ) -> tuple[Path | None, dict[str, Path] | None, Path | None]:
    """Every output file of --csv, --plot and --animate (those the command has), checked before any work,
    none naming another or a file the command reads: (csv, figures, gif)."""
    from ..core.files import refuse_inputs
    from ..present.plots import figure_paths

    csv, animation = getattr(args, "csv", None), getattr(args, "animate", None)
    inputs = [getattr(args, name, None) for name in ("robot", "controller_robot", "torques")]
    inputs += getattr(args, "trajectory_file", None) or []
    taken = [] if args.plot is None else [(args.plot / name).resolve() for name in figure_names]
    for option, path in (("--csv", csv), ("--animate", animation)):
        if path is None:
            continue
        refuse_inputs(path, inputs, option)
        if path.resolve() in taken:
            raise InputError(f"{option} {path} is also the name of another output; choose another file")
        taken.append(path.resolve())
    csv = None if csv is None else refuse_overwrite(csv, args.force)
    gif = None if animation is None else checked_animation_path(animation, args.force)
    figures = None if args.plot is None else figure_paths(args.plot, figure_names, args.force)
    return csv, figures, gif


def warn_if_inaccurate(traj: "Trajectory", energies: Mapping[str, float], errors: dict[str, float],
                       metrics: Iterable[str] | None = None) -> dict[str, float]:
    """Warn when the sampling leaves an energy's integration error above ENERGY_ERROR_WARN of it (of
    the `metrics` named, default every one), with the remedy that applies (samples without a motion
    are a file's rows, whatever its name: --samples does not apply to them); returns `errors`."""
    from ..core.defaults import ENERGY_ERROR_WARN
    from ..model.energy import UNITS

    def relative(name: str) -> float:
        # the net work of a closed cycle is near zero: measure it against the energy through the drives
        scale = abs(energies["absolute"]) if UNITS[name] == "J" else abs(energies[name])
        return errors[name] / scale if scale > 0 else (0.0 if errors[name] == 0 else np.inf)

    worst = max(errors if metrics is None else metrics, key=relative)
    if relative(worst) > ENERGY_ERROR_WARN:
        size = ("cannot be estimated from fewer than 3 samples" if not np.isfinite(errors[worst]) else
                f"is about {100 * relative(worst):.3g} % (estimated by halving the samples)")
        remedy = "sample the file more finely (more rows)" if traj.motion is None else "use more samples (--samples)"
        warn(f"trajectory '{traj.name}': with {len(traj.t)} samples the integration error of the "
             f"'{worst}' energy {size}; {remedy} for energies accurate to {100 * ENERGY_ERROR_WARN:g} %")
    return errors


# --- argument types -------------------------------------------------------------------------------

def file_name(text: str) -> Path:
    """argparse type: a path, not empty (Path("") is the working directory, ".")."""
    if not text:
        raise argparse.ArgumentTypeError("expected a file or directory name, got an empty one")
    return Path(text)


def finite_float(text: str) -> float:
    """argparse type: a finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def angle_deg(text: str) -> float:
    """argparse type: an angle in degrees in (-180, 180]."""
    value = finite_float(text)
    if not -180.0 < value <= 180.0:
        wrapped = math.remainder(value, 360.0)
        wrapped = 180.0 if wrapped == -180.0 else wrapped
        raise argparse.ArgumentTypeError(
            f"expected an angle in degrees in (-180, 180], got {text!r} (the same angle is {wrapped:g})")
    return value


class Parser(argparse.ArgumentParser):
    """argparse with 'rrrt: error: ...' messages, numbers like -1e3 or -inf read as values, and no
    abbreviated options: `--region X` would silently be `--region-spacing X` (optimize's --workspace
    is the region), and a new option would change what an old abbreviation means."""

    #: the program's: each command's name -> its parser (cli.build_parser)
    commands: dict[str, "Parser"]

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **{"allow_abbrev": False, **kwargs})
        # argparse only recognises -5 and -.5 as negative numbers; -1e3, -inf and -nan would be taken
        # for options. (Private attribute; harmless if a future argparse drops it.)
        self._negative_number_matcher = re.compile(
            r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE)

    def error(self, message: str) -> NoReturn:
        self.print_usage(sys.stderr)
        self.exit(2, f"{PROG}: error: {message} (see '{self.prog} --help')\n")


# --- robot options, shared by every command that takes a robot ------------------------------------

def add_common_options(parser: argparse.ArgumentParser, robot: bool = False) -> None:
    """--json and --quiet, and for a command that takes a robot (`robot`) --preset NAME | --robot
    FILE.toml (mutually exclusive; neither: every command's one default robot, robot.DEFAULT_PRESET)."""
    if robot:
        from ..model.robot import DEFAULT_PRESET, PRESETS

        group = parser.add_mutually_exclusive_group()
        group.add_argument("--preset", metavar="NAME",
                           help=f"a robot shipped with rrrt: {', '.join(PRESETS)} (default: {DEFAULT_PRESET})")
        group.add_argument("--robot", metavar="FILE.toml", type=file_name,
                           help="a robot description file (format: docs/robot-files.md)")
    parser.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    add_quiet_option(parser)


def add_quiet_option(parser: argparse.ArgumentParser, default: bool | str = argparse.SUPPRESS) -> None:
    """--quiet; a command's default is SUPPRESS, so that it does not undo the program's `rrrt --quiet`."""
    parser.add_argument("--quiet", action="store_true", default=default,
                        help="no progress on stderr (warnings and errors stay)")


def robot_from_args(args: argparse.Namespace) -> "Robot":
    """The Robot chosen by --preset / --robot (or the default robot)."""
    from ..model.robot import DEFAULT_PRESET, load_robot, preset

    if getattr(args, "robot", None) is not None:
        return load_robot(args.robot)
    return preset(args.preset or DEFAULT_PRESET)


def robot_source(args: argparse.Namespace) -> dict[str, Any]:
    """The parsed robot file of --robot or --preset (the default robot's without either), for a
    command that writes a robot file from it (export.robot_file)."""
    import tomllib
    from importlib import resources

    from ..model.robot import DEFAULT_PRESET

    if getattr(args, "robot", None) is not None:
        with open(args.robot, "rb") as fh:
            return tomllib.load(fh)
    name = args.preset or DEFAULT_PRESET
    return tomllib.loads(resources.files("rrrt_runtime").joinpath("presets", f"{name}.toml").read_text("utf-8"))


def unit_of(args: argparse.Namespace, robot: "Robot") -> str:
    """The name of the robot's length unit, for labels: m for a preset (all SI) and for a robot file
    with masses (dynamics is SI), else the file's own."""
    if getattr(args, "robot", None) is not None and robot.inertial is None:
        return "length unit of " + str(args.robot)
    return "m"


def robot_json(args: argparse.Namespace, robot: "Robot") -> dict[str, object]:
    """How the robot is named in JSON output: its name, where it came from and its geometry (as
    its robot file's [geometry], but L3 always a list of one per leg, as it has always been)."""
    from ..export.robot_file import geometry_table

    source = ({"file": str(args.robot)} if getattr(args, "robot", None) is not None
              else {"preset": robot.name})
    return {"name": robot.name, **source, "geometry": {**geometry_table(robot), "L3": list(robot.geometry.L3)}}


# --- trajectory options, shared by the commands that take a trajectory ------------------------------

TRAJECTORIES = ("circle", "pick-and-place")
MAX_SAMPLES = 1_000_000


#: Options of each planned trajectory: (option, attribute, default).
PLANNED_OPTIONS: dict[str, tuple[tuple[str, str, float | str], ...]] = {
    "circle": tuple((f"--{a}", a, defaults.CIRCLE[a]) for a in ("radius", "omega", "duration")),
    "pick-and-place": tuple((f"--{a.replace('_', '-')}", a, cast(Mapping[str, float | str], defaults.PICK_AND_PLACE)[a])
                            for a in ("lift", "span", "cycle_time", "law")),
}


def add_trajectory_options(parser: argparse.ArgumentParser, multiple: bool = False) -> None:
    """--trajectory NAME | --trajectory-file F.csv, the circle's and the pick-and-place cycle's options."""
    from ..model.trajectory import LAWS

    group = parser.add_argument_group("trajectory")
    several = "; repeat to use several" if multiple else ""
    group.add_argument("--trajectory", choices=TRAJECTORIES, action="append",
                       help="a planned trajectory (default: circle, the thesis's)" + several)
    group.add_argument("--trajectory-file", metavar="F.csv", type=file_name, action="append",
                       help="samples t,x,y,z,vx,vy,vz,ax,ay,az (SI) from a CSV file" + several)
    group.set_defaults(several_trajectories=multiple)
    group.add_argument("--samples", type=int, default=None,
                       help="samples of a planned trajectory, evenly spaced, both ends included (default "
                            f"{defaults.SAMPLES} for the circle, {defaults.PICK_AND_PLACE_SAMPLES} for pick-and-place)")
    group.add_argument("--height", type=finite_float, default=None,
                       help=f"circle height z / pick-and-place working height, m (default {defaults.CIRCLE['height']:g} / "
                            f"{defaults.PICK_AND_PLACE['height']:g})")
    units = {"radius": "circle radius, m", "omega": "circle angular speed, rad/s", "duration": "circle duration, s",
             "lift": "pick-and-place lift, m", "span": "pick-and-place span, m",
             "cycle_time": "pick-and-place cycle time, s"}
    for options in PLANNED_OPTIONS.values():
        for option, attribute, default in options:
            if attribute == "law":
                group.add_argument(option, choices=LAWS, default=None,
                                   help=f"pick-and-place motion law (default {default})")
            else:
                group.add_argument(option, type=finite_float, default=None,
                                   help=f"{units[attribute]} (default {default:g})")


def trajectory_options_given(args: argparse.Namespace) -> list[str]:
    """The trajectory options (add_trajectory_options) the user gave, by their names."""
    given = [option for option, dest in (("--trajectory", "trajectory"), ("--trajectory-file", "trajectory_file"),
                                         ("--samples", "samples"), ("--height", "height"))
             if getattr(args, dest) is not None]
    return given + [option for options in PLANNED_OPTIONS.values() for option, attribute, _ in options
                    if getattr(args, attribute) is not None]


def _planned(args: argparse.Namespace, name: str) -> dict[str, float | str]:
    """The options of planned trajectory `name` that the user gave (the library has the defaults)."""
    given = {attribute: getattr(args, attribute) for _, attribute, _ in PLANNED_OPTIONS[name]}
    given.update(height=args.height, samples=args.samples)
    return {key: value for key, value in given.items() if value is not None}


def trajectories_from_args(args: argparse.Namespace) -> list["Trajectory"]:
    """The trajectories the options name, in the order given (circle if none)."""
    from ..model import trajectory

    names, files = args.trajectory or [], args.trajectory_file or []
    if not args.several_trajectories and len(names) + len(files) > 1:
        raise InputError("give one --trajectory or --trajectory-file (rrrt optimize takes several)")
    if files and not names and args.samples is not None:
        raise InputError("--samples applies to planned trajectories; a file's samples are its rows")
    if files and not names and args.height is not None:
        raise InputError("--height applies to planned trajectories; a file's samples give the height")
    if args.samples is not None and args.samples > MAX_SAMPLES:
        raise InputError(f"--samples must be at most {MAX_SAMPLES} (the CSV of a million samples is about 7 GB), "
                         f"got {args.samples}")
    if not names and not files:
        names = ["circle"]
    for other, options in PLANNED_OPTIONS.items():
        given = [option for option, attribute, _ in options if getattr(args, attribute) is not None]
        if given and other not in names:
            raise InputError(f"{', '.join(given)} applies to --trajectory {other}, which is not used here")
    planned: dict[str, Callable[..., Trajectory]] = {"circle": trajectory.circle, "pick-and-place": trajectory.pick_and_place}
    out = [planned[name](**_planned(args, name)) for name in names]
    out += [trajectory.from_csv(f) for f in files]
    return out
