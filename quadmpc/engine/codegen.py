"""CasADi → C: kernel descriptions, toolchain identity, content hashes, C sources.

A :class:`KernelSpec` is a *description*: a name, the CasADi Functions to
export and the hand-written C templates to append. Nothing here compiles; the
native build (:mod:`quadmpc.engine.native`) turns a spec into a shared library and
reuses a cached one only when :func:`content_hash` matches.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import functools
import hashlib
import importlib.resources
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

from quadmpc.engine.io import atomic_write_text

# Bumped whenever the layout of generated sources or manifests changes, so that
# caches written by an older quadmpc are never mistaken for current ones.
CODEGEN_FORMAT = "quadmpc-codegen-4"

_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


class CompilerError(RuntimeError):
    """The C compiler is missing or rejected the generated code."""


def densify(function: ca.Function) -> ca.Function:
    """Return ``function`` with every input and output stored densely.

    The native loader exchanges plain column-major arrays, so structural
    zeros (e.g. of a Jacobian) are materialised once here instead of being
    scattered at every call.

    Parameters
    ----------
    function : casadi.Function
        Any SX- or MX-based function.

    Returns
    -------
    casadi.Function
        Same name and values, dense inputs and outputs.
    """
    dense_in = all(function.sparsity_in(i).is_dense() for i in range(function.n_in()))
    dense_out = all(function.sparsity_out(i).is_dense() for i in range(function.n_out()))
    if dense_in and dense_out:
        return function
    if function.is_a("SXFunction"):
        sym = [ca.SX.sym(function.name_in(i), function.size_in(i)) for i in range(function.n_in())]
    else:
        sym = [ca.MX.sym(function.name_in(i), function.size_in(i)) for i in range(function.n_in())]
    out = function.call(sym)
    return ca.Function(
        function.name(),
        sym,
        [ca.densify(o) for o in out],
        function.name_in(),
        function.name_out(),
    )


@dataclasses.dataclass(frozen=True, eq=False)
class KernelSpec:
    """Description of one shared library.

    Parameters
    ----------
    name : str
        Library name, a C identifier (used in file names).
    functions : tuple of casadi.Function
        Functions exported under their own names; inputs and outputs are
        densified.
    templates : tuple of str
        File names of hand-written C sources in ``codegen/templates`` appended
        after the generated code (same translation unit, so they can call the
        generated functions directly and the compiler can inline them).
    defines : tuple of (str, str)
        C macros defined before the templates, e.g. ``("QM_NU", "30")``.
    strict : tuple of str
        Names of functions whose every argument and result pointer the
        callers always give (never null): their generated C reads and writes
        them without CasADi's null-pointer tests (the same operations, fewer
        branches). Default none.
    split : tuple of str
        Names of functions that the native build generates into a second
        translation unit, compiled at the same time as the first (on a
        second core) and linked with it: the templates call them without
        inlining them. Default none (one translation unit). :func:`generate_source`
        always writes the whole kernel as one translation unit.
    headers : tuple of (str, str)
        Generated headers the templates include: (file name, text) pairs,
        written beside every generated source (and covered by the content
        hash). Default none.
    """

    name: str
    functions: tuple
    templates: tuple = ()
    defines: tuple = ()
    strict: tuple = ()
    split: tuple = ()
    headers: tuple = ()

    def __post_init__(self):
        if not isinstance(self.name, str) or not _IDENT.match(self.name):
            raise ValueError(f"KernelSpec.name must be a C identifier, got {self.name!r}")
        funcs = tuple(self.functions)
        if not funcs:
            raise ValueError("KernelSpec.functions must hold at least one casadi.Function")
        names = set()
        for f in funcs:
            if not isinstance(f, ca.Function):
                raise ValueError(f"KernelSpec.functions must be casadi.Function, got {type(f).__name__}")
            if not _IDENT.match(f.name()):
                raise ValueError(f"function name {f.name()!r} is not a C identifier")
            if f.name() in names:
                raise ValueError(f"function name {f.name()!r} appears twice in KernelSpec {self.name!r}")
            names.add(f.name())
        object.__setattr__(self, "functions", tuple(densify(f) for f in funcs))
        object.__setattr__(self, "templates", tuple(self.templates))
        defines = tuple((str(k), str(v)) for k, v in self.defines)
        for key, _ in defines:
            if not _IDENT.match(key):
                raise ValueError(f"KernelSpec.defines key {key!r} is not a C identifier")
        object.__setattr__(self, "defines", defines)
        strict = tuple(str(n) for n in self.strict)
        unknown = sorted(set(strict) - names)
        if unknown:
            raise ValueError(f"KernelSpec.strict names functions the spec does not hold: {unknown}")
        object.__setattr__(self, "strict", strict)
        split = tuple(str(n) for n in self.split)
        unknown = sorted(set(split) - names)
        if unknown:
            raise ValueError(f"KernelSpec.split names functions the spec does not hold: {unknown}")
        if len(split) == len(funcs):
            raise ValueError("KernelSpec.split must leave at least one function in the first translation unit")
        object.__setattr__(self, "split", split)
        headers = tuple((str(n), str(text)) for n, text in self.headers)
        for n, _ in headers:
            if not re.match(r"^[A-Za-z_][A-Za-z0-9_]*\.h$", n):
                raise ValueError(f"KernelSpec.headers name {n!r} is not a plain header file name")
        object.__setattr__(self, "headers", headers)
        for t in self.templates:
            template_text(t)  # fail at description time on a missing template

    def function_names(self) -> tuple:
        """Names of the exported CasADi functions."""
        return tuple(f.name() for f in self.functions)


def checkout_templates() -> Path:
    """``codegen/templates`` of the source checkout holding this package (may not exist)."""
    return Path(__file__).resolve().parents[2] / "codegen" / "templates"


def template_text(name: str) -> str:
    """Text of a C template from ``codegen/templates`` (shipped as the package ``quadmpc.templates``).

    An install or an editable install maps ``quadmpc.templates`` onto that
    folder and :mod:`importlib.resources` finds it; a checkout used on
    ``PYTHONPATH`` without installing has no such package, so the checkout's
    own folder is read instead: the same text either way.

    Raises
    ------
    ValueError
        If no template of that name exists.
    """
    folders = [checkout_templates()]
    try:
        folders.insert(0, importlib.resources.files("quadmpc.templates"))
    except ModuleNotFoundError:
        pass
    for folder in folders:
        try:
            return folder.joinpath(name).read_text()
        except (FileNotFoundError, IsADirectoryError, NotADirectoryError):
            continue
    raise ValueError(f"C template {name!r} not found in codegen/templates")


# -Bsymbolic binds the library's calls to its own functions: without it an
# exported name that an already-loaded library also defines (glibc exports
# e.g. `advance`) would be interposed and silently called instead.
# -fno-semantic-interposition tells the compiler the same (the library's own
# definitions are the ones called), so it may inline an exported function into
# its callers (the engine's loops call the generated per-stage functions).
DEFAULT_FLAGS = ("-O3", "-fPIC", "-fno-semantic-interposition", "-shared", "-Wl,-Bsymbolic")


@dataclasses.dataclass(frozen=True)
class Toolchain:
    """The C compiler and flags used for native kernels.

    Parameters
    ----------
    compiler : str
        Compiler command; default ``$CC`` if set, else ``cc``. Must be found
        on ``PATH`` (checked when the library is built, not here).
    flags : tuple of str
        Compiler flags, default ``("-O3", "-fPIC", "-fno-semantic-interposition", "-shared", "-Wl,-Bsymbolic")``; must contain
        ``-shared`` (the output is a shared library).
    """

    compiler: str = dataclasses.field(default_factory=lambda: os.environ.get("CC", "cc") or "cc")
    flags: tuple = DEFAULT_FLAGS

    def __post_init__(self):
        if not isinstance(self.compiler, str) or not self.compiler.strip():
            raise ValueError("Toolchain.compiler must be a non-empty command name")
        flags = tuple(str(f) for f in self.flags)
        if "-shared" not in flags:
            raise ValueError("Toolchain.flags must include '-shared' (the output is a shared library)")
        object.__setattr__(self, "flags", flags)

    def resolve(self) -> str:
        """Absolute path of the compiler.

        Raises
        ------
        CompilerError
            If the compiler is not on ``PATH``.
        """
        path = shutil.which(self.compiler)
        if path is None:
            raise CompilerError(
                f"C compiler {self.compiler!r} not found on PATH (set CC or install gcc); "
                "quadmpc needs it to build its native kernels"
            )
        return path

    @functools.cached_property
    def identity(self) -> str:
        """Compiler path and first line of ``--version``: part of every content hash."""
        path = self.resolve()
        try:
            out = subprocess.run([path, "--version"], check=True, capture_output=True, text=True)
        except (OSError, subprocess.CalledProcessError) as exc:
            raise CompilerError(f"C compiler {self.compiler!r} ({path}) failed on --version: {exc}") from exc
        first = out.stdout.strip().splitlines()[0] if out.stdout.strip() else ""
        return f"{path}|{first}"


def content_hash(spec: KernelSpec, toolchain: Toolchain) -> str:
    """SHA-256 identifying everything that determines the compiled library.

    Covers the function definitions (CasADi serialisation), the CasADi
    version, the compiler identity and flags, the template texts and macros.

    Returns
    -------
    str
        64 hex digits.
    """
    h = hashlib.sha256()

    def put(tag: str, text: str) -> None:
        h.update(f"{tag}:{len(text)}:".encode())
        h.update(text.encode())

    put("format", CODEGEN_FORMAT)
    put("casadi", ca.__version__)
    put("compiler", toolchain.identity)
    put("flags", " ".join(toolchain.flags))
    put("name", spec.name)
    for f in spec.functions:
        put("function", f.serialize())
    for key, value in spec.defines:
        put("define", f"{key}={value}")
    for name in spec.strict:
        put("strict", name)
    for name in spec.split:
        put("split", name)
    for t in spec.templates:
        put("template-name", t)
        put("template", template_text(t))
    for name, text in spec.headers:
        put("header-name", name)
        put("header", text)
    return h.hexdigest()


def _casadi_text(spec: KernelSpec, functions: tuple, file_name: str, directory: Path) -> str:
    """CasADi's C for ``functions`` (generated as ``file_name``, whose stem is its symbol prefix), strict bodies."""
    with tempfile.TemporaryDirectory(dir=directory, prefix=f".{spec.name}-") as tmpdir:
        gen = ca.CodeGenerator(file_name, {"with_header": False})
        for f in functions:
            gen.add(f)
        gen.generate(tmpdir + os.sep)
        text = (Path(tmpdir) / file_name).read_text()
    return _strict_bodies(text, tuple(n for n in spec.strict if n in {f.name() for f in functions}))


