# Two commands set up a fresh machine: `make demo` and `make test` (see README.md).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
# SymPy's output order must not depend on Python's hash seed.
DERIVE_ENV := PYTHONHASHSEED=0
# The site goes to out/site (mkdocs.yml); --strict makes every warning (a broken link, a docstring
# mkdocstrings cannot read) an error. No --quiet: it drops the warnings before --strict counts them.
# The gallery shows what `make demo` has written into out/figures, if anything.
DOCS := NO_MKDOCS_2_WARNING=1 $(BIN)/python -m mkdocs build --strict

.PHONY: venv derive demo docs test bench clean

$(STAMP): pyproject.toml rrrt_runtime/_version.py
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[dev]'
	touch $(STAMP)

venv: $(STAMP)

derive: $(STAMP)
	$(DERIVE_ENV) $(BIN)/python -m derive generated

demo: $(STAMP)
	$(BIN)/rrrt demo --plot out/figures --force

docs: $(STAMP)
	$(DOCS)

test: $(STAMP)
	$(BIN)/python -m mypy
	$(DOCS)
	$(BIN)/python -m pytest -q -n auto --dist worksteal

bench: $(STAMP)
	$(BIN)/python -m bench

clean:
	rm -rf $(VENV) out .mypy_cache
