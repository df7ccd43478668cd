"""Output files: checked before any work, then written whole or not at all.

`check_output` is the one check of a name that will be written (every writer calls it before it
starts working), `check_output_directory` that of a directory written into (figures, the C
export): both create the missing folders of the name, as `mkdir -p` does, so that a check passed
is a write that can happen; `refuse_inputs` checks an output against the files being read; `atomic_write` writes
the new content to a temporary file in the same directory and renames it over the name only once
it is complete, so that an error, a full disk or an interrupt leaves the previous file as it was
and no partial file behind.

Symbolic links: a link to an existing file is followed (the file it names is replaced, the link
stays, as `cp` does); a link to nothing counts as an existing file, and replacing it replaces the
link itself: writing through it would create a file somewhere else.
"""
import os
import secrets
import stat
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any, overload

from .errors import InputError, Topic, flag, instance
from .types import StrPath


def _target(path: Path) -> Path:
    """The name a write to `path` replaces: where a link to an existing file points, else `path`."""
    return Path(os.path.realpath(path)) if path.is_symlink() and path.exists() else path


def check_output(path: StrPath, overwrite: bool = False, remedy: str | None = None) -> Path:
    """`path` as a Path, once it is known that a file can be written there; InputError otherwise.

    The name's missing folders are created (make_directories). Refused: an existing file or link
    unless `overwrite` (topic "exists"; `remedy`, if given, is added to the message), a directory, a
    device, pipe or socket, a link whose target has no name (such as /proc's), a folder that cannot
    be created, and a directory that is not writable (tried by creating and removing a file there).
    """
    path = Path(instance("output file name", path, (str, os.PathLike)))
    flag("overwrite", overwrite)
    make_directories(path.parent)
    try:
        link_mode = os.lstat(path).st_mode
    except FileNotFoundError:
        link_mode = None
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc.strerror}; expected a file name in a directory") from None
    if link_mode is not None:
        try:
            mode = os.stat(path).st_mode
        except OSError:  # a link to nothing: the link itself would be replaced
            mode = link_mode
        if stat.S_ISDIR(mode):
            raise InputError(f"{path} is a directory; expected a file name")
        if not (stat.S_ISREG(mode) or stat.S_ISLNK(mode)):
            raise InputError(f"{path} is not a regular file (a device, pipe or socket); expected a file name")
        target = _target(path)
        if stat.S_ISREG(mode) and target != path and not (target.exists() and os.path.samefile(target, path)):
            raise InputError(f"{path} is a symbolic link to a file without a name ({os.readlink(path)}); "
                             "expected a file name")
        if not overwrite:
            what = f"exists (a symbolic link to {os.readlink(path)})" if stat.S_ISLNK(link_mode) else "exists"
            raise InputError(f"{path} {what}; not overwriting it" + (f" ({remedy})" if remedy else ""),
                             topic=Topic.EXISTS)
    directory = _target(path).parent
    probe = _temporary_name(directory, ".probe")
    try:
        os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL))
        os.unlink(probe)
    except OSError as exc:
        raise InputError(f"cannot write in {directory}: {exc.strerror}; expected a writable directory") from None
    return path


def check_output_directory(directory: StrPath, names: Iterable[str], overwrite: bool = False) -> list[Path]:
    """The paths `names` in `directory`, once it is known that each can be written: InputError otherwise.

    `directory` and its missing parents are created (make_directories); an existing one (or a link
    to one) must be a directory, and each name in it passes check_output.
    """
    directory = Path(directory)
    if os.path.lexists(directory) and not directory.is_dir():
        raise InputError(f"{directory} exists and is not a directory; expected a directory")
    make_directories(directory)
    return [check_output(directory / name, overwrite) for name in names]


def make_directories(directory: StrPath) -> None:
    """Create `directory` and its missing parents, as `mkdir -p` does; InputError naming what is in
    the way (a file) or what is not allowed (no permission)."""
    directory = Path(directory)
    if directory.is_dir():
        return
    for folder in (directory, *directory.parents):
        if os.path.lexists(folder) and not folder.is_dir():
            raise InputError(f"cannot create the directory {directory}: {folder} is in the way and is not a "
                             "directory; expected a directory or a missing name there")
        if not os.path.lexists(folder) and (folder.name.startswith("~") or "$" in folder.name):
            # a shell expands these; created as they stand they would be a folder named '~' here
            raise InputError(f"not creating the directory {folder}: its name {folder.name!r} looks like a shell "
                             "expansion that did not happen; expected the full path")
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create the directory {directory}: {exc.strerror}") from None


def refuse_inputs(path: StrPath, inputs: Iterable[StrPath | None], option: str) -> None:
    """InputError if the output `path` (named by `option`) is one of the files `inputs` being read:
    replacing it would destroy the input (links followed)."""
    if os.path.exists(path) and any(f is not None and os.path.exists(f) and os.path.samefile(path, f)
                                    for f in inputs):
        raise InputError(f"{option} {path} is a file this command reads; choose another file for the output")


@overload
def check_input(path: Path, what: str, expected: str) -> Path: ...
@overload
def check_input(path: StrPath, what: str, expected: str) -> StrPath: ...
def check_input(path: StrPath, what: str, expected: str) -> StrPath:
    """`path`, unless it names something other than a regular file (a directory, a device, a pipe
    that would block the read forever): then InputError "<what> <path> is not a regular file;
    expected <expected>". A missing file is left to the reader's own message."""
    instance(f"{what} name", path, (str, os.PathLike))
    if os.path.exists(path) and not os.path.isfile(path):
        raise InputError(f"{what} {os.fspath(path)} is not a regular file; expected {expected}")
    return path


def _temporary_name(directory: Path, what: str) -> Path:
    # Hidden and random: never mistaken for an output, never clashing with a concurrent writer.
    return directory / f".rrrt-{secrets.token_hex(6)}{what}"


@contextmanager
def atomic_write(path: StrPath, mode: str = "w", **open_options: Any) -> Iterator[IO[Any]]:
    """A file object open on a temporary file beside `path`; renamed to `path` when the block ends.

    On any exception (including KeyboardInterrupt) the temporary is removed and `path` is left as
    it was; an OSError (disk full, I/O error) becomes an InputError naming `path`. `mode` is "w" or
    "wb"; `open_options` go to open() (encoding, newline). Check `path` with check_output first.
    """
    path = Path(path)
    target = _target(path)
    temporary = _temporary_name(target.parent, f"-{target.name}.part")
    try:
        # 0o666 as open() uses, so that the umask decides the permissions as for any new file.
        with open(os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), mode, **open_options) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())  # the content is on disk before the name points to it
        os.replace(temporary, target)
    except BaseException as exc:
        temporary.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise InputError(f"cannot write {path}: {exc.strerror or exc}") from None
        raise
