# The README's two commands: `make run` (the main job) and `make test`.
# Both create or reuse .venv/ through scripts/setup_env.sh (idempotent, quick
# when nothing changed).
SHELL := /bin/bash
VENV := .venv
PY := $(VENV)/bin/python

.PHONY: run test setup lint bench clean-venv

setup:
	@bash scripts/setup_env.sh

run: setup
	@source scripts/env.sh && $(VENV)/bin/itasc-sim-bridge --duration 60 --ros-args --params-file config/sim.yaml

test: setup
	@source scripts/env.sh && $(PY) -m pytest $(PYTEST_ARGS)

lint: setup
	@$(VENV)/bin/ruff check src tests benchmarks

clean-venv:
	rm -rf $(VENV)
