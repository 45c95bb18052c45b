"""Atomic file writes.

Every file that quadmpc writes (results, summaries, figures, animations) goes
through this module so that an interrupted run (crash, Ctrl-C, full disk) never
leaves a half-written file behind: the data are written to a temporary sibling
of the target, flushed to disk, and then renamed over the target with
:func:`os.replace`, which is atomic on POSIX and Windows when both paths are on
the same file system (a sibling always is).

If the writer fails, the temporary file is removed and the previous version of
the target (if any) is left untouched.
"""

from __future__ import annotations

import contextlib
import math
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Iterator, Union

import numpy as np

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_write_text"]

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
