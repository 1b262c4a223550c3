# One command each, from a fresh machine with Python 3.11 and pip:
#   make test   set up .venv, lint, type-check, run the whole test suite
#   make demo   set up .venv, run the node on the built-in scenario and plot it
#   make bench  set up .venv, benchmark the node and the batch core (several minutes)
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-$(shell cat requirements.txt constraints.txt | cksum | cut -d' ' -f1)

.PHONY: venv test lint typecheck pytest demo bench clean

venv: $(STAMP)

$(STAMP): requirements.txt constraints.txt
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -r requirements.txt
	rm -f $(VENV)/.installed-*
	touch $@

lint: $(STAMP)
	$(PY) -m ruff check .

typecheck: $(STAMP)
	$(PY) -m mypy

pytest: $(STAMP)
	$(PY) -m pytest

test: lint typecheck pytest

demo: $(STAMP)
	$(PY) -m frame_converter.demo --output demo_output

bench: $(STAMP)
	$(PY) bench/run.py --output bench_output

clean:
	rm -rf $(VENV) build install log demo_output bench_output *.egg-info .pytest_cache .mypy_cache .ruff_cache
