"""Compile, cache, load and call native kernels.

``build(spec)`` is the only entry point that compiles. It looks up a manifest
named by the spec's content hash; the cached library is reused only when the
manifest's hash matches *and* the library file's own SHA-256 matches the one
recorded at build time (so a truncated or corrupted file is rebuilt, never
loaded). Every file is written under a temporary name and renamed into place
(:mod:`quadmpc.engine.io`), and a build holds a file lock named after the content
hash (``<build_dir>/<name>-<hash>.lock``): a second process asking for the
same kernel at the same time waits for the first and then reuses its library
instead of compiling it again.
"""

from __future__ import annotations

import ctypes
import dataclasses
import hashlib
import json
import logging
import os
import time
from pathlib import Path

import casadi as ca
import numpy as np
from filelock import FileLock

from quadmpc.engine.codegen import (
    CODEGEN_FORMAT,
    KernelSpec,
    Toolchain,
    compile_library,
    content_hash,
    generate_source,
    generate_sources,
)
from quadmpc.engine.io import atomic_path, atomic_write_text

log = logging.getLogger("quadmpc.engine.native")


def _checkout_root() -> Path | None:
    """The source checkout holding this package, if it is one (editable install or ``PYTHONPATH``)."""
    root = Path(__file__).resolve().parents[2]
    if (root / "pyproject.toml").is_file() and (root / "codegen" / "templates").is_dir():
        return root
    return None


def default_build_dir() -> Path:
    """Where compiled libraries go.

    ``$QUADMPC_BUILD_DIR`` if set, else ``<checkout>/build`` for a source
    checkout, else ``~/.cache/quadmpc/build``.
    """
    env = os.environ.get("QUADMPC_BUILD_DIR")
    if env:
        return Path(env).expanduser()
    root = _checkout_root()
    if root is not None:
        return root / "build"
    return Path.home() / ".cache" / "quadmpc" / "build"


def default_source_dir(build_dir: Path) -> Path:
    """Where generated C goes.

    ``<checkout>/codegen/generated`` (ignored by git) for the checkout's own
    ``build/``, beside the templates it is generated from; for any other
    build directory ``<build_dir>/generated``, so separate caches never share a
    source folder.
    """
    root = _checkout_root()
    if root is not None and Path(build_dir).resolve() == (root / "build").resolve():
        return root / "codegen" / "generated"
    return Path(build_dir) / "generated"


