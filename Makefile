# `make demo` and `make test` both create .venv when missing and install the pinned stack.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# One test process by default: CI ran the one-process suite in 492 s (stop 12) and the same suite in two
# pytest-xdist workers in 1141 s (stop 13), while here two workers were faster (9.2 min against 12.4, and
# 13.4 min with both pinned to one core). Where two workers pay, `make test WORKERS=2`: every test picks its
# own ports and writes to its own tmp_path.
WORKERS ?= 1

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
	$(PY) -m pytest $(if $(filter 1,$(WORKERS)),,-n $(WORKERS))

test-quick: $(STAMP)
	$(PY) -m pytest $(if $(filter 1,$(WORKERS)),,-n $(WORKERS)) -m "not slow"

clean:
	rm -rf $(VENV) runs
