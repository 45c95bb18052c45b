"""The documentation stays true: generated tables, module paths that exist, no lab-notebook history.

- Every table between ``<!-- results:begin NAME -->`` and ``<!-- results:end NAME -->`` in README.md and
  docs/*.md equals what ``docs/tables.py`` renders from the committed JSON in docs/data/, so a hand edit
  of a number (or a stale page after new data) fails here.
- Every ``quadmpc.X`` name and every repository path the pages mention exists.
- The architecture page has a line for every module of the package.
- No issue numbers, commit hashes, private-spec references or dated re-run diaries in the pages.
"""

from __future__ import annotations

import importlib
import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
PROSE = PAGES + [ROOT / "CHANGELOG.md"]


def _tables():
    spec = importlib.util.spec_from_file_location("quadmpc_docs_tables", ROOT / "docs" / "tables.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


TABLES = _tables()


def _ids(paths):
    return [str(p.relative_to(ROOT)) for p in paths]


@pytest.mark.parametrize("page", PAGES, ids=_ids(PAGES))
def test_tables_equal_what_the_json_gives(page):
    """The page is unchanged by regenerating its tables (run ``python docs/tables.py`` after new data)."""
    text = page.read_text(encoding="utf-8")
    assert TABLES.fill(text) == text, f"{page.name}: a results table differs from docs/data; run python docs/tables.py"


def test_every_marker_is_filled_and_every_data_file_is_used():
    """Each marker names a known table and renders non-empty; each JSON in docs/data feeds some page."""
    used = set()
    for page in PAGES:
        for m in TABLES.MARKER.finditer(page.read_text(encoding="utf-8")):
            assert m.group("name") in TABLES.RENDERERS, (page.name, m.group("name"))
            assert m.group("body").strip(), (page.name, m.group("name"))
            used.add(m.group("name"))
    assert {"summary", "bench", "track"} <= used
    # A table whose renderer no page uses would be data nobody reads.
    assert set(TABLES.RENDERERS) == used
    loaded = []
    original = TABLES.load

    def spy(name, data=TABLES.DATA):
        loaded.append(name)
        return original(name, data)

    TABLES.load = spy
    try:
        for render in TABLES.RENDERERS.values():
            render(TABLES.DATA)
    finally:
        TABLES.load = original
    assert {p.stem for p in (ROOT / "docs" / "data").glob("*.json")} == set(loaded)


def test_a_hand_edited_number_is_caught():
    """Changing one digit inside a generated table makes ``fill`` differ from the page."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    m = TABLES.MARKER.search(readme)
    body = m.group("body")
    digit = re.search(r"\d", body)
    edited = body[: digit.start()] + str((int(digit.group()) + 1) % 10) + body[digit.end():]
    text = readme[: m.start("body")] + edited + readme[m.end("body"):]
    assert TABLES.fill(text) != text


def test_unknown_marker_is_an_error():
    with pytest.raises(ValueError, match="unknown results table"):
        TABLES.fill("<!-- results:begin nothing -->\n<!-- results:end nothing -->")


def test_readme_is_short():
    """A newcomer's README: at most 200 lines, the two make commands on the first screen."""
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 200
    first_screen = "\n".join(lines[:40])
    for needle in ("make track", "make test", ".ci/install-toolchains.sh", ".venv/bin/python -m pytest"):
        assert needle in first_screen, needle


NAME = re.compile(r"\bquadmpc(?:\.[A-Za-z_][A-Za-z0-9_]*)+")


def _resolve(dotted: str) -> None:
    """Import the longest importable module prefix of ``dotted`` and get the rest as attributes."""
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ModuleNotFoundError:
            continue
        for attr in parts[cut:]:
            obj = getattr(obj, attr)
        return
    raise ModuleNotFoundError(dotted)


@pytest.mark.parametrize("page", PROSE, ids=_ids(PROSE))
def test_named_python_paths_exist(page):
    """Every ``quadmpc.a.b.C`` the page names imports (module) or resolves (attribute)."""
    names = sorted(set(NAME.findall(page.read_text(encoding="utf-8"))))
    missing = []
    for name in names:
        try:
            _resolve(name)
        except (ImportError, AttributeError):
            missing.append(name)
    assert not missing, f"{page.name} names what does not exist: {missing}"


FILE = re.compile(r"(?<![\w/.-])((?:quadmpc|codegen|benchmarks|tests|docs|\.ci)/[\w/.-]*[\w/])")


@pytest.mark.parametrize("page", PROSE, ids=_ids(PROSE))
def test_named_files_exist(page):
    """Every repository path the page names (quadmpc/..., benchmarks/..., tests/..., docs/...) exists."""
    text = page.read_text(encoding="utf-8")
    missing = sorted({p for p in FILE.findall(text) if not (ROOT / p).exists()
                      and not p.startswith(("docs/data/example_NAME", "build/"))})
    assert not missing, f"{page.name} names missing files: {missing}"


@pytest.mark.parametrize("page", PAGES, ids=_ids(PAGES))
def test_local_links_exist(page):
    """Relative Markdown links and images point at files that exist."""
    text = page.read_text(encoding="utf-8")
    bad = []
    for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text):
        if "://" in target:
            continue
        if not (page.parent / target).exists():
            bad.append(target)
    assert not bad, f"{page.name}: broken links {bad}"




@pytest.mark.parametrize("page", PROSE, ids=_ids(PROSE))
def test_no_lab_notebook(page, find_history):
    """History belongs in the git log: no issue numbers, hashes, spec sections or clock times in the pages."""
    found = find_history(page.read_text(encoding="utf-8"))
    assert not found, f"{page.name}: {found}"


def _architecture_sections() -> dict:
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    parts = re.split(r"^### (quadmpc\.\w+)\n", text, flags=re.M)
    return {parts[i]: parts[i + 1] for i in range(1, len(parts), 2)}


def test_architecture_lists_every_module():
    """docs/architecture.md has every module of every layer in that layer's table."""
    sections = _architecture_sections()
    assert set(sections) == {"quadmpc.cli", "quadmpc.experiments", "quadmpc.examples", "quadmpc.quadrotor",
                             "quadmpc.engine"}
    missing = []
    for layer, body in sections.items():
        folder = ROOT / Path(*layer.split("."))
        named = set(re.findall(r"`([\w/]+)`", body))
        for path in folder.rglob("*.py"):
            if path.name == "__init__.py" and path.parent == folder and layer != "quadmpc.cli":
                continue
            rel = path.relative_to(folder)
            key = rel.parent.name + "/" if rel.parent != Path(".") and path.name == "__init__.py" else path.stem
            if key not in named:
                missing.append(f"{layer}: {rel}")
        for sub in (p for p in folder.iterdir() if p.is_dir() and (p / "__init__.py").exists()):
            if f"{sub.name}/" not in named:
                missing.append(f"{layer}: {sub.name}/")
    assert not missing, f"docs/architecture.md lacks: {missing}"
