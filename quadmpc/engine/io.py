"""Atomic file writes, staged output folders, and output paths checked before any work.

Every file that quadmpc writes (results, summaries, figures, animations,
generated C, compiled kernels and their manifests) goes through this module so
that an interrupted run (crash, Ctrl-C, full disk) never leaves a half-written
file behind: the data are written to a temporary sibling of the target, flushed
to disk, and then renamed over the target with :func:`os.replace`, which is
atomic on POSIX and Windows when both paths are on the same file system (a
sibling always is). If the writer fails, the temporary file is removed and the
previous version of the target (if any) is left untouched.

A folder of results is built in a hidden sibling (:func:`staged_directory`)
that replaces the target only when complete. :func:`check_output_file` and
:func:`check_output_dir` find an unusable destination (an empty path,
``/proc/x``, a path under a regular file, a read-only folder, a name too long
for the file system once the temporary sibling's prefix and suffix are added)
*before* a long run, by creating and removing a probe file where the output
will go; they leave nothing behind.

An existing character device or FIFO (``/dev/null``, ``/dev/stdout``) is
written in place: it cannot be replaced by a rename, and must not be.
"""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import stat
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Iterator, Union

import numpy as np

__all__ = [
    "OutputPathError",
    "atomic_path",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_output_dir",
    "check_output_file",
    "staged_directory",
    "strict_json",
]

PathLike = Union[str, "os.PathLike[str]"]

# Permission bits a newly created file gets before the umask is applied
# (the same default that open() uses).
_DEFAULT_FILE_MODE = 0o666
# Length of the random part of a tempfile name (tempfile._RandomNameSequence), characters.
_RANDOM_NAME_LENGTH = 8
# Longest name of a file that a folder of results holds, with its temporary sibling's
# prefix and suffix (".improved-python.summary.json.XXXXXXXX.tmp.json"), characters.
_LONGEST_INNER_NAME = 64


def _is_stream(path: Path) -> bool:
    """Whether ``path`` exists as a character device or FIFO (``/dev/null``): written in place, never replaced."""
    try:
        mode = path.stat().st_mode
    except OSError:
        return False
    return stat.S_ISCHR(mode) or stat.S_ISFIFO(mode)


def _temp_name(target: Path, suffix: str) -> str:
    """The longest name ``tempfile`` gives the hidden sibling of ``target`` (prefix ``.<name>.``, then ``suffix``)."""
    return f".{target.name}." + "X" * _RANDOM_NAME_LENGTH + suffix


def current_umask() -> int:
    """Return the process umask without changing it.

    ``os.umask`` can only be read by setting it, which briefly changes
    process-global state (a race with other threads creating files), so read it
    from ``/proc`` where available and fall back to the common default 0o022.
    """
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    return 0o022


def _target_mode(path: Path) -> int:
    """Permission bits for the replacement of ``path``.

    ``tempfile.mkstemp`` creates files with mode 0600; keep the mode of an
    existing target, otherwise use what ``open()`` would have produced.
    """
    try:
        return path.stat().st_mode & 0o7777
    except OSError:
        return _DEFAULT_FILE_MODE & ~current_umask()


def _fsync_file(path: Path) -> None:
    """Flush the file contents at ``path`` to stable storage."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(directory: Path) -> None:
    """Flush a directory entry (the rename) to disk; best effort only."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        # Some file systems (and Windows) do not support fsync on directories.
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path: PathLike, *, fsync: bool = True) -> Iterator[Path]:
    """Yield a temporary sibling path that replaces ``path`` on success.

    The caller writes the complete file to the yielded path (by any means:
    ``numpy.savez``, ``Figure.savefig``, an external writer...). When the
    ``with`` block exits normally the temporary file is renamed over ``path``
    with :func:`os.replace`; when it raises, the temporary file is removed, the
    exception propagates and ``path`` is left as it was.

    Parameters
    ----------
    path : str or os.PathLike
        Destination file. Missing parent directories are created.
    fsync : bool, default True
        Flush the file (and the directory entry after the rename) to disk, so
        the new contents survive a power loss, not only a process crash.

    Yields
    ------
    pathlib.Path
        Temporary file in the same directory as ``path``, already created
        (empty). Its name keeps the extension of ``path`` (``.npz``, ``.png``...)
        because some writers choose the format, or append a suffix, from it.
        ``path`` itself when it is a character device or FIFO (``/dev/null``),
        which is written in place.

    Raises
    ------
    FileNotFoundError
        If the yielded temporary file no longer exists at the end of the block
        (the writer deleted or renamed it).
    """
    target = Path(path)
    if _is_stream(target):
        # /dev/null and the like: write straight into it (a rename would replace the device).
        yield target
        return
    target.parent.mkdir(parents=True, exist_ok=True)
    mode = _target_mode(target)
    # A hidden, unique sibling: same directory => same file system => atomic
    # rename; the random part lets concurrent writers of the same target
    # coexist (the last rename wins, each file is complete).
    fd, tmp_name = tempfile.mkstemp(
        prefix=f".{target.name}.", suffix=f".tmp{target.suffix}", dir=target.parent
    )
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        if not tmp.exists():
            raise FileNotFoundError(
                f"atomic_path: the temporary file {tmp} was removed before it could "
                f"replace {target}"
            )
        os.chmod(tmp, mode)
        if fsync:
            _fsync_file(tmp)
        os.replace(tmp, target)
    except BaseException:
        # BaseException: also clean up on KeyboardInterrupt / SystemExit.
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    if fsync:
        _fsync_dir(target.parent)


