# `make demo` and `make test` both create .venv when missing and install the pinned stack.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# Two test processes (pytest-xdist): the suite takes several minutes in two workers and roughly twice as long
# in one. `make test WORKERS=1` runs one process; every test picks its own ports and writes to its own tmp_path.
WORKERS ?= 2

.PHONY: demo test test-quick install clean

$(STAMP): requirements.txt requirements-ray.txt pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -r requirements.txt
	$(PY) -m pip install -q -r requirements-ray.txt
	$(PY) -m pip install -q --no-deps -e .
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/xdrone demo

test: $(STAMP)
	$(PY) -m pytest $(if $(filter 1,$(WORKERS)),,-n $(WORKERS) --dist worksteal)

test-quick: $(STAMP)
	$(PY) -m pytest $(if $(filter 1,$(WORKERS)),,-n $(WORKERS)) -m "not slow"

clean:
	rm -rf $(VENV) runs
