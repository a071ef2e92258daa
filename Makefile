# The README's two commands: `make run` (the main job) and `make test`.
# Both create or reuse .venv/ through scripts/setup_env.sh (idempotent, quick
# when nothing changed): pinned wheels, the four packages, generated tf2_msgs.
SHELL := /bin/bash
VENV := .venv
PY := $(VENV)/bin/python

.PHONY: run test setup ws lint bench clean-venv

setup:
	@bash scripts/setup_env.sh

# The main job: the paper's experiment in the simulated cell (all nodes, a bag, plots, metrics.json in
# output/$(EXPERIMENT)/). Lockstep at full speed: the machine's load moves only when the tracker's and
# camera 2's readings arrive (README).
EXPERIMENT ?= experiment1
ARGS ?=
run: setup
	@source scripts/env.sh && $(VENV)/bin/itasc-experiment $(EXPERIMENT) --lockstep --rtf 0 $(ARGS)

# pytest exits 5 when it collected no test: that is a failure here, never a pass. TEST_JOBS workers
# (pytest-xdist), a whole file each; files marked `exclusive` run with the machine to themselves.
TEST_JOBS ?= 2
test: setup
	@source scripts/env.sh && { $(PY) -m pytest -n $(TEST_JOBS) --dist loadfile $(PYTEST_ARGS); rc=$$?; \
	  if [ $$rc -eq 5 ]; then echo "[test] error: pytest collected no tests" >&2; fi; exit $$rc; }

# The colcon workspace (ros2_ws/build, install, log), as `ros2 run` users build it.
ws: setup
	@bash scripts/build_ws.sh

lint: setup
	@$(VENV)/bin/ruff check src tests benchmarks

clean-venv:
	rm -rf $(VENV)
