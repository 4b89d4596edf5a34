"""Crash-safe file writes: whole files by atomic rename, JSONL records by single appends.

A process killed outright (SIGKILL, out of memory, power loss) between creating a
temporary file and renaming it leaves that temporary file behind, and nothing else: the
target keeps its old content or has its new one. Temporary files are always named
`.<target name>.<random>.tmp` in the target's folder (`is_temp_file` tells them); no
stratcli command reads them, no `*.json` / `*.jsonl` / `*.xml` pattern matches them, and
they may be deleted whenever no stratcli process is writing to that folder. They are not
removed automatically: benchmark workers write the same model file at the same time, and one
must not delete another's temporary file before its rename.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

from stratcli.errors import StratError

__all__ = [
    "atomic_write_text",
    "atomic_write_bytes",
    "append_line_atomic",
    "check_writable",
    "is_temp_file",
]

_TEMP_PREFIX = "."
_TEMP_SUFFIX = ".tmp"

# mkstemp creates files with mode 0600; a written file should get the usual mode instead.
# The umask can only be read by setting it, so read it once, at import.
_UMASK = os.umask(0)
os.umask(_UMASK)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write `data` to `path` so that readers see either the old file or the new one.

    The bytes go to a temporary file in the target's directory, are flushed and fsynced,
    and the temporary file is renamed onto the target (`os.replace`, atomic on POSIX).
    Parent directories are created. On any failure the temporary file is removed and the
    target is left as it was; only a kill that runs no cleanup leaves the temporary file
    (`.<name>.<random>.tmp`, see `is_temp_file`).

    Args:
        path: The file to write.
        data: Its complete new content.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(
        prefix=f"{_TEMP_PREFIX}{target.name}.", suffix=_TEMP_SUFFIX, dir=target.parent
    )
    try:
        with os.fdopen(fd, "wb") as f:
            os.fchmod(f.fileno(), 0o666 & ~_UMASK)
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp_name, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp_name)
        raise
    _fsync_dir(target.parent)


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write `text` (UTF-8, newlines as given) to `path` atomically; see `atomic_write_bytes`.

    Args:
        path: The file to write.
        text: Its complete new content.
    """
    atomic_write_bytes(path, text.encode("utf-8"))


def append_line_atomic(path: str | os.PathLike[str], line: str) -> None:
    """Append one line (a JSONL record) to `path` with a single `write` on an O_APPEND fd.

    One `write` of the whole line means a process killed mid-way leaves either the full
    line or none of it, and concurrent appenders never interleave inside a line. A newline
    is added when `line` does not end with one; the file and its parents are created.

    Args:
        path: The file to append to.
        line: One record, without inner newlines.

    Raises:
        ValueError: `line` contains a newline before its end.
        OSError: The write was short (e.g. the disk is full).
    """
    body = line[:-1] if line.endswith("\n") else line
    if "\n" in body:
        raise ValueError("append_line_atomic: the line contains a newline before its end")
    data = (body + "\n").encode("utf-8")
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(target, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
    try:
        written = os.write(fd, data)
        if written != len(data):
            raise OSError(f"short append to {target}: wrote {written} of {len(data)} bytes")
        os.fsync(fd)
    finally:
        os.close(fd)


def is_temp_file(path: str | os.PathLike[str]) -> bool:
    """True for the name of a temporary file of `atomic_write_bytes` (`.<name>.<random>.tmp`).

    Such a file is left only by a writer killed before its rename; it is never a result.

    Args:
        path: A file path; only its name is looked at.
    """
    name = Path(path).name
    return (
        name.startswith(_TEMP_PREFIX)
        and name.endswith(_TEMP_SUFFIX)
        and len(name) > len(_TEMP_PREFIX) + len(_TEMP_SUFFIX) + 1
    )


def check_writable(
    path: str | os.PathLike[str], *, folder: bool = False, what: str = "file"
) -> None:
    """Refuse, before any work is done, a path that cannot be written or made a folder.

    Nothing is created: the path must not be a folder (a file) or a file (a folder), and
    the nearest part of it that exists must be a folder this process may write in, so that
    the missing folders can be made.

    Args:
        path: The file to be written, or the folder to be made.
        folder: `path` names a folder rather than a file.
        what: What the path is, for the message ("plan file", "results folder").

    Raises:
        StratError: Naming the path and what stands in the way.
    """
    target = Path(path)
    if os.path.lexists(target):
        if folder and not target.is_dir():
            raise StratError(f"the {what} {target} exists and is not a folder; name a folder")
        if not folder and target.is_dir():
            raise StratError(
                f"the {what} {target} is a folder; name a file, e.g. {target / 'plan.json'}"
            )
    existing = target if folder else target.parent
    while not os.path.lexists(existing) and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise StratError(f"cannot write the {what} {target}: {existing} is a file, not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise StratError(f"cannot write the {what} {target}: no permission to write in {existing}")


def _fsync_dir(directory: Path) -> None:
    """Make a rename in `directory` durable; a no-op where directories cannot be fsynced."""
    with contextlib.suppress(OSError):
        fd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