def _templates_text(spec: KernelSpec) -> str:
    parts = []
    if spec.templates or spec.defines:
        parts.append("\n/* ---- quadmpc templates ---- */\n")
        for key, value in spec.defines:
            parts.append(f"#define {key} {value}\n")
        for t in spec.templates:
            parts.append(f"\n/* template: {t} */\n")
            parts.append(template_text(t))
    return "".join(parts)


def _write_headers(spec: KernelSpec, directory: Path) -> None:
    """Write the generated headers of ``spec`` into ``directory`` (atomically: a concurrent build reads a whole file)."""
    for name, text in spec.headers:
        atomic_write_text(directory / name, text, fsync=False)


def generate_source(spec: KernelSpec, path: Path) -> Path:
    """Write the C source of ``spec`` to ``path`` (atomically), one translation unit (also with ``split``).

    Parameters
    ----------
    spec : KernelSpec
        What to generate.
    path : pathlib.Path
        Destination ``.c`` file; its parent is created.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # CasADi derives its internal symbol prefix from the file name, so the
    # source is generated under the plain kernel name inside a private
    # directory, then written atomically into place.
    text = _casadi_text(spec, spec.functions, f"{spec.name}.c", path.parent)
    parts = [text, _context_wrappers(spec.functions), _templates_text(spec)]
    _write_headers(spec, path.parent)
    atomic_write_text(path, "".join(parts), fsync=False)
    return path


def generate_sources(spec: KernelSpec, path: Path) -> tuple:
    """Write the translation units the native build compiles: ``path``, and with ``spec.split`` a second one.

    The first holds the functions not in ``split``, declarations of those in
    ``split`` and the templates; the second (``<stem>-2.c`` beside ``path``)
    the functions in ``split``, generated with their own symbol prefix
    (``<name>_2``) so that the two link into one library.

    Returns
    -------
    tuple of pathlib.Path
        The sources, first translation unit first.
    """
    if not spec.split:
        return (generate_source(spec, path),)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    first = tuple(f for f in spec.functions if f.name() not in spec.split)
    second = tuple(f for f in spec.functions if f.name() in spec.split)
    signature = "(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem)"
    declarations = "".join(f"CASADI_SYMBOL_EXPORT int {f.name()}{signature};\n" for f in second)
    text = _casadi_text(spec, first, f"{spec.name}.c", path.parent)
    _write_headers(spec, path.parent)
    atomic_write_text(path, "".join([text, "\n/* ---- in the second translation unit ---- */\n", declarations,
                                      _context_wrappers(first), _templates_text(spec)]), fsync=False)
    other = path.with_name(f"{path.stem}-2.c")
    text2 = _casadi_text(spec, second, f"{spec.name}_2.c", path.parent)
    atomic_write_text(other, text2 + _context_wrappers(second), fsync=False)
    return path, other


_NULL_TESTED_ARG = re.compile(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0")
_NULL_TESTED_RES = re.compile(r"if \(res\[\d+\]!=0\) ")


def _strict_bodies(text: str, names: tuple) -> str:
    """``text`` (CasADi's C) with the null-pointer tests removed from the bodies of the functions ``names``.

    CasADi reads an input as ``arg[i]? arg[i][k] : 0`` and writes an output
    under ``if (res[i]!=0)``; for a function whose callers always pass every
    pointer these become ``arg[i][k]`` and the bare assignment.

    Raises
    ------
    ValueError
        If the body of a named function is not found in CasADi's layout.
    """
    for name in names:
        # CasADi writes "/* name:(...)->(...) */" above the static body "casadi_fK" and then
        # "int name(...){ return casadi_fK(...); }".
        m = re.search(r"\b" + re.escape(name) + r"\(const casadi_real\*\* arg, casadi_real\*\* res, casadi_int\* iw, "
                      r"casadi_real\* w, int mem\)\s*\{\s*return (casadi_f\d+)\(", text)
        if m is None:
            raise ValueError(f"strict function {name!r}: its entry point is not in CasADi's generated C")
        start = text.find(f"static int {m.group(1)}(")
        end = text.find("\n}\n", start)
        if start < 0 or end < 0:
            raise ValueError(f"strict function {name!r}: the body of {m.group(1)} is not in CasADi's generated C")
        body = _NULL_TESTED_RES.sub("", _NULL_TESTED_ARG.sub(r"arg[\1][\2]", text[start:end]))
        text = text[:start] + body + text[end:]
    return text


def _context_wrappers(functions: tuple) -> str:
    """One-argument entry points ``<name>_qm(ctx)`` for every function.

    A ctypes call costs roughly 0.1 µs per argument; passing one pointer to a
    block holding (arg, res, iw, w) instead of five arguments halves the
    overhead of calling a small kernel from Python.
    """
    lines = [
        "\n/* ---- quadmpc one-argument entry points ---- */\n",
        "typedef struct { const casadi_real** arg; casadi_real** res; casadi_int* iw; casadi_real* w; } qm_ctx;\n",
    ]
    for f in functions:
        n = f.name()
        lines.append(
            f"CASADI_SYMBOL_EXPORT int {n}_qm(const qm_ctx* c) {{ return {n}(c->arg, c->res, c->iw, c->w, 0); }}\n"
        )
    return "".join(lines)


def _run_compiler(cmd: list, toolchain: Toolchain, what) -> None:
    try:
        subprocess.run(cmd, check=True, capture_output=True, text=True)
    except FileNotFoundError as exc:
        raise CompilerError(f"C compiler {toolchain.compiler!r} not found: {exc}") from exc
    except subprocess.CalledProcessError as exc:
        msg = (exc.stderr or exc.stdout or "").strip()
        raise CompilerError(
            f"C compiler {toolchain.compiler!r} failed (exit {exc.returncode}) on {what}:\n{msg}"
        ) from exc


def compile_library(source, output: Path, toolchain: Toolchain) -> None:
    """Compile ``source`` (one path, or a sequence of translation units) into the shared library ``output``.

    Several sources are compiled to objects at the same time (one compiler
    process each, same flags) and then linked.

    Raises
    ------
    CompilerError
        Naming the compiler and showing its own error message.
    """
    cc = toolchain.resolve()
    sources = [Path(source)] if isinstance(source, (str, os.PathLike)) else [Path(p) for p in source]
    output = Path(output)
    if len(sources) == 1:
        _run_compiler([cc, *toolchain.flags, "-o", str(output), str(sources[0]), "-lm"], toolchain, sources[0])
        return
    objects = [output.with_name(f"{output.name}.{k}.o") for k in range(len(sources))]
    try:
        with concurrent.futures.ThreadPoolExecutor(max_workers=len(sources)) as pool:
            jobs = [pool.submit(_run_compiler, [cc, *toolchain.flags, "-c", "-o", str(o), str(src)], toolchain, src)
                    for o, src in zip(objects, sources)]
            for job in jobs:
                job.result()
        _run_compiler([cc, *toolchain.flags, "-o", str(output), *map(str, objects), "-lm"], toolchain,
                      ", ".join(map(str, sources)))
    finally:
        for o in objects:
            o.unlink(missing_ok=True)
