"""Make a CasADi-generated C source embeddable: one translation unit, internal linkage, no dead code.

CasADi's code generator writes a source meant for a shared library: every
function is exported together with a dozen helper entry points
(``*_checkout``, ``*_sparsity_in``, ``*_work``, …), internal helpers such as
``casadi_sq`` have external linkage, and unused ``iw``/``w``/``mem``
parameters warn under ``-Wall -Wextra``. Linked into firmware next to another
controller, those global names would collide.

:func:`embeddable` rewrites such a source without changing one arithmetic
operation:

- every top-level function and constant of the generated part is made
  ``static``;
- whatever the *roots* (the hand-written code that follows, e.g. the C/GMRES
  loops and the export's API) do not reach, directly or through other kept
  items, is removed;
- parameters a kept function does not use are marked ``(void)``;
- ``extern "C"`` guards are dropped (the export's header has its own).

It refuses a source with a mutable file-scope variable (two controllers must
be able to run side by side) or an ``#include`` other than ``<math.h>``.
"""

from __future__ import annotations

import dataclasses
import re

__all__ = ["EmbedError", "embeddable", "check_embeddable", "inline_include", "resolve_conditional", "strip_ifdef"]


class EmbedError(ValueError):
    """The source cannot be embedded (global mutable state, a forbidden header, an unparsable item)."""


_CPLUSPLUS_GUARD = re.compile(r"#ifdef __cplusplus\s*\n(?:extern \"C\" \{|\} /\* extern \"C\" \*/)\s*\n#endif\s*\n")
_COMMENT = re.compile(r"/\*.*?\*/", re.S)
_STRING = re.compile(r'"(?:\\.|[^"\\])*"')
_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_INCLUDE = re.compile(r"^\s*#\s*include\s*([<\"][^>\"]*[>\"])", re.M)


@dataclasses.dataclass
class _Item:
    text: str
    kind: str  # "pp" (preprocessor / blank / comment), "func", "decl", "type"
    name: str = ""


def _code_only(text: str) -> str:
    """``text`` without comments and string literals (for brace counting and references)."""
    return _STRING.sub('""', _COMMENT.sub(" ", text))


def _blank_comments(text: str) -> str:
    """``text`` with comments and string literals blanked, line breaks kept (same line count)."""

    def blank(match):
        return re.sub(r"[^\n]", " ", match.group(0))

    return re.sub(r'/\*.*?\*/|"(?:\\.|[^"\\\n])*"', blank, text, flags=re.S)


def _split(text: str) -> list:
    """Top-level items of a C source: preprocessor lines, comments, functions, declarations."""
    items = []
    buf = []
    depth = 0
    continued = False
    lines = text.splitlines(keepends=True)
    codes = _blank_comments(text).splitlines(keepends=True)
    if len(lines) != len(codes):
        raise EmbedError("cannot parse the source (line structure changed by comment removal)")
    for line, code in zip(lines, codes):
        c = code.strip()
        if continued:  # a preprocessor line continued with a backslash
            continued = code.rstrip("\r\n").endswith("\\")
            if buf:
                buf.append(line)
            else:
                items[-1].text += line
            continue
        if c.startswith("#"):
            continued = code.rstrip("\r\n").endswith("\\")
        if not buf and (not c or c.startswith("#")):
            items.append(_Item(line, "pp"))  # preprocessor, blank or comment-only line
            continue
        buf.append(line)
        if c.startswith("#"):
            continue
        depth += c.count("{") - c.count("}")
        if depth < 0:
            raise EmbedError(f"unbalanced braces near: {line.strip()!r}")
        if depth == 0 and (c.endswith("}") or c.endswith(";")):
            items.append(_classify("".join(buf)))
            buf = []
    if buf:
        raise EmbedError(f"unterminated top-level item: {''.join(buf)[:120]!r}")
    return items


def _classify(text: str) -> _Item:
    code = _code_only(text)
    head = code.split("{", 1)[0]
    if "(" in head and "=" not in head.split("(", 1)[0] and code.rstrip().endswith("}"):
        names = _IDENT.findall(head.split("(", 1)[0])
        if not names:
            raise EmbedError(f"cannot name the function: {text[:120]!r}")
        return _Item(text, "func", names[-1])
    if re.match(r"\s*typedef\b", code):
        names = _IDENT.findall(code.rsplit("}", 1)[-1] if "}" in code else code)
        if not names:
            raise EmbedError(f"cannot name the typedef: {text[:120]!r}")
        return _Item(text, "type", names[-1])
    decl = code.split("=", 1)[0].split("[", 1)[0].rstrip(" ;")
    names = _IDENT.findall(decl)
    if not names:
        raise EmbedError(f"cannot name the declaration: {text[:120]!r}")
    return _Item(text, "decl", names[-1])


def _references(text: str) -> set:
    return set(_IDENT.findall(_code_only(text)))


def _make_static(item: _Item) -> str:
    text = item.text
    if item.kind == "type":
        return text
    text = re.sub(r"^\s*CASADI_SYMBOL_EXPORT\s+", "", text, count=1)
    if not re.match(r"\s*static\b", text):
        text = "static " + text
    if item.kind == "func":
        text = _void_unused_parameters(text)
    return text


def strip_ifdef(text: str, macro: str) -> str:
    """Remove every ``#ifdef macro`` … ``#endif`` block (not nested, no ``#else``) of ``text``.

    Used for blocks a build leaves out, e.g. the engine's clock reads under
    ``QM_WITH_CLOCK``, so that their ``#include`` does not count against the
    export's ``<math.h>``-only rule.

    Raises
    ------
    EmbedError
        If such a block holds ``#else``, ``#elif`` or a nested conditional.
    """
    pattern = re.compile(rf"^[ \t]*#[ \t]*ifdef[ \t]+{re.escape(macro)}\b[^\n]*\n(.*?)^[ \t]*#[ \t]*endif[^\n]*\n?", re.M | re.S)

    def drop(match):
        if re.search(r"^[ \t]*#[ \t]*(if|else|elif)", match.group(1), re.M):
            raise EmbedError(f"#ifdef {macro} block with a nested conditional or #else cannot be stripped")
        return ""

    return pattern.sub(drop, text)


