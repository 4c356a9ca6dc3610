# The two commands of the README: `make run` (the main job) and `make test` (the whole test suite, as CI runs it).
# `make test-fast` is the developer's tier after every change (slow-marked tests left out, two pytest-xdist workers).
# Each sets the machine up first when needed (MONA, .venv with torch 2.13.0 CPU, nnltl editable).
VENV ?= .venv
PY := $(VENV)/bin/python
EXPERIMENT ?= paper_example

.PHONY: setup run test test-fast
setup: $(VENV)/.setup-stamp

$(VENV)/.setup-stamp: pyproject.toml scripts/setup.sh
	VENV=$(VENV) bash scripts/setup.sh

run: setup
	$(PY) -m nnltl +experiment=$(EXPERIMENT)

# pytest exits 5 when it collects no tests; any non-zero code fails the target.
test: setup
	$(PY) -m pytest -m "slow or not slow"

test-fast: setup
	$(PY) -m pytest -n 2
