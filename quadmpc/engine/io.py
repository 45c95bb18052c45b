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
:func:`check_output_dir` find an unusable destination (``/proc/x``, a path
under a regular file, a read-only folder) *before* a long run, by creating and
removing a probe file where the output will go; they leave nothing behind.
"""

from __future__ import annotations

import contextlib
import math
import os
import shutil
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

    Raises
    ------
    FileNotFoundError
        If the yielded temporary file no longer exists at the end of the block
        (the writer deleted or renamed it).
    """
    target = Path(path)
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


def check_output_file(path: PathLike) -> Path:
    """Check, before any work, that a file can be written at ``path``.

    The path need not exist; its missing parents would be created by the
    writer. Nothing is left behind.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    pathlib.Path

    Raises
    ------
    OutputPathError
        ``path`` is a directory, a parent is not a directory, or the nearest
        existing folder cannot hold a new file (read-only, ``/proc``...).
    """
    target = Path(path)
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
        ``path`` (or a parent) exists and is not a directory, or the folder
        (or its nearest existing parent) cannot hold a new file.
    """
    target = Path(path)
    if os.path.lexists(target) and not target.is_dir():
        raise OutputPathError(f"{target} exists and is not a directory")
    _probe_directory(_nearest_existing(target), target)
    return target
