# fcp_walker: two commands on a fresh clone.
#   make demo   set up .venv and run the default walk
#   make test   set up .venv and run the whole test suite
SHELL := /bin/bash
VENV := .venv
PYTHON311 ?= $(shell command -v python3.11 2>/dev/null || ls -1 $$HOME/.pyenv/versions/3.11*/bin/python3.11 2>/dev/null | tail -n1 || echo /usr/bin/python3.11)
STAMP := $(VENV)/.installed
PIP := $(VENV)/bin/pip --disable-pip-version-check
DEMO_OUT ?= runs/demo

.PHONY: demo test venv clean bench

$(STAMP): requirements.txt requirements-test.txt setup.py setup.cfg package.xml scripts/build_tf2_msgs.py
	@test -x "$(PYTHON311)" || { echo "make: Python 3.11 not found (set PYTHON311=/path/to/python3.11)" >&2; exit 1; }
	@test -x $(VENV)/bin/python || "$(PYTHON311)" -m venv $(VENV)
	$(PIP) install -q pip==26.3   # PEP 660 editable installs (the venv's own pip would run setup.py develop)
	$(PIP) install -q --only-binary=pybullet -r requirements.txt -r requirements-test.txt
	$(PIP) install -q --no-deps --no-build-isolation -e .
	@# tf2_msgs/msg/TFMessage for rclpy (no wheel exists): fcp-replay republishes /tf and /tf_static with it
	@if command -v gcc >/dev/null && command -v g++ >/dev/null; then $(VENV)/bin/python scripts/build_tf2_msgs.py; \
	else echo "make: no gcc/g++: tf2_msgs not built, fcp-replay will not republish /tf and /tf_static" >&2; fi
	@touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/fcp-walk --segments 10 --scenario flat_curve --out $(DEMO_OUT) --overwrite

test: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/python -m pytest -q test

# one line per benchmark script (each writes its JSON into runs/bench)
bench: $(STAMP)
	$(VENV)/bin/python benchmarks/bench_physics.py --out runs/bench
	$(VENV)/bin/python benchmarks/bench_replay.py --out runs/bench
	$(VENV)/bin/python benchmarks/bench_speed.py --out runs/bench
	$(VENV)/bin/python benchmarks/bench_delivery.py --out runs/bench

clean:
	rm -rf $(VENV) build *.egg-info runs
