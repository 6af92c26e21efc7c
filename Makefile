# plyteam — quick start: `make demo`, `make test`. Both set themselves up (scripts/setup_env.sh).
SHELL := /bin/bash
VENV := .venv
PY := $(VENV)/bin/python
PLYTEAM := $(VENV)/bin/plyteam
SAMPLE := samples/semicylinder/plybook.json
OUT := out/demo
export BLENDER_USER_RESOURCES ?= $(CURDIR)/build/blender-user

.PHONY: setup demo test lint extension bench clean

setup:
	@bash scripts/setup_env.sh

demo: setup
	@bash scripts/demo.sh $(SAMPLE) $(OUT)

test: setup
	@mkdir -p $(BLENDER_USER_RESOURCES)
	$(VENV)/bin/ruff check .
	$(PY) -m pytest -q

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

extension: setup
	$(PY) scripts/build_extension.py

bench: setup
	$(PY) benchmarks/bench_analysis.py
	$(PY) benchmarks/bench_planning.py
	$(PY) benchmarks/bench_optimal.py
	$(PY) benchmarks/bench_simulation.py

clean:
	rm -rf build dist out wheels
