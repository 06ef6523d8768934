# zgrasp: `make demo` runs one grasp episode, `make test` runs the tests; each sets itself up.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.zgrasp-setup

.PHONY: setup demo test lint bench clean

setup: $(STAMP)

$(STAMP): pyproject.toml scripts/setup-system.sh
	bash scripts/setup-system.sh
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e .
	$(VENV)/bin/rerun analytics disable >/dev/null 2>&1 || true
	touch $(STAMP)

demo: setup
	$(VENV)/bin/grasp demo

test: setup
	$(PY) -m pytest tests

lint: setup
	$(VENV)/bin/ruff check .

# Reports go to bench/out/ (untracked); `make bench UPDATE_REFERENCE=1` rewrites bench/results/.
bench: setup
	for b in bench/bench_*.py; do $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) runs build *.egg-info bench/out
