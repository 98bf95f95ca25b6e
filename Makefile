# swarmevo: everything runs inside a local virtual environment made from pyproject.toml.
PYTHON ?= python3
VENV   ?= .venv
BIN     = $(VENV)/bin
OUT    ?= runs/quick

.PHONY: setup demo test test-fast lint bench study clean

setup: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[all,test,cluster]'
	touch $@

# The main job: a short experiment that ends in figures.
demo: setup
	$(BIN)/swarmevo run quick --out $(OUT)
	$(BIN)/swarmevo report $(OUT)

# The whole test suite (what CI runs).
test: setup
	$(BIN)/python -m pytest -q -n 2 --dist loadfile

# For development: everything but the soak, multi-process and browser tests (marked slow).
test-fast: setup
	$(BIN)/python -m pytest -q -n 2 --dist loadfile -m "not slow"

lint: setup
	$(BIN)/ruff check src tests tools

bench: setup
	$(BIN)/swarmevo bench

# The built-in assumption study (docs/spec.md §6), resumable across sittings: finished
# variants are compacted into STUDY (about 250 kB each, committed), then the report.
STUDY ?= docs/results/v2.1-assumptions
study: setup
	$(BIN)/swarmevo sweep assumptions --out $(STUDY) --compact
	$(BIN)/swarmevo report $(STUDY)

clean:
	rm -rf $(VENV) .pytest_cache .hypothesis
