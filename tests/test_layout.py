"""The engine's layout table (quadmpc.engine.layout): one source for qe_layout.h and the Python indices."""

from __future__ import annotations

import re

from quadmpc.engine import layout
from quadmpc.engine.codegen import template_text
from quadmpc.engine.generate import engine_spec


def _macros(text):
    return dict(re.findall(r"^#define (QE_[SO]_[A-Z0-9_]+) (\d+|\([^)]*\))", text, re.M))


def test_header_defines_the_python_indices():
    macros = _macros(layout.layout_header())
    for k, (name, c, _) in enumerate(layout.SETTINGS):
        assert macros[f"QE_S_{c}"] == str(k) and layout.SETTINGS_INDEX[name] == k
    assert macros["QE_S_SIZE"] == str(layout.SETTINGS_SIZE)
    for nu in (1, 3, 7):
        index = layout.output_index(nu)
        for name, c, width, _ in layout.OUTPUTS:
            value = eval(macros[f"QE_O_{c}"].replace("QE_NU", str(nu)))  # noqa: S307 (our own arithmetic)
            start = index[name].start if width == "nu" else index[name]
            assert value == start, name
        assert eval(macros["QE_O_SIZE"].replace("QE_NU", str(nu))) == layout.output_size(nu)  # noqa: S307


def test_engine_includes_the_generated_header_only():
    engine = template_text("engine.c")
    assert '#include "qe_layout.h"' in engine
    assert not re.search(r"^#define QE_[SO]_", engine, re.M)  # no second copy of the layout


def test_header_is_part_of_the_spec_and_its_hash():
    from quadmpc.examples import cartpole

    spec = engine_spec(cartpole.description(cartpole.CartPoleSettings(horizon=5)))
    assert spec.headers == ((layout.HEADER, layout.layout_header()),)


def test_content_hash_covers_the_header():
    import dataclasses

    from quadmpc.engine.codegen import Toolchain, content_hash
    from quadmpc.examples import cartpole

    spec = engine_spec(cartpole.description(cartpole.CartPoleSettings(horizon=5)))
    other = dataclasses.replace(spec, headers=((layout.HEADER, layout.layout_header() + "\n"),))
    assert content_hash(spec, Toolchain()) != content_hash(other, Toolchain())


def test_generated_source_has_its_header_beside_it(tmp_path):
    from quadmpc.engine.codegen import generate_sources
    from quadmpc.examples import cartpole

    spec = engine_spec(cartpole.description(cartpole.CartPoleSettings(horizon=5)))
    generate_sources(spec, tmp_path / "engine.c")
    assert (tmp_path / layout.HEADER).read_text() == layout.layout_header()
