"""Files written so that a reader never sees half of one, and nothing else is ever replaced.

Every file linkcal writes (``--out`` chain files and URDFs, batch results,
chapter records, the scorecard's tables and figure) goes through
:func:`write_bytes_atomic`: it is written under a temporary name in the same
folder, flushed to disk and moved into place by :func:`move_into_place` (with
:func:`os.replace`), which is atomic on POSIX; a file another program wrote under
a temporary name (papermill's executed notebook of a batch run) is moved into
place by the same function: after a crash, a full disk or Ctrl-C the file is either the old
one or the new one. Only a regular file (or a symbolic link to one, which is
kept and written through) is ever replaced: a device node, FIFO, socket or
folder at the target is refused, since renaming over ``/dev/null`` would delete
the device. :func:`check_output` runs the same checks before a command starts
its work, and also refuses a target that is one of the command's own inputs.
"""

from __future__ import annotations

import json
import math
import os
import stat
import tempfile
from pathlib import Path

from linkcal.errors import InputError

__all__ = ["file_kind", "check_output", "move_into_place", "write_bytes_atomic", "write_text_atomic",
           "write_json_atomic", "json_scalar"]

_KINDS = ((stat.S_ISDIR, "a folder"), (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISSOCK, "a socket"))


def json_scalar(value):
    """``value`` as a JSON scalar: numpy scalars unwrapped, NaN and infinities as None.

    Raises TypeError for anything but a number, a string, a bool or None.
    """
    if hasattr(value, "item") and getattr(value, "shape", None) == ():
        value = value.item()  # numpy scalar or 0-d array
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    raise TypeError(f"not a number, a string, a bool or None: {type(value).__name__} {value!r}")


def file_kind(mode: int) -> str:
    """What a file of ``st_mode`` ``mode`` is, for messages: "a regular file", "a FIFO (named pipe)"..."""
    if stat.S_ISREG(mode):
        return "a regular file"
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def _existing_target(path: Path, source: str) -> os.stat_result | None:
    """The status of what ``path`` names (through symbolic links), None if nothing; refuses all but a
    regular file."""
    try:
        status = os.stat(path)
    except FileNotFoundError:
        return None
    except OSError as exc:  # a file as a parent folder, a symbolic-link loop, no permission
        raise InputError(f"cannot write {path}: {exc.strerror or exc}", source) from None
    if not stat.S_ISREG(status.st_mode):
        raise InputError(f"cannot write {path}: it is {file_kind(status.st_mode)}; linkcal replaces regular files only "
                         "(give a file name)", source)
    return status


def check_output(path, inputs=(), flag: str | None = None) -> Path:
    """Check, before any work, that ``path`` can be written without destroying anything.

    Refuses (:class:`InputError` naming ``flag``, else the path) a target that
    exists and is not a regular file, that is the same file as one of ``inputs``
    (the command's input files: writing there would lose the input), that lies
    under a file, or whose nearest existing folder does not accept new files
    (read-only, no permission, a pseudo file system). A missing folder is
    created when the file is written.
    """
    path = Path(path)
    source = flag or str(path)
    _existing_target(path, source)
    for given in inputs:
        if given is None:
            continue
        try:
            same = os.path.samefile(path, given)
        except OSError:  # either is missing: they cannot be the same file
            same = False
        if same:
            raise InputError(f"{path} is also this command's input {given}; write the output to another file",
                             source)
    folder = Path(os.path.realpath(path)).parent
    while not folder.exists():
        folder = folder.parent
    if not folder.is_dir():
        raise InputError(f"cannot write {path}: {folder} is a file, not a folder", source)
    try:  # the only reliable test (permissions, read-only mounts, pseudo file systems) is to try
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".linkcal-check-"):
            pass
    except OSError as exc:
        raise InputError(f"cannot write {path}: {folder} does not accept new files ({exc.strerror or exc})",
                         source) from None
    return path


def _replace(temporary: Path, target: Path, source: str) -> None:
    """Flush ``temporary`` to disk and rename it over ``target`` (resolved), which must be nothing or a
    regular file; the one place a file of linkcal's is moved into place."""
    with open(temporary, "rb+") as stream:
        os.fsync(stream.fileno())
    _existing_target(target, source)  # nothing but a regular file appeared meanwhile
    os.replace(temporary, target)


def move_into_place(written, path) -> Path:
    """Move the complete file ``written`` (in ``path``'s folder, so on the same file system) to ``path``
    atomically, with :func:`write_bytes_atomic`'s guarantees; return ``path``.

    The file is flushed to disk first; a symbolic link at ``path`` to a regular file stays a link.
    A target that is not a regular file is refused, and a failed move is a one-line
    :class:`InputError`; either way ``path`` is as it was and ``written`` is left where it is.
    """
    path = Path(path)
    try:
        _replace(Path(written), Path(os.path.realpath(path)), str(path))
    except OSError as exc:
        raise InputError(f"cannot move {written} to {path}: {exc.strerror or exc}; any earlier file there is "
                         "unchanged", str(path)) from None
    return path


def write_bytes_atomic(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically, creating its folder if needed; return ``path``.

    A symbolic link to a regular file stays a link (its target is replaced). A
    target that is not a regular file is refused; a failed write (full disk, no
    permission, read-only folder, Ctrl-C) leaves the old file as it was, removes
    the temporary file and raises a one-line :class:`InputError` (or lets the
    KeyboardInterrupt through).
    """
    path = Path(path)
    source = str(path)
    target = Path(os.path.realpath(path))
    temporary = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        old = _existing_target(target, source)
        descriptor = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL,
                             0o666 if old is None else stat.S_IMODE(old.st_mode))
        with open(descriptor, "wb") as stream:
            stream.write(data)
        _replace(temporary, target, source)
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc.strerror or exc}; any earlier file there is unchanged",
                         source) from None
    finally:
        try:
            temporary.unlink(missing_ok=True)
        except OSError:
            pass
    return path


def write_text_atomic(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` with :func:`write_bytes_atomic`."""
    if not isinstance(text, str):
        raise TypeError(f"expected text (str), got {type(text).__name__}")
    return write_bytes_atomic(path, text.encode("utf-8"))


def write_json_atomic(path, data) -> Path:
    """``data`` as indented JSON (no NaN: JSON has none), written atomically."""
    return write_text_atomic(path, json.dumps(data, indent=1, allow_nan=False) + "\n")
