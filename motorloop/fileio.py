"""Output files: checked before the work, then written atomically.

:func:`check_output_file` and :func:`check_output_folder` are the one place that decides
whether an output path can be written. Every command that writes calls them *before*
anything long or physical runs, so a typo in ``-o`` never costs a whole experiment.
The check creates nothing: it finds the nearest existing folder on the way to the
path and probes it with a temporary file that it removes at once.

Writes go to a temporary name in the same folder, are fsynced, then renamed, so a
reader never sees a half-written file, even if the process dies mid-write. An OS error
on a user's path becomes an :class:`~motorloop.errors.OutputPathError` (exit 2).
"""

from __future__ import annotations

import contextlib
import functools
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from motorloop.errors import OutputPathError

__all__ = [
    "check_output_file",
    "check_output_folder",
    "atomic_path",
    "write_bytes_atomic",
    "write_text_atomic",
]


def check_output_file(path: str | os.PathLike[str], *, flag: str = "-o") -> Path:
    """Return ``path`` if a file can be written there, else raise naming the fix.

    Raises
    ------
    OutputPathError
        If ``path`` is a folder, lies under a regular file, or its folder is not writable.

    Examples
    --------
    >>> import tempfile
    >>> check_output_file(tempfile.gettempdir())  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    motorloop.errors.OutputPathError: -o ...: is a folder; give a file name inside it, ...
    """
    target = Path(path)
    if str(path) == "" or target.is_dir():
        raise OutputPathError(
            f"{flag} {str(path) or repr('')}: is a folder; give a file name inside it, "
            f"e.g. {target / 'out'}"
        )
    _check_folder_on_the_way(target.parent, flag, target)
    return target


def check_output_folder(path: str | os.PathLike[str], *, flag: str = "--out") -> Path:
    """Return ``path`` if a folder can be created or written there, else raise.

    Raises
    ------
    OutputPathError
        If ``path`` is a regular file, lies under one, or cannot be written.
    """
    target = Path(path)
    if target.exists() and not target.is_dir():
        raise OutputPathError(
            f"{flag} {target}: is a file, not a folder; give a folder name (it is created)"
        )
    _check_folder_on_the_way(target, flag, target)
    return target


def _check_folder_on_the_way(folder: Path, flag: str, target: Path) -> None:
    existing = folder
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise OutputPathError(
            f"{flag} {target}: {existing} is a file, not a folder; choose another path"
        )
    try:
        fd, probe = tempfile.mkstemp(prefix=".motorloop-probe.", dir=existing)
    except OSError as err:
        raise OutputPathError(
            f"{flag} {target}: cannot write in {existing} ({_reason(err)}); "
            "choose a folder you can write to"
        ) from err
    os.close(fd)
    os.unlink(probe)


def _reason(err: OSError) -> str:
    return (err.strerror or type(err).__name__).lower()


def read_user_text(path: str | os.PathLike[str], *, what: str = "file") -> str:
    """Return a user's UTF-8 text file, or raise one line naming the file and the problem.

    Raises
    ------
    DataError
        ``<path>: no such <what>; check the path``, or ``<path>: cannot read the <what>
        (<reason>)``, the reason the system's or "not UTF-8 text".
    """
    from motorloop.errors import DataError

    target = Path(path)
    try:
        return target.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise DataError(f"{target}: no such {what}; check the path") from None
    except OSError as err:
        raise DataError(f"{target}: cannot read the {what} ({_reason(err)})") from err
    except UnicodeDecodeError as err:
        raise DataError(f"{target}: cannot read the {what} (not UTF-8 text)") from err


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically and return the path.

    The parent folder is created if needed.

    Raises
    ------
    OutputPathError
        If the OS refuses the path (a folder there, a file on the way, no permission).
    """
    target = Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as err:
        check_output_file(target, flag="output")
        raise OutputPathError(f"cannot write {target} ({_reason(err)})") from err
    try:
        # mkstemp creates 0600; give the file the mode a plain open() would.
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, target)
    except IsADirectoryError as err:
        Path(tmp).unlink(missing_ok=True)
        raise OutputPathError(f"cannot write {target}: it is a folder") from err
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


@functools.cache
def _umask() -> int:
    # Read once: os.umask can only be read by setting it, which is not thread-safe.
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text_atomic(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` as UTF-8 to ``path`` atomically and return the path."""
    return write_bytes_atomic(path, text.encode("utf-8"))


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it replaces ``path`` atomically.

    For writers that stream to a file name (e.g. a Parquet writer) rather than bytes in
    memory. On an exception the temporary file is removed and ``path`` is untouched.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        with open(tmp, "rb") as handle:
            os.fsync(handle.fileno())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
