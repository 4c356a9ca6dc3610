# The two commands of the README: `make run` (the main job) and `make test` (the linters, then the whole test suite,
# as CI runs it).
# `make test-fast` is the developer's tier after every change (slow-marked tests left out, two pytest-xdist workers).
# `make lint` runs the linters configured in pyproject.toml: ruff (rules, then formatting) and mypy (strict, nnltl/).
# Each sets the machine up first when needed: `make run` installs what runs need (no PyTorch); the test
# targets also install PyTorch (CPU build) and the test tools.
VENV ?= .venv
PY := $(VENV)/bin/python
EXPERIMENT ?= paper_example

.PHONY: setup setup-dev run test test-fast lint
setup: $(VENV)/.setup-stamp
setup-dev: $(VENV)/.setup-dev-stamp

$(VENV)/.setup-stamp: pyproject.toml scripts/setup.sh
	VENV=$(VENV) bash scripts/setup.sh

$(VENV)/.setup-dev-stamp: pyproject.toml scripts/setup.sh
	VENV=$(VENV) bash scripts/setup.sh dev

run: setup
	$(PY) -m nnltl +experiment=$(EXPERIMENT)

# pytest exits 5 when it collects no tests; any non-zero code fails the target.
test: setup-dev lint
	$(PY) -m pytest -m "slow or not slow"

test-fast: setup-dev
	$(PY) -m pytest -n 2

# Each step runs even when one before it fails, so that one run shows every finding; the target fails if any did.
lint: setup-dev
	@status=0; \
	$(VENV)/bin/ruff check . || status=1; \
	$(VENV)/bin/ruff format --check . || status=1; \
	$(VENV)/bin/mypy || status=1; \
	exit $$status
