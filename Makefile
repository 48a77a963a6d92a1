# Two commands on a fresh machine with Python 3.11+ and make:
#   make demo   creates .venv, installs the project (with MDF4), runs S1 on the real-time rig (plant and
#               ECU as processes over the loopback CAN broker) and writes out/demo/
#   make test   creates .venv if missing, installs with the test extra, runs every test
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: demo test test-fast ccore-b2b lint bench docs mutation clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

demo: $(BIN)/python
	$(BIN)/python -m pip install -q '.[mdf]'
	$(BIN)/hil run tip-in --out out/demo

# The project is installed (not editable) so the tests run against what `pip install .` ships;
# the C core is also built in place (ecu/_ecu_c*.so, git-ignored) for the checkout the tests
# import. The C core's checks skip what a missing gcc or cppcheck cannot do, and say so;
# under CI=true (.ci/run) they fail instead. The tests timed against the wall clock (marker
# `realtime`) run alone, after the rest has run on every core (pytest-xdist): a real-time rig
# beside a busy test would measure the machine, not the rig.
WORKERS ?= auto
test: $(BIN)/python
	$(BIN)/python -m pip install -q '.[test]'
	$(BIN)/python ecu/c/build_ffi.py > /dev/null || echo "make: the C core did not build in place: its tests skip"
	$(BIN)/python -m pytest -q -n $(WORKERS) -m "not realtime" --durations=15
	$(BIN)/python -m pytest -q -m realtime --durations=10

test-fast: $(BIN)/python
	$(BIN)/python -m pip install -q '.[test]'
	$(BIN)/python ecu/c/build_ffi.py > /dev/null || echo "make: the C core did not build in place: its tests skip"
	$(BIN)/python -m pytest -q -m "not slow"

# The C core against the Python core on 100 000 random traces (~10 min), not in CI
ccore-b2b: $(BIN)/python
	$(BIN)/python -m pip install -q '.[test]'
	$(BIN)/python ecu/c/build_ffi.py > /dev/null
	ANTISHUFFLE_B2B_EXAMPLES=100000 $(BIN)/python -m pytest -q tests/ecu/c -k random

lint: $(BIN)/python
	$(BIN)/python -m pip install -q '.[dev]'
	$(BIN)/ruff check .
	$(BIN)/mypy ecu dbc plant canlink hil

bench: $(BIN)/python
	$(BIN)/python -m pip install -q '.[dev]'
	$(BIN)/python bench/bench_plant.py
	$(BIN)/python bench/bench_mil.py
	$(BIN)/python bench/bench_studies.py
	$(BIN)/python bench/bench_codec.py
	$(BIN)/python bench/bench_ecu.py
	$(BIN)/python bench/bench_rig.py
	$(BIN)/python bench/bench_paper.py

# The measured pages of docs/ (tables, figures, the paper's and the fault catalogue's
# reports), written from fresh runs on this machine with its name and the date; never edited.
docs: $(BIN)/python
	$(BIN)/python -m pip install -q .
	$(BIN)/hil report --out docs/measured
	$(BIN)/hil paper --out docs/paper
	$(BIN)/hil faults --out docs/faults --no-logs
	$(BIN)/hil attacks --out docs/attacks
	$(BIN)/hil robust --out docs/robust
	$(BIN)/hil robust --out docs/robust-paper-law --param law=paper
	$(BIN)/hil tune --seed 1 --budget 600 --ecu-core c --out docs/tune/calibration.json --report docs/tune

# Mutation score of the ECU core and the E2E/SecOC checks (mutmut; ~30 min on 2 cores, so not in
# CI), written to docs/measured/mutation.md; fails if a survivor is neither killed nor listed in
# bench/mutation_equivalents.toml. `mutmut results` lists the survivors afterwards.
mutation: $(BIN)/python
	$(BIN)/python -m pip install -q '.[dev]'
	$(BIN)/mutmut run --max-children 2
	PATH=$(BIN):$$PATH $(BIN)/python bench/mutation_score.py --out docs/measured/mutation.md

clean:
	rm -rf $(VENV) build *.egg-info mutants
