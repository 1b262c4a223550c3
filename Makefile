# One command each, from a fresh machine with Python 3.11 and pip:
#   make test   set up .venv, lint, type-check, run the whole test suite
#   make demo   set up .venv, run the node on the built-in scenario and plot it
#   make bench  set up .venv, benchmark the node and the batch core (several minutes)
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-$(shell cat requirements.txt constraints.txt | cksum | cut -d' ' -f1)
# The compiled core, the CDR codec and the data plane on rcl, built in place for the
# checkout's tests (colcon builds its own); one setup.py run builds them all.
EXT_SUFFIX := $(shell $(PYTHON) -c "import sysconfig; print(sysconfig.get_config_var('EXT_SUFFIX'))")
CORE := frame_converter/_core$(EXT_SUFFIX) frame_converter/_state$(EXT_SUFFIX) \
	frame_converter/_pipeline$(EXT_SUFFIX) \
	frame_converter/_cdr$(EXT_SUFFIX) frame_converter/_plane$(EXT_SUFFIX) \
	$(if $(filter x86_64,$(shell uname -m)),frame_converter/_core_avx2$(EXT_SUFFIX))
# tf2_msgs, geographic_msgs and robot_localization's services, which PyPI has no wheel
# of, built into the venv from interfaces/ with the ament and rosidl wheels; again after
# each reinstall of the requirements.
TF2_MSGS := $(VENV)/.interfaces-built

.PHONY: venv core test lint typecheck pytest demo bench clean

venv: $(STAMP) $(TF2_MSGS) $(CORE)

core: $(CORE)

$(STAMP): requirements.txt constraints.txt
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -r requirements.txt
	rm -f $(VENV)/.installed-*
	touch $@

$(TF2_MSGS): $(STAMP) interfaces/install_interfaces.sh $(wildcard interfaces/*/package.xml \
		interfaces/*/CMakeLists.txt interfaces/*.cmake interfaces/*/msg/*.msg interfaces/*/srv/*.srv)
	sh interfaces/install_interfaces.sh $(PY)
	touch $@

$(CORE) &: $(STAMP) setup.py $(wildcard frame_converter/*.pyx frame_converter/*.pxd)
	$(PY) setup.py --quiet build_ext --inplace

lint: $(STAMP) $(TF2_MSGS) $(CORE)
	$(PY) -m ruff check .

typecheck: $(STAMP) $(TF2_MSGS) $(CORE)
	$(PY) -m mypy

pytest: $(STAMP) $(TF2_MSGS) $(CORE)
	$(PY) -m pytest

test: lint typecheck pytest

demo: $(STAMP) $(TF2_MSGS) $(CORE)
	$(PY) -m frame_converter.demo --output demo_output

# The relay in C on rcl, the benchmark's floor below rclpy (run with the wheels' libraries:
# bench/run.py starts it from the venv's Python, whose environment has them).
C_RELAY := bench_output/c_relay

$(C_RELAY): $(STAMP) bench/c_relay.c bench/build_c_relay.sh
	mkdir -p bench_output
	sh bench/build_c_relay.sh $(PY) $@

bench: $(STAMP) $(TF2_MSGS) $(CORE) $(C_RELAY)
	$(PY) bench/run.py --output bench_output $(BENCH_ARGS)

clean:
	rm -rf $(VENV) build install log frame_converter/_core.c frame_converter/_core.*.so frame_converter/_core_avx2.c frame_converter/_core_avx2.*.so frame_converter/_pipeline.c frame_converter/_pipeline.*.so frame_converter/_state.c frame_converter/_state.*.so frame_converter/_cdr.c frame_converter/_cdr.*.so frame_converter/_plane.c frame_converter/_plane.*.so demo_output bench_output *.egg-info .pytest_cache .mypy_cache .ruff_cache
