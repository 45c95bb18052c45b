"""pyproject's explicit package list against the packages in the checkout.

Reference: ``setuptools.find_packages`` over ``quadmpc/`` (every folder with an
``__init__.py``) plus ``quadmpc.templates`` (mapped onto ``codegen/templates``).
Exact set equality: a new subpackage left out of pyproject would be missing
from an install while every test in a checkout still passed.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from setuptools import find_packages

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parent.parent


def test_every_package_is_listed_in_pyproject():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    found = set(find_packages(str(ROOT), include=["quadmpc", "quadmpc.*"]))
    assert set(config["packages"]) == found | {"quadmpc.templates"}
    assert config["package-dir"]["quadmpc.templates"] == "codegen/templates"
    assert (ROOT / "codegen" / "templates" / "engine.c").is_file()


def test_templates_are_the_checkout_folder():
    from quadmpc.engine import codegen

    text = codegen.template_text("engine.c")
    assert text == (ROOT / "codegen" / "templates" / "engine.c").read_text()
    with pytest.raises(ValueError, match="not found in codegen/templates"):
        codegen.template_text("no_such_template.c")
