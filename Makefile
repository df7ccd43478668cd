# Two commands set up a fresh machine: `make demo` and `make test` (see README.md).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
# The demo needs only the runtime's dependencies; the tests, the derivation, the benchmarks and the
# docs add the dev extra.
RUNTIME := $(VENV)/.runtime-stamp
DEV := $(VENV)/.dev-stamp
# SymPy's output order must not depend on Python's hash seed.
DERIVE_ENV := PYTHONHASHSEED=0
# The site goes to out/site (mkdocs.yml); --strict makes every warning (a broken link, a docstring
# mkdocstrings cannot read) an error. No --quiet: it drops the warnings before --strict counts them.
# The gallery shows what `make demo` has written into out/figures, if anything.
DOCS := NO_MKDOCS_2_WARNING=1 $(BIN)/python -m mkdocs build --strict

.PHONY: venv derive demo docs test bench clean

$(RUNTIME): pyproject.toml rrrt_runtime/_version.py
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e .
	touch $(RUNTIME)

$(DEV): $(RUNTIME)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[dev]'
	touch $(DEV)

venv: $(DEV)

derive: $(DEV)
	$(DERIVE_ENV) $(BIN)/python -m derive generated

demo: $(RUNTIME)
	$(BIN)/rrrt demo --plot out/figures --force
	@echo "Figures in out/figures. rrrt is installed in $(VENV)/bin: 'source $(VENV)/bin/activate' puts it on your PATH."

docs: $(DEV)
	$(DOCS)

test: $(DEV)
	$(BIN)/python -m mypy
	$(DOCS)
	$(BIN)/python -m pytest -q -n auto --dist worksteal

bench: $(DEV)
	$(BIN)/python -m bench

clean:
	rm -rf $(VENV) out .mypy_cache
