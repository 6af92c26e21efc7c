# plyteam — quick start: `make demo`, `make test`, `make test-fast`. All set themselves up (scripts/setup_env.sh).
# Default lane: Blender 5.3 / Python 3.13 in .venv; `make test-lts`: Blender 4.5 LTS / Python 3.11 in .venv-lts.
SHELL := /bin/bash
VENV := .venv
LTS_VENV := .venv-lts
PY := $(VENV)/bin/python
PLYTEAM := $(VENV)/bin/plyteam
SAMPLE := samples/semicylinder/plybook.json
OUT := out/demo
export BLENDER_USER_RESOURCES ?= $(CURDIR)/build/blender-user

.PHONY: setup setup-lts demo test test-fast test-lts lint extension bench clean

setup:
	@bash scripts/setup_env.sh

setup-lts:
	@bash scripts/setup_env.sh lts

demo: setup
	@bash scripts/demo.sh $(SAMPLE) $(OUT)

# Tests run on one worker per core (pytest-xdist; a file's tests stay on one worker: tests/conftest.py).
# Every test's time lands in build/test-times.xml (JUnit XML): what the groups are balanced on.
WORKERS ?= $(shell nproc 2>/dev/null || echo 2)

test: setup
	@mkdir -p $(BLENDER_USER_RESOURCES)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(PY) -m pytest -q -n $(WORKERS) --dist loadgroup --durations=25 --junitxml=build/test-times.xml

# The fast lane: the pure core and the quick checks, no Blender (marker bpy) and nothing marked slow
# (about 4 s or more each), on one worker per core; at most 3 minutes. `make test` stays the whole suite (CI runs it).
FAST := not slow and not bpy
test-fast: setup
	@mkdir -p $(BLENDER_USER_RESOURCES)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(PY) -m pytest -q -n $(WORKERS) --dist loadgroup -m "$(FAST)"

# The Blender-facing tests (marker bpy) on the LTS lane; the pure core is lane-independent. Tests marked
# `minutes` (the job-split vs monolithic bake comparison of tests/test_sim_jobs.py: 177 s at a load of 4-7
# on the 2 shared cores, after it was made 4x cheaper) are left out here: the split's physics does not
# depend on the lane's Blender more than every other bake test's; `make test` runs them.
test-lts: setup-lts
	@mkdir -p $(BLENDER_USER_RESOURCES)
	$(LTS_VENV)/bin/python -m pytest -q -n $(WORKERS) --dist loadgroup -m "(bpy or lpg) and not minutes"

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

extension: setup setup-lts
	$(PY) scripts/build_extension.py --validate-with $(LTS_VENV)

bench: setup
	$(PY) benchmarks/bench_analysis.py
	$(PY) benchmarks/bench_planning.py
	$(PY) benchmarks/bench_optimal.py
	$(PY) benchmarks/bench_simulation.py
	$(PY) benchmarks/bench_quick.py

clean:
	rm -rf build dist out wheels
