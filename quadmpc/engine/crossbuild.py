"""Compilers for exported controllers: host gcc/clang, Cortex-M7, aarch64 under qemu.

An exported controller (:mod:`quadmpc.engine.export`) is plain C99. This module
knows how to build it for the targets the tests and the export benchmark use,
and how to read the section sizes of a cross-built object. Nothing here is
needed to *use* an export: it is the test and measurement side.

Targets (:data:`TARGETS`):

``host``
    ``$CC`` (default ``cc``) for this machine.
``clang``
    Debian's ``clang``.
``cortex-m7``
    ``arm-none-eabi-gcc -mcpu=cortex-m7 -mthumb -mfloat-abi=hard
    -mfpu=fpv5-d16`` (Debian ``gcc-arm-none-eabi``; executables link against
    newlib with ``nosys.specs``, Debian ``libnewlib-arm-none-eabi``).
``aarch64``
    ``aarch64-linux-gnu-gcc -static`` (Debian ``gcc-aarch64-linux-gnu``),
    executables run under ``qemu-aarch64`` (Debian ``qemu-user``).

A missing tool raises :class:`ToolchainMissing` whose message names the tool
and the Debian package; ``make toolchains`` installs them all.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import subprocess
from pathlib import Path
from typing import Sequence, Union

__all__ = [
    "STRICT_FLAGS",
    "TARGETS",
    "CrossTarget",
    "SectionSizes",
    "ToolchainMissing",
    "BuildError",
    "target",
    "missing_reason",
    "compile_object",
    "link_executable",
    "section_sizes",
    "run_executable",
]

PathLike = Union[str, "os.PathLike[str]"]

#: The warning flags every exported source must pass without a diagnostic.
STRICT_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic")


class ToolchainMissing(RuntimeError):
    """A compiler, size tool or emulator of a target is not installed."""


class BuildError(RuntimeError):
    """A compiler, linker or emulator rejected its input; the message holds its output."""


@dataclasses.dataclass(frozen=True)
class CrossTarget:
    """One compiler configuration.

    Parameters
    ----------
    name : str
        Key in :data:`TARGETS`.
    compiler : str
        Compiler command (looked up on ``PATH`` when used).
    arch_flags : tuple of str
        Flags selecting the CPU/ABI, used for objects and executables.
    link_flags : tuple of str
        Extra flags for executables only (e.g. ``-static``, ``--specs``).
    size_tool : str or None
        Berkeley ``size`` of this target's objects (None: not needed).
    runner : tuple of str
        Command prefix that runs an executable (``("qemu-aarch64",)``); empty
        for the host; None when executables cannot be run here.
    packages : str
        Debian packages providing the tools (for the error message).
    """

    name: str
    compiler: str
    arch_flags: tuple = ()
    link_flags: tuple = ()
    size_tool: Union[str, None] = None
    runner: Union[tuple, None] = ()
    packages: str = ""

    def tools(self) -> tuple:
        """Commands this target needs, in the order they are checked."""
        tools = [self.compiler]
        if self.size_tool:
            tools.append(self.size_tool)
        if self.runner:
            tools.append(self.runner[0])
        return tuple(tools)


TARGETS = {
    "host": CrossTarget("host", os.environ.get("CC", "cc") or "cc", size_tool="size", packages="gcc binutils"),
    "clang": CrossTarget("clang", "clang", packages="clang"),
    "cortex-m7": CrossTarget(
        "cortex-m7",
        "arm-none-eabi-gcc",
        arch_flags=("-mcpu=cortex-m7", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv5-d16"),
        link_flags=("--specs=nosys.specs",),
        size_tool="arm-none-eabi-size",
        runner=None,
        packages="gcc-arm-none-eabi libnewlib-arm-none-eabi",
    ),
    "aarch64": CrossTarget(
        "aarch64",
        "aarch64-linux-gnu-gcc",
        link_flags=("-static",),
        size_tool="aarch64-linux-gnu-size",
        runner=("qemu-aarch64",),
        packages="gcc-aarch64-linux-gnu libc6-dev-arm64-cross qemu-user",
    ),
}


def target(name: str) -> CrossTarget:
    """The target called ``name``.

    Raises
    ------
    ValueError
        If ``name`` is not one of :data:`TARGETS`.
    """
    try:
        return TARGETS[name]
    except KeyError:
        raise ValueError(f"target must be one of {sorted(TARGETS)}, got {name!r}") from None


def missing_reason(name: str) -> Union[str, None]:
    """Why target ``name`` cannot be used here, or None when every tool is installed.

    For ``cortex-m7`` this also checks newlib's ``nosys.specs``.
    """
    tgt = target(name)
    for tool in tgt.tools():
        if shutil.which(tool) is None:
            return f"{tool} not found on PATH (Debian: apt-get install {tgt.packages}; or `make toolchains` as root)"
    if name == "cortex-m7":
        out = subprocess.run([tgt.compiler, "-print-file-name=nosys.specs"], check=True, capture_output=True, text=True)
        if not Path(out.stdout.strip()).is_file():
            return f"newlib's nosys.specs not found (Debian: apt-get install {tgt.packages})"
    return None


def _require(tgt: CrossTarget) -> None:
    reason = missing_reason(tgt.name)
    if reason is not None:
        raise ToolchainMissing(f"target {tgt.name}: {reason}")


def _run(cmd: Sequence[str], what: str) -> subprocess.CompletedProcess:
    try:
        return subprocess.run(list(cmd), check=True, capture_output=True, text=True)
    except subprocess.CalledProcessError as exc:
        msg = "\n".join(s for s in (exc.stdout, exc.stderr) if s).strip()
        raise BuildError(f"{what} failed (exit {exc.returncode}): {' '.join(cmd)}\n{msg}") from exc


def _diagnostics(proc: subprocess.CompletedProcess) -> str:
    return (proc.stderr or "").strip()


def compile_object(
    name: str,
    source: PathLike,
    output: PathLike,
    *,
    flags: Sequence[str] = (),
    strict: bool = True,
) -> str:
    """Compile one C file into an object for target ``name``.

    Parameters
    ----------
    name : str
        Target key.
    source, output : path
        The ``.c`` file and the ``.o`` to write.
    flags : sequence of str
        Further flags (optimisation, ``-D``, ``-I``).
    strict : bool
        Add :data:`STRICT_FLAGS` (default True).

    Returns
    -------
    str
        The compiler's diagnostics (empty when it printed none).

    Raises
    ------
    ToolchainMissing
        If the target's tools are not installed.
    BuildError
        If the compiler fails (with ``strict``, any warning does).
    """
    tgt = target(name)
    _require(tgt)
    cmd = [tgt.compiler, *tgt.arch_flags, *(STRICT_FLAGS if strict else ()), *flags, "-c", str(source), "-o", str(output)]
    return _diagnostics(_run(cmd, f"{tgt.name} compile"))


def link_executable(
    name: str,
    sources: Sequence[PathLike],
    output: PathLike,
    *,
    flags: Sequence[str] = (),
    strict: bool = True,
) -> str:
    """Compile and link ``sources`` into an executable for target ``name`` (``-lm`` appended).

    Returns the compiler's diagnostics; raises like :func:`compile_object`.
    """
    tgt = target(name)
    _require(tgt)
    cmd = [
        tgt.compiler,
        *tgt.arch_flags,
        *(STRICT_FLAGS if strict else ()),
        *flags,
        *tgt.link_flags,
        *(str(s) for s in sources),
        "-o",
        str(output),
        "-lm",
    ]
    return _diagnostics(_run(cmd, f"{tgt.name} link"))


@dataclasses.dataclass(frozen=True)
class SectionSizes:
    """Berkeley sizes of an object, bytes: ``text`` (code + read-only data), ``data``, ``bss``."""

    text: int
    data: int
    bss: int

    @property
    def flash(self) -> int:
        """Bytes in flash: ``text + data`` (initialised data is stored there too)."""
        return self.text + self.data


def section_sizes(name: str, obj: PathLike) -> SectionSizes:
    """``text``/``data``/``bss`` of an object or executable built for target ``name``.

    Raises
    ------
    ToolchainMissing, BuildError
    """
    tgt = target(name)
    _require(tgt)
    if not tgt.size_tool:
        raise ToolchainMissing(f"target {tgt.name} has no size tool")
    out = _run([tgt.size_tool, "-B", str(obj)], f"{tgt.size_tool}").stdout.splitlines()
    if len(out) < 2:
        raise BuildError(f"{tgt.size_tool} printed no sizes for {obj}")
    text, data, bss = (int(v) for v in out[1].split()[:3])
    return SectionSizes(text, data, bss)


def run_executable(name: str, exe: PathLike, args: Sequence[str] = (), *, timeout: float = 120.0) -> str:
    """Run an executable built for target ``name`` (under its emulator) and return its stdout.

    Raises
    ------
    ToolchainMissing
        If the target's emulator is missing or its executables cannot run here.
    BuildError
        If the program exits with a non-zero status.
    """
    tgt = target(name)
    _require(tgt)
    if tgt.runner is None:
        raise ToolchainMissing(f"executables of target {tgt.name} cannot run on this machine")
    cmd = [*tgt.runner, str(exe), *args]
    try:
        return subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=timeout).stdout
    except subprocess.CalledProcessError as exc:
        raise BuildError(f"{' '.join(cmd)} exited with {exc.returncode}:\n{(exc.stderr or '').strip()}") from exc
