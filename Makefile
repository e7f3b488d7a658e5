# The two commands of the README. Each sets itself up: a .venv with the package and its test extras
# (the venv's own pip installs it: no pip upgrade, which asks the index on every fresh clone; pip
# byte-compiles one file at a time, compileall on every core: 39 s instead of 53 s on 2 cores).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: test report lint bench clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --no-compile -e ".[test]"
	$(PY) -m compileall -q -j 0 $(VENV)/lib > /dev/null
	touch $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -q

report: $(STAMP)
	$(PY) -m study run

lint: $(STAMP)
	$(VENV)/bin/ruff check nlrdm baselines study tests

bench: $(STAMP)
	$(PY) -m study bench

clean:
	rm -rf $(VENV) .pytest_cache build *.egg-info
