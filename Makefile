# Two commands do all set-up on a fresh machine (see README "Quickstart"):
#   make run    create .venv, install musclegym, group the muscles of the default body
#   make test   create .venv-test with the test extras (pytest, and Ray RLlib for the per-group
#               RLlib tests) and run the whole test suite; .venv is left as it is
#   make test-floors  the fast library tests on the version floors of pyproject.toml (.venv-floors)
PYTHON ?= python3
VENV ?= .venv
# The tests have their own environment: Ray pins gymnasium 1.2.2, which must not downgrade the
# newest gymnasium that `make run` installed into $(VENV).
TEST_VENV ?= .venv-test
# pytest-xdist workers of make test (the Ray tests share one: xdist_group "ray")
TEST_WORKERS ?= 2
# A CPU build of torch. Elsewhere than our CI machines, add the CPU wheel index, e.g.
#   make run TORCH_INDEX="--index-url https://download.pytorch.org/whl/cpu"
TORCH ?= torch==2.13.0
TORCH_INDEX ?=
BODY ?= musashi
OUT ?= out
export MUJOCO_GL ?= egl

BIN := $(VENV)/bin
TEST_BIN := $(TEST_VENV)/bin

.PHONY: run test test-floors install clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade pip

$(VENV)/.installed: $(BIN)/python pyproject.toml
	$(BIN)/pip install $(TORCH_INDEX) "$(TORCH)"
	$(BIN)/pip install -e .
	touch $@

$(TEST_BIN)/python:
	$(PYTHON) -m venv $(TEST_VENV)
	$(TEST_BIN)/python -m pip install --upgrade pip

# The test extras include the optional Ray RLlib extra, so its local-mode tests run too
# (Ray pins gymnasium 1.2.2; the whole suite is tested on it, in $(TEST_VENV) only).
$(TEST_VENV)/.installed-test: $(TEST_BIN)/python pyproject.toml
	$(TEST_BIN)/pip install $(TORCH_INDEX) "$(TORCH)"
	$(TEST_BIN)/pip install -e ".[test,ray]"
	touch $@

install: $(VENV)/.installed

run: $(VENV)/.installed
	$(BIN)/musclegym group $(BODY) --out $(OUT)/$(BODY).json

test: $(TEST_VENV)/.installed-test
	$(TEST_BIN)/python -m pytest -ra -n $(TEST_WORKERS) --dist loadgroup

# The version floors of pyproject.toml, installed exactly (tests/min-versions.txt), and the fast
# tests of the library on them (envs, estimator, wrappers, policies, PPO, commands, Reach).
FLOORS_VENV ?= .venv-floors
FLOOR_TESTS ?= tests/test_envs.py tests/test_estimator.py tests/test_wrappers.py tests/test_policies.py \
	tests/test_ppo.py tests/test_commands.py tests/test_reach.py tests/test_partition.py tests/test_functional.py
test-floors:
	rm -rf $(FLOORS_VENV)
	$(PYTHON) -m venv $(FLOORS_VENV)
	$(FLOORS_VENV)/bin/pip install $(TORCH_INDEX) "$(TORCH)"
	$(FLOORS_VENV)/bin/pip install -e ".[test]" -c tests/min-versions.txt
	$(FLOORS_VENV)/bin/python -m pytest -ra -m "not slow" -p no:cacheprovider $(FLOOR_TESTS)

clean:
	rm -rf $(VENV) $(TEST_VENV) $(FLOORS_VENV) $(OUT)