def _void_unused_parameters(text: str) -> str:
    head, body = text.split("{", 1)
    params = head[head.index("(") + 1 : head.rindex(")")]
    if params.strip() in ("", "void"):
        return text
    names = []
    for p in params.split(","):
        ids = _IDENT.findall(p.split("[", 1)[0])
        if ids:
            names.append(ids[-1])
    used = _references(body)
    unused = [n for n in names if n not in used]
    if not unused:
        return text
    casts = "".join(f" (void){n};" for n in unused)
    return head + "{" + casts + body


def check_embeddable(text: str, own_headers: tuple = ()) -> None:
    """Raise :class:`EmbedError` if ``text`` includes a header other than ``<math.h>`` (and its own).

    Parameters
    ----------
    text : str
        A complete C translation unit.
    own_headers : tuple of str
        File names of the export's own headers allowed as ``#include "name"``.
    """
    allowed = {"<math.h>", *(f'"{h}"' for h in own_headers)}
    bad = [h for h in _INCLUDE.findall(text) if h not in allowed]
    if bad:
        raise EmbedError(f"the exported source may include only <math.h>, found {', '.join(sorted(set(bad)))}")


def embeddable(generated: str, roots: str) -> str:
    """Rewrite the CasADi part ``generated`` so that ``generated + roots`` embeds cleanly.

    Parameters
    ----------
    generated : str
        C text written by ``casadi.CodeGenerator`` (possibly followed by
        other generated wrappers): rewritten.
    roots : str
        The hand-written C that follows it (kept verbatim); only what it
        reaches survives from ``generated``.

    Returns
    -------
    str
        The rewritten generated part (``roots`` is not included).

    Raises
    ------
    EmbedError
        If ``generated`` has a mutable file-scope variable, a header other
        than ``<math.h>``, or a construct this pass cannot parse.
    """
    check_embeddable(generated)
    text = _CPLUSPLUS_GUARD.sub("", generated)
    items = _split(text)
    named = [it for it in items if it.kind != "pp"]
    for it in named:
        if it.kind == "decl":
            code = _code_only(it.text)
            if not re.search(r"\bconst\b", code.split("=", 1)[0]):
                raise EmbedError(f"mutable file-scope variable {it.name!r} in the generated code")
    keep = set()
    frontier = _references(roots)
    by_name = {}
    for it in named:
        by_name.setdefault(it.name, []).append(it)
    while True:
        new = {n for n in frontier if n in by_name and n not in keep}
        if not new:
            break
        keep |= new
        frontier = set()
        for n in new:
            for it in by_name[n]:
                frontier |= _references(it.text) - {n}
    out = []
    for it in items:
        if it.kind == "pp":
            out.append(it.text)
        elif it.name in keep:
            out.append(_make_static(it))
        elif out and re.fullmatch(r"[ \t]*/\*[^\n]*\*/[ \t]*\n?", out[-1]):
            out.pop()  # the one-line signature comment of a removed function
    return "".join(out)


def resolve_conditional(text: str, macro: str, value) -> str:
    """Keep the branch of every ``#if macro`` / ``#ifdef macro`` / ``#ifndef macro`` block that ``value`` selects.

    ``value`` None means undefined; a number is the macro's value. Blocks may
    have an ``#else`` but no nested conditional. The dead-code pass then sees
    only the code the compiler will see (a function called only in a dropped
    branch is removed instead of triggering ``-Wunused-function``).

    Raises
    ------
    EmbedError
        If such a block holds a nested conditional or ``#elif``.
    """
    pattern = re.compile(
        rf"^[ \t]*#[ \t]*(if|ifdef|ifndef)[ \t]+{re.escape(macro)}[ \t]*(?://[^\n]*|/\*.*?\*/)?[ \t]*\n"
        r"(.*?)^[ \t]*#[ \t]*endif[^\n]*\n?",
        re.M | re.S,
    )

    def pick(match):
        kind, block = match.group(1), match.group(2)
        if re.search(r"^[ \t]*#[ \t]*(if|elif)", block, re.M):
            raise EmbedError(f"#{kind} {macro} block with a nested conditional or #elif cannot be resolved")
        parts = re.split(r"^[ \t]*#[ \t]*else[^\n]*\n", block, maxsplit=1, flags=re.M)
        then, other = parts[0], (parts[1] if len(parts) > 1 else "")
        if kind == "ifdef":
            take = value is not None
        elif kind == "ifndef":
            take = value is None
        else:
            take = value is not None and float(value) != 0.0
        return then if take else other

    return pattern.sub(pick, text)


def inline_include(text: str, header: str, body: str) -> str:
    """``text`` with its one ``#include "header"`` line (and the comment on it) replaced by ``body``.

    The export is one C file: a header the engine's generation writes beside
    its source (``qe_layout.h``) is inlined where the source includes it, so
    the compiler sees the same macros in the same place.

    Raises
    ------
    EmbedError
        If ``text`` does not include ``header`` exactly once.
    """
    pattern = re.compile(rf'^[ \t]*#[ \t]*include[ \t]*"{re.escape(header)}"[^\n]*\n', re.M)
    if len(pattern.findall(text)) != 1:
        raise EmbedError(f'the source must include "{header}" exactly once to inline it')
    return pattern.sub(lambda _: body, text)
