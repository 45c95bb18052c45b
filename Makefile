# quadmpc — every target works on a fresh machine with only python3 and a C compiler.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
QUADMPC := $(VENV)/bin/quadmpc
OUT ?= results/track
# Extra pytest options of `make test` (.ci/run: -rs, every skip with its reason).
PYTEST_FLAGS ?=

.PHONY: help venv build test track bench compare docs clean toolchains

help:
	@echo "make track   create the venv, build the kernels, fly the paper's lissajous, write plots to $(OUT)"
	@echo "make test    create the venv, build the kernels, run the test suite"
	@echo "make build   generate and compile every native kernel (cached by content hash)"
	@echo "make bench   Table 1: time per update for N = 5 10 15"
	@echo "make compare every experiment of the paper, with a Markdown report"
	@echo "make docs    the documentation site into build/site (tables from docs/data, mkdocs build --strict)"
	@echo "make clean   remove build outputs (keeps the venv)"
	@echo "make toolchains  clang + Cortex-M7/aarch64 cross toolchains + qemu for the export tests (apt-get update + install as root; else skipped)"

# The stamp depends on pyproject.toml, so a changed dependency list reinstalls.
$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --upgrade pip
	$(PY) -m pip install -e '.[test,dask,rotorpy]'
	touch $@

venv: $(VENV)/.installed

build: venv
	$(QUADMPC) codegen

test: build toolchains
	$(PY) -m pytest -q $(PYTEST_FLAGS)

track: build
	$(QUADMPC) track --trajectory lissajous --out $(OUT)

bench: build
	$(QUADMPC) bench --N 5 10 15 --json build/reports/bench.json --markdown build/reports/bench.md

compare: build
	$(QUADMPC) compare --out results/compare

# The site's tools (the `docs` extra: mkdocs-material) go into the same venv; the stamp reinstalls them
# when pyproject.toml changes.
$(VENV)/.docs-installed: $(VENV)/.installed
	$(PY) -m pip install -e '.[test,dask,rotorpy,docs]'
	touch $@

# The result tables are rendered from the committed JSON first, so the site always shows what the
# benchmarks wrote; --strict turns every mkdocs warning (a broken link, a page left out) into a failure.
docs: $(VENV)/.docs-installed
	$(PY) docs/tables.py
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict

clean:
	rm -rf build/*.so build/*.json build/*.lock build/generated build/reports results .pytest_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +

# Export tests (tests/test_export.py): cross toolchains via apt-get (update, then install) when root on Debian;
# elsewhere a message, and the tests that need them skip with the reason (with QUADMPC_REQUIRE_TOOLCHAINS=1,
# as in .ci/run, both the script and those tests fail instead).
toolchains:
	@sh .ci/install-toolchains.sh
