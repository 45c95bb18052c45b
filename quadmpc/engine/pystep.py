"""The compiled step entry: Python's call into a fused engine update without ctypes.

``quadmpc_step`` is a small CPython extension (the template
``codegen/templates/pystep.c``) that writes t and x into an engine's input
buffer, runs its ``qe_update`` and returns a new array of the applied input,
in one C call. The general path — ctypes, memoryview writes and numpy's copy —
cost ~0.6 µs per update more, a quarter of an update at N = 5.

It is built once per Python, numpy, compiler and template, cached by content
hash in the kernels' build directory (a manifest beside it, reused only when
the hash and the file's checksum match; built under a lock into a temporary
name and renamed). Without Python's C headers (e.g. Debian's python3 without
python3-dev) or a working compiler, :func:`load` reports why and the engine
keeps the general path: the same update, only slower to call.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.machinery
import importlib.util
import json
import logging
import sys
import sysconfig
import time
from pathlib import Path

import numpy as np
from filelock import FileLock

from quadmpc.engine.codegen import CODEGEN_FORMAT, CompilerError, Toolchain, compile_library, template_text
from quadmpc.engine.io import atomic_path, atomic_write_text
from quadmpc.engine.native import manifest_ok, sha256_file

log = logging.getLogger("quadmpc.engine.pystep")

#: The extension's module name (its PyInit_ symbol) and template.
MODULE = "quadmpc_step"
TEMPLATE = "pystep.c"


@dataclasses.dataclass(frozen=True)
class StepEntry:
    """The loaded extension, or why there is none.

    Attributes
    ----------
    module : module or None
        ``quadmpc_step`` (``bind``, ``step``), None when it could not be built or loaded.
    reason : str
        "reused", "built" or why the general path is used instead.
    """

    module: object
    reason: str


def _headers() -> tuple:
    """Python's and numpy's include directories, or raises OSError naming the missing header."""
    py_inc = Path(sysconfig.get_paths()["include"])
    if not (py_inc / "Python.h").is_file():
        raise OSError(f"no Python.h in {py_inc} (install the Python development headers, e.g. python3-dev)")
    np_inc = Path(np.get_include())
    if not (np_inc / "numpy" / "arrayobject.h").is_file():
        raise OSError(f"no numpy/arrayobject.h in {np_inc}")
    return py_inc, np_inc


def _digest(source: str, toolchain: Toolchain) -> str:
    h = hashlib.sha256()
    for part in (source, sys.version, sysconfig.get_config_var("EXT_SUFFIX") or "", np.__version__,
                 toolchain.identity, " ".join(toolchain.flags)):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()


def _import(path: Path):
    loader = importlib.machinery.ExtensionFileLoader(MODULE, str(path))
    spec = importlib.util.spec_from_file_location(MODULE, str(path), loader=loader)
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    return module


def load(build_dir: Path | str, toolchain: Toolchain | None = None) -> StepEntry:
    """The ``quadmpc_step`` extension from the cache in ``build_dir``, built there if needed.

    Parameters
    ----------
    build_dir : path
        Cache directory (the kernels' one).
    toolchain : Toolchain, optional
        Compiler and flags, default ``Toolchain()``; Python's and numpy's
        include directories are added.

    Returns
    -------
    StepEntry
        Never raises for a missing header, compiler or a failed build: the
        reason is in ``StepEntry.reason`` (and logged), ``module`` is None.
    """
    t0 = time.perf_counter()
    try:
        py_inc, np_inc = _headers()
        base = toolchain or Toolchain()
        tc = Toolchain(compiler=base.compiler, flags=(*base.flags, "-I", str(py_inc), "-I", str(np_inc)))
        source = template_text(TEMPLATE)
        digest = _digest(source, tc)
    except (OSError, CompilerError, ValueError) as exc:
        log.info("compiled step entry unavailable: %s", exc)
        return StepEntry(None, str(exc))
    build_dir = Path(build_dir)
    stem = f"{MODULE}-{digest[:16]}"
    lib = build_dir / f"{stem}{sysconfig.get_config_var('EXT_SUFFIX') or '.so'}"
    manifest_path = build_dir / f"{stem}.json"

    def cached() -> bool:
        return manifest_ok(manifest_path, lib, digest)[0] is not None

    try:
        build_dir.mkdir(parents=True, exist_ok=True)
        reason = "reused"
        if not cached():
            with FileLock(str(manifest_path.with_suffix(".lock"))):
                if not cached():
                    src = build_dir / "generated" / f"{stem}.c"
                    atomic_write_text(src, source, fsync=False)
                    with atomic_path(lib, fsync=False) as tmp:
                        compile_library(src, tmp, tc)
                        sha = sha256_file(tmp)
                    atomic_write_text(manifest_path, json.dumps({
                        "format": CODEGEN_FORMAT, "name": MODULE, "hash": digest, "library": lib.name, "library_sha256": sha,
                        "python": sys.version, "numpy": np.__version__, "compiler": tc.identity,
                        "flags": list(tc.flags), "built_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                    }, indent=1), fsync=False)
                    reason = "built"
                    log.info("built %s in %.2f s", lib.name, time.perf_counter() - t0)
        return StepEntry(_import(lib), reason)
    except (OSError, CompilerError, ImportError) as exc:
        log.warning("compiled step entry unavailable, using ctypes: %s", exc)
        return StepEntry(None, f"{type(exc).__name__}: {exc}")