def sha256_file(path: Path) -> str:
    """SHA-256 of a file's bytes (hex), read in 1 MiB chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


@dataclasses.dataclass(frozen=True)
class FunctionInfo:
    """Dense sizes of one exported CasADi function (as recorded in the manifest)."""

    name: str
    in_shapes: tuple
    out_shapes: tuple
    sz_arg: int
    sz_res: int
    sz_iw: int
    sz_w: int

    @classmethod
    def of(cls, f: ca.Function) -> "FunctionInfo":
        return cls(
            name=f.name(),
            in_shapes=tuple(tuple(f.size_in(i)) for i in range(f.n_in())),
            out_shapes=tuple(tuple(f.size_out(i)) for i in range(f.n_out())),
            sz_arg=int(f.sz_arg()),
            sz_res=int(f.sz_res()),
            sz_iw=int(f.sz_iw()),
            sz_w=int(f.sz_w()),
        )

    def to_json(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, d: dict) -> "FunctionInfo":
        return cls(
            name=d["name"],
            in_shapes=tuple(tuple(s) for s in d["in_shapes"]),
            out_shapes=tuple(tuple(s) for s in d["out_shapes"]),
            sz_arg=int(d["sz_arg"]),
            sz_res=int(d["sz_res"]),
            sz_iw=int(d["sz_iw"]),
            sz_w=int(d["sz_w"]),
        )


@dataclasses.dataclass(frozen=True)
class BuildReport:
    """What :func:`build` did: ``"reused"`` or ``"built"``, and how long it took (s)."""

    action: str
    seconds: float
    reason: str


class NativeFunction:
    """A compiled CasADi function with preallocated buffers.

    Calling it copies the inputs into its own buffers, runs the C code and
    returns its output buffers (views that the next call overwrites; copy
    them to keep them). Nothing is allocated per call except the returned
    tuple. For zero-copy use write into ``inputs[i]`` and call :meth:`call`.

    Attributes
    ----------
    inputs : list of numpy.ndarray
        One float64 buffer per input, shaped like the CasADi input
        (column vectors flattened to 1-D).
    outputs : list of numpy.ndarray
        One float64 buffer per output, same convention.
    """

    def __init__(self, lib: ctypes.CDLL, info: FunctionInfo):
        self.info = info
        self.name = info.name
        self._cfun = getattr(lib, info.name + "_qm")
        self._cfun.restype = ctypes.c_int
        self._cfun.argtypes = [ctypes.c_void_p]
        self.inputs = [self._buffer(s) for s in info.in_shapes]
        self.outputs = [self._buffer(s) for s in info.out_shapes]
        arg = np.zeros(max(info.sz_arg, 1), dtype=np.uintp)
        res = np.zeros(max(info.sz_res, 1), dtype=np.uintp)
        for i, b in enumerate(self.inputs):
            arg[i] = b.ctypes.data
        for i, b in enumerate(self.outputs):
            res[i] = b.ctypes.data
        self._iw = np.zeros(max(info.sz_iw, 1), dtype=np.int64)
        self._w = np.zeros(max(info.sz_w, 1), dtype=np.float64)
        self._arg, self._res = arg, res
        # The (arg, res, iw, w) block read by the one-argument entry point.
        self._ctx = np.array([arg.ctypes.data, res.ctypes.data, self._iw.ctypes.data, self._w.ctypes.data], dtype=np.uintp)
        self._ctxp = int(self._ctx.ctypes.data)
        self._outs = tuple(self.outputs)

    @staticmethod
    def _buffer(shape) -> np.ndarray:
        rows, cols = shape
        if cols == 1:
            return np.zeros(rows, dtype=np.float64)
        # CasADi stores dense matrices column-major.
        return np.zeros((rows, cols), dtype=np.float64, order="F")

    def call(self) -> None:
        """Run on the current contents of :attr:`inputs`, filling :attr:`outputs`."""
        if self._cfun(self._ctxp):
            raise RuntimeError(f"native function {self.name!r} reported failure")

    def __call__(self, *args):
        """Evaluate with ``args`` (one array-like per input).

        Returns
        -------
        tuple of numpy.ndarray
            The output buffers (overwritten by the next call).
        """
        ins = self.inputs
        if len(args) != len(ins):
            raise ValueError(f"{self.name} takes {len(ins)} inputs, got {len(args)}")
        for buf, a in zip(ins, args):
            buf[...] = a
        if self._cfun(self._ctxp):
            raise RuntimeError(f"native function {self.name!r} reported failure")
        return self._outs


class NativeLibrary:
    """A loaded kernel library.

    Attributes
    ----------
    path : pathlib.Path
        The shared library.
    manifest : dict
        Its manifest (hash, toolchain, CasADi version, function sizes).
    report : BuildReport
        Whether it was reused or built.
    raw : ctypes.CDLL
        The library itself, for hand-written template entry points.
    """

    def __init__(self, path: Path, manifest: dict, report: BuildReport):
        self.path = Path(path)
        self.manifest = manifest
        self.report = report
        self.raw = ctypes.CDLL(str(self.path))
        self._infos = {d["name"]: FunctionInfo.from_json(d) for d in manifest["functions"]}

    def function(self, name: str) -> NativeFunction:
        """A callable with its own buffers for the exported function ``name``."""
        if name not in self._infos:
            raise ValueError(f"library {self.path.name} has no function {name!r}; it has {sorted(self._infos)}")
        return NativeFunction(self.raw, self._infos[name])

    def function_names(self) -> tuple:
        return tuple(self._infos)

    def symbol(self, name: str):
        """A raw ctypes function exported by a template (set argtypes yourself)."""
        return getattr(self.raw, name)


def _paths(spec: KernelSpec, digest: str, build_dir: Path):
    stem = f"{spec.name}-{digest[:16]}"
    return build_dir / f"{stem}.json", build_dir / f"lib{stem}.so"


def manifest_ok(manifest_path: Path, lib_path: Path, digest: str) -> tuple:
    """(manifest, reason): the manifest when the cache entry holds ``digest`` and the library's checksum
    matches, else (None, why not)."""
    if not manifest_path.is_file():
        return None, "no manifest"
    try:
        manifest = json.loads(manifest_path.read_text())
    except (OSError, ValueError):
        return None, "unreadable manifest"
    if manifest.get("format") != CODEGEN_FORMAT or manifest.get("hash") != digest:
        return None, "manifest hash differs"
    if not lib_path.is_file():
        return None, "library file missing"
    if sha256_file(lib_path) != manifest.get("library_sha256"):
        return None, "library file corrupted (checksum mismatch)"
    return manifest, "cache hit"


def build(
    spec: KernelSpec,
    build_dir: Path | str | None = None,
    toolchain: Toolchain | None = None,
    source_dir: Path | str | None = None,
) -> NativeLibrary:
    """Return the compiled library of ``spec``, building it only when needed.

    Parameters
    ----------
    spec : KernelSpec
        The description.
    build_dir : path, optional
        Cache directory, default :func:`default_build_dir`.
    toolchain : Toolchain, optional
        Compiler and flags, default ``Toolchain()``.
    source_dir : path, optional
        Where the generated C goes, default :func:`default_source_dir`.

    Returns
    -------
    NativeLibrary

    Raises
    ------
    quadmpc.engine.codegen.CompilerError
        If the compiler is missing or fails (its message is included).
    """
    t_start = time.perf_counter()
    toolchain = toolchain or Toolchain()
    build_dir = Path(build_dir) if build_dir is not None else default_build_dir()
    build_dir.mkdir(parents=True, exist_ok=True)
    digest = content_hash(spec, toolchain)
    manifest_path, lib_path = _paths(spec, digest, build_dir)
    manifest, reason = manifest_ok(manifest_path, lib_path, digest)
    if manifest is not None:
        return NativeLibrary(lib_path, manifest, BuildReport("reused", time.perf_counter() - t_start, reason))
    # One builder per content hash: a second process waits here, then finds
    # the first one's library in the cache.
    with FileLock(str(manifest_path.with_suffix(".lock"))):
        manifest, reason = manifest_ok(manifest_path, lib_path, digest)
        if manifest is not None:
            report = BuildReport("reused", time.perf_counter() - t_start, "built by another process meanwhile")
            return NativeLibrary(lib_path, manifest, report)
        return _build_locked(spec, toolchain, digest, manifest_path, lib_path, source_dir, build_dir, reason,
                             t_start)


def _build_locked(spec: KernelSpec, toolchain: Toolchain, digest: str, manifest_path: Path, lib_path: Path,
                  source_dir: Path | str | None, build_dir: Path, reason: str, t_start: float) -> NativeLibrary:
    """Generate, compile and record ``spec`` (the caller holds the build lock)."""
    log.info("building native kernel %s (%s)", spec.name, reason)
    src_dir = Path(source_dir) if source_dir is not None else default_source_dir(build_dir)
    sources = generate_sources(spec, src_dir / f"{spec.name}-{digest[:16]}.c")
    source = sources[0]
    # The library and then its manifest (the commit point of the cache
    # entry) are each written under a temporary name and renamed into place.
    with atomic_path(lib_path, fsync=False) as tmp_lib:
        compile_library(source if len(sources) == 1 else sources, tmp_lib, toolchain)
        lib_sha = sha256_file(tmp_lib)
    manifest = {
        "format": CODEGEN_FORMAT,
        "name": spec.name,
        "hash": digest,
        "library": lib_path.name,
        "library_sha256": lib_sha,
        "source": str(source),
        "sources": [str(p) for p in sources],
        "casadi_version": ca.__version__,
        "compiler": toolchain.identity,
        "flags": list(toolchain.flags),
        "templates": list(spec.templates),
        "defines": [list(d) for d in spec.defines],
        "functions": [FunctionInfo.of(f).to_json() for f in spec.functions],
        "built_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    atomic_write_text(manifest_path, json.dumps(manifest, indent=1), fsync=False)
    report = BuildReport("built", time.perf_counter() - t_start, reason)
    log.info("built %s in %.2f s", lib_path.name, report.seconds)
    return NativeLibrary(lib_path, manifest, report)
