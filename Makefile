# Two commands do all the set-up on a fresh machine (Python 3.11, make, git):
#   make demo   - create/reuse .venv, install the pinned dependencies and the package, run the demo
#   make test   - the same set-up, then the whole test suite
# and for CI:
#   make lint        - ruff (pyproject.toml [tool.ruff]) over robot_dynamics, test, bench
#   make colcon-test - colcon build + colcon test (topic-level tests) of a fresh colcon workspace
#                      in a temporary folder; `colcon test-result --all` decides (.ci/colcon_test)
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.robot_dynamics-installed

.PHONY: venv lint test colcon-test demo bench clean

venv: $(STAMP)

$(STAMP): requirements.txt constraints.txt setup.py setup.cfg package.xml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q -c constraints.txt -r requirements.txt
	$(BIN)/python -m pip install -q --no-deps --no-build-isolation -e .
	@touch $(STAMP)

lint: $(STAMP)
	$(BIN)/ruff check robot_dynamics test bench

test: $(STAMP)
	$(BIN)/python -m pytest -q -p no:cacheprovider test

colcon-test: $(STAMP)
	bash .ci/colcon_test $(BIN)

demo: $(STAMP)
	$(BIN)/robot-dynamics demo

bench: $(STAMP)
	$(BIN)/python bench/run_all.py

clean:
	rm -rf build install log demo_output *.egg-info