def atomic_write_bytes(path: PathLike, data: bytes, *, fsync: bool = True) -> Path:
    """Write ``data`` to ``path`` atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Destination file; parent directories are created.
    data : bytes-like
        Complete new contents.
    fsync : bool, default True
        Flush to stable storage before the rename (see :func:`atomic_path`).

    Returns
    -------
    pathlib.Path
        The destination path.
    """
    target = Path(path)
    with atomic_path(target, fsync=fsync) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)
    return target


def atomic_write_text(
    path: PathLike, text: str, *, encoding: str = "utf-8", fsync: bool = True
) -> Path:
    """Write ``text`` to ``path`` atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Destination file; parent directories are created.
    text : str
        Complete new contents. Newlines are written as given (no platform
        translation), so files are byte-identical across operating systems.
    encoding : str, default "utf-8"
        Text encoding.
    fsync : bool, default True
        Flush to stable storage before the rename (see :func:`atomic_path`).

    Returns
    -------
    pathlib.Path
        The destination path.
    """
    return atomic_write_bytes(path, text.encode(encoding), fsync=fsync)


def strict_json(value: Any) -> Any:
    """``value`` made strict-JSON safe: non-finite floats → None, numpy scalars → Python, keys → str."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): strict_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict_json(v) for v in value]
    return value


# ------------------------------------------------------------------ staged folders
@contextlib.contextmanager
def staged_directory(target: PathLike, *, clean: Sequence[str] = ()) -> Iterator[Path]:
    """Yield a fresh hidden directory that becomes ``target`` when the block succeeds.

    The directory is a sibling of ``target`` (same file system). On success
    it is renamed to ``target`` when that does not exist yet (one atomic
    rename); otherwise its files are moved into ``target`` one by one, each
    with an atomic :func:`os.replace`, so no file is ever half-written. On
    failure it is removed, together with any parent directory this call
    created, and ``target`` is left as it was.

    Parameters
    ----------
    target : str or os.PathLike
        The output folder.
    clean : iterable of str, optional
        Glob patterns (relative to ``target``) of files an earlier run of the
        same command wrote: in an existing ``target`` those that the new run
        does not write are removed when the block succeeds, so the folder
        never mixes two runs. Other files are left alone.

    Raises
    ------
    NotADirectoryError
        If ``target`` exists and is not a directory.
    """
    target = Path(target)
    patterns = tuple(clean)
    if target.exists() and not target.is_dir():
        raise NotADirectoryError(f"{target} exists and is not a directory")
    created = []
    parent = target.parent
    while not parent.exists():
        created.append(parent)
        parent = parent.parent
    target.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent))
    # mkdtemp makes a private (0700) directory; the output gets the usual mode.
    os.chmod(stage, 0o777 & ~current_umask())
    try:
        yield stage
        if not target.exists():
            os.replace(stage, target)
        else:
            written = set()
            for src in sorted(stage.rglob("*")):
                rel = src.relative_to(stage)
                dst = target / rel
                if src.is_dir():
                    dst.mkdir(exist_ok=True)
                else:
                    written.add(rel)
                    dst.parent.mkdir(parents=True, exist_ok=True)
                    os.replace(src, dst)
            for pattern in patterns:
                for old in target.glob(pattern):
                    if old.is_file() and old.relative_to(target) not in written:
                        old.unlink()
            shutil.rmtree(stage, ignore_errors=True)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        for directory in created:  # innermost first
            with contextlib.suppress(OSError):
                directory.rmdir()
        raise


# ------------------------------------------------------------ output path checks
class OutputPathError(ValueError):
    """An output path that cannot be written; the message says why in one line."""


def _nearest_existing(path: Path) -> Path:
    """``path`` itself or its closest ancestor that exists."""
    for candidate in (path, *path.parents):
        if os.path.lexists(candidate):
            return candidate
    return Path(".")


def _probe_directory(directory: Path, target: Path) -> None:
    """Create and remove a file in ``directory``, else :class:`OutputPathError`."""
    if not directory.is_dir():
        raise OutputPathError(f"cannot write {target}: {directory} is not a directory")
    try:
        fd, name = tempfile.mkstemp(prefix=".quadmpc-probe-", dir=directory)
    except OSError as exc:
        raise OutputPathError(f"cannot write {target}: {exc.strerror or exc} ({directory})") from None
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(name)


def _limit(directory: Path, name: str, default: int) -> int:
    """``os.pathconf(directory, name)``, else ``default`` (no such limit, or not POSIX)."""
    try:
        value = os.pathconf(directory, name)
    except (AttributeError, ValueError, OSError):
        return default
    return value if value is not None and value > 0 else default


def _check_path(raw: PathLike, target: Path, last_name: str, inner: int) -> None:
    """OutputPathError for an empty ``raw`` path or a name too long for the file system.

    ``last_name`` is the longest name the writer gives the last component (its
    temporary sibling, made whether the target exists or not); ``inner`` the
    length of the longest path it writes below it.
    """
    if os.fspath(raw) == "":
        raise OutputPathError("the path is empty (for the current folder give .)")
    existing = _nearest_existing(target)
    folder = existing if existing.is_dir() else existing.parent
    name_max = _limit(folder, "PC_NAME_MAX", 255)
    missing = []
    for candidate in target.parents:  # the parents the writer would create
        if os.path.lexists(candidate):
            break
        missing.append(candidate.name)
    overhead = len(os.fsencode(last_name)) - len(os.fsencode(target.name))
    for part, room in [(p, name_max) for p in reversed(missing)] + [(target.name, name_max - overhead)]:
        size = len(os.fsencode(part))
        if size > room:
            spare = "" if room == name_max else f" ({name_max} less {overhead} for the temporary copy's prefix and suffix)"
            raise OutputPathError(f"cannot write {_short(target)}: the name {_short(Path(part))} is {size} bytes "
                                  f"long, at most {room} fit here{spare}")
    path_max = _limit(folder, "PC_PATH_MAX", 4096)
    length = len(os.fsencode(os.path.abspath(target))) + overhead + inner
    if length >= path_max:
        raise OutputPathError(f"cannot write {_short(target)}: the path is too long ({length} bytes with what is "
                              f"written there, the limit is {path_max})")


def _short(path: Path, keep: int = 60) -> str:
    """``path`` for a one-line message: the first and last characters of a long one."""
    text = str(path)
    return text if len(text) <= keep else f"{text[:keep // 2]}...{text[-keep // 2:]}"


def check_output_file(path: PathLike) -> Path:
    """Check, before any work, that a file can be written at ``path``.

    The path need not exist; its missing parents would be created by the
    writer. An existing character device or FIFO (``/dev/null``) is accepted
    when writable. Nothing is left behind.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    pathlib.Path

    Raises
    ------
    OutputPathError
        ``path`` is empty or a directory, a parent is not a directory, a name
        is too long for the file system, or the nearest existing folder cannot
        hold a new file (read-only, ``/proc``...).
    """
    target = Path(path)
    if os.fspath(path) != "" and _is_stream(target):
        if not os.access(target, os.W_OK):
            raise OutputPathError(f"cannot write {target}: permission denied")
        return target
    _check_path(path, target, _temp_name(target, ".tmp" + target.suffix), 0)
    if target.is_dir():
        raise OutputPathError(f"{target} is a directory")
    if os.path.lexists(target) and not target.is_file():
        raise OutputPathError(f"{target} exists and is not a regular file")
    _probe_directory(_nearest_existing(target.parent), target)
    return target


def check_output_dir(path: PathLike) -> Path:
    """Check, before any work, that an output folder can be created or written at ``path``.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    OutputPathError
        ``path`` is empty, ``path`` (or a parent) exists and is not a
        directory, a name is too long for the file system (with the staged
        folder's prefix and suffix), or the folder (or its nearest existing
        parent) cannot hold a new file.
    """
    target = Path(path)
    _check_path(path, target, _temp_name(target, ".tmp"), 1 + _LONGEST_INNER_NAME)
    if os.path.lexists(target) and not target.is_dir():
        raise OutputPathError(f"{target} exists and is not a directory")
    _probe_directory(_nearest_existing(target), target)
    return target
